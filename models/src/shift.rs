//! Domain shift: the robot a policy runs on is not the one it was trained and measured on.
//! `gnrel faults --shift SPEC` sweeps every fault on a changed robot, so that what the fault
//! table (measured on the simulation as built) gets wrong under the ways real robots differ can
//! be measured.
//!
//! | written | what changes | [`Shift::code`] |
//! |---|---|---|
//! | `mass=K` | every body's mass and inertia × K | 1 |
//! | `friction=K` | every geom's sliding friction × K | 2 |
//! | `actuator=K` | actuator strength × K (locomotion: each motor's gear; the Fetch arm: its joint servo's gain and torque limit) | 3 |
//! | `damping=K` | every joint's damping × K | 4 |
//! | `obs-noise=S` | every observation feature plus N(0, (S × its nominal spread)²), fresh every step, before any sensor fault | 5 |
//! | `obs-delay` | the policy sees the previous step's observation (one-step delay; the first step sees the reset's) | 6 |
//! | `random=SEED` | a combination drawn from SEED: mass × U(0.8, 1.25), friction × U(0.7, 1.3), actuator × U(0.8, 1.1), damping × U(0.5, 2), obs-noise U(0, 0.1), obs-delay with probability ½ | 7 |
//! | `slope=DEG` | gravity tilted by DEG degrees about the world's y axis, towards −x for DEG > 0: an uphill for a robot that walks along +x, a tilted base for an arm | 8 |
//! | `gravity=K` | the size of gravity × K | 9 |
//! | `payload=KG` or `payload=KG@BODY` | KG kilograms added at the centre of mass of BODY (default: the first body under the world, the trunk or base), its inertia about that point unchanged | 10 |
//! | `joint-friction=F` | every hinge and slide joint gets F more dry friction (`frictionloss`, N·m or N) | 11 |
//! | `latency=N` | the policy sees the observation of N steps before (`latency=1` is `obs-delay`) | 12 |
//! | `dropout=P` | each feature of each step's observation is lost with probability P and reads its last delivered value | 13 |
//! | `A+B+…` | the changes of every spec at once (each kind at most once; not `random`) | 14 |
//!
//! K is in \[0.1, 10\] (1: unchanged), S in \[0, 10\], DEG in \[−45, 45\], KG in (0, 1000\],
//! F in \[0, 1000\], N in 1..=20, P in \[0, 1). The model is changed once, before the
//! environment's set-up, and MuJoCo's derived constants are recomputed (`mj_setConst`).
use crate::error::Error;
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// A domain shift, as written (module table).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case", tag = "kind", content = "value")]
pub enum Shift {
    /// Body masses and inertias × k.
    Mass(f64),
    /// Sliding friction × k.
    Friction(f64),
    /// Actuator strength × k.
    Actuator(f64),
    /// Joint damping × k.
    Damping(f64),
    /// Observation noise σ (nominal spreads).
    ObsNoise(f64),
    /// One-step observation delay.
    ObsDelay,
    /// A random combination from a seed.
    Random(u64),
    /// Gravity tilted by this many degrees about y (towards −x when positive).
    Slope(f64),
    /// Gravity's size × k.
    Gravity(f64),
    /// Kilograms added at a body's centre of mass (none: the first body under the world).
    Payload(f64, Option<String>),
    /// Dry friction added to every hinge and slide joint.
    JointFriction(f64),
    /// The observation of this many steps before.
    Latency(u32),
    /// Each feature lost with this probability per step.
    Dropout(f64),
    /// Several changes at once.
    Combined(Vec<Shift>),
}

