//! The shipped quantised twins (`policies/NAME.f16.gnrl`, `policies/NAME.int8.gnrl`): what
//! `gnrel export BLOB --weights` writes from the shipped f32 blob, byte for byte, with the
//! manifests that say so; `gnrel compare` over a twin and its source; and the refusals of both.
use gnrel_runtime::WeightType;
use gnrel_runtime::host::HostPolicy;
use serde_json::Value;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("gnrel-quantised-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp dir");
    d.join(name)
}

fn sha256(bytes: &[u8]) -> String {
    gnrel_exporter::manifest::sha256_hex(bytes)
}

/// (name, extra global flags) of every shipped policy with twins.
fn twinned() -> Vec<(&'static str, Vec<String>)> {
    let crawler = vec!["--robot".to_string(), root().join("examples/robots/crawler/crawler.toml").display().to_string()];
    vec![("half_cheetah", vec![]), ("walker2d", vec![]), ("fetch_reach", vec![]), ("crawler", crawler), ("ant", vec![])]
}

fn run(extra: &[String], args: &[&str]) -> (i32, String, String) {
    let o = gnrel_tests::gnrel().args(extra).args(args).output().expect("run gnrel");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

#[test]
fn shipped_twins_are_what_export_writes_from_the_shipped_blobs() {
    for (name, extra) in twinned() {
        let source = root().join(format!("policies/{name}.gnrl"));
        let source_bytes = std::fs::read(&source).expect("source blob");
        let f32_weights = {
            let p = HostPolicy::parse(&source_bytes).expect("source parses");
            p.dims().layer_shapes().iter().map(|&[r, c, b]| WeightType::F32.layer_bytes(r, c, b)).sum::<usize>()
        };
        for ty in [WeightType::F16, WeightType::Int8] {
            let twin = root().join(format!("policies/{name}.{}.gnrl", ty.name()));
            let committed = std::fs::read(&twin).unwrap_or_else(|e| panic!("{}: {e}", twin.display()));
            let out = tmp(&format!("{name}.{}.gnrl", ty.name()));
            let (code, stdout, err) =
                run(&extra, &["export", s(&source), "--weights", ty.name(), "--out", s(&out), "--eval-episodes", "1", "--force"]);
            assert_eq!(code, 0, "{name} {ty:?}: {err}");
            assert!(stdout.contains(&format!("as {}", ty.name())), "{stdout}");
            assert_eq!(
                std::fs::read(&out).expect("written"),
                committed,
                "{}: not what export writes from {}",
                twin.display(),
                source.display()
            );
            let p = HostPolicy::parse(&committed).expect("twin parses");
            assert_eq!(p.weight_type(), ty);
            assert_eq!(
                p.fault_table().map(|t| t.bytes().to_vec()),
                HostPolicy::parse(&source_bytes).expect("parse").fault_table().map(|t| t.bytes().to_vec())
            );
            // int8 stores the weights and biases at under 0.3× their f32 bytes.
            let weights: usize = p.dims().layer_shapes().iter().map(|&[r, c, b]| ty.layer_bytes(r, c, b)).sum();
            if ty == WeightType::Int8 {
                assert!(weights * 10 <= 3 * f32_weights, "{name}: int8 weights {weights} bytes of f32's {f32_weights}");
            }
            let m: Value = serde_json::from_slice(&std::fs::read(twin.with_extension("manifest.json")).expect("manifest")).expect("json");
            assert_eq!(m["sha256"], sha256(&committed));
            assert_eq!(m["weights"], ty.name());
            assert_eq!(m["format_version"], 5);
            assert_eq!(m["provenance"]["quantised"]["from_sha256"], sha256(&source_bytes), "{name}: the twin of another blob");
            assert_eq!(m["provenance"]["evaluation"]["episodes"], 10);
        }
    }
}

#[test]
fn export_refuses_what_it_cannot_re_encode() {
    let source = root().join("policies/half_cheetah.gnrl");
    let int8 = root().join("policies/half_cheetah.int8.gnrl");
    let out = tmp("refused.gnrl");
    for (args, why) in [
        (vec!["export", s(&source), "--weights", "int4", "--out", s(&out)], "not a weight type"),
        (vec!["export", s(&source), "--out", s(&out)], "already stores its weights as f32"),
        (vec!["export", s(&int8), "--weights", "int8", "--out", s(&out)], "already stores its weights as int8"),
        (vec!["export", s(&source), "--weights", "f16", "--best", "--out", s(&out)], "is a blob"),
    ] {
        let (code, _, err) = run(&[], &args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(err.contains(why), "{args:?}: {err}");
        assert!(!out.exists(), "a refused export wrote {}", out.display());
    }
    // The input blob's manifest is the input's: never an output, even with --force.
    let copy = tmp("input.gnrl");
    std::fs::copy(&source, &copy).expect("copy");
    let input_manifest = copy.with_extension("manifest.json");
    std::fs::copy(root().join("policies/half_cheetah.manifest.json"), &input_manifest).expect("copy manifest");
    let before = std::fs::read(&input_manifest).expect("manifest");
    let args = ["export", s(&copy), "--weights", "f16", "--out", s(&out), "--json", s(&input_manifest), "--force"];
    let (code, _, err) = run(&[], &args);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("is also an input"), "{err}");
    assert_eq!(std::fs::read(&input_manifest).expect("manifest"), before, "the input's manifest was replaced");
    assert!(!out.exists());
    // A corrupt blob is refused before any work, naming it.
    let bad = tmp("corrupt.gnrl");
    let mut b = std::fs::read(&source).expect("source");
    let mid = b.len() / 2;
    b[mid] ^= 1;
    std::fs::write(&bad, b).expect("write");
    let (code, _, err) = run(&[], &["export", s(&bad), "--weights", "int8", "--out", s(&out)]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("corrupt.gnrl") && err.contains("CRC"), "{err}");
    assert!(!out.exists());
    // Dequantising back to f32 is allowed (the twin's own values, exactly).
    let (code, _, err) = run(&[], &["export", s(&int8), "--weights", "f32", "--out", s(&out), "--eval-episodes", "1", "--force"]);
    assert_eq!(code, 0, "{err}");
    let back = std::fs::read(&out).expect("written");
    let p = HostPolicy::parse(&back).expect("parse");
    assert_eq!(p.weight_type(), WeightType::F32);
    let q = std::fs::read(&int8).expect("int8");
    let q = HostPolicy::parse(&q).expect("parse");
    assert_eq!(gnrel_reference::PolicyWeights::from_policy(&p).layers, gnrel_reference::PolicyWeights::from_policy(&q).layers);
}

#[test]
fn compare_reports_a_twin_against_its_source_and_refuses_mismatches() {
    let source = root().join("policies/half_cheetah.gnrl");
    let twin = root().join("policies/half_cheetah.f16.gnrl");
    let dir = tmp("compare");
    let (code, stdout, err) = run(&[], &["compare", s(&source), s(&twin), "--out", s(&dir), "--episodes", "1", "--every", "50", "--force"]);
    assert_eq!(code, 0, "{err}");
    assert!(stdout.contains("closed loop over 1 episodes"), "{stdout}");
    let r: gnrel_analysis::compare::CompareReport =
        serde_json::from_slice(&std::fs::read(dir.join("compare.json")).expect("report")).expect("a compare report");
    assert_eq!(r.schema, gnrel_analysis::compare::SCHEMA);
    assert_eq!((r.base.weights.name(), r.other.weights.name()), ("f32", "f16"));
    assert_eq!(r.inputs.steps, 20, "every 50th of 1000 steps");
    // f16 weights: actions within 2 % of the half-range, the same most relevant component nearly always.
    assert!(r.inputs.action_max_abs < 0.02 && r.inputs.top_component_same > 0.95, "{:?}", r.inputs);
    // A policy of another robot, and a sweep of another blob, are refused.
    let walker = root().join("policies/walker2d.gnrl");
    let (code, _, err) = run(&[], &["compare", s(&source), s(&walker), "--out", s(&dir), "--episodes", "1", "--force"]);
    assert_eq!(code, 2, "{err}");
    let sweep = root().join("results/reports/faults/half_cheetah/faults.json");
    let (code, _, err) =
        run(&[], &["compare", s(&source), s(&twin), "--out", s(&dir), "--episodes", "1", "--faults", s(&sweep), s(&sweep), "--force"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not a sweep of"), "{err}");
}

/// The committed comparisons (`results/reports/quantised/NAME-TYPE/compare.json`) are typed
/// reports of the committed blobs: a twin or source that changed since makes them stale.
#[test]
fn committed_comparisons_are_of_the_committed_blobs() {
    let dir = root().join("results/reports/quantised");
    let mut seen = 0;
    for entry in std::fs::read_dir(&dir).expect("results/reports/quantised") {
        let path = entry.expect("entry").path().join("compare.json");
        if !path.exists() {
            continue;
        }
        let r: gnrel_analysis::compare::CompareReport =
            serde_json::from_slice(&std::fs::read(&path).expect("read")).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        for side in [&r.base, &r.other] {
            let bytes = std::fs::read(root().join(&side.policy)).unwrap_or_else(|e| panic!("{}: {e}", side.policy));
            assert_eq!(side.sha256, sha256(&bytes), "{}: stale for {}", path.display(), side.policy);
        }
        let f = r.faults.as_ref().expect("the sweeps' agreement");
        assert!(f.relevance_tau >= 0.95, "{}: τ {}", path.display(), f.relevance_tau);
        assert_eq!((f.predicted_tau, f.predicted_levels_same), (1.0, 1.0), "{}: the table's assessment is the twin's too", path.display());
        seen += 1;
    }
    assert!(seen >= 8, "{seen} comparisons");
}
