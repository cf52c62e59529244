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

/// Sensor or actuator: a [`Fault`]'s kind (written in reports by its lower-case
/// [`Kind::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// A component's sensors.
    Sensor,
    /// An actuator.
    Actuator,
}

impl Kind {
    /// Both, in report order.
    pub const ALL: [Kind; 2] = [Kind::Sensor, Kind::Actuator];

    /// The kind of `fault`.
    pub const fn of(fault: Fault) -> Self {
        match fault {
            Fault::Sensor(_) => Kind::Sensor,
            Fault::Actuator(_) => Kind::Actuator,
        }
    }

    /// `sensor` or `actuator`.
    pub const fn name(self) -> &'static str {
        match self {
            Kind::Sensor => "sensor",
            Kind::Actuator => "actuator",
        }
    }

    /// The kind named `name` ([`Kind::name`]).
    pub fn parse(name: &str) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.name() == name)
    }
}

impl Fault {
    /// Its kind.
    pub const fn kind(self) -> Kind {
        Kind::of(self)
    }

    /// The component (sensor) or action (actuator) index.
    pub const fn index(self) -> usize {
        match self {
            Fault::Sensor(i) | Fault::Actuator(i) => i,
        }
    }
}

impl core::fmt::Display for Kind {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A mode's name as written after a component, without its strength ([`Mode::family`]): the
/// one spelling of every mode in gnrel's flags, reports, traces, dumps and study files.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Family {
    /// A sensor's [`Mode::Zero`].
    Occluded,
    /// An actuator's [`Mode::Zero`].
    Blocked,
    /// [`Mode::Stuck`].
    Stuck,
    /// [`Mode::Noisy`].
    Noisy,
    /// [`Mode::Biased`].
    Bias,
    /// [`Mode::Weak`].
    Weak,
    /// [`Mode::Locked`].
    Locked,
    /// [`Mode::Limp`].
    Limp,
}

impl Family {
    /// Every family, sensors' first.
    pub const ALL: [Family; 8] =
        [Family::Occluded, Family::Stuck, Family::Noisy, Family::Bias, Family::Blocked, Family::Weak, Family::Locked, Family::Limp];

    /// Its name: `occluded`, `blocked`, `stuck`, `noisy`, `bias`, `weak`, `locked`, `limp`.
    pub const fn name(self) -> &'static str {
        match self {
            Family::Occluded => "occluded",
            Family::Blocked => "blocked",
            Family::Stuck => "stuck",
            Family::Noisy => "noisy",
            Family::Bias => "bias",
            Family::Weak => "weak",
            Family::Locked => "locked",
            Family::Limp => "limp",
        }
    }

    /// The family named `name` ([`Family::name`]).
    pub fn parse(name: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|m| m.name() == name)
    }

    /// Whether a fault of `kind` can fail so (stuck: both kinds).
    pub const fn fits(self, kind: Kind) -> bool {
        matches!(
            (kind, self),
            (_, Family::Stuck)
                | (Kind::Sensor, Family::Occluded | Family::Noisy | Family::Bias)
                | (Kind::Actuator, Family::Blocked | Family::Weak | Family::Locked | Family::Limp)
        )
    }

    /// Whether its modes carry a strength (`=S`).
    pub const fn has_strength(self) -> bool {
        matches!(self, Family::Noisy | Family::Bias | Family::Weak)
    }

    /// The mode of this family with strength `s` (ignored by the families without one), or
    /// `None` when `s` is out of the family's range: σ in \[0, [`MAX_SPREADS`]\], |b| ≤
    /// [`MAX_SPREADS`], k in \[0, 1\], each finite.
    pub fn mode(self, s: f64) -> Option<Mode> {
        let ok = |inside: bool| (s.is_finite() && inside).then_some(s);
        match self {
            Family::Occluded | Family::Blocked => Some(Mode::Zero),
            Family::Stuck => Some(Mode::Stuck),
            Family::Locked => Some(Mode::Locked),
            Family::Limp => Some(Mode::Limp),
            Family::Noisy => ok((0.0..=MAX_SPREADS).contains(&s)).map(Mode::Noisy),
            Family::Bias => ok(s.abs() <= MAX_SPREADS).map(Mode::Biased),
            Family::Weak => ok((0.0..=1.0).contains(&s)).map(Mode::Weak),
        }
    }
}

impl core::fmt::Display for Family {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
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
    /// The mode's [`Family`] after a component of `fault`'s kind: a sensor's zero is occluded,
    /// an actuator's blocked.
    pub const fn family(self, fault: Fault) -> Family {
        match (fault, self) {
            (Fault::Sensor(_), Mode::Zero) => Family::Occluded,
            (Fault::Actuator(_), Mode::Zero) => Family::Blocked,
            (_, Mode::Stuck) => Family::Stuck,
            (_, Mode::Noisy(_)) => Family::Noisy,
            (_, Mode::Biased(_)) => Family::Bias,
            (_, Mode::Weak(_)) => Family::Weak,
            (_, Mode::Locked) => Family::Locked,
            (_, Mode::Limp) => Family::Limp,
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
        let (name, value) = match text.split_once('=') {
            Some((n, v)) => (n, Some(v)),
            None => (text, None),
        };
        let family = Family::parse(name).filter(|f| f.fits(fault.kind()))?;
        match (family.has_strength(), value) {
            (true, Some(v)) => family.mode(v.parse::<f64>().ok()?),
            (false, None) => family.mode(0.0),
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
        f.write_str(self.mode.family(self.fault).name())?;
        match (self.mode.strength(), f.precision()) {
            (None, _) => Ok(()),
            (Some(s), None) => write!(f, "={s}"),
            (Some(s), Some(p)) => write!(f, "={s:.p$}"),
        }
    }
}
