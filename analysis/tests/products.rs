//! The typed products against the committed ones: every `faults.json`, `detect.json`, `explain.json` and study
//! `report.json` in `results/` deserialises into its type and serialises back to the very same
//! bytes (so no field was renamed, dropped, reordered or reformatted), every `study.json` to
//! the same JSON; and the field tables of the documentation name exactly the fields the types
//! write, so a renamed field cannot drift from its documentation.
use gnrel_analysis::detect::report::DetectReport;
use gnrel_analysis::explain::ExplainReport;
use gnrel_analysis::faults::FaultsReport;
use gnrel_analysis::study::{StudyPlan, StudyReport};
use gnrel_analysis::sweep_study::{SweepPlan, SweepStudyReport, is_sweep_plan};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Every file named `name` under `results/` (sorted).
fn committed(name: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, name: &str, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).expect("results/ is readable").flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(&p, name, out);
            } else if p.file_name().is_some_and(|n| n == name) {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root().join("results"), name, &mut out);
    out.sort();
    out
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn every_committed_faults_report_reads_and_writes_back_byte_for_byte() {
    let files = committed("faults.json");
    assert!(files.len() >= 22, "the sweeps of results/reports/faults and results/reports/critic: {}", files.len());
    for f in files {
        let report = FaultsReport::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(report.to_json(), text(&f), "{}", f.display());
        assert_eq!(report.points().len(), report.faults.len());
    }
}

#[test]
fn every_committed_detect_report_writes_back_byte_for_byte() {
    let files = committed("detect.json");
    assert!(files.len() >= 12, "the detection sweeps of results/reports/detect: {}", files.len());
    for f in files {
        let r: DetectReport = serde_json::from_str(&text(&f)).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(serde_json::to_string_pretty(&r).expect("json") + "\n", text(&f), "{}", f.display());
        assert_eq!(r.detectors.len(), 4, "{}", f.display());
        assert!(r.trials.iter().all(|t| t.calls.len() == 4));
    }
}

#[test]
fn every_committed_explain_and_study_report_writes_back_byte_for_byte() {
    let explains = committed("explain.json");
    assert!(explains.len() >= 4, "the shipped policies' explain reports (the example robot's too): {}", explains.len());
    for f in explains {
        let r: ExplainReport = serde_json::from_str(&text(&f)).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(r.to_json(), text(&f), "{}", f.display());
    }
    let (sweeps, reports): (Vec<PathBuf>, Vec<PathBuf>) = committed("report.json").into_iter().partition(|f| is_sweep_report(f));
    assert!(reports.len() >= 7, "every committed study's report: {}", reports.len());
    for f in reports {
        let r: StudyReport = serde_json::from_str(&text(&f)).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(r.to_json(), text(&f), "{}", f.display());
    }
    assert!(!sweeps.is_empty(), "the committed sweep study's report");
    for f in sweeps {
        let r: SweepStudyReport = serde_json::from_str(&text(&f)).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        assert_eq!(r.to_json(), text(&f), "{}", f.display());
    }
    // The driver (Python) writes study.json: the same JSON, not the same bytes.
    let plans = committed("study.json");
    assert!(plans.len() >= 8);
    for f in plans {
        let raw: Value = serde_json::from_str(&text(&f)).expect("JSON");
        if is_sweep_plan(text(&f).as_bytes()) {
            let plan = SweepPlan::read(&f).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(serde_json::to_value(&plan).expect("plan"), raw, "{}", f.display());
            assert!(!plan.jobs.is_empty());
        } else {
            let plan = StudyPlan::read(&f).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(serde_json::to_value(&plan).expect("plan"), raw, "{}", f.display());
            assert!(!plan.jobs.is_empty());
        }
    }
}

/// Whether a `report.json` is a sweep study's (schema `gnrel-sweep-study-report`).
fn is_sweep_report(f: &Path) -> bool {
    let v: Value = serde_json::from_str(&text(f)).expect("JSON");
    v["schema"] == gnrel_analysis::sweep_study::SCHEMA
}

/// The names written in backticks in `md` (identifier-like runs inside each `…`).
fn documented(md: &str) -> BTreeSet<String> {
    md.split('`')
        .skip(1)
        .step_by(2)
        .flat_map(|code| code.split(|c: char| !(c.is_ascii_alphanumeric() || c == '_')).map(str::to_owned).collect::<Vec<_>>())
        .filter(|s| !s.is_empty())
        .collect()
}

