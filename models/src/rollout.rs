//! One rollout loop over any [`Controller`]: [`run_episode`].
//!
//! Every closed-loop run in gnrel — the demo, `eval`, `trace`, training and its evaluations,
//! the fault sweeps, the closed-loop tests and the environment benchmark — is a call of
//! [`run_episode`], most through the K-episode harness ([`crate::episodes::run_episodes`]). It
//! resets the (possibly faulted) environment, then per step: the controller maps the
//! observation to an action, the environment steps with it (the fault changes what reaches
//! the actuators and what the next observation shows), and the caller's `on_step` sees the
//! whole [`Transition`] — where traces are written, relevance is accumulated and replay
//! buffers are filled. The loop ends at termination, truncation, divergence or `max_steps`.
//!
//! Controllers ([`crate::controllers`]): the no_std runtime (its f32 round trip in one place),
//! the f64 reference model, a uniform random policy; the trainer adds its SAC actor.
use crate::env::Step;
use crate::error::Error;
use crate::fault::FaultyEnv;

/// Observation in, action out: a policy driving a robot.
pub trait Controller {
    /// Why the controller could not act (e.g. the runtime refusing an observation).
    type Error: std::error::Error + Send + Sync + 'static;

    /// Writes the action for `obs` (what the robot's sensors report, faults included) into
    /// `action` (one element per actuator, in actuator order).
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), Self::Error>;
}

/// Everything about one environment step, as `on_step` sees it.
#[derive(Debug)]
pub struct Transition<'a> {
    /// Step index within the episode (0 at the first step).
    pub t: usize,
    /// MuJoCo's `qpos` and `qvel` before the step (the true state, unfaulted).
    pub qpos: &'a [f64],
    /// See `qpos`.
    pub qvel: &'a [f64],
    /// The observation the controller acted on.
    pub obs: &'a [f64],
    /// The action the controller commanded.
    pub action: &'a [f64],
    /// The control that reached the actuators (after an actuator fault).
    pub applied: &'a [f64],
    /// The step's outcome: next observation (after a sensor fault), reward and its terms,
    /// termination and truncation.
    pub step: &'a Step,
}

/// Why an episode ended.
#[derive(Debug)]
pub enum End {
    /// The robot fell (inside the MDP).
    Terminated,
    /// The time limit cut the episode.
    Truncated,
    /// `max_steps` steps were taken.
    StepLimit,
    /// MuJoCo flagged the simulation as unstable ([`Error::Diverged`]); the diverged step is
    /// not passed to `on_step`.
    Diverged(Error),
}

/// The outcome of [`run_episode`].
#[derive(Debug)]
pub struct Episode {
    /// Steps taken (and passed to `on_step`).
    pub steps: usize,
    /// Sum of the rewards of those steps.
    pub ret: f64,
    /// Why it ended.
    pub end: End,
    /// Whether the last step reached the goal (goal-conditioned tasks: gymnasium-robotics'
    /// `info["is_success"]` of the final step); `None` for the locomotion robots.
    pub success: Option<bool>,
}

impl Episode {
    /// The return, or the divergence as an error (for callers to whom a diverged episode is
    /// a failure rather than an outcome).
    pub fn into_return(self) -> Result<f64, Error> {
        match self.end {
            End::Diverged(e) => Err(e),
            _ => Ok(self.ret),
        }
    }
}

/// Resets `env` and runs `ctl` on it for at most `max_steps` steps, calling `on_step` after
/// every step. Errors of the controller, the environment or `on_step` end the episode and
/// are returned; a divergence ends it with [`End::Diverged`].
pub fn run_episode<C, E>(
    env: &mut FaultyEnv,
    ctl: &mut C,
    max_steps: usize,
    mut on_step: impl FnMut(&mut C, &Transition<'_>) -> Result<(), E>,
) -> Result<Episode, E>
where
    C: Controller,
    E: From<C::Error> + From<Error>,
{
    let mut obs = env.reset();
    let mut action = vec![0.0; env.inner().action_dim()];
    let (mut qpos, mut qvel) = (Vec::new(), Vec::new());
    let mut ret = 0.0;
    let mut success = None;
    for t in 0..max_steps {
        ctl.act(&obs, &mut action)?;
        qpos.clear();
        qpos.extend_from_slice(env.inner().qpos());
        qvel.clear();
        qvel.extend_from_slice(env.inner().qvel());
        let (step, applied) = match env.step(&action) {
            Ok(s) => s,
            Err(e @ Error::Diverged { .. }) => return Ok(Episode { steps: t, ret, end: End::Diverged(e), success }),
            Err(e) => return Err(e.into()),
        };
        ret += step.reward;
        success = step.success;
        on_step(ctl, &Transition { t, qpos: &qpos, qvel: &qvel, obs: &obs, action: &action, applied: &applied, step: &step })?;
        let end = if step.terminated {
            Some(End::Terminated)
        } else if step.truncated {
            Some(End::Truncated)
        } else {
            None
        };
        if let Some(end) = end {
            return Ok(Episode { steps: t + 1, ret, end, success });
        }
        obs = step.obs;
    }
    Ok(Episode { steps: max_steps, ret, end: End::StepLimit, success })
}

/// Mean and (population) standard deviation of episode returns; (0, 0) for none.
pub fn mean_std(returns: &[f64]) -> (f64, f64) {
    let n = returns.len().max(1) as f64;
    let mean = returns.iter().sum::<f64>() / n;
    (mean, (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt())
}

/// Per-element running mean and variance of vectors (Welford), e.g. of observations.
#[derive(Clone, Debug, Default)]
pub struct Moments {
    n: u64,
    mean: Vec<f64>,
    m2: Vec<f64>,
}

impl Moments {
    /// Adds one vector (the first fixes the length).
    pub fn add(&mut self, x: &[f64]) {
        if self.n == 0 {
            self.mean = vec![0.0; x.len()];
            self.m2 = vec![0.0; x.len()];
        }
        self.n += 1;
        let n = self.n as f64;
        for ((m, s), &v) in self.mean.iter_mut().zip(&mut self.m2).zip(x) {
            let d = v - *m;
            *m += d / n;
            *s += d * (v - *m);
        }
    }
    /// Per-element means.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }
    /// Per-element (population) standard deviations.
    pub fn std(&self) -> Vec<f64> {
        let n = self.n.max(1) as f64;
        self.m2.iter().map(|s| (s / n).sqrt()).collect()
    }
}
