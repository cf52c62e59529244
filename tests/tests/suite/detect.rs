//! Online detection from the outside (CI's short detection sweep): `gnrel detect` on a shipped
//! blob writes detect.json with the documented top-level figures, a confusion matrix as CSV
//! and PNG, the same bytes on one and two threads; `demo --fault …@STEP` prints the alarm, the
//! isolated fault and its assessment; `calibrate --detector` writes a profile `detect` then
//! uses; bad inputs exit 2 before any work.
use gnrel_models::robot::BuiltIn;
use gnrel_tests::{gnrel, shipped};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Output;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-detect-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp");
    d
}

fn run(args: &[&str]) -> Output {
    gnrel().args(args).output().expect("gnrel runs")
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

#[test]
fn a_short_detection_sweep_of_the_shipped_half_cheetah() {
    let out = tmp("hc");
    let blob = shipped(BuiltIn::HalfCheetah.robot());
    let o = run(&["detect", "--policy", s(&blob), "--episodes", "1", "--seed", "0", "--shifts", "mass=1.25", "--out", s(&out)]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("runtime") && stdout.contains("zscore") && stdout.contains("relevance"), "{stdout}");
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("detect.json")).expect("json")).expect("parse");
    assert_eq!((r["schema"].as_str(), r["schema_version"].as_u64()), (Some("gnrel-detect"), Some(1)));
    for key in ["detection_rate", "median_delay_steps", "isolation_top1", "isolation_top2", "false_alarms_per_10k_steps"] {
        assert!(r[key].is_number(), "{key}: {}", r[key]);
    }
    assert_eq!(r["profile"]["source"], "blob", "the shipped blob carries its profile");
    assert_eq!(r["cost_from"], "table");
    let trials = r["trials"].as_array().expect("trials");
    assert_eq!(trials.iter().filter(|t| t["fault"].is_string()).count(), 86, "every fault in every mode");
    assert_eq!(trials.iter().filter(|t| t["shift"] == "mass=1.25").count(), 1);
    assert!(trials.iter().filter(|t| t["shift"].is_string()).all(|t| t["commissioned_steps"].as_u64() > Some(0)));
    let detectors: Vec<&str> = r["detectors"].as_array().expect("detectors").iter().filter_map(|d| d["detector"].as_str()).collect();
    assert_eq!(detectors, ["runtime", "zscore", "action_change", "relevance"]);
    // What the shipped detector does on one episode per fault (measured: docs/detect.md).
    let f = |k: &str| r[k].as_f64().expect(k);
    assert!(f("detection_rate") >= 0.9, "detection {}", f("detection_rate"));
    assert!(f("median_delay_steps") <= 10.0, "delay {}", f("median_delay_steps"));
    assert!(f("isolation_top2") >= 0.9, "top-2 {}", f("isolation_top2"));
    assert!(f("false_alarms_per_10k_steps") <= 2.0, "false alarms {}", f("false_alarms_per_10k_steps"));
    let zscore = &r["detectors"][1];
    assert!(f("detection_rate") > zscore["detection_rate"].as_f64().expect("z"), "beats the z-score baseline");
    // Confusion matrix: a row per hypothesis (7 sensors, 6 actuators), a column more (missed).
    let csv = std::fs::read_to_string(out.join("confusion.csv")).expect("csv");
    let rows: Vec<&str> = csv.lines().collect();
    assert_eq!(rows.len(), 14, "{csv}");
    assert!(rows[0].starts_with("true,sensor:torso") && rows[0].ends_with(",missed"));
    assert_eq!(rows[1].split(',').count(), 15);
    let png = std::fs::read(out.join("confusion.png")).expect("png");
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[test]
fn the_report_is_the_same_on_one_and_two_threads() {
    let blob = shipped(BuiltIn::FetchReach.robot());
    let mut bytes = Vec::new();
    for threads in ["1", "2"] {
        let out = tmp(&format!("fetch-{threads}"));
        let args =
            ["detect", "--policy", s(&blob), "--episodes", "1", "--seed", "3", "--shifts", "none", "--threads", threads, "--out", s(&out)];
        let o = run(&args);
        assert!(o.status.success(), "{}", text(&o).1);
        bytes.push(std::fs::read(out.join("detect.json")).expect("json"));
    }
    assert!(bytes[0] == bytes[1], "detect.json differs between 1 and 2 threads");
}

