//! `detect.json` ([`DetectReport`], schema in docs/detect.md): per detector the detection rate
//! by cost band, the delay, top-1 and top-2 isolation, the mode told, false alarms on nominal
//! steps and under shifts; per fault its rows; every trial; and the runtime detector's
//! confusion matrix (CSV, PNG).
use super::{DETECTORS, Detector, Trial};
use crate::{Error, Result};
use gnrel_models::RobotGraph;
use gnrel_models::fault::{Fault, Injection};
use gnrel_models::shift::Shift;
use gnrel_models::written::FaultName;
use gnrel_runtime::host::HostPolicy;
use gnrel_runtime::{DetectorParams, Level, loss_level};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Schema version of `detect.json`.
pub const SCHEMA_VERSION: u32 = 1;
/// The cost from which a fault must be detected: the goal's scale (loss ≥ 0.30: major and
/// critical).
pub const COSTLY: f64 = 0.30;

/// Detection of the faults of one cost band.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BandRate {
    /// `negligible`, `minor`, `major`, `critical` (the table's loss of the fault).
    pub band: Level,
    /// Fault episodes.
    pub trials: usize,
    /// Detected at or after the onset.
    pub detected: usize,
    /// Their share.
    pub rate: f64,
}

/// False alarms of nominal episodes under one shift.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShiftRate {
    /// The shift (as `gnrel faults --shift` takes it).
    #[serde(with = "super::shift_text")]
    pub shift: Shift,
    /// Nominal steps under it.
    pub steps: usize,
    /// Alarms that named a fault.
    pub fault_alarms: usize,
    /// Alarms that said the conditions changed.
    pub changed_alarms: usize,
    /// Fault alarms per 1,000 steps.
    pub fault_alarms_per_1k_steps: f64,
}

/// One detector's figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorFigures {
    /// `runtime`, `zscore`, `action_change`, `relevance`.
    pub detector: Detector,
    /// Faults costing ≥ 30 %: share of their episodes detected at or after the onset.
    pub detection_rate: f64,
    /// By the table's cost band.
    pub detection_by_band: Vec<BandRate>,
    /// Faults costing ≥ 30 %, detected: median steps from the onset to the alarm.
    pub median_delay_steps: Option<f64>,
    /// Their 10th, 25th, 50th, 75th and 90th percentiles.
    pub delay_quantiles: Option<[f64; 5]>,
    /// Faults costing ≥ 30 %, detected: the suspect is the fault (kind and component or actuator).
    pub isolation_top1: Option<f64>,
    /// The fault is the suspect or the runner-up.
    pub isolation_top2: Option<f64>,
    /// `isolation_top1` of sensor faults.
    pub isolation_top1_sensor: Option<f64>,
    /// `isolation_top1` of actuator faults.
    pub isolation_top1_actuator: Option<f64>,
    /// The suspect's component is the fault's (whatever the kind).
    pub component_top1: Option<f64>,
    /// Detected faults costing ≥ 30 % whose mode the detector told right (family: occluded,
    /// stuck, noisy, bias, blocked, weak), of those it isolated top-1; `null` for a detector
    /// that tells no mode.
    pub mode_correct: Option<f64>,
    /// The same, of the mode told [`super::SETTLE_STEPS`] steps after the alarm.
    pub mode_correct_settled: Option<f64>,
    /// Alarms on nominal steps (nominal episodes on the robot as built, and the steps of fault
    /// episodes before the onset) per 10,000 steps.
    pub false_alarms_per_10k_steps: f64,
    /// Those alarms.
    pub false_alarms: usize,
    /// Those steps.
    pub nominal_steps: usize,
    /// Fault alarms per 1,000 nominal steps under every shift together.
    pub false_alarms_per_1k_steps_shifted: f64,
    /// By shift.
    pub shifted: Vec<ShiftRate>,
}

