//! The [`Controller`]s of the host side: the no_std runtime ([`RuntimeController`]), the runtime
//! that also explains every action ([`ExplainedRuntime`]: relevance and its running mean), the
//! f64 reference model ([`GnPolicy`]) and a uniform random policy ([`RandomController`]). The
//! trainer adds its SAC actor. Capacities are the runtime's host set ([`gnrel_runtime::host`]).
use crate::graph::RobotGraph;
use crate::rollout::Controller;
use gnrel_reference::GnPolicy;
use gnrel_runtime::host::{
    HostAccumulator, HostDetector, HostPolicy, HostRelevance, HostRelevanceWorkspace, MAX_ACTIONS, MAX_EDGES, MAX_FEATURES, MAX_NODES,
    MAX_WIDTH,
};
use gnrel_runtime::{Policy, Rule, RunError, Status, Workspace};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::convert::Infallible;

/// The no_std runtime as a controller: the observation is rounded to f32 (what a robot's
/// runtime sees), the runtime acts on it, and its f32 action is widened back. This is the
/// only place the host converts between the two.
pub struct RuntimeController<'b, const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> {
    policy: Policy<'b, N, E, W, F, A>,
    ws: Box<Workspace<N, E, W, F, A>>,
    obs: Vec<f32>,
}

/// A [`RuntimeController`] with the host's capacities.
pub type HostRuntime<'b> = RuntimeController<'b, MAX_NODES, MAX_EDGES, MAX_WIDTH, MAX_FEATURES, MAX_ACTIONS>;

impl<'b, const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> RuntimeController<'b, N, E, W, F, A> {
    /// Drives with `policy`, with a fresh workspace.
    pub fn new(policy: Policy<'b, N, E, W, F, A>) -> Self {
        RuntimeController { policy, ws: Box::new(Workspace::new()), obs: Vec::new() }
    }
    /// The policy.
    pub fn policy(&self) -> &Policy<'b, N, E, W, F, A> {
        &self.policy
    }
    /// The workspace of the last `act` (μ, action; what relevance reads).
    pub fn workspace(&self) -> &Workspace<N, E, W, F, A> {
        &self.ws
    }
    /// The f32 observation of the last `act`.
    pub fn obs_f32(&self) -> &[f32] {
        &self.obs
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Controller for RuntimeController<'_, N, E, W, F, A> {
    type Error = RunError;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), RunError> {
        self.obs.clear();
        self.obs.extend(obs.iter().map(|&x| x as f32));
        let a = self.policy.act(&self.obs, &mut self.ws)?;
        for (o, &x) in action.iter_mut().zip(a) {
            *o = f64::from(x);
        }
        Ok(())
    }
}

/// The runtime (host capacities) that explains every action it takes: after each `act`, the
/// relevance of every component to it under `rule` ([`ExplainedRuntime::relevance`]) and its
/// running mean over the steps since the last [`ExplainedRuntime::take_accumulator`]. The one
/// owner of the relevance workspace, result and accumulator on the host.
pub struct ExplainedRuntime<'b> {
    runtime: HostRuntime<'b>,
    rule: Rule,
    rw: Box<HostRelevanceWorkspace>,
    rel: Box<HostRelevance>,
    acc: Box<HostAccumulator>,
}

impl<'b> ExplainedRuntime<'b> {
    /// Drives with `policy` and explains with `rule`.
    pub fn new(policy: HostPolicy<'b>, rule: Rule) -> Self {
        ExplainedRuntime {
            runtime: HostRuntime::new(policy),
            rule,
            rw: Box::new(HostRelevanceWorkspace::new()),
            rel: Box::new(HostRelevance::new()),
            acc: Box::new(HostAccumulator::new()),
        }
    }
    /// The runtime (policy, workspace of the last `act`, its f32 observation).
    pub fn runtime(&self) -> &HostRuntime<'b> {
        &self.runtime
    }
    /// The policy.
    pub fn policy(&self) -> &HostPolicy<'b> {
        self.runtime.policy()
    }
    /// The relevance of the last `act`.
    pub fn relevance(&self) -> &HostRelevance {
        &self.rel
    }
    /// The running mean of the relevance since the start (or the last take).
    pub fn accumulator(&self) -> &HostAccumulator {
        &self.acc
    }
    /// The accumulator so far, leaving a fresh one (per-episode read-outs).
    pub fn take_accumulator(&mut self) -> Box<HostAccumulator> {
        std::mem::replace(&mut self.acc, Box::new(HostAccumulator::new()))
    }
}

