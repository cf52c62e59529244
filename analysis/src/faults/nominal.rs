//! The nominal (fault-free) episodes: returns, the runtime's accumulated relevance and
//! severity, the features' spread, and every [`Predictor`] on the same steps.
use super::predictors::{NominalStep, Predictor, Scores, standard};
use super::steps::Steps;
use crate::{Error, Result};
use gnrel_models::RobotGraph;
use gnrel_models::controllers::ExplainedRuntime;
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::episodes::{Observer, fixed_seeds, run_episodes};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{Episode, Moments, Transition};
use gnrel_runtime::Rule;
use gnrel_runtime::host::{HostAccumulator, HostPolicy};

/// What the nominal episodes measured.
pub struct Nominal {
    /// Episode returns (episode k: reset seed `seed + k`).
    pub returns: Vec<f64>,
    /// Share of the episodes that end at the goal (goal-conditioned tasks).
    pub success_rate: Option<f64>,
    /// The runtime's accumulator over every step.
    pub acc: HostAccumulator,
    /// Each observation feature's spread (unit of noisy and biased sensors).
    pub spread: Vec<f64>,
    /// Every predictor's scores, by name (relevance read-outs first, then baselines).
    pub predictors: Vec<(&'static str, Scores)>,
    /// With `record_steps`: every nominal step, for the critics' counterfactuals (`--critic`).
    pub steps: Option<Steps>,
}

/// Watches the nominal steps: feeds every predictor, the spread and the recorded steps.
struct Watch<'f> {
    predictors: Vec<Box<dyn Predictor>>,
    moments: Moments,
    steps: Option<Steps>,
    progress: &'f dyn Fn(),
}

impl<'b> Observer<ExplainedRuntime<'b>> for Watch<'_> {
    type Error = Error;
    fn step(&mut self, _: usize, ctl: &mut ExplainedRuntime<'b>, tr: &Transition<'_>) -> Result<()> {
        self.moments.add(tr.obs);
        if let Some(steps) = self.steps.as_mut() {
            steps.push(tr.t, tr.obs, tr.action, tr.applied);
        }
        let rt = ctl.runtime();
        let step =
            NominalStep { policy: rt.policy(), obs: rt.obs_f32(), mu: rt.workspace().mu(), relevance: ctl.relevance(), transition: tr };
        for p in &mut self.predictors {
            p.observe(&step)?;
        }
        Ok(())
    }
    fn end(&mut self, _: usize, _: &mut ExplainedRuntime<'b>, _: &Episode) -> Result<()> {
        (self.progress)();
        Ok(())
    }
}

/// Runs `episodes` nominal episodes of `policy` on the runtime (the blob's ε-rule) and measures
/// every predictor; `record_steps` keeps every step for the critics (`Nominal::steps`);
/// `progress` is called after each episode.
pub fn measure(
    policy: &HostPolicy<'_>,
    robot: Robot,
    episodes: usize,
    seed: u64,
    record_steps: bool,
    progress: &dyn Fn(),
) -> Result<Nominal> {
    let graph = RobotGraph::for_robot(robot)?;
    let mut env = FaultyEnv::nominal(Env::new(robot, seed)?);
    let mut ctl = ExplainedRuntime::new(policy.clone(), Rule::BlobEpsilon);
    let mut watch =
        Watch { predictors: standard(policy, &graph), moments: Moments::default(), steps: record_steps.then(Steps::default), progress };
    let eps = run_episodes::<_, _, Error>(&mut env, &mut ctl, fixed_seeds(seed, episodes), MAX_EPISODE_STEPS, &mut watch)?;
    let mut outcomes = Vec::with_capacity(eps.len());
    for ep in eps {
        let success = ep.success;
        outcomes.push((ep.into_return()?, success));
    }
    let acc = ctl.take_accumulator();
    let predictors = watch.predictors.iter().map(|p| Ok((p.name(), p.scores(&acc)?))).collect::<Result<_>>()?;
    Ok(Nominal {
        returns: outcomes.iter().map(|e| e.0).collect(),
        success_rate: gnrel_trainer::evaluate::success_rate(&outcomes),
        acc: *acc,
        spread: watch.moments.std(),
        predictors,
        steps: watch.steps,
    })
}
