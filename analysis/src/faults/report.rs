//! From measured faults to the report: drops, the runtime's predicted severity, rank
//! correlations of every predictor with the measured drop, level agreement — the typed
//! `faults.json` ([`FaultsReport`], schema in docs/faults.md), its CSV and its scatter.
use super::nominal::{Nominal, Profile};
use super::sweep::Measured;
use crate::levels::{Agreement, Bands, Point, band, fit_thresholds};
use crate::stats::{Correlation, mean_ci95};
use crate::{Error, Ordered, Result, seeds};
use gnrel_models::RobotGraph;
use gnrel_models::fault::{Fault, Injection};
use gnrel_models::written::{FaultName, ModeName};
use gnrel_reference::Engine;
use gnrel_runtime::host::HostPolicy;
use gnrel_runtime::{Assessment, Level, Severity, Source};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// `faults.json`'s schema name.
pub const SCHEMA: &str = "gnrel-faults";
/// Version of `faults.json`'s schema (docs/faults.md): 3 adds the loss scale, the strengths,
/// the assessment and the drift; version 2 reports are still read.
pub const SCHEMA_VERSION: u32 = 3;
/// The largest `faults.json` read.
pub const MAX_BYTES: u64 = 64 << 20;
/// The per-fault predictor of `gnrel faults --critic` (the critics' value loss in the fault's
/// own mode).
pub const CRITIC_IN_MODE: &str = "critic_value_loss_in_mode";
/// The per-component score of the critics (their blocked / occluded fault's value loss).
pub const CRITIC_COMPONENT: &str = "critic_value_loss";

/// Sensor or actuator fault (the runtime's vocabulary).
pub use gnrel_runtime::Kind;

/// One fault's row before it is written: the fault, what was measured and what was predicted.
pub struct Row {
    /// The fault and its mode (the runtime's `Fault` and `Mode`).
    pub injection: Injection,
    /// `sensor:NAME[:MODE][@STEP]`.
    pub name: FaultName,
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
    /// Faulted episodes that ended in a fall.
    pub falls: usize,
    /// The runtime's severity of the fault in its mode.
    pub severity: Severity,
    /// The mode's weight (`gnrel_runtime::Mode::weight`): the severity is the share × this.
    pub weight: f64,
    /// With `--critic`: the critics' value loss of this fault in its own mode.
    pub critic_in_mode: Option<f64>,
    /// Loss on the report's scale ([`Scale`]: 0 nominal, 1 the random policy).
    pub loss: f64,
    /// Its 95 % CI half-width.
    pub loss_ci95: f64,
    /// Goal tasks: nominal success rate − faulted.
    pub success_lost: Option<f64>,
    /// What the runtime prints for the fault: `Policy::assess` with the nominal accumulator.
    pub assessment: Assessment,
    /// The assessment's rank by expected loss among the faults of its kind (1 = worst).
    pub assessment_rank: usize,
    /// Of how many of its kind.
    pub assessment_of: usize,
}

/// The loss scale: 0 is the nominal mean return, 1 a uniformly random policy's on the same
/// seeds; a fault's loss is `(nominal − faulted) / (nominal − random)`. Its 95 % interval
/// combines the two means' (Welch-style, `√(h_f² + h_n²)`; the random mean is taken as exact).
#[derive(Clone, Copy, Debug)]
pub struct Scale {
    /// Nominal mean return.
    pub nominal: f64,
    /// Its 95 % CI half-width.
    pub nominal_ci95: f64,
    /// Random-policy mean return.
    pub random: f64,
}

impl Scale {
    /// `nominal − random`, kept ≥ 1e-9·(1 + |nominal|) so that a policy no better than random
    /// (a test's random weights) still has a finite scale.
    fn span(&self) -> f64 {
        (self.nominal - self.random).max(1e-9 * (1.0 + self.nominal.abs()))
    }
    /// The loss of a mean return.
    pub fn loss(&self, mean: f64) -> f64 {
        (self.nominal - mean) / self.span()
    }
    /// The loss CI half-width of a mean with CI half-width `ci95`.
    pub fn loss_ci95(&self, ci95: f64) -> f64 {
        ci95.hypot(self.nominal_ci95) / self.span()
    }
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
    pub fn mode(&self) -> ModeName {
        ModeName::of(self.injection.fault, self.injection.mode)
    }
}

