//! `gnrel`: the host-side command line of gnrel — flags, file staging and printing over the
//! libraries (`gnrel-analysis` holds the analyses, `gnrel-exporter` the policy artifact).
//!
//! Raw arguments are parsed by clap into [`cli::Cli`], validated into each command's own
//! configuration, and run; every error is printed once, on one line with its cause chain, and maps to exit
//! status 2 (bad input), 130 (training interrupted by SIGINT/SIGTERM, after its checkpoint) or 1
//! (any other failure while running).
use clap::{CommandFactory, FromArgMatches};
use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    let matches = cli::Cli::command().get_matches();
    let args = cli::Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    match cli::run(args, &matches) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&format!("{e:#}")));
            ExitCode::from(exit_status(&e))
        }
    }
}

/// A message on one line whatever it quotes (a file name, a parser's report): lines joined by
/// ` | `, other control characters escaped (`\u{1b}`): a name cannot forge a line or drive the terminal.
fn one_line(text: &str) -> String {
    let joined = text.lines().map(str::trim_end).filter(|l| !l.trim().is_empty()).collect::<Vec<_>>().join(" | ");
    joined.chars().map(|c| if c.is_control() { c.escape_default().to_string() } else { c.to_string() }).collect()
}

/// 2 for bad input, 130 for a run interrupted by a signal (after its checkpoint), 1 for any
/// other failure.
fn exit_status(e: &anyhow::Error) -> u8 {
    use gnrel_trainer::TrainError;
    if let Some(TrainError::Interrupted { .. }) = e.downcast_ref::<TrainError>() {
        return 130;
    }
    let bad_input = e.downcast_ref::<gnrel_models::Error>().is_some_and(gnrel_models::Error::is_bad_input)
        || e.is::<cli::BadBlob>()
        || e.is::<cli::BadInput>()
        || e.is::<gnrel_files::OutputError>()
        || e.is::<gnrel_files::LockError>()
        || e.downcast_ref::<TrainError>().is_some_and(TrainError::is_bad_input)
        || e.downcast_ref::<gnrel_analysis::Error>().is_some_and(gnrel_analysis::Error::is_bad_input);
    if bad_input { 2 } else { 1 }
}
