//! Fault injection by component name, as in the thesis's evaluation (§5.2.2), with the fault
//! modes a real robot has.
//!
//! A fault is the runtime's [`Fault`] (which component's sensors, or which actuator), a
//! [`Mode`] (how it fails) and an onset (the step of the episode it starts at; written
//! `@STEP` after the fault, e.g. `actuator:fthigh:weak=0.5@300`; without it the fault is there
//! from the first step). From the onset on:
//!
//! | written | mode | what the policy observes / what reaches the actuator |
//! |---|---|---|
//! | `sensor:NAME` = `sensor:NAME:occluded` | [`Mode::Zero`] | the component's features read 0 (the thesis's sensor fault) |
//! | `sensor:NAME:stuck` | [`Mode::Stuck`] | the features hold the value they read at the onset step |
//! | `sensor:NAME:noisy=σ` | [`Mode::Noisy`] | each feature plus Gaussian noise of σ × that feature's nominal spread, fresh every step (0 ≤ σ ≤ 100) |
//! | `sensor:NAME:bias=b` | [`Mode::Biased`] | each feature plus b × its nominal spread (\|b\| ≤ 100) |
//! | `actuator:NAME` = `actuator:NAME:blocked` | [`Mode::Zero`] | motors: control 0, a blocked joint no torque reaches (the thesis's actuator fault) |
//! | `actuator:NAME:weak=k` | [`Mode::Weak`] | the force it gives × k (0 ≤ k ≤ 1): a motor's control × k, a servo's gain and bias × k |
//! | `actuator:NAME:stuck` | [`Mode::Stuck`] | the control holds the command of the onset step (a servo: its target) |
//! | `actuator:NAME:locked` | [`Mode::Locked`] | the joint seized where it was at the onset: its velocity 0 |
//! | `actuator:NAME:limp` | [`Mode::Limp`] | no force at all (a power loss; a servo's gain and bias gone) |
//!
//! Which modes an actuator has depends on its kind ([`ActuatorKind`], docs/faults.md): a
//! position servo has no `blocked` (a control of 0 is a target angle of 0, not a fault), an
//! actuator with activation dynamics only `stuck` and `locked`, the Fetch arm's Rust servo the
//! command-space modes. Weak and limp servos, and locked joints, act on the simulation in every
//! physics step ([`crate::env::ActuatorFault`]); the other modes act on the command.
//!
//! `NAME` is a component ([`RobotGraph::components`]) for sensors and an actuator or the joint it
//! drives for actuators. Step `t` of an episode is the `t`-th action (from 0): an onset `s` faults
//! the observation the policy acts on at steps `s, s + 1, …` and the commands of those steps.
//! The *nominal spread* of a feature is its standard deviation over
//! fault-free episodes of the same policy, given with the fault ([`FaultyEnv::new`]); the simulation itself is
//! never altered, and the control cost is computed on the control actually applied.
use crate::env::{Env, Step};
use crate::error::Error;
use crate::graph::{ActionMap, ActuatorKind, RobotGraph, Transmission};
pub use crate::written::{FaultName, ModeName};
pub use gnrel_runtime::{Fault, Mode};
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;

/// Sensor feature `x` under `mode`: its nominal spread `spread`, its value at the fault's onset
/// `held` (stuck), noise drawn from `noise` for noisy sensors only (so a generator's sequence
/// depends only on the noisy features read). The one definition of a faulted reading: the
/// environment wrapper and the critics' counterfactuals (`gnrel faults --critic`) both use it.
pub fn faulted_feature(mode: Mode, x: f64, spread: f64, held: f64, noise: &mut impl rand::Rng) -> f64 {
    match mode {
        Mode::Zero => 0.0,
        Mode::Stuck => held,
        Mode::Noisy(sigma) => {
            let n: f64 = StandardNormal.sample(noise);
            x + sigma * spread * n
        }
        Mode::Biased(b) => x + b * spread,
        Mode::Weak(_) | Mode::Locked | Mode::Limp => x,
    }
}

/// Actuator command `x` under `mode`, `first` the first command after the onset (stuck): the
/// one definition of a faulted control.
pub fn faulted_command(mode: Mode, x: f64, first: f64) -> f64 {
    match mode {
        Mode::Zero => 0.0,
        Mode::Weak(k) => k * x,
        Mode::Stuck => first,
        // Locked and limp act on the simulation, not on the command (`Env::set_actuator_fault`).
        Mode::Noisy(_) | Mode::Biased(_) | Mode::Locked | Mode::Limp => x,
    }
}