/// Builds the rows of the measured faults on the loss `scale`.
pub fn rows(policy: &HostPolicy<'_>, graph: &RobotGraph, nominal: &Nominal, scale: Scale, measured: &[Measured]) -> Result<Vec<Row>> {
    let nominal_mean = scale.nominal;
    let mut rows: Vec<Row> = measured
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
                name: FaultName::of(m.injection, graph),
                target,
                mean,
                ci95,
                returns: m.returns.clone(),
                drop,
                share: drop / nominal_mean.abs().max(1e-9),
                success_rate: m.success_rate,
                falls: m.falls,
                severity: policy.severity_in(&nominal.acc, m.injection.fault, m.injection.mode)?,
                weight: f64::from(m.injection.mode.weight(m.injection.fault)?),
                critic_in_mode: None,
                loss: scale.loss(mean),
                loss_ci95: scale.loss_ci95(ci95),
                success_lost: nominal.success_rate.zip(m.success_rate).map(|(n, f)| n - f),
                assessment: policy.assess(m.injection.fault, m.injection.mode, Some(&nominal.acc))?,
                assessment_rank: 0,
                assessment_of: 0,
            })
        })
        .collect::<Result<_>>()?;
    // Rank by expected loss within each kind (ties: sweep order).
    let ranks: Vec<(usize, usize)> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let same: Vec<(usize, &Row)> = rows.iter().enumerate().filter(|(_, o)| o.kind() == r.kind()).collect();
            let better = same
                .iter()
                .filter(|(j, o)| o.assessment.loss > r.assessment.loss || (o.assessment.loss == r.assessment.loss && *j < i))
                .count();
            (1 + better, same.len())
        })
        .collect();
    for (r, (rank, of)) in rows.iter_mut().zip(ranks) {
        r.assessment_rank = rank;
        r.assessment_of = of;
    }
    Ok(rows)
}

/// `faults.json`: the head of the sweep, then its measurements and correlations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultsReport {
    /// The swept blob, as given.
    pub policy: String,
    /// The environment's gymnasium id.
    pub env: String,
    /// `runtime`: what computed the actions.
    pub engine: Engine,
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
    /// (v3) SHA-256 of the swept blob's bytes: the blob a fault table from this sweep belongs to.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_sha256: Option<String>,
    /// (v3) What the loss is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_scale: Option<String>,
    /// (v3) The uniformly random policy on the same seeds: the loss scale's 1.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random: Option<NominalRecord>,
    /// (v3) The nominal relevance profile (what a fault table from this sweep records).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub profile: Option<Profile>,
    /// (v3) The drift of single nominal episodes from the profile, and the threshold taken.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift: Option<DriftRecord>,
    /// (v3) The swept blob's own fault table, when it carries one: where it was measured, and
    /// how far this sweep's nominal conditions drifted from it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<TableRecord>,
    /// (v3) The relevance severity (`Policy::severity_in`, what `predicted` was in version 2)
    /// against the measured loss, beside the assessment.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relevance: Option<RelevanceRecord>,
    /// (v3) The domain shift the sweep ran under (absent: the robot as built).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shift: Option<ShiftRecord>,
}

/// `drift`: what fault-free episodes reach.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriftRecord {
    /// How the threshold is taken.
    pub method: String,
    /// The threshold a fault table from this sweep carries.
    pub threshold: f64,
    /// Each nominal episode's drift from the pooled profile.
    pub episodes: Vec<f64>,
}

