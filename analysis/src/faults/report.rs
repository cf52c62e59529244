//! From measured faults to the report: drops, the runtime's predicted severity, rank
//! correlations of every predictor with the measured drop, level agreement — the typed
//! `faults.json` ([`FaultsReport`], schema in docs/faults.md), its CSV and its scatter.
use super::nominal::Nominal;
use super::sweep::Measured;
use crate::levels::{Agreement, Bands, Point, band, fit_thresholds};
use crate::stats::{Correlation, mean_ci95};
use crate::{Error, Ordered, Result, seeds};
use gnrel_models::RobotGraph;
use gnrel_models::fault::{self, Fault, Injection};
use gnrel_runtime::host::HostPolicy;
use gnrel_runtime::{Level, Severity};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `faults.json`'s schema name.
pub const SCHEMA: &str = "gnrel-faults";
/// Version of `faults.json`'s schema (docs/faults.md).
pub const SCHEMA_VERSION: u32 = 2;
/// The largest `faults.json` read.
pub const MAX_BYTES: u64 = 64 << 20;
/// The per-fault predictor of `gnrel faults --critic` (the critics' value loss in the fault's
/// own mode).
pub const CRITIC_IN_MODE: &str = "critic_value_loss_in_mode";
/// The per-component score of the critics (their blocked / occluded fault's value loss).
pub const CRITIC_COMPONENT: &str = "critic_value_loss";

/// Sensor or actuator fault.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// A component's sensors.
    Sensor,
    /// An actuator.
    Actuator,
}

impl Kind {
    /// The kind of `fault`.
    pub fn of(fault: Fault) -> Self {
        match fault {
            Fault::Sensor(_) => Kind::Sensor,
            Fault::Actuator(_) => Kind::Actuator,
        }
    }
    /// `sensor` or `actuator`.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Sensor => "sensor",
            Kind::Actuator => "actuator",
        }
    }
    /// Both, in report order.
    pub const ALL: [Kind; 2] = [Kind::Sensor, Kind::Actuator];
}

/// One fault's row before it is written: the fault, what was measured and what was predicted.
pub struct Row {
    /// The fault and its mode (the runtime's `Fault` and `Mode`).
    pub injection: Injection,
    /// `sensor:NAME[:MODE]`.
    pub name: String,
    /// The component or actuator.
    pub target: String,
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
    pub severity: Severity,
    /// The mode's weight (`gnrel_runtime::Mode::weight`): the severity is the share × this.
    pub weight: f64,
    /// With `--critic`: the critics' value loss of this fault in its own mode.
    pub critic_in_mode: Option<f64>,
}

impl Row {
    /// Sensor or actuator.
    pub fn kind(&self) -> Kind {
        Kind::of(self.injection.fault)
    }
    /// Index of the component (sensor) or action (actuator).
    pub fn index(&self) -> usize {
        match self.injection.fault {
            Fault::Sensor(i) | Fault::Actuator(i) => i,
        }
    }
    /// The mode's name (`occluded`, `weak=0.5`, …).
    pub fn mode(&self) -> String {
        self.injection.mode_name()
    }
}

