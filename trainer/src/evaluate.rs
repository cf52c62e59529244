//! Deterministic evaluation of a learner: [`Deterministic`], the SAC actor's mean action as a
//! [`Controller`], and [`evaluate`], episodes of it on fixed reset seeds.
use crate::config::{mix, stream};
use crate::error::TrainError;
use crate::sac::Sac;
use gnrel_models::env::MAX_EPISODE_STEPS;
use gnrel_models::episodes::{Unobserved, run_episodes};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::rollout::{Controller, mean_std};
use serde::{Deserialize, Serialize};
use std::convert::Infallible;

/// The SAC actor's deterministic action `tanh(μ)`, scaled to the control range.
pub struct Deterministic<'a> {
    sac: &'a mut Sac,
    obs: Vec<f32>,
}

impl<'a> Deterministic<'a> {
    /// Acts with `sac`'s actor.
    pub fn new(sac: &'a mut Sac) -> Self {
        Deterministic { sac, obs: Vec::new() }
    }
}

impl Controller for Deterministic<'_> {
    type Error = Infallible;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), Infallible> {
        self.obs.clear();
        self.obs.extend(obs.iter().map(|&x| x as f32));
        for (o, a) in action.iter_mut().zip(self.sac.act_deterministic(&self.obs)) {
            *o = f64::from(a);
        }
        Ok(())
    }
}

/// Returns of a set of episodes, with their mean and (population) standard deviation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// Number of episodes.
    pub episodes: usize,
    /// Mean return.
    pub return_mean: f64,
    /// Standard deviation of the returns.
    pub return_std: f64,
    /// Every episode's return.
    pub returns: Vec<f64>,
    /// Share of the episodes whose last step reached the goal (goal-conditioned tasks).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_rate: Option<f64>,
}

impl Evaluation {
    /// The summary of `returns`.
    pub fn of(returns: Vec<f64>) -> Self {
        let (return_mean, return_std) = mean_std(&returns);
        Evaluation { episodes: returns.len(), return_mean, return_std, returns, success_rate: None }
    }

    /// The summary of episodes' returns and final successes (the rate only if every episode
    /// has a success flag).
    pub fn of_episodes(episodes: &[(f64, Option<bool>)]) -> Self {
        Evaluation { success_rate: success_rate(episodes), ..Self::of(episodes.iter().map(|e| e.0).collect()) }
    }

    /// ` (success 97 %)` for a goal-conditioned task, else nothing.
    pub fn success_text(&self) -> String {
        self.success_rate.map(|r| format!(" (success {:.0} %)", 100.0 * r)).unwrap_or_default()
    }
}

/// The share of `(return, success)` episodes that reached the goal, if every one has a success
/// flag (goal-conditioned tasks) and there is at least one.
pub fn success_rate(episodes: &[(f64, Option<bool>)]) -> Option<f64> {
    let s: Option<Vec<bool>> = episodes.iter().map(|e| e.1).collect();
    s.filter(|s| !s.is_empty()).map(|s| s.iter().filter(|&&x| x).count() as f64 / s.len() as f64)
}

/// `episodes` deterministic (mean-action) episodes on `env` (the run's robot, under the run's
/// fault if it has one); episode `k` of evaluation `index` is seeded from
/// `(seed, EVAL + (index << 8), k)`. A diverged episode counts with the return it reached.
pub fn evaluate(sac: &mut Sac, env: &mut FaultyEnv, seed: u64, index: u64, episodes: usize) -> Result<Evaluation, TrainError> {
    let mut ctl = Deterministic::new(sac);
    let seeds = (0..episodes as u64).map(|k| mix(seed, stream::EVAL + (index << 8), k));
    let eps = run_episodes::<_, _, TrainError>(env, &mut ctl, seeds, MAX_EPISODE_STEPS, &mut Unobserved)?;
    Ok(Evaluation::of_episodes(&eps.iter().map(|ep| (ep.ret, ep.success)).collect::<Vec<_>>()))
}
