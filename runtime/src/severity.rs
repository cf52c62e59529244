//! From relevance to fault severity: [`Accumulator`] (running means over steps, Algorithm 4 of
//! the thesis), [`Readout`] (the thesis read-out and the severity scores) and [`Severity`].
//!
//! Two read-outs, kept apart by name.
//!
//! # Thesis read-out (§5.2), for comparison with the thesis
//! * heatmap `H[a][c] = |R̄[a][c]| / max_c' |R̄[a][c']|` (a row of zeros stays zero), where `R̄`
//!   is the mean (signed) relevance over the accumulated steps;
//! * entity (component) importance `I_c = mean_a H[a][c]`;
//! * joint (action) importance `J_a = mean_c H[a][c]`.
//!
//! Measured against real faults (docs/faults.md) it predicts HalfCheetah's sensor faults well
//! and actuator faults *inversely* (Spearman −0.89 for blocked joints): dividing a row by its
//! own maximum measures how evenly an action's relevance is spread, not how much the action
//! matters, and the signed mean lets opposite steps cancel.
//!
//! # Severity (what [`Policy::severity`] reports)
//! * relevance magnitude `S[a][c] = mean_t |R_t[a][c]|`: the absolute value is taken per step,
//!   so steps of opposite sign do not cancel, and no row is normalised, so an action the
//!   policy drives hard weighs more than one it barely uses;
//! * `Fault::Sensor(c)`: score `Σ_a S[a][c] / Σ_{a,c} S[a][c]`, component `c`'s share of all
//!   relevance magnitude;
//! * `Fault::Actuator(a)`: score `Σ_c S[a][c] / Σ_{a,c} S[a][c]`, action `a`'s share.
//!
//! Each kind's shares lie in \[0, 1\] and sum to 1. The rank is 1 for the most severe of that kind
//! (ties: lower index first).
//!
//! # A fault in a mode ([`Readout::severity_in`], [`Policy::severity_in`])
//! A fault's [`Mode`] says how the component fails; the score of a fault in a mode is its share
//! times [`Mode::weight`], the expected size of the perturbation the mode makes relative to the
//! size of the signal it perturbs. Why: LRP's relevance of an input is, to first order, its
//! contribution `x·∂μ/∂x` to the action, so replacing `x` by `x + Δx` moves the action by about
//! `R·Δx/x`; a mode whose typical `|Δx|` is `w` times the signal's typical `|x|` moves it `w`
//! times as far as occluding the component (`Δx = −x`, weight 1). The weights follow from each
//! mode's definition for a centred Gaussian signal `x ~ N(0, s²)` (`E|x| = s·√(2/π)`), with no
//! parameter fitted to any sweep:
//!
//! | mode | perturbation `Δx` | weight E\|Δx\| / E\|x\| |
//! |---|---|---|
//! | [`Mode::Zero`] (occluded sensor, blocked actuator) | `−x` | 1 |
//! | [`Mode::Stuck`] (held at the onset) | `x_onset − x_t`, two draws of `x` | √2 |
//! | [`Mode::Noisy`]`(σ)` | `σ·s·ε`, `ε ~ N(0, 1)` | σ |
//! | [`Mode::Biased`]`(b)` | `b·s` | \|b\|·√(π/2) |
//! | [`Mode::Weak`]`(k)` (actuator) | `(k − 1)·u` | 1 − k |
//!
//! The ranking within one kind and mode is the shares' (the weight is common to them); the
//! weights make faults of different modes comparable on one scale, which is what one set of
//! level thresholds needs. [`Policy::severity`] is the thesis's mode (weight 1).
//!
//! # Levels
//! The level compares the score with the blob's thresholds `[minor, major, critical]` (default
//! [`DEFAULT_THRESHOLDS`](crate::blob::DEFAULT_THRESHOLDS)): below minor is negligible, then
//! minor, major, and critical at or above the last; a blob's thresholds are meant to be
//! calibrated on measured fault sweeps of its robot (`gnrel faults`, `gnrel calibrate`), so that
//! a level means a measured band of return loss (negligible < 10 %, minor 10–30 %, major 30–60 %,
//! critical > 60 %).
//!
//! Cost: [`Accumulator::add`] is `2·A·N` multiply-adds per step (the signed and the absolute
//! running means), negligible against the relevance pass; RAM `8·A·N` bytes plus 24.
use crate::error::RunError;
use crate::fault::{Fault, Mode};
use crate::lrp::Relevance;
use crate::policy::Policy;

