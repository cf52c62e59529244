//! Online fault detection and isolation: from what the runtime has every control step — the
//! observation and the action it commanded — and a nominal profile recorded at export, a
//! [`Detector`] says whether a fault has started, in which component, of which kind and mode,
//! how sure it is, and about when it started.
//!
//! # Method
//! The profile (in the blob: header field 14, [`Profile`]) holds a one-step linear predictor of
//! the observation, `ô_t = M·[o_{t−1}, a_{t−1}, 1]`, fitted on nominal episodes in which the
//! commands were perturbed so that the effect of each actuator is identifiable (a deterministic
//! policy's commands are a function of its observation), and each feature's residual scale `σ_i`
//! on unperturbed nominal episodes. Each step the detector forms the normalised residual
//! `z_i = (o_t,i − ô_t,i) / σ_i` and scores one hypothesis per sensor group and per actuator:
//!
//! * **sensor `c`** (the component's features `S_c` are wrong): `e_c = Σ_{i∈S_c} min(z_i², cap) − κ·|S_c|`;
//! * **actuator `j`** (the applied command differs from the commanded one by some `ρ`, so the
//!   residual lies along `d_j = M_{a_j} / σ`): `e_j = min((z·d_j)² / |d_j|², cap) − κ`, and
//!   `ρ_t = z·d_j / |d_j|²` estimates the command that did not arrive.
//!
//! Nominally `Σ z²` over `k` features is about `k`, so `κ > 1` makes every score drift down;
//! a fault pushes its own hypothesis's score up by its unexplained energy. Each hypothesis runs a
//! CUSUM, `S_h ← max(0, S_h + e_h)`, and alarms when
//! `S_h` reaches its threshold `θ_h` (the profile's: the largest `S_h` seen on nominal episodes
//! times a margin). The penalty per dimension (κ) is what lets a one-dimensional actuator
//! explanation win over its component's two-or-more-dimensional sensor explanation when both fit.
//! Two signatures are exact and need no statistics: all of a component's features reading
//! exactly 0 (occluded) or exactly their previous value (stuck) for `confirm` steps (features
//! that did so on nominal episodes — a goal, a resting joint — are flagged in the profile and
//! left out).
//!
//! The CUSUM's per-feature cap keeps a nominal outlier from raising an alarm, but it would also
//! flatten the difference between hypotheses once a fault is large; isolation therefore ranks the
//! hypotheses by an uncapped statistic over one common recent window, the exponentially
//! weighted penalised energy `I_h ← λ·I_h + (energy_h − κ·dim_h)` (memory λ), the suspect being
//! the largest `I_h` (an exact signature before any statistic); **confidence** is its share of
//! the top two's positive `I_h`. A hypothesis's **onset** estimate is the step after it was last
//! quiet — its CUSUM below [`ONSET_SHARE`] of its threshold, or its `I_h` not positive — and
//! its mode statistics cover the steps since. The **mode**: sensors — exact signatures give occluded and stuck; otherwise the
//! residual's consistency of sign since the onset (`Σ_i (Σ_t z_i)² / (n·Σ_i Σ_t z_i²)`, 1 for a
//! constant offset, ≈ 1/n for white noise) tells biased (`b` from the jump at the onset, in
//! nominal spreads) from noisy (`σ` from the residual's excess variance); actuators — the
//! commands that arrived, `u = a + ρ`, are fitted as `k·a` (weak `k`, blocked when `k < 1/8`)
//! and as a constant (stuck), and the better fit is the mode. When the suspect's `I_h` is less
//! than [`Profile::changed_share`] of the whole residual's excess energy over the same window
//! (`I ← λ·I + (Σ_i z_i² − O)`), no single fault explains the residual and the verdict is
//! [`Verdict::ConditionsChanged`] (off in the shipped profiles: measured, the share does not
//! separate changed conditions from faults; docs/detect.md).
//!
//! **Commissioning** ([`Detector::learn`]): on a robot known healthy under its real conditions,
//! the detector learns per feature the raw residual as a gain on the commands' predicted effect
//! this step and the last, a gain on the feature's previous value and an offset (a weaker or
//! lagging actuator, more damping, a load), then the level and scale of what remains; detection
//! uses them from then on, and keeps adapting level and scale at rate `1 − λₐ` while no
//! hypothesis is at half its threshold and no alarm is raised. [`Detector::reset`] (a new
//! episode) keeps what was learned; [`Detector::forget`] drops it.
//!
//! # Conditions
//! The **physics read-out** ([`Detector::conditions`], [`Status::conditions`]) is how well the
//! profile's as-built model still predicts the robot: the mean over the features of
//! `min((raw_i / σ_i)², cap)`, the raw residual before anything commissioning learned, as an
//! exponentially weighted mean (memory [`CONDITIONS_MEMORY`], a plain mean over the first
//! thousand steps) over the steps with no alarm raised, kept over episodes. It is 1 on the
//! nominal episodes the profile was fitted on and grows when the robot's dynamics or sensing
//! differ from them (a load, damping, a weaker motor, noise, a delay). It is a figure, not a
//! verdict: measured on the shipped policies it rises as much where the fault table still holds
//! (the Fetch arm's servo absorbs what its one-step model sees) as where it does not
//! (docs/detect.md, "The physics read-out"); whether the table's assessment holds is what the
//! relevance drift says ([`crate::assess`]). Cost: one division, one multiply-add and one
//! comparison per feature per step.
//!
//! # Section format, detector version 1 (little-endian; no alignment needed)
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 1 | detector version `u8` (= 1) |
//! | 1 | 1 | reserved, 0 |
//! | 2 | 2 | observation features `O`, `u16` (= the blob's) |
//! | 4 | 2 | actions `A`, `u16` (= the blob's) |
//! | 6 | 2 | components `C`, `u16` (= the blob's) |
//! | 8 | 4 | κ, penalty per dimension `f32` (finite, > 0) |
//! | 12 | 4 | cap of a feature's `z²` per step `f32` (finite, > 0) |
//! | 16 | 2 | `confirm`, steps an exact signature must last `u16` (≥ 1) |
//! | 18 | 2 | nominal episodes behind the profile `u16` (≥ 1) |
//! | 20 | 4 | their first seed `u32` |
//! | 24 | 4 | bias ratio `f32` in (0, 1): sign consistency at or above which a sensor fault is biased |
//! | 28 | 4 | changed share `f32` in \[0, 1): below it, the suspect's share of the excess energy says "conditions changed" (0: never) |
//! | 32 | 4 | memory λ `f32` in (0, 1): decay per step of the isolation statistics |
//! | 36 | 4 | adaptation λₐ `f32` in \[0, 1): decay per step of each feature's residual level and scale as the robot runs (0: none) |
//! | 40 | 4 | κᵢ, penalty per dimension of the isolation statistics `f32` (finite, > 0) |
//! | 44 | 16·O | per feature: nominal level `f32`, nominal spread `f32` (≥ 0), residual scale σ `f32` (> 0), flags `u32` (bit 0 reads 0 nominally, bit 1 repeats nominally) |
//! | 44 + 16·O | 4·(C + A) | thresholds θ `f32` (finite, > 0): sensors by component, then actuators |
//! | 44 + 16·O + 4·(C + A) | 4·(O + A + 1)·O | predictor `M`, row-major: row `k` is input `k` (features, then actions, then 1), column `i` the predicted feature |
//!
//! HalfCheetah and Walker2d (17 features, 6 actions, 7 components): 2,000 bytes, 1,632 of them
//! the predictor.
//!
//! # Cost
//! Per step about `O·(O + A + 1) + 2·A·O` multiply-adds (HalfCheetah: 612, against the 55,168 of
//! `act` at the shipped width 32; measured: 0.09 × act's instructions on a Cortex-M4F),
//! and RAM [`Detector::BYTES`] for the capacities chosen; no allocation, no panic.
use crate::error::{ObsError, RunError};
use crate::fault::{Fault, Mode};
pub use crate::profile::{
    DETECTOR_VERSION, DetectorParams, FEATURE_BYTES, FLAG_MAY_REPEAT, FLAG_MAY_ZERO, HEAD_BYTES, Profile, ProfileSpec, encode, encoded_len,
    section_len,
};

