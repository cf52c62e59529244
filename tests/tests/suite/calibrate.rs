//! `gnrel calibrate` from the outside: thresholds fitted to other seeds' sweeps, written into a
//! copy of the blob that holds the same weights, recorded in its manifest, and what the demo
//! then says the levels mean.
use gnrel_models::robot::BuiltIn;
use gnrel_reference::PolicyWeights;
use gnrel_runtime::host::HostPolicy;
use gnrel_tests::{gnrel, shipped};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-calibrate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp");
    d
}

fn report(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../results/reports/faults").join(name).join("faults.json")
}

/// The band of a loss and the level of a score, as docs/faults.md defines them.
fn band(loss: f64) -> u8 {
    [0.1, 0.3, 0.6].iter().filter(|&&t| loss >= t).count() as u8
}
fn level(score: f64, t: &[f64]) -> u8 {
    t.iter().filter(|&&x| score >= x).count() as u8
}

/// A fault's (relevance severity score, measured band): what the threshold fit sees.
fn point(f: &Value) -> (f64, u8) {
    let s = f["relevance_severity"]["score"].as_f64().expect("score");
    (f64::from(s as f32), band(f["loss"].as_f64().expect("loss")))
}

#[test]
fn calibration_fits_other_seeds_and_keeps_the_weights() {
    let dir = tmp("hc");
    let out = dir.join("hc.gnrl");
    let o = gnrel()
        .args(["calibrate", "--policy"])
        .arg(shipped(BuiltIn::HalfCheetah.robot()))
        .arg("--faults")
        .arg(report("half_cheetah_s2"))
        .arg("--faults")
        .arg(report("half_cheetah_s3"))
        .arg("--held-out")
        .arg(report("half_cheetah"))
        .arg("--out")
        .arg(&out)
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("held out"), "{}", String::from_utf8_lossy(&o.stdout));
    let before = std::fs::read(shipped(BuiltIn::HalfCheetah.robot())).expect("shipped");
    let after = std::fs::read(&out).expect("calibrated");
    let (p0, p1) = (HostPolicy::parse(&before).expect("parse"), HostPolicy::parse(&after).expect("parse"));
    assert_eq!(PolicyWeights::from_policy(&p0).layers, PolicyWeights::from_policy(&p1).layers, "weights changed");
    assert_eq!(p0.epsilon(), p1.epsilon());
    let m: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("hc.manifest.json")).expect("manifest")).expect("json");
    let c = &m["provenance"]["calibration"];
    let t: Vec<f64> = c["thresholds"].as_array().expect("thresholds").iter().map(|v| v.as_f64().expect("f")).collect();
    // (f32 thresholds through JSON's f64: equal as f32.)
    assert_eq!(t.iter().map(|&x| x as f32).collect::<Vec<_>>(), p1.thresholds().to_vec(), "the manifest records the blob's thresholds");
    let t: Vec<f64> = p1.thresholds().iter().map(|&x| f64::from(x)).collect();
    assert!(t.windows(2).all(|w| w[0] <= w[1]), "{t:?}");
    // The fit is the best of the sweeps it was given, and at least as good as the old thresholds.
    let mut matching = 0;
    for name in ["half_cheetah_s2", "half_cheetah_s3"] {
        let r: Value = serde_json::from_str(&std::fs::read_to_string(report(name)).expect("report")).expect("json");
        for f in r["faults"].as_array().expect("faults") {
            let (s, b) = point(f);
            matching += usize::from(level(s, &t) == b);
        }
    }
    assert_eq!(c["matching"], matching);
    assert_eq!(c["of"], 2 * 86);
    // The held-out sweep is checked at the fitted thresholds, not fitted.
    let r: Value = serde_json::from_str(&std::fs::read_to_string(report("half_cheetah")).expect("report")).expect("json");
    let held: usize = r["faults"]
        .as_array()
        .expect("faults")
        .iter()
        .map(|f| {
            let (s, b) = point(f);
            usize::from(level(s, &t) == b)
        })
        .sum();
    assert_eq!(c["held_out"][0]["matching"], held);
    assert_eq!(c["held_out"][0]["of"], 86);
    assert!(c["matching"].as_u64() >= c["matching_before"].as_u64());

    // The demo says the levels are calibrated, and what they mean; for the input it says not.
    let demo = |blob: &Path| {
        let o = gnrel()
            .args(["demo", "--steps", "50", "--force", "--heatmap"])
            .arg(dir.join("h.png"))
            .arg("--policy")
            .arg(blob)
            .output()
            .expect("demo");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    let text = demo(&out);
    assert!(text.contains("calibrated thresholds") && text.contains("30–60 %") && text.contains("172 measured faults"), "{text}");
    assert!(text.contains(&format!("{held} of 86 faults of sweeps it was not fitted to")), "{text}");
    let copy = dir.join("plain.gnrl");
    std::fs::copy(&out, &copy).expect("copy without its manifest");
    assert!(demo(&copy).contains("NOT calibrated"));
}

#[test]
fn calibration_refuses_other_robots_and_non_reports() {
    let dir = tmp("bad");
    let not_report = dir.join("x.json");
    std::fs::write(&not_report, "{\"schema\": \"something\"}").expect("write");
    let v1 = dir.join("v1.json");
    std::fs::write(&v1, "{\"schema\": \"gnrel-faults\", \"schema_version\": 1, \"env\": \"HalfCheetah-v5\", \"faults\": []}")
        .expect("write");
    for (faults, needle) in
        [(report("walker2d"), "a sweep of"), (not_report, "not a gnrel faults report"), (v1, "scores every mode of a component alike")]
    {
        let o = gnrel()
            .args(["calibrate", "--policy"])
            .arg(shipped(BuiltIn::HalfCheetah.robot()))
            .arg("--faults")
            .arg(&faults)
            .arg("--out")
            .arg(dir.join("o.gnrl"))
            .output()
            .expect("run");
        assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains(needle), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(!dir.join("o.gnrl").exists());
    }
}
