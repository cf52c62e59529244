//! Atomic writes: temporary file in the same directory, fsync, rename, fsync of the directory.
use crate::IoError;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// How temporaries start (`.tmp-PID-NAME`): a process that holds a directory's [`crate::RunLock`]
/// may remove any it finds there, left by a process that was killed.
pub const TMP_PREFIX: &str = ".tmp-";

/// A file being written under a temporary name beside its destination; [`Staged::commit`]
/// renames it into place. Dropped without a commit, the temporary is removed.
pub struct Staged {
    dest: PathBuf,
    tmp: PathBuf,
    file: Option<File>,
}

impl Staged {
    /// Starts writing `dest` (its directory must exist).
    pub fn new(dest: &Path) -> Result<Self, IoError> {
        let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        // Hidden, marked as a temporary of this process, and with the destination's extension
        // (encoders that choose the format by extension write the right one).
        let tmp = dest.with_file_name(format!("{TMP_PREFIX}{}-{name}", std::process::id()));
        let file = File::create(&tmp).map_err(|e| IoError::new(dest, e))?;
        Ok(Staged { dest: dest.to_owned(), tmp, file: Some(file) })
    }

    /// A staged file already holding `bytes` (to [`commit`](Self::commit), or to
    /// [`commit_all`] with the other parts of a product).
    pub fn holding(dest: &Path, bytes: &[u8]) -> Result<Self, IoError> {
        let mut s = Staged::new(dest)?;
        s.write_all(bytes)?;
        Ok(s)
    }

    /// The temporary path (for writers that open the path themselves, e.g. a PNG encoder;
    /// they must write it whole before [`Staged::commit`]).
    pub fn tmp_path(&self) -> &Path {
        &self.tmp
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Appends `bytes`; an error names the destination.
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), IoError> {
        match &mut self.file {
            Some(f) => f.write_all(bytes).map_err(|e| IoError::new(&self.dest, e)),
            None => Ok(()),
        }
    }

    /// Flushes and fsyncs the temporary (the first step of a commit; after it only renames
    /// remain, which do not fail for lack of space).
    pub fn sync(&mut self) -> Result<(), IoError> {
        let f = match self.file.take() {
            Some(f) => f,
            // Written by someone else through `tmp_path`: open it to fsync.
            None => File::open(&self.tmp).map_err(|e| IoError::new(&self.dest, e))?,
        };
        f.sync_all().map_err(|e| IoError::new(&self.dest, e))
    }

    /// Syncs and renames the temporary into place, then syncs the directory.
    pub fn commit(mut self) -> Result<(), IoError> {
        self.sync()?;
        self.rename()
    }

    fn rename(&mut self) -> Result<(), IoError> {
        std::fs::rename(&self.tmp, &self.dest).map_err(|e| IoError::new(&self.dest, e))?;
        self.tmp = PathBuf::new();
        if let Some(dir) = self.dest.parent() {
            let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
            // Makes the rename durable; a directory that cannot be opened is not an error.
            let _ = File::open(dir).and_then(|d| d.sync_all());
        }
        Ok(())
    }
}

/// Writes go to the temporary; nothing is visible at the destination before
/// [`Staged::commit`].
impl Write for Staged {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match &mut self.file {
            Some(f) => f.write(buf),
            None => Err(std::io::Error::other("staged file already synced")),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().map_or(Ok(()), |f| f.flush())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` to `path` atomically: afterwards `path` holds exactly `bytes`, or (on an
/// error) whatever it held before.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    Staged::holding(path, bytes)?.commit()
}

/// Commits several staged files as one product: all are synced first (where a full disk or
/// any write error shows), then a journal listing every rename is made durable beside the last
/// one, and only then are they renamed, in order; if a rename fails, the files already renamed
/// are removed again. A process killed among the renames leaves its journal, and the next
/// command that writes one of these outputs finishes the renames ([`crate::recover`]): the
/// product is whole or absent.
pub fn commit_all(mut files: Vec<Staged>) -> Result<(), IoError> {
    for f in &mut files {
        f.sync()?;
    }
    let journal = match (files.len(), files.last()) {
        (2.., Some(last)) => Some(crate::journal::write(last.dest(), &files)?),
        _ => None,
    };
    let mut done: Vec<PathBuf> = Vec::new();
    for mut f in files {
        if let Err(e) = f.rename() {
            for d in &done {
                let _ = std::fs::remove_file(d);
            }
            if let Some(j) = &journal {
                let _ = std::fs::remove_file(j);
            }
            return Err(e);
        }
        done.push(f.dest.clone());
    }
    if let Some(j) = journal {
        crate::journal::finish(&j);
    }
    Ok(())
}
