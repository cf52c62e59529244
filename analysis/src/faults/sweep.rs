//! Every single fault of a robot, in every mode, on the nominal episodes' reset seeds.
use crate::Result;
use gnrel_models::RobotGraph;
use gnrel_models::episodes::{outcomes, runtime_episodes};
use gnrel_models::fault::{Fault, Injection};
use gnrel_models::rollout::End;
use gnrel_runtime::host::HostPolicy;

/// One fault's measured returns.
pub struct Measured {
    /// The fault and its mode.
    pub injection: Injection,
    /// Episode returns (episode k: reset seed `seed + k`, as the nominal run).
    pub returns: Vec<f64>,
    /// Share of the episodes that end at the goal (goal-conditioned tasks).
    pub success_rate: Option<f64>,
    /// Episodes that ended in a fall (terminated inside the task).
    pub falls: usize,
}

impl Measured {
    /// These episodes and `more` of the same fault.
    pub fn extend(&mut self, more: Measured) {
        let (n, m) = (self.returns.len() as f64, more.returns.len() as f64);
        self.success_rate = match (self.success_rate, more.success_rate) {
            (Some(a), Some(b)) => Some((a * n + b * m) / (n + m).max(1.0)),
            (a, b) => a.or(b),
        };
        self.returns.extend(more.returns);
        self.falls += more.falls;
    }
}

/// Every fault of `graph`: each component's sensors, then each actuator, each in every mode of
/// its kind (`thesis_only`: the thesis's occluded and blocked only — a servo limp).
pub fn faults(graph: &RobotGraph, thesis_only: bool) -> Vec<Injection> {
    let all = (0..graph.components.len()).map(Fault::Sensor).chain((0..graph.actions.len()).map(Fault::Actuator));
    all.flat_map(|f| if thesis_only { vec![Injection::thesis(f, graph)] } else { Injection::sweep(f, graph) }).collect()
}

/// Runs `episodes` episodes of `policy` on the runtime under `injection` (noisy and biased
/// sensors in units of the nominal `spread`).
pub fn measure(
    policy: &HostPolicy<'_>,
    conditions: &super::Conditions,
    injection: Injection,
    episodes: usize,
    seed: u64,
    spread: &[f64],
) -> Result<Measured> {
    let mut env = conditions.env(seed, Some(injection), Some(spread.to_vec()))?;
    let eps = runtime_episodes(policy, &mut env, episodes, seed)?;
    let falls = eps.iter().filter(|e| matches!(e.end, End::Terminated)).count();
    let outcomes = outcomes(eps)?;
    Ok(Measured {
        injection,
        returns: outcomes.iter().map(|e| e.0).collect(),
        success_rate: gnrel_trainer::evaluate::success_rate(&outcomes),
        falls,
    })
}
