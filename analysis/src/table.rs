//! A blob's measured fault table from a `gnrel faults` sweep of that blob
//! (`gnrel calibrate --table`): every fault's loss with its interval, the episodes behind it,
//! the conditions, the nominal relevance profile and the drift threshold, encoded as the
//! runtime reads it (`gnrel_runtime::table`).
use crate::faults::FaultsReport;
use crate::{Error, Result};
use gnrel_exporter::manifest::{TableSource, sha256_hex};
use gnrel_runtime::table::{self, Conditions, Record, TableSpec};
use std::path::Path;

/// The table section of the sweep at `path` — which must be a `gnrel faults` sweep of this very
/// blob (`blob`: its bytes; its SHA-256 is the report's `policy_sha256`) — and the manifest's
/// record of where it came from (`gnrel calibrate --table`).
pub fn for_blob(
    path: &Path,
    policy: &gnrel_runtime::host::HostPolicy<'_>,
    blob: (&Path, &[u8]),
    robot: &gnrel_models::robot::Robot,
) -> Result<(Vec<u8>, TableSource)> {
    let (report, bytes) = FaultsReport::read_with_bytes(path)?;
    let sha = sha256_hex(blob.1);
    if report.policy_sha256.as_deref() != Some(sha.as_str()) {
        return Err(Error::bad_product(
            path,
            format!(
                "a sweep of another blob (policy_sha256 {}); --table takes a `gnrel faults` sweep of {} itself",
                report.policy_sha256.as_deref().unwrap_or("absent: a version 2 report"),
                blob.0.display()
            ),
        ));
    }
    let d = policy.dims();
    let table = from_report(&report, path, robot, d.components, d.actions)?;
    let source = TableSource {
        faults: path.display().to_string(),
        sha256: sha256_hex(&bytes),
        records: report.faults.len(),
        bytes: table.len(),
        seed: report.seed,
        episodes: report.nominal.returns.len().max(report.episodes),
    };
    Ok((table, source))
}

/// The table section of the sweep `report` (read from `path`) of a policy of `robot` (a
/// gymnasium id) with `components` components and `actions` actions. Refused: a version 2
/// report (no loss scale), a report of another robot or shape, a fault that is not one of the
/// robot's, given twice or whose mode disagrees with its name ([`FaultsReport::injections`]),
/// no fault or more faults than a table holds, numbers that are not finite, a nominal return
/// not above the random one ([`table::has_loss_scale`]).
pub fn from_report(
    report: &FaultsReport,
    path: &Path,
    robot: &gnrel_models::robot::Robot,
    components: usize,
    actions: usize,
) -> Result<Vec<u8>> {
    let bad = |why: String| Error::bad_product(path, why);
    let (Some(random), Some(profile), Some(drift)) = (&report.random, &report.profile, &report.drift) else {
        return Err(bad("a faults report without a loss scale (schema version 2): re-run `gnrel faults` with this gnrel".into()));
    };
    if profile.sensor.len() != components || profile.actuator.len() != actions {
        return Err(bad(format!(
            "a sweep of a policy with {} components and {} actions; this one has {components} and {actions}",
            profile.sensor.len(),
            profile.actuator.len()
        )));
    }
    if report.faults.is_empty() {
        return Err(bad("a sweep of no fault: a table holds the measured faults of a sweep that has some".into()));
    }
    if report.faults.len() > table::MAX_RECORDS {
        return Err(bad(format!("{} faults; a table holds at most {}", report.faults.len(), table::MAX_RECORDS)));
    }
    let narrow = |what: &str, v: usize| u16::try_from(v).map_err(|_| bad(format!("{what} {v} does not fit a table")));
    let injections = report.injections(path, robot)?;
    let mut records = Vec::with_capacity(report.faults.len());
    for (f, inj) in report.faults.iter().zip(injections) {
        let (Some(loss), Some([lo, hi])) = (f.loss, f.loss_ci95) else {
            return Err(bad(format!("fault {:?} has no loss", f.fault)));
        };
        let finite = [loss, lo, hi].iter().all(|x| x.is_finite() && x.abs() < 1e30) && lo <= loss && loss <= hi;
        if !finite {
            return Err(bad(format!("fault {:?}: loss {loss} is not a finite number inside its interval [{lo}, {hi}]", f.fault)));
        }
        records.push(Record {
            fault: inj.fault,
            mode: inj.mode,
            loss: loss as f32,
            interval: [lo as f32, hi as f32],
            episodes: narrow("episodes", f.returns.len().max(1))?,
            success_lost: f.success_lost.map(|s| s as f32),
        });
    }
    let goal = report.nominal.success_rate.is_some();
    if records.iter().any(|r| r.success_lost.is_some() != goal) {
        return Err(bad("success rates for some faults and not others".into()));
    }
    let values = [report.nominal.return_mean, random.return_mean, drift.threshold];
    if !values.iter().all(|v| v.is_finite() && v.abs() < 1e30) || drift.threshold <= 0.0 {
        return Err(bad("nominal or random return, or drift threshold, not a finite number".into()));
    }
    if !table::has_loss_scale(report.nominal.return_mean as f32, random.return_mean as f32) {
        return Err(bad(format!(
            "the nominal return {:.4} is not above the random policy's {:.4}: the losses have no scale (a policy no better than random has no fault table)",
            report.nominal.return_mean, random.return_mean
        )));
    }
    let f32s = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let (sensor, actuator) = (f32s(&profile.sensor), f32s(&profile.actuator));
    let spec = TableSpec {
        episodes: narrow("episodes", report.nominal.returns.len().max(report.episodes))?,
        conditions: report
            .shift
            .as_ref()
            .map_or(Conditions { shift: 0, strength: 0.0 }, |s| Conditions { shift: s.code, strength: s.strength as f32 }),
        seed: u32::try_from(report.seed).map_err(|_| bad(format!("seed {} does not fit a table (u32)", report.seed)))?,
        nominal_return: report.nominal.return_mean as f32,
        random_return: random.return_mean as f32,
        drift_threshold: drift.threshold as f32,
        goal_task: goal,
        sensor_profile: &sensor,
        actuator_profile: &actuator,
        records: &records,
    };
    let mut out = vec![0u8; table::encoded_len(&spec)];
    table::encode(&spec, &mut out).ok_or_else(|| bad("the table does not encode".into()))?;
    gnrel_runtime::FaultTable::parse(&out, components, actions).map_err(|e| bad(format!("the table is refused by the runtime: {e}")))?;
    Ok(out)
}
