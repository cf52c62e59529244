//! A training run: the loop over episodes, with its learning curve, evaluations and resumable
//! checkpoints.
//!
//! Files in the run directory (`--out`):
//!
//! | file | what |
//! |---|---|
//! | `config.json` | every hyper-parameter of the run, written at start |
//! | `curve.jsonl` | the learning curve ([`crate::curve`]; names in `docs/train.md`) |
//! | `curve.png` | episodic return and deterministic evaluation return against steps |
//! | `checkpoint.bin` | learner, optimisers, replay buffer, generator states, counters ([`crate::checkpoint`]; not for git) |
//! | `policy.gnrl`, `best.gnrl` | the final actor and the best-evaluating actor as runtime blobs (GN actors only) |
//! | `summary.json` | final evaluation and timings ([`Summary`]) |
//!
//! **Resumption.** Checkpoints are taken at the first episode boundary after every
//! `checkpoint_every` steps, so the environment's state is its reset: the replay buffer, all
//! networks and Adam moments, both generators, the step/episode counters and the curve's length
//! are saved; `--resume` truncates `curve.jsonl` to that length and continues. Episode `k`'s
//! reset noise is seeded from `(seed, k)` and evaluation episodes from `(seed, eval, k)`, so a
//! resumed run continues exactly as the uninterrupted one would (same seed, same thread count).
//! Only the wall-clock metric `charts/SPS` differs. The end of a run is checkpointed too, so
//! `--resume --steps M` extends a finished run (from a new episode if it ended mid-episode).
use crate::checkpoint::{LOSS_NAMES, LOSSES, TrainState, load_checkpoint, save_checkpoint};
use crate::config::{ConfigRecord, TrainConfig, mix, stream};
pub use crate::config::{recorded_config, recorded_model};
use crate::curve::{self, Curve};
use crate::error::{TrainError, io};
use crate::evaluate::evaluate;
use crate::export::policy_weights;
use crate::learner::initial_learner;
use crate::replay::Batch;
use crate::summary::{BestEval, Summary};
use gnrel_files::{RunLock, write_atomic};
use gnrel_models::env::{Env, Step};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{Controller, End, Transition, run_episode};
use rand::Rng;
use std::collections::VecDeque;
use std::convert::Infallible;
use std::path::Path;
use std::time::Instant;

/// What the loop reports to its caller (the CLI draws the progress bar).
pub trait Progress {
    /// Called after every environment step.
    fn step(&mut self, step: u64, total: u64, sps: f64, recent_return: Option<f64>);
    /// A line worth showing (evaluations, checkpoints).
    fn line(&mut self, text: &str);
    /// True once the run should stop (SIGINT, SIGTERM): the loop finishes the current step,
    /// writes a checkpoint and returns [`TrainError::Interrupted`].
    fn stop_requested(&self) -> bool {
        false
    }
}

/// A progress reporter that says nothing.
pub struct Quiet;
impl Progress for Quiet {
    fn step(&mut self, _: u64, _: u64, _: f64, _: Option<f64>) {}
    fn line(&mut self, _: &str) {}
}

/// How a run starts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Start {
    /// A new run; the directory must be empty or absent.
    Fresh,
    /// A new run, replacing whatever the directory holds.
    Force,
    /// Continue from the directory's checkpoint.
    Resume,
}

/// The files a run directory holds.
const RUN_FILES: [&str; 8] =
    ["checkpoint.bin", "checkpoint.tmp", "curve.jsonl", "curve.png", "config.json", "policy.gnrl", "best.gnrl", "summary.json"];

