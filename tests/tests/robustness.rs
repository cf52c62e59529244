//! Fault injection against everything gnrel writes and reads (issue #11): concurrent trainers,
//! missing or truncated products before `--resume`, a full disk (a small tmpfs in a private
//! mount namespace), clobbering, outputs equal to inputs, huge and infinite inputs, settings
//! that cannot work, interrupts. Each case asserts the exit status, the message, and that
//! nothing was lost or left half-written.
use gnrel_models::robot::Robot;
use gnrel_tests::{gnrel, shipped, small_train};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-robust-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

fn train_cmd(steps: u64, out: &Path, extra: &[&str]) -> Command {
    let mut c = gnrel();
    c.args(small_train(extra)).args(["--steps", &steps.to_string(), "--out"]).arg(out);
    c
}

fn run(c: &mut Command) -> (i32, String, String) {
    let o: Output = c.output().expect("run gnrel");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn gnrel_run(args: &[&str]) -> (i32, String, String) {
    run(gnrel().args(args))
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// Waits until `cond` holds (or panics after `secs`).
fn wait_for(secs: u64, what: &str, mut cond: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !cond() {
        assert!(t0.elapsed() < Duration::from_secs(secs), "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Every line of a curve parses as a JSON object with a step.
fn assert_curve_whole(path: &Path) {
    let text = std::fs::read_to_string(path).expect("curve");
    assert!(text.is_empty() || text.ends_with('\n'), "torn last line in {}", path.display());
    for l in text.lines() {
        let v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{}: bad line {l:?}: {e}", path.display()));
        assert!(v["step"].is_u64(), "{l}");
    }
}

/// No temporaries (`.tmp-*`) are left in `dir`.
fn assert_no_temporaries(dir: &Path) {
    for e in std::fs::read_dir(dir).expect("dir").flatten() {
        assert!(!e.file_name().to_string_lossy().starts_with(".tmp-"), "temporary left: {}", e.path().display());
    }
}

fn finished_run(name: &str) -> PathBuf {
    let dir = tmp(name).join("run");
    let (code, _, err) = run(&mut train_cmd(1200, &dir, &["--checkpoint-every", "300"]));
    assert_eq!(code, 0, "{err}");
    dir
}

#[test]
fn a_run_directory_belongs_to_one_trainer() {
    let dir = tmp("concurrent").join("run");
    // Long enough to still be running while the second trainer tries; stopped by SIGINT.
    let a: Child = train_cmd(200_000, &dir, &[]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("spawn");
    let lock = dir.join(".lock");
    wait_for(60, "the first trainer's lock", || std::fs::read_to_string(&lock).is_ok_and(|p| p.trim() == a.id().to_string()));
    wait_for(60, "the first trainer's curve", || std::fs::metadata(dir.join("curve.jsonl")).is_ok_and(|m| m.len() > 0));
    for extra in [&["--seed", "2"][..], &["--force"], &["--resume"]] {
        let (code, _, err) = run(&mut train_cmd(200_000, &dir, extra));
        assert_eq!(code, 2, "{extra:?}: {err}");
        let held = err.contains(&format!("in use by another gnrel process (pid {})", a.id()));
        assert!(held || (extra == ["--resume"] && err.contains("nothing to resume")), "{extra:?}: {err}");
    }
    let status = Command::new("kill").args(["-INT", &a.id().to_string()]).status().expect("kill");
    assert!(status.success());
    let o = a.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(130), "{}", String::from_utf8_lossy(&o.stderr));
    let config: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("config.json")).expect("config")).expect("json");
    assert_eq!(config["config"]["seed"], 3, "the refused trainers changed nothing");
    assert_curve_whole(&dir.join("curve.jsonl"));
    // Released on exit: the run can be continued now, by one process.
    let (code, _, err) = run(&mut train_cmd(6000, &dir, &["--resume"]));
    assert_eq!(code, 0, "{err}");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary")).expect("json");
    assert_eq!(summary["seed"], 3);
}

#[test]
fn resume_refuses_missing_or_damaged_products() {
    let dir = finished_run("products");
    let ckpt = std::fs::read(dir.join("checkpoint.bin")).expect("checkpoint");
    let curve = std::fs::read(dir.join("curve.jsonl")).expect("curve");
    let resume = |dir: &Path| run(&mut train_cmd(1500, dir, &["--resume", "--checkpoint-every", "300"]));

    std::fs::remove_file(dir.join("curve.jsonl")).expect("rm");
    let (code, _, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("curve.jsonl: cannot resume: the learning curve is missing; nothing was changed"), "{err}");
    assert!(!dir.join("curve.jsonl").exists(), "resume must not create a curve it refused");

    std::fs::write(dir.join("curve.jsonl"), &curve[..curve.len() / 2]).expect("short curve");
    let (code, _, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot resume") && err.contains("learning curve has"), "{err}");
    assert_eq!(std::fs::read(dir.join("curve.jsonl")).expect("curve").len(), curve.len() / 2, "no padding, no repair");

    let mut garbled = curve.clone();
    garbled[10] = b'#';
    std::fs::write(dir.join("curve.jsonl"), &garbled).expect("garbled curve");
    let (code, _, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot resume: line 1"), "{err}");

    std::fs::write(dir.join("curve.jsonl"), &curve).expect("curve back");
    let config = std::fs::read(dir.join("config.json")).expect("config");
    std::fs::remove_file(dir.join("config.json")).expect("rm");
    let (code, _, err) = resume(&dir);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("config.json: cannot resume"), "{err}");
    std::fs::write(dir.join("config.json"), &config).expect("config back");

    assert_eq!(std::fs::read(dir.join("checkpoint.bin")).expect("checkpoint"), ckpt, "the checkpoint is untouched by refusals");
    let (code, _, err) = resume(&dir);
    assert_eq!(code, 0, "{err}");
    assert_curve_whole(&dir.join("curve.jsonl"));
}

/// Runs `gnrel ARGS…` in a private mount namespace with a `size` tmpfs mounted at `mnt`
/// (`MNT` in ARGS is replaced by it), then copies what it left into `copy`; returns the exit
/// status and stderr.
fn on_full_disk(size: &str, prefill_kb: usize, args: &[&str], copy: &Path) -> (i32, String) {
    let mnt = tmp("mnt");
    let exe = gnrel().get_program().to_owned();
    let args: Vec<String> = args.iter().map(|a| a.replace("MNT", s(&mnt))).collect();
    let script = format!(
        "mount -t tmpfs -o size={size} tmpfs {m} && \
         {{ [ {prefill_kb} -eq 0 ] || dd if=/dev/zero of={m}/.fill bs=1k count={prefill_kb} 2>/dev/null; }}; \
         \"$@\"; code=$?; rm -f {m}/.fill; cp -a {m}/. {c}/; exit $code",
        m = s(&mnt),
        c = s(copy),
    );
    let o = Command::new("unshare")
        .args(["-rm", "sh", "-c", &script, "sh"])
        .arg(exe)
        .args(&args)
        .output()
        .expect("unshare (util-linux) runs the full-disk cases in a private mount namespace");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn a_full_disk_leaves_nothing_half_written() {
    let policy = shipped(Robot::HalfCheetah);
    let run_dir = finished_run("full-disk-export");

    // trace: 300 lines with relevance do not fit in 64 KiB; the file is whole or absent.
    let copy = tmp("full-trace");
    let (code, err) = on_full_disk("64k", 0, &["trace", "--policy", s(&policy), "--steps", "300", "--out", "MNT/t.jsonl"], &copy);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("t.jsonl") && err.contains("No space left on device"), "{err}");
    assert!(!copy.join("t.jsonl").exists(), "a failed trace leaves no file");
    assert_no_temporaries(&copy);

    // export: blob + manifest + JSON dump appear together or not at all.
    let copy = tmp("full-export");
    let args = ["export", s(&run_dir), "--out", "MNT/p.gnrl", "--json", "MNT/p.json", "--eval-episodes", "1"];
    let (code, err) = on_full_disk("16k", 0, &args, &copy);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("No space left on device"), "{err}");
    for f in ["p.gnrl", "p.manifest.json", "p.json"] {
        assert!(!copy.join(f).exists(), "{f} written on a full disk");
    }
    assert_no_temporaries(&copy);

    // demo: no empty PNG, and a failure exit.
    let copy = tmp("full-demo");
    let (code, err) = on_full_disk("8k", 0, &["demo", "--steps", "20", "--heatmap", "MNT/h.png"], &copy);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("h.png") && !err.contains("Os {"), "{err}");
    assert!(!copy.join("h.png").exists());
    assert_no_temporaries(&copy);

    // train: the checkpoint does not fit; what is there is whole.
    let copy = tmp("full-train");
    let args = small_train(&["--steps", "1200", "--checkpoint-every", "300", "--out", "MNT/run"]);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, err) = on_full_disk("192k", 0, &args, &copy);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("checkpoint.bin") && err.contains("No space left on device"), "{err}");
    let run = copy.join("run");
    serde_json::from_str::<Value>(&std::fs::read_to_string(run.join("config.json")).expect("config")).expect("whole config.json");
    assert_curve_whole(&run.join("curve.jsonl"));
    assert!(!run.join("summary.json").exists());
    assert_no_temporaries(&run);
    if run.join("checkpoint.bin").exists() {
        // The last checkpoint that fitted is whole: it exports.
        let (code, _, err) = gnrel_run(&["export", s(&run), "--out", s(&copy.join("x.gnrl")), "--eval-episodes", "1"]);
        assert_eq!(code, 0, "the previous checkpoint must be intact: {err}");
    }
}

