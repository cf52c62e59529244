//! [`Summary`]: the record of a finished run (`summary.json`), typed for its readers.
use crate::config::Arch;
use crate::evaluate::Evaluation;
use serde::{Deserialize, Serialize};

/// The best periodic evaluation of a run and the blob of its actor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BestEval {
    /// Step of the evaluation.
    pub step: u64,
    /// Its mean return.
    pub eval_return_mean: f64,
    /// The blob in the run directory (`best.gnrl`).
    pub file: String,
}

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Gymnasium id.
    pub env: String,
    /// Actor architecture.
    pub arch: Arch,
    /// Critic architecture.
    pub critic: Arch,
    /// Environment steps taken.
    pub steps: u64,
    /// The run's seed.
    pub seed: u64,
    /// Gradient updates made.
    pub updates: u64,
    /// The final deterministic evaluation.
    pub final_eval: Evaluation,
    /// The best periodic evaluation (GN actors with at least one periodic evaluation).
    pub best_periodic_eval: Option<BestEval>,
    /// Seconds of training, across resumptions.
    pub train_seconds: f64,
    /// `steps / train_seconds`.
    pub steps_per_second: f64,
}

impl Summary {
    /// Reads `summary.json` (at most 1 MiB; `None` if absent, too large or not a summary).
    pub fn read(path: &std::path::Path) -> Option<Self> {
        gnrel_files::read_bounded(path, 1 << 20, "run summary").ok().and_then(|b| serde_json::from_slice(&b).ok())
    }
}