/// Running means of relevance matrices over steps, signed (the thesis read-out) and absolute
/// (the severity), in fixed memory: RAM [`Accumulator::BYTES`] = `8·A·N` bytes plus 24 (408
/// bytes for HalfCheetah).
#[derive(Clone, Debug)]
pub struct Accumulator<const N: usize, const A: usize> {
    mean: [[f32; N]; A],
    abs_mean: [[f32; N]; A],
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
        Accumulator { mean: [[0.0; N]; A], abs_mean: [[0.0; N]; A], steps: 0, actions: 0, components: 0 }
    }

    /// Adds one step's matrix: `mean += (R − mean) / steps` (Welford's update, which stays
    /// accurate over long runs where a plain sum would lose precision). Saturates at `u32::MAX`
    /// steps.
    #[inline]
    pub fn add<const E: usize, const F: usize>(&mut self, r: &Relevance<N, E, F, A>) {
        self.add_values(r.actions(), r.components(), |a, c| r.get(a, c));
    }

    /// [`Accumulator::add`] of a matrix given by its shape and its values `r(action, component)`
    /// (a host replaying recorded steps in order gets the same bits as adding them live). A
    /// shape over the capacities is clamped to them.
    #[inline]
    pub fn add_values(&mut self, actions: usize, components: usize, r: impl Fn(usize, usize) -> f32) {
        let (actions, components) = (actions.min(A), components.min(N));
        if self.steps == 0 || self.actions != actions || self.components != components {
            *self = Self::new();
            self.actions = actions;
            self.components = components;
        }
        self.steps = self.steps.saturating_add(1);
        let inv = 1.0 / self.steps as f32;
        for a in 0..self.actions {
            for c in 0..self.components {
                let v = r(a, c);
                let m = &mut self.mean[a][c];
                *m += (v - *m) * inv;
                let m = &mut self.abs_mean[a][c];
                *m += (v.abs() - *m) * inv;
            }
        }
    }

    /// Steps accumulated.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Mean relevance magnitude `S[action][component] = mean_t |R_t|` (0 out of range).
    pub fn abs_mean(&self, action: usize, component: usize) -> f32 {
        if action < self.actions && component < self.components { self.abs_mean[action][component] } else { 0.0 }
    }

    /// Mean relevance `R̄[action][component]` (0 out of range).
    pub fn mean(&self, action: usize, component: usize) -> f32 {
        if action < self.actions && component < self.components { self.mean[action][component] } else { 0.0 }
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// The thesis read-out and the severity scores of the current means.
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
        let total: f32 = self.abs_mean[..na].iter().map(|row| row[..nc].iter().sum::<f32>()).sum();
        let inv = if total > 0.0 { 1.0 / total } else { 0.0 };
        let mut sensor = [0.0f32; N];
        let mut actuator = [0.0f32; A];
        for a in 0..na {
            for c in 0..nc {
                let share = self.abs_mean[a][c] * inv;
                sensor[c] += share;
                actuator[a] += share;
            }
        }
        Ok(Readout { heat, entity, joint, sensor, actuator, actions: na, components: nc })
    }
}

/// The thesis read-out (normalised heatmap, entity and joint importance) and the severity
/// scores (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Readout<const N: usize, const A: usize> {
    heat: [[f32; N]; A],
    entity: [f32; N],
    joint: [f32; A],
    sensor: [f32; N],
    actuator: [f32; A],
    actions: usize,
    components: usize,
}

impl<const N: usize, const A: usize> Readout<N, A> {
    /// `H[action][component]` in \[0, 1\].
    pub fn heat(&self, action: usize, component: usize) -> f32 {
        if action < self.actions && component < self.components { self.heat[action][component] } else { 0.0 }
    }
    /// Entity importance of each component (thesis read-out).
    pub fn entity_importance(&self) -> &[f32] {
        &self.entity[..self.components]
    }
    /// Joint importance of each action element (thesis read-out).
    pub fn joint_importance(&self) -> &[f32] {
        &self.joint[..self.actions]
    }
    /// Severity score of each component's sensor fault: its share of relevance magnitude.
    pub fn sensor_scores(&self) -> &[f32] {
        &self.sensor[..self.components]
    }
    /// Severity score of each actuator fault: the action's share of relevance magnitude.
    pub fn actuator_scores(&self) -> &[f32] {
        &self.actuator[..self.actions]
    }
}

/// Severity level (written in reports by its lower-case [`Level::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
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
    /// Every level, the least severe first.
    pub const ALL: [Level; 4] = [Level::Negligible, Level::Minor, Level::Major, Level::Critical];

    /// The level of `score` under thresholds `[minor, major, critical]`: negligible below
    /// minor, critical at or above critical.
    pub fn of(score: f32, thresholds: [f32; 3]) -> Level {
        if score >= thresholds[2] {
            Level::Critical
        } else if score >= thresholds[1] {
            Level::Major
        } else if score >= thresholds[0] {
            Level::Minor
        } else {
            Level::Negligible
        }
    }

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

/// An assessment's level as gnrel writes it: the level of its expected loss (`major`), or, when
/// its interval reaches into other bands, the lowest and the highest of them (`major–critical`):
/// [`crate::Assessment::level`] and [`crate::Assessment::levels`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LevelSpan {
    /// The level of the expected loss.
    pub level: Level,
    /// The lowest and highest level within the interval.
    pub levels: [Level; 2],
}

impl core::fmt::Display for LevelSpan {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self.levels {
            [lo, hi] if lo != hi => write!(f, "{}–{}", lo.name(), hi.name()),
            _ => f.write_str(self.level.name()),
        }
    }
}

/// How severe a fault is for the running policy.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Severity {
    /// Score: the relevance share (in \[0, 1\]) times the mode's weight.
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
            Fault::Sensor(c) => (self.sensor_scores(), c, "component"),
            Fault::Actuator(a) => (self.actuator_scores(), a, "action"),
        };
        let score = *scores.get(i).ok_or(RunError::UnknownIndex { what, index: i, count: scores.len() })?;
        let rank = 1 + scores.iter().enumerate().filter(|&(j, &s)| s > score || (s == score && j < i)).count();
        Ok(Severity { score, rank, of: scores.len(), level: Level::of(score, thresholds) })
    }

    /// Severity of `fault` failing in `mode`: the share times [`Mode::weight`] (module docs),
    /// its level under `thresholds`; the rank is the share's within the kind.
    pub fn severity_in(&self, fault: Fault, mode: Mode, thresholds: [f32; 3]) -> Result<Severity, RunError> {
        let w = mode.weight(fault)?;
        let s = self.severity(fault, thresholds)?;
        let score = s.score * w;
        Ok(Severity { score, level: Level::of(score, thresholds), ..s })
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

    /// Severity of `fault` failing in `mode` (module docs), with this blob's thresholds.
    pub fn severity_in(&self, acc: &Accumulator<N, A>, fault: Fault, mode: Mode) -> Result<Severity, RunError> {
        acc.readout()?.severity_in(fault, mode, self.thresholds)
    }
}
