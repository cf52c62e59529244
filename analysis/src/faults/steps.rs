//! [`Steps`]: the nominal steps recorded for the critics' counterfactuals (`--critic`).

/// Each nominal step's (unfaulted) observation, commanded action and applied control, and
/// where each episode starts (the onset of a stuck fault).
#[derive(Clone, Debug, Default)]
pub struct Steps {
    pub(crate) obs: Vec<Vec<f64>>,
    pub(crate) action: Vec<Vec<f64>>,
    pub(crate) applied: Vec<Vec<f64>>,
    /// True at an episode's first step.
    pub(crate) first: Vec<bool>,
}

/// Bytes [`Steps`] takes for `steps` steps of `obs` observations and `actions` actions (three
/// vectors and a flag per step): what `--critic` costs in memory, estimated before the run.
pub fn recorded_bytes(steps: usize, obs: usize, actions: usize) -> u64 {
    let per_step = 3 * std::mem::size_of::<Vec<f64>>() + 8 * (obs + 2 * actions) + 1;
    steps as u64 * per_step as u64
}

/// The most memory the recorded steps may take (8 GiB of the machine's 24).
pub const MAX_RECORDED_BYTES: u64 = 8 << 30;

impl Steps {
    /// Records one step (`t` its index within the episode).
    pub fn push(&mut self, t: usize, obs: &[f64], action: &[f64], applied: &[f64]) {
        self.obs.push(obs.to_vec());
        self.action.push(action.to_vec());
        self.applied.push(applied.to_vec());
        self.first.push(t == 0);
    }
    /// Steps recorded.
    pub fn len(&self) -> usize {
        self.obs.len()
    }
    /// True when none is.
    pub fn is_empty(&self) -> bool {
        self.obs.is_empty()
    }
}