/// `table`: the swept blob's fault table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableRecord {
    /// Records in it.
    pub records: usize,
    /// Seed of its first episode.
    pub seed: u64,
    /// Nominal episodes behind it.
    pub episodes: usize,
    /// Shift kind code it was measured under (0: none).
    pub shift: u16,
    /// Whether this sweep's seeds overlap the table's (then `predicted` is in sample).
    pub in_sample: bool,
    /// This sweep's nominal profile's drift from the table's.
    pub drift: f64,
    /// The table's drift threshold.
    pub drift_threshold: f64,
    /// Whether the drift exceeds it.
    pub drift_exceeded: bool,
    /// Each nominal episode's drift from the table's profile (one episode's relevance, as a
    /// robot would have it after one episode).
    #[serde(default)]
    pub episode_drifts: Vec<f64>,
    /// How many of them exceed the threshold.
    #[serde(default)]
    pub episodes_exceeding: usize,
}

impl TableRecord {
    /// The relevance profile table `t` recorded, of `components` and `actions`.
    pub fn recorded_profile(t: &gnrel_runtime::FaultTable<'_>, components: usize, actions: usize) -> Profile {
        let f = |v: Vec<f32>| v.into_iter().map(f64::from).collect();
        Profile {
            sensor: f((0..components).map(|c| t.sensor_profile(c)).collect()),
            actuator: f((0..actions).map(|a| t.actuator_profile(a)).collect()),
        }
    }

    /// The record of `policy`'s fault table (`None` without one) for a sweep of `episodes`
    /// episodes from `seed` whose nominal relevance profile is `profile`.
    pub fn of(policy: &HostPolicy<'_>, seed: u64, episodes: usize, profile: &Profile, episode_profiles: &[Profile]) -> Option<Self> {
        let t = policy.fault_table()?;
        let recorded = Self::recorded_profile(t, profile.sensor.len(), profile.actuator.len());
        let drift = profile.drift_from(&recorded);
        let episode_drifts: Vec<f64> = episode_profiles.iter().map(|p| p.drift_from(&recorded)).collect();
        let threshold = f64::from(t.drift_threshold());
        let (from, to) = (u64::from(t.seed()), u64::from(t.seed()) + u64::from(t.episodes()));
        Some(TableRecord {
            records: t.len(),
            seed: u64::from(t.seed()),
            episodes: usize::from(t.episodes()),
            shift: t.conditions().shift,
            in_sample: seed < to && from < seed.saturating_add(episodes as u64),
            drift,
            drift_threshold: threshold,
            drift_exceeded: drift > threshold,
            episodes_exceeding: episode_drifts.iter().filter(|&&d| d > threshold).count(),
            episode_drifts,
        })
    }
}

/// `relevance`: the relevance severity, the old read-out, on this sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RelevanceRecord {
    /// Its ρ with the measured drop per kind and pooled.
    pub correlation: KindCorrelations,
    /// Faults whose relevance level (the blob's thresholds) is their measured band.
    pub level_agreement: Agreement,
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

impl NominalRecord {
    /// The record of episodes' outcomes.
    pub fn of(outcomes: &[gnrel_models::episodes::Outcome]) -> Self {
        let returns: Vec<f64> = outcomes.iter().map(|o| o.0).collect();
        let (m, ci) = mean_ci95(&returns);
        NominalRecord {
            return_mean: m,
            return_ci95: [m - ci, m + ci],
            returns,
            success_rate: gnrel_trainer::evaluate::success_rate(outcomes),
        }
    }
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
    /// `sensor:NAME[:MODE][@STEP]` / `actuator:NAME[:MODE][@STEP]`.
    pub fault: FaultName,
    /// Sensor or actuator.
    pub kind: Kind,
    /// The component or actuator.
    pub target: String,
    /// The mode's name.
    pub mode: ModeName,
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
    /// (v3) The mode's strength (σ, b, k), for parametrised modes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strength: Option<f64>,
    /// (v3) Loss on the report's scale (`loss_scale`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    /// (v3) Its 95 % confidence interval.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_ci95: Option<[f64; 2]>,
    /// (v3) Goal tasks: nominal success rate − faulted.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_lost: Option<f64>,
    /// (v3) The relevance severity (what `predicted` was in version 2).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relevance_severity: Option<Predicted>,
    /// Share of its episodes that ended in a fall (absent: none did).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fall_rate: Option<f64>,
}

