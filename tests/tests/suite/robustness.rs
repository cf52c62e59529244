//! Fault injection against everything gnrel writes and reads: concurrent trainers,
//! missing or truncated products before `--resume`, a full disk (a small tmpfs in a private
//! mount namespace), clobbering, outputs equal to inputs, huge and infinite inputs, settings
//! that cannot work, interrupts. Each case asserts the exit status, the message, and that
//! nothing was lost or left half-written.
use gnrel_models::robot::BuiltIn;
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
    let policy = shipped(BuiltIn::HalfCheetah.robot());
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
    std::fs::copy(shipped(BuiltIn::HalfCheetah.robot()), &blob).expect("copy");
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
    assert!(err.contains("10737418240 bytes is more than any policy blob can be (at most 4458752 bytes)"), "{err}");
    let (code, _, err) = gnrel_run(&["export", "/dev/zero", "--out", s(&big.with_file_name("x.gnrl"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a regular file"), "{err}");
    // A .gnrl given to export is a blob to re-encode, refused by the blob's size cap; anything
    // else is a checkpoint, refused by its header.
    let (code, _, err) = gnrel_run(&["export", s(&big), "--weights", "int8", "--out", s(&big.with_file_name("x.gnrl"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("more than any policy blob can be"), "{err}");
    let big_ckpt = big.with_file_name("big.bin");
    std::fs::File::create(&big_ckpt).and_then(|f| f.set_len(10 << 30)).expect("sparse 10 GB file");
    let (code, _, err) = gnrel_run(&["export", s(&big_ckpt), "--out", s(&big.with_file_name("x.gnrl"))]);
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
    let (code, _, err) = gnrel_run(&["eval", "--policy", s(&shipped(BuiltIn::HalfCheetah.robot())), "--episodes", "0"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--episodes must be in 1..=100000, got 0"), "{err}");
}

#[test]
fn a_file_output_into_a_missing_directory_is_refused_before_the_work() {
    let base = tmp("no-parent");
    let missing = base.join("missing");
    let blob = shipped(BuiltIn::HalfCheetah.robot());
    let (file, png) = (missing.join("out"), missing.join("out.png"));
    let cases: [&[&str]; 3] = [
        &["trace", "--policy", s(&blob), "--steps", "5", "--out", s(&file)],
        &["demo", "--policy", s(&blob), "--steps", "5", "--heatmap", s(&png)],
        &["graph", "--env", "half-cheetah", "--out", s(&file)],
    ];
    for args in cases {
        let (code, _, err) = gnrel_run(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains("does not exist; create it first") && err.contains(s(&missing)), "{args:?}: {err}");
        assert!(!missing.exists(), "{args:?}: created the directory");
    }
    std::fs::remove_dir_all(&base).ok();
}

#[test]
fn demo_refuses_what_it_cannot_do() {
    let walker = shipped(BuiltIn::Walker2d.robot());
    let png = tmp("demo").join("h.png");
    let (jpg, bare) = (png.with_extension("jpg").display().to_string(), png.with_extension("").display().to_string());
    let cases: [(Vec<&str>, i32, &str); 6] = [
        (vec!["--steps", "20", "--heatmap", "/proc/x.png"], 2, "/proc/x.png: cannot lock"),
        (
            vec!["--policy", s(&walker), "--env", "half-cheetah", "--heatmap", s(&png)],
            2,
            "--env half-cheetah applies to --policy random only",
        ),
        (vec!["--steps", "0", "--heatmap", s(&png)], 2, "--steps must be in 1..=1000"),
        (vec!["--steps", "2000", "--heatmap", s(&png)], 2, "--steps must be in 1..=1000"),
        // Not a PNG name: refused before the episode (a .jpg was written as a JPEG, a name
        // without an extension failed after the episode with exit 1).
        (vec!["--steps", "20", "--heatmap", &jpg], 2, "is not a PNG file name"),
        (vec!["--steps", "20", "--heatmap", &bare], 2, "is not a PNG file name"),
    ];
    for (args, want_code, want) in cases {
        let (code, out, err) = run(gnrel().arg("demo").args(&args));
        assert_eq!(code, want_code, "{args:?}: {err}");
        assert!(err.contains(want) && !err.contains("Os {"), "{args:?}: {err}");
        assert!(!out.contains("relevance heatmap"), "{args:?}: no half report");
    }
    assert!(!png.exists() && !Path::new(&jpg).exists() && !Path::new(&bare).exists());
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

// ---- The analysis surfaces: calibrate, faults --critic, study-report, explain. ----

fn committed_sweep(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../results/reports/faults").join(name).join("faults.json")
}

fn json_of(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read")).expect("json")
}

fn write_json(p: &Path, v: &Value) -> PathBuf {
    std::fs::write(p, serde_json::to_string_pretty(v).expect("json")).expect("write");
    p.to_owned()
}

/// What a refused command leaves in `dir`: nothing but the inputs put there.
fn names_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir).expect("dir").flatten().map(|e| e.file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn counts_and_strengths_that_cannot_work_are_refused_before_any_episode() {
    let t0 = Instant::now();
    let out = tmp("counts");
    let hc = shipped(BuiltIn::HalfCheetah.robot());
    for episodes in ["1000000000000", "18446744073709551615", "100001"] {
        let (code, _, err) = gnrel_run(&["faults", "--policy", s(&hc), "--episodes", episodes, "--out", s(&out.join("r"))]);
        assert_eq!(code, 2, "{episodes}: {err}");
        assert!(err.contains("--episodes must be in 1..=100000"), "{err}");
    }
    for fault in ["sensor:torso:bias=1e300", "sensor:torso:noisy=101", "sensor:torso:bias=-100.5", "actuator:bthigh:weak=1.5"] {
        let (code, _, err) = gnrel_run(&["eval", "--policy", s(&hc), "--episodes", "1", "--fault", fault]);
        assert_eq!(code, 2, "{fault}: {err}");
        assert!(err.contains("invalid fault"), "{err}");
    }
    // --out that can never hold a report: refused before the nominal run, creating nothing.
    let file = out.join("a-file");
    std::fs::write(&file, "x").expect("file");
    let (code, _, err) = gnrel_run(&["faults", "--policy", s(&hc), "--episodes", "10", "--out", s(&file)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a directory"), "{err}");
    assert_eq!(names_in(&out), ["a-file"]);
    assert!(t0.elapsed() < Duration::from_secs(20), "refusals come before the work: {:?}", t0.elapsed());
}

#[test]
fn a_report_directory_is_held_by_one_run_and_cleans_what_a_killed_one_left() {
    let dir = tmp("held");
    let out = dir.join("report");
    std::fs::create_dir_all(&out).expect("dir");
    let hc = shipped(BuiltIn::HalfCheetah.robot());
    let args = ["explain", "--policy", s(&hc), "--episodes", "1", "--out", s(&out)];
    {
        let _held = gnrel_files::ReportDir::open(&out).expect("another run holds it");
        let (code, _, err) = gnrel_run(&args);
        assert_eq!(code, 2, "{err}");
        assert!(err.contains("in use by another gnrel process"), "{err}");
    }
    // A killed run's temporaries (pid beyond any Linux pid) are gone after the next run.
    std::fs::write(out.join(".tmp-4194321-explain.json"), "half").expect("leftover");
    std::fs::create_dir_all(out.join(".tmp-study-report-4194321")).expect("leftover dir");
    let (code, _, err) = gnrel_run(&args);
    assert_eq!(code, 0, "{err}");
    assert_eq!(names_in(&out), [".lock", "explain.json", "heatmap.csv", "heatmap.png", "importance.png"]);
}

/// One writer per output file: while another gnrel holds a blob's path (and its manifest's),
/// `export` and `calibrate` into it are refused before any work, and write nothing; once it is
/// free they write, and leave no lock file behind.
#[test]
fn an_output_file_is_written_by_one_process_at_a_time() {
    let dir = tmp("one-writer");
    let hc = shipped(BuiltIn::HalfCheetah.robot());
    let out = dir.join("twin.gnrl");
    let export = ["export", s(&hc), "--weights", "f16", "--out", s(&out), "--eval-episodes", "1"];
    let calibrate = ["calibrate", "--policy", s(&hc), "--detector", "--out", s(&out)];
    for (what, args) in [("export", &export[..]), ("calibrate", &calibrate[..])] {
        let _held = gnrel_files::OutputLock::acquire(&out.with_extension("manifest.json")).expect("another writer holds the manifest");
        let (code, _, err) = gnrel_run(args);
        assert_eq!(code, 2, "{what}: {err}");
        assert!(err.contains("twin.manifest.json is in use by another gnrel process"), "{what}: {err}");
        assert!(!out.exists(), "{what}: nothing written");
    }
    let (code, _, err) = gnrel_run(&export);
    assert_eq!(code, 0, "{err}");
    assert_eq!(names_in(&dir), ["twin.gnrl", "twin.manifest.json"], "no lock file stays");
}

#[test]
fn calibration_refuses_sweeps_that_are_not_what_they_say() {
    let dir = tmp("calibrate");
    let hc = shipped(BuiltIn::HalfCheetah.robot());
    // The blob and its manifest as an input pair, in a directory of their own.
    let blob = dir.join("p.gnrl");
    std::fs::copy(&hc, &blob).expect("blob");
    std::fs::copy(hc.with_extension("manifest.json"), dir.join("p.manifest.json")).expect("manifest");
    let s2 = committed_sweep("half_cheetah_s2");
    let mut v = json_of(&s2);
    v["faults"] = Value::Array(vec![]);
    let empty = write_json(&dir.join("empty.json"), &v);
    let mut v = json_of(&committed_sweep("walker2d_s2"));
    v["env"] = "HalfCheetah-v5".into();
    let relabelled = write_json(&dir.join("relabelled.json"), &v);
    let copy = dir.join("copy.json");
    std::fs::copy(&s2, &copy).expect("copy");
    let mut v = json_of(&s2);
    let first = v["faults"][0].clone();
    v["faults"].as_array_mut().expect("faults").push(first);
    let twice_inside = write_json(&dir.join("twice.json"), &v);
    let other_path = s2.parent().expect("dir").join("..").join("half_cheetah_s2").join("faults.json");
    let (new, walker, input_manifest) = (dir.join("new.gnrl"), committed_sweep("walker2d_s2"), dir.join("p.manifest.json"));
    let cal = |extra: &[&str]| {
        let mut a = vec!["calibrate", "--policy", s(&blob), "--out", s(&new)];
        a.extend_from_slice(extra);
        gnrel_run(&a)
    };
    let cases: [(&[&str], &str); 7] = [
        (&["--faults", s(&empty)], "hold no faults"),
        (&["--faults", s(&walker)], "a sweep of Walker2d-v5"),
        (&["--faults", s(&relabelled)], "is not one of HalfCheetah-v5's"),
        (&["--faults", s(&s2), "--faults", s(&other_path)], "the same sweep as"),
        (&["--faults", s(&s2), "--held-out", s(&copy)], "the same sweep as"),
        (&["--faults", s(&twice_inside)], "appears twice"),
        (&["--faults", s(&s2), "--json", s(&input_manifest), "--force"], "is also an input"),
    ];
    let before = std::fs::read(dir.join("p.manifest.json")).expect("manifest");
    for (extra, want) in cases {
        let (code, _, err) = cal(extra);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(err.contains(want), "{extra:?}: {err}");
        assert!(!dir.join("new.gnrl").exists() && !dir.join("new.manifest.json").exists(), "{extra:?}");
    }
    assert_eq!(std::fs::read(dir.join("p.manifest.json")).expect("manifest"), before, "the input's manifest is untouched");
    // Malformed JSON is bad input (exit 2), not a failure.
    for (k, text) in [
        "{\"schema\": \"gnrel-faults\", \"schema_ver",
        "NaN",
        "{\"a\": 1e999}",
        "\u{1}\u{2}garbage",
        "{\"schema\": \"gnrel-faults\", \"schema_version\": 2, \"faults\": {}}",
    ]
    .iter()
    .enumerate()
    {
        let f = dir.join(format!("bad{k}.json"));
        std::fs::write(&f, text).expect("write");
        let (code, _, err) = cal(&["--faults", s(&f)]);
        assert_eq!(code, 2, "{text}: {err}");
    }
    // A sweep without a critical fault fits thresholds the blob can hold (at most 1).
    let mut v = json_of(&s2);
    for f in v["faults"].as_array_mut().expect("faults") {
        if f["measured_band"] == "critical" {
            f["measured_band"] = "major".into();
        }
    }
    let mild = write_json(&dir.join("mild.json"), &v);
    let (code, _, err) = cal(&["--faults", s(&mild)]);
    assert_eq!(code, 0, "{err}");
    let m = json_of(&dir.join("new.manifest.json"));
    let t = &m["provenance"]["calibration"]["thresholds"];
    assert!((0..3).all(|i| t[i].as_f64().is_some_and(|x| (0.0..=1.0).contains(&x))), "{t}");
}

#[test]
fn a_study_report_refuses_studies_and_sweeps_that_do_not_fit_and_never_hangs() {
    let base = tmp("study");
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("../results/studies/scratch-half-cheetah");
    let copy = |name: &str| {
        let d = base.join(name);
        let (code, _, err) = run(Command::new("cp").arg("-r").arg(&src).arg(&d));
        assert_eq!(code, 0, "{err}");
        let _ = std::fs::remove_dir_all(d.join("report"));
        d
    };
    let report = |study: &Path, extra: &[&str]| {
        let mut a = vec!["study-report", "--study", s(study)];
        a.extend_from_slice(extra);
        gnrel_run(&a)
    };
    // Another robot's sweep.
    let d = copy("robot");
    let (code, _, err) = report(&d, &["--faults", s(&committed_sweep("walker2d"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a sweep of Walker2d-v5, the study is of HalfCheetah-v5"), "{err}");
    assert!(!d.join("report").join("report.json").exists());
    // A job given twice would count one run as two seeds; a run directory outside the study.
    for (name, edit) in [("twice", 0), ("outside", 1)] {
        let d = copy(name);
        let mut plan = json_of(&d.join("study.json"));
        let jobs = plan["jobs"].as_array_mut().expect("jobs");
        if edit == 0 {
            let first = jobs[0].clone();
            jobs.push(first);
        } else {
            jobs[0]["out"] = "../../etc".into();
        }
        write_json(&d.join("study.json"), &plan);
        let (code, _, err) = report(&d, &[]);
        assert_eq!(code, 2, "{name}: {err}");
        assert!(err.contains(if edit == 0 { "appears twice" } else { "not a path inside the study" }), "{err}");
    }
    // A FIFO for the driver's log and an absurd but finite return: the report still finishes.
    let d = copy("fifo");
    std::fs::remove_file(d.join("jobs.jsonl")).expect("rm");
    let (code, _, err) = run(Command::new("mkfifo").arg(d.join("jobs.jsonl")));
    assert_eq!(code, 0, "{err}");
    let plan = json_of(&d.join("study.json"));
    let summary = d.join(plan["jobs"][0]["out"].as_str().expect("out")).join("summary.json");
    let mut v = json_of(&summary);
    v["final_eval"]["return_mean"] = 1.7e308.into();
    write_json(&summary, &v);
    let t0 = Instant::now();
    let (code, _, err) = report(&d, &[]);
    assert_eq!(code, 0, "{err}");
    assert!(t0.elapsed() < Duration::from_secs(60), "{:?}", t0.elapsed());
    // Malformed plans are bad input.
    let d = copy("malformed");
    std::fs::write(d.join("study.json"), "{\"study\": {\"name\": 3}").expect("write");
    let (code, _, err) = report(&d, &[]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn the_critics_must_come_from_the_policys_robot_and_a_refused_init_leaves_nothing() {
    let dir = tmp("critic");
    let run_dir = dir.join("walker");
    let (code, _, err) = run(&mut train_cmd(300, &run_dir, &[]));
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = gnrel_run(&[
        "faults",
        "--policy",
        s(&shipped(BuiltIn::HalfCheetah.robot())),
        "--episodes",
        "1",
        "--critic",
        s(&run_dir.join("checkpoint.bin")),
        "--out",
        s(&dir.join("r")),
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a checkpoint of Walker2d-v5, the policy is for HalfCheetah-v5"), "{err}");
    assert!(!dir.join("r").exists(), "refused before the report directory was made");
    // A Walker2d run from the HalfCheetah blob: refused, and no run directory (nor .lock) left.
    let out = dir.join("init");
    let (code, _, err) = run(&mut train_cmd(300, &out, &["--init-from", s(&shipped(BuiltIn::HalfCheetah.robot()))]));
    assert_eq!(code, 2, "{err}");
    assert!(!out.exists(), "{err}");
}

#[test]
fn mjcf_paths_that_are_not_files_say_what_they_are() {
    let dir = tmp("mjcf");
    let (code, _, err) = gnrel_run(&["graph", "--env", "half-cheetah", "--xml", s(&dir)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("a directory, not an MJCF file"), "{err}");
    let (code, _, err) = gnrel_run(&["graph", "--env", "half-cheetah", "--xml", "/dev/null"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a regular file"), "{err}");
    // A name that is not UTF-8 (found by the fuzz suite: mujoco-rs unwrapped it and panicked).
    let xml = dir.join("latin1.xml");
    std::fs::write(&xml, b"<mujoco model=\"caf\xe9\"><worldbody><body name=\"b\xff\"><geom size=\"1\"/></body></worldbody></mujoco>")
        .expect("write");
    let (code, _, err) = gnrel_run(&["graph", "--env", "half-cheetah", "--xml", s(&xml)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not UTF-8") && !err.contains("panicked"), "{err}");
}

#[test]
fn a_blob_whose_weights_overflow_on_the_robots_observations_is_bad_input() {
    // Found by the fuzz suite: a blob with a valid checksum whose weights are finite but huge
    // exited 1 mid-episode, as if gnrel had failed.
    let graph = gnrel_models::RobotGraph::for_robot(&BuiltIn::HalfCheetah.robot()).expect("graph");
    let mut w = gnrel_reference::PolicyWeights::random(graph.topology(), 8, gnrel_runtime::Aggregation::Sum, 1);
    for layer in &mut w.layers {
        for x in layer.iter_mut() {
            *x *= 1e30;
        }
    }
    let f = tmp("overflow").join("huge.gnrl");
    std::fs::write(&f, w.to_blob().expect("blob")).expect("write");
    let (code, _, err) = gnrel_run(&["eval", "--policy", s(&f), "--episodes", "1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("cannot drive this robot"), "{err}");
}
