//! `gnrel`: the host-side command line of gnrel.
//!
//! Raw arguments are parsed by clap into [`cli::Cli`], validated into each command's own
//! configuration, and run; every error is printed once with its cause chain and maps to exit
//! status 2 (bad input) or 1 (failure while running).
use clap::Parser;
use std::process::ExitCode;

mod cli;
mod plot;

fn main() -> ExitCode {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            let bad_input = e.downcast_ref::<gnrel_models::Error>().is_some_and(gnrel_models::Error::is_bad_input)
                || e.is::<cli::BadBlob>()
                || e.is::<cli::BadInput>()
                || e.downcast_ref::<gnrel_trainer::TrainError>().is_some_and(|t| t.is_bad_input());
            ExitCode::from(if bad_input { 2 } else { 1 })
        }
    }
}