/// `predicted`: what the runtime prints for a fault — in version 3 its assessment
/// (`Policy::assess`), in version 2 its relevance severity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Predicted {
    /// Score.
    pub score: f64,
    /// 1 = most severe of its kind.
    pub rank: usize,
    /// Of how many of its kind.
    pub of: usize,
    /// Level: of the expected loss (assessment), or from the blob's thresholds (relevance).
    pub level: Level,
    /// (v3) Where the assessment comes from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub source: Option<Source>,
    /// (v3) The assessment's 95 % interval.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub interval: Option<[f64; 2]>,
    /// (v3) The lowest and highest level within the interval.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub levels: Option<[Level; 2]>,
}

impl Predicted {
    fn of_severity(s: &Severity) -> Self {
        Predicted { score: f64::from(s.score), rank: s.rank, of: s.of, level: s.level, source: None, interval: None, levels: None }
    }
    fn of_row(r: &Row) -> Self {
        let a = &r.assessment;
        Predicted {
            score: f64::from(a.loss),
            rank: r.assessment_rank,
            of: r.assessment_of,
            level: a.level,
            source: Some(a.source),
            interval: Some(a.interval.map(f64::from)),
            levels: Some(a.levels),
        }
    }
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
    /// SHA-256 of the blob's bytes.
    pub policy_sha256: String,
    /// The swept blob's fault table, when it has one.
    pub table: Option<TableRecord>,
    /// The domain shift swept under, if any.
    pub shift: Option<ShiftRecord>,
}

/// `shift`: the changed robot a sweep ran on (`gnrel faults --shift`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShiftRecord {
    /// The spec, as `--shift` takes it.
    pub spec: String,
    /// Its kind's code (a fault table's conditions).
    pub code: u16,
    /// Its strength.
    pub strength: f64,
    /// Every change it makes.
    pub factors: gnrel_models::shift::Factors,
}

/// What `severity` says of the predicted score.
const SEVERITY: &str = "the runtime's Policy::assess with the nominal episodes' accumulator: the blob's fault table's loss interpolated to the mode's strength where it has the fault, else Policy::severity_in (the relevance share times the mode's weight)";
/// What the loss is.
const LOSS_SCALE: &str = "(nominal mean return - faulted mean return) / (nominal mean return - random-policy mean return), the random policy uniform in the control ranges on the same seeds: 0 nominal, 1 no better than random";
/// How the drift threshold is taken.
const DRIFT_METHOD: &str =
    "2 x the largest drift (gnrel_runtime::drift_between) of a single nominal episode's relevance profile from the pooled one";
/// How `calibration` is fitted.
const FIT_METHOD: &str = "thresholds [minor, major, critical] between sorted severity scores maximising the faults whose level is their measured band (in-sample)";

/// The loss band of each row (what a level should print).
fn measured(r: &Row) -> Level {
    band(r.loss)
}

/// The severity's correlations (`score`) with the drop per kind and pooled, each by `of`.
fn kind_correlations(rows: &[Row], score: impl Fn(&Row) -> f64, of: &Correlate<'_>) -> KindCorrelations {
    let by_kind = |k: Kind, seed| {
        let (x, y) = pairs(rows.iter().filter(|r| r.kind() == k), |r| Some(score(r)));
        of(&x, &y, seed)
    };
    let (x, y) = pairs(rows.iter(), |r| Some(score(r)));
    KindCorrelations {
        sensor: by_kind(Kind::Sensor, seeds::SEVERITY_SENSOR),
        actuator: by_kind(Kind::Actuator, seeds::SEVERITY_ACTUATOR),
        pooled: of(&x, &y, seeds::SEVERITY_POOLED),
    }
}

/// How a report's correlation of `x` with `y` (its permutations seeded by the `u64`) is had.
type Correlate<'c> = dyn Fn(&[f64], &[f64], u64) -> Correlation + 'c;

/// Every correlation of a report, as [`Correlations::with`] asks for them.
struct Correlations {
    assessment: KindCorrelations,
    by_mode: Ordered<Correlation>,
    predictors: Ordered<PerKind>,
    weighted: Ordered<PerKind>,
    relevance: KindCorrelations,
}

