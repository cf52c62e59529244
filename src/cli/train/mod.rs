//! `gnrel train --env half-cheetah --arch gn --steps N --seed S --out runs/NAME`: Soft
//! Actor-Critic on a MuJoCo robot. Every hyper-parameter is a flag (defaults: CleanRL /
//! Stable-Baselines3, see `docs/train.md`); the run directory's files are described in
//! `trainer/src/run.rs`; defaults come from `TrainConfig::default`. `--resume` continues from the last checkpoint (also after `kill -9`),
//! `--force` replaces an existing run; without either an existing run is never touched.
use super::shared::{bad_input, print_stdout, robot_arg};
use anyhow::Result;
use gnrel_models::robot::Robot;
use gnrel_trainer::config::{InitFrom, InitKind, Layers};
use gnrel_trainer::run::Start;
use gnrel_trainer::{Aggregation, Arch, TrainConfig};
use std::path::PathBuf;

fn arch(s: &str) -> Result<Arch, String> {
    Arch::from_name(s).ok_or_else(|| format!("unknown architecture {s:?}; valid: gn, mlp"))
}

fn aggregation(s: &str) -> Result<Aggregation, String> {
    Aggregation::from_name(s).ok_or_else(|| format!("unknown aggregation {s:?}; valid: sum, mean, max"))
}