/// The first-column names of the field tables in `md` (rows that start with a backticked name).
fn table_fields(md: &str) -> BTreeSet<String> {
    md.lines().filter(|l| l.starts_with("| `")).flat_map(|l| documented(l.split('|').nth(1).unwrap_or(""))).collect()
}

/// Every object key in `v`, except the keys of the maps named in `data` (whose keys are data:
/// predictor and mode names), whose values are still walked, and anything under `opaque`
/// (a record documented elsewhere, e.g. the study file's own settings).
fn keys(v: &Value, data: &[&str], out: &mut BTreeSet<String>) {
    keys_but(v, data, &[], out)
}

fn keys_but(v: &Value, data: &[&str], opaque: &[&str], out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                out.insert(k.clone());
                if opaque.contains(&k.as_str()) {
                    continue;
                }
                if data.contains(&k.as_str()) {
                    for y in x.as_object().into_iter().flat_map(|o| o.values()) {
                        keys_but(y, data, opaque, out);
                    }
                } else {
                    keys_but(x, data, opaque, out);
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| keys_but(x, data, opaque, out)),
        _ => {}
    }
}

/// `md` between the heading line containing `from` and the next heading of its level or above.
fn section<'a>(md: &'a str, from: &str) -> &'a str {
    let start = md.find(from).unwrap_or_else(|| panic!("no section {from}"));
    let level = md[..start].rsplit('\n').next().map_or(0, |l| l.chars().take_while(|&c| c == '#').count()).max(1);
    let rest = &md[start..];
    let body_start = rest.find('\n').map_or(rest.len(), |i| i + 1);
    let end = rest[body_start..]
        .match_indices("\n#")
        .find(|(i, _)| rest[body_start + i + 1..].chars().take_while(|&c| c == '#').count() <= level)
        .map_or(rest.len(), |(i, _)| body_start + i);
    &rest[..end]
}

#[test]
fn the_documented_fields_are_the_fields_the_types_write() {
    let faults_md = text(&root().join("docs/faults.md"));
    // faults.json: every field any committed sweep writes (with --critic, with success rates).
    let mut written = BTreeSet::new();
    for f in committed("faults.json") {
        let r = FaultsReport::read(&f).expect("report");
        keys(&serde_json::to_value(&r).expect("value"), &["correlation_by_mode", "predictors", "predictors_mode_weighted"], &mut written);
    }
    let doc = section(&faults_md, "### `faults.json`");
    let names = documented(doc);
    let predictor_table = documented(section(&faults_md, "## `gnrel faults`"));
    let missing: Vec<&String> = written.iter().filter(|k| !names.contains(*k) && !predictor_table.contains(*k)).collect();
    assert!(missing.is_empty(), "faults.json fields not in docs/faults.md: {missing:?}");
    let stale: Vec<String> = table_fields(doc).into_iter().filter(|k| !written.contains(k)).collect();
    assert!(stale.is_empty(), "docs/faults.md documents faults.json fields no sweep writes: {stale:?}");

    // explain.json: its paragraph in the same document.
    let explain = committed("explain.json").remove(0);
    let r: ExplainReport = serde_json::from_str(&text(&explain)).expect("explain");
    let mut written = BTreeSet::new();
    keys(&serde_json::to_value(&r).expect("value"), &[], &mut written);
    let names = documented(section(&faults_md, "## `gnrel explain`"));
    let missing: Vec<&String> =
        written.iter().filter(|k| !names.contains(*k) && !["schema", "schema_version"].contains(&k.as_str())).collect();
    assert!(missing.is_empty(), "explain.json fields not in docs/faults.md: {missing:?}");

    // The study report: its paragraph in tools/study/README.md.
    let study_md = text(&root().join("tools/study/README.md"));
    let names = documented(&study_md);
    let mut written = BTreeSet::new();
    for f in committed("report.json") {
        let v = if is_sweep_report(&f) {
            serde_json::to_value(serde_json::from_str::<SweepStudyReport>(&text(&f)).expect("report")).expect("value")
        } else {
            serde_json::to_value(serde_json::from_str::<StudyReport>(&text(&f)).expect("report")).expect("value")
        };
        keys_but(&v, &[], &["study"], &mut written);
    }
    let missing: Vec<&String> =
        written.iter().filter(|k| !names.contains(*k) && !["schema", "schema_version"].contains(&k.as_str())).collect();
    assert!(missing.is_empty(), "report.json fields not in tools/study/README.md: {missing:?}");
}