/// Normalised score of an exact signature (occluded, stuck): above any statistic's.
pub const EXACT_SCORE: f32 = 1.0e6;
/// A weak actuator whose estimated gain is below this, or a stuck one whose held command is
/// below this share of the commands' RMS, is reported blocked.
pub const BLOCKED_BELOW: f32 = 0.125;
/// A hypothesis is quiet while its CUSUM is below this share of its threshold (or its isolation
/// statistic is not positive); its onset estimate is the step after it last was.
pub const ONSET_SHARE: f32 = 0.1;
/// The physics read-out's memory: decay per step of its mean (about the last 1,000 steps).
pub const CONDITIONS_MEMORY: f32 = 0.999;

/// What the detector says of the robot (written in reports by its [`Verdict::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// No alarm.
    Nominal,
    /// A single fault explains what is seen ([`Status::suspect`]).
    Fault,
    /// An alarm whose best single hypothesis explains less than [`Profile::changed_share`] of
    /// the residual's excess energy: no one component's fault accounts for what is seen, the
    /// conditions changed (a different load, floor, wear). Off in the shipped profiles (share 0).
    ConditionsChanged,
}

impl Verdict {
    /// The name written in reports and traces (`nominal`, `fault`, `conditions_changed`).
    pub const fn name(self) -> &'static str {
        match self {
            Verdict::Nominal => "nominal",
            Verdict::Fault => "fault",
            Verdict::ConditionsChanged => "conditions_changed",
        }
    }
}