/// Runs (or resumes) training into `out`; returns the final summary (also `summary.json`).
///
/// Every setting is validated before anything is created; the run directory is locked
/// ([`RunLock`]) for as long as the run lasts; every file is written atomically.
pub fn train(cfg: &TrainConfig, robot: &Robot, out: &Path, start: Start, progress: &mut dyn Progress) -> Result<Summary, TrainError> {
    cfg.validate(robot)?;
    let (state, _lock) = match start {
        Start::Resume => resume(cfg, robot, out)?,
        Start::Fresh | Start::Force => fresh(cfg, out, robot, start)?,
    };
    let mut run = Loop::new(state, robot.clone(), out, progress)?;
    let mut env = faulty_env(&run.cfg, robot)?;
    while run.state.step < run.cfg.steps {
        env.reseed(mix(run.cfg.seed, stream::TRAIN, run.state.episode));
        let left = usize::try_from(run.cfg.steps - run.state.step).unwrap_or(usize::MAX);
        let ep = run_episode(&mut env, &mut run, left, |r, tr| r.after_step(Some(tr)))?;
        match ep.end {
            End::StepLimit => break,
            End::Diverged(_) => {
                // The diverged transition is not stored (it has no valid next state), but the
                // step counts and the learner updates; the episode restarts.
                run.state.diverged += 1;
                run.after_step(None)?;
                run.end_episode(ep.ret, ep.steps)?;
            }
            End::Terminated | End::Truncated => run.end_episode(ep.ret, ep.steps)?,
        }
    }
    run.finish()
}

/// The run's environment: the robot, under the run's fault if it has one.
pub fn faulty_env(cfg: &TrainConfig, robot: &Robot) -> Result<FaultyEnv, TrainError> {
    let env = Env::new(robot, 0)?;
    let injection = cfg.fault.as_deref().map(|spec| gnrel_models::fault::parse(spec, env.graph())).transpose()?;
    let spread = (!cfg.fault_spread.is_empty()).then(|| cfg.fault_spread.clone());
    Ok(FaultyEnv::new(env, injection, spread)?)
}

/// The checkpointed state of the run in `out`, checked against `cfg` and against the run's
/// other products (`config.json`, `curve.jsonl`), with the directory locked.
fn resume(cfg: &TrainConfig, robot: &Robot, out: &Path) -> Result<(TrainState, RunLock), TrainError> {
    let ckpt = out.join("checkpoint.bin");
    if !ckpt.exists() {
        let why = "nothing to resume from: the run has not reached its first checkpoint, or --out is wrong";
        return Err(TrainError::NoCheckpoint { path: ckpt, why: why.into() });
    }
    let lock = RunLock::acquire(out)?;
    gnrel_files::remove_stale_temporaries(out);
    let (mut s, _) = load_checkpoint(&ckpt, Some(robot))?;
    let diff = s.config.differences(cfg);
    if !diff.is_empty() {
        return Err(TrainError::Mismatch(diff.join("; ")));
    }
    check_config_json(&out.join("config.json"), &s.config)?;
    if let Some(was) = recorded_model(out)? {
        let now = gnrel_models::sim::physics_sha256(&*gnrel_models::sim::load_robot(robot)?);
        if now != was {
            let short = |d: &[u8; 32]| gnrel_models::robot::hex(&d[..8]);
            return Err(TrainError::Mismatch(format!(
                "the robot's model changed since the run started (its physics SHA-256 was {}…, is {}…: an edited MJCF, mesh or include); a run continues on the model it started on",
                short(&was),
                short(&now)
            )));
        }
    }
    curve::check(&out.join("curve.jsonl"), s.curve_bytes, s.step)?;
    s.config.steps = cfg.steps;
    s.config.checkpoint_every = cfg.checkpoint_every;
    s.config.threads = cfg.threads;
    Ok((s, lock))
}

/// `config.json` as a run writes it: the configuration (its f32 fields in their shortest form)
/// and the learner's sizes.
#[derive(serde::Serialize)]
struct ConfigFile {
    config: serde_json::Value,
    actor_params: usize,
    critic_params: usize,
    target_entropy: f64,
    /// The physics digest of the model the run trains on ([`gnrel_models::sim::physics_sha256`]).
    model_sha256: String,
}

/// `config.json` must exist and record the checkpoint's configuration.
fn check_config_json(path: &Path, cfg: &TrainConfig) -> Result<(), TrainError> {
    let bad = |why: String| TrainError::Products { path: path.to_owned(), why };
    let bytes = gnrel_files::read_bounded(path, 1 << 20, "run configuration").map_err(|e| bad(e.to_string()))?;
    let recorded = serde_json::from_slice::<ConfigRecord>(&bytes).map_err(|e| bad(format!("no run configuration in it: {e}")))?.config;
    let diff = recorded.differences(cfg);
    if !diff.is_empty() {
        return Err(bad(format!("it records another run than the checkpoint ({})", diff.join("; "))));
    }
    Ok(())
}

