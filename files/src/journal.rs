//! The commit journal of a multi-file product ([`crate::commit_all`]) and the recovery of what
//! a killed process left: [`recover`].
//!
//! A journal is `.tmp-PID-gnrel-commit` beside the product's last file: a header line, one
//! line per file (`TEMPORARY<TAB>DESTINATION`, absolute paths) and `end`. It is made durable
//! after every temporary is synced and before the first rename, and removed after the last.
//! So a journal without `end` means no rename had begun (its temporaries are removed), and a
//! whole one means every temporary was complete (the renames still pending are done).
use crate::{IoError, TMP_PREFIX};
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

const SUFFIX: &str = "gnrel-commit";
const HEADER: &str = "gnrel commit journal 1";

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_owned())
}

fn sync_dir(of: &Path) {
    if let Some(dir) = of.parent() {
        let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
        let _ = File::open(dir).and_then(|d| d.sync_all());
    }
}

/// Writes the journal of `files` beside `last` and makes it durable.
pub(crate) fn write(last: &Path, files: &[crate::Staged]) -> Result<PathBuf, IoError> {
    let path = last.with_file_name(format!("{TMP_PREFIX}{}-{SUFFIX}", std::process::id()));
    let mut text = format!("{HEADER}\n");
    for f in files {
        text += &format!("{}\t{}\n", absolute(f.tmp_path()).display(), absolute(f.dest()).display());
    }
    text += "end\n";
    let mut file = File::create(&path).map_err(|e| IoError::new(last, e))?;
    file.write_all(text.as_bytes()).and_then(|()| file.sync_all()).map_err(|e| IoError::new(last, e))?;
    sync_dir(&path);
    Ok(path)
}

/// Removes a finished journal.
pub(crate) fn finish(journal: &Path) {
    let _ = std::fs::remove_file(journal);
    sync_dir(journal);
}

/// The process id in a temporary's name (`.tmp-PID-…`).
fn pid_of(name: &str) -> Option<u32> {
    name.strip_prefix(TMP_PREFIX)?.split('-').next()?.parse().ok()
}

/// Whether the process `pid` may still be running (on Linux: its `/proc` entry; elsewhere it
/// is assumed to be, and nothing of it is touched).
fn alive(pid: u32) -> bool {
    pid == std::process::id() || !cfg!(target_os = "linux") || Path::new("/proc").join(pid.to_string()).exists()
}

/// Finishes or undoes what killed processes left among `outputs`' directories: every journal
/// of a dead process is replayed (a whole one: the pending renames are done; a torn one: its
/// temporaries are removed), then the temporaries of dead processes for these outputs' names
/// are removed. Called before a command checks its outputs, so that it sees whole products.
pub fn recover(outputs: &[&Path]) {
    let mut dirs: Vec<PathBuf> = outputs.iter().map(|p| absolute(p).parent().map(Path::to_owned).unwrap_or_default()).collect();
    dirs.sort();
    dirs.dedup();
    let names: Vec<String> = outputs.iter().filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())).collect();
    for dir in &dirs {
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        let mut temporaries = Vec::new();
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            match pid_of(&name) {
                Some(pid) if !alive(pid) && name.ends_with(SUFFIX) => replay(&e.path(), pid, &dirs),
                Some(pid) if !alive(pid) => temporaries.push((name, e.path())),
                _ => {}
            }
        }
        for (name, path) in temporaries {
            // `.tmp-PID-NAME`: one of these outputs' own temporaries (a replayed journal may
            // have renamed it already).
            if names.iter().any(|n| name.ends_with(&format!("-{n}"))) {
                let _ = std::fs::remove_file(path);
            }
        }
    }
}

/// The largest journal read (a product is a few files).
const MAX_JOURNAL_BYTES: u64 = 64 << 10;

/// Whether `(tmp, dest)` is a pair gnrel's own commit of process `pid` writes: the destination
/// in one of `dirs` (the directories of the outputs being recovered), the temporary beside it
/// and named `.tmp-PID-NAME` after it, no `..` anywhere.
fn ours(pid: u32, tmp: &Path, dest: &Path, dirs: &[PathBuf]) -> bool {
    let plain = |p: &Path| p.is_absolute() && !p.components().any(|c| matches!(c, std::path::Component::ParentDir));
    let (Some(dir), Some(name)) = (dest.parent(), dest.file_name().map(|n| n.to_string_lossy().into_owned())) else { return false };
    plain(tmp)
        && plain(dest)
        && !name.starts_with(TMP_PREFIX)
        && dirs.iter().any(|d| d == dir)
        && tmp.parent() == Some(dir)
        && tmp.file_name().map(|n| n.to_string_lossy().into_owned()) == Some(format!("{TMP_PREFIX}{pid}-{name}"))
}

/// Replays the journal of dead process `pid` if gnrel wrote it ([`ours`] for every pair, a
/// regular file of at most [`MAX_JOURNAL_BYTES`]); any other is left alone and reported.
fn replay(journal: &Path, pid: u32, dirs: &[PathBuf]) {
    let refuse = |why: &str| eprintln!("warning: {}: {why}; left alone (remove it if it is not yours)", journal.display());
    match std::fs::symlink_metadata(journal) {
        Ok(m) if m.is_file() && m.len() <= MAX_JOURNAL_BYTES => {}
        _ => return refuse("not a regular file of at most 64 KiB, so not a commit journal gnrel wrote"),
    }
    let Ok(text) = std::fs::read_to_string(journal) else { return refuse("not readable UTF-8 text") };
    let mut lines = text.lines();
    if lines.next() != Some(HEADER) {
        return refuse("not a gnrel commit journal (its first line)");
    }
    let pairs: Vec<(&str, &str)> = lines.clone().take_while(|l| *l != "end").filter_map(|l| l.split_once('\t')).collect();
    if let Some((tmp, dest)) = pairs.iter().find(|(t, d)| !ours(pid, Path::new(t), Path::new(d), dirs)) {
        return refuse(&format!("it names {tmp} -> {dest}, which is not a temporary of this process beside an output here"));
    }
    let whole = lines.any(|l| l == "end");
    for (tmp, dest) in pairs {
        let tmp = Path::new(tmp);
        if tmp.exists() {
            let _ = if whole { std::fs::rename(tmp, dest) } else { std::fs::remove_file(tmp) };
        }
    }
    finish(journal);
}
