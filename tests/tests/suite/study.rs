//! The Ray study driver (`tools/study/gnrel_study.py`) from the outside: a tiny study (2 jobs) on a
//! local Ray cluster, killed with SIGKILL (driver, Ray and the jobs) once both jobs have a
//! checkpoint, resubmitted, finishing with both jobs resumed (not restarted, not redone); a third
//! submission runs nothing; then `gnrel study-report` on the results.
use gnrel_tests::{gnrel, python};
use serde_json::Value;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-study-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

fn driver() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../tools/study/gnrel_study.py")
}

const STEPS: u64 = 12_000;

/// Two Walker2d seeds, tiny networks, checkpoints every 200 steps.
fn write_study(dir: &Path) -> PathBuf {
    let f = dir.join("tiny.toml");
    let text = format!(
        "name = \"tiny\"\nrobot = \"walker2d\"\nseeds = [1, 2]\nfaults = []\nmode = \"scratch\"\nsteps = {STEPS}\neval_every = 2000\n\
         eval_episodes = 1\n[train]\nwidth = 8\ncritic_hidden = [32, 32]\nbatch_size = 32\nlearning_starts = 200\n\
         checkpoint_every = 200\nfinal_eval_episodes = 1\nbuffer_size = 5000\n"
    );
    std::fs::write(&f, text).expect("study file");
    f
}

fn run_driver(study: &Path, out: &Path) -> Command {
    let mut c = Command::new(python());
    c.arg(driver()).arg("run").arg(study).arg("--out").arg(out).args(["--cpus", "2", "--progress-every", "2"]);
    c.arg("--gnrel").arg(gnrel().get_program());
    c
}

/// `gnrel_study.py plan STUDY --out OUT` with this build's gnrel.
fn plan(study: &Path, out: &Path) -> std::process::Output {
    Command::new(python())
        .arg(driver())
        .arg("plan")
        .arg(study)
        .arg("--out")
        .arg(out)
        .arg("--gnrel")
        .arg(gnrel().get_program())
        .output()
        .expect("plan")
}

