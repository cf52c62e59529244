//! The [`Controller`]s of the host side: the no_std runtime ([`RuntimeController`]), the f64
//! reference model ([`GnPolicy`]) and a uniform random policy ([`RandomController`]). The
//! trainer adds its SAC actor.
use crate::graph::RobotGraph;
use crate::rollout::Controller;
use gnrel_reference::GnPolicy;
use gnrel_runtime::{Policy, RunError, Workspace};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::convert::Infallible;

/// The widest GN the host's runtime reads (its capacity `W`): every command that makes or
/// trains a GN checks its width against it.
pub const MAX_WIDTH: usize = 256;

/// Node (and component) capacity of the host's runtime: the Fetch arm has 32 bodies.
pub const MAX_NODES: usize = 32;
/// Edge capacity of the host's runtime.
pub const MAX_EDGES: usize = 32;

/// Capacities of the host's runtime: every supported robot at width ≤ [`MAX_WIDTH`].
pub type HostPolicy<'a> = Policy<'a, MAX_NODES, MAX_EDGES, MAX_WIDTH, 16, 8>;
/// The largest blob file the host reads: the weights of a network at every capacity of
/// [`HostPolicy`] ([`MAX_NODES`] nodes, [`MAX_EDGES`] edges, 16 input features, width
/// [`MAX_WIDTH`], 8 actions) plus 1 MiB for the header's tables and names. A larger file (or
/// a device such as `/dev/zero`) is refused before it is read.
pub fn max_blob_bytes() -> u64 {
    let d = gnrel_runtime::Dims {
        nodes: MAX_NODES,
        edges: MAX_EDGES,
        edge_in: 16,
        node_in: 16,
        width: MAX_WIDTH,
        actions: 8,
        obs: 0,
        components: MAX_NODES,
    };
    4 * d.parameters() as u64 + (1 << 20)
}

/// The workspace of a [`HostPolicy`].
pub type HostWorkspace = Workspace<MAX_NODES, MAX_EDGES, MAX_WIDTH, 16, 8>;
/// The relevance scratch of a [`HostPolicy`].
pub type HostRelevanceWorkspace = gnrel_runtime::RelevanceWorkspace<MAX_NODES, MAX_EDGES, MAX_WIDTH, 16, 8>;
/// The relevance result of a [`HostPolicy`].
pub type HostRelevance = gnrel_runtime::Relevance<MAX_NODES, MAX_EDGES, 16, 8>;
/// The relevance accumulator of a [`HostPolicy`].
pub type HostAccumulator = gnrel_runtime::Accumulator<MAX_NODES, 8>;

/// The no_std runtime as a controller: the observation is rounded to f32 (what a robot's
/// runtime sees), the runtime acts on it, and its f32 action is widened back. This is the
/// only place the host converts between the two.
pub struct RuntimeController<'b, const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> {
    policy: Policy<'b, N, E, W, F, A>,
    ws: Box<Workspace<N, E, W, F, A>>,
    obs: Vec<f32>,
}

/// A [`RuntimeController`] with the host's capacities.
pub type HostRuntime<'b> = RuntimeController<'b, MAX_NODES, MAX_EDGES, MAX_WIDTH, 16, 8>;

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
