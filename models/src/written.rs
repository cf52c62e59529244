//! Faults and modes as gnrel's reports write them, typed: [`ModeName`] (`noisy=0.50`,
//! `blocked`) and [`FaultName`] (`sensor:NAME`, `actuator:NAME:weak=0.5@300`). A report holds these
//! values, not their text: a run compares kinds, targets and mode families as values, and the
//! text is made only when the report is written (serde writes each as its string, so a report's
//! bytes are the text the module table of [`crate::fault`] describes).
//!
//! A target is a robot's own name (an open set), resolved against the robot's graph with
//! [`FaultName::fault`] (and, with its mode and onset, `FaultName::injection` of
//! [`crate::fault`]); the kind and the mode are closed.
use crate::error::Error;
use crate::graph::RobotGraph;
use gnrel_runtime::{Family, Fault, Kind, Mode};

/// The latest onset a fault may have: past any episode's length (1,000 steps; the Fetch arm's
/// 50), so that an onset never reached is written, not refused.
pub const MAX_ONSET: usize = 1_000_000;

/// A mode as written after its component: its [`Family`] and, for a parametrised one, its
/// strength, written with the decimals it was measured to (`noisy=0.50`) or in full
/// (`weak=0.25`). Two are equal when their families and strengths are (the decimals are how
/// it is written, not what it is).
#[derive(Clone, Copy, Debug)]
pub struct ModeName {
    /// The family.
    pub family: Family,
    /// σ, b or k (`None` for the families without one).
    pub strength: Option<f64>,
    /// Decimals written (`None`: the shortest that reads back the same number).
    pub decimals: Option<usize>,
}

impl ModeName {
    /// `mode` after a component of `fault`'s kind, its strength in full.
    pub fn of(fault: Fault, mode: Mode) -> Self {
        ModeName { family: mode.family(fault), strength: mode.strength(), decimals: None }
    }

    /// The same, its strength rounded to `decimals` (what a detector's told mode is written to).
    pub fn rounded(fault: Fault, mode: Mode, decimals: usize) -> Self {
        let strength = mode.strength().map(|s| format!("{s:.decimals$}").parse::<f64>().unwrap_or(s));
        ModeName { family: mode.family(fault), strength, decimals: Some(decimals) }
    }

    /// The mode it names (`None` when its strength is out of its family's range).
    pub fn mode(&self) -> Option<Mode> {
        self.family.mode(self.strength.unwrap_or(0.0))
    }
}

impl PartialEq for ModeName {
    fn eq(&self, other: &Self) -> bool {
        self.family == other.family && self.strength == other.strength
    }
}

impl core::fmt::Display for ModeName {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.family.name())?;
        match (self.strength, self.decimals) {
            (None, _) => Ok(()),
            (Some(s), None) => write!(f, "={s}"),
            (Some(s), Some(d)) => write!(f, "={s:.d$}"),
        }
    }
}

impl core::str::FromStr for ModeName {
    type Err = String;
    /// A family, then `=S` (a finite number) for the parametrised ones.
    fn from_str(text: &str) -> Result<Self, String> {
        let bad = || format!("{text:?} is no mode (occluded, blocked, stuck, noisy=S, bias=B, weak=K, locked, limp)");
        let (name, value) = match text.split_once('=') {
            Some((n, v)) => (n, Some(v)),
            None => (text, None),
        };
        let family = Family::parse(name).ok_or_else(bad)?;
        let (strength, decimals) = match (family.has_strength(), value) {
            (true, Some(v)) => {
                // Any finite strength reads (a detector may estimate one past a flag's range);
                // [`ModeName::mode`] says whether it is a mode a fault can be injected in.
                let s: f64 = v.parse().ok().filter(|s: &f64| s.is_finite()).ok_or_else(bad)?;
                (Some(s), v.split_once('.').map(|(_, d)| d.len()))
            }
            (false, None) => (None, None),
            _ => return Err(bad()),
        };
        Ok(ModeName { family, strength, decimals })
    }
}

/// A fault as written: `KIND:TARGET[:MODE][@STEP]` (no mode: the zero mode, occluded or
/// blocked; no step: from the first).
#[derive(Clone, Debug, PartialEq)]
pub struct FaultName {
    /// Sensor or actuator.
    pub kind: Kind,
    /// The component (sensor) or actuator, by its name in the robot's graph.
    pub target: String,
    /// How it fails (`None`: occluded, blocked; a suspect of a detector that names no mode).
    pub mode: Option<ModeName>,
    /// The step it starts at (0: the first, not written).
    pub onset: usize,
}

impl FaultName {
    /// The name of `fault` on `graph` without a mode (an index out of range is written as the
    /// index).
    pub fn target(fault: Fault, graph: &RobotGraph) -> Self {
        let target = match fault {
            Fault::Sensor(c) => graph.components.get(c).map_or_else(|| c.to_string(), |x| x.name.clone()),
            Fault::Actuator(a) => graph.actions.get(a).map_or_else(|| a.to_string(), |x| x.actuator.clone()),
        };
        FaultName { kind: fault.kind(), target, mode: None, onset: 0 }
    }