/// Every change a shift makes, resolved (a random combination drawn). The kinds after
/// `obs_delay` are written in reports only when they change something, so that the reports of
/// the first seven kinds read as they did.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Factors {
    /// Mass and inertia factor.
    pub mass: f64,
    /// Sliding friction factor.
    pub friction: f64,
    /// Actuator strength factor.
    pub actuator: f64,
    /// Joint damping factor.
    pub damping: f64,
    /// Observation noise σ in nominal spreads.
    pub obs_noise: f64,
    /// One-step observation delay.
    pub obs_delay: bool,
    /// Gravity's tilt about y in degrees.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub slope: f64,
    /// Gravity's size factor.
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub gravity: f64,
    /// Kilograms added, and where (none: the first body under the world).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub payload: f64,
    /// The payload's body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub payload_body: Option<String>,
    /// Dry friction added to every hinge and slide joint.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub joint_friction: f64,
    /// Steps of observation delay (`latency=N`); the delay is the larger of this and `obs_delay`'s one.
    #[serde(default, skip_serializing_if = "is_zero_u32")]
    pub latency: u32,
    /// Probability that a feature is lost in a step.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub dropout: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}
fn is_one(x: &f64) -> bool {
    *x == 1.0
}
fn is_zero_u32(x: &u32) -> bool {
    *x == 0
}
fn one() -> f64 {
    1.0
}

impl Factors {
    /// No change.
    pub const NONE: Factors = Factors {
        mass: 1.0,
        friction: 1.0,
        actuator: 1.0,
        damping: 1.0,
        obs_noise: 0.0,
        obs_delay: false,
        slope: 0.0,
        gravity: 1.0,
        payload: 0.0,
        payload_body: None,
        joint_friction: 0.0,
        latency: 0,
        dropout: 0.0,
    };

    /// Whether the simulation itself changes.
    pub fn physical(&self) -> bool {
        self.mass != 1.0
            || self.friction != 1.0
            || self.actuator != 1.0
            || self.damping != 1.0
            || self.slope != 0.0
            || self.gravity != 1.0
            || self.payload != 0.0
            || self.joint_friction != 0.0
    }

    /// Whether what the policy is given changes (noise, delay, dropout).
    pub fn observational(&self) -> bool {
        self.obs_noise != 0.0 || self.delay() > 0 || self.dropout != 0.0
    }

    /// Steps of observation delay.
    pub fn delay(&self) -> usize {
        (self.latency as usize).max(usize::from(self.obs_delay))
    }

    /// Applies the physical changes to `model`; `motors`: scale actuator gears (the
    /// locomotion robots' motors; the Fetch arm scales its servo instead). Refuses a payload
    /// on a body the model does not have.
    pub fn apply(&self, model: &mut MjModel, motors: bool) -> Result<(), Error> {
        if self.payload != 0.0 {
            let body = match &self.payload_body {
                None if model.ffi().nbody > 1 => 1,
                None => return Err(shift_refused(&format!("payload={}", self.payload), "the model has no body under the world")),
                Some(name) => match model.name_to_id(MjtObjBase::mjOBJ_BODY, name) {
                    Some(b) if b > 0 => b,
                    _ => {
                        let spec = format!("payload={}@{name}", self.payload);
                        return Err(shift_refused(&spec, &format!("the model has no body '{name}' (the world cannot carry one)")));
                    }
                },
            };
            model.body_mass_mut()[body] += self.payload;
        }
        if self.slope != 0.0 || self.gravity != 1.0 {
            let g = model.opt().gravity;
            let size = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt() * self.gravity;
            let tilt = self.slope.to_radians();
            model.opt_mut().gravity = [-size * tilt.sin(), 0.0, -size * tilt.cos()];
        }
        if self.joint_friction != 0.0 {
            let hinge_or_slide: Vec<bool> =
                model.jnt_type().iter().map(|t| matches!(t, MjtJoint::mjJNT_HINGE | MjtJoint::mjJNT_SLIDE)).collect();
            let joints: Vec<i32> = model.dof_jntid().to_vec();
            for (f, j) in model.dof_frictionloss_mut().iter_mut().zip(joints) {
                if usize::try_from(j).ok().and_then(|j| hinge_or_slide.get(j).copied()).unwrap_or(false) {
                    *f += self.joint_friction;
                }
            }
        }
        if self.mass != 1.0 {
            // Body 0 is the world.
            for m in model.body_mass_mut().iter_mut().skip(1) {
                *m *= self.mass;
            }
            for i in model.body_inertia_mut().iter_mut().skip(1) {
                i.iter_mut().for_each(|x| *x *= self.mass);
            }
        }
        if self.friction != 1.0 {
            for f in model.geom_friction_mut() {
                f[0] *= self.friction;
            }
        }
        if self.damping != 1.0 {
            for d in model.dof_damping_mut() {
                *d *= self.damping;
            }
        }
        if motors && self.actuator != 1.0 {
            for g in model.actuator_gear_mut() {
                g[0] *= self.actuator;
            }
        }
        if self.physical() {
            let mut data = MjData::new(&mut *model);
            data.set_const();
        }
        Ok(())
    }

