//! The typed artifact against the shipped one: every manifest and JSON dump in `policies/`
//! reads into its type and writes back byte for byte, the dump is what the exporter makes of
//! the blob, and `docs/policy-json.md` names exactly the dump's fields.
use gnrel_exporter::manifest::PolicyJson;
use gnrel_exporter::{Manifest, PolicyWeights};
use gnrel_runtime::host::HostPolicy;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn policies() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../policies")
}

const SHIPPED: [&str; 5] = ["half_cheetah", "walker2d", "fetch_reach", "go1", "panda"];

#[test]
fn shipped_manifests_and_dumps_round_trip_and_match_their_blobs() {
    for name in SHIPPED {
        let dir = policies();
        let text = std::fs::read_to_string(dir.join(format!("{name}.manifest.json"))).expect("manifest");
        let m: Manifest = serde_json::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(m.to_json(), text, "{name}: the manifest writes back as it was read");
        let blob = std::fs::read(dir.join(format!("{name}.gnrl"))).expect("blob");
        let policy = HostPolicy::parse(&blob).expect("the shipped blob parses");
        let weights = PolicyWeights::from_policy(&policy);
        // The manifest describes the blob beside it.
        let fresh = Manifest::new(&weights, &blob, m.provenance.clone());
        assert_eq!(fresh, m, "{name}: the manifest is the one the exporter makes of the blob");
        let dump = std::fs::read_to_string(dir.join(format!("{name}.json"))).expect("dump");
        let typed: PolicyJson = serde_json::from_str(&dump).expect("dump parses");
        assert_eq!(typed.to_json(), dump, "{name}: the dump writes back as it was read");
        assert_eq!(PolicyJson::of(&weights).to_json(), dump, "{name}: the dump is the exporter's of the blob");
    }
}

/// The backticked names of `md`.
fn documented(md: &str) -> BTreeSet<String> {
    md.split('`')
        .skip(1)
        .step_by(2)
        .flat_map(|c| c.split(|ch: char| !(ch.is_ascii_alphanumeric() || ch == '_')).map(str::to_owned).collect::<Vec<_>>())
        .filter(|s| !s.is_empty())
        .collect()
}

fn keys(v: &serde_json::Value, out: &mut BTreeSet<String>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                out.insert(k.clone());
                keys(x, out);
            }
        }
        serde_json::Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
        _ => {}
    }
}

#[test]
fn the_policy_json_document_names_the_dumps_fields() {
    let md = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/policy-json.md")).expect("doc");
    let names = documented(&md);
    let dump: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(policies().join("half_cheetah.json")).expect("dump")).expect("json");
    let mut written = BTreeSet::new();
    keys(&dump, &mut written);
    // A quantised blob's dump adds `weights` (the shipped dumps are of f32 blobs).
    let int8 = std::fs::read(policies().join("half_cheetah.int8.gnrl")).expect("int8 twin");
    let p = HostPolicy::parse(&int8).expect("parse");
    let q: serde_json::Value = serde_json::from_str(&PolicyJson::of(&PolicyWeights::from_policy(&p)).to_json()).expect("json");
    assert_eq!(q["weights"], "int8");
    keys(&q, &mut written);
    let missing: Vec<&String> = written.iter().filter(|k| !names.contains(*k)).collect();
    assert!(missing.is_empty(), "dump fields not in docs/policy-json.md: {missing:?}");
    let table: BTreeSet<String> =
        md.lines().filter(|l| l.starts_with("| `")).flat_map(|l| documented(l.split('|').nth(1).unwrap_or(""))).collect();
    let stale: Vec<&String> = table.iter().filter(|k| !written.contains(*k)).collect();
    assert!(stale.is_empty(), "docs/policy-json.md documents fields the dump does not have: {stale:?}");
}

#[test]
fn fault_table_records_of_schema_3_dumps_still_read() {
    use gnrel_exporter::manifest::FaultTableRecord;
    use gnrel_runtime::{Family, Kind};
    let record = |kind: &str, mode: &str| {
        format!(r#"{{"kind":"{kind}","index":1,"mode":"{mode}","strength":0.5,"loss":0.2,"interval":[0.1,0.3],"episodes":10}}"#)
    };
    let read = |kind: &str, mode: &str| serde_json::from_str::<FaultTableRecord>(&record(kind, mode)).map(|r| (r.kind, r.mode));
    // Schema 3 wrote the runtime's variant names; schema 4 the families every report writes.
    assert_eq!(read("sensor", "zero").expect("reads"), (Kind::Sensor, Family::Occluded));
    assert_eq!(read("actuator", "zero").expect("reads"), (Kind::Actuator, Family::Blocked));
    assert_eq!(read("sensor", "biased").expect("reads"), (Kind::Sensor, Family::Bias));
    assert_eq!(read("sensor", "bias").expect("reads"), (Kind::Sensor, Family::Bias));
    assert_eq!(read("actuator", "limp").expect("reads"), (Kind::Actuator, Family::Limp));
    // A mode of the other kind, or none at all, is refused.
    for (kind, mode) in [("sensor", "weak"), ("actuator", "noisy"), ("actuator", "occluded"), ("sensor", "broken")] {
        assert!(read(kind, mode).is_err(), "{kind} {mode}");
    }
}
