//! A training run: the loop, its learning curve, evaluations and resumable checkpoints.
//!
//! Files in the run directory (`--out`):
//!
//! | file | what |
//! |---|---|
//! | `config.json` | every hyper-parameter of the run, written at start |
//! | `curve.jsonl` | the learning curve: one JSON object per line, `{"step": N, metric: value, …}` (names in `docs/train.md`) |
//! | `curve.png` | episodic return and deterministic evaluation return against steps |
//! | `checkpoint.bin` | learner, optimisers, replay buffer, generator states, counters (written atomically; not for git) |
//! | `policy.gnrl`, `best.gnrl` | the final actor and the best-evaluating actor as runtime blobs (GN actors only) |
//! | `summary.json` | final evaluation and timings |
//!
//! **Resumption.** Checkpoints are taken at the first episode boundary after every
//! `checkpoint_every` steps, so the environment's state is its reset: the replay buffer, all
//! networks and Adam moments, both generators, the step/episode counters and the curve's length
//! are saved; `--resume` truncates `curve.jsonl` to that length and continues. Episode `k`'s
//! reset noise is seeded from `(seed, k)` and evaluation episodes from `(seed, eval, k)`, so a
//! resumed run continues exactly as the uninterrupted one would (same seed, same thread count).
//! Only the wall-clock metric `charts/SPS` differs. The end of a run is checkpointed too, so
//! `--resume --steps M` extends a finished run (from a new episode if it ended mid-episode).
use crate::gn::{Gn, GnSpec};
use crate::model::Aggregation;
use crate::nn::Mlp;
use crate::replay::{Batch, Replay};
use crate::sac::{Net, Sac, SacConfig};
use gnrel_exporter::{GraphTables, PolicyWeights};
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Actor architecture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Arch {
    /// The thesis's graph network.
    Gn,
    /// A multi-layer perceptron on the flat observation.
    Mlp,
}

/// Everything that defines a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Gymnasium id of the environment.
    pub env: String,
    /// Actor architecture.
    pub arch: Arch,
    /// Critic architecture.
    pub critic: Arch,
    /// Total environment steps.
    pub steps: u64,
    /// Seed of everything.
    pub seed: u64,
    /// GN hidden width (actor, and GN critics).
    pub width: usize,
    /// GN aggregation.
    pub aggregation: Aggregation,
    /// MLP actor hidden layers.
    pub actor_hidden: Vec<usize>,
    /// MLP critic hidden layers.
    pub critic_hidden: Vec<usize>,
    /// Replay capacity.
    pub buffer_size: usize,
    /// Steps of uniformly random actions before learning starts.
    pub learning_starts: u64,
    /// Gradient updates per environment step once learning.
    pub updates_per_step: u32,
    /// SAC hyper-parameters.
    pub sac: SacConfig,
    /// Deterministic evaluation every this many steps (0: only at the end).
    pub eval_every: u64,
    /// Episodes per periodic evaluation.
    pub eval_episodes: usize,
    /// Episodes of the final evaluation.
    pub final_eval_episodes: usize,
    /// Checkpoint at the first episode boundary after every this many steps.
    pub checkpoint_every: u64,
    /// Losses and SPS are logged every this many steps.
    pub log_every: u64,
}

impl TrainConfig {
    /// The defaults for `env` (see `docs/train.md` for the reasons).
    pub fn new(env: &str, arch: Arch, steps: u64, seed: u64) -> Self {
        TrainConfig {
            env: env.to_owned(),
            arch,
            critic: Arch::Mlp,
            steps,
            seed,
            width: 64,
            aggregation: Aggregation::Sum,
            actor_hidden: vec![256, 256],
            critic_hidden: vec![256, 256],
            buffer_size: 1_000_000,
            learning_starts: 5_000,
            updates_per_step: 1,
            sac: SacConfig::default(),
            eval_every: 10_000,
            eval_episodes: 5,
            final_eval_episodes: 10,
            checkpoint_every: 25_000,
            log_every: 1_000,
        }
    }
}

