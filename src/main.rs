//! `gnrel`: the host-side command line of gnrel — flags, file staging and printing over the
//! libraries (`gnrel-analysis` holds the analyses, `gnrel-exporter` the policy artifact).
//!
//! Raw arguments are parsed by clap into [`cli::Cli`], validated into each command's own
//! configuration, and run; every error is printed once with its cause chain and maps to exit
//! status 2 (bad input), 130 (training interrupted by SIGINT/SIGTERM, after its checkpoint) or 1
//! (any other failure while running).
use clap::Parser;
use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(exit_status(&e))
        }
    }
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