/// Builds the rows of the measured faults.
pub fn rows(policy: &HostPolicy<'_>, graph: &RobotGraph, nominal: &Nominal, measured: &[Measured]) -> Result<Vec<Row>> {
    let (nominal_mean, _) = mean_ci95(&nominal.returns);
    measured
        .iter()
        .map(|m| {
            let (mean, ci95) = mean_ci95(&m.returns);
            let target = match m.injection.fault {
                Fault::Sensor(c) => graph.components[c].name.clone(),
                Fault::Actuator(a) => graph.actions[a].actuator.clone(),
            };
            let drop = nominal_mean - mean;
            Ok(Row {
                injection: m.injection,
                name: fault::describe(m.injection, graph),
                target,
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

/// `faults.json`: the head of the sweep, then its measurements and correlations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultsReport {
    /// The swept blob, as given.
    pub policy: String,
    /// The environment's gymnasium id.
    pub env: String,
    /// `runtime`: what computed the actions.
    pub engine: String,
    /// Episodes per condition.
    pub episodes: usize,
    /// Seed of the first episode (episode k: seed + k).
    pub seed: u64,
    /// The blob's ε.
    pub epsilon: f64,
    /// What the predicted severity is.
    pub severity: String,
    /// With `--critic`: the checkpoint and its actor's gap to the swept blob.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic: Option<CriticRecord>,
    /// [`SCHEMA`].
    pub schema: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The fault-free episodes.
    pub nominal: NominalRecord,
    /// What the levels mean.
    pub bands: Bands,
    /// The severity's correlation with the drop per kind and pooled.
    pub correlation: KindCorrelations,
    /// The severity's correlation within each `kind:mode`.
    pub correlation_by_mode: Ordered<Correlation>,
    /// Every predictor's mode-blind scores' correlation per kind.
    pub predictors: Ordered<PerKind>,
    /// The same of the scores times each fault's mode weight.
    pub predictors_mode_weighted: Ordered<PerKind>,
    /// Faults whose predicted level is their measured band.
    pub level_agreement: Agreement,
    /// Thresholds fitted to this sweep (in sample).
    pub calibration: FittedThresholds,
    /// Every fault.
    pub faults: Vec<FaultRecord>,
}

/// `critic`: the checkpoint whose critics scored the faults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CriticRecord {
    /// `--critic`, as given.
    pub checkpoint: String,
    /// Largest difference between the checkpoint actor's action and the swept blob's.
    pub actor_gap: f64,
}

/// `nominal`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NominalRecord {
    /// Mean return.
    pub return_mean: f64,
    /// Its 95 % confidence interval.
    pub return_ci95: [f64; 2],
    /// Every episode's return.
    pub returns: Vec<f64>,
    /// Goal-conditioned tasks: share of episodes at the goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_rate: Option<f64>,
}

/// `correlation`: the severity's ρ per kind and over both.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KindCorrelations {
    /// Sensor faults.
    pub sensor: Correlation,
    /// Actuator faults.
    pub actuator: Correlation,
    /// Every fault.
    pub pooled: Correlation,
}

/// A predictor's correlations per kind (a kind it does not score is absent).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PerKind {
    /// Sensor faults.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<Correlation>,
    /// Actuator faults.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuator: Option<Correlation>,
}

/// `calibration`: the thresholds under which most of this sweep's faults print their band.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FittedThresholds {
    /// How they were fitted.
    pub method: String,
    /// `[minor, major, critical]`.
    pub thresholds: [f64; 3],
    /// Faults in their band under them.
    pub matching: usize,
    /// Faults.
    pub of: usize,
    /// `matching / of`.
    pub share: f64,
}

/// One fault in `faults`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    /// `sensor:NAME[:MODE]` / `actuator:NAME[:MODE]`.
    pub fault: String,
    /// Sensor or actuator.
    pub kind: Kind,
    /// The component or actuator.
    pub target: String,
    /// The mode's name.
    pub mode: String,
    /// The mode's weight in the severity.
    pub mode_weight: f64,
    /// Mean return under the fault.
    pub return_mean: f64,
    /// Its 95 % confidence interval.
    pub return_ci95: [f64; 2],
    /// Every episode's return.
    pub returns: Vec<f64>,
    /// Nominal mean − faulted mean.
    pub drop: f64,
    /// `drop / |nominal mean|`.
    pub drop_share: f64,
    /// The band the measured loss fell in.
    pub measured_band: Level,
    /// What the runtime printed for this fault.
    pub predicted: Predicted,
    /// Every predictor's score of the fault's component (or of the fault itself).
    pub predictors: Ordered<f64>,
    /// Goal-conditioned tasks: share of faulted episodes at the goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_rate: Option<f64>,
}

/// `predicted`: the runtime's severity of a fault.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Predicted {
    /// Score.
    pub score: f64,
    /// 1 = most severe of its kind.
    pub rank: usize,
    /// Of how many of its kind.
    pub of: usize,
    /// Level from the blob's thresholds.
    pub level: Level,
}

/// What the head of a report says, before the measurements.
pub struct Head {
    /// The blob, as given.
    pub policy: String,
    /// Gymnasium id.
    pub env: String,
    /// Episodes per condition.
    pub episodes: usize,
    /// First seed.
    pub seed: u64,
    /// The blob's ε.
    pub epsilon: f32,
    /// With `--critic`.
    pub critic: Option<CriticRecord>,
}

/// What `severity` says of the predicted score.
const SEVERITY: &str =
    "the runtime's Policy::severity_in: the relevance share accumulated over the nominal episodes times the fault mode's weight";