/// Why a run could not start or continue.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// The output directory holds a run and neither `--resume` nor `--force` was given.
    #[error("{0} already holds a run; pass --resume to continue it or --force to replace it")]
    Exists(PathBuf),
    /// `--resume` without a checkpoint.
    #[error("{path}: no checkpoint to resume from ({why})")]
    NoCheckpoint {
        /// Expected checkpoint path.
        path: PathBuf,
        /// What was missing.
        why: String,
    },
    /// The checkpoint is damaged or from another format version.
    #[error("{path}: corrupt checkpoint: {why}")]
    Corrupt {
        /// Checkpoint path.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The checkpoint belongs to a different configuration.
    #[error("checkpoint was written with a different configuration ({0}); only --steps may change on --resume")]
    Mismatch(String),
    /// A hyper-parameter is out of range.
    #[error("invalid configuration: {0}")]
    Invalid(String),
    /// Environment error.
    #[error(transparent)]
    Env(#[from] gnrel_models::Error),
    /// Blob export error.
    #[error(transparent)]
    Export(#[from] gnrel_exporter::ExportError),
    /// File system error.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

impl TrainError {
    /// True for errors in what the user gave (exit status 2), false for failures while running.
    pub fn is_bad_input(&self) -> bool {
        !matches!(self, TrainError::Io { .. } | TrainError::Export(_))
    }
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |error| TrainError::Io { path: path.to_owned(), error }
}

/// SplitMix64 finaliser: independent-looking seeds from `(seed, stream, index)`.
pub fn mix(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
const STREAM_TRAIN: u64 = 1;
const STREAM_EVAL: u64 = 2;

/// The GN spec of `graph` for an actor (inputs: the observation) or, with `with_actions`, a
/// critic (inputs: observation ⊕ action; each action element is one more feature of the edge
/// whose child body holds the actuated joint).
pub fn gn_spec(graph: &RobotGraph, width: usize, aggregation: Aggregation, heads: Vec<usize>, with_actions: bool) -> GnSpec {
    let t = GraphTables::from_graph(graph);
    let ne = t.edges();
    let per_edge: Vec<usize> =
        (0..ne).map(|k| graph.actions.iter().filter(|a| edge_of_component(&t, a.component) == Some(k)).count()).collect();
    let extra = if with_actions { per_edge.iter().copied().max().unwrap_or(0) } else { 0 };
    let ein = t.edge_in + extra;
    let remap = |s: usize| if s < ne * t.edge_in { (s / t.edge_in) * ein + s % t.edge_in } else { s - ne * t.edge_in + ne * ein };
    let mut slot: Vec<usize> = t.obs_slot.iter().map(|&s| remap(usize::from(s))).collect();
    if with_actions {
        let mut used = vec![0; ne];
        for a in &graph.actions {
            // Every actuated joint sits on an edge (its body's link to the parent).
            let k = edge_of_component(&t, a.component).unwrap_or(0);
            slot.push(k * ein + t.edge_in + used[k]);
            used[k] += 1;
        }
    }
    GnSpec {
        nodes: t.nodes,
        senders: t.senders.iter().map(|&s| usize::from(s)).collect(),
        receivers: t.receivers.iter().map(|&s| usize::from(s)).collect(),
        edge_in: ein,
        node_in: t.node_in,
        width,
        heads,
        aggregation,
        slot,
    }
}

/// Component `c` is body `c + 1`; its edge is the one it receives.
fn edge_of_component(t: &GraphTables, c: usize) -> Option<usize> {
    t.receivers.iter().position(|&r| usize::from(r) == c + 1)
}

/// Builds the learner of `cfg` for `env`.
pub fn learner(cfg: &TrainConfig, env: &Env, rng: &mut impl Rng) -> Sac {
    let g = env.graph();
    let (od, ad) = (env.obs_dim(), env.action_dim());
    let actor = match cfg.arch {
        Arch::Gn => Net::Gn(Gn::new(gn_spec(g, cfg.width, cfg.aggregation, vec![ad, ad], false))),
        Arch::Mlp => Net::Mlp(Mlp::new(od, &cfg.actor_hidden, 2 * ad)),
    };
    let critic = match cfg.critic {
        Arch::Gn => Net::Gn(Gn::new(gn_spec(g, cfg.width, cfg.aggregation, vec![1], true))),
        Arch::Mlp => Net::Mlp(Mlp::new(od + ad, &cfg.critic_hidden, 1)),
    };
    let ctrl: Vec<[f32; 2]> = g.actions.iter().map(|a| [a.ctrl_range[0] as f32, a.ctrl_range[1] as f32]).collect();
    Sac::new(cfg.sac.clone(), actor, critic, &ctrl, rng)
}

/// `cfg` as JSON with its f32 fields in their shortest form (0.99, not 0.9900000095367432).
pub fn config_value(cfg: &TrainConfig) -> Value {
    serde_json::to_string(cfg).ok().and_then(|s| serde_json::from_str(&s).ok()).unwrap_or(Value::Null)
}

/// The learner a fresh run of `cfg` starts from (initialised from the run's seed).
pub fn initial_learner(cfg: &TrainConfig, env: &Env) -> Sac {
    learner(cfg, env, &mut Pcg64::seed_from_u64(mix(cfg.seed, 0, 0)))
}

/// The default ε-rule stabiliser written into trained blobs. Trained networks have hidden
/// units with pre-activations near zero, where `x·w / (z + ε)` amplifies f32 rounding: measured
/// on the shipped Walker2d policy (1000 steps, every 5th), the runtime's relevance differs from
/// the f64 host model's by 2.1e-4 × max |R| at ε = 1e-6, 7.2e-5 at 1e-4 and 3.9e-5 at 1e-2.
/// 1e-2 is still small against the units' typical |z| of 0.1–10.
pub const TRAINED_EPSILON: f32 = 1e-2;

/// The actor of a GN learner as blob weights.
pub fn policy_weights(cfg: &TrainConfig, sac: &Sac, graph: &RobotGraph, params: &[f32]) -> Option<PolicyWeights> {
    let Net::Gn(gn) = &sac.actor else { return None };
    let layers: [Vec<f32>; 8] = std::array::from_fn(|l| gn.layers[l].values(params).to_vec());
    let aggregation = match cfg.aggregation {
        Aggregation::Sum => gnrel_runtime::Aggregation::Sum,
        Aggregation::Mean => gnrel_runtime::Aggregation::Mean,
        Aggregation::Max => gnrel_runtime::Aggregation::Max,
    };
    let mut tables = GraphTables::from_graph(graph);
    tables.epsilon = TRAINED_EPSILON;
    Some(PolicyWeights { tables, width: cfg.width, aggregation, layers })
}

/// Everything a resumed run needs (see the module docs).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainState {
    /// The run's configuration.
    pub config: TrainConfig,
    /// The learner.
    pub sac: Sac,
    /// The replay buffer.
    pub replay: Replay,
    /// Generator of exploration actions.
    pub rng_act: Pcg64,
    /// Generator of minibatches and reparameterisation noise.
    pub rng_update: Pcg64,
    /// Next environment step to take.
    pub step: u64,
    /// Episodes finished.
    pub episode: u64,
    /// Evaluations done.
    pub evals: u64,
    /// Bytes of `curve.jsonl` written up to this state.
    pub curve_bytes: u64,
    /// Best periodic evaluation: (step, mean return, actor parameters).
    pub best: Option<(u64, f64, Vec<f32>)>,
    /// (step, mean, std) of every evaluation.
    pub eval_history: Vec<(u64, f64, f64)>,
    /// (step, return) of every training episode.
    pub episode_history: Vec<(u64, f64)>,
    /// Seconds of training before this state (across resumptions).
    pub seconds: f64,
    /// The first step at which an episode end writes a checkpoint.
    pub next_checkpoint: u64,
    /// Loss sums since the last loss line, and their count (the line averages them).
    pub loss_sum: [f64; 8],
    /// See `loss_sum`.
    pub loss_n: u64,
    /// Diverged simulations so far.
    pub diverged: u64,
}

const MAGIC: &[u8; 4] = b"GNCK";
/// Checkpoint format version (bump on any change of [`TrainState`]).
pub const CHECKPOINT_VERSION: u32 = 1;

/// Writes `state` to `path` atomically (temporary file, fsync, rename).
pub fn save_checkpoint(path: &Path, state: &TrainState) -> Result<(), TrainError> {
    let payload = postcard::to_stdvec(state).map_err(|e| TrainError::Invalid(format!("checkpoint encoding: {e}")))?;
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::File::create(&tmp).map_err(io(&tmp))?;
    let mut head = Vec::with_capacity(20);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    head.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    head.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    f.write_all(&head).and_then(|()| f.write_all(&payload)).and_then(|()| f.sync_all()).map_err(io(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io(path))?;
    if let Some(dir) = path.parent() {
        // Make the rename durable.
        let _ = std::fs::File::open(dir).and_then(|d| d.sync_all());
    }
    Ok(())
}

/// Reads and verifies a checkpoint.
pub fn load_checkpoint(path: &Path) -> Result<TrainState, TrainError> {
    let bytes = std::fs::read(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => TrainError::NoCheckpoint { path: path.to_owned(), why: "file not found".into() },
        _ => TrainError::Io { path: path.to_owned(), error: e },
    })?;
    let corrupt = |why: String| TrainError::Corrupt { path: path.to_owned(), why };
    if bytes.len() < 20 || &bytes[..4] != MAGIC {
        return Err(corrupt("not a gnrel checkpoint (bad magic or shorter than its header)".into()));
    }
    let u32_at = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let version = u32_at(4);
    if version != CHECKPOINT_VERSION {
        return Err(corrupt(format!("format version {version}, this build reads version {CHECKPOINT_VERSION}")));
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[8..16]);
    let len = u64::from_le_bytes(len8);
    let crc = u32_at(16);
    let payload = &bytes[20..];
    if payload.len() as u64 != len {
        return Err(corrupt(format!("payload is {} bytes, header says {len} (truncated?)", payload.len())));
    }
    let actual = crc32fast::hash(payload);
    if actual != crc {
        return Err(corrupt(format!("CRC-32 {actual:08x}, header says {crc:08x}")));
    }
    let mut state: TrainState = postcard::from_bytes(payload).map_err(|e| corrupt(format!("decoding: {e}")))?;
    state.sac.rebuild();
    Ok(state)
}

/// What the loop reports to its caller (the CLI draws the progress bar).
pub trait Progress {
    /// Called after every environment step.
    fn step(&mut self, step: u64, total: u64, sps: f64, recent_return: Option<f64>);
    /// A line worth showing (evaluations, checkpoints).
    fn line(&mut self, text: &str);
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

/// Mean and (population) standard deviation; (0, 0) for no values.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    (mean, (v.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt())
}

/// Mean return of `episodes` deterministic (mean-action) episodes; episode `k` of
/// evaluation `index` is seeded from `(seed, index, k)`.
pub fn evaluate(sac: &mut Sac, robot: Robot, seed: u64, index: u64, episodes: usize) -> Result<(f64, f64, Vec<f64>), TrainError> {
    let mut env = Env::new(robot, 0)?;
    let mut returns = Vec::with_capacity(episodes);
    for k in 0..episodes {
        env.reseed(mix(seed, STREAM_EVAL + (index << 8), k as u64));
        let mut obs: Vec<f32> = env.reset().iter().map(|&x| x as f32).collect();
        let mut ret = 0.0;
        loop {
            let a: Vec<f64> = sac.act_deterministic(&obs).iter().map(|&x| f64::from(x)).collect();
            let st = match env.step(&a) {
                Ok(st) => st,
                Err(gnrel_models::Error::Diverged { .. }) => break,
                Err(e) => return Err(e.into()),
            };
            ret += st.reward;
            obs = st.obs.iter().map(|&x| x as f32).collect();
            if st.terminated || st.truncated {
                break;
            }
        }
        returns.push(ret);
    }
    let (mean, std) = mean_std(&returns);
    Ok((mean, std, returns))
}

struct Curve {
    file: std::fs::File,
    path: PathBuf,
    bytes: u64,
}

impl Curve {
    fn log(&mut self, step: u64, metrics: &[(&str, f64)]) -> Result<(), TrainError> {
        let mut m = Map::new();
        m.insert("step".into(), json!(step));
        for (k, v) in metrics {
            m.insert((*k).into(), if v.is_finite() { json!(v) } else { Value::Null });
        }
        let line = format!("{}\n", Value::Object(m));
        self.file.write_all(line.as_bytes()).map_err(io(&self.path))?;
        self.bytes += line.len() as u64;
        Ok(())
    }
}

fn check(cfg: &TrainConfig) -> Result<Robot, TrainError> {
    let robot = Robot::from_name(&cfg.env)?.require_env()?;
    let bad = |m: String| Err(TrainError::Invalid(m));
    if cfg.steps == 0 {
        return bad("--steps must be at least 1".into());
    }
    if cfg.sac.batch == 0 || cfg.width == 0 || cfg.buffer_size == 0 || cfg.eval_episodes == 0 || cfg.log_every == 0 {
        return bad("--batch-size, --width, --buffer-size, --eval-episodes and --log-every must be at least 1".into());
    }
    if !(0.0..=1.0).contains(&cfg.sac.tau) || !(0.0..=1.0).contains(&cfg.sac.gamma) {
        return bad(format!("--tau {} and --gamma {} must lie in [0, 1]", cfg.sac.tau, cfg.sac.gamma));
    }
    if cfg.sac.alpha <= 0.0 || !cfg.sac.alpha.is_finite() {
        return bad(format!("--alpha {} must be positive", cfg.sac.alpha));
    }
    for (name, lr) in [("--actor-lr", cfg.sac.actor_lr), ("--critic-lr", cfg.sac.critic_lr), ("--alpha-lr", cfg.sac.alpha_lr)] {
        if lr <= 0.0 || !lr.is_finite() {
            return bad(format!("{name} {lr} must be positive"));
        }
    }
    if cfg.actor_hidden.is_empty() || cfg.critic_hidden.is_empty() || cfg.actor_hidden.contains(&0) || cfg.critic_hidden.contains(&0) {
        return bad("hidden layer lists need at least one layer, each at least 1 wide".into());
    }
    Ok(robot)
}

fn differences(a: &TrainConfig, b: &TrainConfig) -> Vec<String> {
    let (Ok(Value::Object(a)), Ok(Value::Object(b))) = (serde_json::to_value(a), serde_json::to_value(b)) else { return vec![] };
    a.iter()
        .filter(|(k, v)| k.as_str() != "steps" && b.get(k.as_str()) != Some(v))
        .map(|(k, v)| format!("{k}: checkpoint {v}, given {}", b.get(k.as_str()).unwrap_or(&Value::Null)))
        .collect()
}

/// Runs (or resumes) training into `out`; returns the final summary (also `summary.json`).
pub fn train(cfg: &TrainConfig, out: &Path, start: Start, progress: &mut dyn Progress) -> Result<Value, TrainError> {
    let robot = check(cfg)?;
    let ckpt = out.join("checkpoint.bin");
    let curve_path = out.join("curve.jsonl");
    let holds_run = out.join("config.json").exists() || ckpt.exists() || curve_path.exists();
    let mut state = match start {
        Start::Resume => {
            if !ckpt.exists() {
                return Err(TrainError::NoCheckpoint {
                    path: ckpt,
                    why: "the run has not reached its first checkpoint, or --out is wrong".into(),
                });
            }
            let mut s = load_checkpoint(&ckpt)?;
            let diff = differences(&s.config, cfg);
            if !diff.is_empty() {
                return Err(TrainError::Mismatch(diff.join("; ")));
            }
            s.config.steps = cfg.steps;
            s
        }
        Start::Fresh | Start::Force => {
            if holds_run && start == Start::Fresh {
                return Err(TrainError::Exists(out.to_owned()));
            }
            if holds_run {
                for f in [
                    "checkpoint.bin",
                    "checkpoint.tmp",
                    "curve.jsonl",
                    "curve.png",
                    "config.json",
                    "policy.gnrl",
                    "best.gnrl",
                    "summary.json",
                ] {
                    let p = out.join(f);
                    if p.exists() {
                        std::fs::remove_file(&p).map_err(io(&p))?;
                    }
                }
            }
            std::fs::create_dir_all(out).map_err(io(out))?;
            let env = Env::new(robot, 0)?;
            let sac = initial_learner(cfg, &env);
            let replay = Replay::new(cfg.buffer_size, env.obs_dim(), env.action_dim());
            let config_json = serde_json::to_string_pretty(&json!({
                "config": config_value(cfg),
                "actor_params": sac.actor_p.len(),
                "critic_params": sac.q_p[0].len(),
                "target_entropy": sac.target_entropy(),
            }))
            .unwrap_or_default();
            let p = out.join("config.json");
            std::fs::write(&p, config_json + "\n").map_err(io(&p))?;
            TrainState {
                config: cfg.clone(),
                sac,
                replay,
                rng_act: Pcg64::seed_from_u64(mix(cfg.seed, 0, 1)),
                rng_update: Pcg64::seed_from_u64(mix(cfg.seed, 0, 2)),
                step: 0,
                episode: 0,
                evals: 0,
                curve_bytes: 0,
                best: None,
                eval_history: vec![],
                episode_history: vec![],
                seconds: 0.0,
                next_checkpoint: cfg.checkpoint_every,
                loss_sum: [0.0; 8],
                loss_n: 0,
                diverged: 0,
            }
        }
    };
    let cfg = state.config.clone();

    let file = std::fs::OpenOptions::new().create(true).write(true).truncate(false).open(&curve_path).map_err(io(&curve_path))?;
    file.set_len(state.curve_bytes).map_err(io(&curve_path))?;
    let mut file = file;
    std::io::Seek::seek(&mut file, std::io::SeekFrom::End(0)).map_err(io(&curve_path))?;
    let mut curve = Curve { file, path: curve_path.clone(), bytes: state.curve_bytes };

    let mut env = Env::new(robot, 0)?;
    let graph = env.graph().clone();
    let ctrl: Vec<[f64; 2]> = graph.actions.iter().map(|a| a.ctrl_range).collect();
    env.reseed(mix(cfg.seed, STREAM_TRAIN, state.episode));
    let mut obs: Vec<f32> = env.reset().iter().map(|&x| x as f32).collect();
    let (mut ep_return, mut ep_len) = (0.0f64, 0u64);
    let mut batch = Batch::default();
    let t0 = Instant::now();
    let seconds0 = state.seconds;
    let mut window = (Instant::now(), state.step);
    let mut sps = 0.0;
    let mut recent: std::collections::VecDeque<f64> = state.episode_history.iter().rev().take(10).map(|e| e.1).collect();

    while state.step < cfg.steps {
        let step = state.step;
        let action: Vec<f32> = if step < cfg.learning_starts {
            ctrl.iter().map(|[lo, hi]| state.rng_act.random_range(*lo as f32..=*hi as f32)).collect()
        } else {
            state.sac.act_stochastic(&obs, &mut state.rng_act)
        };
        let a64: Vec<f64> = action.iter().map(|&x| f64::from(x)).collect();
        let done = match env.step(&a64) {
            Ok(st) => {
                let next: Vec<f32> = st.obs.iter().map(|&x| x as f32).collect();
                // Only termination stops bootstrapping; a time-limit truncation is stored as
                // non-terminal so that its target bootstraps from s'.
                state.replay.push(&obs, &action, st.reward as f32, &next, st.terminated);
                ep_return += st.reward;
                ep_len += 1;
                obs = next;
                st.terminated || st.truncated
            }
            Err(gnrel_models::Error::Diverged { .. }) => {
                // Not stored: the transition has no valid next state. The episode restarts.
                state.diverged += 1;
                true
            }
            Err(e) => return Err(e.into()),
        };

        if step >= cfg.learning_starts {
            for _ in 0..cfg.updates_per_step {
                state.replay.sample(cfg.sac.batch, &mut state.rng_update, &mut batch);
                let l = state.sac.update(&batch, &mut state.rng_update);
                for (acc, v) in
                    state.loss_sum.iter_mut().zip([l.qf1, l.qf2, l.qf1_values, l.qf2_values, l.actor, l.alpha, l.alpha_loss, l.log_pi])
                {
                    *acc += f64::from(v);
                }
                state.loss_n += 1;
            }
        }
        state.step += 1;
        let now = state.step;

        if now % cfg.log_every == 0 {
            let dt = window.0.elapsed().as_secs_f64();
            sps = (now - window.1) as f64 / dt.max(1e-9);
            window = (Instant::now(), now);
            let mut m: Vec<(&str, f64)> = vec![("charts/SPS", sps)];
            if state.loss_n > 0 {
                let n = state.loss_n as f64;
                let names = [
                    "losses/qf1",
                    "losses/qf2",
                    "losses/qf1_values",
                    "losses/qf2_values",
                    "losses/actor",
                    "losses/alpha",
                    "losses/alpha_loss",
                    "losses/log_pi",
                ];
                m.extend(names.iter().zip(state.loss_sum).map(|(k, s)| (*k, s / n)));
                m.push(("losses/updates", state.sac.updates as f64));
            }
            if state.diverged > 0 {
                m.push(("env/diverged", state.diverged as f64));
            }
            curve.log(now, &m)?;
            state.loss_sum = [0.0; 8];
            state.loss_n = 0;
        }
        if cfg.eval_every > 0 && now % cfg.eval_every == 0 && now < cfg.steps {
            let (mean, std, _) = evaluate(&mut state.sac, robot, cfg.seed, state.evals, cfg.eval_episodes)?;
            state.evals += 1;
            state.eval_history.push((now, mean, std));
            curve.log(now, &[("eval/return_mean", mean), ("eval/return_std", std)])?;
            if state.best.as_ref().is_none_or(|b| mean > b.1) {
                state.best = Some((now, mean, state.sac.actor_p.clone()));
            }
            plot_curve(out, &cfg, &state);
            progress.line(&format!("step {now}: deterministic evaluation {mean:.1} ± {std:.1} over {} episodes", cfg.eval_episodes));
        }
        if done {
            curve.log(now, &[("charts/episodic_return", ep_return), ("charts/episodic_length", ep_len as f64)])?;
            state.episode_history.push((now, ep_return));
            recent.push_front(ep_return);
            recent.truncate(10);
            state.episode += 1;
            env.reseed(mix(cfg.seed, STREAM_TRAIN, state.episode));
            obs = env.reset().iter().map(|&x| x as f32).collect();
            (ep_return, ep_len) = (0.0, 0);
            let due = cfg.checkpoint_every > 0 && now >= state.next_checkpoint;
            if due {
                state.next_checkpoint = (now / cfg.checkpoint_every.max(1) + 1) * cfg.checkpoint_every.max(1);
                state.seconds = seconds0 + t0.elapsed().as_secs_f64();
                state.curve_bytes = curve.bytes;
                curve.file.sync_data().map_err(io(&curve_path))?;
                save_checkpoint(&ckpt, &state)?;
                progress.line(&format!("step {now}: checkpoint written"));
            }
        }
        let rr = (!recent.is_empty()).then(|| recent.iter().sum::<f64>() / recent.len() as f64);
        progress.step(now, cfg.steps, sps, rr);
    }

    // The final state, saved before the final evaluation's lines so that extending the run
    // (`--resume --steps M`) drops them. If the run ended mid-episode, the extension starts a
    // new episode (the partial one never produced a curve line).
    state.seconds = seconds0 + t0.elapsed().as_secs_f64();
    state.curve_bytes = curve.bytes;
    curve.file.sync_data().map_err(io(&curve_path))?;
    save_checkpoint(&ckpt, &state)?;
    let (mean, std, returns) = evaluate(&mut state.sac, robot, cfg.seed, u64::MAX >> 8, cfg.final_eval_episodes)?;
    curve.log(state.step, &[("eval/final_return_mean", mean), ("eval/final_return_std", std)])?;
    plot_curve(out, &cfg, &state);
    let mut best_json = Value::Null;
    if let Some(w) = policy_weights(&cfg, &state.sac, &graph, &state.sac.actor_p) {
        let p = out.join("policy.gnrl");
        std::fs::write(&p, w.to_blob()?).map_err(io(&p))?;
        if let Some((bstep, bmean, params)) = &state.best
            && let Some(bw) = policy_weights(&cfg, &state.sac, &graph, params)
        {
            let p = out.join("best.gnrl");
            std::fs::write(&p, bw.to_blob()?).map_err(io(&p))?;
            best_json = json!({"step": bstep, "eval_return_mean": bmean, "file": "best.gnrl"});
        }
    }
    let summary = json!({
        "env": robot.id(),
        "arch": cfg.arch,
        "critic": cfg.critic,
        "steps": state.step,
        "seed": cfg.seed,
        "updates": state.sac.updates,
        "final_eval": {"episodes": returns.len(), "return_mean": mean, "return_std": std, "returns": returns},
        "best_periodic_eval": best_json,
        "train_seconds": state.seconds,
        "steps_per_second": state.step as f64 / state.seconds.max(1e-9),
    });
    let p = out.join("summary.json");
    std::fs::write(&p, serde_json::to_string_pretty(&summary).unwrap_or_default() + "\n").map_err(io(&p))?;
    Ok(summary)
}

/// Writes `curve.png` (training episodes and evaluations); a plotting failure is not fatal.
fn plot_curve(out: &Path, cfg: &TrainConfig, state: &TrainState) {
    let env = Robot::from_name(&cfg.env).map_or(cfg.env.as_str(), |r| r.id());
    let arch = match cfg.arch {
        Arch::Gn => format!("GN actor (width {})", cfg.width),
        Arch::Mlp => format!("MLP actor {:?}", cfg.actor_hidden),
    };
    let _ = crate::plot::learning_curve(
        &out.join("curve.png"),
        &format!("{env}, SAC, {arch}, seed {}", cfg.seed),
        &state.episode_history,
        &state.eval_history,
        cfg.steps,
    );
}
