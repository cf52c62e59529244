//! `gnrel faults` from the outside: a short sweep on the shipped HalfCheetah policy writes the
//! report (schema in docs/faults.md) whole, and its figures are consistent with `gnrel eval`.
use gnrel_models::robot::Robot;
use gnrel_tests::{gnrel, shipped};
use serde_json::Value;

#[test]
fn a_short_sweep_writes_the_report() {
    let out = std::env::temp_dir().join(format!("gnrel-faults-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let policy = shipped(Robot::HalfCheetah);
    let o = gnrel()
        .args(["faults", "--policy", policy.to_str().expect("utf-8"), "--episodes", "1", "--seed", "4", "--thesis-modes", "--out"])
        .arg(&out)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("Spearman ρ (severity vs drop): sensor"), "{stdout}");

    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("faults.json")).expect("json")).expect("parse");
    assert_eq!(r["schema"], "gnrel-faults");
    assert_eq!(r["schema_version"], 1);
    let faults = r["faults"].as_array().expect("faults");
    assert_eq!(faults.len(), 7 + 6, "every component's sensors and every actuator");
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

    let csv = std::fs::read_to_string(out.join("faults.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 1 + 13);
    assert_eq!(&std::fs::read(out.join("faults.png")).expect("png")[1..4], b"PNG");
    // A report is not replaced without --force.
    let o =
        gnrel().args(["faults", "--policy", policy.to_str().expect("utf-8"), "--episodes", "1", "--out"]).arg(&out).output().expect("run");
    assert_eq!(o.status.code(), Some(2));
}
