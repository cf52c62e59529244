//! A report directory (`gnrel faults`, `explain`, `study-report`): created and locked before
//! any work, so that two runs into one directory cannot both finish, and a place that cannot
//! hold a report is refused at once.
use crate::{LockError, RunLock};
use std::path::{Path, PathBuf};

/// A report directory held for one run: it exists, is a directory this process can write,
/// and is locked ([`RunLock`]) until dropped; temporaries killed runs left in it are gone.
#[derive(Debug)]
pub struct ReportDir {
    dir: PathBuf,
    _lock: RunLock,
}

impl ReportDir {
    /// Creates `dir` if needed and locks it. A path that is not a directory, cannot be
    /// created or written, or is locked by a running process is refused.
    pub fn open(dir: &Path) -> Result<Self, LockError> {
        let io = |error: std::io::Error| LockError::Io { path: dir.to_owned(), error };
        if dir.exists() && !dir.is_dir() {
            return Err(io(std::io::Error::other("exists and is not a directory; a report needs a directory")));
        }
        std::fs::create_dir_all(dir).map_err(io)?;
        let lock = RunLock::acquire(dir)?;
        crate::remove_stale_temporaries(dir);
        Ok(ReportDir { dir: dir.to_owned(), _lock: lock })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Removes the files named in `names` that this run does not write (a report replaced
    /// with `--force` keeps no file of the old one).
    pub fn remove_others(&self, names: &[&str], written: &[&str]) {
        for n in names.iter().filter(|n| !written.contains(n)) {
            let _ = std::fs::remove_file(self.dir.join(n));
        }
    }
}
