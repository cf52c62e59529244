//! Plumbing the subcommands share (no subcommand imports another): bad-input errors, stdout,
//! policy files, the engine flag, the relevance rule, outputs and progress bars.
use anyhow::Result;
use gnrel_models::episodes::Engine;
use gnrel_models::robot::Robot;
use gnrel_runtime::Rule;
use gnrel_runtime::host::{HostPolicy, max_blob_bytes};
use indicatif::{ProgressBar, ProgressStyle};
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

/// The robot `--env NAME` and `--robot FILE` (`given`, loaded once for the command) name
/// together: either one, or both naming the same robot; `None` when neither is given.
pub fn robot_arg(env: Option<&str>, given: Option<&Robot>) -> Result<Option<Robot>> {
    match (env, given) {
        (None, given) => Ok(given.cloned()),
        (Some(e), None) => Ok(Some(Robot::from_name(e)?)),
        (Some(e), Some(f)) => {
            let named = Robot::named(e, Some(f))?;
            if named != *f {
                bad_input!(
                    "--env {e} and --robot {} name different robots ({} and {})",
                    f.file_path().map(|p| p.display().to_string()).unwrap_or_default(),
                    named.id(),
                    f.id()
                );
            }
            Ok(Some(named))
        }
    }
}

/// The robot of a blob ([`Robot::of_blob`]); a blob trained on another model than this robot's
/// ([`Robot::of_blob_and_model`]) is reported on stderr, `warning: …`, and the command goes on.
pub fn robot_of(policy: &HostPolicy<'_>, name: &str, given: Option<&Robot>) -> Result<Robot> {
    let (robot, changed) = Robot::of_blob_and_model(policy, name, given)?;
    if let Some(why) = changed {
        eprintln!("warning: {why}");
    }
    Ok(robot)
}

/// Writes `text` to stdout; a closed pipe (`gnrel graph … | head`) is not an error.
pub fn print_stdout(text: &str) -> Result<()> {
    let mut out = std::io::stdout().lock();
    write_stdout(&mut out, text.as_bytes()).map(|_| ())
}

/// Writes `text` to stdout; a closed pipe ends the output quietly (true: the reader is gone).
pub fn write_stdout(out: &mut impl std::io::Write, text: &[u8]) -> Result<bool> {
    match out.write_all(text) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(true),
        other => Ok(other.map(|()| false)?),
    }
}

/// A policy blob and the fixed-seed episodes to run it for (`eval`, `faults`, `explain`).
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

/// The most episodes per condition a command runs: a million steps of a thousand-step robot
/// per condition is already days of work on this machine class; more is a typo.
pub const MAX_EPISODES: usize = 100_000;

impl PolicyEpisodes {
    /// Refuses zero episodes and more than [`MAX_EPISODES`].
    pub fn validate(&self) -> Result<()> {
        if !(1..=MAX_EPISODES).contains(&self.episodes) {
            bad_input!("--episodes must be in 1..={MAX_EPISODES}, got {}", self.episodes);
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

/// `--engine`: which engine computes a blob's actions.
#[derive(clap::Args, Debug)]
pub struct EngineArg {
    /// Which engine computes the actions: runtime (the no_std runtime) or host (f64 model).
    #[arg(long = "engine", default_value = "runtime", value_parser = ["runtime", "host"])]
    name: String,
}

impl EngineArg {
    /// The engine named.
    pub fn engine(&self) -> Engine {
        Engine::from_name(&self.name).unwrap_or(Engine::Runtime)
    }
}

/// Checks a command's outputs against its inputs and each other, and against existing files
/// unless `force` (bad input when refused).
pub fn check_outputs(inputs: &[&Path], outputs: &[(&'static str, &Path)], force: bool) -> Result<()> {
    gnrel_files::check_outputs(inputs, outputs, force).map_err(|e| BadInput(e.to_string()).into())
}

/// [`check_outputs`] for outputs that are single files (not in a report directory): their
/// directory must exist too. Each is locked ([`gnrel_files::OutputLock`]) until the returned
/// guards drop, and checked again once locked, so that two gnrel processes never write one file
/// (the later would replace the earlier without `--force`).
#[must_use = "the outputs are locked only while the guards live"]
pub fn check_file_outputs(inputs: &[&Path], outputs: &[(&'static str, &Path)], force: bool) -> Result<Vec<gnrel_files::OutputLock>> {
    gnrel_files::check_parents(outputs).map_err(|e| BadInput(e.to_string()))?;
    check_outputs(inputs, outputs, force)?;
    let locks = outputs.iter().map(|(_, p)| gnrel_files::OutputLock::acquire(p)).collect::<Result<Vec<_>, _>>()?;
    check_outputs(inputs, outputs, force)?;
    Ok(locks)
}

/// The relevance rule of `--epsilon`: the blob's ε unless one is given (checked by the
/// runtime's own rule).
pub fn epsilon_rule(epsilon: Option<f32>) -> Result<Rule> {
    match epsilon {
        None => Ok(Rule::BlobEpsilon),
        Some(e) => Rule::checked_epsilon(e).map_err(|_| BadInput(format!("--epsilon must be a finite number > 0, got {e}")).into()),
    }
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

/// A progress bar on stderr when it is a terminal (hidden otherwise), `len` long, in the one
/// style every command uses.
pub fn progress_bar(len: u64) -> ProgressBar {
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) { ProgressBar::new(len) } else { ProgressBar::hidden() };
    bar.set_length(len);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} [{elapsed_precise}<{eta_precise}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}
