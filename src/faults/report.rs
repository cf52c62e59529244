//! From measured faults to the report: drops, the runtime's predicted severity, rank
//! correlations of every predictor with the measured drop, level agreement; written as
//! `faults.json` (schema: docs/faults.md), `faults.csv` and `faults.png`.
use super::nominal::Nominal;
use super::sweep::Measured;
use crate::stats::{kendall, mean_ci95, permutation_p, random_rho95, spearman};
use anyhow::Result;
use gnrel_models::RobotGraph;
use gnrel_models::controllers::HostPolicy;
use gnrel_models::fault::{self, Fault};
use gnrel_runtime::Level;
use serde_json::{Value, json};

/// Version of `faults.json`'s schema (docs/faults.md).
pub const SCHEMA_VERSION: u32 = 2;

/// Measured bands of return loss that the levels mean (share of the nominal return).
pub const BANDS: [(Level, f64); 3] = [(Level::Minor, 0.10), (Level::Major, 0.30), (Level::Critical, 0.60)];

/// The measured band of a loss share: negligible below 10 %, minor to 30 %, major to 60 %,
/// critical above.
pub fn band(share: f64) -> Level {
    BANDS.iter().rev().find(|(_, lo)| share >= *lo).map_or(Level::Negligible, |(l, _)| *l)
}

const PERMUTATIONS: usize = 10_000;

/// One fault's row.
pub struct Row {
    /// `sensor:NAME[:MODE]`.
    pub name: String,
    /// `sensor` or `actuator`.
    pub kind: &'static str,
    /// The component or actuator.
    pub target: String,
    /// The mode's name.
    pub mode: String,
    /// Index of the component (sensor) or action (actuator).
    pub index: usize,
    /// Mean return and its 95 % CI half-width.
    pub mean: f64,
    /// See `mean`.
    pub ci95: f64,
    /// Episode returns.
    pub returns: Vec<f64>,
    /// Nominal mean − faulted mean.
    pub drop: f64,
    /// `drop / |nominal mean|`.
    pub share: f64,
    /// Share of the faulted episodes that end at the goal (goal-conditioned tasks).
    pub success_rate: Option<f64>,
    /// The runtime's severity of the fault in its mode.
    pub severity: gnrel_runtime::Severity,
    /// The mode's weight (`gnrel_runtime::Mode::weight`): the severity is the share × this.
    pub weight: f64,
    /// With `--critic`: the critics' value loss of this fault in its own mode.
    pub critic_in_mode: Option<f64>,
}

/// The per-fault predictor of `gnrel faults --critic` (`critic::in_mode`).
const CRITIC_IN_MODE: &str = "critic_value_loss_in_mode";

/// Builds the rows.
pub fn rows(policy: &HostPolicy<'_>, graph: &RobotGraph, nominal: &Nominal, measured: &[Measured]) -> Result<Vec<Row>> {
    let (nominal_mean, _) = mean_ci95(&nominal.returns);
    measured
        .iter()
        .map(|m| {
            let (mean, ci95) = mean_ci95(&m.returns);
            let (kind, target, index) = match m.injection.fault {
                Fault::Sensor(c) => ("sensor", graph.components[c].name.clone(), c),
                Fault::Actuator(a) => ("actuator", graph.actions[a].actuator.clone(), a),
            };
            let drop = nominal_mean - mean;
            Ok(Row {
                name: fault::describe(m.injection, graph),
                kind,
                target,
                mode: m.injection.mode_name(),
                index,
                mean,
                ci95,
                returns: m.returns.clone(),
                drop,
                share: drop / nominal_mean.abs().max(1e-9),
                success_rate: m.success_rate,
                severity: policy.severity_in(&nominal.acc, m.injection.fault, m.injection.mode)?,
                weight: f64::from(m.injection.mode.weight(m.injection.fault)?),
                critic_in_mode: None,
            })
        })
        .collect()
}

/// ρ, τ and the permutation p-value of `x` against `y`.
fn correlation(x: &[f64], y: &[f64], seed: u64) -> Value {
    if x.len() < 3 {
        return json!({"n": x.len(), "spearman": null, "kendall": null, "p_value": null});
    }
    json!({
        "n": x.len(),
        "spearman": spearman(x, y),
        "kendall": kendall(x, y),
        "p_value": permutation_p(x, y, PERMUTATIONS, seed),
        "random_rho95": random_rho95(y, 2_000, seed ^ 1),
    })
}

