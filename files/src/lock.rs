//! [`RunLock`]: one process per run or report directory; [`OutputLock`]: one per output file.
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Why a directory could not be locked.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LockError {
    /// Another process holds it.
    #[error("{dir} is in use by another gnrel process (pid {pid}); wait for it to finish or stop it first")]
    Held {
        /// The directory.
        dir: PathBuf,
        /// The holder's pid as it recorded it (`?` if unreadable).
        pid: String,
    },
    /// The lock file could not be opened or locked.
    #[error("{path}: cannot lock: {error}")]
    Io {
        /// The lock file.
        path: PathBuf,
        /// The error.
        error: std::io::Error,
    },
}

/// An exclusive advisory lock on a directory (`DIR/.lock`, holding the owner's pid), held
/// until dropped; the operating system releases it when the process ends in any way.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

impl RunLock {
    /// Locks `dir` (which must exist), or says who holds it.
    pub fn acquire(dir: &Path) -> Result<Self, LockError> {
        Ok(RunLock { _file: lock_file(&dir.join(".lock"), dir)? })
    }
}

/// An exclusive lock on one output file `DIR/NAME` (`DIR/.NAME.lock`, holding the owner's pid),
/// held from the check of the output to its commit, so that two gnrel processes never write one
/// file; the lock file is removed when dropped.
#[derive(Debug)]
pub struct OutputLock {
    path: PathBuf,
    _file: File,
}

impl OutputLock {
    /// Locks the output `dest` (whose directory must exist), or says who holds it.
    pub fn acquire(dest: &Path) -> Result<Self, LockError> {
        let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let path = dest.with_file_name(format!(".{name}.lock"));
        let file = lock_file(&path, dest).map_err(|e| match e {
            LockError::Io { error, .. } => LockError::Io { path: dest.to_owned(), error },
            held => held,
        })?;
        Ok(OutputLock { path, _file: file })
    }
}

impl Drop for OutputLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// Opens, locks and stamps the lock file `path` of `what` (a directory or an output file).
fn lock_file(path: &Path, what: &Path) -> Result<File, LockError> {
    let path = path.to_owned();
    let io = |error: std::io::Error| LockError::Io { path: path.clone(), error };
    let not_regular = || io(std::io::Error::other("not a regular file (a lock is never followed through a symlink)"));
    // A lock that is a symlink, a FIFO or a device is refused, not followed: the file it
    // names would be emptied and given this pid.
    match std::fs::symlink_metadata(&path) {
        Ok(m) if m.file_type().is_file() => {}
        Ok(_) => return Err(not_regular()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(e)),
    }
    let mut file = OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(io)?;
    // Nothing is written before the opened file is known to be the regular file the path
    // names (a link planted between the check and the open is refused here).
    {
        use std::os::unix::fs::MetadataExt;
        let (opened, named) = (file.metadata().map_err(io)?, std::fs::symlink_metadata(&path).map_err(io)?);
        if !named.file_type().is_file() || (opened.dev(), opened.ino()) != (named.dev(), named.ino()) {
            return Err(not_regular());
        }
    }
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut pid = String::new();
            let _ = file.read_to_string(&mut pid);
            let pid = if pid.trim().is_empty() { "?".to_owned() } else { pid.trim().to_owned() };
            return Err(LockError::Held { dir: what.to_owned(), pid });
        }
        Err(TryLockError::Error(e)) => return Err(io(e)),
    }
    // A lock file removed by its last holder between this open and the lock names nothing
    // now: held by whoever made the new one.
    {
        use std::os::unix::fs::MetadataExt;
        let opened = file.metadata().map_err(io)?;
        match std::fs::symlink_metadata(&path) {
            Ok(named) if (opened.dev(), opened.ino()) == (named.dev(), named.ino()) => {}
            _ => return Err(LockError::Held { dir: what.to_owned(), pid: "?".into() }),
        }
    }
    file.set_len(0).and_then(|()| file.seek(SeekFrom::Start(0))).and_then(|_| writeln!(file, "{}", std::process::id())).map_err(io)?;
    Ok(file)
}