/// The one source of every default: [`TrainConfig::default`].
fn d() -> TrainConfig {
    TrainConfig::default()
}

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Environment (half-cheetah, walker2d, hopper, ant, swimmer, fetch-reach, or the
    /// gymnasium id); or give the robot with --robot FILE.
    #[arg(long)]
    env: Option<String>,
    /// Actor architecture: gn (the thesis's graph network) or mlp.
    #[arg(long, default_value = d().arch.name(), value_parser = arch)]
    arch: Arch,
    /// Critic architecture: mlp (default, chosen by measurement: docs/train.md) or gn.
    #[arg(long, default_value = d().critic.name(), value_parser = arch)]
    critic: Arch,
    /// Environment steps.
    #[arg(long)]
    steps: u64,
    /// Seed of everything (initialisation, exploration, minibatches, reset noise).
    #[arg(long, default_value_t = d().seed)]
    seed: u64,
    /// Run directory.
    #[arg(long)]
    out: PathBuf,
    /// Continue the run in --out from its last checkpoint.
    #[arg(long, conflicts_with = "force")]
    resume: bool,
    /// Replace whatever run --out holds.
    #[arg(long)]
    force: bool,
    /// GN hidden width.
    #[arg(long, default_value_t = d().width)]
    width: usize,
    /// GN aggregation: sum, mean or max.
    #[arg(long, default_value = d().aggregation.name(), value_parser = aggregation)]
    aggregation: Aggregation,
    /// MLP actor hidden layers.
    #[arg(long, default_value_t = Layers(d().actor_hidden), value_parser = str::parse::<Layers>)]
    actor_hidden: Layers,
    /// MLP critic hidden layers.
    #[arg(long, default_value_t = Layers(d().critic_hidden), value_parser = str::parse::<Layers>)]
    critic_hidden: Layers,
    /// Replay buffer capacity (transitions).
    #[arg(long, default_value_t = d().buffer_size)]
    buffer_size: usize,
    /// Steps of uniformly random actions before the first update.
    #[arg(long, default_value_t = d().learning_starts)]
    learning_starts: u64,
    /// Gradient updates per environment step.
    #[arg(long, default_value_t = d().updates_per_step)]
    updates_per_step: u32,
    /// Minibatch size.
    #[arg(long, default_value_t = d().sac.batch)]
    batch_size: usize,
    /// Discount γ.
    #[arg(long, default_value_t = d().sac.gamma)]
    gamma: f32,
    /// Target smoothing τ.
    #[arg(long, default_value_t = d().sac.tau)]
    tau: f32,
    /// Actor learning rate.
    #[arg(long, default_value_t = d().sac.actor_lr)]
    actor_lr: f32,
    /// Critic learning rate.
    #[arg(long, default_value_t = d().sac.critic_lr)]
    critic_lr: f32,
    /// Temperature learning rate.
    #[arg(long, default_value_t = d().sac.alpha_lr)]
    alpha_lr: f32,
    /// Initial (or, with --no-autotune, fixed) entropy temperature α.
    #[arg(long, default_value_t = d().sac.alpha)]
    alpha: f32,
    /// Keep α fixed instead of tuning it towards the target entropy.
    #[arg(long)]
    no_autotune: bool,
    /// Target entropy (default −|A|).
    #[arg(long)]
    target_entropy: Option<f32>,
    /// Deterministic evaluation every this many steps (0: only the final one).
    #[arg(long, default_value_t = d().eval_every)]
    eval_every: u64,
    /// Episodes per periodic evaluation.
    #[arg(long, default_value_t = d().eval_episodes)]
    eval_episodes: usize,
    /// Episodes of the final evaluation.
    #[arg(long, default_value_t = d().final_eval_episodes)]
    final_eval_episodes: usize,
    /// Checkpoint at the first episode end after every this many steps.
    #[arg(long, default_value_t = d().checkpoint_every)]
    checkpoint_every: u64,
    /// Losses and steps/s are logged every this many steps.
    #[arg(long, default_value_t = d().log_every)]
    log_every: u64,
    /// Threads per SAC update: 2 runs the twin critics side by side, 1 keeps the run on one
    /// core (for studies that run a job per core). Results are bit-identical either way.
    /// Default: 2 where the machine has two cores or more, else 1.
    #[arg(long, value_parser = gnrel_analysis::par::parse_threads)]
    threads: Option<usize>,
    /// Train (and evaluate) under a fault, written as `gnrel eval --fault` takes it:
    /// `sensor:NAME[:occluded|stuck|noisy=σ|bias=b]`, `actuator:NAME[:blocked|weak=k|stuck]`.
    #[arg(long, value_name = "SPEC")]
    fault: Option<String>,
    /// Start from a trained policy (`.gnrl`: the actor) or a run's `checkpoint.bin` (actor,
    /// critics, targets, temperature) instead of the seeded initialisation: fine-tuning. The
    /// warm-up steps then act with that actor. Measured: from a blob alone (fresh critics) the
    /// actor update soon collapses the policy; a checkpoint keeps it (tools/study/README.md).
    #[arg(long, value_name = "BLOB_OR_CHECKPOINT")]
    init_from: Option<PathBuf>,
    /// For noisy and biased sensor faults: the policy whose fault-free episodes give each
    /// feature's nominal spread (default: the --init-from blob).
    #[arg(long, value_name = "BLOB")]
    spread_from: Option<PathBuf>,
    /// The first N updates train the critics only. Default: 10000 with `--init-from` a blob
    /// (its critics start untrained), else 0.
    #[arg(long, value_name = "N")]
    critic_warmup: Option<u64>,
}

/// Critic-only updates before a run that starts from a blob moves its actor.
const BLOB_CRITIC_WARMUP: u64 = 10_000;

mod progress;