impl Correlations {
    /// The report's correlations, each by `of`.
    fn with(rows: &[Row], nominal: &Nominal, of: &Correlate<'_>) -> Self {
        let of_kind = |k: Kind| rows.iter().filter(move |r| r.kind() == k);
        let severity = |r: &Row| Some(f64::from(r.assessment.loss));
        let assessment = kind_correlations(rows, |r| f64::from(r.assessment.loss), of);
        // By name: `actuator:…` before `sensor:…`, modes alphabetically.
        let mut modes: Vec<(&str, String)> = rows.iter().map(|r| (r.kind().name(), r.mode().to_string())).collect();
        modes.sort_unstable();
        modes.dedup();
        let mut by_mode = Ordered::default();
        for (kind, mode) in modes {
            let (x, y) = pairs(rows.iter().filter(|r| r.kind().name() == kind && r.mode().to_string() == mode), severity);
            by_mode.push(format!("{kind}:{mode}"), of(&x, &y, seeds::SEVERITY_BY_MODE));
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
                        of(&x, &y, seed)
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
                Some(of(&x, &y, seeds::CRITIC_IN_MODE))
            };
            let record = PerKind { sensor: per(Kind::Sensor), actuator: per(Kind::Actuator) };
            predictors.push(CRITIC_IN_MODE, record.clone());
            weighted.push(CRITIC_IN_MODE, record);
        }
        let relevance = kind_correlations(rows, |r| f64::from(r.severity.score), of);
        Correlations { assessment, by_mode, predictors, weighted, relevance }
    }

    /// The report's correlations on `threads` threads: what [`Correlations::with`] asks for is
    /// listed first, then computed (each a pure function of its points and seed), then handed
    /// out in the order asked — the same values as one after another.
    fn of(rows: &[Row], nominal: &Nominal, threads: usize) -> Self {
        let asked = std::cell::RefCell::new(Vec::new());
        Self::with(rows, nominal, &|x, y, seed| {
            asked.borrow_mut().push((x.to_vec(), y.to_vec(), seed));
            Correlation::of(&[], &[], seed)
        });
        let asked = asked.into_inner();
        let done = crate::par::map(&asked, threads, |(x, y, seed)| Ok(Correlation::of(x, y, *seed)))
            .unwrap_or_else(|_| asked.iter().map(|(x, y, seed)| Correlation::of(x, y, *seed)).collect());
        let next = std::cell::RefCell::new(done.into_iter());
        Self::with(rows, nominal, &|x, y, seed| next.borrow_mut().next().unwrap_or_else(|| Correlation::of(x, y, seed)))
    }
}

/// `(predictor, drop)` pairs of `rows` with a score.
fn pairs<'r>(rows: impl Iterator<Item = &'r Row>, f: impl Fn(&Row) -> Option<f64>) -> (Vec<f64>, Vec<f64>) {
    rows.filter_map(|r| f(r).map(|x| (x, r.drop))).unzip()
}

impl FaultsReport {
    /// What `gnrel faults` prints of this sweep of `faults` faults on `robot` (the random
    /// policy's mean return `random`: the loss scale's 1).
    pub fn text(&self, robot: &str, random: f64, faults: usize) -> String {
        let c = &self.correlation;
        let fmt = |x: &Correlation| format!("{:+.2} (p {:.4})", x.spearman.unwrap_or(f64::NAN), x.p_value.unwrap_or(f64::NAN));
        let table = match &self.table {
            None => "the blob has no fault table: the assessment is the relevance severity\n".into(),
            Some(t) => format!(
                "the blob's fault table: {} records from {} episodes at seed {} ({}); drift of these episodes {:.4} (threshold {:.4}{})\n",
                t.records,
                t.episodes,
                t.seed,
                if t.in_sample { "these seeds: in sample" } else { "other seeds" },
                t.drift,
                t.drift_threshold,
                if t.drift_exceeded { ", exceeded" } else { "" }
            ),
        };
        format!(
            "{robot}: nominal return {:.1}, random policy {random:.1} (the loss scale: 0 and 1); {faults} faults × {} episodes\n{table}Spearman ρ (assessment vs drop): sensor {}, actuator {}, pooled {}\nlevels within the measured band: {}/{}\n",
            self.nominal.return_mean,
            self.episodes,
            fmt(&c.sensor),
            fmt(&c.actuator),
            fmt(&c.pooled),
            self.level_agreement.matching,
            self.level_agreement.of,
        )
    }

