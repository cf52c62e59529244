//! [`TrainError`]: why a run could not start, continue or finish.
use std::path::{Path, PathBuf};

/// Why a run could not start or continue.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// The output directory holds a run and neither `--resume` nor `--force` was given.
    #[error("{0} already holds a run; pass --resume to continue it or --force to replace it")]
    Exists(PathBuf),
    /// The run directory holds a run that stopped before its first checkpoint.
    #[error("{0} holds a run that stopped before its first checkpoint, so there is nothing to resume; pass --force to start it again")]
    ExistsWithoutCheckpoint(PathBuf),
    /// No checkpoint where one was expected.
    #[error("{path}: no checkpoint ({why})")]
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
    #[error(
        "checkpoint was written with a different configuration ({0}); only --steps, --checkpoint-every and --threads may change on --resume"
    )]
    Mismatch(String),
    /// A hyper-parameter is out of range.
    #[error("invalid configuration: {0}")]
    Invalid(String),
    /// A product of the run that `--resume` would continue is missing or does not match the
    /// checkpoint; nothing was changed.
    #[error("{path}: cannot resume: {why}; nothing was changed")]
    Products {
        /// The product.
        path: PathBuf,
        /// What is wrong.
        why: String,
    },
    /// The file given to start from cannot be used (`--init-from`).
    #[error("{path}: cannot start from it: {why}")]
    Init {
        /// The file.
        path: PathBuf,
        /// Why.
        why: String,
    },
    /// Another process holds the run directory.
    #[error(transparent)]
    Locked(#[from] gnrel_files::LockError),
    /// SIGINT or SIGTERM: the current step was finished and a checkpoint written.
    #[error("interrupted at step {step}: checkpoint written to {checkpoint}; continue with the same command and --resume")]
    Interrupted {
        /// Steps taken.
        step: u64,
        /// The checkpoint.
        checkpoint: PathBuf,
    },
    /// Environment error.
    #[error(transparent)]
    Env(#[from] gnrel_models::Error),
    /// Blob export error.
    #[error(transparent)]
    Export(#[from] gnrel_reference::ExportError),
    /// The run's records could not be written into a manifest.
    #[error("recording the run in the manifest: {0}")]
    Record(String),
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
        match self {
            TrainError::Io { .. } | TrainError::Export(_) | TrainError::Interrupted { .. } | TrainError::Record(_) => false,
            TrainError::Env(e) => e.is_bad_input(),
            _ => true,
        }
    }
}

impl From<gnrel_files::IoError> for TrainError {
    fn from(e: gnrel_files::IoError) -> Self {
        TrainError::Io { path: e.path, error: e.error }
    }
}

impl From<std::convert::Infallible> for TrainError {
    fn from(e: std::convert::Infallible) -> Self {
        match e {}
    }
}

/// Maps an I/O error on `path` to [`TrainError::Io`].
pub(crate) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> TrainError + '_ {
    move |error| TrainError::Io { path: path.to_owned(), error }
}
