//! The runtime beside the robot: each step it acts on the observation, explains the action
//! (ε-LRP with the blob's ε) and runs the online fault detector on the observation and the
//! command it issued — what `gnrel trace` and `gnrel demo` run (`DetectedRuntime` in
//! `gnrel-models`), with the host's capacities and no MuJoCo. It also judges the relevance
//! drift ([`gnrel_runtime::assess`]) over windows of steps without an alarm.
use crate::error::Error;
use gnrel_runtime::host::{
    HostAccumulator, HostDetector, HostPolicy, HostRelevance, HostRelevanceWorkspace, HostWorkspace, max_blob_bytes,
};
use gnrel_runtime::{Drift, Fault, Mode, Profile, Rule, RunError, Status};
use std::path::Path;

/// Steps of relevance one drift figure is judged on by default: the table's threshold is for one
/// episode's relevance (1,000 steps; docs/faults.md, "Drift").
pub const DRIFT_WINDOW: u32 = 1000;

/// Reads the blob at `path` (a regular file of at most [`max_blob_bytes`]).
pub fn read_blob(path: &Path) -> Result<Vec<u8>, Error> {
    Ok(gnrel_files::read_bounded(path, max_blob_bytes(), "a policy blob")?)
}

/// Parses `bytes` (read from `path`) as a policy with the host's capacities and a detector profile.
pub fn parse_blob<'b>(bytes: &'b [u8], path: &Path) -> Result<HostPolicy<'b>, Error> {
    let policy = HostPolicy::parse(bytes).map_err(|error| Error::Blob { path: path.to_owned(), error })?;
    if policy.detector().is_none() {
        return Err(Error::Detector { path: path.to_owned(), error: RunError::NoDetector });
    }
    Ok(policy)
}

/// What one step gave.
#[derive(Clone, Debug)]
pub struct Observed {
    /// The detector's state after the step.
    pub status: Status,
    /// The action the runtime commanded.
    pub action: Vec<f32>,
    /// Each component's share of the step's relevance magnitude (`Σ_a |R[a][c]|` over the
    /// whole matrix's; zeros when the matrix is all zero).
    pub shares: Vec<f32>,
    /// The drift of the last complete window, with the table's threshold (a blob with a table,
    /// once a window is complete).
    pub drift: Option<Drift>,
}

/// The runtime, its relevance and its detector, for one robot.
pub struct Monitor<'b> {
    policy: HostPolicy<'b>,
    profile: Profile<'b>,
    ws: Box<HostWorkspace>,
    rw: Box<HostRelevanceWorkspace>,
    rel: Box<HostRelevance>,
    detector: Box<HostDetector>,
    window: Box<HostAccumulator>,
    window_steps: u32,
    drift: Option<Drift>,
}

impl<'b> Monitor<'b> {
    /// Runs `policy` with its detector profile; the drift is judged on every `window_steps` (≥ 1)
    /// steps without an alarm.
    pub fn new(policy: HostPolicy<'b>, window_steps: u32) -> Result<Self, RunError> {
        let profile = policy.detector().ok_or(RunError::NoDetector)?;
        Ok(Monitor {
            policy,
            profile,
            ws: Box::new(HostWorkspace::new()),
            rw: Box::new(HostRelevanceWorkspace::new()),
            rel: Box::new(HostRelevance::new()),
            detector: Box::new(HostDetector::new()),
            window: Box::new(HostAccumulator::new()),
            window_steps: window_steps.max(1),
            drift: None,
        })
    }

    /// A new episode: the detector's statistics and alarm start afresh (what it adapted to and its
    /// physics read-out are kept, [`gnrel_runtime::Detector::reset`]); the window in progress is
    /// dropped, the last drift figure kept (the robot's conditions are).
    pub fn reset(&mut self) {
        self.detector.reset();
        self.window.reset();
    }

    /// One control step on `obs` (the observation, as the runtime sees it: f32).
    pub fn step(&mut self, obs: &[f32]) -> Result<Observed, RunError> {
        let (na, nc) = (self.policy.dims().actions, self.policy.dims().components);
        let action = self.policy.act(obs, &mut self.ws)?.to_vec();
        self.policy.relevance_in(&self.ws, &mut self.rw, Rule::BlobEpsilon, &mut self.rel)?;
        let status = self.detector.step(&self.profile, obs, &self.ws.action()[..na])?;
        let mut shares = vec![0.0; nc];
        self.rel.shares_into(&mut shares);
        // The drift says whether the table's conditions hold; after an alarm the robot is
        // faulted, which is not a condition the table describes.
        if status.alarm_step.is_none() {
            self.window.add(&self.rel);
            if self.window.steps() >= self.window_steps {
                self.drift = window_drift(&self.policy, &self.window);
                self.window.reset();
            }
        }
        Ok(Observed { status, action, shares, drift: self.drift })
    }
}

/// The drift of `live` from the blob's table: what [`HostPolicy::assess`] reports beside any
/// assessment given the live accumulator (it does not depend on the fault asked; component 0
/// lost is asked because every robot has it). `None` without a table.
fn window_drift(policy: &HostPolicy<'_>, live: &HostAccumulator) -> Option<Drift> {
    policy.fault_table()?;
    policy.assess(Fault::Sensor(0), Mode::Zero, Some(live)).ok().and_then(|a| a.drift)
}
