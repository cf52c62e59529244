//! What the runtime says of faults, as `gnrel demo`, `eval --fault` and `explain` print it and
//! `explain.json` records it: [`Policy::assess`](gnrel_runtime::Policy::assess) of each fault —
//! the blob's measured loss with its interval, level(s) and source — and the drift of the run's
//! relevance from the conditions the table was measured under.
use crate::Result;
use crate::faults::Kind;
use gnrel_models::RobotGraph;
use gnrel_models::fault::{Fault, Injection};
use gnrel_models::written::FaultName;
use gnrel_runtime::host::{HostAccumulator, HostPolicy};
use gnrel_runtime::{Assessment, Level, Source};
use serde::{Deserialize, Serialize};

/// One fault's assessment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AssessedFault {
    /// `sensor:NAME[:MODE]` / `actuator:NAME[:MODE]`.
    pub fault: FaultName,
    /// Sensor or actuator.
    pub kind: Kind,
    /// The component or actuator.
    pub target: String,
    /// Expected loss (0 nominal, 1 a random policy), or the relevance score.
    pub loss: f64,
    /// Its 95 % interval.
    pub interval: [f64; 2],
    /// Level of the expected loss.
    pub level: Level,
    /// Lowest and highest level within the interval.
    pub levels: [Level; 2],
    /// Where it comes from.
    pub source: Source,
    /// Episodes behind a table figure.
    pub episodes: u16,
    /// Goal tasks: the success rate lost.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_lost: Option<f64>,
}

/// The blob's fault table, as an assessment names it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableHead {
    /// Faults measured.
    pub records: usize,
    /// Nominal episodes behind it.
    pub episodes: usize,
    /// Seed of its first episode.
    pub seed: u64,
    /// Mean nominal return: loss 0.
    pub nominal_return: f64,
    /// Mean random-policy return: loss 1.
    pub random_return: f64,
}

/// The drift of a run's relevance from the table's conditions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DriftFigure {
    /// The figure.
    pub value: f64,
    /// The table's threshold.
    pub threshold: f64,
    /// Whether it is exceeded.
    pub exceeded: bool,
}

/// A run's assessments.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AssessmentRecord {
    /// The blob's table (absent: every figure is relevance alone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub table: Option<TableHead>,
    /// With the run's relevance and a table.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift: Option<DriftFigure>,
    /// Each fault, worst first within its kind.
    pub faults: Vec<AssessedFault>,
    /// Faults the table lacks, asked without the run's relevance (that the relevance fallback
    /// needs): `eval --fault` of an unmeasured fault.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub unassessed: Vec<FaultName>,
}

fn record(inj: Injection, graph: &RobotGraph, a: &Assessment) -> AssessedFault {
    let target = match inj.fault {
        Fault::Sensor(c) => graph.components[c].name.clone(),
        Fault::Actuator(i) => graph.actions[i].actuator.clone(),
    };
    AssessedFault {
        fault: FaultName::of(inj, graph),
        kind: Kind::of(inj.fault),
        target,
        loss: f64::from(a.loss),
        interval: a.interval.map(f64::from),
        level: a.level,
        levels: a.levels,
        source: a.source,
        episodes: a.episodes,
        success_lost: a.success_lost.map(f64::from),
    }
}

