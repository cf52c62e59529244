//! Fault sweeps: what every single fault of a robot costs its policy, against what the
//! runtime's severity and every other read-out predicted (`gnrel faults`, docs/faults.md).
//!
//! * [`nominal`]: the fault-free episodes on the runtime, accumulating the runtime's severity
//!   and feeding every [`predictors::Predictor`] on the same steps.
//! * [`sweep`]: every fault in every mode, on the same reset seeds.
//! * [`critic`]: a training checkpoint's critics as a host-side predictor of a fault's cost,
//!   on the nominal [`steps`].
//! * [`report`]: correlations and the typed `faults.json` ([`FaultsReport`]), its CSV and
//!   scatter.
pub mod critic;
pub mod nominal;
pub mod predictors;
pub mod report;
pub mod steps;
pub mod sweep;

pub use report::{FaultRecord, FaultsReport, Kind};

use crate::Result;
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_models::fault::{FaultyEnv, Injection};
use gnrel_models::robot::Robot;
use gnrel_models::shift::{Factors, Shift};
use gnrel_runtime::host::HostPolicy;

/// The robot a sweep runs on: as built, or under a domain shift (`gnrel_models::shift`).
#[derive(Clone, Debug)]
pub struct Conditions {
    /// The robot.
    pub robot: Robot,
    /// The shift, if any.
    pub shift: Option<Shift>,
    factors: Factors,
    /// The observation noise's unit: the policy's nominal spread on the robot as built.
    unit: Option<Vec<f64>>,
}

impl Conditions {
    /// `robot` as built.
    pub fn nominal(robot: Robot) -> Self {
        Conditions { robot, shift: None, factors: Factors::NONE, unit: None }
    }

    /// `robot` under `shift`; an observation-noise shift measures its unit, `policy`'s nominal
    /// spread on the robot as built, over `episodes` episodes from `seed`.
    pub fn shifted(policy: &HostPolicy<'_>, robot: Robot, shift: Shift, episodes: usize, seed: u64) -> Result<Self> {
        let factors = shift.factors();
        let unit =
            if factors.obs_noise > 0.0 { Some(gnrel_models::episodes::nominal_spread(policy, robot, episodes, seed)?) } else { None };
        Ok(Conditions { robot, shift: Some(shift), factors, unit })
    }

    /// What the shift changes.
    pub fn factors(&self) -> &Factors {
        &self.factors
    }

    /// The environment of an episode batch from `seed`, with `injection` (noisy and biased
    /// sensors in units of `spread`).
    pub fn env(&self, seed: u64, injection: Option<Injection>, spread: Option<Vec<f64>>) -> Result<FaultyEnv> {
        let env = Env::shifted(self.robot, seed, &self.factors)?;
        Ok(FaultyEnv::new(env, injection, spread)?.shifted(&self.factors, self.unit.clone())?)
    }
}

/// What a sweep reports as it goes (a progress bar): each stage, and each episode batch done
/// (the nominal episodes one by one, then one per fault).
pub trait Progress {
    /// A new stage begins (`what`: the nominal run, the critics, a fault's name).
    fn stage(&self, what: &str);
    /// One more unit done.
    fn advance(&self);
}

/// A finished sweep: the nominal run, every fault's row, and what the critics said.
pub struct Sweep {
    /// The nominal episodes and every predictor's scores (the critics' per-component score
    /// among them when given).
    pub nominal: nominal::Nominal,
    /// Every fault, in sweep order, with the critics' in-mode loss when given.
    pub rows: Vec<report::Row>,
    /// The critics' evaluation, when given.
    pub critic: Option<critic::Evaluation>,
    /// The uniformly random policy on the same seeds.
    pub random: report::NominalRecord,
}

/// Units of work a sweep of `faults` faults over `episodes` episodes reports.
pub fn work(episodes: usize, faults: usize) -> u64 {
    (episodes + 1 + faults) as u64
}

/// Sweeps `policy` on `robot`: `episodes` nominal episodes from `seed`, then every fault of
/// [`sweep::faults`] (`thesis_only`: occluded and blocked only) on the same seeds, with the
/// training `critic`'s value loss when given.
pub fn run(
    policy: &HostPolicy<'_>,
    conditions: &Conditions,
    episodes: usize,
    seed: u64,
    thesis_only: bool,
    critic: Option<&mut critic::Critic>,
    progress: &dyn Progress,
) -> Result<Sweep> {
    let graph = RobotGraph::for_robot(conditions.robot)?;
    let faults = sweep::faults(&graph, thesis_only);
    progress.stage("nominal episodes (relevance, baselines)");
    let mut nominal = nominal::measure(policy, conditions, episodes, seed, critic.is_some(), &|| progress.advance())?;
    let evaluation = match (critic, &nominal.steps) {
        (Some(c), Some(steps)) => {
            progress.stage("the critics' value loss of every fault in its mode");
            let on = critic::Counterfactuals { policy, graph: &graph, steps, spread: &nominal.spread, faults: &faults, seed };
            Some(critic::evaluate(c, &on)?)
        }
        _ => None,
    };
    if let Some(e) = &evaluation {
        nominal.predictors.push((report::CRITIC_COMPONENT, e.component.clone()));
    }
    progress.stage("random-policy episodes (the loss scale's 1)");
    let random = gnrel_models::episodes::random_episodes(conditions.env(seed, None, None)?, episodes, seed)?;
    progress.advance();
    let random = report::NominalRecord::of(&random);
    let (nominal_mean, nominal_ci95) = crate::stats::mean_ci95(&nominal.returns);
    let scale = report::Scale { nominal: nominal_mean, nominal_ci95, random: random.return_mean };
    let mut measured = Vec::with_capacity(faults.len());
    for inj in faults {
        progress.stage(&gnrel_models::fault::describe(inj, &graph));
        measured.push(sweep::measure(policy, conditions, inj, episodes, seed, &nominal.spread)?);
        progress.advance();
    }
    let mut rows = report::rows(policy, &graph, &nominal, scale, &measured)?;
    for (row, &loss) in rows.iter_mut().zip(evaluation.iter().flat_map(|e| &e.in_mode)) {
        row.critic_in_mode = Some(loss);
    }
    Ok(Sweep { nominal, rows, critic: evaluation, random })
}
