//! Reading input files with a size limit.
use std::io::Read;
use std::path::{Path, PathBuf};

/// Why an input file was not read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReadError {
    /// The file does not exist.
    #[error("{path}: no such file")]
    NotFound {
        /// The path.
        path: PathBuf,
    },
    /// Not a regular file (a directory, device, pipe or socket).
    #[error("{path}: not a regular file; {what} must be a file")]
    NotRegular {
        /// The path.
        path: PathBuf,
        /// What was expected.
        what: &'static str,
    },
    /// Larger than the limit.
    #[error("{path}: {size} bytes is more than any {what} can be (at most {limit} bytes)")]
    TooLarge {
        /// The path.
        path: PathBuf,
        /// Its size (at least; a file that grows while read reports what was read).
        size: u64,
        /// The limit.
        limit: u64,
        /// What was expected.
        what: &'static str,
    },
    /// Reading failed.
    #[error("{path}: {error}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

/// Reads `path`, a regular file of at most `limit` bytes holding a `what` (named in errors).
/// Larger files, devices (`/dev/zero`) and pipes are refused before anything is read.
pub fn read_bounded(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let io = |error: std::io::Error| match error.kind() {
        std::io::ErrorKind::NotFound => ReadError::NotFound { path: path.to_owned() },
        _ => ReadError::Io { path: path.to_owned(), error },
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if !meta.is_file() {
        return Err(ReadError::NotRegular { path: path.to_owned(), what });
    }
    if meta.len() > limit {
        return Err(ReadError::TooLarge { path: path.to_owned(), size: meta.len(), limit, what });
    }
    let mut bytes = Vec::with_capacity(usize::try_from(meta.len()).unwrap_or(0));
    std::fs::File::open(path).and_then(|f| f.take(limit + 1).read_to_end(&mut bytes)).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(ReadError::TooLarge { path: path.to_owned(), size: bytes.len() as u64, limit, what });
    }
    Ok(bytes)
}
