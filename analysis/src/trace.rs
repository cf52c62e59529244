//! The lines of `gnrel trace` (docs/trace.md): one typed JSON object per step; with a blob, the
//! runtime's and the reference model's view of every step, and its detector's state.
use gnrel_models::controllers::ExplainedRuntime;
use gnrel_models::env::RewardTerms;
use gnrel_models::fault::{FaultName, ModeName};
use gnrel_reference::GnPolicy;
use serde::Serialize;

/// Version of the trace line schema (docs/trace.md).
pub const TRACE_SCHEMA: u32 = 3;

/// One line of a trace (docs/trace.md).
#[derive(Serialize)]
pub struct TraceLine<'a> {
    /// [`TRACE_SCHEMA`].
    pub schema: u32,
    /// The robot's gymnasium id.
    pub env: &'a str,
    /// The policy as given (`random`, a blob's path).
    pub policy: &'a str,
    /// The injected fault, if any.
    pub fault: Option<&'a FaultName>,
    /// Episode index.
    pub episode: usize,
    /// Step within the episode.
    pub t: usize,
    /// Step of the whole trace.
    pub step: usize,
    /// Joint positions before the step.
    pub qpos: &'a [f64],
    /// Joint velocities before the step.
    pub qvel: &'a [f64],
    /// The observation acted on.
    pub obs: &'a [f64],
    /// The action commanded.
    pub action: &'a [f64],
    /// The control applied (after a fault).
    pub applied_action: &'a [f64],
    /// The step's reward.
    pub reward: f64,
    /// Its terms.
    pub reward_terms: &'a RewardTerms,
    /// The episode ended (the robot fell).
    pub terminated: bool,
    /// The time limit.
    pub truncated: bool,
    /// Goal tasks: at the goal.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub success: Option<bool>,
    /// With a blob: both engines' view of the step.
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    pub engines: Option<Engines>,
}

/// With a blob: the runtime's and the reference model's view of the step the runtime acted on.
#[derive(Serialize)]
pub struct Engines {
    /// The runtime's action.
    pub runtime_action: Vec<f64>,
    /// The reference model's action.
    pub host_action: Vec<f64>,
    /// The runtime's head mean.
    pub mu: Vec<f64>,
    /// The reference model's head mean.
    pub host_mu: Vec<f64>,
    /// The runtime's relevance, action × component.
    pub relevance: Vec<Vec<f64>>,
    /// Relevance absorbed by biases and the stabiliser, per action.
    pub relevance_absorbed: Vec<f64>,
    /// The ε used: the blob's, or `--epsilon E`.
    pub epsilon: Option<f64>,
    /// The detector's state, with a profile.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub detector: Option<DetectorState>,
}

/// The runtime detector's state after the step (a blob with a detector profile).
#[derive(Serialize)]
pub struct DetectorState {
    /// Its verdict.
    pub verdict: gnrel_runtime::Verdict,
    /// The step of its alarm.
    pub alarm_step: Option<u32>,
    /// The suspect.
    pub suspect: Option<FaultName>,
    /// The suspect's mode, when told.
    pub suspect_mode: Option<ModeName>,
    /// The runner-up.
    pub runner_up: Option<FaultName>,
    /// Confidence.
    pub confidence: f64,
    /// The suspect's estimated onset.
    pub onset: Option<u32>,
    /// The suspect's CUSUM over its threshold (≥ 1: over).
    pub score: Option<f64>,
    /// Share of the residual's excess energy the suspect explains.
    pub explained: f64,
}

impl DetectorState {
    /// The state of `status` in `graph`'s names.
    pub fn of(status: &gnrel_runtime::Status, graph: &gnrel_models::RobotGraph) -> Self {
        let name = |f| FaultName::target(f, graph);
        let mode = status.suspect.and_then(|s| s.mode.map(|m| ModeName::of(s.fault, m)));
        DetectorState {
            verdict: status.verdict,
            alarm_step: status.alarm_step,
            suspect: status.suspect.map(|s| name(s.fault)),
            suspect_mode: mode,
            runner_up: status.runner_up.map(|s| name(s.fault)),
            confidence: f64::from(status.confidence),
            onset: status.suspect.map(|s| s.onset),
            score: status.suspect.map(|s| f64::from(s.score)),
            explained: f64::from(status.explained),
        }
    }
}

/// The runtime's and the reference model's view of the step the runtime just acted on (its
/// relevance computed by the controller as it acted).
pub fn engines(ctl: &ExplainedRuntime<'_>, host: &GnPolicy, rule: gnrel_runtime::Rule) -> Engines {
    let (rt, rel) = (ctl.runtime(), ctl.relevance());
    let (p, ws) = (rt.policy(), rt.workspace());
    let na = p.dims().actions;
    // The reference model sees exactly the f32 values the runtime saw.
    let hf = host.forward(&rt.obs_f32().iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
    let widen = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
    Engines {
        runtime_action: widen(&ws.action()[..na]),
        host_action: hf.action,
        mu: widen(&ws.mu()[..na]),
        host_mu: hf.mu,
        relevance: (0..na).map(|i| widen(rel.row(i))).collect(),
        relevance_absorbed: (0..na).map(|i| f64::from(rel.absorbed_bias(i) + rel.absorbed_stabilizer(i))).collect(),
        detector: None,
        epsilon: rule.epsilon_in_force(p.epsilon()).map(f64::from),
    }
}