/// One fault of the sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultRow {
    /// The fault (`sensor:NAME:MODE`; its onsets in the trials).
    pub fault: FaultName,
    /// The table's loss of the fault (from the first step), `null` without a table record.
    pub loss: Option<f64>,
    /// Its band (`unknown` without a loss).
    #[serde(with = "band_or_unknown")]
    pub band: Option<Level>,
    /// Episodes.
    pub trials: usize,
    /// Per detector ([`DETECTORS`] order): episodes detected.
    pub detected: Vec<usize>,
    /// Per detector: episodes isolated top-1.
    pub top1: Vec<usize>,
    /// Per detector: median delay of the detected episodes.
    pub median_delay: Vec<Option<f64>>,
}

/// The detector profile a sweep used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ProfileRecord {
    /// `blob` (the blob's own) or `fitted` (fitted by `gnrel detect`, the blob has none).
    pub source: ProfileSource,
    /// Nominal episodes behind it and their first seed.
    pub episodes: u16,
    /// See `episodes`.
    pub seed: u32,
    /// Its parameters: κ, κᵢ, cap, confirm, bias ratio, changed share, memory, adaptation.
    #[serde(flatten)]
    pub params: DetectorParams,
    /// Bytes of the section.
    pub bytes: usize,
}

impl ProfileRecord {
    /// The record of profile `p`, from `source`.
    pub fn of(source: ProfileSource, p: &gnrel_runtime::Profile<'_>) -> Self {
        ProfileRecord { source, episodes: p.episodes(), seed: p.seed(), params: p.params(), bytes: p.bytes().len() }
    }
}

/// `detect.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectReport {
    /// `"gnrel-detect"`.
    pub schema: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The blob.
    pub policy: String,
    /// Its SHA-256.
    pub policy_sha256: String,
    /// Gymnasium id.
    pub env: String,
    /// Episodes per fault and per nominal condition.
    pub episodes: usize,
    /// First reset seed.
    pub seed: u64,
    /// Onsets used (steps).
    pub onsets: Vec<usize>,
    /// The profile.
    pub profile: ProfileRecord,
    /// The runtime detector's detection rate of faults costing ≥ 30 %.
    pub detection_rate: f64,
    /// Its median delay (steps).
    pub median_delay_steps: Option<f64>,
    /// Its top-1 isolation.
    pub isolation_top1: Option<f64>,
    /// Its top-2 isolation.
    pub isolation_top2: Option<f64>,
    /// Its false alarms per 10,000 nominal steps.
    pub false_alarms_per_10k_steps: f64,
    /// Where the costs come from: `table` (the blob's fault table) or `none` (every fault
    /// counts as costly).
    pub cost_from: CostFrom,
    /// Every detector, the runtime's first.
    pub detectors: Vec<DetectorFigures>,
    /// Every fault.
    pub faults: Vec<FaultRow>,
    /// Every episode.
    pub trials: Vec<Trial>,
}

/// Where a sweep's detector profile came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ProfileSource {
    /// The blob's own.
    Blob,
    /// Fitted by `gnrel detect` (the blob has none, or `--refit`).
    Fitted,
}

impl std::fmt::Display for ProfileSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ProfileSource::Blob => "blob",
            ProfileSource::Fitted => "fitted",
        })
    }
}

/// Where a detection sweep's fault costs come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CostFrom {
    /// The blob's fault table.
    Table,
    /// Nowhere: every fault counts as costly.
    None,
}

/// A band, `unknown` for none.
mod band_or_unknown {
    use gnrel_runtime::Level;
    pub(super) fn serialize<S: serde::Serializer>(v: &Option<Level>, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(v.map_or("unknown", Level::name))
    }
    pub(super) fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Level>, D::Error> {
        let text: String = serde::Deserialize::deserialize(d)?;
        match text.as_str() {
            "unknown" => Ok(None),
            t => Level::ALL.into_iter().find(|l| l.name() == t).map(Some).ok_or_else(|| serde::de::Error::custom(format!("no band {t:?}"))),
        }
    }
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    Some(quantile(v, 0.5))
}