/// The strengths a sweep measures each parametrised mode at.
pub struct Strengths {
    /// Noisy sensors: σ in nominal spreads.
    pub noisy: [f64; 3],
    /// Biased sensors: b in nominal spreads.
    pub bias: [f64; 3],
    /// Weak actuators: gain k.
    pub weak: [f64; 3],
}

/// What `gnrel faults` sweeps ([`Injection::sweep`]).
pub const SWEEP_STRENGTHS: Strengths = Strengths { noisy: [0.25, 0.5, 1.0], bias: [0.5, 1.0, 2.0], weak: [0.25, 0.5, 0.75] };

/// A fault and how it fails.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Injection {
    /// Which component's sensors, or which actuator.
    pub fault: Fault,
    /// How.
    pub mode: Mode,
    /// The step of the episode the fault starts at (0: from the first step).
    pub onset: usize,
}

impl Injection {
    /// The fault with its thesis mode (occluded sensors, blocked actuator).
    pub fn zero(fault: Fault) -> Self {
        Injection { fault, mode: Mode::Zero, onset: 0 }
    }

    /// The same fault starting at step `onset` of the episode.
    pub fn at(self, onset: usize) -> Self {
        Injection { onset, ..self }
    }

    /// True when the mode needs the features' nominal spread.
    pub fn needs_spread(&self) -> bool {
        matches!(self.mode, Mode::Noisy(_) | Mode::Biased(_))
    }

    /// The thesis's fault of `fault` on `graph`, the first mode of its sweep: occluded sensors,
    /// a blocked motor; a servo (which has no `blocked`) limp, an actuator with activation
    /// dynamics locked, a tendon's general actuator stuck.
    pub fn thesis(fault: Fault, graph: &RobotGraph) -> Self {
        Injection::sweep(fault, graph).first().copied().unwrap_or(Injection::zero(fault))
    }

    /// Every mode of `fault`'s kind on `graph`, each parametrised mode at [`SWEEP_STRENGTHS`]'
    /// three strengths (so that the runtime can interpolate the strength a robot reports):
    /// sensors occluded, stuck, noisy σ 0.25 / 0.5 / 1 spread, biased b 0.5 / 1 / 2 spreads;
    /// motors (and the Fetch arm's servo) blocked, weak k 0.25 / 0.5 / 0.75, stuck; servos and
    /// general actuators limp, locked, weak k 0.25 / 0.5 / 0.75, stuck; an actuator with
    /// activation dynamics locked and stuck.
    pub fn sweep(fault: Fault, graph: &RobotGraph) -> Vec<Injection> {
        let kind = match fault {
            Fault::Actuator(a) => graph.actions.get(a).map(|x| x.kind),
            Fault::Sensor(_) => None,
        };
        let servo = [
            Mode::Limp,
            Mode::Locked,
            Mode::Weak(SWEEP_STRENGTHS.weak[0]),
            Mode::Weak(SWEEP_STRENGTHS.weak[1]),
            Mode::Weak(SWEEP_STRENGTHS.weak[2]),
            Mode::Stuck,
        ];
        let modes: &[Mode] = match fault {
            Fault::Actuator(_) if matches!(kind, Some(ActuatorKind::Position | ActuatorKind::Velocity | ActuatorKind::General)) => &servo,
            Fault::Actuator(_) if kind == Some(ActuatorKind::Dynamic) => &[Mode::Locked, Mode::Stuck],
            Fault::Sensor(_) => &[
                Mode::Zero,
                Mode::Stuck,
                Mode::Noisy(SWEEP_STRENGTHS.noisy[0]),
                Mode::Noisy(SWEEP_STRENGTHS.noisy[1]),
                Mode::Noisy(SWEEP_STRENGTHS.noisy[2]),
                Mode::Biased(SWEEP_STRENGTHS.bias[0]),
                Mode::Biased(SWEEP_STRENGTHS.bias[1]),
                Mode::Biased(SWEEP_STRENGTHS.bias[2]),
            ],
            Fault::Actuator(_) => &[
                Mode::Zero,
                Mode::Weak(SWEEP_STRENGTHS.weak[0]),
                Mode::Weak(SWEEP_STRENGTHS.weak[1]),
                Mode::Weak(SWEEP_STRENGTHS.weak[2]),
                Mode::Stuck,
            ],
        };
        // Only the modes the actuator has (a gripper's tendon: no locked joint, no force
        // scaling): the list above filtered by the one rule, `refused_mode`.
        let has = |mode: Mode| match fault {
            Fault::Actuator(a) => graph.actions.get(a).is_none_or(|x| refused_mode(x, mode).is_none()),
            Fault::Sensor(_) => true,
        };
        modes.iter().filter(|&&mode| has(mode)).map(|&mode| Injection { fault, mode, onset: 0 }).collect()
    }

