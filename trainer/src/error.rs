//! [`TrainError`]: why a run could not start, continue or finish.
use std::path::{Path, PathBuf};

/// Why a run could not start or continue.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TrainError {
    /// The output directory holds a run and neither `--resume` nor `--force` was given.
    #[error("{0} already holds a run; pass --resume to continue it or --force to replace it")]
    Exists(PathBuf),
    /// `--resume` without a checkpoint.
    #[error("{path}: no checkpoint to resume from ({why})")]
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
    #[error("checkpoint was written with a different configuration ({0}); only --steps may change on --resume")]
    Mismatch(String),
    /// A hyper-parameter is out of range.
    #[error("invalid configuration: {0}")]
    Invalid(String),
    /// Environment error.
    #[error(transparent)]
    Env(#[from] gnrel_models::Error),
    /// Blob export error.
    #[error(transparent)]
    Export(#[from] gnrel_reference::ExportError),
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
            TrainError::Io { .. } | TrainError::Export(_) => false,
            TrainError::Env(e) => e.is_bad_input(),
            _ => true,
        }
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