    /// The report of a sweep, `random` the random policy's episodes (the loss scale's 1), its
    /// correlations computed on `threads` threads (the same report on any number).
    pub fn build(head: Head, rows: &[Row], nominal: &Nominal, random: NominalRecord, threads: usize) -> Self {
        let Correlations { assessment: correlation, by_mode: correlation_by_mode, predictors, weighted, relevance } =
            Correlations::of(rows, nominal, threads);
        let agree = rows.iter().filter(|r| r.assessment.level == measured(r)).count();
        let relevance = RelevanceRecord {
            correlation: relevance,
            level_agreement: Agreement::new(rows.iter().filter(|r| r.severity.level == measured(r)).count(), rows.len()),
        };
        let points: Vec<Point> = rows.iter().map(|r| (r.severity.score, measured(r))).collect();
        let (fitted, fitted_agree) = fit_thresholds(&points);
        let fitted_share = Agreement::new(fitted_agree, rows.len());
        let (nm, nci) = mean_ci95(&nominal.returns);
        FaultsReport {
            policy: head.policy,
            env: head.env,
            engine: Engine::Runtime,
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
            policy_sha256: Some(head.policy_sha256),
            loss_scale: Some(LOSS_SCALE.into()),
            random: Some(random),
            profile: Some(nominal.profile.clone()),
            drift: Some(DriftRecord {
                method: DRIFT_METHOD.into(),
                threshold: drift_threshold(&nominal.episode_drifts),
                episodes: nominal.episode_drifts.clone(),
            }),
            table: head.table,
            relevance: Some(relevance),
            shift: head.shift,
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
            Some(2 | 3) => {}
            Some(1) | None => {
                return Err(Error::bad_product(
                    path,
                    "a faults report of schema version 1 scores every mode of a component alike; re-run `gnrel faults` (version 2 scores a fault in its mode)",
                ));
            }
            Some(n) => {
                return Err(Error::bad_product(path, format!("schema version {n}; this gnrel reads versions 2 and {SCHEMA_VERSION}")));
            }
        }
        let report = serde_json::from_slice(&bytes).map_err(|e| Error::bad_product(path, e.to_string()))?;
        Ok((report, bytes))
    }

    /// The report as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// Every fault of the report (read from `path`) as an injection of `robot`'s (a gymnasium
    /// id): refused unless it is a sweep of that robot — its `env`, and every fault a distinct
    /// fault of the robot's graph, of the kind and target it says. What every reader of a sweep
    /// (calibration, a fault table) checks first.
    pub fn injections(&self, path: &Path, robot: &gnrel_models::robot::Robot) -> Result<Vec<Injection>> {
        if self.env != robot.id() {
            return Err(Error::bad_product(path, format!("a sweep of {}, the policy is for {}", self.env, robot.id())));
        }
        let graph = RobotGraph::for_robot(robot)?;
        let robot = robot.id();
        let mut seen = std::collections::BTreeSet::new();
        let mut out = Vec::with_capacity(self.faults.len());
        for f in &self.faults {
            let written = f.fault.to_string();
            let inj = f
                .fault
                .injection(&graph)
                .map_err(|e| Error::bad_product(path, format!("fault {written:?} is not one of {robot}'s: {e}")))?;
            let canonical = FaultName::of(inj, &graph);
            if inj.fault.kind() != f.kind || canonical.target != f.target || f.mode != ModeName::of(inj.fault, inj.mode) {
                return Err(Error::bad_product(
                    path,
                    format!("fault {written:?} says kind {}, target {:?}, mode {}", f.kind, f.target, f.mode),
                ));
            }
            if inj.onset != 0 {
                return Err(Error::bad_product(
                    path,
                    format!("fault {written:?} starts at step {}: a table and a calibration measure faults from the first step", inj.onset),
                ));
            }
            if !seen.insert(canonical.to_string()) {
                return Err(Error::bad_product(path, format!("fault {written:?} appears twice")));
            }
            out.push(inj);
        }
        Ok(out)
    }

