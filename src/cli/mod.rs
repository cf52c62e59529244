//! Subcommands of `gnrel`, one file each; what they share is in [`shared`].
use anyhow::Result;
use clap::{Parser, Subcommand};

mod calibrate;
mod compare;
mod demo;
mod detect;
mod eval;
mod explain;
mod export;
mod faults;
mod graph;
pub mod shared;
mod study;
mod trace;
mod train;

pub use shared::{BadBlob, BadInput};

/// gnrel: explainable graph-network policies for MuJoCo robots.
#[derive(Parser, Debug)]
#[command(name = "gnrel", version, about)]
pub struct Cli {
    /// A robot file (TOML, docs/robots.md): the robot of this command, wherever a command
    /// takes --env, and the robot a blob from such a file needs. Checked before any work.
    #[arg(long, global = true, value_name = "FILE")]
    robot: Option<std::path::PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The main job: run a GN policy closed-loop in MuJoCo on the no_std runtime and print
    /// its return, relevance heatmap and fault-severity rankings.
    Demo(demo::Args),
    /// Set a blob's severity thresholds from measured fault sweeps (gnrel faults reports of
    /// the robot), so that a printed level means a measured band of return loss.
    Calibrate(calibrate::Args),
    /// Two blobs of one robot side by side (a quantised twin and its f32 source): actions and
    /// relevance on the same inputs, both closed loops, and their fault sweeps' levels.
    Compare(compare::Args),
    /// Measure the runtime's online fault detector: every fault in every mode at onsets spread
    /// over the episode, nominal episodes as built and under benign shifts, against three
    /// baselines: detect.json, confusion.csv, confusion.png.
    Detect(detect::Args),
    /// Evaluate a .gnrl policy closed-loop: per-episode returns, mean and std.
    Eval(eval::Args),
    /// Measure every single fault of a robot (every mode) against the runtime's predicted
    /// severity and other read-outs: faults.json, faults.csv, faults.png.
    Faults(faults::Args),
    /// The thesis's Algorithm 4: relevance averaged over episodes (heatmap, entity and joint
    /// importance with error bars, the unexplained share) beside the runtime's severity.
    Explain(explain::Args),
    /// Export a training checkpoint's GN actor as a .gnrl blob with its manifest (and JSON).
    Export(export::Args),
    /// Print a robot's graph (nodes, edges, components, observation and action maps) and
    /// write a picture of it (DOT, and PNG when Graphviz `dot` is installed).
    Graph(graph::Args),
    /// Report a study run by tools/study/gnrel_study.py: learning curves with standard errors,
    /// final returns with confidence intervals, Welch p-value matrices, severity correlations.
    StudyReport(study::Args),
    /// Run a policy closed-loop and write one JSON line per step (schema: docs/trace.md).
    Trace(trace::Args),
    /// Train a policy with Soft Actor-Critic (GN or MLP actor); resumable (--resume).
    Train(Box<train::Args>),
}

/// Runs the parsed command line (`matches`: which flags were given, for `train --resume`).
pub fn run(cli: Cli, matches: &clap::ArgMatches) -> Result<()> {
    // `--robot FILE`: read, parsed and checked against its MJCF and the runtime's capacities
    // once, before any work (refused with exit 2), then passed to the command.
    let given = cli.robot.as_deref().map(gnrel_models::robot::Robot::load).transpose()?;
    let given = given.as_ref();
    match cli.command {
        Command::Calibrate(a) => calibrate::run(a, given),
        Command::Compare(a) => compare::run(a, given),
        Command::Demo(a) => demo::run(a, given),
        Command::Detect(a) => detect::run(a, given),
        Command::Eval(a) => eval::run(a, given),
        Command::Explain(a) => explain::run(a, given),
        Command::Export(a) => export::run(a, given),
        Command::Faults(a) => faults::run(a, given),
        Command::Graph(a) => graph::run(a, given),
        Command::StudyReport(a) => study::run(a),
        Command::Trace(a) => trace::run(a, given),
        Command::Train(a) => train::run(*a, given, matches.subcommand_matches("train")),
    }
}