#[test]
fn existing_outputs_need_force_and_inputs_are_never_outputs() {
    let dir = tmp("clobber");
    let blob = dir.join("p.gnrl");
    std::fs::copy(shipped(Robot::HalfCheetah), &blob).expect("copy");
    let original = std::fs::read(&blob).expect("blob");
    for force in [false, true] {
        let mut args = vec!["trace", "--policy", s(&blob), "--steps", "3", "--out", s(&blob)];
        if force {
            args.push("--force");
        }
        let (code, _, err) = gnrel_run(&args);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("is also an input of this command"), "{err}");
    }
    assert_eq!(std::fs::read(&blob).expect("blob"), original, "the input survives");

    let out = dir.join("t.jsonl");
    std::fs::write(&out, "keep\n").expect("write");
    let (code, _, err) = gnrel_run(&["trace", "--env", "hopper", "--steps", "3", "--out", s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("exists; pass --force to replace it"), "{err}");
    assert_eq!(std::fs::read_to_string(&out).expect("out"), "keep\n");
    let (code, _, err) = gnrel_run(&["trace", "--env", "hopper", "--steps", "3", "--out", s(&out), "--force"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(std::fs::read_to_string(&out).expect("out").lines().count(), 3);

    let run_dir = finished_run("clobber-export");
    let x = dir.join("x.gnrl");
    let (code, _, err) = gnrel_run(&["export", s(&run_dir), "--out", s(&x), "--json", s(&x), "--force"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("name the same file"), "{err}");
    let (code, _, err) = gnrel_run(&["export", s(&run_dir), "--out", s(&run_dir.join("checkpoint.bin"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is also an input"), "{err}");
    assert!(!x.exists());
    let (code, _, err) = gnrel_run(&["export", s(&run_dir), "--out", s(&x), "--eval-episodes", "1"]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = gnrel_run(&["export", s(&run_dir), "--out", s(&x), "--eval-episodes", "1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("exists; pass --force"), "{err}");
}

#[test]
fn huge_and_infinite_inputs_are_refused_at_once() {
    let t0 = Instant::now();
    let (code, _, err) = gnrel_run(&["eval", "--policy", "/dev/zero"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("/dev/zero: not a regular file"), "{err}");
    let big = tmp("huge").join("big.gnrl");
    std::fs::File::create(&big).and_then(|f| f.set_len(10 << 30)).expect("sparse 10 GB file");
    let (code, _, err) = gnrel_run(&["eval", "--policy", s(&big)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("10737418240 bytes is more than any policy blob can be (at most 4147264 bytes)"), "{err}");
    let (code, _, err) = gnrel_run(&["export", "/dev/zero", "--out", s(&big.with_file_name("x.gnrl"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a regular file"), "{err}");
    let (code, _, err) = gnrel_run(&["export", s(&big), "--out", s(&big.with_file_name("x.gnrl"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a gnrel checkpoint"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(20), "refusals must not read the inputs");
}

#[test]
fn settings_that_cannot_work_are_refused_before_anything_is_created() {
    let base = tmp("settings");
    let cases: [(&[&str], &str); 8] = [
        (&["--width", "257"], "--width 257 is wider than the runtime reads (256)"),
        (&["--width", "100000"], "--width 100000"),
        (&["--critic-hidden", "100000,100000"], "of memory"),
        (&["--target-entropy", "NaN"], "--target-entropy NaN must be a finite number"),
        (&["--buffer-size", "10"], "--buffer-size 10 is smaller than --batch-size 32"),
        (&["--updates-per-step", "0"], "--updates-per-step must be at least 1"),
        (&["--gamma", "NaN"], "--gamma NaN"),
        (&["--final-eval-episodes", "0"], "--final-eval-episodes"),
    ];
    for (k, (extra, want)) in cases.iter().enumerate() {
        let out = base.join(format!("run{k}"));
        let (code, _, err) = run(&mut train_cmd(500, &out, extra));
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
        assert!(!out.exists(), "{extra:?}: the run directory was created");
    }
    let (code, _, err) = gnrel_run(&["eval", "--policy", s(&shipped(Robot::HalfCheetah)), "--episodes", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--episodes must be at least 1"), "{err}");
}

#[test]
fn demo_refuses_what_it_cannot_do() {
    let walker = shipped(Robot::Walker2d);
    let png = tmp("demo").join("h.png");
    let cases: [(Vec<&str>, i32, &str); 4] = [
        (vec!["--steps", "20", "--heatmap", "/proc/x.png"], 1, "/proc/x.png"),
        (
            vec!["--policy", s(&walker), "--env", "half-cheetah", "--heatmap", s(&png)],
            2,
            "--env half-cheetah applies to --policy random only",
        ),
        (vec!["--steps", "0", "--heatmap", s(&png)], 2, "--steps must be in 1..=1000"),
        (vec!["--steps", "2000", "--heatmap", s(&png)], 2, "--steps must be in 1..=1000"),
    ];
    for (args, want_code, want) in cases {
        let (code, out, err) = run(gnrel().arg("demo").args(&args));
        assert_eq!(code, want_code, "{args:?}: {err}");
        assert!(err.contains(want) && !err.contains("Os {"), "{args:?}: {err}");
        assert!(!out.contains("relevance heatmap"), "{args:?}: no half report");
    }
    assert!(!png.exists());
}

#[test]
fn interrupts_checkpoint_and_the_hints_agree() {
    // SIGINT: the current step finishes, a checkpoint is written, the message says how to go on.
    let dir = tmp("sigint").join("run");
    let child =
        train_cmd(200_000, &dir, &["--checkpoint-every", "100000"]).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("spawn");
    let curve = dir.join("curve.jsonl");
    wait_for(60, "the first curve lines", || std::fs::metadata(&curve).is_ok_and(|m| m.len() > 200));
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill");
    assert!(status.success());
    let o = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(err.contains("interrupted at step") && err.contains("--resume"), "{err}");
    assert!(dir.join("checkpoint.bin").exists());
    assert_curve_whole(&curve);
    let (code, _, err) = run(&mut train_cmd(4000, &dir, &["--resume", "--checkpoint-every", "100000"]));
    assert_eq!(code, 0, "{err}");

    // kill -9 before the first checkpoint: both hints say there is nothing to resume.
    let dir = tmp("kill9").join("run");
    let mut child =
        train_cmd(200_000, &dir, &["--checkpoint-every", "100000"]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().expect("spawn");
    wait_for(60, "the first curve lines", || std::fs::metadata(dir.join("curve.jsonl")).is_ok_and(|m| m.len() > 0));
    child.kill().expect("kill -9");
    let _ = child.wait();
    let (code, _, err) = run(&mut train_cmd(200_000, &dir, &["--checkpoint-every", "100000"]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("stopped before its first checkpoint") && err.contains("--force") && !err.contains("pass --resume"), "{err}");
    let (code, _, err) = run(&mut train_cmd(200_000, &dir, &["--resume"]));
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("nothing to resume"), "{err}");
}

#[test]
fn small_things_say_what_they_mean() {
    // --best names the step of the actor it exports.
    let dir = tmp("best").join("run");
    let (code, _, err) = run(&mut train_cmd(1200, &dir, &["--eval-every", "400", "--eval-episodes", "1"]));
    assert_eq!(code, 0, "{err}");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary")).expect("json");
    let step = summary["best_periodic_eval"]["step"].as_u64().expect("best step");
    let x = dir.with_file_name("best.gnrl");
    let (code, out, err) = gnrel_run(&["export", s(&dir), "--best", "--out", s(&x), "--eval-episodes", "1"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains(&format!("the actor of step {step}")), "{out}");

    // A missing checkpoint is named as such, not as a resume problem.
    let (code, _, err) = gnrel_run(&["export", s(&dir.join("missing.bin")), "--out", s(&dir.with_file_name("m.gnrl"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("missing.bin: no checkpoint (file not found)") && !err.contains("resume"), "{err}");

    // A closed pipe ends a trace quietly.
    let mut child =
        gnrel().args(["trace", "--env", "hopper", "--steps", "1000"]).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn");
    let mut first = [0u8; 64];
    std::io::Read::read_exact(child.stdout.as_mut().expect("stdout"), &mut first).expect("first bytes");
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(!err.contains("Broken pipe"), "{err}");

    // graph writes nothing unless asked to.
    let cwd = tmp("graph-cwd");
    let o = gnrel().current_dir(&cwd).args(["graph", "--env", "hopper", "--json"]).output().expect("graph");
    assert!(o.status.success());
    assert_eq!(std::fs::read_dir(&cwd).expect("cwd").count(), 0, "graph --json wrote files");
}