    /// The mode's name as written after the component (`occluded`, `stuck`, `noisy=0.5`, …).
    pub fn mode_name(&self) -> String {
        self.mode.written(self.fault).to_string()
    }
}

pub use gnrel_runtime::fault::MAX_SPREADS;

pub use crate::written::MAX_ONSET;

/// An onset `--onset STEP`: at most [`MAX_ONSET`] (past every episode's length, so that an
/// onset never reached is measured, not refused, and every report gnrel writes reads back).
pub fn parse_onset(text: &str) -> std::result::Result<usize, String> {
    match text.parse::<usize>() {
        Ok(n) if n <= MAX_ONSET => Ok(n),
        Ok(_) => Err(format!("must be at most {MAX_ONSET}")),
        Err(e) => Err(e.to_string()),
    }
}

/// Parses `sensor:NAME[:MODE][@STEP]` / `actuator:NAME[:MODE][@STEP]` against `graph` (modes in
/// the module table; no mode is the thesis's: occluded, blocked; no `@STEP`: from the first
/// step).
pub fn parse(spec: &str, graph: &RobotGraph) -> Result<Injection, Error> {
    let bad = || Error::BadFaultSpec { spec: spec.to_owned() };
    // `@STEP` is the last '@' and digits only after it (names do not end so).
    let (body, onset) = match spec.rsplit_once('@') {
        Some((b, s)) if !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit()) => {
            (b, s.parse::<usize>().ok().filter(|&s| s <= MAX_ONSET).ok_or_else(bad)?)
        }
        Some(_) => return Err(bad()),
        None => (spec, 0),
    };
    let (kind, rest) = body.split_once(':').ok_or_else(bad)?;
    // Names may hold ':' themselves (the Fetch arm's `robot0:…`); a mode never does, so the
    // mode is what follows the last ':' unless the whole rest is a name.
    let named = |n: &str| match kind {
        "sensor" => graph.component(n).is_ok(),
        _ => graph.actuator(n).is_ok(),
    };
    let (name, mode) = match rest.rsplit_once(':') {
        Some((n, m)) if !named(rest) => (n, Some(m)),
        _ => (rest, None),
    };
    let fault = match kind {
        "sensor" => Fault::Sensor(graph.component(name)?),
        "actuator" => Fault::Actuator(graph.actuator(name)?),
        _ => return Err(bad()),
    };
    let mode = match (fault, mode) {
        (Fault::Actuator(_), None) => Injection::thesis(fault, graph).mode,
        (Fault::Sensor(_), None) => Mode::Zero,
        (_, Some(m)) => Mode::parse(fault, m).ok_or_else(bad)?,
    };
    admit(Injection { fault, mode, onset }, graph, spec)
}

/// `inj` if its actuator has its mode ([`Error::FaultModeRefused`] if not), `spec` its text.
pub(crate) fn admit(inj: Injection, graph: &RobotGraph, spec: &str) -> Result<Injection, Error> {
    if let Fault::Actuator(a) = inj.fault
        && let Some(action) = graph.actions.get(a)
        && let Some(why) = refused_mode(action, inj.mode)
    {
        return Err(Error::FaultModeRefused { spec: spec.to_owned(), actuator: action.actuator.clone(), kind: action.kind.name(), why });
    }
    Ok(inj)
}

/// Why `action`'s actuator has no `mode` (`None`: it has).
fn refused_mode(action: &ActionMap, mode: Mode) -> Option<&'static str> {
    use ActuatorKind as K;
    let joint = action.transmission == Transmission::Joint;
    if !joint && (matches!(mode, Mode::Locked | Mode::Limp) || matches!(mode, Mode::Weak(_)) && action.kind != K::Motor) {
        return Some(
            "it acts through a tendon or a site, so only its command's faults (stuck, and a motor's blocked and weak) are simulated",
        );
    }
    match (action.kind, mode) {
        (K::Position | K::Velocity | K::General | K::Dynamic, Mode::Zero) => {
            Some("blocked is a motor's control of 0; a servo's control is a target, so use limp (no force) or locked (the joint seized)")
        }
        (K::Dynamic, Mode::Weak(_) | Mode::Limp) => {
            Some("its force depends on its activation state, so only stuck and locked are simulated for it")
        }
        (K::TaskServo, Mode::Locked | Mode::Limp) => Some("the Fetch arm's joint servo takes blocked, weak and stuck"),
        _ => None,
    }
}

