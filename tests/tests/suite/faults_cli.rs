//! `gnrel faults` from the outside: a short sweep on the shipped HalfCheetah policy writes the
//! report (schema in docs/faults.md) whole, and its figures are consistent with `gnrel eval`.
use gnrel_models::robot::BuiltIn;
use gnrel_tests::{gnrel, shipped};
use serde_json::Value;

#[test]
fn a_short_sweep_writes_the_report() {
    let out = std::env::temp_dir().join(format!("gnrel-faults-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let policy = shipped(BuiltIn::HalfCheetah.robot());
    let o = gnrel()
        .args(["faults", "--policy", policy.to_str().expect("utf-8"), "--episodes", "1", "--seed", "4", "--thesis-modes", "--out"])
        .arg(&out)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("Spearman ρ (assessment vs drop): sensor"), "{stdout}");

    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("faults.json")).expect("json")).expect("parse");
    assert_eq!(r["schema"], "gnrel-faults");
    assert_eq!(r["schema_version"], 3);
    // The loss scale: the random policy on the same seed, and each fault's loss on it.
    let (n, rnd) = (r["nominal"]["return_mean"].as_f64().expect("nominal"), r["random"]["return_mean"].as_f64().expect("random"));
    assert!(rnd < n, "the trained policy beats a random one: {n} vs {rnd}");
    let faults = r["faults"].as_array().expect("faults");
    assert_eq!(faults.len(), 7 + 6, "every component's sensors and every actuator");
    // The thesis's modes weigh 1: the score is the share, and the mode-weighted predictors
    // rank as the plain ones.
    assert!(faults.iter().all(|f| f["mode_weight"] == 1.0), "occluded and blocked weigh 1");
    assert_eq!(r["predictors_mode_weighted"]["power"]["actuator"]["spearman"], r["predictors"]["power"]["actuator"]["spearman"]);
    for kind in ["sensor", "actuator", "pooled"] {
        let s = r["correlation"][kind]["spearman"].as_f64().expect("spearman");
        assert!((-1.0..=1.0).contains(&s), "{kind}: {s}");
        assert!(r["correlation"][kind]["p_value"].as_f64().is_some_and(|p| p > 0.0 && p <= 1.0));
    }
    for p in ["thesis", "gradient_x_input", "occlusion", "power", "torque"] {
        assert!(r["predictors"][p].is_object(), "predictor {p}");
    }
    // The nominal return is the runtime's, on the same seed as gnrel eval's.
    let e = gnrel()
        .args(["eval", "--policy", policy.to_str().expect("utf-8"), "--episodes", "1", "--seed", "4", "--json"])
        .output()
        .expect("eval");
    let e: Value = serde_json::from_slice(&e.stdout).expect("eval json");
    assert_eq!(r["nominal"]["return_mean"], e["mean"]);
    // Drops are nominal minus faulted, and the faulted return is gnrel eval's under that fault.
    let f = &faults[0];
    assert_eq!(f["fault"], "sensor:torso");
    let d = f["drop"].as_f64().expect("drop");
    assert!((r["nominal"]["return_mean"].as_f64().expect("mean") - f["return_mean"].as_f64().expect("mean") - d).abs() < 1e-9);
    let e = gnrel()
        .args(["eval", "--policy", policy.to_str().expect("utf-8"), "--episodes", "1", "--seed", "4", "--fault", "sensor:torso", "--json"])
        .output()
        .expect("eval");
    let e: Value = serde_json::from_slice(&e.stdout).expect("eval json");
    assert_eq!(f["return_mean"], e["mean"]);
    let loss = f["loss"].as_f64().expect("loss");
    assert!((loss - d / (n - rnd)).abs() < 1e-9, "loss = drop / (nominal − random)");
    // What the runtime prints for the fault: the shipped blob's table, measured on seeds 0–9.
    assert_eq!(f["predicted"]["source"], "measured");
    assert_eq!(r["table"]["in_sample"], true, "seed 4 is one of the table's seeds 0–9");
    assert_eq!(r["table"]["episode_drifts"].as_array().map(Vec::len), Some(1));

    let csv = std::fs::read_to_string(out.join("faults.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 1 + 13);
    assert_eq!(&std::fs::read(out.join("faults.png")).expect("png")[1..4], b"PNG");
    // A report is not replaced without --force.
    let o =
        gnrel().args(["faults", "--policy", policy.to_str().expect("utf-8"), "--episodes", "1", "--out"]).arg(&out).output().expect("run");
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn explain_writes_the_thesis_read_out_beside_the_severity() {
    let out = std::env::temp_dir().join(format!("gnrel-explain-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let policy = shipped(BuiltIn::Walker2d.robot());
    let o = gnrel()
        .args(["explain", "--policy", policy.to_str().expect("utf-8"), "--episodes", "2", "--seed", "1", "--out"])
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("explain.json")).expect("json")).expect("parse");
    assert_eq!(r["schema"], "gnrel-explain");
    let heat = r["heatmap"].as_array().expect("heatmap");
    assert_eq!(heat.len(), 6, "one row per action");
    for row in heat {
        let row: Vec<f64> = row.as_array().expect("row").iter().map(|v| v.as_f64().expect("number")).collect();
        assert_eq!(row.len(), 7, "one column per component");
        assert!(row.iter().all(|v| (0.0..=1.0).contains(v)) && row.contains(&1.0), "each row is normalised by its max");
    }
    for k in ["sensor", "actuator"] {
        let s: f64 = r["severity"][k].as_array().expect("scores").iter().map(|v| v.as_f64().expect("number")).sum();
        assert!((s - 1.0).abs() < 1e-4, "{k} severities are shares: {s}");
    }
    let u = r["unexplained_share"]["all"].as_f64().expect("share");
    assert!(u > 0.0 && u.is_finite());
    assert_eq!(std::fs::read_to_string(out.join("heatmap.csv")).expect("csv").lines().count(), 7);
    for png in ["heatmap.png", "importance.png"] {
        assert_eq!(&std::fs::read(out.join(png)).expect("png")[1..4], b"PNG");
    }
}

/// `--critic RUN/checkpoint.bin`: the run's critics' one-step value loss of each fault joins the
/// predictors, on the same nominal steps; the report says which checkpoint and how far its actor
/// is from the swept blob (0 here: the run's final blob and its final checkpoint). A file that
/// is not a checkpoint is refused with its path and reason, before any episode runs.
#[test]
fn a_sweep_with_the_runs_critics_adds_their_value_loss() {
    let dir = std::env::temp_dir().join(format!("gnrel-faults-critic-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let run = dir.join("run");
    let o = gnrel().args(gnrel_tests::small_train(&["--steps", "600", "--out"])).arg(&run).output().expect("train");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (blob, ckpt, out) = (run.join("policy.gnrl"), run.join("checkpoint.bin"), dir.join("report"));
    let o = gnrel()
        .args(["faults", "--episodes", "2", "--seed", "1", "--policy"])
        .arg(&blob)
        .arg("--critic")
        .arg(&ckpt)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("faults");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("faults.json")).expect("json")).expect("parse");
    assert_eq!(r["critic"]["checkpoint"], ckpt.display().to_string());
    let gap = r["critic"]["actor_gap"].as_f64().expect("actor_gap");
    assert!(gap < 1e-5, "the final checkpoint holds the blob's actor: gap {gap}");
    for kind in ["sensor", "actuator"] {
        let c = &r["predictors"]["critic_value_loss"][kind];
        // Sensors in 8 modes and strengths, actuators in 5.
        assert_eq!(c["n"], if kind == "sensor" { 7 * 8 } else { 6 * 5 }, "{kind}: {c}");
        assert!(c["spearman"].as_f64().is_some_and(|s| (-1.0..=1.0).contains(&s)), "{kind}: {c}");
        // The per-fault score knows the mode: the same record with and without the weight.
        let m = &r["predictors"]["critic_value_loss_in_mode"][kind];
        assert_eq!(m, &r["predictors_mode_weighted"]["critic_value_loss_in_mode"][kind]);
        assert_eq!(m["n"], c["n"]);
    }
    // A component's score is its thesis-mode fault's in-mode loss (a blocked joint's zero, the
    // policy on zeroed sensors), filed under the right component; in the other modes the
    // fault's own control or reading gives another loss.
    let faults = r["faults"].as_array().expect("faults");
    let (mut same, mut other) = (0, 0);
    for f in faults {
        let (in_mode, component) = (
            f["predictors"]["critic_value_loss_in_mode"].as_f64().expect("in mode"),
            f["predictors"]["critic_value_loss"].as_f64().expect("score"),
        );
        if f["mode"] == "occluded" || f["mode"] == "blocked" {
            assert!((in_mode - component).abs() <= 1e-9 * component.abs().max(1.0), "{}: {in_mode} vs {component}", f["fault"]);
            same += 1;
        } else if (in_mode - component).abs() > 1e-9 * component.abs().max(1.0) {
            other += 1;
        }
    }
    assert_eq!(same, 13);
    assert!(other > 20, "only {other} of 33 other-mode faults differ from their component's blocked/occluded loss");
    // Not a checkpoint: a typed refusal naming the file, and no report.
    let bad = dir.join("bad-report");
    let o = gnrel()
        .args(["faults", "--episodes", "1", "--thesis-modes", "--policy"])
        .arg(&blob)
        .arg("--critic")
        .arg(&blob)
        .arg("--out")
        .arg(&bad)
        .output()
        .expect("faults");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_ne!(o.status.code(), Some(0));
    assert!(err.contains("--critic") && err.contains("not a gnrel checkpoint"), "{err}");
    assert!(!bad.join("faults.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// `gnrel explain --threads N` runs the episodes on N threads and replays them in episode
/// order: the committed HalfCheetah report (written on one thread, before explain had threads)
/// is reproduced byte for byte on 1, 2 and 3 threads; `--threads 0` is refused with exit 2.
#[test]
fn explain_is_the_same_on_any_number_of_threads_and_reproduces_the_committed_report() {
    let dir = std::env::temp_dir().join(format!("gnrel-explain-threads-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let policy = shipped(BuiltIn::HalfCheetah.robot());
    // The report names the blob as given: run where the committed one was, with its path.
    let root = policy.parent().and_then(|p| p.parent()).expect("repository").to_path_buf();
    let committed = root.join("results/reports/explain/half_cheetah");
    for t in ["1", "2", "3"] {
        let out = dir.join(t);
        let o = gnrel()
            .current_dir(&root)
            .args(["explain", "--policy", "policies/half_cheetah.gnrl", "--episodes", "20", "--seed", "0", "--threads", t, "--out"])
            .arg(&out)
            .output()
            .expect("run");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        for f in ["explain.json", "heatmap.csv", "heatmap.png", "importance.png"] {
            let (got, want) = (std::fs::read(out.join(f)).expect("written"), std::fs::read(committed.join(f)).expect("committed"));
            assert!(got == want, "{f} on {t} thread(s) differs from results/reports/explain/half_cheetah/{f}");
        }
    }
    let o = gnrel()
        .args(["explain", "--policy", policy.to_str().expect("utf-8"), "--episodes", "1", "--threads", "0", "--out"])
        .arg(dir.join("zero"))
        .output()
        .expect("run");
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(!dir.join("zero").exists(), "a refused run writes nothing");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `gnrel faults --settle CAP` runs more episodes of each fault whose loss interval spans a band
/// edge, a batch of `--episodes` at a time, up to CAP: every fault ends with its level decided
/// or at the cap, the same on one thread or two; a fault whose episodes fell records its fall
/// rate. A cap below the first batch is refused with exit 2 before any work.
#[test]
fn a_settled_sweep_decides_each_level_or_stops_at_its_cap() {
    let dir = std::env::temp_dir().join(format!("gnrel-settle-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let policy = shipped(BuiltIn::Walker2d.robot());
    let sweep = |threads: &str, out: &std::path::Path, settle: &str| {
        gnrel()
            .args(["faults", "--policy", policy.to_str().expect("utf-8"), "--episodes", "2", "--seed", "0", "--thesis-modes"])
            .args(["--settle", settle, "--threads", threads, "--out"])
            .arg(out)
            .output()
            .expect("run")
    };
    let o = sweep("1", &dir.join("one"), "6");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let two = sweep("2", &dir.join("two"), "6");
    assert!(two.status.success(), "{}", String::from_utf8_lossy(&two.stderr));
    let bytes = |d: &str| std::fs::read(dir.join(d).join("faults.json")).expect("report");
    assert_eq!(bytes("one"), bytes("two"), "the same settled sweep on one thread and two");
    let r: Value = serde_json::from_slice(&bytes("one")).expect("json");
    // The loss scale's runs take the cap; each fault is decided on its own interval.
    assert_eq!(r["nominal"]["returns"].as_array().expect("nominal").len(), 6);
    let (nominal, random) = (r["nominal"]["return_mean"].as_f64().expect("nominal"), r["random"]["return_mean"].as_f64().expect("random"));
    let bands = [0.10, 0.30, 0.60];
    let band = |x: f64| bands.iter().filter(|&&b| x >= b).count();
    let (mut grew, mut fell) = (0, 0);
    for f in r["faults"].as_array().expect("faults") {
        let returns: Vec<f64> = f["returns"].as_array().expect("returns").iter().filter_map(Value::as_f64).collect();
        let n = returns.len();
        let mean = returns.iter().sum::<f64>() / n as f64;
        let sd = (returns.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        let t = match n - 1 {
            1 => 12.706,
            3 => 3.182,
            _ => 2.571,
        };
        let (loss, half) = ((nominal - mean) / (nominal - random), t * sd / (n as f64).sqrt() / (nominal - random));
        let (lo, hi) = (loss - half, loss + half);
        assert!(n == 6 || band(lo) == band(hi), "{}: {n} episodes, its interval [{lo}, {hi}] undecided below the cap", f["fault"]);
        assert!(n.is_multiple_of(2) && (2..=6).contains(&n), "{}: {n} episodes", f["fault"]);
        grew += usize::from(n > 2);
        if let Some(rate) = f.get("fall_rate").and_then(Value::as_f64) {
            assert!(rate > 0.0 && rate <= 1.0, "{rate}");
            fell += 1;
        }
    }
    assert!(grew > 0, "some level needed more episodes");
    assert!(fell > 0, "the walker falls under some faults, and says so");
    let refused = sweep("1", &dir.join("refused"), "1");
    assert_eq!(refused.status.code(), Some(2));
    assert!(!dir.join("refused").exists(), "refused before the report directory");
}