fn share(n: usize, of: usize) -> Option<f64> {
    (of > 0).then(|| n as f64 / of as f64)
}

/// The report of `trials` of `policy` (`path`, its bytes' SHA-256), swept with `episodes` per
/// condition from `seed`.
#[allow(clippy::too_many_arguments)]
pub fn build(
    policy: &HostPolicy<'_>,
    graph: &RobotGraph,
    path: &str,
    sha256: &str,
    profile: ProfileRecord,
    trials: Vec<Trial>,
    episodes: usize,
    seed: u64,
) -> Result<DetectReport> {
    let has_table = policy.fault_table().is_some();
    // Each fault's cost and its parsed form.
    let loss_of = |inj: Injection| -> Option<f64> {
        let a = policy.assess(inj.fault, inj.mode, None).ok()?;
        (a.source != gnrel_runtime::Source::Relevance).then_some(f64::from(a.loss))
    };
    let mut faulted = Vec::new();
    for t in trials.iter().filter(|t| t.fault.is_some()) {
        let Some(f) = &t.fault else { continue };
        let inj = f.injection(graph).map_err(|e| Error::BadInput(format!("trial fault {f}: {e}")))?;
        faulted.push(Faulted { trial: t, inj, loss: loss_of(inj) });
    }
    let detectors: Vec<DetectorFigures> =
        DETECTORS.iter().enumerate().map(|(d, &detector)| figures(d, detector, &faulted, &trials, graph, has_table)).collect();
    let faults = fault_rows(&faulted, graph);
    let ours = detectors.first().cloned().ok_or_else(|| Error::BadInput("no detector".into()))?;
    let mut onsets: Vec<usize> = faulted.iter().map(|t| t.trial.onset).collect();
    onsets.sort_unstable();
    onsets.dedup();
    Ok(DetectReport {
        schema: "gnrel-detect".into(),
        schema_version: SCHEMA_VERSION,
        policy: path.into(),
        policy_sha256: sha256.into(),
        env: policy.robot().into(),
        episodes,
        seed,
        onsets,
        profile,
        detection_rate: ours.detection_rate,
        median_delay_steps: ours.median_delay_steps,
        isolation_top1: ours.isolation_top1,
        isolation_top2: ours.isolation_top2,
        false_alarms_per_10k_steps: ours.false_alarms_per_10k_steps,
        cost_from: if has_table { CostFrom::Table } else { CostFrom::None },
        detectors,
        faults,
        trials,
    })
}

/// A fault trial with its fault resolved on the graph and its cost from the table (`None`
/// without one).
struct Faulted<'a> {
    trial: &'a Trial,
    inj: Injection,
    loss: Option<f64>,
}

/// Whether a named suspect is `f` (it resolves to the same fault on the graph).
fn names(graph: &RobotGraph, named: &Option<FaultName>, f: Fault) -> bool {
    named.as_ref().and_then(|n| n.fault(graph).ok()) == Some(f)
}

/// The component a fault is of (an actuator's is the component it drives).
fn component_of(graph: &RobotGraph, f: Fault) -> Option<usize> {
    match f {
        Fault::Sensor(c) => Some(c),
        Fault::Actuator(a) => graph.actions.get(a).map(|x| x.component),
    }
}