/// The report as JSON (see docs/faults.md for every field).
pub fn json(rows: &[Row], nominal: &Nominal, head: Value, mode_filter: Option<&str>) -> Value {
    let (nm, nci) = mean_ci95(&nominal.returns);
    let kinds = ["sensor", "actuator"];
    let pick = |kind: Option<&str>| -> Vec<&Row> {
        rows.iter().filter(|r| kind.is_none_or(|k| r.kind == k) && mode_filter.is_none_or(|m| r.mode == m)).collect()
    };
    let xy = |rs: &[&Row], f: &dyn Fn(&Row) -> Option<f64>| -> (Vec<f64>, Vec<f64>) {
        rs.iter().filter_map(|r| f(r).map(|x| (x, r.drop))).unzip()
    };
    let runtime = |r: &Row| Some(f64::from(r.severity.score));
    let mut corr = serde_json::Map::new();
    for (k, kind) in kinds.iter().enumerate() {
        let (x, y) = xy(&pick(Some(kind)), &runtime);
        corr.insert((*kind).into(), correlation(&x, &y, 17 + k as u64));
    }
    let (x, y) = xy(&pick(None), &runtime);
    corr.insert("pooled".into(), correlation(&x, &y, 19));
    let mut by_mode = serde_json::Map::new();
    let mut modes: Vec<(&str, &str)> = rows.iter().map(|r| (r.kind, r.mode.as_str())).collect();
    modes.sort_unstable();
    modes.dedup();
    for (kind, mode) in modes {
        let rs: Vec<&Row> = rows.iter().filter(|r| r.kind == kind && r.mode == mode).collect();
        let (x, y) = xy(&rs, &runtime);
        by_mode.insert(format!("{kind}:{mode}"), correlation(&x, &y, 23));
    }
    // Every predictor's correlation per kind: of its mode-blind component scores, and (the
    // severity's footing, so that no read-out is favoured by knowing the mode) of those scores
    // times the fault's mode weight.
    let predictor_correlations = |weighted: bool, seed: u64| -> serde_json::Map<String, Value> {
        let mut out = serde_json::Map::new();
        for (name, scores) in &nominal.predictors {
            let mut per_kind = serde_json::Map::new();
            for kind in kinds {
                let v = if kind == "sensor" { &scores.sensor } else { &scores.actuator };
                if v.is_empty() {
                    continue;
                }
                let (x, y) = xy(&pick(Some(kind)), &|r: &Row| v.get(r.index).map(|s| if weighted { s * r.weight } else { *s }));
                per_kind.insert(kind.into(), correlation(&x, &y, seed));
            }
            out.insert((*name).into(), Value::Object(per_kind));
        }
        out
    };
    let (mut predictors, mut weighted) = (predictor_correlations(false, 29), predictor_correlations(true, 31));
    // A per-fault score (it knows the mode already): the same record in both maps.
    if rows.iter().any(|r| r.critic_in_mode.is_some()) {
        let mut per_kind = serde_json::Map::new();
        for kind in kinds {
            let (x, y) = xy(&pick(Some(kind)), &|r: &Row| r.critic_in_mode);
            per_kind.insert(kind.into(), correlation(&x, &y, 37));
        }
        predictors.insert(CRITIC_IN_MODE.into(), Value::Object(per_kind.clone()));
        weighted.insert(CRITIC_IN_MODE.into(), Value::Object(per_kind));
    }
    let agree = rows.iter().filter(|r| r.severity.level == band(r.share)).count();
    let (fitted, fitted_agree) = calibrate(rows);
    let faults: Vec<Value> = rows
        .iter()
        .map(|r| {
            let preds: serde_json::Map<String, Value> = nominal
                .predictors
                .iter()
                .filter_map(|(n, s)| {
                    let v = if r.kind == "sensor" { &s.sensor } else { &s.actuator };
                    v.get(r.index).map(|x| ((*n).to_owned(), json!(x)))
                })
                .chain(r.critic_in_mode.map(|x| (CRITIC_IN_MODE.to_owned(), json!(x))))
                .collect();
            let mut row = json!({
                "fault": r.name,
                "kind": r.kind,
                "target": r.target,
                "mode": r.mode,
                "mode_weight": r.weight,
                "return_mean": r.mean,
                "return_ci95": [r.mean - r.ci95, r.mean + r.ci95],
                "returns": r.returns,
                "drop": r.drop,
                "drop_share": r.share,
                "measured_band": band(r.share).name(),
                "predicted": {"score": r.severity.score, "rank": r.severity.rank, "of": r.severity.of, "level": r.severity.level.name()},
                "predictors": preds,
            });
            if let (Some(rate), Some(m)) = (r.success_rate, row.as_object_mut()) {
                m.insert("success_rate".into(), json!(rate));
            }
            row
        })
        .collect();
    let mut out = head;
    if let Some(m) = out.as_object_mut() {
        m.insert("schema".into(), json!("gnrel-faults"));
        m.insert("schema_version".into(), json!(SCHEMA_VERSION));
        let mut nominal_json = json!({"return_mean": nm, "return_ci95": [nm - nci, nm + nci], "returns": nominal.returns});
        if let (Some(rate), Some(n)) = (nominal.success_rate, nominal_json.as_object_mut()) {
            n.insert("success_rate".into(), json!(rate));
        }
        m.insert("nominal".into(), nominal_json);
        m.insert(
            "bands".into(),
            json!({"negligible": "< 10 %", "minor": "10–30 %", "major": "30–60 %", "critical": "> 60 % of the nominal return"}),
        );
        m.insert("correlation".into(), Value::Object(corr));
        m.insert("correlation_by_mode".into(), Value::Object(by_mode));
        m.insert("predictors".into(), Value::Object(predictors));
        m.insert("predictors_mode_weighted".into(), Value::Object(weighted));
        m.insert("level_agreement".into(), json!({"matching": agree, "of": rows.len(), "share": agree as f64 / rows.len().max(1) as f64}));
        m.insert(
            "calibration".into(),
            json!({
                "method": "thresholds [minor, major, critical] between sorted severity scores maximising the faults whose level is their measured band (in-sample)",
                "thresholds": fitted,
                "matching": fitted_agree,
                "of": rows.len(),
                "share": fitted_agree as f64 / rows.len().max(1) as f64,
            }),
        );
        m.insert("faults".into(), Value::Array(faults));
    }
    out
}

