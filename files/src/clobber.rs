//! Refusing to overwrite: existing outputs need `--force`; an output may never be an input or
//! another output.
use std::path::{Path, PathBuf};

/// Why an output path cannot be written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output exists and `--force` was not given.
    #[error("{path} exists; pass --force to replace it")]
    Exists {
        /// The output.
        path: PathBuf,
    },
    /// The output is one of the command's inputs.
    #[error("{output} ({flag}) is also an input of this command; choose another output path")]
    IsInput {
        /// The output.
        output: PathBuf,
        /// Its flag.
        flag: &'static str,
    },
    /// A file output's directory does not exist (or is not a directory).
    #[error("{path} ({flag}): the directory {dir} does not exist; create it first")]
    NoDirectory {
        /// The output.
        path: PathBuf,
        /// Its flag.
        flag: &'static str,
        /// Its parent directory.
        dir: PathBuf,
    },
    /// The output exists and is not a regular file (a directory, a FIFO, a device, a socket):
    /// `--force` replaces regular files only.
    #[error("{path} exists and is not a regular file ({what}); --force replaces regular files only")]
    NotRegular {
        /// The output.
        path: PathBuf,
        /// What it is.
        what: &'static str,
    },
    /// Two outputs are the same file.
    #[error("{a} and {b} name the same file {path}; each output needs its own path")]
    Duplicate {
        /// The shared path.
        path: PathBuf,
        /// The first flag.
        a: &'static str,
        /// The second flag.
        b: &'static str,
    },
}

/// A path's identity: the canonical path of the file, or of its directory joined with its
/// name when the file does not exist yet.
fn identity(p: &Path) -> PathBuf {
    if let Ok(c) = p.canonicalize() {
        return c;
    }
    let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    match (dir.canonicalize(), p.file_name()) {
        (Ok(d), Some(name)) => d.join(name),
        _ => p.to_owned(),
    }
}

/// Checks a command's outputs (`(flag, path)`) against its inputs and each other: an output
/// equal to an input or to another output is refused always; an existing output is refused
/// unless `force`.
/// What killed processes left among the outputs is first finished or removed
/// ([`crate::recover`]).
pub fn check_outputs(inputs: &[&Path], outputs: &[(&'static str, &Path)], force: bool) -> Result<(), OutputError> {
    crate::recover(&outputs.iter().map(|(_, p)| *p).collect::<Vec<_>>());
    let ins: Vec<PathBuf> = inputs.iter().map(|p| identity(p)).collect();
    let outs: Vec<PathBuf> = outputs.iter().map(|(_, p)| identity(p)).collect();
    for (k, (flag, path)) in outputs.iter().enumerate() {
        if ins.contains(&outs[k]) {
            return Err(OutputError::IsInput { output: path.to_path_buf(), flag });
        }
        if let Some(j) = outs[..k].iter().position(|o| *o == outs[k]) {
            return Err(OutputError::Duplicate { path: path.to_path_buf(), a: outputs[j].0, b: flag });
        }
    }
    for (_, path) in outputs {
        // Not followed through a symlink: what would be replaced is the link's target.
        let Ok(meta) = std::fs::metadata(path) else { continue };
        if !force {
            return Err(OutputError::Exists { path: path.to_path_buf() });
        }
        if !meta.is_file() {
            return Err(OutputError::NotRegular { path: path.to_path_buf(), what: kind_of(&meta) });
        }
    }
    Ok(())
}

/// What a file that is not a regular one is, in a message.
fn kind_of(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = meta.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_block_device() || t.is_char_device() {
        "a device"
    } else if t.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// Refuses a file output whose parent directory does not exist, before any work (the command
/// would otherwise fail at its first write, after the work). Report directories are created by
/// [`ReportDir`](crate::ReportDir) and are not checked here.
pub fn check_parents(outputs: &[(&'static str, &Path)]) -> Result<(), OutputError> {
    for (flag, path) in outputs {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d,
            _ => Path::new("."),
        };
        if !dir.is_dir() {
            return Err(OutputError::NoDirectory { path: path.to_path_buf(), flag, dir: dir.to_path_buf() });
        }
    }
    Ok(())
}