/// A new run in `out` (replacing one only with [`Start::Force`]): `config.json` and the
/// initial state, with the directory locked.
fn fresh(cfg: &TrainConfig, out: &Path, robot: &Robot, start: Start) -> Result<(TrainState, RunLock), TrainError> {
    // The learner first: an --init-from that does not fit is refused before anything exists.
    let env = Env::new(robot, 0)?;
    let mut sac = initial_learner(cfg, &env);
    crate::init::apply(&mut sac, cfg, robot, env.graph())?;
    std::fs::create_dir_all(out).map_err(io(out))?;
    let lock = RunLock::acquire(out)?;
    gnrel_files::remove_stale_temporaries(out);
    let holds_run = ["config.json", "checkpoint.bin", "curve.jsonl"].iter().any(|f| out.join(f).exists());
    if holds_run && start == Start::Fresh {
        return Err(if out.join("checkpoint.bin").exists() {
            TrainError::Exists(out.to_owned())
        } else {
            TrainError::ExistsWithoutCheckpoint(out.to_owned())
        });
    }
    for f in RUN_FILES {
        let p = out.join(f);
        if p.exists() {
            std::fs::remove_file(&p).map_err(io(&p))?;
        }
    }
    let config_json = serde_json::to_string_pretty(&ConfigFile {
        config: cfg.to_json(),
        actor_params: sac.actor_p.len(),
        critic_params: sac.q_p[0].len(),
        target_entropy: f64::from(sac.target_entropy()),
        model_sha256: env.graph().model.map(|d| gnrel_models::robot::hex(&d)).unwrap_or_default(),
    })
    .unwrap_or_default();
    write_atomic(&out.join("config.json"), (config_json + "\n").as_bytes())?;
    let state = TrainState::initial(cfg, sac, &env);
    Ok((state, lock))
}

/// The running loop: the state that is checkpointed, and what is not (the open curve, the
/// clocks, the scratch buffers).
struct Loop<'a> {
    cfg: TrainConfig,
    robot: Robot,
    out: &'a Path,
    state: TrainState,
    graph: gnrel_models::RobotGraph,
    /// Each actuator's control range, in f32 as the learner acts.
    ctrl: Vec<[f32; 2]>,
    curve: Curve,
    progress: &'a mut dyn Progress,
    batch: Batch,
    obs: Vec<f32>,
    next: Vec<f32>,
    action: Vec<f32>,
    started: Instant,
    seconds0: f64,
    window: (Instant, u64),
    sps: f64,
    recent: VecDeque<f64>,
}

/// Exploration: uniformly random actions before `learning_starts`, then the stochastic actor.
impl Controller for Loop<'_> {
    type Error = Infallible;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), Infallible> {
        let s = &mut self.state;
        // A run started from a policy warms up with that policy, not with random actions.
        self.action = if s.step < self.cfg.learning_starts && self.cfg.init_from.is_none() {
            self.ctrl.iter().map(|[lo, hi]| s.rng_act.random_range(*lo..=*hi)).collect()
        } else {
            self.obs.clear();
            self.obs.extend(obs.iter().map(|&x| x as f32));
            s.sac.act_stochastic(&self.obs, &mut s.rng_act)
        };
        for (o, &a) in action.iter_mut().zip(&self.action) {
            *o = f64::from(a);
        }
        Ok(())
    }
}

impl<'a> Loop<'a> {
    fn new(mut state: TrainState, robot: Robot, out: &'a Path, progress: &'a mut dyn Progress) -> Result<Self, TrainError> {
        state.sac.set_threads(state.config.threads);
        let curve = Curve::open(&out.join("curve.jsonl"), state.curve_bytes)?;
        let recent = state.episode_history.iter().rev().take(10).map(|e| e.1).collect();
        let graph = gnrel_models::RobotGraph::for_robot(&robot)?;
        let ctrl = graph.actions.iter().map(|a| a.ctrl_range.map(|x| x as f32)).collect();
        Ok(Loop {
            graph,
            ctrl,
            cfg: state.config.clone(),
            robot,
            out,
            seconds0: state.seconds,
            window: (Instant::now(), state.step),
            state,
            curve,
            progress,
            batch: Batch::default(),
            obs: Vec::new(),
            next: Vec::new(),
            action: Vec::new(),
            started: Instant::now(),
            sps: 0.0,
            recent,
        })
    }

