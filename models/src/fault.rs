//! Fault injection by component name, as in the thesis's evaluation (§5.2.2).
//!
//! * **Sensor fault** on a component: every observation feature of that component is occluded
//!   (replaced by 0) before the policy sees it. The simulation itself is untouched.
//! * **Actuator fault** on an actuator: its control is forced to 0 before it reaches MuJoCo
//!   (a blocked joint that no torque reaches); the control cost is computed on the control
//!   actually applied.
//!
//! Written on the command line as `sensor:NAME` (a component, see [`RobotGraph::components`])
//! or `actuator:NAME` (an actuator or the joint it drives).
use crate::env::{Env, Step};
use crate::error::Error;
use crate::graph::RobotGraph;
use serde::Serialize;

/// One injected fault, with indices resolved against a robot graph.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Fault {
    /// The sensors of component `.0` read 0.
    Sensor(usize),
    /// Action element `.0` is forced to 0.
    Actuator(usize),
}

impl Fault {
    /// Parses `sensor:NAME` / `actuator:NAME` against `graph`.
    pub fn parse(spec: &str, graph: &RobotGraph) -> Result<Self, Error> {
        match spec.split_once(':') {
            Some(("sensor", name)) => Ok(Fault::Sensor(graph.component(name)?)),
            Some(("actuator", name)) => Ok(Fault::Actuator(graph.actuator(name)?)),
            _ => Err(Error::BadFaultSpec { spec: spec.to_owned() }),
        }
    }

    /// The `sensor:NAME` / `actuator:NAME` form of this fault.
    pub fn describe(&self, graph: &RobotGraph) -> String {
        match *self {
            Fault::Sensor(c) => format!("sensor:{}", graph.components[c].name),
            Fault::Actuator(a) => format!("actuator:{}", graph.actions[a].actuator),
        }
    }

    /// Occludes a sensor-faulted observation in place (no-op for actuator faults).
    pub fn apply_to_obs(&self, graph: &RobotGraph, obs: &mut [f64]) {
        if let Fault::Sensor(c) = *self {
            for &i in &graph.components[c].obs {
                obs[i] = 0.0;
            }
        }
    }

    /// Blocks an actuator-faulted action in place (no-op for sensor faults).
    pub fn apply_to_action(&self, action: &mut [f64]) {
        if let Fault::Actuator(a) = *self {
            action[a] = 0.0;
        }
    }
}

/// An environment with an optional fault: what the policy observes and what reaches the
/// actuators pass through the fault.
pub struct FaultyEnv {
    env: Env,
    fault: Option<Fault>,
}

impl FaultyEnv {
    /// Wraps `env`; `fault: None` passes everything through unchanged.
    pub fn new(env: Env, fault: Option<Fault>) -> Self {
        FaultyEnv { env, fault }
    }
    /// The wrapped environment (true state, unfaulted).
    pub fn inner(&self) -> &Env {
        &self.env
    }
    /// The injected fault.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }
    fn occlude(&self, mut obs: Vec<f64>) -> Vec<f64> {
        if let Some(f) = self.fault {
            f.apply_to_obs(self.env.graph(), &mut obs);
        }
        obs
    }
    /// Resets; returns the (possibly occluded) observation.
    pub fn reset(&mut self) -> Vec<f64> {
        let obs = self.env.reset();
        self.occlude(obs)
    }
    /// Steps with the commanded `action`; returns the step with the (possibly occluded)
    /// observation and the control actually applied.
    pub fn step(&mut self, action: &[f64]) -> Result<(Step, Vec<f64>), Error> {
        let mut applied = action.to_vec();
        if let Some(f) = self.fault {
            f.apply_to_action(&mut applied);
        }
        let mut step = self.env.step(&applied)?;
        step.obs = self.occlude(std::mem::take(&mut step.obs));
        Ok((step, applied))
    }
}
