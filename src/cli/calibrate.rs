//! `gnrel calibrate --policy FILE.gnrl --faults A/faults.json [--faults B/faults.json …] --out
//! NEW.gnrl`: the blob with its severity thresholds fitted to measured fault sweeps (issue #10,
//! item 4), so that the level the runtime prints means a measured band of return loss.
//!
//! Every fault of every given sweep (`gnrel faults` reports of policies of the same robot) is a
//! point (the runtime's severity score, the band its measured loss fell in: negligible < 10 %,
//! minor 10–30 %, major 30–60 %, critical > 60 %); the thresholds `[minor, major, critical]`
//! are the cuts between sorted scores under which the most points print their band, by the
//! runtime's own rule (`Level::of`). To calibrate a policy without fitting its own sweep — the
//! honest way, since the level agreement of a policy's own sweep is then out of sample — pass
//! the sweeps of *other* policies of the robot (other seeds of the same recipe); `--held-out
//! X/faults.json` checks the fitted thresholds on sweeps that were not fitted (the policy's own,
//! other seeds') and records that out-of-sample agreement in the manifest.
//!
//! Only the thresholds change: the weights, graph, maps and ε are copied, and the written blob
//! is checked to hold the same weights. The manifest beside the input (`FILE.manifest.json`),
//! when there is one, is carried over with the new size and checksums and a `calibration`
//! record in its provenance; `--json` writes the open dump too.
use super::export::{manifest_path, write_blob_product};
use super::shared::{PolicyFile, bad_input, check_outputs, print_stdout};
use crate::faults::report::{agreement, band, fit_thresholds};
use anyhow::{Context, Result};
use gnrel_exporter::manifest::manifest;
use gnrel_reference::PolicyWeights;
use gnrel_runtime::Level;
use serde_json::{Value, json};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The policy blob whose thresholds to set.
    #[arg(long)]
    policy: PathBuf,
    /// A `faults.json` of `gnrel faults` (repeat for several sweeps; same robot as the policy).
    #[arg(long = "faults", required = true)]
    faults: Vec<PathBuf>,
    /// A `faults.json` to check the fitted thresholds on without fitting it (repeat): its level
    /// agreement is printed and recorded as out of sample.
    #[arg(long = "held-out")]
    held_out: Vec<PathBuf>,
    /// The calibrated blob to write (its manifest goes beside it, as `gnrel export` writes).
    #[arg(long)]
    out: PathBuf,
    /// Also write the open JSON dump here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
}

/// The `(score, measured band)` points of one sweep.
fn points(path: &Path, robot: &str) -> Result<Vec<(f32, Level)>> {
    let bytes = gnrel_files::read_bounded(path, 64 << 20, "faults report").map_err(|e| super::BadInput(e.to_string()))?;
    let r: Value = serde_json::from_slice(&bytes).with_context(|| format!("{}: not JSON", path.display()))?;
    if r["schema"] != "gnrel-faults" {
        bad_input!("{}: not a gnrel faults report (schema {})", path.display(), r["schema"]);
    }
    if r["schema_version"].as_u64().is_none_or(|v| v < 2) {
        bad_input!(
            "{}: a faults report of schema version {} scores every mode of a component alike; re-run `gnrel faults` (version 2 scores a fault in its mode)",
            path.display(),
            r["schema_version"]
        );
    }
    if r["env"].as_str() != Some(robot) {
        bad_input!("{}: a sweep of {}, the policy is for {robot}", path.display(), r["env"]);
    }
    let faults = r["faults"].as_array().with_context(|| format!("{}: no faults", path.display()))?;
    faults
        .iter()
        .map(|f| match (f["predicted"]["score"].as_f64(), f["drop_share"].as_f64()) {
            (Some(score), Some(share)) => Ok((score as f32, band(share))),
            _ => bad_input!("{}: a fault without predicted.score or drop_share: {}", path.display(), f["fault"]),
        })
        .collect()
}

