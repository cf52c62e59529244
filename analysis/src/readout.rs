//! What `gnrel demo` prints of an episode's relevance: the heatmap as a table and as a picture,
//! and the relevance shares — the runtime's live read-out, shown as what it is (each component's
//! and action's share of the relevance magnitude), never as a level: the assessment
//! (`crate::assessment`) is the one answer to "what does this fault cost".
use crate::{Error, Result};
use gnrel_exporter::manifest::Calibration;
use gnrel_exporter::{Manifest, manifest_path};
use gnrel_runtime::host::{HostAccumulator, HostPolicy};
use gnrel_runtime::{Fault, Severity};
use std::fmt::Write;
use std::path::Path;

/// The heatmap table: the mean relevance over the steps, each action row divided by its largest
/// magnitude; columns as wide as their names (the Fetch arm's are `robot0:…_link`).
pub fn heatmap_text(policy: &HostPolicy<'_>, acc: &HostAccumulator) -> Result<String> {
    let readout = acc.readout()?;
    let (comps, acts) = (policy.components(), policy.actions());
    let mut text = String::from("\nrelevance heatmap (ε-rule; mean over steps, each action row / its max |R|):\n");
    let head = "action \\ component";
    let lw = acts.iter().map(|a| a.actuator.len()).chain([head.len()]).max().unwrap_or(0);
    let cw: Vec<usize> = comps.iter().map(|c| c.len().max(10)).collect();
    let _ = write!(text, "{head:>lw$}");
    for (c, w) in comps.iter().zip(&cw) {
        let _ = write!(text, " {c:>w$}");
    }
    text.push('\n');
    for (a, info) in acts.iter().enumerate() {
        let _ = write!(text, "{:>lw$}", info.actuator);
        for (c, w) in cw.iter().enumerate() {
            let _ = write!(text, " {:>w$.3}", readout.heat(a, c));
        }
        text.push('\n');
    }
    Ok(text)
}

/// The heatmap picture at `path`, titled `title`.
pub fn heatmap_png(path: &Path, title: &str, policy: &HostPolicy<'_>, acc: &HostAccumulator) -> Result<()> {
    let readout = acc.readout()?;
    let (comps, acts) = (policy.components(), policy.actions());
    let names: Vec<&str> = acts.iter().map(|a| a.actuator).collect();
    let values: Vec<Vec<f64>> = (0..acts.len()).map(|a| (0..comps.len()).map(|c| f64::from(readout.heat(a, c))).collect()).collect();
    gnrel_plot::heatmap(path, title, &names, comps, &values, "").map_err(|e| Error::plot(path, e))
}

/// The `calibration` record of the blob's manifest (`FILE.manifest.json`, written by
/// `gnrel calibrate`), if it is there and records the thresholds the blob carries.
pub fn calibration(blob: &Path, thresholds: [f32; 3]) -> Option<Calibration> {
    let c = Manifest::read(&manifest_path(blob))?.provenance.calibration?;
    (c.thresholds.map(|t| t as f32) == thresholds).then_some(c)
}

/// What a calibration record says of the sweeps it was checked on but not fitted to.
fn held_out_text(c: &Calibration) -> String {
    let (matching, of) = c.held_out.iter().fold((0, 0), |(m, o), h| (m + h.matching, o + h.of));
    if of == 0 {
        "\n  (on other policies fewer are, see docs/faults.md)".into()
    } else {
        format!("\n  and {matching} of {of} faults of sweeps it was not fitted to (held out)")
    }
}

/// The relevance shares, largest first, and how the assessment reads them where its table has
/// no row (through the blob's thresholds, calibrated or not); `label` follows the heading.
pub fn shares_text(policy: &HostPolicy<'_>, acc: &HostAccumulator, calibration: Option<&Calibration>, label: &str) -> Result<String> {
    let (comps, acts) = (policy.components(), policy.actions());
    let t = policy.thresholds();
    let mut text = format!(
        "\nrelevance shares (the runtime's live read-out, not a level){label}: each component's and action's share of the relevance\n  magnitude, mean |R| per step (each kind sums to 100 %; docs/faults.md)\n"
    );
    let rank = |fault: fn(usize) -> Fault, n: usize| -> Result<Vec<(usize, Severity)>> {
        let mut v: Vec<_> = (0..n).map(|i| Ok((i, policy.severity(acc, fault(i))?))).collect::<Result<_>>()?;
        v.sort_by_key(|(_, s)| s.rank);
        Ok(v)
    };
    let nw = comps.iter().map(|c| c.len()).chain(acts.iter().map(|a| a.actuator.len())).max().unwrap_or(0).max(14);
    text += "  sensors (components), largest first:\n";
    for (c, s) in rank(Fault::Sensor, comps.len())? {
        let _ = writeln!(text, "  {:>2}. {:<nw$} {:>5.1} %", s.rank, comps[c], 100.0 * s.score);
    }
    text += "  actuators (actions), largest first:\n";
    for (a, s) in rank(Fault::Actuator, acts.len())? {
        let _ = writeln!(text, "  {:>2}. {:<nw$} {:>5.1} %", s.rank, acts[a].actuator, 100.0 * s.score);
    }
    let bands = "negligible < 10 %, minor 10–30 %, major 30–60 %, critical > 60 % of the return lost";
    let (minor, major, critical) = (100.0 * t[0], 100.0 * t[1], 100.0 * t[2]);
    let _ = match calibration {
        Some(c) => writeln!(
            text,
            "  a fault the table has no row for is assessed from its share (× its mode's relative size) through this blob's\n  calibrated thresholds (minor ≥ {minor:.1} %, major ≥ {major:.1} %, critical ≥ {critical:.1} %), which predict the band it costs ({bands});\n  fitted with `gnrel calibrate` on {} measured faults of its sweeps, {} of them in their band there (in sample){}",
            c.of,
            c.matching,
            held_out_text(c)
        ),
        None => writeln!(
            text,
            "  a fault the table has no row for is assessed from its share through this blob's thresholds (minor ≥ {minor:.1} %, major ≥ {major:.1} %,\n  critical ≥ {critical:.1} %), NOT calibrated: a score range until `gnrel calibrate` fits them to measured fault sweeps ({bands})"
        ),
    };
    Ok(text)
}

/// What a robot could tell of its conditions over the episodes just run (`gnrel eval
/// --shift`): the relevance drift from the fault table (what says whether the table's assessment
/// holds: docs/faults.md, "Under domain shift") and the detector's physics read-out.
pub fn conditions_text(watched: &[crate::faults::Watched]) -> String {
    let mut t = String::new();
    let drifts: Vec<f64> = watched.iter().filter_map(|w| w.drift).collect();
    if !drifts.is_empty() {
        let over = watched.iter().filter(|w| w.drift_exceeded == Some(true)).count();
        let (lo, hi) = drifts.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), d| (lo.min(*d), hi.max(*d)));
        let _ = writeln!(
            t,
            "conditions: relevance drift from the fault table {lo:.4} … {hi:.4}, over its threshold in {over}/{} episodes",
            drifts.len()
        );
        if over > 0 {
            t += "  these are not the conditions the fault table was measured in: its assessment is unreliable here (re-measure: gnrel faults --shift)\n";
        }
    }
    if let Some(last) = watched.last() {
        let _ = writeln!(
            t,
            "physics: the detector's as-built model leaves {:.2} × its nominal residual energy (1: the conditions it was fitted in)",
            last.physics
        );
    }
    t
}