    /// Adds `other`'s changes to these (factors multiply, additions add, delays take the larger).
    fn with(mut self, other: &Factors) -> Factors {
        self.mass *= other.mass;
        self.friction *= other.friction;
        self.actuator *= other.actuator;
        self.damping *= other.damping;
        self.obs_noise += other.obs_noise;
        self.obs_delay |= other.obs_delay;
        self.slope += other.slope;
        self.gravity *= other.gravity;
        self.payload += other.payload;
        if other.payload_body.is_some() {
            self.payload_body.clone_from(&other.payload_body);
        }
        self.joint_friction += other.joint_friction;
        self.latency = self.latency.max(other.latency);
        self.dropout = 1.0 - (1.0 - self.dropout) * (1.0 - other.dropout);
        self
    }
}

fn shift_refused(spec: &str, why: &str) -> Error {
    Error::BadShiftSpec { spec: spec.to_owned(), why: why.to_owned() }
}

/// The longest observation delay, in steps.
pub const MAX_LATENCY: u32 = 20;
/// The bounds of a factor and of the noise σ.
const FACTOR: std::ops::RangeInclusive<f64> = 0.1..=10.0;
const NOISE: std::ops::RangeInclusive<f64> = 0.0..=10.0;

impl Shift {
    /// Comma-separated specs of the module table (`gnrel detect --shifts`), or `none`.
    pub fn parse_list(specs: &str) -> Result<Vec<Shift>, Error> {
        match specs.trim() {
            "none" => Ok(Vec::new()),
            list => list.split(',').map(|s| Shift::parse(s.trim())).collect(),
        }
    }

    /// Parses a spec of the module table.
    pub fn parse(spec: &str) -> Result<Shift, Error> {
        let bad = |why: &str| Error::BadShiftSpec { spec: spec.to_owned(), why: why.to_owned() };
        if spec.contains('+') {
            let parts = spec.split('+').map(|p| Shift::parse(p.trim())).collect::<Result<Vec<_>, _>>()?;
            let mut codes: Vec<u16> = parts.iter().map(Shift::code).collect();
            if parts.iter().any(|p| matches!(p, Shift::Random(_))) {
                return Err(bad("random=SEED is a combination already: it does not combine"));
            }
            codes.sort_unstable();
            if codes.windows(2).any(|w| w[0] == w[1]) {
                return Err(bad("each kind at most once in a combination"));
            }
            return Ok(Shift::Combined(parts));
        }
        if spec == "obs-delay" {
            return Ok(Shift::ObsDelay);
        }
        let (kind, value) = spec.split_once('=').ok_or_else(|| bad("expected KIND=VALUE or obs-delay"))?;
        if kind == "random" {
            return value.parse::<u64>().map(Shift::Random).map_err(|_| bad("random=SEED needs an unsigned integer seed"));
        }
        if kind == "latency" {
            return match value.parse::<u32>() {
                Ok(n) if (1..=MAX_LATENCY).contains(&n) => Ok(Shift::Latency(n)),
                _ => Err(bad("latency=N needs a whole number of steps in 1..=20")),
            };
        }
        if kind == "payload" {
            let (kg, body) = match value.split_once('@') {
                Some((kg, body)) if !body.is_empty() => (kg, Some(body.to_owned())),
                Some(_) => return Err(bad("payload=KG@BODY needs a body name after @")),
                None => (value, None),
            };
            return match kg.parse::<f64>() {
                Ok(kg) if kg > 0.0 && kg <= 1000.0 => Ok(Shift::Payload(kg, body)),
                _ => Err(bad("a payload must be in (0, 1000] kg")),
            };
        }
        let v: f64 = value.parse().map_err(|_| bad("not a number"))?;
        let factor = |make: fn(f64) -> Shift| {
            if FACTOR.contains(&v) { Ok(make(v)) } else { Err(bad("a factor must be in 0.1..=10")) }
        };
        match kind {
            "mass" => factor(Shift::Mass),
            "friction" => factor(Shift::Friction),
            "actuator" => factor(Shift::Actuator),
            "damping" => factor(Shift::Damping),
            "obs-noise" if NOISE.contains(&v) => Ok(Shift::ObsNoise(v)),
            "obs-noise" => Err(bad("the noise σ must be in 0..=10 nominal spreads")),
            "slope" if (-45.0..=45.0).contains(&v) => Ok(Shift::Slope(v)),
            "slope" => Err(bad("a slope must be in -45..=45 degrees")),
            "gravity" => factor(Shift::Gravity),
            "joint-friction" if (0.0..=1000.0).contains(&v) => Ok(Shift::JointFriction(v)),
            "joint-friction" => Err(bad("joint friction must be in 0..=1000")),
            "dropout" if (0.0..1.0).contains(&v) => Ok(Shift::Dropout(v)),
            "dropout" => Err(bad("a dropout probability must be in [0, 1)")),
            _ => Err(bad(
                "unknown kind: mass, friction, actuator, damping, obs-noise, obs-delay, random, slope, gravity, payload, joint-friction, latency or dropout",
            )),
        }
    }

