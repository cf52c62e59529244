//! The analyses' typed errors.
use std::path::PathBuf;

/// Why an analysis could not run or a product could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The robot, environment or fault (bad input), or a simulation failure.
    #[error(transparent)]
    Models(#[from] gnrel_models::Error),
    /// The no_std runtime refused to act, explain or assess.
    #[error(transparent)]
    Runtime(gnrel_models::Error),
    /// A training checkpoint (the critics) could not be used.
    #[error(transparent)]
    Train(#[from] gnrel_trainer::TrainError),
    /// A file read as a product that is not one, or that does not fit the other inputs (another
    /// robot's sweep, a missing field): bad input.
    #[error("{}: {what}", path.display())]
    BadProduct {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        what: String,
    },
    /// A setting or combination of inputs that cannot be used (bad input).
    #[error("{0}")]
    BadInput(String),
    /// A file that could not be read or written.
    #[error(transparent)]
    Io(#[from] gnrel_files::IoError),
    /// A picture that could not be drawn.
    #[error("{}: the picture could not be drawn: {what}", path.display())]
    Plot {
        /// The picture.
        path: PathBuf,
        /// plotters' message.
        what: String,
    },
}

impl From<gnrel_runtime::RunError> for Error {
    fn from(e: gnrel_runtime::RunError) -> Self {
        Error::Runtime(gnrel_models::Error::Runtime(e))
    }
}

impl Error {
    /// True for errors in what the user gave (exit status 2).
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Models(e) => e.is_bad_input(),
            Error::Train(e) => e.is_bad_input(),
            Error::BadProduct { .. } | Error::BadInput(_) => true,
            Error::Runtime(e) => e.is_bad_input(),
            Error::Io(_) | Error::Plot { .. } => false,
        }
    }

    /// A [`Error::BadProduct`] of `path`.
    pub fn bad_product(path: &std::path::Path, what: impl Into<String>) -> Self {
        Error::BadProduct { path: path.to_owned(), what: what.into() }
    }

    /// A [`Error::Plot`] of `path`.
    pub fn plot(path: &std::path::Path, e: impl std::fmt::Display) -> Self {
        Error::Plot { path: path.to_owned(), what: e.to_string() }
    }
}

/// Results of this crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