/// One hypothesis as the detector ranks it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Suspect {
    /// The fault.
    pub fault: Fault,
    /// Its estimated mode (with strength), when the evidence tells.
    pub mode: Option<Mode>,
    /// Its CUSUM over its threshold (≥ 1 is over).
    pub score: f32,
    /// Its isolation statistic `I_h` ([`EXACT_SCORE`] for an exact signature): what ranks it.
    pub isolation: f32,
    /// The step its evidence began (the onset estimate).
    pub onset: u32,
}

/// The detector's state after a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Status {
    /// Steps seen since the last reset (the step just processed is `t − 1`).
    pub t: u32,
    /// The verdict of this step (a fault, once alarmed, stays alarmed until reset).
    pub verdict: Verdict,
    /// The step the first alarm was raised, if any.
    pub alarm_step: Option<u32>,
    /// The most likely fault, if any hypothesis has evidence.
    pub suspect: Option<Suspect>,
    /// The runner-up.
    pub runner_up: Option<Suspect>,
    /// The suspect's share of the top two's positive isolation statistics, in \[0.5, 1\] (1
    /// without a positive runner-up).
    pub confidence: f32,
    /// The suspect's share of the whole residual's excess energy (what "conditions changed"
    /// compares; 1 for an exact signature).
    pub explained: f32,
    /// Hypotheses whose CUSUM is at least half their threshold.
    pub elevated: u16,
    /// The physics read-out: the mean residual energy per feature the profile's as-built model
    /// leaves ([`Detector::conditions`]; 1 on the nominal episodes it was fitted on).
    pub conditions: f32,
}

/// Per-actuator sums since the hypothesis's onset (mode estimation).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct ActSums {
    aa: f32,
    ar: f32,
    rr: f32,
    u: f32,
    uu: f32,
    n: f32,
}

/// Online fault detector in fixed memory: `O` observation features, `N` components, `A`
/// actions at most (a blob's detector needs its obs, components and actions within them).
#[derive(Clone, Debug)]
pub struct Detector<const O: usize, const N: usize, const A: usize> {
    t: u32,
    have_prev: bool,
    prev_obs: [f32; O],
    prev_act: [f32; A],
    z: [f32; O],
    /// CUSUM per sensor group and per actuator.
    s_sensor: [f32; N],
    s_act: [f32; A],
    start_sensor: [u32; N],
    start_act: [u32; A],
    /// Exact signatures: consecutive steps all-zero / all-repeated, and where they began.
    zero_run: [u16; N],
    repeat_run: [u16; N],
    run_start: [u32; N],
    /// Sensor sums since onset, per feature: Σz, Σz², the residual at the onset (obs units).
    zsum: [f32; O],
    z2sum: [f32; O],
    jump: [f32; O],
    n_sensor: [f32; N],
    act: [ActSums; A],
    /// Isolation statistics (uncapped, exponentially weighted) and the whole residual's.
    iso_sensor: [f32; N],
    iso_act: [f32; A],
    iso_total: f32,
    /// Each feature's adapted residual level and variance (normalised units; 0 at first — a
    /// variance reads as at least the nominal 1 —, so that a new detector is all zeros and a
    /// `static` one lies in `.bss`).
    level: [f32; O],
    var: [f32; O],
    learned: u32,
    /// Raw residual and the commands' predicted part of each feature (this step).
    raw: [f32; O],
    apart: [f32; O],
    apart_prev: [f32; O],
    have_apart: bool,
    /// Commissioning's per-feature correction: normal equations and solution.
    gram: [[f32; 10]; O],
    rhs: [[f32; 4]; O],
    corr: [[f32; 4]; O],
    alarm: Option<u32>,
    /// The physics read-out: its mean and the steps behind it (kept over episodes).
    cond_mean: f32,
    cond_steps: u32,
}

/// Solves a 4 × 4 system by Gaussian elimination with partial pivoting; `None` when (nearly)
/// singular or not finite.
fn solve4(mut m: [[f32; 4]; 4], mut b: [f32; 4]) -> Option<[f32; 4]> {
    let scale = m.iter().map(|r| r.iter().fold(0.0f32, |a, x| a.max(x.abs()))).fold(0.0f32, f32::max);
    if !(scale.is_finite() && scale > 0.0) {
        return None;
    }
    for k in 0..4 {
        let p = (k..4).fold(k, |best, r| if m[r][k].abs() > m[best][k].abs() { r } else { best });
        let pivot = m[p][k].abs();
        if pivot.is_nan() || pivot <= 1e-7 * scale {
            return None;
        }
        m.swap(k, p);
        b.swap(k, p);
        for r in k + 1..4 {
            let f = m[r][k] / m[k][k];
            for c in k..4 {
                m[r][c] -= f * m[k][c];
            }
            b[r] -= f * b[k];
        }
    }
    let mut x = [0.0f32; 4];
    for k in (0..4).rev() {
        let mut v = b[k];
        for c in k + 1..4 {
            v -= m[k][c] * x[c];
        }
        x[k] = v / m[k][k];
    }
    x.iter().all(|v| v.is_finite()).then_some(x)
}

