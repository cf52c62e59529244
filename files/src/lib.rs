//! How gnrel reads and writes files, so that a file gnrel writes is whole or absent:
//!
//! * [`write_atomic`] / [`Staged`]: a file is written to a temporary in the same directory,
//!   flushed and fsynced, then renamed into place; on any failure the temporary is removed and
//!   the previous version, if any, is intact. [`commit_all`] makes a multi-file product (blob,
//!   manifest, JSON dump) appear together: every part is staged before any is renamed.
//! * [`RunLock`]: an advisory lock (the operating system's `flock`, through
//!   [`std::fs::File::try_lock`]) that makes a run directory one process's; a second process is
//!   refused with the holder's pid. Released on every exit path, `kill -9` included.
//! * [`check_outputs`]: refuses an output that exists (unless `--force`), and an output equal
//!   to an input or to another output (always).
//! * [`read_bounded`]: reads a regular file of at most a stated size, refusing larger files,
//!   devices and pipes before reading them.
#![deny(missing_docs)]

mod atomic;
mod bounded;
mod clobber;
mod journal;
mod lock;
mod report;

pub use atomic::{Staged, TMP_PREFIX, commit_all, write_atomic};
pub use bounded::{ReadError, read_bounded};
pub use clobber::{OutputError, check_outputs, check_parents};
pub use journal::recover;
pub use lock::{LockError, OutputLock, RunLock};
pub use report::ReportDir;

/// Removes the temporaries ([`TMP_PREFIX`]) that killed processes left in `dir`; call it only
/// while holding the directory's [`RunLock`].
pub fn remove_stale_temporaries(dir: &std::path::Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(TMP_PREFIX) {
            let p = e.path();
            // A staging directory (study-report's pictures) or a file.
            let _ = if p.is_dir() { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
        }
    }
}

/// An I/O error with the path it happened on.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {error}")]
pub struct IoError {
    /// The file.
    pub path: std::path::PathBuf,
    /// What went wrong.
    pub error: std::io::Error,
}

impl IoError {
    /// Wraps `error` on `path`.
    pub fn new(path: &std::path::Path, error: std::io::Error) -> Self {
        IoError { path: path.to_owned(), error }
    }
}