#[test]
fn demo_reports_a_mid_run_fault_and_its_assessment() {
    let png = tmp("demo").join("h.png");
    let o = run(&["demo", "--fault", "actuator:fthigh@300", "--heatmap", s(&png)]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    assert!(stdout.contains("step 300: fault actuator:fthigh@300 starts"), "{stdout}");
    let alarm = stdout.lines().find(|l| l.contains("ALARM")).unwrap_or_else(|| panic!("no alarm: {stdout}"));
    assert!(alarm.contains("actuator:fthigh") && alarm.contains("expected loss") && alarm.contains("critical"), "{alarm}");
    let step: usize = alarm.trim().trim_start_matches("step ").split(':').next().and_then(|n| n.parse().ok()).expect("step");
    assert!((300..=310).contains(&step), "{alarm}");
    // A trace carries the detector's state per step, and its alarm.
    let o = run(&["trace", "--policy", s(&shipped(BuiltIn::HalfCheetah.robot())), "--steps", "320", "--fault", "actuator:fthigh@300"]);
    let last: Value = serde_json::from_str(text(&o).0.lines().last().expect("lines")).expect("json");
    assert_eq!((last["detector"]["verdict"].as_str(), last["detector"]["suspect"].as_str()), (Some("fault"), Some("actuator:fthigh")));
}

#[test]
fn calibrate_writes_a_detector_profile_detect_uses() {
    let dir = tmp("cal");
    let blob = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../results/runs/half-cheetah-gn-s2/policy.gnrl");
    let with = dir.join("with.gnrl");
    let o = run(&["calibrate", "--policy", s(&blob), "--detector", "--out", s(&with), "--json", s(&dir.join("with.json"))]);
    assert!(o.status.success(), "{}", text(&o).1);
    assert!(text(&o).0.contains("detector profile: 2000 bytes"), "{}", text(&o).0);
    let bytes = std::fs::read(&with).expect("blob");
    assert_eq!(u16::from_le_bytes([bytes[4], bytes[5]]), 3, "format 3");
    let p = gnrel_runtime::host::HostPolicy::parse(&bytes).expect("parse");
    assert_eq!(p.detector().expect("profile").seed(), 5_000_020);
    let dump: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("with.json")).expect("dump")).expect("json");
    assert_eq!((dump["blob_format_version"].as_u64(), dump["detector"]["model"].as_array().map(Vec::len)), (Some(3), Some(24)));
    let m: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("with.manifest.json")).expect("manifest")).expect("json");
    assert_eq!(m["provenance"]["detector"]["steps"][1], 20_000);
    // Without a profile, detect fits one and says so.
    let out = dir.join("d");
    let o = run(&["detect", "--policy", s(&blob), "--episodes", "1", "--shifts", "none", "--out", s(&out)]);
    assert!(o.status.success() && text(&o).1.contains("fitting a detector profile"), "{}", text(&o).1);
    let r: Value = serde_json::from_str(&std::fs::read_to_string(out.join("detect.json")).expect("json")).expect("parse");
    assert_eq!(r["profile"]["source"], "fitted");
    assert_eq!(r["cost_from"], "none", "an untabled blob: every fault counts as costly");
}

#[test]
fn bad_inputs_exit_2_before_any_work() {
    let dir = tmp("bad");
    let blob = shipped(BuiltIn::HalfCheetah.robot());
    let not_blob = dir.join("x.gnrl");
    std::fs::write(&not_blob, b"not a blob").expect("write");
    let cases = [
        (vec!["--episodes", "0"], "--episodes"),
        (vec!["--episodes", "1", "--shifts", "mass=0"], "shift"),
        (vec!["--episodes", "1", "--threads", "0"], "--threads"),
        (vec!["--episodes", "1", "--kappa=-1"], "--kappa"),
        (vec!["--episodes", "1", "--kappa", "nan"], "--kappa"),
        (vec!["--episodes", "1", "--refit", "--cap", "0"], "--cap"),
        // The shipped blob has its own profile: a fit flag without --refit could not take effect.
        (vec!["--episodes", "1", "--kappa", "3"], "take effect only with --refit"),
        (vec!["--episodes", "1", "--margin", "2"], "take effect only with --refit"),
    ];
    for (k, (args, says)) in cases.into_iter().enumerate() {
        let out = dir.join(format!("o{k}"));
        let mut a = vec!["detect", "--policy", s(&blob), "--out", s(&out)];
        a.extend(args);
        let o = run(&a);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {}", text(&o).1);
        assert!(text(&o).1.contains(says), "{a:?}: {}", text(&o).1);
        assert!(!out.exists(), "{a:?}: refused flags leave no report directory behind");
    }
    let o = run(&["detect", "--policy", s(&not_blob), "--episodes", "1", "--out", s(&dir.join("n"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
    let o = run(&["demo", "--fault", "actuator:fthigh@x", "--heatmap", s(&dir.join("h.png"))]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o).1);
}