impl<const O: usize, const N: usize, const A: usize> Default for Detector<O, N, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const O: usize, const N: usize, const A: usize> Detector<O, N, A> {
    /// Bytes of RAM the detector takes.
    pub const BYTES: usize = core::mem::size_of::<Self>();

    /// A detector that has seen nothing (`const`: may be a `static`).
    pub const fn new() -> Self {
        const Z: ActSums = ActSums { aa: 0.0, ar: 0.0, rr: 0.0, u: 0.0, uu: 0.0, n: 0.0 };
        Detector {
            t: 0,
            have_prev: false,
            prev_obs: [0.0; O],
            prev_act: [0.0; A],
            z: [0.0; O],
            s_sensor: [0.0; N],
            s_act: [0.0; A],
            start_sensor: [0; N],
            start_act: [0; A],
            zero_run: [0; N],
            repeat_run: [0; N],
            run_start: [0; N],
            zsum: [0.0; O],
            z2sum: [0.0; O],
            jump: [0.0; O],
            n_sensor: [0.0; N],
            act: [Z; A],
            iso_sensor: [0.0; N],
            iso_act: [0.0; A],
            iso_total: 0.0,
            level: [0.0; O],
            var: [0.0; O],
            learned: 0,
            raw: [0.0; O],
            apart: [0.0; O],
            apart_prev: [0.0; O],
            have_apart: false,
            gram: [[0.0; 10]; O],
            rhs: [[0.0; 4]; O],
            corr: [[0.0; 4]; O],
            alarm: None,
            cond_mean: 0.0,
            cond_steps: 0,
        }
    }

    /// A new episode: the statistics and the alarm start afresh; what the detector adapted to
    /// (each feature's residual level and scale) and its physics read-out are kept, as the
    /// robot's conditions are.
    pub fn reset(&mut self) {
        let (level, var, learned) = (self.level, self.var, self.learned);
        let (gram, rhs, corr) = (self.gram, self.rhs, self.corr);
        let (cond_mean, cond_steps) = (self.cond_mean, self.cond_steps);
        *self = Self::new();
        self.cond_mean = cond_mean;
        self.cond_steps = cond_steps;
        self.level = level;
        self.var = var;
        self.learned = learned;
        self.gram = gram;
        self.rhs = rhs;
        self.corr = corr;
    }

    /// Forgets everything, what it adapted to as well (back to the profile's nominal).
    pub fn forget(&mut self) {
        *self = Self::new();
    }

    /// The raw CUSUM `S_h` of `fault`'s hypothesis (0 for an index out of range): what the
    /// thresholds are calibrated on.
    pub fn evidence(&self, fault: Fault) -> f32 {
        match fault {
            Fault::Sensor(c) => self.s_sensor.get(c).copied().unwrap_or(0.0),
            Fault::Actuator(a) => self.s_act.get(a).copied().unwrap_or(0.0),
        }
    }

    /// The normalised residual of the last step (`z_i`; zeros before the second step).
    pub fn residual(&self) -> &[f32; O] {
        &self.z
    }

    /// Processes one control step against `profile` (the blob's, [`crate::Policy::detector`]):
    /// `obs` the observation the policy acted on, `action` the command it issued. Errors: the
    /// profile's dimensions exceed this detector's capacities, or the inputs have the wrong
    /// length or are not finite.
    pub fn step(&mut self, profile: &Profile<'_>, obs: &[f32], action: &[f32]) -> Result<Status, RunError> {
        let p = *profile;
        let (no, na) = (p.obs, p.actions);
        self.check(&p, obs, action)?;
        let t = self.t;
        self.t = self.t.saturating_add(1);
        if self.have_prev {
            self.update(&p, obs, t);
            self.adapt(&p);
        }
        self.have_prev = true;
        self.prev_obs[..no].copy_from_slice(obs);
        self.prev_act[..na].copy_from_slice(action);
        Ok(self.status(&p))
    }