/// The fault `inj` acts on the simulation itself from step `t` (`None`: it acts on commands or
/// readings, or not yet): a locked joint (seized at its coordinate now, `qpos`), a weakened or
/// limp actuator of a kind whose force is its gain and bias.
fn physical(inj: Injection, graph: &RobotGraph, qpos: &[f64]) -> Option<crate::env::ActuatorFault> {
    let Fault::Actuator(a) = inj.fault else { return None };
    let action = graph.actions.get(a)?;
    let (qa, dof) = action.joint_adr;
    let u = action.index?;
    let servo = matches!(action.kind, ActuatorKind::Position | ActuatorKind::Velocity | ActuatorKind::General);
    match inj.mode {
        Mode::Locked => Some(crate::env::ActuatorFault::Locked { actuator: u, qpos: qa, dof, at: *qpos.get(qa)? }),
        Mode::Limp if action.kind == ActuatorKind::Motor || servo => {
            Some(crate::env::ActuatorFault::Force { actuator: u, qpos: qa, dof, k: 0.0 })
        }
        Mode::Weak(k) if servo => Some(crate::env::ActuatorFault::Force { actuator: u, qpos: qa, dof, k }),
        _ => None,
    }
}

impl FaultName {
    /// The name of `inj` on `graph`: the zero mode is not written.
    pub fn of(inj: Injection, graph: &RobotGraph) -> Self {
        let mode = (inj.mode != Mode::Zero).then(|| ModeName::of(inj.fault, inj.mode));
        FaultName { mode, onset: inj.onset, ..FaultName::target(inj.fault, graph) }
    }

    /// The fault, mode and onset it names on `graph`, refused as [`parse`]
    /// refuses a mode the actuator does not have.
    pub fn injection(&self, graph: &RobotGraph) -> Result<Injection, Error> {
        let fault = self.fault(graph)?;
        let mode = match &self.mode {
            None => Mode::Zero,
            Some(m) => m.mode().ok_or_else(|| Error::BadFaultSpec { spec: self.to_string() })?,
        };
        admit(Injection { fault, mode, onset: self.onset }, graph, &self.to_string())
    }
}

/// The written form of `inj` (`sensor:NAME`, `actuator:NAME:weak=0.5`, …, then `@STEP` after
/// a later onset; an index out of range is written as the index): [`crate::written::FaultName`].
pub fn describe(inj: Injection, graph: &RobotGraph) -> String {
    FaultName::of(inj, graph).to_string()
}

/// An environment with an optional fault: what the policy observes and what reaches the
/// actuators pass through the fault.
pub struct FaultyEnv {
    env: Env,
    injection: Option<Injection>,
    /// Each observation feature's nominal spread (for noisy and biased sensors).
    spread: Vec<f64>,
    noise: Pcg64,
    /// The sensors' values at the onset, the actuator's first command (stuck modes).
    held: Vec<f64>,
    /// Observation noise and delay of a domain shift (`crate::shift`).
    shift: Option<crate::shift::ObsShift>,
    /// The episode's step: the index of the next action (0 after a reset).
    t: usize,
}

impl FaultyEnv {
    /// Wraps `env` with no fault: everything passes through unchanged.
    pub fn nominal(env: Env) -> Self {
        FaultyEnv { env, injection: None, spread: Vec::new(), noise: Pcg64::seed_from_u64(0), held: Vec::new(), shift: None, t: 0 }
    }