fn jobs(out: &Path) -> Vec<Value> {
    std::fs::read_to_string(out.join("jobs.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).expect("json line"))
        .collect()
}

/// No process of the study (driver, Ray, the gnrel jobs) left: their command lines name `out`
/// or their Ray session; waits up to 20 s.
fn wait_gone(out: &Path) {
    let t = Instant::now();
    while t.elapsed() < Duration::from_secs(20) {
        let o = Command::new("pgrep").arg("-f").arg(out.to_str().expect("utf-8 path")).output().expect("pgrep");
        if o.stdout.is_empty() {
            return;
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    panic!("processes of the killed study still run after 20 s");
}

#[test]
fn a_killed_study_resumes_its_jobs_and_reports() {
    let dir = tmp("kill");
    let study = write_study(&dir);
    let out = dir.join("out");

    // The plan names both jobs, none started.
    let plan = plan(&study, &out);
    assert!(plan.status.success(), "{}", String::from_utf8_lossy(&plan.stderr));
    let text = String::from_utf8_lossy(&plan.stdout);
    assert_eq!(text.lines().filter(|l| l.trim_start().starts_with("fresh")).count(), 2, "{text}");

    // First submission, in its own process group, killed once both jobs have checkpointed.
    let mut child = run_driver(&study, &out)
        .process_group(0)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("driver");
    let ckpt = |seed: u64| out.join(format!("runs/nominal/seed-{seed}/checkpoint.bin"));
    let t = Instant::now();
    while !(ckpt(1).exists() && ckpt(2).exists()) {
        assert!(t.elapsed() < Duration::from_secs(120), "no checkpoints after 120 s");
        assert!(child.try_wait().expect("wait").is_none(), "the driver ended before both jobs checkpointed");
        std::thread::sleep(Duration::from_millis(100));
    }
    let group = child.id();
    let killed = Command::new("kill").args(["-KILL", "--", &format!("-{group}")]).status().expect("kill");
    assert!(killed.success());
    let _ = child.wait();
    wait_gone(&out);
    for seed in [1, 2] {
        assert!(
            !out.join(format!("runs/nominal/seed-{seed}/summary.json")).exists(),
            "seed {seed} finished before the kill: lengthen the jobs"
        );
    }

    // Resubmitted: both jobs resume from their checkpoints and finish.
    let o = run_driver(&study, &out).output().expect("driver");
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    let done = jobs(&out);
    assert_eq!(done.len(), 2, "{done:?}");
    for j in &done {
        assert_eq!(j["started"], "resume", "{j}");
        assert_eq!(j["returncode"], 0, "{j}");
    }
    for seed in [1, 2] {
        let s: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(format!("runs/nominal/seed-{seed}/summary.json"))).expect("summary"))
                .expect("json");
        assert_eq!(s["steps"], STEPS);
        let log = std::fs::read_to_string(out.join(format!("runs/nominal/seed-{seed}.log"))).expect("job log");
        assert!(log.contains("fresh: gnrel train") && log.contains("resume: gnrel train"), "{log}");
    }

    // A third submission finds everything done and runs nothing.
    let o = run_driver(&study, &out).output().expect("driver");
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 already done, 0 to run"), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(jobs(&out).len(), 2);

    // The report.
    let o = gnrel().args(["study-report", "--study"]).arg(&out).output().expect("report");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report/report.json")).expect("report")).expect("json");
    assert_eq!(r["schema"], "gnrel-study-report");
    let c = &r["conditions"][0];
    assert_eq!(c["condition"], "nominal");
    assert_eq!(c["final_returns"].as_array().map(Vec::len), Some(2));
    let curve = c["curve"].as_array().expect("curve");
    assert_eq!(curve.last().map(|p| p["step"].clone()), Some(Value::from(STEPS)));
    assert!(curve.len() >= 6, "evaluations every 2000 steps and the final one: {}", curve.len());
    assert!(r["timing"]["train_seconds"].as_f64() > Some(0.0));
    for f in ["curves.png", "final.csv", "welch.csv", "welch.png"] {
        assert!(out.join("report").join(f).exists(), "{f}");
    }
    // Again without --force: refused, nothing changed.
    let o = gnrel().args(["study-report", "--study"]).arg(&out).output().expect("report");
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bad_studies_are_refused_with_exit_2() {
    let dir = tmp("bad");
    for (text, needle) in [
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1, 1]\nsteps = 10\n", "distinct"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\nmode = \"fine-tune\"\n", "needs the policy"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\ncolour = 3\n", "unknown keys"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\n[train]\nseed = 4\n", "may not set seed"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\n", "missing key 'steps'"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = true\n", "steps must be a positive integer"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [true, false]\nsteps = 10\n", "distinct non-negative integers"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\neval_every = -5\n", "eval_every must be a positive integer"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\nfaults = [\"sensor:nope\"]\n", "no sensor named 'nope'"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\nfaults = [\"sensor:torso:bias=1e300\"]\n", "mode 'bias=1e300'"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\nfaults = [\"sensor:torso\", \"sensor:torso\"]\n", "given twice"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\nfaults = [\"sensor:torso:stuck@x\"]\n", "an onset is @STEP"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\nfaults = [\"sensor:torso@99999999\"]\n", "an onset is @STEP"),
        ("name = \"x\"\nrobot = \"humanoid\"\nseeds = [1]\nsteps = 10\n", "unknown environment 'humanoid'"),
        ("name = \"x\"\nseeds = [1]\nsteps = 10\n", "exactly one"),
        ("name = \"x\"\nrobot = \"ant\"\nrobot_file = \"examples/robots/crawler/crawler.toml\"\nseeds = [1]\nsteps = 10\n", "exactly one"),
        ("name = \"x\"\nrobot_file = \"examples/robots/nothing.toml\"\nseeds = [1]\nsteps = 10\n", "not found"),
        ("name = \"x\"\nrobot_file = \"robots/ant.toml\"\nseeds = [1]\nsteps = 10\n", "robot.name: 'Ant-v5' is the built-in robot"),
        ("name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\n[train]\nwidth = {a = 1}\n", "[train] width"),
    ] {
        let f = dir.join("bad.toml");
        std::fs::write(&f, text).expect("write");
        let o = Command::new(python()).arg(driver()).arg("plan").arg(&f).arg("--out").arg(dir.join("o")).output().expect("plan");
        assert_eq!(o.status.code(), Some(2), "{text}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(needle), "{text}: {}", String::from_utf8_lossy(&o.stderr));
        assert!(!String::from_utf8_lossy(&o.stderr).contains("Traceback"), "{text}");
    }
    // `run` refuses before Ray starts and writes nothing.
    let f = dir.join("bad.toml");
    std::fs::write(&f, "name = \"x\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\nfaults = [\"actuator:nope\"]\n").expect("write");
    let o = run_driver(&f, &dir.join("run-out")).output().expect("run");
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!dir.join("run-out").exists(), "a refused study wrote its directory");
}

/// A study of a robot from a file: every job trains with `--robot FILE`, the fault list is
/// the file robot's.
#[test]
fn a_study_of_a_robot_file_passes_the_file_to_every_job() {
    let dir = tmp("file");
    let f = dir.join("crawler.toml");
    let text = "name = \"crawler\"\nrobot_file = \"examples/robots/crawler/crawler.toml\"\nseeds = [1]\nfaults = [\"actuator:fl_knee\", \"sensor:body\"]\nsteps = 100\n";
    std::fs::write(&f, text).expect("write");
    let o = plan(&f, &dir.join("o"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let robot = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples/robots/crawler/crawler.toml").canonicalize().expect("crawler");
    assert_eq!(text.lines().count(), 3, "{text}");
    assert!(text.lines().all(|l| l.contains(&format!("--robot {}", robot.display())) && !l.contains("--env")), "{text}");
}

#[test]
fn a_fine_tuning_study_starts_every_job_from_its_own_copy() {
    let dir = tmp("fine");
    let f = dir.join("fine.toml");
    let policy = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../policies/half_cheetah.gnrl");
    let text = format!(
        "name = \"fine\"\nrobot = \"half-cheetah\"\nseeds = [1, 2]\nfaults = [\"actuator:bthigh\"]\nmode = \"fine-tune\"\npolicy = \"{}\"\nsteps = 100\n",
        policy.display()
    );
    std::fs::write(&f, text).expect("write");
    let out = dir.join("o");
    let o = plan(&f, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 4, "nominal and one fault, two seeds each: {text}");
    let start = format!("--init-from {}", out.join("start-half_cheetah.gnrl").display());
    assert!(lines.iter().all(|l| l.contains(&start)), "{text}");
    assert_eq!(lines.iter().filter(|l| l.contains("--fault actuator:bthigh")).count(), 2, "{text}");
}

/// A sweep study (`kind = "sweep"`): two policies (one by a glob) × two shifts, one `gnrel
/// faults` task each on a local Ray cluster; every policy copied into the study; a job whose
/// report is gone runs again and only that one; a finished study runs nothing; `gnrel
/// study-report` reports over all four sweeps, and refuses a sweep of another blob.
#[test]
fn a_sweep_study_runs_one_faults_task_per_policy_and_shift_and_reports_over_all() {
    let dir = tmp("sweep");
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..").canonicalize().expect("repository");
    let f = dir.join("sweep.toml");
    let text = "name = \"sweep\"\nkind = \"sweep\"\nrobot = \"half-cheetah\"\n\
                policies = [\"policies/half_cheetah.gnrl\", \"results/runs/half-cheetah-gn-s[2]/policy.gnrl\"]\n\
                shifts = [\"none\", \"mass=1.2\"]\nseeds = [3]\nepisodes = 1\n[faults]\nthesis_modes = true\n";
    std::fs::write(&f, text).expect("write");
    let out = dir.join("out");
    let o = plan(&f, &out);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    assert_eq!(text.lines().filter(|l| l.trim_start().starts_with("fresh  gnrel faults")).count(), 4, "{text}");
    assert!(text.contains(&format!("--policy {}", out.join("policies/half-cheetah-gn-s2.gnrl").display())), "{text}");
    assert!(text.contains("--shift mass=1.2") && text.contains("--thesis-modes") && text.contains("--threads 1"), "{text}");

    let o = run_driver(&f, &out).output().expect("driver");
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert_eq!(jobs(&out).len(), 4);
    let copy = std::fs::read(out.join("policies/half_cheetah.gnrl")).expect("the study's copy");
    assert_eq!(copy, std::fs::read(root.join("policies/half_cheetah.gnrl")).expect("source"));
    let report = |p: &str| out.join("sweeps").join(p).join("faults.json");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(report("half_cheetah/mass-1.2/seed-3")).expect("sweep")).expect("json");
    assert_eq!((r["seed"].as_u64(), r["episodes"].as_u64(), r["shift"]["spec"].as_str()), (Some(3), Some(1), Some("mass=1.2")));

    // One report gone: that job alone runs again.
    std::fs::remove_dir_all(report("half-cheetah-gn-s2/none/seed-3").parent().expect("dir")).expect("remove");
    let o = run_driver(&f, &out).output().expect("driver");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("4 jobs, 3 already done, 1 to run"), "{}", String::from_utf8_lossy(&o.stdout));
    let o = run_driver(&f, &out).output().expect("driver");
    assert!(String::from_utf8_lossy(&o.stdout).contains("4 already done, 0 to run"), "{}", String::from_utf8_lossy(&o.stdout));
    assert_eq!(jobs(&out).len(), 5);

    let o = gnrel().args(["study-report", "--study"]).arg(&out).output().expect("report");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report/report.json")).expect("report")).expect("json");
    assert_eq!(r["schema"], "gnrel-sweep-study-report");
    let sweeps = r["sweeps"].as_array().expect("sweeps");
    assert_eq!(sweeps.len(), 4);
    assert_eq!((sweeps[1]["policy"].as_str(), sweeps[1]["shift"].as_str()), (Some("half_cheetah"), Some("mass=1.2")));
    assert!(sweeps.iter().all(|s| s["faults"] == 13 && s["nominal_return"].as_f64().is_some_and(f64::is_finite)), "{sweeps:?}");
    let shifts = r["shifts"].as_array().expect("shifts");
    assert_eq!(shifts.len(), 2);
    assert!(shifts.iter().all(|s| s["sweeps"] == 2));
    // Each fault per shift over both policies: 13 faults × 2 shifts.
    let faults = r["faults"].as_array().expect("faults");
    assert_eq!(faults.len(), 26);
    assert!(faults.iter().all(|f| f["n"] == 2 && f["losses"].as_array().map(Vec::len) == Some(2)));
    let csv = std::fs::read_to_string(out.join("report/faults.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 27);
    assert_eq!(std::fs::read_to_string(out.join("report/sweeps.csv")).expect("csv").lines().count(), 5);
    assert_eq!(&std::fs::read(out.join("report/spearman.png")).expect("png")[1..4], b"PNG");

    // A sweep of another blob in a job's place is refused, naming it.
    std::fs::copy(report("half_cheetah/none/seed-3"), report("half-cheetah-gn-s2/none/seed-3")).expect("swap");
    let o = gnrel().args(["study-report", "--force", "--study"]).arg(&out).output().expect("report");
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("a sweep of another blob"), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn bad_sweep_studies_are_refused_with_exit_2() {
    let dir = tmp("bad-sweep");
    let head = "name = \"x\"\nkind = \"sweep\"\nrobot = \"half-cheetah\"\nseeds = [0]\n";
    for (body, needle) in [
        ("policies = [\"policies/half_cheetah.gnrl\"]\nshifts = [\"mass=20\"]\n", "shift 'mass=20'"),
        ("policies = [\"policies/half_cheetah.gnrl\"]\nshifts = [\"gravity=2\"]\n", "shift 'gravity=2'"),
        ("policies = [\"policies/walker2d.gnrl\"]\n", "is a Walker2d-v5 policy, not HalfCheetah-v5"),
        ("policies = [\"policies/nothing-*.gnrl\"]\n", "not found"),
        ("policies = []\n", "non-empty list"),
        ("policies = [\"policies/half_cheetah.gnrl\", \"policies/half_cheetah.gnrl\"]\n", "given twice"),
        ("policies = [\"policies/half_cheetah.gnrl\"]\nshifts = [\"none\", \"none\"]\n", "shifts given twice"),
        ("policies = [\"policies/half_cheetah.gnrl\"]\n[faults]\npolicy = \"x\"\n", "may not set policy"),
        ("policies = [\"policies/half_cheetah.gnrl\"]\nsteps = 10\n", "unknown keys ['steps']"),
        ("policies = [\"policies/half_cheetah.gnrl\"]\nepisodes = 0\n", "episodes must be a positive integer"),
        ("", "missing key 'policies'"),
    ] {
        let f = dir.join("bad.toml");
        std::fs::write(&f, format!("{head}{body}")).expect("write");
        let o = plan(&f, &dir.join("o"));
        assert_eq!(o.status.code(), Some(2), "{body}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle) && !err.contains("Traceback"), "{body}: {err}");
    }
    let f = dir.join("kind.toml");
    std::fs::write(&f, "name = \"x\"\nkind = \"sweeps\"\nrobot = \"walker2d\"\nseeds = [1]\nsteps = 10\n").expect("write");
    let o = plan(&f, &dir.join("o"));
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("kind 'sweeps'; valid: train, sweep"));
}