pub fn run(a: Args) -> Result<()> {
    let mp = manifest_path(&a.out);
    let mut outputs = vec![("--out", a.out.as_path()), ("the manifest", mp.as_path())];
    outputs.extend(a.json.as_deref().map(|j| ("--json", j)));
    let mut inputs: Vec<&Path> = vec![a.policy.as_path()];
    inputs.extend(a.faults.iter().chain(&a.held_out).map(PathBuf::as_path));
    check_outputs(&inputs, &outputs, a.force)?;
    let file = PolicyFile::read(&a.policy)?;
    let policy = file.parse()?;
    let robot = policy.robot().to_owned();
    let mut all = Vec::new();
    let mut per_sweep = Vec::new();
    for f in &a.faults {
        let p = points(f, &robot)?;
        per_sweep.push((f.display().to_string(), p.len()));
        all.extend(p);
    }
    let (thresholds, matching) = fit_thresholds(&all);
    let before = agreement(&all, policy.thresholds());
    let mut held_out = Vec::new();
    for f in &a.held_out {
        if a.faults.contains(f) {
            bad_input!("{}: given as --faults and as --held-out; a held-out sweep must not be fitted", f.display());
        }
        let p = points(f, &robot)?;
        held_out.push((f.display().to_string(), agreement(&p, policy.thresholds()), agreement(&p, thresholds), p.len()));
    }

    let mut weights = PolicyWeights::from_policy(&policy);
    let old_thresholds = weights.topology.thresholds;
    weights.topology.thresholds = thresholds;
    let blob = weights.to_blob()?;
    let written = PolicyFile::from_bytes(&a.out.display().to_string(), blob);
    let check = written.parse().context("the calibrated blob does not parse")?;
    if PolicyWeights::from_policy(&check).layers != weights.layers || check.thresholds() != thresholds {
        anyhow::bail!("the calibrated blob does not hold the input's weights and the fitted thresholds");
    }

    let calibration = json!({
        "method": "thresholds [minor, major, critical] between sorted severity scores maximising the faults whose level (Level::of) is their measured band, pooled over the sweeps",
        "bands": {"negligible": "< 10 %", "minor": "10–30 %", "major": "30–60 %", "critical": "> 60 % of the nominal return"},
        "sweeps": per_sweep.iter().map(|(f, n)| json!({"faults": f, "points": n})).collect::<Vec<_>>(),
        "thresholds_before": old_thresholds,
        "thresholds": thresholds,
        "matching_before": before,
        "matching": matching,
        "of": all.len(),
        "held_out": held_out.iter().map(|(f, before, after, n)| json!({"faults": f, "matching_before": before, "matching": after, "of": n})).collect::<Vec<_>>(),
        "input_blob": a.policy.display().to_string(),
        "input_sha256": manifest(&PolicyWeights::from_policy(&policy), file.bytes(), Value::Null)["sha256"],
    });
    let old_manifest: Option<Value> = std::fs::read(manifest_path(&a.policy)).ok().and_then(|b| serde_json::from_slice(&b).ok());
    let mut provenance = old_manifest.as_ref().map_or(json!({}), |m| m["provenance"].clone());
    if let Some(p) = provenance.as_object_mut() {
        p.insert("calibration".into(), calibration);
    }
    let m = manifest(&weights, written.bytes(), provenance);
    write_blob_product(&weights, &a.out, written.bytes(), &m, a.json.as_deref())?;
    let fmt = |t: [f32; 3]| format!("{:.4} / {:.4} / {:.4}", t[0], t[1], t[2]);
    let mut text = format!(
        "{}: thresholds (minor / major / critical) {} -> {}, fitted on {} faults of {} sweep(s)\nfaults whose level is their measured band: {before} -> {matching} of {} (in sample)\n",
        a.out.display(),
        fmt(old_thresholds),
        fmt(thresholds),
        all.len(),
        per_sweep.len(),
        all.len(),
    );
    for (f, before, after, n) in &held_out {
        text += &format!("held out {f}: {before} -> {after} of {n}\n");
    }
    text += &format!("manifest: {}\n", mp.display());
    print_stdout(&text)
}
