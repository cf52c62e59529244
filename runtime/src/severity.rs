//! From relevance to fault severity: [`Accumulator`] (the running mean of Algorithm 4 of the
//! thesis), [`Readout`] (its normalised heatmap and importances) and [`Severity`].
//!
//! # Read-out (thesis §5.2)
//! * heatmap `H[a][c] = |R̄[a][c]| / max_c' |R̄[a][c']|` (a row of zeros stays zero), where `R̄`
//!   is the mean relevance over the accumulated steps;
//! * entity (component) importance `I_c = mean_a H[a][c]`;
//! * joint (action) importance `J_a = mean_c H[a][c]`.
//!
//! # Severity
//! * `Fault::Sensor(c)` (component `c`'s sensors lost): score `I_c`;
//! * `Fault::Actuator(a)` (action element `a` blocked): score `J_a`.
//!
//! Both lie in \[0, 1\]. The rank is 1 for the most severe of that kind (ties: lower index
//! first). The level compares the score with the blob's thresholds `[minor, major, critical]`
//! (default [`DEFAULT_THRESHOLDS`](crate::blob::DEFAULT_THRESHOLDS) = 0.25 / 0.5 / 0.75):
//! below minor is negligible, then minor, major, and critical at or above the last.
use crate::error::RunError;
use crate::lrp::Relevance;
use crate::policy::Policy;

/// Running mean of relevance matrices over steps, in fixed memory: RAM
/// [`Accumulator::BYTES`] = `4·A·N` bytes plus 24 (216 bytes for HalfCheetah).
#[derive(Clone, Debug)]
pub struct Accumulator<const N: usize, const A: usize> {
    mean: [[f32; N]; A],
    steps: u32,
    actions: usize,
    components: usize,
}

impl<const N: usize, const A: usize> Default for Accumulator<N, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const A: usize> Accumulator<N, A> {
    /// RAM cost in bytes.
    pub const BYTES: usize = core::mem::size_of::<Self>();

    /// An empty accumulator.
    pub const fn new() -> Self {
        Accumulator { mean: [[0.0; N]; A], steps: 0, actions: 0, components: 0 }
    }

    /// Adds one step's matrix: `mean += (R − mean) / steps` (Welford's update, which stays
    /// accurate over long runs where a plain sum would lose precision). Saturates at `u32::MAX`
    /// steps.
    pub fn add<const E: usize, const F: usize>(&mut self, r: &Relevance<N, E, F, A>) {
        if self.steps == 0 || self.actions != r.actions() || self.components != r.components() {
            *self = Self::new();
            self.actions = r.actions();
            self.components = r.components();
        }
        self.steps = self.steps.saturating_add(1);
        let inv = 1.0 / self.steps as f32;
        for a in 0..self.actions {
            for c in 0..self.components {
                let m = &mut self.mean[a][c];
                *m += (r.get(a, c) - *m) * inv;
            }
        }
    }

    /// Steps accumulated.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Mean relevance `R̄[action][component]` (0 out of range).
    pub fn mean(&self, action: usize, component: usize) -> f32 {
        if action < self.actions && component < self.components { self.mean[action][component] } else { 0.0 }
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// The thesis read-out of the current mean.
    pub fn readout(&self) -> Result<Readout<N, A>, RunError> {
        if self.steps == 0 {
            return Err(RunError::EmptyAccumulator);
        }
        let (na, nc) = (self.actions, self.components);
        let mut heat = [[0.0f32; N]; A];
        for a in 0..na {
            let max = self.mean[a][..nc].iter().fold(0.0f32, |m, v| m.max(v.abs()));
            if max > 0.0 {
                for c in 0..nc {
                    heat[a][c] = self.mean[a][c].abs() / max;
                }
            }
        }
        let mut entity = [0.0f32; N];
        let mut joint = [0.0f32; A];
        for c in 0..nc {
            entity[c] = (0..na).map(|a| heat[a][c]).sum::<f32>() / na as f32;
        }
        for a in 0..na {
            joint[a] = heat[a][..nc].iter().sum::<f32>() / nc as f32;
        }
        Ok(Readout { heat, entity, joint, actions: na, components: nc })
    }
}

/// The normalised heatmap and importances (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Readout<const N: usize, const A: usize> {
    heat: [[f32; N]; A],
    entity: [f32; N],
    joint: [f32; A],
    actions: usize,
    components: usize,
}