    /// The fault it names on `graph`.
    pub fn fault(&self, graph: &RobotGraph) -> Result<Fault, Error> {
        Ok(match self.kind {
            Kind::Sensor => Fault::Sensor(graph.component(&self.target)?),
            Kind::Actuator => Fault::Actuator(graph.actuator(&self.target)?),
        })
    }

    /// Whether it names the same component or actuator as `other`, whatever the modes.
    pub fn same_target(&self, other: &FaultName) -> bool {
        self.kind == other.kind && self.target == other.target
    }
}

impl core::fmt::Display for FaultName {
    /// The written form, padded to a width when one is given (`{:<20}`).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut s = format!("{}:{}", self.kind, self.target);
        if let Some(m) = &self.mode {
            s += &format!(":{m}");
        }
        if self.onset != 0 {
            s += &format!("@{}", self.onset);
        }
        f.pad(&s)
    }
}

impl core::str::FromStr for FaultName {
    type Err = String;
    /// `KIND:TARGET[:MODE]`: the mode is what follows the last `:` when that reads as a mode of
    /// the kind (targets hold `:` themselves, the Fetch arm's `robot0:…`; a target whose own
    /// name ended in `:MODE` would read as the target before it, in that mode).
    fn from_str(text: &str) -> Result<Self, String> {
        let (body, onset) = match text.rsplit_once('@') {
            Some((b, t)) if !t.is_empty() && t.bytes().all(|c| c.is_ascii_digit()) => {
                let t: usize = t
                    .parse()
                    .ok()
                    .filter(|&t| t > 0 && t <= MAX_ONSET)
                    .ok_or_else(|| format!("{text:?}: the onset is 1..={}", MAX_ONSET))?;
                (b, t)
            }
            _ => (text, 0),
        };
        let (kind, rest) = body.split_once(':').ok_or_else(|| format!("{text:?} is no fault (KIND:NAME[:MODE])"))?;
        let kind = Kind::parse(kind).ok_or_else(|| format!("{text:?}: the kind is sensor or actuator"))?;
        let moded = rest.rsplit_once(':').and_then(|(t, m)| {
            let m: ModeName = m.parse().ok()?;
            m.family.fits(kind).then_some((t, m))
        });
        let (target, mode) = match moded {
            Some((t, m)) => (t, Some(m)),
            None => (rest, None),
        };
        if target.is_empty() {
            return Err(format!("{text:?}: no component or actuator named"));
        }
        Ok(FaultName { kind, target: target.to_owned(), mode, onset })
    }
}

macro_rules! as_text {
    ($t:ty, $what:literal) => {
        impl serde::Serialize for $t {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.collect_str(self)
            }
        }
        impl<'de> serde::Deserialize<'de> for $t {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                let text = <std::borrow::Cow<'de, str>>::deserialize(d)?;
                text.parse().map_err(|e| serde::de::Error::custom(format!(concat!("a ", $what, ": {}"), e)))
            }
        }
    };
}
as_text!(ModeName, "mode");
as_text!(FaultName, "fault");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn modes_read_back_as_written() {
        for text in ["occluded", "blocked", "stuck", "noisy=0.50", "bias=-2", "weak=0.25", "locked", "limp", "noisy=0.5"] {
            let m: ModeName = text.parse().expect("reads back");
            assert_eq!(m.to_string(), text);
        }
        for bad in ["zero", "biased", "noisy", "noisy=nan", "weak=inf", "stuck=1", ""] {
            assert!(bad.parse::<ModeName>().is_err(), "{bad}");
        }
        // A strength past the flags' range reads (a detector's estimate may be), but names no
        // mode a fault is injected in.
        for far in ["weak=1.5", "bias=1e9"] {
            assert_eq!(far.parse::<ModeName>().expect("reads").mode(), None, "{far}");
        }
        let told = ModeName::rounded(Fault::Sensor(0), Mode::Noisy(0.5349), 2);
        assert_eq!(told.to_string(), "noisy=0.53");
        assert_eq!(told, "noisy=0.53".parse().expect("reads back"));
    }

    #[test]
    fn faults_read_back_as_written() {
        for text in [
            "sensor:torso",
            "actuator:bthigh:weak=0.5",
            "sensor:robot0:grip:noisy=1",
            "actuator:robot0:shoulder",
            "actuator:x:stuck@300",
            "sensor:a@2",
        ] {
            let f: FaultName = text.parse().expect("reads back");
            assert_eq!(f.to_string(), text);
        }
        let f: FaultName = "sensor:robot0:grip".parse().expect("reads back");
        assert_eq!((f.target.as_str(), f.mode), ("robot0:grip", None));
        // A mode of the other kind is part of the name, not a mode.
        let f: FaultName = "sensor:a:weak=0.5".parse().expect("reads back");
        assert_eq!((f.target.as_str(), f.mode), ("a:weak=0.5", None));
        for bad in ["torso", "motor:x", "sensor:", "sensor::stuck", "sensor:a@0", "sensor:a@99999999999999999999"] {
            assert!(bad.parse::<FaultName>().is_err(), "{bad}");
        }
    }
}