/// The run's configuration from the flags (defaults: `TrainConfig`'s) and its robot.
fn config(a: &Args, given: Option<&Robot>) -> Result<(TrainConfig, Robot)> {
    // A robot file's run names it by path and digest (`Robot::config_name`), so that --resume
    // and `gnrel export` read the same file or refuse.
    let Some(robot) = robot_arg(a.env.as_deref(), given)? else { bad_input!("--env NAME or --robot FILE is required") };
    let env = match &a.env {
        Some(e) if robot.file_sha256().is_none() => e.clone(),
        _ => robot.config_name(),
    };
    let mut cfg = TrainConfig::new(&env, a.arch, a.steps, a.seed);
    cfg.critic = a.critic;
    cfg.width = a.width;
    cfg.aggregation = a.aggregation;
    cfg.actor_hidden = a.actor_hidden.0.clone();
    cfg.critic_hidden = a.critic_hidden.0.clone();
    cfg.buffer_size = a.buffer_size;
    cfg.learning_starts = a.learning_starts;
    cfg.updates_per_step = a.updates_per_step;
    cfg.sac.batch = a.batch_size;
    cfg.sac.gamma = a.gamma;
    cfg.sac.tau = a.tau;
    cfg.sac.actor_lr = a.actor_lr;
    cfg.sac.critic_lr = a.critic_lr;
    cfg.sac.alpha_lr = a.alpha_lr;
    cfg.sac.alpha = a.alpha;
    cfg.sac.autotune = !a.no_autotune;
    cfg.sac.target_entropy = a.target_entropy;
    cfg.eval_every = a.eval_every;
    cfg.eval_episodes = a.eval_episodes;
    cfg.final_eval_episodes = a.final_eval_episodes;
    cfg.checkpoint_every = a.checkpoint_every;
    cfg.log_every = a.log_every;
    cfg.threads = a.threads.unwrap_or(cfg.threads);
    cfg.fault = a.fault.clone();
    cfg.init_from = a.init_from.as_deref().map(InitFrom::read).transpose()?;
    let from_blob = cfg.init_from.as_ref().is_some_and(|i| i.kind == InitKind::Blob);
    cfg.critic_warmup = a.critic_warmup.unwrap_or(if from_blob { BLOB_CRITIC_WARMUP } else { 0 });
    let blob_init = cfg.init_from.as_ref().filter(|i| i.kind == InitKind::Blob).map(|i| PathBuf::from(&i.path));
    let spread_from = a.spread_from.clone().or(blob_init);
    cfg.fault_spread = gnrel_trainer::init::fault_spread(a.fault.as_deref(), spread_from.as_deref(), cfg.seed, &robot, given)?;
    Ok((cfg, robot))
}

/// Whether the user gave the flags of `config.json`'s `key` (`sac`: any SAC setting).
fn given(matches: Option<&clap::ArgMatches>, key: &str) -> bool {
    let flags: &[&str] = match key {
        "sac" => &["batch_size", "gamma", "tau", "actor_lr", "critic_lr", "alpha_lr", "alpha", "no_autotune", "target_entropy"],
        "fault_spread" => &["fault", "spread_from"],
        "critic_warmup" => &["critic_warmup", "init_from"],
        other => &[other],
    };
    let explicit = |id: &&str| matches.and_then(|m| m.value_source(id)).is_some_and(|s| s == clap::parser::ValueSource::CommandLine);
    key == "env" || flags.iter().any(explicit)
}

pub fn run(a: Args, given_robot: Option<&Robot>, matches: Option<&clap::ArgMatches>) -> Result<()> {
    let (mut cfg, robot) = config(&a, given_robot)?;
    // A resumed run keeps its recorded settings: only the flags given anew can differ.
    if a.resume && a.out.join("config.json").is_file() {
        cfg = cfg.resumed_from(&gnrel_trainer::run::recorded_config(&a.out)?, |k| given(matches, k))?;
    }
    if cfg.steps <= cfg.learning_starts && cfg.init_from.is_none() {
        eprintln!(
            "warning: --steps {} does not pass --learning-starts {}: every step acts at random and no gradient update runs, \
             so this run will not learn (its evaluations are of the untrained actor)",
            cfg.steps, cfg.learning_starts
        );
    }
    let start = if a.resume {
        Start::Resume
    } else if a.force {
        Start::Force
    } else {
        Start::Fresh
    };
    let mut progress = progress::Bar::new(a.steps)?;
    let result = gnrel_trainer::train(&cfg, &robot, &a.out, start, &mut progress);
    progress.finish();
    let summary = result?;
    let fe = &summary.final_eval;
    print_stdout(&format!(
        "{}: {} steps in {:.0} s ({:.0} steps/s); final deterministic evaluation {:.1} ± {:.1} over {} episodes{}\nrun directory: {}\n",
        summary.env,
        summary.steps,
        summary.train_seconds,
        summary.steps_per_second,
        fe.return_mean,
        fe.return_std,
        fe.episodes,
        fe.success_text(),
        a.out.display()
    ))
}
