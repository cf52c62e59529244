//! A trained run's critics as a fault-cost predictor (`gnrel faults --critic CHECKPOINT`).
//!
//! SAC's critics estimate Q(s, a), the discounted return of taking action `a` in state `s` and
//! following the policy afterwards. A fault changes the action the robot applies: a blocked
//! actuator applies 0 in its element, an occluded sensor makes the policy act on a blinded
//! observation. `Q(s, a) − Q(s, a_fault)` on the nominal run's states is then the critics'
//! estimate of the value the fault loses at that step — learnt from the robot's returns, so it
//! carries what the actor's relevance cannot: how much the motion depends on a joint's work.
//! It is a one-step deviation (the critics assume the policy acts unfaulted afterwards), and the
//! critics are the training run's, not part of the blob: a host-side predictor, measured beside
//! the runtime's severity.
use anyhow::{Context, Result};
use gnrel_trainer::sac::Sac;
use std::path::Path;

/// The critics of a training checkpoint.
pub struct Critic {
    sac: Sac,
}

impl Critic {
    /// Loads the learner of the checkpoint at `path` (a `gnrel train` run's `checkpoint.bin`).
    pub fn load(path: &Path) -> Result<Self> {
        let state = gnrel_trainer::checkpoint::load_checkpoint(path).with_context(|| format!("--critic {}", path.display()))?;
        Ok(Critic { sac: state.sac })
    }

    /// Observation and action widths the critics take.
    pub fn dims(&self) -> (usize, usize) {
        let a = self.sac.actions();
        (self.sac.critic.input() - a, a)
    }

    /// The checkpoint's own deterministic action for `obs` (to check it is the swept policy's).
    pub fn act(&mut self, obs: &[f32]) -> Vec<f32> {
        self.sac.act_deterministic(obs)
    }

    /// `min(Q₁, Q₂)` at one state `obs` for each action in `actions` (rows of the action width).
    pub fn q(&mut self, obs: &[f32], actions: &[f32]) -> Vec<f32> {
        let (_, a) = self.dims();
        let b = actions.len() / a.max(1);
        let rows: Vec<f32> = (0..b).flat_map(|_| obs.iter().copied()).collect();
        self.sac.q_min(&rows, actions, b)
    }
}
