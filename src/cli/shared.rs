//! Plumbing the subcommands share (no subcommand imports another): bad-input errors, stdout,
//! policy files, the engine choice, the relevance rule, and the returns of a blob.
use anyhow::Result;
use gnrel_models::controllers::{HostPolicy, HostRuntime, max_blob_bytes};
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::fault::{FaultyEnv, Injection};
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{Controller, run_episode};
use gnrel_reference::GnPolicy;
use gnrel_runtime::Rule;
use std::path::{Path, PathBuf};

/// A command-line value that cannot be used (exit status 2), with what is accepted.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Returns early with a [`BadInput`] error.
macro_rules! bad_input {
    ($($t:tt)*) => { return Err($crate::cli::shared::BadInput(format!($($t)*)).into()) };
}
pub(crate) use bad_input;

/// Writes `text` to stdout; a closed pipe (`gnrel graph … | head`) is not an error.
pub fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}

/// A policy blob and the fixed-seed episodes to run it for (`eval`, `faults`).
#[derive(clap::Args, Debug)]
pub struct PolicyEpisodes {
    /// The policy blob (.gnrl).
    #[arg(long)]
    pub policy: PathBuf,
    /// Episodes to run (per condition).
    #[arg(long, default_value_t = 10)]
    pub episodes: usize,
    /// Seed of the first episode's reset noise (episode k uses seed + k).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// A report over a policy's fixed-seed episodes (`faults`, `explain`): the policy, the episodes,
/// and where the report goes.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    #[command(flatten)]
    pub runs: PolicyEpisodes,
    /// The report directory (its files are listed in the command's help).
    #[arg(long)]
    pub out: PathBuf,
    /// Replace an existing report.
    #[arg(long)]
    pub force: bool,
}

impl PolicyEpisodes {
    /// Refuses zero episodes.
    pub fn validate(&self) -> Result<()> {
        if self.episodes == 0 {
            bad_input!("--episodes must be at least 1");
        }
        Ok(())
    }
}

/// Why a blob was refused: exits with status 2 (bad input), with the runtime's message.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {error}")]
pub struct BadBlob {
    path: String,
    error: gnrel_runtime::BlobError,
}

/// A policy blob read from a file; [`PolicyFile::parse`] borrows it for the runtime.
pub struct PolicyFile {
    /// Where it was read from.
    pub path: PathBuf,
    bytes: Vec<u8>,
}

impl PolicyFile {
    /// Reads `path` (at most [`max_blob_bytes`]; a missing, oversized or non-regular file is
    /// bad input).
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = gnrel_files::read_bounded(path, max_blob_bytes(), "policy blob").map_err(|e| BadInput(e.to_string()))?;
        Ok(PolicyFile { path: path.to_owned(), bytes })
    }
    /// A blob made in memory (e.g. a random policy), named `name` in messages.
    pub fn from_bytes(name: &str, bytes: Vec<u8>) -> Self {
        PolicyFile { path: PathBuf::from(name), bytes }
    }
    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }
    /// The blob parsed by the runtime with the host's capacities; a malformed blob is a
    /// [`BadBlob`].
    pub fn parse(&self) -> Result<HostPolicy<'_>> {
        HostPolicy::parse(&self.bytes).map_err(|error| BadBlob { path: self.path.display().to_string(), error }.into())
    }
}

/// The robot a blob was exported for, checked to have an environment and the blob's sizes.
pub fn robot_of(policy: &HostPolicy<'_>, name: &str) -> Result<Robot> {
    let robot = Robot::from_name(policy.robot())?.require_env()?;
    let g = gnrel_models::RobotGraph::for_robot(robot)?;
    let d = policy.dims();
    if g.obs.len() != d.obs || g.actions.len() != d.actions {
        anyhow::bail!(
            "{name} was exported for {} with {} observations and {} actions; the environment has {} and {}",
            policy.robot(),
            d.obs,
            d.actions,
            g.obs.len(),
            g.actions.len()
        );
    }
    Ok(robot)
}

/// Which engine computes a blob's actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Engine {
    /// The no_std runtime (f32).
    Runtime,
    /// The f64 reference model built from the same blob.
    Host,
}