/// Detector `d`'s figures over the sweep: detection of the costly faults, delays, isolation,
/// modes, false alarms as built and under each shift.
fn figures(
    d: usize,
    detector: Detector,
    faulted: &[Faulted<'_>],
    trials: &[Trial],
    graph: &RobotGraph,
    has_table: bool,
) -> DetectorFigures {
    let costly = |t: &Faulted<'_>| !has_table || t.loss.is_some_and(|l| l >= COSTLY);
    let detected = |t: &Faulted<'_>| t.trial.calls[d].alarm.is_some();
    let top1 = |t: &Faulted<'_>| names(graph, &t.trial.calls[d].suspect, t.inj.fault);
    let top2 = |t: &Faulted<'_>| top1(t) || names(graph, &t.trial.calls[d].runner_up, t.inj.fault);
    let comp = |t: &Faulted<'_>| {
        let got = t.trial.calls[d].suspect.as_ref().and_then(|s| s.fault(graph).ok()).and_then(|f| component_of(graph, f));
        got.is_some() && got == component_of(graph, t.inj.fault)
    };
    let c: Vec<&Faulted<'_>> = faulted.iter().filter(|t| costly(t)).collect();
    let det: Vec<&Faulted<'_>> = c.iter().copied().filter(|t| detected(t)).collect();
    let mut delays: Vec<f64> = det.iter().filter_map(|t| t.trial.calls[d].alarm.map(|a| (a - t.trial.onset) as f64)).collect();
    delays.sort_by(f64::total_cmp);
    let quantiles = (!delays.is_empty()).then(|| [0.1, 0.25, 0.5, 0.75, 0.9].map(|q| quantile(&delays, q)));
    let kind = |k: fn(&Fault) -> bool| {
        let of: Vec<_> = det.iter().filter(|t| k(&t.inj.fault)).collect();
        share(of.iter().filter(|t| top1(t)).count(), of.len())
    };
    let bands = Level::ALL
        .into_iter()
        .map(|band| {
            let of: Vec<_> = faulted.iter().filter(|t| t.loss.map(|l| loss_level(l as f32)) == Some(band)).collect();
            let n = of.iter().filter(|t| detected(t)).count();
            BandRate { band, trials: of.len(), detected: n, rate: share(n, of.len()).unwrap_or(0.0) }
        })
        .collect();
    let isolated: Vec<_> = det.iter().filter(|t| top1(t)).collect();
    let mode_share = |settled: bool| {
        (d == 0).then(|| {
            let right = isolated
                .iter()
                .filter(|t| {
                    let call = &t.trial.calls[d];
                    let told = if settled { &call.mode_settled } else { &call.mode };
                    told.map(|m| m.family) == Some(t.inj.mode.family(t.inj.fault))
                })
                .count();
            share(right, isolated.len())
        })
    };
    let (mode_correct, mode_correct_settled) = (mode_share(false), mode_share(true));
    // Nominal steps: nominal episodes as built and fault episodes before their onsets.
    let built: Vec<&Trial> = trials.iter().filter(|t| t.fault.is_none() && t.shift.is_none()).collect();
    let nominal_steps: usize =
        built.iter().map(|t| t.steps).sum::<usize>() + faulted.iter().map(|t| t.trial.onset.min(t.trial.steps)).sum::<usize>();
    let false_alarms: usize =
        built.iter().map(|t| t.calls[d].false_alarms).sum::<usize>() + faulted.iter().map(|t| t.trial.calls[d].false_alarms).sum::<usize>();
    let shifted = shift_rates(trials, d);
    let shifted_steps: usize = shifted.iter().map(|s| s.steps).sum();
    let shifted_alarms: usize = shifted.iter().map(|s| s.fault_alarms).sum();
    DetectorFigures {
        detector,
        detection_rate: share(det.len(), c.len()).unwrap_or(0.0),
        detection_by_band: bands,
        median_delay_steps: quantiles.map(|q| q[2]),
        delay_quantiles: quantiles,
        isolation_top1: share(isolated.len(), det.len()),
        isolation_top2: share(det.iter().filter(|t| top2(t)).count(), det.len()),
        isolation_top1_sensor: kind(|f| matches!(f, Fault::Sensor(_))),
        isolation_top1_actuator: kind(|f| matches!(f, Fault::Actuator(_))),
        component_top1: share(det.iter().filter(|t| comp(t)).count(), det.len()),
        mode_correct: mode_correct.flatten(),
        mode_correct_settled: mode_correct_settled.flatten(),
        false_alarms_per_10k_steps: 10_000.0 * false_alarms as f64 / nominal_steps.max(1) as f64,
        false_alarms,
        nominal_steps,
        false_alarms_per_1k_steps_shifted: 1000.0 * shifted_alarms as f64 / shifted_steps.max(1) as f64,
        shifted,
    }
}

