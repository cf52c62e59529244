//! The file rules on a real directory: atomic replacement, products, clobber checks, bounded
//! reads, the lock.
use gnrel_files::{OutputError, ReadError, RunLock, Staged, check_outputs, commit_all, read_bounded, write_atomic};
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp");
    d
}

fn names(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).expect("dir").flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn staged_files_appear_whole_or_not_at_all() {
    let d = tmp("atomic");
    let p = d.join("a.txt");
    write_atomic(&p, b"one").expect("write");
    {
        let mut s = Staged::new(&p).expect("stage");
        s.write_all(b"two, unfinished").expect("write");
        assert_eq!(std::fs::read(&p).expect("read"), b"one", "nothing visible before the commit");
        // Dropped without a commit: the temporary goes, the old version stays.
    }
    assert_eq!(std::fs::read(&p).expect("read"), b"one");
    assert_eq!(names(&d), ["a.txt"]);
    let parts: Vec<Staged> = ["x", "y"]
        .iter()
        .map(|n| {
            let mut s = Staged::new(&d.join(n)).expect("stage");
            s.write_all(n.as_bytes()).expect("write");
            s
        })
        .collect();
    commit_all(parts).expect("commit");
    assert_eq!(names(&d), ["a.txt", "x", "y"]);
}

#[test]
fn outputs_are_checked_against_inputs_each_other_and_existing_files() {
    let d = tmp("clobber");
    let input = d.join("in.gnrl");
    std::fs::write(&input, b"blob").expect("write");
    let same_by_another_name = d.join(".").join("in.gnrl");
    let out = d.join("out.json");
    assert!(matches!(check_outputs(&[&input], &[("--out", &same_by_another_name)], true), Err(OutputError::IsInput { .. })));
    assert!(matches!(check_outputs(&[], &[("--out", &out), ("--json", &d.join("./out.json"))], true), Err(OutputError::Duplicate { .. })));
    check_outputs(&[&input], &[("--out", &out)], false).expect("a new output is fine");
    std::fs::write(&out, b"{}").expect("write");
    assert!(matches!(check_outputs(&[&input], &[("--out", &out)], false), Err(OutputError::Exists { .. })));
    check_outputs(&[&input], &[("--out", &out)], true).expect("--force replaces");
    // --force replaces regular files only: never a FIFO, a device or a directory.
    let fifo = d.join("fifo");
    assert!(std::process::Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    for path in [fifo.as_path(), Path::new("/dev/null"), d.as_path()] {
        let e = check_outputs(&[], &[("--out", path)], true).expect_err("refused");
        assert!(matches!(e, OutputError::NotRegular { .. }), "{}: {e}", path.display());
        assert!(matches!(check_outputs(&[], &[("--out", path)], false), Err(OutputError::Exists { .. })));
    }
    assert!(std::fs::metadata(&fifo).expect("kept").file_type().is_fifo() && Path::new("/dev/null").exists());
}

#[test]
fn bounded_reads_refuse_large_files_and_devices_before_reading() {
    let d = tmp("bounded");
    let p = d.join("b");
    std::fs::write(&p, [7u8; 100]).expect("write");
    assert_eq!(read_bounded(&p, 100, "blob").expect("read").len(), 100);
    assert!(matches!(read_bounded(&p, 99, "blob"), Err(ReadError::TooLarge { size: 100, limit: 99, .. })));
    assert!(matches!(read_bounded(std::path::Path::new("/dev/zero"), 99, "blob"), Err(ReadError::NotRegular { .. })));
    assert!(matches!(read_bounded(&d, 99, "blob"), Err(ReadError::NotRegular { .. })));
    assert!(matches!(read_bounded(&d.join("none"), 99, "blob"), Err(ReadError::NotFound { .. })));
}

#[test]
fn a_directory_lock_is_exclusive_and_names_its_holder() {
    let d = tmp("lock");
    let first = RunLock::acquire(&d).expect("first");
    // flock locks belong to open files, so a second open in this process is refused too.
    let e = RunLock::acquire(&d).expect_err("second");
    assert!(e.to_string().contains(&format!("pid {}", std::process::id())), "{e}");
    drop(first);
    RunLock::acquire(&d).expect("released on drop");
}