/// How `calibration` is fitted.
const FIT_METHOD: &str = "thresholds [minor, major, critical] between sorted severity scores maximising the faults whose level is their measured band (in-sample)";

/// `(predictor, drop)` pairs of `rows` with a score.
fn pairs<'r>(rows: impl Iterator<Item = &'r Row>, f: impl Fn(&Row) -> Option<f64>) -> (Vec<f64>, Vec<f64>) {
    rows.filter_map(|r| f(r).map(|x| (x, r.drop))).unzip()
}

impl FaultsReport {
    /// The report of a sweep.
    pub fn build(head: Head, rows: &[Row], nominal: &Nominal) -> Self {
        let of_kind = |k: Kind| rows.iter().filter(move |r| r.kind() == k);
        let severity = |r: &Row| Some(f64::from(r.severity.score));
        let by_kind = |k: Kind, seed| {
            let (x, y) = pairs(of_kind(k), severity);
            Correlation::of(&x, &y, seed)
        };
        let (x, y) = pairs(rows.iter(), severity);
        let correlation = KindCorrelations {
            sensor: by_kind(Kind::Sensor, seeds::SEVERITY_SENSOR),
            actuator: by_kind(Kind::Actuator, seeds::SEVERITY_ACTUATOR),
            pooled: Correlation::of(&x, &y, seeds::SEVERITY_POOLED),
        };
        // By name: `actuator:…` before `sensor:…`, modes alphabetically.
        let mut modes: Vec<(&str, String)> = rows.iter().map(|r| (r.kind().name(), r.mode())).collect();
        modes.sort_unstable();
        modes.dedup();
        let mut correlation_by_mode = Ordered::default();
        for (kind, mode) in modes {
            let (x, y) = pairs(rows.iter().filter(|r| r.kind().name() == kind && r.mode() == mode), severity);
            correlation_by_mode.push(format!("{kind}:{mode}"), Correlation::of(&x, &y, seeds::SEVERITY_BY_MODE));
        }
        // Every predictor's correlation per kind: of its mode-blind component scores, and (the
        // severity's footing, so that no read-out is favoured by knowing the mode) of those
        // scores times the fault's mode weight.
        let predictor_correlations = |weighted: bool, seed: u64| {
            let mut out = Ordered::default();
            for (name, scores) in &nominal.predictors {
                let per = |k: Kind| {
                    let v = scores.of_kind(k == Kind::Sensor);
                    (!v.is_empty()).then(|| {
                        let (x, y) = pairs(of_kind(k), |r| v.get(r.index()).map(|s| if weighted { s * r.weight } else { *s }));
                        Correlation::of(&x, &y, seed)
                    })
                };
                out.push(*name, PerKind { sensor: per(Kind::Sensor), actuator: per(Kind::Actuator) });
            }
            out
        };
        let (mut predictors, mut weighted) =
            (predictor_correlations(false, seeds::PREDICTORS), predictor_correlations(true, seeds::PREDICTORS_MODE_WEIGHTED));
        // A per-fault score (it knows the mode already): the same record in both maps.
        if rows.iter().any(|r| r.critic_in_mode.is_some()) {
            let per = |k: Kind| {
                let (x, y) = pairs(of_kind(k), |r| r.critic_in_mode);
                Some(Correlation::of(&x, &y, seeds::CRITIC_IN_MODE))
            };
            let record = PerKind { sensor: per(Kind::Sensor), actuator: per(Kind::Actuator) };
            predictors.push(CRITIC_IN_MODE, record.clone());
            weighted.push(CRITIC_IN_MODE, record);
        }
        let agree = rows.iter().filter(|r| r.severity.level == band(r.share)).count();
        let points: Vec<Point> = rows.iter().map(|r| (r.severity.score, band(r.share))).collect();
        let (fitted, fitted_agree) = fit_thresholds(&points);
        let fitted_share = Agreement::new(fitted_agree, rows.len());
        let (nm, nci) = mean_ci95(&nominal.returns);
        FaultsReport {
            policy: head.policy,
            env: head.env,
            engine: "runtime".into(),
            episodes: head.episodes,
            seed: head.seed,
            epsilon: f64::from(head.epsilon),
            severity: SEVERITY.into(),
            critic: head.critic,
            schema: SCHEMA.into(),
            schema_version: SCHEMA_VERSION,
            nominal: NominalRecord {
                return_mean: nm,
                return_ci95: [nm - nci, nm + nci],
                returns: nominal.returns.clone(),
                success_rate: nominal.success_rate,
            },
            bands: Bands::default(),
            correlation,
            correlation_by_mode,
            predictors,
            predictors_mode_weighted: weighted,
            level_agreement: Agreement::new(agree, rows.len()),
            calibration: FittedThresholds {
                method: FIT_METHOD.into(),
                thresholds: fitted.map(f64::from),
                matching: fitted_share.matching,
                of: fitted_share.of,
                share: fitted_share.share,
            },
            faults: rows.iter().map(|r| FaultRecord::of(r, nominal)).collect(),
        }
    }

