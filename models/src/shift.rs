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
//!
//! K is in \[0.1, 10\] (1: unchanged), S in \[0, 10\]. The model is changed once, before the
//! environment's set-up, and MuJoCo's derived constants are recomputed (`mj_setConst`).
use crate::error::Error;
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// A domain shift, as written (module table).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
}

/// Every change a shift makes, resolved (a random combination drawn).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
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
}

impl Factors {
    /// No change.
    pub const NONE: Factors = Factors { mass: 1.0, friction: 1.0, actuator: 1.0, damping: 1.0, obs_noise: 0.0, obs_delay: false };

    /// Whether the simulation itself changes.
    pub fn physical(&self) -> bool {
        self.mass != 1.0 || self.friction != 1.0 || self.actuator != 1.0 || self.damping != 1.0
    }

    /// Applies the physical changes to `model`; `motors`: scale actuator gears (the
    /// locomotion robots' motors; the Fetch arm scales its servo instead).
    pub fn apply(&self, model: &mut MjModel, motors: bool) {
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
    }
}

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
        if spec == "obs-delay" {
            return Ok(Shift::ObsDelay);
        }
        let (kind, value) = spec.split_once('=').ok_or_else(|| bad("expected KIND=VALUE or obs-delay"))?;
        if kind == "random" {
            return value.parse::<u64>().map(Shift::Random).map_err(|_| bad("random=SEED needs an unsigned integer seed"));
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
            _ => Err(bad("unknown kind: mass, friction, actuator, damping, obs-noise, obs-delay or random")),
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
        }
    }

    /// Its strength as a fault table records it (the factor, σ, 1 for the delay, the seed).
    pub fn strength(&self) -> f64 {
        match *self {
            Shift::Mass(k) | Shift::Friction(k) | Shift::Actuator(k) | Shift::Damping(k) | Shift::ObsNoise(k) => k,
            Shift::ObsDelay => 1.0,
            Shift::Random(seed) => seed as f64,
        }
    }

    /// Every change it makes (a random combination drawn from its seed).
    pub fn factors(&self) -> Factors {
        let f = Factors::NONE;
        match *self {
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
                }
            }
        }
    }
}

/// What the policy's observation goes through under a shift: noise, then the delay.
#[derive(Clone, Debug)]
pub(crate) struct ObsShift {
    noise: f64,
    delay: bool,
    /// Each feature's nominal spread (the noise's unit).
    unit: Vec<f64>,
    rng: Pcg64,
    last: Option<Vec<f64>>,
}

impl ObsShift {
    pub(crate) fn new(f: &Factors, unit: Vec<f64>) -> Self {
        ObsShift { noise: f.obs_noise, delay: f.obs_delay, unit, rng: Pcg64::seed_from_u64(0), last: None }
    }
    pub(crate) fn reseed(&mut self, seed: u64) {
        self.rng = Pcg64::seed_from_u64(seed ^ 0x0B5E_4DE1_A7ED_0015);
        self.last = None;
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
    /// What the policy receives of this step's `obs` (the last step's with the delay).
    pub(crate) fn deliver(&mut self, obs: &mut Vec<f64>, reset: bool) {
        if !self.delay {
            return;
        }
        if reset {
            self.last = Some(obs.clone());
            return;
        }
        if let Some(last) = self.last.as_mut() {
            std::mem::swap(last, obs);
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
        for bad in ["mass", "mass=0", "mass=11", "mass=NaN", "obs-noise=-1", "random=-1", "gravity=2", "obs-delay=2", ""] {
            assert!(Shift::parse(bad).is_err(), "{bad}");
        }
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
