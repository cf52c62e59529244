//! The structured fuzz suite: mutations of real files of every format gnrel reads —
//! blobs, checkpoints, `faults.json`, a study's `study.json`, `summary.json`, `curve.jsonl` and
//! `jobs.jsonl`, study files (TOML, through the Ray driver), MJCF — fed to the command that
//! reads each. The promise checked is the README's: the command exits 0 or 2 — never another
//! status, a signal, a panic or a hang — and leaves no temporary and no half product behind.
//!
//! Mutations: truncation, bit flips (for checksummed formats also with the checksum made valid
//! again, so the parser behind it is reached), extreme and wrong-typed JSON values, deleted and
//! duplicated entries, another robot's file, and special files (a directory, a FIFO,
//! `/dev/zero`). Seeded: a failure names its case and reproduces. `GNREL_FUZZ_CASES` sets the
//! number of cases (default 1,200, a minute or two on two cores); `tools/fuzz.sh --cases N`
//! runs a long one.
use gnrel_models::robot::BuiltIn;
use gnrel_tests::{gnrel, python, shipped, small_train};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-fuzz-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn cases() -> usize {
    std::env::var("GNREL_FUZZ_CASES").ok().and_then(|v| v.parse().ok()).unwrap_or(1_200)
}

/// Runs `c` with a time limit; returns its exit code (`None`: a signal or the limit) and stderr.
fn run_limited(mut c: Command, limit: Duration) -> (Option<i32>, String) {
    let mut child = c.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("spawn");
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            return (status.code(), err);
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return (None, format!("killed after {limit:?}: a hang"));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// Cases run, accepted and refused, per suite (printed at the end of each: a suite whose
/// mutations were all refused for one reason would not be testing the parser behind it).
#[derive(Default)]
struct Tally {
    accepted: usize,
    refused: usize,
    reasons: std::collections::BTreeMap<String, usize>,
}

impl Tally {
    fn add(&mut self, code: Option<i32>, err: &str) {
        if code == Some(0) {
            self.accepted += 1;
        } else {
            self.refused += 1;
            // The message without paths and numbers: its kind.
            let line = err.lines().rfind(|l| l.starts_with("error")).unwrap_or("").to_owned();
            // Words only (no paths, numbers or checksums).
            let kind: Vec<&str> = line
                .split(": ")
                .last()
                .unwrap_or("")
                .split_whitespace()
                .filter(|w| w.chars().all(|c| c.is_alphabetic() || c == '-') && w.chars().any(|c| c > 'f'))
                .take(7)
                .collect();
            let kind = kind.join(" ");
            *self.reasons.entry(kind).or_default() += 1;
        }
    }
    fn report(&self, suite: &str, min_accepted: usize, min_reasons: usize) {
        eprintln!(
            "fuzz {suite}: {} cases, {} accepted, {} refused ({} kinds of refusal)",
            self.accepted + self.refused,
            self.accepted,
            self.refused,
            self.reasons.len()
        );
        for (k, n) in &self.reasons {
            eprintln!("  {n:>5}  {k}");
        }
        assert!(self.accepted >= min_accepted, "{suite}: only {} mutations were accepted", self.accepted);
        assert!(self.reasons.len() >= min_reasons, "{suite}: refusals of only {} kinds", self.reasons.len());
    }
}

/// The promise: exit 0 or 2, and in `out_dir` no temporary and either every product file or
/// none of them.
fn check(case: &str, code: Option<i32>, err: &str, out_dir: &Path, products: &[&str]) {
    assert!(matches!(code, Some(0) | Some(2)), "{case}: exit {code:?}\n{err}");
    assert!(!err.contains("panicked"), "{case}: a panic\n{err}");
    if let Ok(entries) = std::fs::read_dir(out_dir) {
        let names: Vec<String> = entries.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
        assert!(!names.iter().any(|n| n.starts_with(".tmp-")), "{case}: a temporary left: {names:?}");
        let present = products.iter().filter(|p| names.iter().any(|n| n == *p)).count();
        assert!(present == 0 || present == products.len(), "{case}: a half product: {names:?}\n{err}");
        if code == Some(2) {
            assert_eq!(present, 0, "{case}: refused but wrote {names:?}");
        }
    }
}

/// Feeds every input to the command `make` builds for it, with a minute's limit each: checks
/// the promise on each case (products expected in `out`, removed after the case), removes the
/// mutated inputs written inside `scratch` (never a special file such as /dev/zero), and
/// returns the tally.
fn feed(suite: &str, inputs: &[PathBuf], scratch: &Path, out: &Path, products: &[&str], make: impl Fn(&Path) -> Command) -> Tally {
    let mut tally = Tally::default();
    for (k, f) in inputs.iter().enumerate() {
        let (code, err) = run_limited(make(f), Duration::from_secs(60));
        check(&format!("{suite} case {k} ({})", f.display()), code, &err, out, products);
        tally.add(code, &err);
        for p in products {
            let _ = std::fs::remove_file(out.join(p));
        }
        if f.starts_with(scratch) && f.is_file() {
            let _ = std::fs::remove_file(f);
        }
    }
    tally
}

/// A byte-level mutation: truncation, bit flips, a run of bytes replaced, or doubled.
fn mutate_bytes(bytes: &[u8], rng: &mut Pcg64) -> Vec<u8> {
    let mut b = bytes.to_vec();
    if b.is_empty() {
        return b;
    }
    match rng.random_range(0..4) {
        0 => b.truncate(rng.random_range(0..b.len())),
        1 => {
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(0..b.len());
                b[i] ^= 1 << rng.random_range(0..8);
            }
        }
        2 => {
            let i = rng.random_range(0..b.len());
            let n = rng.random_range(1..16).min(b.len() - i);
            let v: u8 = rng.random();
            b[i..i + n].fill(v);
        }
        _ => {
            let i = rng.random_range(0..b.len());
            let tail = b[i..].to_vec();
            b.extend_from_slice(&tail);
        }
    }
    b
}