    /// The spec as written.
    pub fn name(&self) -> String {
        match *self {
            Shift::Mass(k) => format!("mass={k}"),
            Shift::Friction(k) => format!("friction={k}"),
            Shift::Actuator(k) => format!("actuator={k}"),
            Shift::Damping(k) => format!("damping={k}"),
            Shift::ObsNoise(s) => format!("obs-noise={s}"),
            Shift::ObsDelay => "obs-delay".into(),
            Shift::Random(seed) => format!("random={seed}"),
            Shift::Slope(d) => format!("slope={d}"),
            Shift::Gravity(k) => format!("gravity={k}"),
            Shift::Payload(kg, None) => format!("payload={kg}"),
            Shift::Payload(kg, Some(ref body)) => format!("payload={kg}@{body}"),
            Shift::JointFriction(f) => format!("joint-friction={f}"),
            Shift::Latency(n) => format!("latency={n}"),
            Shift::Dropout(p) => format!("dropout={p}"),
            Shift::Combined(ref parts) => parts.iter().map(Shift::name).collect::<Vec<_>>().join("+"),
        }
    }

    /// The kind's code in a fault table's conditions (module table; 0 is no shift).
    pub fn code(&self) -> u16 {
        match self {
            Shift::Mass(_) => 1,
            Shift::Friction(_) => 2,
            Shift::Actuator(_) => 3,
            Shift::Damping(_) => 4,
            Shift::ObsNoise(_) => 5,
            Shift::ObsDelay => 6,
            Shift::Random(_) => 7,
            Shift::Slope(_) => 8,
            Shift::Gravity(_) => 9,
            Shift::Payload(..) => 10,
            Shift::JointFriction(_) => 11,
            Shift::Latency(_) => 12,
            Shift::Dropout(_) => 13,
            Shift::Combined(_) => 14,
        }
    }

    /// Its strength as a fault table records it (the factor, σ, 1 for the delay, the seed, the
    /// degrees, kilograms, friction, steps or probability; 0 for a combination).
    pub fn strength(&self) -> f64 {
        match *self {
            Shift::Mass(k) | Shift::Friction(k) | Shift::Actuator(k) | Shift::Damping(k) | Shift::ObsNoise(k) => k,
            Shift::ObsDelay => 1.0,
            Shift::Random(seed) => seed as f64,
            Shift::Slope(x) | Shift::Gravity(x) | Shift::Payload(x, _) | Shift::JointFriction(x) | Shift::Dropout(x) => x,
            Shift::Latency(n) => f64::from(n),
            Shift::Combined(_) => 0.0,
        }
    }