    fn update(&mut self, p: &Profile<'_>, obs: &[f32], t: u32) {
        let (no, na) = (p.obs, p.actions);
        self.compute_residual(p, obs, no, na);
        // Adapted scale of each feature (never below the nominal: adaptation only desensitises).
        let mut scale = [1.0f32; O];
        for (s, v) in scale[..no].iter_mut().zip(&self.var[..no]) {
            *s = libm::sqrtf(v.max(1.0));
        }
        self.update_sensors(p, obs, t, &scale);
        self.update_actuators(p, t, &scale);
    }

    /// Sensor groups: the energy of their features, their exact signatures, and each feature's
    /// mode statistics since its group's onset.
    #[inline(always)]
    fn update_sensors(&mut self, p: &Profile<'_>, obs: &[f32], t: u32, scale: &[f32; O]) {
        let (no, nc) = (p.obs, p.components);
        let (kappa, cap) = (p.kappa(), p.cap());
        let (lambda, kappa_iso) = (p.memory(), p.kappa_isolation());
        let mut energy = [0.0f32; N];
        let mut raw = [0.0f32; N];
        let mut total = 0.0f32;
        let mut dim = [0.0f32; N];
        let (mut zero_ok, mut repeat_ok) = ([true; N], [true; N]);
        let (mut zero_any, mut repeat_any) = ([false; N], [false; N]);
        for i in 0..no {
            let z = (self.z[i] - self.level[i]) / scale[i];
            total += z * z;
            let Some(c) = p.component_of(i).filter(|&c| c < nc) else { continue };
            energy[c] += (z * z).min(cap);
            raw[c] += z * z;
            dim[c] += 1.0;
            let flags = p.flags(i);
            if flags & FLAG_MAY_ZERO == 0 {
                zero_any[c] = true;
                zero_ok[c] &= obs[i] == 0.0;
            }
            if flags & FLAG_MAY_REPEAT == 0 {
                repeat_any[c] = true;
                repeat_ok[c] &= obs[i] == self.prev_obs[i];
            }
        }
        self.iso_total = lambda * self.iso_total + (total - no as f32);
        let mut quiet = [false; N];
        for c in 0..nc {
            if dim[c] == 0.0 {
                continue;
            }
            self.iso_sensor[c] = lambda * self.iso_sensor[c] + (raw[c] - kappa_iso * dim[c]);
            let e = energy[c] - kappa * dim[c];
            self.s_sensor[c] = (self.s_sensor[c] + e).max(0.0);
            // Onset: the step after the hypothesis was last quiet — its CUSUM below a tenth of
            // its threshold or its isolation statistic not positive; the residual there is the
            // jump a bias makes. Mode statistics: the steps since.
            quiet[c] = self.s_sensor[c] < ONSET_SHARE * p.threshold(Fault::Sensor(c)) || self.iso_sensor[c] <= 0.0;
            if quiet[c] {
                self.start_sensor[c] = t.saturating_add(1);
            }
            self.n_sensor[c] = if quiet[c] { 0.0 } else { self.n_sensor[c] + 1.0 };
            let zero = zero_any[c] && zero_ok[c];
            let repeat = !zero && repeat_any[c] && repeat_ok[c];
            if zero && self.zero_run[c] == 0 {
                self.run_start[c] = t;
            } else if repeat && self.repeat_run[c] == 0 {
                // The run began at the previous step (its reading is the one held).
                self.run_start[c] = t.saturating_sub(1);
            }
            self.zero_run[c] = if zero { self.zero_run[c].saturating_add(1) } else { 0 };
            self.repeat_run[c] = if repeat { self.repeat_run[c].saturating_add(1) } else { 0 };
        }
        // Each feature's mode statistics, in its component's window (one pass over the features).
        for i in 0..no {
            let Some(c) = p.component_of(i).filter(|&c| c < nc) else { continue };
            if quiet[c] {
                self.zsum[i] = 0.0;
                self.z2sum[i] = 0.0;
            } else {
                if self.start_sensor[c] == t {
                    self.jump[i] = self.z[i] * p.sigma(i);
                }
                self.zsum[i] += self.z[i];
                self.z2sum[i] += self.z[i] * self.z[i];
            }
        }
    }