/// Values a field should never hold: extremes, wrong types, nothing.
fn hostile(rng: &mut Pcg64) -> Value {
    let options: [Value; 14] = [
        Value::Null,
        true.into(),
        (-1).into(),
        0.into(),
        u64::MAX.into(),
        i64::MIN.into(),
        1.7e308.into(),
        (-1.7e308).into(),
        5e-324.into(),
        "".into(),
        "../../etc/passwd".into(),
        "sensor:torso".into(),
        Value::Array(vec![]),
        serde_json::json!({"a": [1, {}]}),
    ];
    options[rng.random_range(0..options.len())].clone()
}

/// Every path to a node of `v` (object keys and array indices), up to `max`.
fn nodes(v: &Value, path: &mut Vec<Value>, out: &mut Vec<Vec<Value>>, max: usize) {
    if out.len() >= max {
        return;
    }
    out.push(path.clone());
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                path.push(k.clone().into());
                nodes(x, path, out, max);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate().take(4) {
                path.push(i.into());
                nodes(x, path, out, max);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at<'v>(v: &'v mut Value, path: &[Value]) -> Option<&'v mut Value> {
    path.iter().try_fold(v, |v, k| match k {
        Value::String(s) => v.get_mut(s.as_str()),
        Value::Number(n) => v.get_mut(n.as_u64()? as usize),
        _ => None,
    })
}

/// A JSON mutation: a node replaced by a hostile value, removed, or duplicated.
fn mutate_json(v: &Value, rng: &mut Pcg64) -> Value {
    let mut v = v.clone();
    let mut all = Vec::new();
    nodes(&v, &mut Vec::new(), &mut all, 4_000);
    let path = all[rng.random_range(0..all.len())].clone();
    let op = rng.random_range(0..3);
    if op == 0 || path.is_empty() {
        if let Some(n) = at(&mut v, &path) {
            *n = hostile(rng);
        }
        return v;
    }
    let (last, parent) = path.split_last().expect("non-empty");
    if let Some(p) = at(&mut v, parent) {
        match (p, last) {
            (Value::Object(m), Value::String(k)) if op == 1 => {
                m.shift_remove(k);
            }
            (Value::Array(a), Value::Number(i)) => {
                let i = i.as_u64().unwrap_or(0) as usize;
                if op == 1 {
                    a.remove(i);
                } else {
                    let x = a[i].clone();
                    a.push(x);
                }
            }
            (Value::Object(m), Value::String(k)) => {
                let x = m[k.as_str()].clone();
                m.insert(format!("{k}_again"), x);
            }
            _ => {}
        }
    }
    v
}

/// The four special files every reader meets.
fn specials(dir: &Path) -> Vec<PathBuf> {
    let d = dir.join("a-directory");
    std::fs::create_dir_all(&d).expect("dir");
    let fifo = dir.join("a-fifo");
    let _ = Command::new("mkfifo").arg(&fifo).status();
    vec![d, fifo, PathBuf::from("/dev/zero"), dir.join("missing")]
}