    /// After one environment step (`None`: it diverged): store the transition, update the
    /// learner, log, evaluate when due.
    fn after_step(&mut self, tr: Option<&Transition<'_>>) -> Result<(), TrainError> {
        if let Some(tr) = tr {
            self.store(tr.obs, tr.step);
        }
        let step = self.state.step;
        if step >= self.cfg.learning_starts {
            self.update();
        }
        self.state.step += 1;
        let now = self.state.step;
        if now.is_multiple_of(self.cfg.log_every) {
            self.log_losses(now)?;
        }
        if self.cfg.eval_every > 0 && now.is_multiple_of(self.cfg.eval_every) && now < self.cfg.steps {
            self.periodic_eval(now)?;
        }
        let recent = (!self.recent.is_empty()).then(|| self.recent.iter().sum::<f64>() / self.recent.len() as f64);
        self.progress.step(now, self.cfg.steps, self.sps, recent);
        if self.progress.stop_requested() && now < self.cfg.steps {
            // Mid-episode: a resumed run starts a new episode (as when a finished run is extended).
            self.checkpoint()?;
            return Err(TrainError::Interrupted { step: now, checkpoint: self.out.join("checkpoint.bin") });
        }
        Ok(())
    }

    /// Only termination stops bootstrapping; a time-limit truncation is stored as non-terminal
    /// so that its target bootstraps from s'.
    fn store(&mut self, obs: &[f64], step: &Step) {
        self.obs.clear();
        self.obs.extend(obs.iter().map(|&x| x as f32));
        self.next.clear();
        self.next.extend(step.obs.iter().map(|&x| x as f32));
        self.state.replay.push(&self.obs, &self.action, step.reward as f32, &self.next, step.terminated);
    }

    fn update(&mut self) {
        let s = &mut self.state;
        for _ in 0..self.cfg.updates_per_step {
            s.replay.sample(self.cfg.sac.batch, &mut s.rng_update, &mut self.batch);
            let actor = s.sac.updates >= self.cfg.critic_warmup;
            let l = s.sac.update_parts(&self.batch, &mut s.rng_update, actor);
            let values = [l.qf1, l.qf2, l.qf1_values, l.qf2_values, l.actor, l.alpha, l.alpha_loss, l.log_pi];
            for (acc, v) in s.loss_sum.iter_mut().zip(values) {
                *acc += f64::from(v);
            }
            s.loss_n += 1;
        }
    }

    /// The SPS and loss line (losses averaged since the last line).
    fn log_losses(&mut self, now: u64) -> Result<(), TrainError> {
        let dt = self.window.0.elapsed().as_secs_f64();
        self.sps = (now - self.window.1) as f64 / dt.max(1e-9);
        self.window = (Instant::now(), now);
        let s = &mut self.state;
        let mut m: Vec<(&str, f64)> = vec![("charts/SPS", self.sps)];
        if s.loss_n > 0 {
            let n = s.loss_n as f64;
            m.extend(LOSS_NAMES.iter().zip(s.loss_sum).map(|(k, v)| (*k, v / n)));
            m.push(("losses/updates", s.sac.updates as f64));
        }
        if s.diverged > 0 {
            m.push(("env/diverged", s.diverged as f64));
        }
        self.curve.log(now, &m)?;
        s.loss_sum = [0.0; LOSSES];
        s.loss_n = 0;
        Ok(())
    }