    /// Actuators: the residual along each one's effect, and since its onset the commands that
    /// arrived against those issued.
    #[inline(always)]
    fn update_actuators(&mut self, p: &Profile<'_>, t: u32, scale: &[f32; O]) {
        let (no, na) = (p.obs, p.actions);
        let (kappa, cap) = (p.kappa(), p.cap());
        let (lambda, kappa_iso) = (p.memory(), p.kappa_isolation());
        for j in 0..na {
            // Along the actuator's effect: in adapted units for the evidence, in nominal units
            // for the estimate of the command that did not arrive.
            let (mut dot, mut dd, mut dot_a, mut dd_a) = (0.0f32, 0.0f32, 0.0f32, 0.0f32);
            for i in 0..no {
                let d = p.weight(no + j, i) / p.sigma(i);
                dot += self.z[i] * d;
                dd += d * d;
                let da = d / scale[i];
                dot_a += (self.z[i] - self.level[i]) / scale[i] * da;
                dd_a += da * da;
            }
            if !(dd > 1e-12 && dd_a > 1e-12) {
                continue;
            }
            self.iso_act[j] = lambda * self.iso_act[j] + (dot_a * dot_a / dd_a - kappa_iso);
            let e = (dot_a * dot_a / dd_a).min(cap) - kappa;
            self.s_act[j] = (self.s_act[j] + e).max(0.0);
            if self.s_act[j] < ONSET_SHARE * p.threshold(Fault::Actuator(j)) || self.iso_act[j] <= 0.0 {
                self.start_act[j] = t.saturating_add(1);
                self.act[j] = ActSums::default();
                continue;
            }
            // Since the onset: the command of the step that produced this observation, and
            // what arrived.
            let a = self.prev_act[j];
            let rho = dot / dd;
            let u = a + rho;
            let m = &mut self.act[j];
            m.aa += a * a;
            m.ar += a * rho;
            m.rr += rho * rho;
            m.u += u;
            m.uu += u * u;
            m.n += 1.0;
        }
    }

    /// The normalised residual `z` of `obs` against the prediction from the previous step
    /// (accumulated row by row: contiguous weights).
    fn compute_residual(&mut self, p: &Profile<'_>, obs: &[f32], no: usize, na: usize) {
        let mut pred = [0.0f32; O];
        let mut apart = [0.0f32; O];
        for (i, v) in pred[..no].iter_mut().enumerate() {
            *v = p.weight(no + na, i);
        }
        for k in 0..no + na {
            let x = if k < no { self.prev_obs[k] } else { self.prev_act[k - no] };
            if x == 0.0 {
                continue;
            }
            let into = if k < no { &mut pred } else { &mut apart };
            for (i, v) in into[..no].iter_mut().enumerate() {
                *v += x * p.weight(k, i);
            }
        }
        for i in 0..no {
            self.raw[i] = obs[i] - pred[i] - apart[i];
            self.apart_prev[i] = if self.have_apart { self.apart[i] } else { apart[i] };
            self.apart[i] = apart[i];
        }
        self.have_apart = true;
        let energy = self.normalise(p, no);
        // The physics read-out: what the as-built model leaves, while no fault is alarmed.
        if self.alarm.is_none() && no > 0 {
            self.cond_steps = self.cond_steps.saturating_add(1);
            let rate = (1.0 / self.cond_steps as f32).max(1.0 - CONDITIONS_MEMORY);
            self.cond_mean += rate * (energy / no as f32 - self.cond_mean);
        }
    }

    /// `z` from the raw residual, less what commissioning learned to expect of it; returns the
    /// raw residual's energy `Σ min((raw_i / σ_i)², cap)` (the physics read-out's).
    fn normalise(&mut self, p: &Profile<'_>, no: usize) -> f32 {
        let cap = p.cap();
        let mut energy = 0.0f32;
        for i in 0..no {
            let [c0, c1, c2, c3] = self.corr[i];
            let expected = c0 * self.apart[i] + c1 * self.apart_prev[i] + c2 * self.prev_obs[i] + c3;
            let sigma = p.sigma(i);
            self.z[i] = (self.raw[i] - expected) / sigma;
            let r = self.raw[i] / sigma;
            energy += (r * r).min(cap);
        }
        energy
    }

    /// The physics read-out (module docs, "Conditions"): the mean residual energy per feature
    /// the profile's as-built model leaves over the last steps (about [`CONDITIONS_MEMORY`]'s
    /// thousand; not while a fault is alarmed), and the steps behind it. Kept over episodes;
    /// [`Detector::forget`] starts it afresh.
    pub fn conditions(&self) -> (f32, u32) {
        (self.cond_mean, self.cond_steps)
    }

    /// Learns, per feature, the raw residual as a linear function of the command's predicted
    /// effect on it this step and the step before, its own previous value and 1 (a gain, a
    /// lag, a damping and an offset the real conditions add): accumulated normal equations,
    /// solved with a small ridge.
    fn learn_correction(&mut self, no: usize) {
        for i in 0..no {
            let u = [self.apart[i], self.apart_prev[i], self.prev_obs[i], 1.0];
            // The normal equations' upper triangle, row by row.
            let g = &mut self.gram[i];
            let mut k = 0;
            for r in 0..4 {
                for c in r..4 {
                    g[k] += u[r] * u[c];
                    k += 1;
                }
            }
            for (h, x) in self.rhs[i].iter_mut().zip(u) {
                *h += x * self.raw[i];
            }
            let mut m = [[0.0f32; 4]; 4];
            let mut k = 0;
            for r in 0..4 {
                for c in r..4 {
                    m[r][c] = g[k];
                    m[c][r] = g[k];
                    k += 1;
                }
                m[r][r] = m[r][r] * 1.001 + 1e-12;
            }
            if let Some(c) = solve4(m, self.rhs[i]) {
                self.corr[i] = c;
            }
        }
    }