/// The CRC-32 trailer of a blob made valid again after a mutation.
fn reseal_blob(b: &mut [u8]) {
    if b.len() > 4 {
        let n = b.len() - 4;
        let crc = gnrel_runtime::crc32(&b[..n]);
        b[n..].copy_from_slice(&crc.to_le_bytes());
    }
}

#[test]
fn blobs() {
    let dir = tmp("blobs");
    let hc = std::fs::read(shipped(BuiltIn::HalfCheetah.robot())).expect("blob");
    let arm = shipped(BuiltIn::FetchReach.robot());
    let mut rng = Pcg64::seed_from_u64(1);
    let n = cases() / 4;
    let mut inputs: Vec<PathBuf> = specials(&dir);
    inputs.push(arm);
    for k in 0..n {
        let mut b = mutate_bytes(&hc, &mut rng);
        if k % 2 == 0 {
            reseal_blob(&mut b);
        }
        let f = dir.join(format!("m{k}.gnrl"));
        std::fs::write(&f, b).expect("write");
        inputs.push(f);
    }
    let tally = feed("blob", &inputs, &dir, &dir, &[], |f| {
        let mut c = gnrel();
        c.args(["eval", "--episodes", "1", "--policy"]).arg(f);
        c
    });
    tally.report("blobs", 1, 4);
}

/// The sweep the `faults.json` suites mutate.
const SWEEP: &str = "results/reports/faults/half_cheetah_s2/faults.json";

/// The special files, `extra`, and `count` mutations of [`SWEEP`] (a third byte-level, the rest
/// of its JSON values) written into `dir` as `PREFIX{k}.json`, from `seed`.
fn mutated_sweeps(dir: &Path, prefix: &str, seed: u64, count: usize, extra: &[PathBuf]) -> Vec<PathBuf> {
    let src: Value = serde_json::from_str(&std::fs::read_to_string(root().join(SWEEP)).expect("sweep")).expect("json");
    let text = serde_json::to_string_pretty(&src).expect("json");
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut inputs: Vec<PathBuf> = specials(dir);
    inputs.extend(extra.iter().cloned());
    for k in 0..count {
        let f = dir.join(format!("{prefix}{k}.json"));
        if k % 3 == 0 {
            std::fs::write(&f, mutate_bytes(text.as_bytes(), &mut rng)).expect("write");
        } else {
            std::fs::write(&f, serde_json::to_string(&mutate_json(&src, &mut rng)).expect("json")).expect("write");
        }
        inputs.push(f);
    }
    inputs
}

#[test]
fn faults_reports_given_to_calibrate_and_study_report() {
    let dir = tmp("faults");
    let policy = shipped(BuiltIn::HalfCheetah.robot());
    let extra = [root().join("results/reports/faults/walker2d_s2/faults.json")];
    let inputs = mutated_sweeps(&dir, "m", 2, cases() / 3, &extra);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).expect("out");
    let tally = feed("faults", &inputs, &dir, &out, &["p.gnrl", "p.manifest.json"], |f| {
        let mut c = gnrel();
        c.args(["calibrate", "--force", "--policy"]).arg(&policy).arg("--faults").arg(f).arg("--out").arg(out.join("p.gnrl"));
        c
    });
    tally.report("faults.json", 10, 5);
}

/// The same mutations of a sweep given as a fault table (`calibrate --table`) of the blob it
/// swept: the table builder reads every v3 field (loss, interval, profile, drift, policy digest).
#[test]
fn faults_reports_given_to_calibrate_as_a_table() {
    let dir = tmp("table");
    let policy = root().join("results/runs/half-cheetah-gn-s2/policy.gnrl");
    let extra = [SWEEP, "results/reports/faults/half_cheetah/faults.json"].map(|p| root().join(p));
    let inputs = mutated_sweeps(&dir, "t", 5, cases() / 6, &extra);
    let out = dir.join("out");
    std::fs::create_dir_all(&out).expect("out");
    let tally = feed("table", &inputs, &dir, &out, &["p.gnrl", "p.manifest.json"], |f| {
        let mut c = gnrel();
        c.args(["calibrate", "--force", "--policy"]).arg(&policy).arg("--table").arg(f).arg("--out").arg(out.join("p.gnrl"));
        c
    });
    tally.report("faults.json as a table", 5, 5);
}