    fn periodic_eval(&mut self, now: u64) -> Result<(), TrainError> {
        let s = &mut self.state;
        let e = evaluate(&mut s.sac, &mut faulty_env(&self.cfg, &self.robot)?, self.cfg.seed, s.evals, self.cfg.eval_episodes)?;
        s.evals += 1;
        s.eval_history.push((now, e.return_mean, e.return_std));
        let mut m = vec![("eval/return_mean", e.return_mean), ("eval/return_std", e.return_std)];
        m.extend(e.success_rate.map(|r| ("eval/success_rate", r)));
        self.curve.log(now, &m)?;
        if s.best.as_ref().is_none_or(|b| e.return_mean > b.1) {
            s.best = Some((now, e.return_mean, s.sac.actor_p.clone()));
        }
        curve::plot(self.out, &self.cfg, self.robot.id(), &s.episode_history, &s.eval_history);
        let text = format!(
            "step {now}: deterministic evaluation {:.1} ± {:.1} over {} episodes{}",
            e.return_mean,
            e.return_std,
            e.episodes,
            e.success_text()
        );
        self.progress.line(&text);
        Ok(())
    }

    /// An episode ended: its curve line, and a checkpoint when one is due.
    fn end_episode(&mut self, ret: f64, len: usize) -> Result<(), TrainError> {
        let now = self.state.step;
        self.curve.log(now, &[("charts/episodic_return", ret), ("charts/episodic_length", len as f64)])?;
        self.state.episode_history.push((now, ret));
        self.recent.push_front(ret);
        self.recent.truncate(10);
        self.state.episode += 1;
        let every = self.cfg.checkpoint_every;
        if every > 0 && now >= self.state.next_checkpoint {
            self.state.next_checkpoint = (now / every + 1) * every;
            self.checkpoint()?;
            self.progress.line(&format!("step {now}: checkpoint written"));
        }
        Ok(())
    }

    fn checkpoint(&mut self) -> Result<(), TrainError> {
        self.state.seconds = self.seconds0 + self.started.elapsed().as_secs_f64();
        self.state.curve_bytes = self.curve.sync()?;
        save_checkpoint(&self.out.join("checkpoint.bin"), &self.state)
    }

    /// The final state, saved before the final evaluation's lines so that extending the run
    /// (`--resume --steps M`) drops them (if the run ended mid-episode, the extension starts a
    /// new episode: the partial one never produced a curve line); then the final evaluation,
    /// the blobs and the summary.
    fn finish(mut self) -> Result<Summary, TrainError> {
        self.checkpoint()?;
        let s = &mut self.state;
        let e = evaluate(&mut s.sac, &mut faulty_env(&self.cfg, &self.robot)?, self.cfg.seed, u64::MAX >> 8, self.cfg.final_eval_episodes)?;
        let mut m = vec![("eval/final_return_mean", e.return_mean), ("eval/final_return_std", e.return_std)];
        m.extend(e.success_rate.map(|r| ("eval/final_success_rate", r)));
        self.curve.log(s.step, &m)?;
        curve::plot(self.out, &self.cfg, self.robot.id(), &s.episode_history, &s.eval_history);
        let best_periodic_eval = self.write_blobs()?;
        let s = &self.state;
        let summary = Summary {
            env: self.robot.id().to_owned(),
            arch: self.cfg.arch,
            critic: self.cfg.critic,
            steps: s.step,
            seed: self.cfg.seed,
            updates: s.sac.updates,
            final_eval: e,
            best_periodic_eval,
            train_seconds: s.seconds,
            steps_per_second: s.step as f64 / s.seconds.max(1e-9),
        };
        write_atomic(&self.out.join("summary.json"), (serde_json::to_string_pretty(&summary).unwrap_or_default() + "\n").as_bytes())?;
        Ok(summary)
    }

    /// `policy.gnrl` and `best.gnrl` (GN actors only).
    fn write_blobs(&self) -> Result<Option<BestEval>, TrainError> {
        let (s, cfg) = (&self.state, &self.cfg);
        let weights = |params: &[f32]| policy_weights(&s.sac, &self.graph, cfg.width, cfg.aggregation, params);
        let Some(w) = weights(&s.sac.actor_p) else { return Ok(None) };
        write_atomic(&self.out.join("policy.gnrl"), &w.to_blob()?)?;
        let Some((step, mean, params)) = &s.best else { return Ok(None) };
        let Some(bw) = weights(params) else { return Ok(None) };
        write_atomic(&self.out.join("best.gnrl"), &bw.to_blob()?)?;
        Ok(Some(BestEval { step: *step, eval_return_mean: *mean, file: "best.gnrl".into() }))
    }
}