    /// Every change it makes (a random combination drawn from its seed).
    pub fn factors(&self) -> Factors {
        let f = Factors::NONE;
        match *self {
            Shift::Slope(slope) => Factors { slope, ..f },
            Shift::Gravity(gravity) => Factors { gravity, ..f },
            Shift::Payload(payload, ref body) => Factors { payload, payload_body: body.clone(), ..f },
            Shift::JointFriction(joint_friction) => Factors { joint_friction, ..f },
            Shift::Latency(latency) => Factors { latency, ..f },
            Shift::Dropout(dropout) => Factors { dropout, ..f },
            Shift::Combined(ref parts) => parts.iter().fold(f, |acc, p| acc.with(&p.factors())),
            Shift::Mass(mass) => Factors { mass, ..f },
            Shift::Friction(friction) => Factors { friction, ..f },
            Shift::Actuator(actuator) => Factors { actuator, ..f },
            Shift::Damping(damping) => Factors { damping, ..f },
            Shift::ObsNoise(obs_noise) => Factors { obs_noise, ..f },
            Shift::ObsDelay => Factors { obs_delay: true, ..f },
            Shift::Random(seed) => {
                let mut rng = Pcg64::seed_from_u64(seed ^ 0x5817_F7ED_0C0B_1A7E);
                Factors {
                    mass: rng.random_range(0.8..1.25),
                    friction: rng.random_range(0.7..1.3),
                    actuator: rng.random_range(0.8..1.1),
                    damping: rng.random_range(0.5..2.0),
                    obs_noise: rng.random_range(0.0..0.1),
                    obs_delay: rng.random_bool(0.5),
                    ..f
                }
            }
        }
    }
}

/// What the policy's observation goes through under a shift: noise, then the delay, then the
/// dropout.
#[derive(Clone, Debug)]
pub(crate) struct ObsShift {
    noise: f64,
    delay: usize,
    dropout: f64,
    /// Each feature's nominal spread (the noise's unit).
    unit: Vec<f64>,
    rng: Pcg64,
    /// The dropout's draws (its own stream, so that the noise is the same with or without it).
    lost: Pcg64,
    /// The observations still to be delivered, oldest first.
    queue: std::collections::VecDeque<Vec<f64>>,
    /// What the policy was last given (a lost feature reads it).
    delivered: Vec<f64>,
}