/// A copy of the committed HalfCheetah population study (three finished runs) in `dir`.
fn study_copy(dir: &Path) -> PathBuf {
    let d = dir.join("study");
    let _ = std::fs::remove_dir_all(&d);
    let ok = Command::new("cp").arg("-r").arg(root().join("results/studies/population-half-cheetah")).arg(&d).status().expect("cp");
    assert!(ok.success());
    let _ = std::fs::remove_dir_all(d.join("report"));
    d
}

#[test]
fn a_studys_files_given_to_study_report() {
    let dir = tmp("study");
    let mut rng = Pcg64::seed_from_u64(3);
    let base = study_copy(&dir);
    let plan: Value = serde_json::from_str(&std::fs::read_to_string(base.join("study.json")).expect("plan")).expect("json");
    let run = base.join(plan["jobs"][0]["out"].as_str().expect("out"));
    let targets = [base.join("study.json"), run.join("summary.json"), run.join("curve.jsonl"), base.join("jobs.jsonl")];
    let originals: Vec<Vec<u8>> = targets.iter().map(|t| std::fs::read(t).expect("read")).collect();
    let products = ["report.json", "final.csv", "welch.csv", "welch.png", "curves.png"];
    let mut tally = Tally::default();
    for k in 0..cases() / 6 {
        let t = k % targets.len();
        let original = &originals[t];
        let bytes = match (k / targets.len()) % 3 {
            0 => mutate_bytes(original, &mut rng),
            1 if targets[t].extension().is_some_and(|e| e == "json") => {
                let v: Value = serde_json::from_slice(original).expect("json");
                serde_json::to_vec(&mutate_json(&v, &mut rng)).expect("json")
            }
            _ => {
                // A JSON-lines file: one line mutated as JSON.
                let text = String::from_utf8_lossy(original).into_owned();
                let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
                let i = rng.random_range(0..lines.len().max(1));
                if let Some(v) = lines.get(i).and_then(|l| serde_json::from_str::<Value>(l).ok()) {
                    lines[i] = serde_json::to_string(&mutate_json(&v, &mut rng)).expect("json");
                }
                (lines.join("\n") + "\n").into_bytes()
            }
        };
        std::fs::write(&targets[t], bytes).expect("write");
        let out = dir.join("report");
        let mut c = gnrel();
        c.args(["study-report", "--force", "--study"]).arg(&base).arg("--out").arg(&out);
        let (code, err) = run_limited(c, Duration::from_secs(90));
        check(&format!("study case {k} ({} mutated)", targets[t].display()), code, &err, &out, &products);
        tally.add(code, &err);
        std::fs::write(&targets[t], original).expect("restore");
        let _ = std::fs::remove_dir_all(&out);
    }
    // Special files in each place.
    for t in &targets {
        for special in ["fifo", "dir"] {
            std::fs::remove_file(t).expect("rm");
            let made = if special == "fifo" { Command::new("mkfifo").arg(t).status() } else { Command::new("mkdir").arg(t).status() };
            assert!(made.expect("make").success());
            let out = dir.join("report");
            let mut c = gnrel();
            c.args(["study-report", "--force", "--study"]).arg(&base).arg("--out").arg(&out);
            let (code, err) = run_limited(c, Duration::from_secs(90));
            check(&format!("study {} as a {special}", t.display()), code, &err, &out, &products);
            tally.add(code, &err);
            let _ = std::fs::remove_dir_all(t).or_else(|_| std::fs::remove_file(t));
            let _ = std::fs::remove_dir_all(&out);
            std::fs::write(t, &originals[targets.iter().position(|x| x == t).expect("target")]).expect("restore");
        }
    }
    tally.report("a study's files", 10, 4);
}

#[test]
fn checkpoints_given_to_export() {
    let dir = tmp("checkpoints");
    let run = dir.join("run");
    let status =
        gnrel().args(small_train(&[])).args(["--steps", "300", "--out"]).arg(&run).stdout(Stdio::null()).stderr(Stdio::null()).status();
    assert!(status.expect("train").success());
    let good = std::fs::read(run.join("checkpoint.bin")).expect("checkpoint");
    let mut rng = Pcg64::seed_from_u64(4);
    let mut inputs: Vec<PathBuf> = specials(&dir);
    for k in 0..cases() / 12 {
        let mut b = mutate_bytes(&good, &mut rng);
        if k % 2 == 0 && b.len() > 20 {
            // The checksum made valid again: the decoder and the shape checks are reached.
            let len = (b.len() - 20) as u64;
            b[8..16].copy_from_slice(&len.to_le_bytes());
            let crc = gnrel_runtime::crc32(&b[20..]);
            b[16..20].copy_from_slice(&crc.to_le_bytes());
        }
        let f = dir.join(format!("m{k}.bin"));
        std::fs::write(&f, b).expect("write");
        inputs.push(f);
    }
    let out = dir.join("out");
    std::fs::create_dir_all(&out).expect("out");
    let tally = feed("checkpoint", &inputs, &dir, &out, &["p.gnrl", "p.manifest.json"], |f| {
        let mut c = gnrel();
        c.args(["export", "--force", "--eval-episodes", "1"]).arg(f).arg("--out").arg(out.join("p.gnrl"));
        c
    });
    tally.report("checkpoints", 0, 3);
}