/// Detector `d`'s false alarms on the shifted nominal episodes, one row per shift in sweep order.
fn shift_rates(trials: &[Trial], d: usize) -> Vec<ShiftRate> {
    let mut shifts: Vec<Shift> = trials.iter().filter_map(|t| t.shift.clone()).collect();
    shifts.dedup();
    shifts
        .iter()
        .map(|s| {
            let of: Vec<&Trial> = trials.iter().filter(|t| t.shift.as_ref() == Some(s)).collect();
            let steps: usize = of.iter().map(|t| t.steps).sum();
            let changed: usize = of.iter().map(|t| t.calls[d].changed_alarms).sum();
            let all: usize = of.iter().map(|t| t.calls[d].false_alarms).sum();
            let fault_alarms = all - changed;
            ShiftRate {
                shift: s.clone(),
                steps,
                fault_alarms,
                changed_alarms: changed,
                fault_alarms_per_1k_steps: 1000.0 * fault_alarms as f64 / steps.max(1) as f64,
            }
        })
        .collect()
}

/// One row per fault, in sweep order: its cost, trials, and per detector its detections,
/// top-1 isolations and median delay.
fn fault_rows(faulted: &[Faulted<'_>], graph: &RobotGraph) -> Vec<FaultRow> {
    let mut faults: Vec<FaultRow> = Vec::new();
    for t in faulted {
        let Some(f) = &t.trial.fault else { continue };
        if faults.last().map(|r| &r.fault) != Some(f) {
            faults.push(FaultRow {
                fault: f.clone(),
                loss: t.loss,
                band: t.loss.map(|l| loss_level(l as f32)),
                trials: 0,
                detected: vec![0; DETECTORS.len()],
                top1: vec![0; DETECTORS.len()],
                median_delay: vec![None; DETECTORS.len()],
            });
        }
        let Some(row) = faults.last_mut() else { continue };
        row.trials += 1;
        for d in 0..DETECTORS.len() {
            if t.trial.calls[d].alarm.is_some() {
                row.detected[d] += 1;
            }
            if names(graph, &t.trial.calls[d].suspect, t.inj.fault) && t.trial.calls[d].alarm.is_some() {
                row.top1[d] += 1;
            }
        }
    }
    for row in &mut faults {
        for d in 0..DETECTORS.len() {
            let mut v: Vec<f64> = faulted
                .iter()
                .filter(|t| t.trial.fault.as_ref() == Some(&row.fault))
                .filter_map(|t| t.trial.calls[d].alarm.map(|a| (a - t.trial.onset) as f64))
                .collect();
            row.median_delay[d] = median(&mut v);
        }
    }
    faults
}

/// Every hypothesis (sensors by component, then actuators): the confusion matrix's rows.
fn hypotheses(graph: &RobotGraph) -> Vec<Fault> {
    (0..graph.components.len()).map(Fault::Sensor).chain((0..graph.actions.len()).map(Fault::Actuator)).collect()
}

/// The runtime detector's confusion matrix over every fault episode: rows the true fault
/// (kind and component or actuator), columns the suspect at the alarm, and a last column
/// `missed`; the rows' names and the counts.
pub fn confusion(report: &DetectReport, graph: &RobotGraph) -> (Vec<String>, Vec<Vec<usize>>) {
    let all = hypotheses(graph);
    let mut m = vec![vec![0usize; all.len() + 1]; all.len()];
    for t in &report.trials {
        let Some(f) = t.fault.as_ref().and_then(|f| f.fault(graph).ok()) else { continue };
        let Some(r) = all.iter().position(|&h| h == f) else { continue };
        let col = match (&t.calls[0].alarm, &t.calls[0].suspect) {
            (Some(_), Some(s)) => s.fault(graph).ok().and_then(|s| all.iter().position(|&h| h == s)).unwrap_or(all.len()),
            _ => all.len(),
        };
        m[r][col] += 1;
    }
    (all.into_iter().map(|f| FaultName::target(f, graph).to_string()).collect(), m)
}

/// Writes the confusion matrix as CSV (`true,SUSPECT…,missed`).
pub fn confusion_csv(names: &[String], m: &[Vec<usize>]) -> String {
    let mut s = String::from("true");
    for n in names {
        s += &format!(",{n}");
    }
    s += ",missed\n";
    for (n, row) in names.iter().zip(m) {
        s += n;
        for v in row {
            s += &format!(",{v}");
        }
        s += "\n";
    }
    s
}

/// Draws the confusion matrix, each row as shares of its episodes.
pub fn confusion_png(path: &Path, title: &str, names: &[String], m: &[Vec<usize>]) -> Result<()> {
    let rows: Vec<&str> = names.iter().map(String::as_str).collect();
    let mut cols = rows.clone();
    cols.push("missed");
    let values: Vec<Vec<f64>> = m
        .iter()
        .map(|r| {
            let n: usize = r.iter().sum();
            r.iter().map(|&v| if n > 0 { v as f64 / n as f64 } else { 0.0 }).collect()
        })
        .collect();
    gnrel_plot::matrix(
        path,
        title,
        ("suspect at the alarm →", "true fault ↓"),
        &rows,
        &cols,
        &values,
        "each row: shares of that fault's episodes",
    )
    .map_err(|e| Error::plot(path, e))
}

/// The report's figures as text (what `gnrel detect` prints).
pub fn text(r: &DetectReport) -> String {
    let pct = |v: Option<f64>| v.map_or("—".into(), |x| format!("{:.1} %", 100.0 * x));
    let mut s = format!(
        "{} on {}: {} fault episodes, {} nominal; profile {} ({} episodes from seed {})\n",
        r.policy,
        r.env,
        r.trials.iter().filter(|t| t.fault.is_some()).count(),
        r.trials.iter().filter(|t| t.fault.is_none()).count(),
        r.profile.source,
        r.profile.episodes,
        r.profile.seed
    );
    s += &format!(
        "{:<14} {:>10} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7} {:>8} {:>10} {:>10}\n",
        "detector", "detected", "delay", "top-1", "top-2", "sensor", "actuator", "mode", "mode+10", "FA/10k", "FA/1k sh."
    );
    for d in &r.detectors {
        s += &format!(
            "{:<14} {:>10} {:>8} {:>8} {:>8} {:>8} {:>8} {:>7} {:>8} {:>10.2} {:>10.2}\n",
            d.detector,
            pct(Some(d.detection_rate)),
            d.median_delay_steps.map_or("—".into(), |x| format!("{x:.1}")),
            pct(d.isolation_top1),
            pct(d.isolation_top2),
            pct(d.isolation_top1_sensor),
            pct(d.isolation_top1_actuator),
            d.mode_correct.map_or("—".into(), |x| format!("{:.0} %", 100.0 * x)),
            d.mode_correct_settled.map_or("—".into(), |x| format!("{:.0} %", 100.0 * x)),
            d.false_alarms_per_10k_steps,
            d.false_alarms_per_1k_steps_shifted,
        );
    }
    s += &format!(
        "(faults costing ≥ {:.0} % on the table's scale; delay: median steps from the onset; FA: false alarms per 10,000 nominal steps, and per 1,000 under the shifts)\n",
        100.0 * COSTLY
    );
    s
}