/// The assessments of `injections` (`live`: the run's accumulated relevance, for the drift and
/// for faults the table lacks), sensor faults first, each kind worst first.
pub fn assess(
    policy: &HostPolicy<'_>,
    graph: &RobotGraph,
    injections: &[Injection],
    live: Option<&HostAccumulator>,
) -> Result<AssessmentRecord> {
    let live = live.filter(|l| l.steps() > 0);
    let mut drift = None;
    let mut faults = Vec::with_capacity(injections.len());
    let mut unassessed = Vec::new();
    for &inj in injections {
        let a = match policy.assess(inj.fault, inj.mode, live) {
            Err(gnrel_runtime::RunError::EmptyAccumulator) if live.is_none() => {
                unassessed.push(FaultName::of(inj, graph));
                continue;
            }
            other => other?,
        };
        drift =
            drift.or(a.drift.map(|d| DriftFigure { value: f64::from(d.value), threshold: f64::from(d.threshold), exceeded: d.exceeded() }));
        faults.push(record(inj, graph, &a));
    }
    faults.sort_by(|a, b| a.kind.cmp(&b.kind).then(b.loss.total_cmp(&a.loss)));
    let table = policy.fault_table().map(|t| TableHead {
        records: t.len(),
        episodes: usize::from(t.episodes()),
        seed: u64::from(t.seed()),
        nominal_return: f64::from(t.nominal_return()),
        random_return: f64::from(t.random_return()),
    });
    Ok(AssessmentRecord { table, drift, faults, unassessed })
}

/// The thesis's faults of every component and actuator: occluded sensors, blocked actuators.
pub fn thesis_faults(graph: &RobotGraph) -> Vec<Injection> {
    let sensors = (0..graph.components.len()).map(|c| Injection::zero(Fault::Sensor(c)));
    sensors.chain((0..graph.actions.len()).map(|a| Injection::zero(Fault::Actuator(a)))).collect()
}

impl AssessmentRecord {
    /// The text `gnrel demo`, `eval --fault` and `explain` print.
    pub fn text(&self) -> String {
        let mut s = match &self.table {
            Some(t) => format!(
                "fault assessment (Policy::assess): the loss this blob's fault table measured ({} faults, {} episodes from seed {};\n  loss 0 = the nominal return {:.2}, 1 = a random policy's {:.2}); levels: negligible < 0.10, minor < 0.30, major < 0.60, critical ≥ 0.60\n",
                t.records, t.episodes, t.seed, t.nominal_return, t.random_return
            ),
            None => "fault assessment (Policy::assess): this blob carries no fault table, so every figure is the relevance severity — a\n  share of relevance, not a measured loss (`gnrel faults`, then `gnrel calibrate --table`, give it one)\n".into(),
        };
        match &self.drift {
            Some(d) => {
                s += &format!(
                    "drift of this run's relevance from the table's conditions: {:.4} (threshold {:.4}): {}\n",
                    d.value,
                    d.threshold,
                    if d.exceeded { "EXCEEDED — the robot's conditions are not the table's; its figures may not hold" } else { "within" }
                )
            }
            None if self.table.is_some() => s += "drift: not measured (needs the run's relevance)\n",
            None => {}
        }
        let w = self.faults.iter().map(|f| f.fault.to_string().chars().count()).max().unwrap_or(0);
        for kind in Kind::ALL {
            let of: Vec<&AssessedFault> = self.faults.iter().filter(|f| f.kind == kind).collect();
            if of.is_empty() {
                continue;
            }
            s += &format!("  {} faults, worst first:\n", kind.name());
            for (i, f) in of.iter().enumerate() {
                let success = f.success_lost.map(|x| format!("  success lost {:+.0} %", 100.0 * x)).unwrap_or_default();
                let from = match f.source {
                    Source::Relevance => "relevance (score, not a loss)".to_string(),
                    src => format!("{} ({} episodes)", src.name(), f.episodes),
                };
                s += &format!(
                    "  {:>3}. {:<w$}  loss {:>6.3} [{:>6.3}, {:>6.3}]  {:<19} {from}{success}\n",
                    i + 1,
                    f.fault,
                    f.loss,
                    f.interval[0],
                    f.interval[1],
                    gnrel_runtime::LevelSpan { level: f.level, levels: f.levels }.to_string()
                );
            }
        }
        if !self.unassessed.is_empty() {
            s += &format!(
                "  not in the blob's table (its relevance fallback needs the robot's nominal run: `gnrel demo`, `gnrel explain`): {}\n",
                self.unassessed.iter().map(FaultName::to_string).collect::<Vec<_>>().join(", ")
            );
        }
        s
    }
}