#[test]
fn mjcf_given_to_graph() {
    let dir = tmp("mjcf");
    let xml = root().join(".mujoco/assets/half_cheetah.xml");
    let good = std::fs::read(&xml).expect("the set-up links gymnasium's assets");
    let mut rng = Pcg64::seed_from_u64(5);
    let mut inputs: Vec<PathBuf> = specials(&dir);
    for k in 0..cases() / 12 {
        let f = dir.join(format!("m{k}.xml"));
        std::fs::write(&f, mutate_bytes(&good, &mut rng)).expect("write");
        inputs.push(f);
    }
    let tally = feed("mjcf", &inputs, &dir, &dir, &[], |f| {
        let mut c = gnrel();
        c.args(["graph", "--env", "half-cheetah", "--json", "--xml"]).arg(f);
        c
    });
    tally.report("MJCF", 1, 3);
}

#[test]
fn study_files_given_to_the_driver() {
    let dir = tmp("toml");
    let good = "name = \"f\"\nrobot = \"half-cheetah\"\nseeds = [1, 2]\nfaults = [\"sensor:torso\", \"actuator:bthigh:weak=0.5\"]\nmode = \"scratch\"\nsteps = 1000\neval_every = 500\neval_episodes = 1\n[train]\nwidth = 8\ncritic_hidden = [32, 32]\n";
    let mut rng = Pcg64::seed_from_u64(6);
    let driver = root().join("tools/study/gnrel_study.py");
    let mut tally = Tally::default();
    let values = ["true", "-5", "1e999", "nan", "\"\"", "[true, false]", "[]", "{}", "\"sensor:nope\"", "18446744073709551616", "\"../x\""];
    for k in 0..cases() / 40 {
        let mut lines: Vec<String> = good.lines().map(str::to_owned).collect();
        let i = rng.random_range(0..lines.len());
        if k % 2 == 0 {
            if let Some((key, _)) = lines[i].split_once(" = ") {
                lines[i] = format!("{key} = {}", values[rng.random_range(0..values.len())]);
            }
        } else {
            lines = String::from_utf8_lossy(&mutate_bytes(good.as_bytes(), &mut rng)).lines().map(str::to_owned).collect();
        }
        let f = dir.join(format!("m{k}.toml"));
        std::fs::write(&f, lines.join("\n") + "\n").expect("write");
        let mut c = Command::new(python());
        c.arg(&driver).arg("plan").arg(&f).arg("--out").arg(dir.join("o"));
        let (code, err) = run_limited(c, Duration::from_secs(60));
        check(&format!("study file case {k} ({})", f.display()), code, &err, &dir, &[]);
        assert!(!err.contains("Traceback"), "study file case {k}: a traceback\n{err}");
        assert!(!dir.join("o").exists(), "study file case {k}: plan wrote the study directory");
        tally.add(code, &err);
    }
    tally.report("study files", 1, 3);
}

