//! Fault injection by component name, as in the thesis's evaluation (§5.2.2).
//!
//! * **Sensor fault** on a component: every observation feature of that component is occluded
//!   (replaced by 0) before the policy sees it. The simulation itself is untouched.
//! * **Actuator fault** on an actuator: its control is forced to 0 before it reaches MuJoCo
//!   (a blocked joint that no torque reaches); the control cost is computed on the control
//!   actually applied.
//!
//! The fault type is the runtime's [`Fault`] (by index), so that the fault a host injects and
//! the fault a robot assesses are one value. Written on the command line as `sensor:NAME` (a
//! component, see [`RobotGraph::components`]) or `actuator:NAME` (an actuator or the joint it
//! drives): [`parse`] and [`describe`].
use crate::env::{Env, Step};
use crate::error::Error;
use crate::graph::RobotGraph;
pub use gnrel_runtime::Fault;

/// Parses `sensor:NAME` / `actuator:NAME` against `graph`.
pub fn parse(spec: &str, graph: &RobotGraph) -> Result<Fault, Error> {
    match spec.split_once(':') {
        Some(("sensor", name)) => Ok(Fault::Sensor(graph.component(name)?)),
        Some(("actuator", name)) => Ok(Fault::Actuator(graph.actuator(name)?)),
        _ => Err(Error::BadFaultSpec { spec: spec.to_owned() }),
    }
}

/// The `sensor:NAME` / `actuator:NAME` form of `fault` (an index out of range is written as
/// the index).
pub fn describe(fault: Fault, graph: &RobotGraph) -> String {
    match fault {
        Fault::Sensor(c) => format!("sensor:{}", graph.components.get(c).map_or_else(|| c.to_string(), |x| x.name.clone())),
        Fault::Actuator(a) => format!("actuator:{}", graph.actions.get(a).map_or_else(|| a.to_string(), |x| x.actuator.clone())),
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
    /// The wrapped environment, e.g. to reseed it.
    pub fn inner_mut(&mut self) -> &mut Env {
        &mut self.env
    }
    /// The injected fault.
    pub fn fault(&self) -> Option<Fault> {
        self.fault
    }
    /// Occludes a sensor-faulted observation in place.
    fn occlude(&self, obs: &mut [f64]) {
        if let Some(Fault::Sensor(c)) = self.fault
            && let Some(component) = self.env.graph().components.get(c)
        {
            for &i in &component.obs {
                obs[i] = 0.0;
            }
        }
    }
    /// Resets; returns the (possibly occluded) observation.
    pub fn reset(&mut self) -> Vec<f64> {
        let mut obs = self.env.reset();
        self.occlude(&mut obs);
        obs
    }
    /// Steps with the commanded `action`; returns the step with the (possibly occluded)
    /// observation and the control actually applied.
    pub fn step(&mut self, action: &[f64]) -> Result<(Step, Vec<f64>), Error> {
        let mut applied = action.to_vec();
        if let Some(Fault::Actuator(a)) = self.fault
            && let Some(x) = applied.get_mut(a)
        {
            *x = 0.0;
        }
        let mut step = self.env.step(&applied)?;
        self.occlude(&mut step.obs);
        Ok((step, applied))
    }
}
