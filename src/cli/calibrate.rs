//! `gnrel calibrate --policy FILE.gnrl --faults A/faults.json [--faults B/faults.json …] --out
//! NEW.gnrl`: the blob with its severity thresholds fitted to measured fault sweeps, so that the
//! level the runtime prints means a measured band of return loss.
//!
//! Every fault of every given sweep (`gnrel faults` reports of policies of the same robot) is a
//! point (the runtime's severity score, the band its measured loss fell in: negligible < 10 %,
//! minor 10–30 %, major 30–60 %, critical > 60 %); the thresholds `[minor, major, critical]`
//! are the cuts between sorted scores under which the most points print their band, by the
//! runtime's own rule (`Level::of`; `gnrel_analysis::calibration::fit`). To calibrate a
//! policy without fitting its own sweep — the honest way, since the level agreement of a
//! policy's own sweep is then out of sample — pass the sweeps of *other* policies of the robot
//! (other seeds of the same recipe); `--held-out X/faults.json` checks the fitted thresholds on
//! sweeps that were not fitted (the policy's own, other seeds') and records that out-of-sample
//! agreement in the manifest.
//!
//! `--table A/faults.json` writes the measured fault table into the blob (format version 2,
//! `gnrel_runtime::table`): every fault of that sweep — which must be a `gnrel faults` sweep of
//! this very blob (its `policy_sha256`) — with its loss (0 nominal, 1 random policy), interval
//! and episodes, the nominal relevance profile and the drift threshold. `Policy::assess` then
//! answers from it. `--faults` may then be left out (the thresholds stay as they are; they
//! serve the relevance fallback, for faults the table lacks).
//!
//! Only the thresholds and the table change (`gnrel_exporter::rewrite`: the written blob is
//! checked to hold the same weights). The manifest beside the input (`FILE.manifest.json`), when there is
//! one, is carried over with the new size and checksums and a `calibration` record in its
//! provenance; `--json` writes the open dump too.
use super::shared::{PolicyFile, check_file_outputs, print_stdout};
use anyhow::{Context, Result};
use gnrel_analysis::calibration::{Input, fit};
use gnrel_exporter::manifest::{Calibration, Provenance};
use gnrel_exporter::{Manifest, manifest_path, rewrite, write_product};
use gnrel_models::robot::Robot;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The policy blob whose thresholds to set.
    #[arg(long)]
    policy: PathBuf,
    /// A `faults.json` of `gnrel faults` (repeat for several sweeps; same robot as the policy):
    /// the threshold fit.
    #[arg(long = "faults", required_unless_present_any = ["table", "detector"])]
    faults: Vec<PathBuf>,
    /// A `faults.json` of `gnrel faults` of this blob: written into it as its measured fault
    /// table.
    #[arg(long)]
    table: Option<PathBuf>,
    /// Fit the online fault detector's nominal profile on nominal episodes of this policy and
    /// write it into the blob (docs/detect.md; the fit's flags below).
    #[arg(long)]
    detector: bool,
    #[command(flatten)]
    fit: super::detect::FitArgs,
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

pub fn run(a: Args, given: Option<&Robot>) -> Result<()> {
    let mp = manifest_path(&a.out);
    let mut outputs = vec![("--out", a.out.as_path()), ("the manifest", mp.as_path())];
    outputs.extend(a.json.as_deref().map(|j| ("--json", j)));
    // The input blob's manifest belongs to the input: never an output.
    let input_manifest = manifest_path(&a.policy);
    let mut inputs: Vec<&Path> = vec![a.policy.as_path(), input_manifest.as_path()];
    inputs.extend(a.faults.iter().chain(&a.held_out).chain(&a.table).map(PathBuf::as_path));
    let _locked = check_file_outputs(&inputs, &outputs, a.force)?;
    let file = PolicyFile::read(&a.policy)?;
    let policy = file.parse()?;
    let before = policy.thresholds();
    let robot = super::shared::robot_of(&policy, &a.policy.display().to_string(), given)?;
    let input = Input { path: &a.policy, bytes: file.bytes(), robot: &robot, thresholds: before };
    let (thresholds, calibration) = match a.faults.is_empty() {
        true => (before, None),
        false => fit(&input, &a.faults, &a.held_out).map(|(t, c)| (t, Some(c)))?,
    };
    let (table, source) = match &a.table {
        Some(path) => {
            let (bytes, source) = gnrel_analysis::table::for_blob(path, &policy, (&file.path, file.bytes()), &robot)?;
            (bytes, Some(source))
        }
        None => (policy.fault_table().map_or_else(Vec::new, |t| t.bytes().to_vec()), None),
    };
    let (detector, detector_source) = match a.detector {
        true => {
            let plan = a.fit.plan()?;
            let fitted = gnrel_analysis::detect::fit::fit(&policy, &gnrel_analysis::faults::Conditions::nominal(&robot), &plan)?;
            let source = fitted.source(&plan);
            (fitted.bytes, Some(source))
        }
        false => (policy.detector().map_or_else(Vec::new, |d| d.bytes().to_vec()), None),
    };
    let sections = gnrel_exporter::Sections { table, detector };
    let (weights, blob) = rewrite(&policy, thresholds, sections).context("the calibrated blob")?;
    let old = Manifest::read(&manifest_path(&a.policy)).map(|m| m.provenance).unwrap_or_default();
    let provenance = Provenance {
        calibration: calibration.or(old.calibration.clone()),
        fault_table: source.or(old.fault_table.clone()),
        detector: detector_source.or(old.detector.clone()),
        ..old
    };
    let m = Manifest::new(&weights, &blob, provenance);
    write_product(&weights, &a.out, &blob, &m, a.json.as_deref())?;
    let mut text = match (&a.faults.is_empty(), m.provenance.calibration.as_ref()) {
        (false, c) => summary(&a.out, before, thresholds, c),
        (true, _) => format!("{}: thresholds unchanged ({:.4} / {:.4} / {:.4})\n", a.out.display(), before[0], before[1], before[2]),
    };
    if let (Some(_), Some(t)) = (&a.table, m.provenance.fault_table.as_ref()) {
        text += &format!(
            "fault table: {} faults measured over {} episodes from seed {}, {} bytes (from {})\n",
            t.records, t.episodes, t.seed, t.bytes, t.faults
        );
    }
    if let (true, Some(d)) = (a.detector, m.provenance.detector.as_ref()) {
        text += &format!(
            "detector profile: {} bytes, predictor fitted on {} perturbed steps, thresholds on {} nominal steps from seed {} (smallest R² {:.3})\n",
            d.bytes, d.steps[0], d.steps[1], d.seed, d.r2_min
        );
    }
    print_stdout(&text)
}

/// What `calibrate` prints.
fn summary(out: &Path, before: [f32; 3], after: [f32; 3], c: Option<&Calibration>) -> String {
    let fmt = |t: [f32; 3]| format!("{:.4} / {:.4} / {:.4}", t[0], t[1], t[2]);
    let Some(c) = c else { return String::new() };
    let mut text = format!(
        "{}: thresholds (minor / major / critical) {} -> {}, fitted on {} faults of {} sweep(s)\nfaults whose level is their measured band: {} -> {} of {} (in sample)\n",
        out.display(),
        fmt(before),
        fmt(after),
        c.of,
        c.sweeps.len(),
        c.matching_before,
        c.matching,
        c.of,
    );
    for h in &c.held_out {
        text += &format!("held out {}: {} -> {} of {}\n", h.faults, h.matching_before, h.matching, h.of);
    }
    text + &format!("manifest: {}\n", manifest_path(out).display())
}