impl Controller for ExplainedRuntime<'_> {
    type Error = RunError;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), RunError> {
        self.runtime.act(obs, action)?;
        let rt = &self.runtime;
        rt.policy().relevance_in(rt.workspace(), &mut self.rw, self.rule, &mut self.rel)?;
        self.acc.add(&self.rel);
        Ok(())
    }
}

/// The runtime that explains every action and runs the online fault detector on every step
/// ([`gnrel_runtime::Detector`], the blob's profile or one given): after each `act`, the
/// detector's [`Status`]. [`DetectedRuntime::reset`] starts a new episode.
pub struct DetectedRuntime<'b> {
    explained: ExplainedRuntime<'b>,
    /// The policy whose detector profile is used (the driving one, or the same weights with a
    /// profile fitted on the host).
    profiled: HostPolicy<'b>,
    /// Its detector profile.
    profile: gnrel_runtime::Profile<'b>,
    detector: Box<HostDetector>,
    status: Option<Status>,
    learning: bool,
}

impl<'b> DetectedRuntime<'b> {
    /// Drives with `policy`, explains with `rule`, detects with `profiled`'s detector profile
    /// (the same network; refused otherwise).
    pub fn new(policy: HostPolicy<'b>, profiled: HostPolicy<'b>, rule: Rule) -> Result<Self, RunError> {
        if profiled.dims() != policy.dims() {
            return Err(RunError::WorkspaceMismatch);
        }
        let profile = profiled.detector().ok_or(RunError::NoDetector)?;
        Ok(DetectedRuntime {
            explained: ExplainedRuntime::new(policy, rule),
            profiled,
            profile,
            detector: Box::new(HostDetector::new()),
            status: None,
            learning: false,
        })
    }
    /// The explaining runtime (relevance of the last `act`, its running mean).
    pub fn explained(&self) -> &ExplainedRuntime<'b> {
        &self.explained
    }
    /// See [`DetectedRuntime::explained`].
    pub fn explained_mut(&mut self) -> &mut ExplainedRuntime<'b> {
        &mut self.explained
    }
    /// The detector (its per-hypothesis evidence, the last residual).
    pub fn detector(&self) -> &HostDetector {
        &self.detector
    }
    /// The policy with the detector profile.
    pub fn profiled(&self) -> &HostPolicy<'b> {
        &self.profiled
    }
    /// The detector's status after the last `act`.
    pub fn status(&self) -> Option<&Status> {
        self.status.as_ref()
    }
    /// A new episode: the detector's statistics and alarm start afresh (what it adapted to is
    /// kept).
    pub fn reset(&mut self) {
        self.detector.reset();
        self.status = None;
    }
    /// A new robot: the detector forgets what it adapted to and its conditions monitor starts
    /// afresh ([`gnrel_runtime::Detector::forget`]).
    pub fn forget(&mut self) {
        self.detector.forget();
        self.status = None;
    }
    /// Commissioning (`true`): the robot is known healthy, the detector learns its conditions
    /// ([`gnrel_runtime::Detector::learn`]) and reports nothing; `false`: it detects.
    pub fn set_learning(&mut self, learning: bool) {
        self.learning = learning;
        self.status = None;
    }
}

impl Controller for DetectedRuntime<'_> {
    type Error = RunError;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), RunError> {
        self.explained.act(obs, action)?;
        let rt = self.explained.runtime();
        let n = rt.policy().dims().actions;
        if self.learning {
            self.detector.learn(&self.profile, rt.obs_f32(), &rt.workspace().action()[..n])?;
        } else {
            self.status = Some(self.detector.step(&self.profile, rt.obs_f32(), &rt.workspace().action()[..n])?);
        }
        Ok(())
    }
}

/// The f64 reference model acts on the observation as given.
impl Controller for GnPolicy {
    type Error = Infallible;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), Infallible> {
        action.copy_from_slice(&self.forward(obs).action);
        Ok(())
    }
}

/// Uniformly random actions in each actuator's control range.
pub struct RandomController {
    rng: Pcg64,
    ranges: Vec<[f64; 2]>,
}

impl RandomController {
    /// Random actions for `graph`'s actuators, seeded.
    pub fn new(graph: &RobotGraph, seed: u64) -> Self {
        RandomController { rng: Pcg64::seed_from_u64(seed), ranges: graph.actions.iter().map(|a| a.ctrl_range).collect() }
    }
}

impl Controller for RandomController {
    type Error = Infallible;
    fn act(&mut self, _obs: &[f64], action: &mut [f64]) -> Result<(), Infallible> {
        for (o, [lo, hi]) in action.iter_mut().zip(&self.ranges) {
            *o = self.rng.random_range(*lo..=*hi);
        }
        Ok(())
    }
}