    /// Reads a `faults.json` (a regular file of at most [`MAX_BYTES`]) of schema version 2.
    pub fn read(path: &Path) -> Result<Self> {
        Self::read_with_bytes(path).map(|(r, _)| r)
    }

    /// [`FaultsReport::read`], with the bytes it was read from (what a caller digests).
    pub fn read_with_bytes(path: &Path) -> Result<(Self, Vec<u8>)> {
        let bytes = gnrel_files::read_bounded(path, MAX_BYTES, "faults report").map_err(|e| Error::BadInput(e.to_string()))?;
        #[derive(Deserialize)]
        struct Version {
            schema: Option<String>,
            schema_version: Option<u64>,
        }
        let v: Version = serde_json::from_slice(&bytes).map_err(|e| Error::bad_product(path, format!("not a gnrel faults report: {e}")))?;
        if v.schema.as_deref() != Some(SCHEMA) {
            return Err(Error::bad_product(path, format!("not a gnrel faults report (schema {:?})", v.schema)));
        }
        match v.schema_version {
            Some(2) => {}
            Some(1) | None => {
                return Err(Error::bad_product(
                    path,
                    "a faults report of schema version 1 scores every mode of a component alike; re-run `gnrel faults` (version 2 scores a fault in its mode)",
                ));
            }
            Some(n) => return Err(Error::bad_product(path, format!("schema version {n}; this gnrel reads version {SCHEMA_VERSION}"))),
        }
        let report = serde_json::from_slice(&bytes).map_err(|e| Error::bad_product(path, e.to_string()))?;
        Ok((report, bytes))
    }

    /// The report as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// The `(score, measured band)` points of every fault (what calibration fits).
    pub fn points(&self) -> Vec<Point> {
        self.faults.iter().map(|f| (f.predicted.score as f32, band(f.drop_share))).collect()
    }
}

impl FaultRecord {
    fn of(r: &Row, nominal: &Nominal) -> Self {
        let mut predictors = Ordered::default();
        for (name, scores) in &nominal.predictors {
            if let Some(x) = scores.of_kind(r.kind() == Kind::Sensor).get(r.index()) {
                predictors.push(*name, *x);
            }
        }
        if let Some(x) = r.critic_in_mode {
            predictors.push(CRITIC_IN_MODE, x);
        }
        FaultRecord {
            fault: r.name.clone(),
            kind: r.kind(),
            target: r.target.clone(),
            mode: r.mode(),
            mode_weight: r.weight,
            return_mean: r.mean,
            return_ci95: [r.mean - r.ci95, r.mean + r.ci95],
            returns: r.returns.clone(),
            drop: r.drop,
            drop_share: r.share,
            measured_band: band(r.share),
            predicted: Predicted { score: f64::from(r.severity.score), rank: r.severity.rank, of: r.severity.of, level: r.severity.level },
            predictors,
            success_rate: r.success_rate,
        }
    }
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
            r.kind().name(),
            r.target,
            r.mode(),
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

/// Draws the sweep's scatter (predicted severity against measured loss) into `path`.
pub fn scatter(path: &Path, env: &str, episodes: usize, rows: &[Row]) -> Result<()> {
    let points: Vec<(f64, f64, String, bool)> = rows
        .iter()
        .map(|r| (f64::from(r.severity.score), r.share, format!("{} {}", r.target, r.mode()), r.kind() == Kind::Sensor))
        .collect();
    let title = format!("{env}: predicted severity vs measured return loss ({episodes} episodes per fault)");
    gnrel_plot::scatter(
        path,
        &title,
        "runtime severity score (filled: sensor faults; rings: actuator faults)",
        "return loss (share of nominal)",
        &points,
    )
    .map_err(|e| Error::plot(path, e))
}
