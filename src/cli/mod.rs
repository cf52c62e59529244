//! Subcommands of `gnrel`, one file each.
use anyhow::Result;
use clap::{Parser, Subcommand};

mod demo;
mod eval;
mod export;
mod graph;
mod trace;
mod train;

pub use eval::BadBlob;

/// A command-line value that cannot be used (exit status 2), with what is accepted.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

/// Returns early with a [`BadInput`] error.
macro_rules! bad_input {
    ($($t:tt)*) => { return Err($crate::cli::BadInput(format!($($t)*)).into()) };
}
pub(crate) use bad_input;

/// gnrel: explainable graph-network policies for MuJoCo robots.
#[derive(Parser, Debug)]
#[command(name = "gnrel", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The main job: run a GN policy closed-loop in MuJoCo on the no_std runtime and print
    /// its return, relevance heatmap and fault-severity rankings.
    Demo(demo::Args),
    /// Evaluate a .gnrl policy closed-loop: per-episode returns, mean and std.
    Eval(eval::Args),
    /// Export a training checkpoint's GN actor as a .gnrl blob with its manifest (and JSON).
    Export(export::Args),
    /// Print a robot's graph (nodes, edges, components, observation and action maps) and
    /// write a picture of it (DOT, and PNG when Graphviz `dot` is installed).
    Graph(graph::Args),
    /// Run a policy closed-loop and write one JSON line per step (schema: docs/trace.md).
    Trace(trace::Args),
    /// Train a policy with Soft Actor-Critic (GN or MLP actor); resumable (--resume).
    Train(train::Args),
}

/// Runs the parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo(a) => demo::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Export(a) => export::run(a),
        Command::Graph(a) => graph::run(a),
        Command::Trace(a) => trace::run(a),
        Command::Train(a) => train::run(a),
    }
}

/// Writes `text` to stdout; a closed pipe (`gnrel graph … | head`) is not an error.
pub fn print_stdout(text: &str) -> Result<()> {
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => Ok(other?),
    }
}