/// Thresholds fitted to a sweep: the `[minor, major, critical]` (cuts between the sorted
/// scores, or past them) under which the most faults' levels fall in their measured band, and
/// how many do. In-sample, so an optimistic figure for the policy it was fitted on.
pub fn calibrate(rows: &[Row]) -> ([f32; 3], usize) {
    let points: Vec<(f32, Level)> = rows.iter().map(|r| (r.severity.score, band(r.share))).collect();
    fit_thresholds(&points)
}

/// How many `(score, measured band)` points print their band under thresholds `t`
/// (`Level::of`, the runtime's rule).
pub fn agreement(points: &[(f32, Level)], t: [f32; 3]) -> usize {
    points.iter().filter(|(score, b)| Level::of(*score, t) == *b).count()
}

/// The thresholds `[minor, major, critical]` under which the most `(score, measured band)`
/// points print their band (`Level::of`, the runtime's rule), and how many do: every cut
/// between sorted scores (and 0, and past every score and 1.0: a level no score reaches) is
/// tried; among equal counts the first found (lowest cuts) wins. (A fault in a mode scores its
/// share times the mode's weight, so scores may pass 1.)
pub fn fit_thresholds(points: &[(f32, Level)]) -> ([f32; 3], usize) {
    let mut cuts: Vec<f32> = points.iter().map(|p| p.0).collect();
    cuts.sort_by(f32::total_cmp);
    // f32, as a blob stores them.
    let mut candidates: Vec<f32> = vec![0.0];
    candidates.extend(cuts.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    candidates.push(cuts.last().map_or(1.0, |&top| top.max(1.0)) + 1e-6);
    let mut best = ([0.25, 0.5, 0.75], 0);
    for (i, &t1) in candidates.iter().enumerate() {
        for (j, &t2) in candidates.iter().enumerate().skip(i) {
            for &t3 in &candidates[j..] {
                let n = agreement(points, [t1, t2, t3]);
                if n > best.1 {
                    best = ([t1, t2, t3], n);
                }
            }
        }
    }
    best
}

/// One CSV line per fault.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "fault,kind,target,mode,return_mean,return_ci95_lo,return_ci95_hi,drop,drop_share,measured_band,score,rank,of,level\n",
    );
    for r in rows {
        s += &format!(
            "{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.5},{},{:.5},{},{},{}\n",
            r.name,
            r.kind,
            r.target,
            r.mode,
            r.mean,
            r.mean - r.ci95,
            r.mean + r.ci95,
            r.drop,
            r.share,
            band(r.share).name(),
            r.severity.score,
            r.severity.rank,
            r.severity.of,
            r.severity.level.name()
        );
    }
    s
}