    /// The same environment with the observation changes of a domain shift (`crate::shift`):
    /// noise of `factors.obs_noise` × each feature's nominal spread `unit` (refused without
    /// one of the robot's width when there is noise), and the one-step delay. The sensors read
    /// the noisy value; a sensor fault then acts on that reading, and the delay on what the
    /// policy receives.
    pub fn shifted(mut self, factors: &crate::shift::Factors, unit: Option<Vec<f64>>) -> Result<Self, Error> {
        if !factors.observational() {
            return Ok(self);
        }
        let obs = self.env.graph().obs.len();
        let unit = match unit {
            Some(u) if u.len() == obs && u.iter().all(|x| x.is_finite() && *x >= 0.0) => u,
            _ if factors.obs_noise == 0.0 => vec![0.0; obs],
            given => {
                return Err(Error::MissingSpread { fault: "obs-noise shift".into(), features: obs, given: given.map_or(0, |s| s.len()) });
            }
        };
        self.shift = Some(crate::shift::ObsShift::new(factors, unit));
        Ok(self)
    }
    /// Wraps `env` with `injection` (none: [`FaultyEnv::nominal`]). Noisy and biased sensors are
    /// in units of each observation feature's nominal spread (its standard deviation over
    /// fault-free episodes, one per feature): they are refused without it
    /// ([`Error::MissingSpread`]); other modes ignore it.
    pub fn new(env: Env, injection: Option<Injection>, spread: Option<Vec<f64>>) -> Result<Self, Error> {
        let mut faulty = FaultyEnv::nominal(env);
        if let Some(inj) = injection.filter(Injection::needs_spread) {
            let obs = faulty.env.graph().obs.len();
            match spread {
                Some(s) if s.len() == obs && s.iter().all(|x| x.is_finite() && *x >= 0.0) => faulty.spread = s,
                given => {
                    return Err(Error::MissingSpread {
                        fault: describe(inj, faulty.env.graph()),
                        features: obs,
                        given: given.map_or(0, |s| s.len()),
                    });
                }
            }
        }
        faulty.injection = injection;
        Ok(faulty)
    }
    /// The wrapped environment (true state, unfaulted).
    pub fn inner(&self) -> &Env {
        &self.env
    }
    /// Seeds the next reset's noise and the sensor noise.
    pub fn reseed(&mut self, seed: u64) {
        self.env.reseed(seed);
        self.noise = Pcg64::seed_from_u64(seed ^ 0x5EED_0F5E_450B_5E00);
        if let Some(s) = self.shift.as_mut() {
            s.reseed(seed);
        }
    }
    /// The injected fault.
    pub fn injection(&self) -> Option<Injection> {
        self.injection
    }
    /// The episode's step: the index of the next action (0 after a reset).
    pub fn t(&self) -> usize {
        self.t
    }
    /// Whether the fault acts at step `t` (none: never).
    pub fn active_at(&self, t: usize) -> bool {
        self.injection.is_some_and(|i| t >= i.onset)
    }
    /// Passes the observation of step `t` through a sensor fault.
    fn observe(&mut self, obs: &mut [f64], t: usize) {
        let Some(Injection { fault: Fault::Sensor(c), mode, onset }) = self.injection else { return };
        if t < onset {
            return;
        }
        let Some(component) = self.env.graph().components.get(c) else { return };
        if t == onset && mode == Mode::Stuck {
            self.held = component.obs.iter().map(|&i| obs[i]).collect();
        }
        for (k, &i) in component.obs.iter().enumerate() {
            let spread = self.spread.get(i).copied().unwrap_or(0.0);
            let held = self.held.get(k).copied().unwrap_or(0.0);
            obs[i] = faulted_feature(mode, obs[i], spread, held, &mut self.noise);
        }
    }
    /// Resets; returns the (possibly faulted) observation.
    pub fn reset(&mut self) -> Vec<f64> {
        let mut obs = self.env.reset();
        self.held.clear();
        self.t = 0;
        if let Some(s) = self.shift.as_mut() {
            s.read(&mut obs);
        }
        self.observe(&mut obs, 0);
        if let Some(s) = self.shift.as_mut() {
            s.deliver(&mut obs, true);
        }
        obs
    }
    /// Steps with the commanded `action`; returns the step with the (possibly faulted)
    /// observation and the control actually applied.
    pub fn step(&mut self, action: &[f64]) -> Result<(Step, Vec<f64>), Error> {
        let mut applied = action.to_vec();
        let t = self.t;
        let acts_on_sim = self.injection.filter(|i| t >= i.onset).and_then(|i| physical(i, self.env.graph(), self.env.qpos()));
        if let Some(fault) = acts_on_sim {
            // Set once, at the onset: a locked joint seizes where it is then.
            if self.env.actuator_fault().is_none() {
                self.env.set_actuator_fault(Some(fault));
            }
        } else if let Some(Injection { fault: Fault::Actuator(a), mode, onset }) = self.injection
            && t >= onset
            && let Some(x) = applied.get_mut(a)
        {
            // The command of the onset step is held from then on (stuck).
            if mode == Mode::Stuck && self.held.is_empty() {
                self.held.push(*x);
            }
            *x = faulted_command(mode, *x, self.held.first().copied().unwrap_or(*x));
        }
        let mut step = self.env.step(&applied)?;
        if let Some(s) = self.shift.as_mut() {
            s.read(&mut step.obs);
        }
        self.t = t + 1;
        self.observe(&mut step.obs, t + 1);
        if let Some(s) = self.shift.as_mut() {
            s.deliver(&mut step.obs, false);
        }
        Ok((step, applied))
    }
}
