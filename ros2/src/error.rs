//! Why the bridge stopped: a refused input (exit 2, before any DDS work) or a failure while it
//! ran (exit 1).
use std::path::PathBuf;

/// Every way the bridge stops short.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A flag's value is out of its range.
    #[error("{0}")]
    Flag(String),
    /// An input file was not read (missing, not a regular file, over its size limit).
    #[error(transparent)]
    Read(#[from] gnrel_files::ReadError),
    /// The policy file is not a blob this runtime reads.
    #[error("{path}: not a policy blob the runtime reads: {error}")]
    Blob {
        /// The file.
        path: PathBuf,
        /// Why.
        error: gnrel_runtime::BlobError,
    },
    /// The blob carries no detector profile, or one over the host's capacities.
    #[error("{path}: {error} (the bridge reports the runtime detector's verdicts; `gnrel calibrate --detector` writes a profile)")]
    Detector {
        /// The file.
        path: PathBuf,
        /// Why.
        error: gnrel_runtime::RunError,
    },
    /// A trace line is malformed or does not fit the blob.
    #[error("{path}:{line}: {what}")]
    Trace {
        /// The file.
        path: PathBuf,
        /// The line (from 1).
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// The runtime failed on an input it had accepted.
    #[error("the runtime failed at step {step}: {error}")]
    Runtime {
        /// The step.
        step: u64,
        /// Its error.
        error: gnrel_runtime::RunError,
    },
    /// The DDS implementation failed (participant, topic, writer, reader, a write).
    #[error("DDS: {0}")]
    Dds(String),
    /// Not as many subscribers matched as were waited for.
    #[error("{matched} of {wanted} subscribers of {topic} matched within {seconds} s (domain {domain})")]
    NoSubscriber {
        /// The DDS topic.
        topic: String,
        /// The domain.
        domain: u16,
        /// Matched.
        matched: i32,
        /// Waited for.
        wanted: u32,
        /// The timeout.
        seconds: f64,
    },
}

impl Error {
    /// The process's exit code: 2 for a refused input (flags, files, a trace that is not this
    /// blob's), 1 for a failure while running.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Flag(_) | Error::Read(_) | Error::Blob { .. } | Error::Detector { .. } | Error::Trace { .. } => 2,
            Error::Runtime { .. } | Error::Dds(_) | Error::NoSubscriber { .. } => 1,
        }
    }

    /// A DDS failure, from the implementation's error.
    pub fn dds(what: &str, error: impl std::fmt::Debug) -> Error {
        Error::Dds(format!("{what}: {error:?}"))
    }
}