impl ObsShift {
    pub(crate) fn new(f: &Factors, unit: Vec<f64>) -> Self {
        ObsShift {
            noise: f.obs_noise,
            delay: f.delay(),
            dropout: f.dropout,
            unit,
            rng: Pcg64::seed_from_u64(0),
            lost: Pcg64::seed_from_u64(0),
            queue: std::collections::VecDeque::new(),
            delivered: Vec::new(),
        }
    }
    pub(crate) fn reseed(&mut self, seed: u64) {
        self.rng = Pcg64::seed_from_u64(seed ^ 0x0B5E_4DE1_A7ED_0015);
        self.lost = Pcg64::seed_from_u64(seed ^ 0xD809_0C7A_11E5_0A3D);
        self.queue.clear();
        self.delivered.clear();
    }
    /// The sensors' reading of the true `obs` (noise added in place).
    pub(crate) fn read(&mut self, obs: &mut [f64]) {
        if self.noise > 0.0 {
            for (x, u) in obs.iter_mut().zip(&self.unit) {
                let n: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut self.rng);
                *x += self.noise * u * n;
            }
        }
    }
    /// What the policy receives of this step's `obs`: the one of `delay` steps before (the
    /// reset's until there is one), each feature lost with the dropout's probability (its last
    /// delivered value; the reset's observation is delivered whole).
    pub(crate) fn deliver(&mut self, obs: &mut Vec<f64>, reset: bool) {
        if self.delay > 0 {
            if reset {
                self.queue.clear();
                self.queue.extend(std::iter::repeat_n(obs.clone(), self.delay));
            } else {
                self.queue.push_back(std::mem::take(obs));
                *obs = self.queue.pop_front().unwrap_or_default();
            }
        }
        if self.dropout > 0.0 {
            if !reset && self.delivered.len() == obs.len() {
                for (x, last) in obs.iter_mut().zip(&self.delivered) {
                    if self.lost.random_bool(self.dropout) {
                        *x = *last;
                    }
                }
            }
            self.delivered.clone_from(obs);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_and_name_themselves() {
        for s in ["mass=1.25", "friction=0.7", "actuator=0.8", "damping=2", "obs-noise=0.1", "obs-delay", "random=7"] {
            assert_eq!(Shift::parse(s).expect(s).name(), s);
        }
        for s in ["slope=5", "slope=-10", "gravity=0.9", "payload=3", "payload=2.5@trunk", "joint-friction=0.5", "latency=3", "dropout=0.2"]
        {
            assert_eq!(Shift::parse(s).expect(s).name(), s);
        }
        assert_eq!(Shift::parse("mass=1.2+slope=5").expect("combination").name(), "mass=1.2+slope=5");
        for bad in [
            "mass",
            "mass=0",
            "mass=11",
            "mass=NaN",
            "obs-noise=-1",
            "random=-1",
            "gravity=20",
            "obs-delay=2",
            "",
            "slope=60",
            "payload=0",
            "payload=2@",
            "payload=-1",
            "latency=0",
            "latency=21",
            "latency=1.5",
            "dropout=1",
            "dropout=-0.1",
            "joint-friction=-1",
            "mass=1.2+mass=1.1",
            "mass=1.2+random=3",
            "mass=1.2+",
        ] {
            assert!(Shift::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_combination_adds_its_parts_changes() {
        let f = Shift::parse("mass=1.2+slope=5+payload=2@torso+latency=3+obs-delay+dropout=0.5").expect("combination").factors();
        assert_eq!((f.mass, f.slope, f.payload, f.payload_body.as_deref(), f.delay(), f.dropout), (1.2, 5.0, 2.0, Some("torso"), 3, 0.5));
        assert!(f.physical() && f.observational());
        assert!(!Shift::Latency(2).factors().physical() && Shift::Latency(2).factors().observational());
    }

    #[test]
    fn a_delay_of_n_steps_delivers_the_observation_of_n_steps_before_and_dropout_holds_the_last() {
        let mut s = ObsShift::new(&Shift::Latency(2).factors(), vec![0.0]);
        s.reseed(1);
        let mut o = vec![0.0];
        s.deliver(&mut o, true);
        assert_eq!(o, [0.0]);
        let got: Vec<f64> = (1..6)
            .map(|t| {
                let mut o = vec![t as f64];
                s.deliver(&mut o, false);
                o[0]
            })
            .collect();
        assert_eq!(got, [0.0, 0.0, 1.0, 2.0, 3.0]);
        let mut d = ObsShift::new(&Shift::Dropout(0.5).factors(), vec![0.0; 64]);
        d.reseed(3);
        let mut o = vec![-1.0; 64];
        d.deliver(&mut o, true);
        let mut o: Vec<f64> = (0..64).map(f64::from).collect();
        d.deliver(&mut o, false);
        let lost = o.iter().filter(|x| **x == -1.0).count();
        assert!((16..=48).contains(&lost), "{lost} of 64 lost at p = 0.5");
        assert!(o.iter().enumerate().all(|(i, x)| *x == -1.0 || *x == i as f64));
    }

    #[test]
    fn a_random_shift_is_its_seed_within_the_documented_ranges() {
        let a = Shift::Random(3).factors();
        assert_eq!(a, Shift::Random(3).factors());
        assert_ne!(a, Shift::Random(4).factors());
        for seed in 0..200 {
            let f = Shift::Random(seed).factors();
            assert!((0.8..1.25).contains(&f.mass) && (0.7..1.3).contains(&f.friction) && (0.8..1.1).contains(&f.actuator));
            assert!((0.5..2.0).contains(&f.damping) && (0.0..0.1).contains(&f.obs_noise));
        }
    }
}