    /// The `(relevance severity score, measured band)` points of every fault (what the
    /// threshold calibration fits: the relevance fallback's levels).
    pub fn points(&self) -> Vec<Point> {
        self.faults.iter().map(|f| (f.relevance_severity.unwrap_or(f.predicted).score as f32, f.measured_band)).collect()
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
            measured_band: measured(r),
            predicted: Predicted::of_row(r),
            predictors,
            success_rate: r.success_rate,
            strength: r.injection.mode.strength(),
            loss: Some(r.loss),
            loss_ci95: Some([r.loss - r.loss_ci95, r.loss + r.loss_ci95]),
            success_lost: r.success_lost,
            relevance_severity: Some(Predicted::of_severity(&r.severity)),
            fall_rate: (r.falls > 0).then(|| r.falls as f64 / r.returns.len().max(1) as f64),
        }
    }
}

/// How far above the largest single-episode drift of the table's own sweep the threshold
/// lies. Chosen on the HalfCheetah policies' fresh nominal episodes (seeds 1000–1009 against
/// tables of seeds 0–9): their largest drift reached up to 1.77 × the table sweep's largest
/// (ten episodes estimate the tail poorly), so the threshold doubles it; Walker2d and the Fetch
/// arm were held out of the choice (docs/faults.md, "Drift").
pub const DRIFT_MARGIN: f64 = 2.0;

/// The drift threshold of a fault table: [`DRIFT_MARGIN`] × the largest single nominal
/// episode's drift from the sweep's pooled profile (what fault-free conditions reach), or 1
/// (never exceeded) without episodes.
pub fn drift_threshold(episode_drifts: &[f64]) -> f64 {
    let max = episode_drifts.iter().copied().fold(0.0f64, f64::max);
    if max > 0.0 { (DRIFT_MARGIN * max).min(1.0) } else { 1.0 }
}

/// One CSV line per fault.
pub fn csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "fault,kind,target,mode,return_mean,return_ci95_lo,return_ci95_hi,drop,drop_share,measured_band,score,rank,of,level,loss,loss_ci95_lo,loss_ci95_hi,source,relevance_score,relevance_level\n",
    );
    for r in rows {
        let a = &r.assessment;
        s += &format!(
            "{},{},{},{},{:.3},{:.3},{:.3},{:.3},{:.5},{},{:.5},{},{},{},{:.5},{:.5},{:.5},{},{:.5},{}\n",
            r.name,
            r.kind().name(),
            r.target,
            r.mode(),
            r.mean,
            r.mean - r.ci95,
            r.mean + r.ci95,
            r.drop,
            r.share,
            measured(r).name(),
            a.loss,
            r.assessment_rank,
            r.assessment_of,
            a.level.name(),
            r.loss,
            r.loss - r.loss_ci95,
            r.loss + r.loss_ci95,
            a.source.name(),
            r.severity.score,
            r.severity.level.name()
        );
    }
    s
}

/// Draws the sweep's scatter (predicted severity against measured loss) into `path`.
pub fn scatter(path: &Path, env: &str, episodes: usize, rows: &[Row]) -> Result<()> {
    let points: Vec<(f64, f64, String, bool)> = rows
        .iter()
        .map(|r| (f64::from(r.assessment.loss), r.loss, format!("{} {}", r.target, r.mode()), r.kind() == Kind::Sensor))
        .collect();
    let title = format!("{env}: the runtime's assessment vs the measured loss ({episodes} episodes per fault)");
    gnrel_plot::scatter(
        path,
        &title,
        "assessed loss, or relevance score where the blob has no table (filled: sensor faults; rings: actuator faults)",
        "measured loss (0 nominal, 1 random policy)",
        &points,
    )
    .map_err(|e| Error::plot(path, e))
}
