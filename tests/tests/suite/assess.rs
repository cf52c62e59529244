//! The assessment from the outside: a sweep of a blob becomes its fault table
//! (`gnrel calibrate --table`), `eval --fault`, `demo` and `faults` answer from it, and a short
//! domain-shift sweep (`gnrel faults --shift`) records the changed robot and the drift.
use gnrel_runtime::host::HostPolicy;
use gnrel_tests::gnrel;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-assess-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp");
    d
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A policy of the HalfCheetah population without a table (seed 2 of the shipped recipe).
fn untabled() -> PathBuf {
    root().join("results/runs/half-cheetah-gn-s2/policy.gnrl")
}

fn run(args: &[&str], paths: &[&Path]) -> Output {
    let mut c = gnrel();
    c.args(args);
    for p in paths {
        c.arg(p);
    }
    c.output().expect("run gnrel")
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn json(p: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(p).expect("read")).expect("json")
}

/// A one-episode thesis-mode sweep of `blob` into `out` (13 faults, a few seconds).
fn sweep(blob: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut c = gnrel();
    c.args(["faults", "--policy"]).arg(blob).args(["--episodes", "1", "--seed", "3", "--thesis-modes", "--out"]).arg(out).args(extra);
    c.output().expect("faults")
}

#[test]
fn a_sweep_becomes_the_blobs_table_and_the_commands_answer_from_it() {
    let dir = tmp("table");
    let blob = untabled();
    let o = sweep(&blob, &dir.join("sweep"), &[]);
    assert!(o.status.success(), "{}", text(&o).1);
    let report = dir.join("sweep/faults.json");
    let out = dir.join("p.gnrl");
    let o = run(&["calibrate", "--policy"], &[&blob]);
    assert_eq!(o.status.code(), Some(2), "--faults or --table is needed");
    let mut c = gnrel();
    let o = c.args(["calibrate", "--policy"]).arg(&blob).arg("--table").arg(&report).arg("--out").arg(&out).output().expect("calibrate");
    assert!(o.status.success(), "{}", text(&o).1);
    assert!(text(&o).0.contains("fault table: 13 faults measured over 1 episodes from seed 3"), "{}", text(&o).0);
    let bytes = std::fs::read(&out).expect("blob");
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 2, "format version 2");
    let p = HostPolicy::parse(&bytes).expect("parse");
    let t = p.fault_table().expect("table");
    assert_eq!((t.len(), t.episodes(), t.seed()), (13, 1, 3));
    let r = json(&report);
    assert_eq!(f64::from(t.nominal_return()), r["nominal"]["return_mean"].as_f64().expect("nominal") as f32 as f64);
    let m = json(&dir.join("p.manifest.json"));
    assert_eq!(m["provenance"]["fault_table"]["records"], 13);
    assert_eq!(m["format_version"], 2);

    // The table belongs to the blob it measured: a sweep of another blob, a version 2 report.
    let other = root().join("policies/half_cheetah.gnrl");
    let mut c = gnrel();
    let o = c
        .args(["calibrate", "--policy"])
        .arg(&other)
        .arg("--table")
        .arg(&report)
        .arg("--out")
        .arg(dir.join("x.gnrl"))
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).1.contains("a sweep of another blob"), "{}", text(&o).1);
    let v2 = root().join("results/reports/critic/half_cheetah_s2/faults.json");
    let mut c = gnrel();
    let o =
        c.args(["calibrate", "--policy"]).arg(&blob).arg("--table").arg(&v2).arg("--out").arg(dir.join("x.gnrl")).output().expect("run");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
    assert!(!dir.join("x.gnrl").exists());
    // Degenerate sweeps: a random policy as good as the nominal one (no loss scale), no fault.
    let mut flat = r.clone();
    flat["random"]["return_mean"] = flat["nominal"]["return_mean"].clone();
    let mut empty = r.clone();
    empty["faults"] = serde_json::json!([]);
    for (doctored, needle) in [(flat, "not above the random policy's"), (empty, "a sweep of no fault")] {
        let path = dir.join("doctored.json");
        std::fs::write(&path, doctored.to_string()).expect("write");
        let mut c = gnrel();
        let o = c
            .args(["calibrate", "--policy"])
            .arg(&blob)
            .arg("--table")
            .arg(&path)
            .arg("--out")
            .arg(dir.join("x.gnrl"))
            .output()
            .expect("run");
        assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
        assert!(text(&o).1.contains(needle), "{}", text(&o).1);
        assert!(!dir.join("x.gnrl").exists());
    }

    // eval --fault prints the table's figure and these episodes' loss on its scale.
    let mut c = gnrel();
    let o = c
        .args(["eval", "--policy"])
        .arg(&out)
        .args(["--episodes", "1", "--seed", "3", "--fault", "actuator:bthigh"])
        .output()
        .expect("eval");
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(stdout.contains("actuator:bthigh") && stdout.contains("measured (1 episodes)"), "{stdout}");
    // Same seed as the table's sweep: the measured loss is the table's, to f32.
    let want = r["faults"].as_array().expect("faults").iter().find(|f| f["fault"] == "actuator:bthigh").expect("bthigh")["loss"]
        .as_f64()
        .expect("loss");
    assert!(stdout.contains(&format!("these episodes' loss on the table's scale: {want:.3}")), "{stdout} (want {want:.3})");
    let mut c = gnrel();
    let o = c
        .args(["eval", "--policy"])
        .arg(&out)
        .args(["--episodes", "1", "--fault", "sensor:torso:noisy=0.3", "--json"])
        .output()
        .expect("eval");
    let e: Value = serde_json::from_slice(&o.stdout).expect("eval json");
    assert!(e["assessment"].is_null(), "no noisy fault in a thesis-mode table, and eval has no nominal relevance: {e}");
    let mut c = gnrel();
    let o = c.args(["eval", "--policy"]).arg(&out).args(["--episodes", "1", "--fault", "sensor:torso:noisy=0.3"]).output().expect("eval");
    assert!(text(&o).0.contains("not in the blob's table"), "{}", text(&o).0);

    // demo prints the assessment with the run's drift.
    let mut c = gnrel();
    let o = c.args(["demo", "--policy"]).arg(&out).args(["--steps", "100", "--heatmap"]).arg(dir.join("h.png")).output().expect("demo");
    let (stdout, err) = text(&o);
    assert!(o.status.success(), "{err}");
    assert!(stdout.contains("fault assessment (Policy::assess)") && stdout.contains("drift of this run's relevance"), "{stdout}");

    // A sweep of the tabled blob reports the table against what it measures.
    let o = sweep(&out, &dir.join("again"), &[]);
    assert!(o.status.success(), "{}", text(&o).1);
    let again = json(&dir.join("again/faults.json"));
    assert_eq!(again["table"]["in_sample"], true, "seed 3 is the table's own");
    assert!(again["faults"].as_array().expect("faults").iter().all(|f| f["predicted"]["source"] == "measured"));
    assert_eq!(again["level_agreement"]["matching"], 13, "in sample, every level is its band");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_sweep_is_the_same_on_any_number_of_threads() {
    let dir = tmp("threads");
    let shipped = root().join("policies/walker2d.gnrl");
    let mut reports = Vec::new();
    for t in ["1", "2", "3"] {
        let out = dir.join(t);
        let o = sweep(&shipped, &out, &["--threads", t, "--shift", "obs-noise=0.1"]);
        assert!(o.status.success(), "{t}: {}", text(&o).1);
        reports.push(["faults.json", "faults.csv", "faults.png"].map(|f| std::fs::read(out.join(f)).expect("product")));
    }
    assert!(reports.windows(2).all(|w| w[0] == w[1]), "the report depends on the thread count");
    let o = sweep(&shipped, &dir.join("zero"), &["--threads", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
    // An onset is bounded (past every episode's length), so that every report reads back.
    for onset in ["1000001", "18446744073709551615"] {
        let o = sweep(&shipped, &dir.join("late"), &["--onset", onset]);
        assert_eq!(o.status.code(), Some(2), "--onset {onset}: {}", text(&o).1);
        assert!(text(&o).1.contains("must be at most 1000000") && !dir.join("late").exists(), "{}", text(&o).1);
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_short_shift_sweep_records_the_changed_robot_and_its_drift() {
    let dir = tmp("shift");
    let shipped = root().join("policies/half_cheetah.gnrl");
    for spec in ["gravity=20", "mass=0", "mass=NaN", "obs-delay=3", "payload=3@nothing", "latency=0", "mass=1.2+mass=1.1"] {
        let out = dir.join(spec);
        let o = sweep(&shipped, &out, &["--shift", spec]);
        assert_eq!(o.status.code(), Some(2), "{spec}: {}", text(&o).1);
        assert!(text(&o).1.contains("bad shift"), "{spec}: {}", text(&o).1);
        assert!(!out.exists(), "{spec}: the report directory was created");
    }
    let plain = sweep(&shipped, &dir.join("plain"), &[]);
    assert!(plain.status.success(), "{}", text(&plain).1);
    let plain = json(&dir.join("plain/faults.json"));
    for (spec, code) in [("mass=1.25", 1), ("obs-delay", 6), ("random=1", 7)] {
        let out = dir.join(spec);
        let o = sweep(&shipped, &out, &["--shift", spec]);
        assert!(o.status.success(), "{spec}: {}", text(&o).1);
        let r = json(&out.join("faults.json"));
        assert_eq!(r["shift"]["spec"], spec);
        assert_eq!(r["shift"]["code"], code);
        // The changed robot is another robot: its nominal return moves.
        assert_ne!(r["nominal"]["return_mean"], plain["nominal"]["return_mean"], "{spec}");
        assert!(r["table"]["drift"].as_f64().is_some_and(|d| d > 0.0), "{spec}");
        if spec == "mass=1.25" {
            assert_eq!(r["shift"]["factors"]["mass"], 1.25);
            assert_eq!(r["shift"]["factors"]["obs_delay"], false);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `gnrel eval --shift` runs the changed robot as if commissioned and says what the robot itself
/// can tell: on the robot as built (a factor of 1) no episode's relevance drift exceeds the
/// table's threshold and the detector's physics read-out is about 1; under damping × 2 (where
/// the shipped HalfCheetah's table has 55 % of its levels in band, results/reports/shifts/) every
/// episode's does, the read-out rises and the text says the assessment is unreliable. The host
/// engine has no detector: no read-out. A change the model cannot take is refused with exit 2.
#[test]
fn eval_on_a_changed_robot_says_whether_the_tables_conditions_hold() {
    let shipped = root().join("policies/half_cheetah.gnrl");
    let eval = |extra: &[&str]| {
        let mut args = vec!["eval", "--episodes", "2", "--seed", "2000", "--policy"];
        args.push(shipped.to_str().expect("utf-8"));
        args.extend_from_slice(extra);
        run(&args, &[])
    };
    let as_built = eval(&["--shift", "damping=1", "--json"]);
    assert!(as_built.status.success(), "{}", text(&as_built).1);
    let v: Value = serde_json::from_slice(&as_built.stdout).expect("json");
    let c = v["conditions"].as_array().expect("conditions");
    assert_eq!(c.len(), 2);
    for w in c {
        assert_eq!(w["drift_exceeded"], false, "{w}");
        assert!(w["physics"].as_f64().is_some_and(|p| (0.8..1.25).contains(&p)), "{w}");
    }
    let changed = eval(&["--shift", "damping=2", "--json"]);
    let v: Value = serde_json::from_slice(&changed.stdout).expect("json");
    assert_eq!(v["shift"], "damping=2");
    for w in v["conditions"].as_array().expect("conditions") {
        assert_eq!(w["drift_exceeded"], true, "{w}");
        assert!(w["physics"].as_f64().is_some_and(|p| p > 2.0), "{w}");
    }
    let said = text(&eval(&["--shift", "damping=2"])).0;
    assert!(said.contains("its assessment is unreliable here") && said.contains("physics:"), "{said}");
    let host = eval(&["--shift", "damping=2", "--engine", "host", "--json"]);
    let v: Value = serde_json::from_slice(&host.stdout).expect("json");
    assert!(v.get("conditions").is_none(), "{v}");
    for bad in ["payload=2@nothing", "slope=90", "latency=0", "mass=1.1+mass=1.2"] {
        let o = eval(&["--shift", bad]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", text(&o).1);
        assert!(text(&o).1.contains("bad shift"), "{bad}: {}", text(&o).1);
    }
}