impl Engine {
    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Runtime => "runtime",
            Engine::Host => "host",
        }
    }
}

/// Checks a command's outputs against its inputs and each other, and against existing files
/// unless `force` (bad input when refused).
pub fn check_outputs(inputs: &[&Path], outputs: &[(&'static str, &Path)], force: bool) -> Result<()> {
    gnrel_files::check_outputs(inputs, outputs, force).map_err(|e| BadInput(e.to_string()).into())
}

/// Writes `text` to stdout; a closed pipe ends the output quietly (true: the reader is gone).
pub fn write_stdout(out: &mut impl std::io::Write, text: &[u8]) -> Result<bool> {
    match out.write_all(text) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(true),
        other => Ok(other.map(|()| false)?),
    }
}

/// The relevance rule of `--epsilon`: the blob's ε unless one is given.
pub fn epsilon_rule(epsilon: Option<f32>) -> Result<Rule> {
    match epsilon {
        None => Ok(Rule::BlobEpsilon),
        Some(e) if e.is_finite() && e > 0.0 => Ok(Rule::Epsilon(e)),
        Some(e) => bad_input!("--epsilon must be a finite number > 0, got {e}"),
    }
}

/// The ε `rule` uses with `policy` (its own unless `--epsilon` gave one).
pub fn epsilon_of(rule: Rule, policy: &HostPolicy<'_>) -> f32 {
    match rule {
        Rule::Epsilon(e) => e,
        _ => policy.epsilon(),
    }
}

/// Deterministic returns of `episodes` episodes (episode k: reset seed `seed + k`) of `policy`
/// on `engine`, with an optional fault (noisy and biased sensors in units of `spread`), each
/// with its final success (goal-conditioned tasks, else `None`). A diverged episode is an
/// error.
pub fn blob_episodes(
    policy: &HostPolicy<'_>,
    robot: Robot,
    engine: Engine,
    episodes: usize,
    seed: u64,
    fault: Option<Injection>,
    spread: &[f64],
) -> Result<Vec<(f64, Option<bool>)>> {
    let env = FaultyEnv::new(Env::new(robot, seed)?, fault).with_spread(spread.to_vec());
    match engine {
        Engine::Runtime => outcomes(env, &mut HostRuntime::new(policy.clone()), episodes, seed),
        Engine::Host => outcomes(env, &mut GnPolicy::from_runtime(policy), episodes, seed),
    }
}

fn outcomes<C: Controller>(mut env: FaultyEnv, ctl: &mut C, episodes: usize, seed: u64) -> Result<Vec<(f64, Option<bool>)>> {
    (0..episodes)
        .map(|k| {
            env.reseed(seed + k as u64);
            let ep = run_episode(&mut env, ctl, MAX_EPISODE_STEPS, |_, _| Ok::<(), anyhow::Error>(()))?;
            let success = ep.success;
            Ok((ep.into_return()?, success))
        })
        .collect()
}

pub use gnrel_trainer::evaluate::success_rate;

/// `, goal reached` / `, goal NOT reached` after an episode of a goal-conditioned task, else
/// nothing.
pub fn goal_text(success: Option<bool>) -> &'static str {
    match success {
        Some(true) => ", goal reached",
        Some(false) => ", goal NOT reached",
        None => "",
    }
}

/// Each observation feature's nominal spread: its standard deviation over `episodes`
/// fault-free episodes of `policy` on the runtime (episode k: reset seed `seed + k`), the unit
/// of noisy and biased sensor faults.
pub fn nominal_spread(policy: &HostPolicy<'_>, robot: Robot, episodes: usize, seed: u64) -> Result<Vec<f64>> {
    let mut env = FaultyEnv::new(Env::new(robot, seed)?, None);
    let mut ctl = HostRuntime::new(policy.clone());
    let mut stats = gnrel_models::rollout::Moments::default();
    for k in 0..episodes {
        env.reseed(seed + k as u64);
        run_episode(&mut env, &mut ctl, MAX_EPISODE_STEPS, |_, tr| -> Result<()> {
            stats.add(tr.obs);
            Ok(())
        })?
        .into_return()?;
    }
    Ok(stats.std())
}