    /// Commissioning: one step of the robot known to be healthy under its real conditions.
    /// The detector learns each feature's residual level and scale there (a running mean over
    /// the commissioning steps, then the profile's adaptation rate) and raises nothing; the
    /// statistics of [`Detector::step`] are untouched. Errors as [`Detector::step`].
    pub fn learn(&mut self, profile: &Profile<'_>, obs: &[f32], action: &[f32]) -> Result<(), RunError> {
        let p = *profile;
        let (no, na) = (p.obs, p.actions);
        self.check(&p, obs, action)?;
        if self.have_prev {
            self.compute_residual(&p, obs, no, na);
            self.learn_correction(no);
            self.normalise(&p, no);
            self.learned = self.learned.saturating_add(1);
            let rate = (1.0 / self.learned as f32).max(1.0 - p.adapt());
            for i in 0..no {
                let d = self.z[i] - self.level[i];
                self.level[i] += rate * d;
                self.var[i] += rate * (d * d - self.var[i]);
            }
        }
        self.have_prev = true;
        self.prev_obs[..no].copy_from_slice(obs);
        self.prev_act[..na].copy_from_slice(action);
        Ok(())
    }

    /// What commissioning learned of feature `i`'s raw residual: gains on the command's
    /// predicted effect this step and the step before, on its own previous value, and the
    /// offset (zeros before any).
    pub fn correction(&self, i: usize) -> [f32; 4] {
        self.corr.get(i).copied().unwrap_or([0.0; 4])
    }

    /// Steps learned while commissioning.
    pub fn learned(&self) -> u32 {
        self.learned
    }

    fn check(&self, p: &Profile<'_>, obs: &[f32], action: &[f32]) -> Result<(), RunError> {
        let (no, na, nc) = (p.obs, p.actions, p.components);
        if no > O {
            return Err(RunError::OverCapacity { what: "detector observation features", value: no, capacity: O });
        }
        if nc > N {
            return Err(RunError::OverCapacity { what: "detector components", value: nc, capacity: N });
        }
        if na > A {
            return Err(RunError::OverCapacity { what: "detector actions", value: na, capacity: A });
        }
        if obs.len() != no {
            return Err(ObsError::WrongLength { expected: no, actual: obs.len() }.into());
        }
        if action.len() != na {
            return Err(RunError::UnknownIndex { what: "action element", index: action.len(), count: na });
        }
        if let Some(index) = obs.iter().chain(action).position(|x| !x.is_finite()) {
            return Err(ObsError::NonFinite { index }.into());
        }
        Ok(())
    }

    /// Adapts each feature's residual level and scale to what the robot shows while no
    /// hypothesis is at half its threshold and no alarm is raised: conditions the robot runs
    /// under persistently are absorbed, a fault in progress is not.
    fn adapt(&mut self, p: &Profile<'_>) {
        let (no, na, nc) = (p.obs, p.actions, p.components);
        let rate = 1.0 - p.adapt();
        if rate >= 1.0 || self.alarm.is_some() {
            return;
        }
        let quiet = (0..nc).all(|c| self.s_sensor[c] < 0.5 * p.threshold(Fault::Sensor(c)))
            && (0..na).all(|j| self.s_act[j] < 0.5 * p.threshold(Fault::Actuator(j)));
        if !quiet {
            return;
        }
        for i in 0..no {
            let d = self.z[i] - self.level[i];
            self.level[i] += rate * d;
            self.var[i] += rate * (d * d - self.var[i]);
        }
    }

    /// The hypothesis `h` (components, then actions) as a suspect.
    /// The hypothesis `h` (components, then actions) as a suspect; its mode estimated only when
    /// `with_mode` (the exact signatures' modes always: they are what ranks them).
    fn suspect(&self, p: &Profile<'_>, h: usize, nc: usize, with_mode: bool) -> Suspect {
        if h < nc {
            let c = h;
            let confirm = p.confirm();
            let (mode, exact) = if self.zero_run[c] >= confirm {
                (Some(Mode::Zero), true)
            } else if self.repeat_run[c] >= confirm {
                (Some(Mode::Stuck), true)
            } else {
                (if with_mode { self.sensor_mode(p, c) } else { None }, false)
            };
            let score = if exact { EXACT_SCORE } else { self.s_sensor[c] / p.threshold(Fault::Sensor(c)) };
            let isolation = if exact { EXACT_SCORE } else { self.iso_sensor[c] };
            let onset = if exact { self.run_start[c] } else { self.start_sensor[c] };
            Suspect { fault: Fault::Sensor(c), mode, score, isolation, onset }
        } else {
            let j = h - nc;
            let score = self.s_act[j] / p.threshold(Fault::Actuator(j));
            let mode = if with_mode { self.actuator_mode(j) } else { None };
            Suspect { fault: Fault::Actuator(j), mode, score, isolation: self.iso_act[j], onset: self.start_act[j] }
        }
    }