impl<const N: usize, const A: usize> Readout<N, A> {
    /// `H[action][component]` in \[0, 1\].
    pub fn heat(&self, action: usize, component: usize) -> f32 {
        if action < self.actions && component < self.components { self.heat[action][component] } else { 0.0 }
    }
    /// Entity importance of each component.
    pub fn entity_importance(&self) -> &[f32] {
        &self.entity[..self.components]
    }
    /// Joint importance of each action element.
    pub fn joint_importance(&self) -> &[f32] {
        &self.joint[..self.actions]
    }
}

/// A component fault, by index: the one fault type of gnrel (the host's fault injection in
/// `gnrel_models::fault` applies the same values). A robot that reports faults by name
/// resolves them with [`Policy::sensor_fault`] and [`Policy::actuator_fault`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Fault {
    /// Component `.0`'s sensors are lost.
    Sensor(usize),
    /// Action element `.0`'s actuator is blocked.
    Actuator(usize),
}

/// Severity level.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Level {
    /// Below the minor threshold.
    Negligible,
    /// At or above minor.
    Minor,
    /// At or above major.
    Major,
    /// At or above critical.
    Critical,
}

impl Level {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Level::Negligible => "negligible",
            Level::Minor => "minor",
            Level::Major => "major",
            Level::Critical => "critical",
        }
    }
}

/// How severe a fault is for the running policy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Severity {
    /// Score in \[0, 1\].
    pub score: f32,
    /// 1 = most severe among faults of the same kind.
    pub rank: usize,
    /// Of how many of that kind.
    pub of: usize,
    /// Level from the blob's thresholds.
    pub level: Level,
}

impl<const N: usize, const A: usize> Readout<N, A> {
    /// Severity of `fault` with level thresholds `[minor, major, critical]`.
    pub fn severity(&self, fault: Fault, thresholds: [f32; 3]) -> Result<Severity, RunError> {
        let (scores, i, what): (&[f32], usize, &'static str) = match fault {
            Fault::Sensor(c) => (self.entity_importance(), c, "component"),
            Fault::Actuator(a) => (self.joint_importance(), a, "action"),
        };
        let score = *scores.get(i).ok_or(RunError::UnknownIndex { what, index: i, count: scores.len() })?;
        let rank = 1 + scores.iter().enumerate().filter(|&(j, &s)| s > score || (s == score && j < i)).count();
        let level = if score >= thresholds[2] {
            Level::Critical
        } else if score >= thresholds[1] {
            Level::Major
        } else if score >= thresholds[0] {
            Level::Minor
        } else {
            Level::Negligible
        };
        Ok(Severity { score, rank, of: scores.len(), level })
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Policy<'_, N, E, W, F, A> {
    /// The sensor fault of the component named `name`.
    pub fn sensor_fault(&self, name: &str) -> Result<Fault, RunError> {
        self.components.iter().position(|c| *c == name).map(Fault::Sensor).ok_or(RunError::UnknownName { what: "component" })
    }

    /// The actuator fault of the action element whose actuator, or the joint it drives, is
    /// named `name`.
    pub fn actuator_fault(&self, name: &str) -> Result<Fault, RunError> {
        let by_actuator = self.actions.iter().position(|a| a.actuator == name);
        let by_joint = || self.actions.iter().position(|a| a.joint == name);
        by_actuator.or_else(by_joint).map(Fault::Actuator).ok_or(RunError::UnknownName { what: "actuator or joint" })
    }

    /// Severity of `fault` from the relevance accumulated in `acc`, with this blob's
    /// thresholds.
    pub fn severity(&self, acc: &Accumulator<N, A>, fault: Fault) -> Result<Severity, RunError> {
        acc.readout()?.severity(fault, self.thresholds)
    }
}
