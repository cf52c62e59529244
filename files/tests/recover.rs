//! A multi-file product killed among its renames is finished by the next command that writes
//! it, a torn journal is undone, and a killed process's temporaries for the same outputs go.
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-files-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

/// A pid no process has (beyond Linux's pid_max).
const DEAD: u32 = 4_194_304 + 17;

fn journal(dir: &Path, parts: &[(&str, &str)], whole: bool) {
    let mut text = String::from("gnrel commit journal 1\n");
    for (name, bytes) in parts {
        let t = dir.join(format!(".tmp-{DEAD}-{name}"));
        std::fs::write(&t, bytes).expect("temporary");
        text += &format!("{}\t{}\n", t.display(), dir.join(name).display());
    }
    if whole {
        text += "end\n";
    }
    std::fs::write(dir.join(format!(".tmp-{DEAD}-gnrel-commit")), text).expect("journal");
}

fn leftovers(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).expect("dir").flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn a_whole_journal_is_finished_and_a_torn_one_undone() {
    let dir = tmp("journal");
    // Killed after the first of three renames: the dump is in place, manifest and blob not.
    journal(&dir, &[("p.json", "dump"), ("p.manifest.json", "manifest"), ("p.gnrl", "blob")], true);
    std::fs::rename(dir.join(format!(".tmp-{DEAD}-p.json")), dir.join("p.json")).expect("first rename");
    gnrel_files::check_outputs(&[], &[("--out", &dir.join("p.gnrl"))], true).expect("check");
    assert_eq!(leftovers(&dir), ["p.gnrl", "p.json", "p.manifest.json"]);
    assert_eq!(std::fs::read_to_string(dir.join("p.gnrl")).expect("blob"), "blob");

    // Killed while writing the journal: nothing was renamed; the temporaries go.
    let dir = tmp("torn");
    journal(&dir, &[("q.manifest.json", "m"), ("q.gnrl", "b")], false);
    gnrel_files::recover(&[&dir.join("q.gnrl")]);
    assert!(leftovers(&dir).is_empty(), "{:?}", leftovers(&dir));

    // A killed single-file write: its temporary for this output goes, others' stay.
    let dir = tmp("single");
    std::fs::write(dir.join(format!(".tmp-{DEAD}-faults.json")), "half").expect("tmp");
    std::fs::write(dir.join(format!(".tmp-{DEAD}-other.txt")), "not ours").expect("tmp");
    gnrel_files::recover(&[&dir.join("faults.json")]);
    assert_eq!(leftovers(&dir), [format!(".tmp-{DEAD}-other.txt")]);
}

#[test]
fn a_product_commits_whole_with_its_journal_gone() {
    let dir = tmp("commit");
    let parts = ["a.json", "a.manifest.json", "a.gnrl"].map(|n| gnrel_files::Staged::holding(&dir.join(n), n.as_bytes()).expect("stage"));
    gnrel_files::commit_all(parts.into()).expect("commit");
    assert_eq!(leftovers(&dir), ["a.gnrl", "a.json", "a.manifest.json"]);
}

#[test]
fn a_report_directory_is_one_runs_and_a_file_is_not_one() {
    let dir = tmp("report");
    let out = dir.join("r");
    let held = gnrel_files::ReportDir::open(&out).expect("open");
    let e = gnrel_files::ReportDir::open(&out).expect_err("held");
    assert!(e.to_string().contains("in use"), "{e}");
    drop(held);
    gnrel_files::ReportDir::open(&out).expect("free again");
    std::fs::write(dir.join("file"), "x").expect("file");
    let e = gnrel_files::ReportDir::open(&dir.join("file")).expect_err("a file");
    assert!(e.to_string().contains("not a directory"), "{e}");
}

/// A journal gnrel did not write — one naming paths outside the outputs' directory, or
/// temporaries not named after their destinations — is left alone: nothing it lists is renamed
/// or removed.
#[test]
fn a_planted_journal_is_left_alone() {
    let dir = tmp("planted");
    let elsewhere = tmp("planted-elsewhere");
    std::fs::write(elsewhere.join("precious"), "keep").expect("write");
    std::fs::write(dir.join("victim"), "keep too").expect("write");
    let text = format!(
        "gnrel commit journal 1\n{}\t{}\n{}\t{}\nend\n",
        elsewhere.join("precious").display(),
        elsewhere.join("moved").display(),
        dir.join("victim").display(),
        dir.join("p.gnrl").display()
    );
    std::fs::write(dir.join(format!(".tmp-{DEAD}-gnrel-commit")), &text).expect("journal");
    gnrel_files::recover(&[&dir.join("p.gnrl")]);
    assert_eq!(std::fs::read_to_string(elsewhere.join("precious")).expect("still there"), "keep");
    assert!(!elsewhere.join("moved").exists());
    assert_eq!(std::fs::read_to_string(dir.join("victim")).expect("still there"), "keep too");
    // A torn one (no `end`) naming files to remove: nothing is removed either.
    std::fs::write(dir.join(format!(".tmp-{DEAD}-gnrel-commit")), text.replace("end\n", "")).expect("journal");
    gnrel_files::recover(&[&dir.join("p.gnrl")]);
    assert!(elsewhere.join("precious").exists() && dir.join("victim").exists());
}

/// A run directory's `.lock` that is a symlink is never followed: the file it points to keeps
/// its bytes, and the lock is refused.
#[test]
fn a_lock_that_is_a_symlink_is_refused_not_followed() {
    let dir = tmp("lock-link");
    let victim = dir.join("victim.txt");
    std::fs::write(&victim, "precious").expect("write");
    let run = dir.join("run");
    std::fs::create_dir_all(&run).expect("run dir");
    std::os::unix::fs::symlink(&victim, run.join(".lock")).expect("symlink");
    let e = gnrel_files::RunLock::acquire(&run).expect_err("refused");
    assert!(e.to_string().contains("not a regular file"), "{e}");
    assert_eq!(std::fs::read_to_string(&victim).expect("victim"), "precious");
    // A dangling link is refused too, and creates nothing where it points.
    std::fs::remove_file(run.join(".lock")).expect("rm");
    std::os::unix::fs::symlink(dir.join("nowhere"), run.join(".lock")).expect("symlink");
    assert!(gnrel_files::RunLock::acquire(&run).is_err());
    assert!(!dir.join("nowhere").exists());
}