/// Robot files — the example crawler and the Menagerie Go1 and Panda, with their keyframes,
/// servo actions around a keyframe, a fixed gripper, a target velocity, health ranges and
/// sensors — with a key's value replaced by a hostile one, a line deleted or doubled, or bytes
/// mutated, given to `trace` (which builds the robot, resets from its keyframe and steps it).
#[test]
fn robot_files_given_to_trace() {
    let dir = tmp("robot-files");
    let crawler = root().join("examples/robots/crawler");
    let crawler_text = std::fs::read_to_string(crawler.join("crawler.toml"))
        .expect("crawler.toml")
        .replace("mjcf = \"crawler.xml\"", &format!("mjcf = \"{}\"", crawler.join("crawler.xml").display()));
    let menagerie = root().join("examples/robots/menagerie");
    let goods: Vec<String> = std::iter::once(crawler_text)
        .chain(["go1-walk.toml", "panda.toml"].iter().map(|f| std::fs::read_to_string(menagerie.join(f)).expect("robot file")))
        .collect();
    let values = [
        "true",
        "-5",
        "0",
        "1e308",
        "-1e308",
        "nan",
        "inf",
        "\"\"",
        "[]",
        "{}",
        "[1.0, 2.0, 3.0]",
        "\"keyframe\"",
        "\"body:nope\"",
        "\"qpos[99999]\"",
        "18446744073709551616",
        "\"../../etc/passwd\"",
        "\"menagerie:../x.xml\"",
    ];
    let mut rng = Pcg64::seed_from_u64(8);
    let mut inputs = specials(&dir);
    for k in 0..cases() / 12 {
        let good = &goods[k % goods.len()];
        let mut lines: Vec<String> = good.lines().filter(|l| !l.trim_start().starts_with('#')).map(str::to_owned).collect();
        let i = rng.random_range(0..lines.len());
        match k % 4 {
            0 | 1 => {
                if let Some((key, _)) = lines[i].split_once(" = ") {
                    lines[i] = format!("{key} = {}", values[rng.random_range(0..values.len())]);
                }
            }
            2 => {
                if rng.random_bool(0.5) {
                    lines.remove(i);
                } else {
                    let l = lines[i].clone();
                    lines.insert(i, l);
                }
            }
            _ => lines = String::from_utf8_lossy(&mutate_bytes(good.as_bytes(), &mut rng)).lines().map(str::to_owned).collect(),
        }
        let f = dir.join(format!("r{k}.toml"));
        std::fs::write(&f, lines.join("\n") + "\n").expect("write");
        inputs.push(f);
    }
    let tally = feed("robot files", &inputs, &dir, &dir, &[], |f| {
        let mut c = gnrel();
        c.arg("--robot").arg(f).args(["trace", "--policy", "random", "--steps", "3"]);
        c
    });
    tally.report("robot files", 1, 5);
}

/// Fault specs — the servo modes (`limp`, `locked`, `weak=K`, `stuck`) and the sensor modes of
/// the Go1, with onsets — mutated (a part replaced by a hostile one, bytes flipped, cut) and given
/// to `trace --fault` on the Go1: every one exits 0 or 2, none hangs.
#[test]
fn fault_specs_given_to_trace() {
    let robot = root().join("examples/robots/menagerie/go1-walk.toml");
    let goods = [
        "actuator:FR_calf:locked@300",
        "actuator:FL_thigh:limp",
        "actuator:RR_hip:weak=0.5@10",
        "actuator:RL_calf:stuck",
        "sensor:trunk:noisy=0.5",
        "sensor:FR_calf:bias=-1.25@7",
    ];
    let parts = [
        "",
        ":",
        "@",
        "@-1",
        "@18446744073709551616",
        "weak=nan",
        "weak=1e308",
        "noisy=-1",
        "bias=inf",
        "locked=2",
        "FR_calf\u{1b}[2J",
        "trunk:",
        "::",
        "sensor",
        "actuator",
    ];
    let mut rng = Pcg64::seed_from_u64(9);
    let (mut accepted, mut refused) = (0, 0);
    for k in 0..cases() / 30 {
        let good = goods[k % goods.len()];
        let spec = match k % 4 {
            // The spec as written: each mode of the vocabulary runs.
            3 => good.to_owned(),
            0 => {
                let mut pieces: Vec<&str> = good.split(':').collect();
                let i = rng.random_range(0..pieces.len());
                pieces[i] = parts[rng.random_range(0..parts.len())];
                pieces.join(":")
            }
            1 => String::from_utf8_lossy(&mutate_bytes(good.as_bytes(), &mut rng)).into_owned(),
            _ => good[..rng.random_range(0..good.len())].to_owned() + parts[rng.random_range(0..parts.len())],
        };
        let mut c = gnrel();
        c.arg("--robot").arg(&robot).args(["trace", "--policy", "random", "--steps", "3", "--fault", &spec]);
        let (code, err) = run_limited(c, Duration::from_secs(60));
        assert!(matches!(code, Some(0 | 2)), "fault {spec:?}: exit {code:?}: {err}");
        if code == Some(0) { accepted += 1 } else { refused += 1 }
    }
    eprintln!("fault specs: {accepted} accepted, {refused} refused");
    assert!(accepted > 0 && refused > 0, "{accepted} accepted, {refused} refused: the mutations test one side only");
}
