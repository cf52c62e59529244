//! The nominal (fault-free) episodes: returns, the runtime's accumulated relevance and
//! severity, the features' spread, and every [`Predictor`] on the same steps.
use super::predictors::{NominalStep, Predictor, Scores, standard};
use super::steps::Steps;
use crate::{Error, Result};
use gnrel_models::RobotGraph;
use gnrel_models::controllers::ExplainedRuntime;
use gnrel_models::env::MAX_EPISODE_STEPS;
use gnrel_models::episodes::{Observer, fixed_seeds, run_episodes};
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
    /// The relevance profile of all the episodes (what a fault table records).
    pub profile: Profile,
    /// Each episode's drift from [`Nominal::profile`] (`gnrel_runtime::drift_between`): what
    /// single fault-free episodes reach, the drift threshold's measure.
    pub episode_drifts: Vec<f64>,
    /// Each episode's own profile.
    pub episode_profiles: Vec<Profile>,
}

/// A relevance profile: each component's share of relevance magnitude (its sensors'), and each
/// action's — the runtime's severity shares (`Readout::sensor_scores`, `actuator_scores`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Profile {
    /// One share per component.
    pub sensor: Vec<f64>,
    /// One share per action.
    pub actuator: Vec<f64>,
}

impl Profile {
    /// The profile of an accumulator (`None` before any step).
    pub fn of(acc: &HostAccumulator) -> Option<Self> {
        let r = acc.readout().ok()?;
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect();
        Some(Profile { sensor: f(r.sensor_scores()), actuator: f(r.actuator_scores()) })
    }

    /// The runtime's drift figure of this (live) profile from `recorded`.
    pub fn drift_from(&self, recorded: &Profile) -> f64 {
        let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
        f64::from(gnrel_runtime::drift_between(&f(&self.sensor), &f(&self.actuator), &f(&recorded.sensor), &f(&recorded.actuator)))
    }
}

/// Watches the nominal steps: feeds every predictor, the spread and the recorded steps.
struct Watch<'f> {
    predictors: Vec<Box<dyn Predictor>>,
    /// This episode's relevance alone, and the profile of every finished episode.
    episode: Box<HostAccumulator>,
    profiles: Vec<Profile>,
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
        self.episode.add(ctl.relevance());
        Ok(())
    }
    fn end(&mut self, _: usize, _: &mut ExplainedRuntime<'b>, _: &Episode) -> Result<()> {
        if let Some(p) = Profile::of(&self.episode) {
            self.profiles.push(p);
        }
        self.episode.reset();
        (self.progress)();
        Ok(())
    }
}

/// Runs `episodes` nominal episodes of `policy` on the runtime (the blob's ε-rule) and measures
/// every predictor; `record_steps` keeps every step for the critics (`Nominal::steps`);
/// `progress` is called after each episode.
pub fn measure(
    policy: &HostPolicy<'_>,
    conditions: &super::Conditions,
    episodes: usize,
    seed: u64,
    record_steps: bool,
    progress: &dyn Fn(),
) -> Result<Nominal> {
    let graph = RobotGraph::for_robot(&conditions.robot)?;
    let mut env = conditions.env(seed, None, None)?;
    let mut ctl = ExplainedRuntime::new(policy.clone(), Rule::BlobEpsilon);
    let mut watch = Watch {
        predictors: standard(policy, &graph),
        episode: Box::default(),
        profiles: Vec::new(),
        moments: Moments::default(),
        steps: record_steps.then(Steps::default),
        progress,
    };
    let eps = run_episodes::<_, _, Error>(&mut env, &mut ctl, fixed_seeds(seed, episodes), MAX_EPISODE_STEPS, &mut watch)?;
    let outcomes = gnrel_models::episodes::outcomes(eps)?;
    let acc = ctl.take_accumulator();
    let profile = Profile::of(&acc).ok_or_else(|| Error::BadInput("the nominal episodes took no step".into()))?;
    let episode_drifts = watch.profiles.iter().map(|p| p.drift_from(&profile)).collect();
    let predictors = watch.predictors.iter().map(|p| Ok((p.name(), p.scores(&acc)?))).collect::<Result<_>>()?;
    Ok(Nominal {
        returns: outcomes.iter().map(|e| e.0).collect(),
        success_rate: gnrel_trainer::evaluate::success_rate(&outcomes),
        acc: *acc,
        spread: watch.moments.std(),
        predictors,
        steps: watch.steps,
        profile,
        episode_drifts,
        episode_profiles: watch.profiles,
    })
}
