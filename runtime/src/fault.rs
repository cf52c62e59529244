//! The fault vocabulary of gnrel, defined once: [`Fault`] (which component: a sensor group or an
//! actuator, by index) and [`Mode`] (how it fails, with its strength). The runtime's assessment,
//! fault table and detector, and the host's fault injection, reports and study driver all speak
//! it.
use crate::error::RunError;

/// A component fault, by index: the one fault type of gnrel (the host's fault injection in
/// `gnrel_models::fault` applies the same values). A robot that reports faults by name
/// resolves them with [`crate::Policy::sensor_fault`] and [`crate::Policy::actuator_fault`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Fault {
    /// Component `.0`'s sensors are lost.
    Sensor(usize),
    /// Action element `.0`'s actuator is blocked.
    Actuator(usize),
}

/// How a faulted component fails (the host's fault injection, `gnrel_models::fault`, applies
/// the same modes; the strengths are the units it uses: σ and b in the feature's nominal
/// spread, k a gain).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum Mode {
    /// Sensors read 0 (occluded); actuator control 0 (blocked).
    Zero,
    /// Sensors hold their value at the onset; the actuator holds its first command.
    Stuck,
    /// Sensors only: plus N(0, (σ · spread)²).
    Noisy(f64),
    /// Sensors only: plus b · spread.
    Biased(f64),
    /// Actuators only: the force it can give × k (a motor: its control × k; a servo: its gain
    /// and bias × k).
    Weak(f64),
    /// Actuators only: the joint seized where it was at the onset (velocity 0).
    Locked,
    /// Actuators only: no force at all (a power loss; a servo's gain and bias gone).
    Limp,
}

impl Mode {
    /// The strength of a parametrised mode (σ of noisy, b of biased, k of weak); `None` for
    /// zero and stuck.
    pub fn strength(self) -> Option<f64> {
        match self {
            Mode::Noisy(x) | Mode::Biased(x) | Mode::Weak(x) => Some(x),
            Mode::Zero | Mode::Stuck | Mode::Locked | Mode::Limp => None,
        }
    }

    /// The expected size of this mode's perturbation relative to the signal's (module docs):
    /// 1, √2, σ, |b|·√(π/2), 1 − k; locked √2 (as stuck), limp 1 (as zero). [`RunError::BadMode`] for a mode of the other kind than
    /// `fault`'s, a non-finite or negative σ, a non-finite b, or k outside \[0, 1\].
    pub fn weight(self, fault: Fault) -> Result<f32, RunError> {
        const SQRT_HALF_PI: f64 = 1.253_314_137_315_500_3;
        let w = match (fault, self) {
            (_, Mode::Zero) => 1.0,
            (_, Mode::Stuck) => core::f64::consts::SQRT_2,
            (Fault::Actuator(_), Mode::Locked) => core::f64::consts::SQRT_2,
            (Fault::Actuator(_), Mode::Limp) => 1.0,
            (Fault::Sensor(_), Mode::Noisy(sigma)) if sigma.is_finite() && sigma >= 0.0 => sigma,
            (Fault::Sensor(_), Mode::Biased(b)) if b.is_finite() => b.abs() * SQRT_HALF_PI,
            (Fault::Actuator(_), Mode::Weak(k)) if (0.0..=1.0).contains(&k) => 1.0 - k,
            _ => return Err(RunError::BadMode),
        };
        Ok(w as f32)
    }
}

/// The largest noise σ and bias |b| a mode may have, in nominal spreads: a hundred times a
/// feature's spread already reads as nonsense to any policy, and larger values only make the
/// simulation diverge (a bias of 1e300 did, after a whole sweep's set-up).
pub const MAX_SPREADS: f64 = 100.0;

impl Mode {
    /// The mode's name as written after a component of `fault`'s kind, without its strength:
    /// `occluded` (a sensor's zero), `blocked` (an actuator's), `stuck`, `noisy`, `bias`,
    /// `weak`, `locked`, `limp`.
    pub fn family(self, fault: Fault) -> &'static str {
        match (fault, self) {
            (Fault::Sensor(_), Mode::Zero) => "occluded",
            (Fault::Actuator(_), Mode::Zero) => "blocked",
            (_, Mode::Stuck) => "stuck",
            (_, Mode::Noisy(_)) => "noisy",
            (_, Mode::Biased(_)) => "bias",
            (_, Mode::Weak(_)) => "weak",
            (_, Mode::Locked) => "locked",
            (_, Mode::Limp) => "limp",
        }
    }

    /// The mode as written after a component of `fault`'s kind ([`core::fmt::Display`]): its
    /// [`Mode::family`], then `=STRENGTH` for a parametrised mode (`noisy=0.5`; a precision,
    /// `{:.2}`, applies to the strength). [`Mode::parse`] reads it back.
    pub fn written(self, fault: Fault) -> Written {
        Written { fault, mode: self }
    }

    /// The mode a fault of `fault`'s kind is written with ([`Mode::written`]): `occluded`,
    /// `noisy=S` (S in \[0, [`MAX_SPREADS`]\]) and `bias=B` (|B| ≤ [`MAX_SPREADS`]) for a sensor;
    /// `blocked`, `weak=K` (K in \[0, 1\]), `locked` and `limp` for an actuator; `stuck` for
    /// both. `None` for anything else (another kind's mode, a strength out of range or not a
    /// finite number).
    pub fn parse(fault: Fault, text: &str) -> Option<Mode> {
        let (family, value) = text.split_once('=').unwrap_or((text, ""));
        let strength = |ok: fn(f64) -> bool| value.parse::<f64>().ok().filter(|x| x.is_finite() && ok(*x));
        match (fault, family, value.is_empty()) {
            (Fault::Sensor(_), "occluded", true) | (Fault::Actuator(_), "blocked", true) => Some(Mode::Zero),
            (_, "stuck", true) => Some(Mode::Stuck),
            (Fault::Sensor(_), "noisy", _) => strength(|x| (0.0..=MAX_SPREADS).contains(&x)).map(Mode::Noisy),
            (Fault::Sensor(_), "bias", _) => strength(|x| x.abs() <= MAX_SPREADS).map(Mode::Biased),
            (Fault::Actuator(_), "weak", _) => strength(|x| (0.0..=1.0).contains(&x)).map(Mode::Weak),
            (Fault::Actuator(_), "locked", true) => Some(Mode::Locked),
            (Fault::Actuator(_), "limp", true) => Some(Mode::Limp),
            _ => None,
        }
    }
}

/// A mode as written after its component ([`Mode::written`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Written {
    fault: Fault,
    mode: Mode,
}

impl core::fmt::Display for Written {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.mode.family(self.fault))?;
        match (self.mode.strength(), f.precision()) {
            (None, _) => Ok(()),
            (Some(s), None) => write!(f, "={s}"),
            (Some(s), Some(p)) => write!(f, "={s:.p$}"),
        }
    }
}