    fn sensor_mode(&self, p: &Profile<'_>, c: usize) -> Option<Mode> {
        let n = self.n_sensor[c];
        if n < 2.0 {
            return None;
        }
        let (mut consistent, mut total, mut b, mut var, mut k) = (0.0f32, 0.0f32, 0.0f32, 0.0f32, 0.0f32);
        for i in 0..p.obs {
            if p.component_of(i) != Some(c) {
                continue;
            }
            consistent += self.zsum[i] * self.zsum[i];
            total += self.z2sum[i];
            let spread = p.spread(i);
            if spread > 0.0 {
                b += self.jump[i] / spread;
                let own = p.weight(i, i);
                let excess = (self.z2sum[i] / n - 1.0).max(0.0);
                var += excess * p.sigma(i) * p.sigma(i) / (spread * spread * (1.0 + own * own));
                k += 1.0;
            }
        }
        if total.is_nan() || total <= 0.0 || k == 0.0 {
            return None;
        }
        if consistent / (n * total) >= p.bias_ratio() {
            Some(Mode::Biased(f64::from(b / k)))
        } else {
            Some(Mode::Noisy(f64::from(libm::sqrtf(var / k))))
        }
    }

    fn actuator_mode(&self, j: usize) -> Option<Mode> {
        let m = self.act[j];
        if m.n < 2.0 || m.aa.is_nan() || m.aa <= 0.0 {
            return None;
        }
        let k = (1.0 + m.ar / m.aa).clamp(0.0, 1.0);
        let g = k - 1.0;
        let weak = m.rr - 2.0 * g * m.ar + g * g * m.aa;
        let stuck = m.uu - m.u * m.u / m.n;
        let held = m.u / m.n;
        let rms = libm::sqrtf(m.aa / m.n);
        Some(if stuck < weak {
            if held.abs() < BLOCKED_BELOW * rms { Mode::Zero } else { Mode::Stuck }
        } else if k < BLOCKED_BELOW {
            Mode::Zero
        } else {
            Mode::Weak(f64::from(k))
        })
    }

    fn status(&mut self, p: &Profile<'_>) -> Status {
        let (na, nc) = (p.actions, p.components);
        // Alarm: any hypothesis's CUSUM over its threshold, or an exact signature. Ranked by the
        // isolation statistic (ties keep the lower index); only the top two get a mode.
        // (hypothesis, isolation statistic) of the top two.
        let mut best: Option<(usize, f32)> = None;
        let mut second: Option<(usize, f32)> = None;
        let mut alarmed = false;
        let mut elevated = 0u16;
        for h in 0..nc + na {
            let s = self.suspect(p, h, nc, false);
            alarmed |= s.score >= 1.0;
            elevated = elevated.saturating_add(u16::from(s.score >= 0.5));
            match best {
                Some((_, b)) if s.isolation <= b => {
                    if second.is_none_or(|(_, x)| s.isolation > x) {
                        second = Some((h, s.isolation));
                    }
                }
                _ => {
                    second = best;
                    best = Some((h, s.isolation));
                }
            }
        }
        let best = best.map(|(h, _)| self.suspect(p, h, nc, true));
        let second = second.map(|(h, _)| self.suspect(p, h, nc, true));
        if alarmed && self.alarm.is_none() {
            self.alarm = Some(self.t.saturating_sub(1));
        }
        let explained = match best {
            Some(b) if b.isolation >= EXACT_SCORE => 1.0,
            Some(b) if self.iso_total > 0.0 => (b.isolation / self.iso_total).clamp(0.0, 1.0),
            _ => 1.0,
        };
        let changed = self.alarm.is_some() && explained < p.changed_share();
        let verdict = match (self.alarm, changed) {
            (_, true) => Verdict::ConditionsChanged,
            (Some(_), false) => Verdict::Fault,
            (None, false) => Verdict::Nominal,
        };
        let confidence = match (best, second) {
            (Some(b), Some(s)) if b.isolation > 0.0 && s.isolation > 0.0 => b.isolation / (b.isolation + s.isolation),
            _ => 1.0,
        };
        Status {
            t: self.t,
            verdict,
            alarm_step: self.alarm,
            suspect: best,
            runner_up: second,
            confidence,
            explained,
            elevated,
            conditions: self.cond_mean,
        }
    }
}
