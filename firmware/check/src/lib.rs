//! The closed-loop check that gnrel's firmware (`firmware/`, Cortex-M4F under QEMU) and the
//! host (`src/bin/host.rs`, x86-64) both run, so that their outputs can be compared byte for
//! byte: each shipped policy blob, embedded as `include_bytes!` (it stays in flash), acts on
//! 32 recorded observations of its own closed loop (`firmware/data/*.obs`: f32 little-endian,
//! the `obs` of `gnrel trace --policy policies/NAME.gnrl --steps 32 --seed 0`; a test in
//! `tests/tests/suite/cli.rs` re-derives them), computes the full ε-rule relevance matrix,
//! accumulates it, ranks every fault by severity, and assesses every fault of the blob's
//! measured fault table (`Policy::assess`: at each measured strength and between measured
//! strengths, with the run's accumulator for the drift).
//!
//! Every number is printed as the hexadecimal bits of its f32, so equal text means equal bits.
//! `no_std`, no allocation: all state is a caller-owned [`Work`], sized by the capacities of
//! the policies it runs (the locomotion robots' 8-node graphs, the arm's 32-node one, Ant's
//! 14-node one with its 105-feature detector, the Go1's with 12 servos and 115 features, the
//! Panda's 12-node one).
#![no_std]
#![deny(missing_docs)]

use core::fmt::Write;
use gnrel_runtime::{
    Accumulator, Detector, Fault, Kernels, Mode, Policy, Relevance, RelevanceWorkspace, Rule, RunError, Status, Workspace,
};

/// Observation features the check's detectors follow by default (HalfCheetah, Walker2d and the
/// arm have 17); a robot with more (Ant: 105) names its own capacity in [`Work`].
pub const DETECTOR_OBS: usize = 32;

/// The longest observation the check reads (Ant-v5's 105 elements fit).
pub const MAX_OBS: usize = 128;

/// The capacities of the shipped locomotion policies (HalfCheetah, Walker2d): 8 nodes, 7
/// edges, width 32, 6 input features, 6 actions.
pub type ShippedPolicy<'a> = Policy<'a, 8, 7, 32, 6, 6>;

/// The capacities of the shipped Fetch arm policy: 32 nodes (every body), 31 edges, width 32,
/// 6 input features (the edges'), 7 actions (one per arm joint).
pub type ArmPolicy<'a> = Policy<'a, 32, 31, 32, 6, 7>;

/// The capacities of the shipped Ant policy: 14 nodes (the torso, four legs of two links and
/// their hips), 13 edges, width 32, 13 input features (the free root joint's 7 coordinates and
/// 6 velocities on its edge), 8 actions.
pub type AntPolicy<'a> = Policy<'a, 14, 13, 32, 13, 8>;

/// The observation features the Ant check's detector follows: its 105.
pub const ANT_DETECTOR_OBS: usize = 105;

/// One embedded policy and its recorded observations.
pub struct Case {
    /// Its name in the output.
    pub name: &'static str,
    /// The `.gnrl` blob.
    pub blob: &'static [u8],
    /// Observations, f32 little-endian, `obs_dim` per step.
    pub obs: &'static [u8],
    /// Observation elements per step.
    pub obs_dim: usize,
}

/// The shipped policy `$name` (`policies/$name.gnrl`, or its `$ty` twin
/// `policies/$name.$ty.gnrl`) over its recorded observations (`obs_dim` per step; a twin acts
/// on its f32 source's).
macro_rules! case {
    ($name:literal, $obs_dim:literal) => {
        Case {
            name: $name,
            blob: include_bytes!(concat!("../../../policies/", $name, ".gnrl")),
            obs: include_bytes!(concat!("../../data/", $name, ".obs")),
            obs_dim: $obs_dim,
        }
    };
    ($name:literal, $ty:literal, $obs_dim:literal) => {
        Case {
            name: concat!($name, ".", $ty),
            blob: include_bytes!(concat!("../../../policies/", $name, ".", $ty, ".gnrl")),
            obs: include_bytes!(concat!("../../data/", $name, ".obs")),
            obs_dim: $obs_dim,
        }
    };
}

/// The shipped locomotion policies and their f16 and int8 twins, run at [`ShippedPolicy`]'s
/// capacities.
pub const CASES: [Case; 6] = [
    case!("half_cheetah", 17),
    case!("walker2d", 17),
    case!("half_cheetah", "f16", 17),
    case!("half_cheetah", "int8", 17),
    case!("walker2d", "f16", 17),
    case!("walker2d", "int8", 17),
];

/// The shipped Fetch arm policy and its twins, run at [`ArmPolicy`]'s capacities.
pub const ARMS: [Case; 3] = [case!("fetch_reach", 17), case!("fetch_reach", "f16", 17), case!("fetch_reach", "int8", 17)];

/// The shipped Ant policy (Ant-v5 through its robot file, `robots/ant.toml`) and its twins,
/// run at [`AntPolicy`]'s capacities.
pub const ANTS: [Case; 3] = [case!("ant", 105), case!("ant", "f16", 105), case!("ant", "int8", 105)];

/// The capacities of the shipped Unitree Go1 policy (MuJoCo Menagerie's, `go1-walk.toml`): 14
/// nodes (the trunk and four legs of three links), 13 edges, width 32, 13 input features (the
/// free joint's 7 coordinates and 6 velocities), 12 position servos.
pub type Go1Policy<'a> = Policy<'a, 14, 13, 32, 13, 12>;

/// The observation features the Go1 check's detector follows: its 115.
pub const GO1_DETECTOR_OBS: usize = 115;

/// The capacities of the shipped Franka Panda policy (`panda.toml`): 12 nodes, 11 edges, width
/// 32, 3 input features, 8 actions (7 joint servos and the gripper's tendon).
pub type PandaPolicy<'a> = Policy<'a, 12, 11, 32, 3, 8>;

/// The shipped Go1 policy and its twins, run at [`Go1Policy`]'s capacities.
pub const GO1S: [Case; 3] = [case!("go1", 115), case!("go1", "f16", 115), case!("go1", "int8", 115)];

/// The shipped Panda policy and its twins, run at [`PandaPolicy`]'s capacities.
pub const PANDAS: [Case; 3] = [case!("panda", 21), case!("panda", "f16", 21), case!("panda", "int8", 21)];

/// What the act-only check (the Cortex-M0+ build: no FPU, 16 KiB of RAM) runs: HalfCheetah's
/// f32 blob and its int8 twin, Walker2d's int8 twin, at [`ShippedPolicy`]'s capacities.
pub const ACT_ONLY: [Case; 3] = [case!("half_cheetah", 17), case!("half_cheetah", "int8", 17), case!("walker2d", "int8", 17)];

/// Runs `case`'s policy on its recorded observations, acting only (the part that fits a
/// Cortex-M0+: a [`Workspace`] alone), and prints every step's action.
pub fn act_only<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize>(
    case: &Case,
    ws: &mut Workspace<N, E, W, F, A>,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), CheckError> {
    let policy = Policy::<N, E, W, F, A>::parse(case.blob).map_err(CheckError::Blob)?;
    let steps = case.obs.len() / (4 * case.obs_dim);
    writeln!(out, "policy {} act-only steps {steps} weights {}", case.name, policy.weight_type().name())?;
    let mut obs = [0.0f32; MAX_OBS];
    for t in 0..steps {
        observation(case, t, &mut obs);
        meter.start(Phase::Act);
        let action = policy.act(&obs[..case.obs_dim], ws);
        meter.stop(Phase::Act);
        write!(out, "t {t} a")?;
        hex(out, action?.iter().copied())?;
        writeln!(out)?;
    }
    Ok(())
}

/// The caller-owned state of a run (RAM: the four runtime types at capacities `N` nodes, `E`
/// edges, width `W`, `F` input features, `A` actions, and a detector of `D` observation
/// features).
pub struct Work<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize = DETECTOR_OBS> {
    /// Forward activations.
    pub ws: Workspace<N, E, W, F, A>,
    /// Relevance scratch.
    pub rw: RelevanceWorkspace<N, E, W, F, A>,
    /// Relevance result.
    pub rel: Relevance<N, E, F, A>,
    /// Running means.
    pub acc: Accumulator<N, A>,
    /// The online fault detector.
    pub det: Detector<D, N, A>,
    /// The build of the float passes the policies run ([`Kernels::Portable`] unless the caller
    /// picks another: the host's check runs [`Kernels::detect`]'s, and every build prints the
    /// same text).
    pub kernels: Kernels,
}

/// The state of a [`ShippedPolicy`] run.
pub type ShippedWork = Work<8, 7, 32, 6, 6>;

/// The state of an [`ArmPolicy`] run.
pub type ArmWork = Work<32, 31, 32, 6, 7>;

/// The state of an [`AntPolicy`] run.
pub type AntWork = Work<14, 13, 32, 13, 8, ANT_DETECTOR_OBS>;

/// The Go1 check's state ([`Go1Policy`]'s capacities).
pub type Go1Work = Work<14, 13, 32, 13, 12, GO1_DETECTOR_OBS>;

/// The Panda check's state ([`PandaPolicy`]'s capacities).
pub type PandaWork = Work<12, 11, 32, 3, 8>;

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize> Work<N, E, W, F, A, D> {
    /// Zeroed state (`const`, for a `static`), on the portable build.
    pub const fn new() -> Self {
        Self::with_kernels(Kernels::Portable)
    }

    /// Zeroed state whose policies run on `kernels`.
    pub const fn with_kernels(kernels: Kernels) -> Self {
        Work {
            ws: Workspace::new(),
            rw: RelevanceWorkspace::new(),
            rel: Relevance::new(),
            acc: Accumulator::new(),
            det: Detector::new(),
            kernels,
        }
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize> Default for Work<N, E, W, F, A, D> {
    fn default() -> Self {
        Self::new()
    }
}

/// What the meter is told is about to run, and has run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// `Policy::act`.
    Act,
    /// `Policy::relevance`.
    Relevance,
    /// `Accumulator::add`, the read-out, and every fault's severity from it.
    Severity,
    /// One `Policy::assess` query.
    Assess,
    /// One `Detector::step`.
    Detect,
}

/// Measures the phases (the firmware counts instructions; the host does nothing).
pub trait Meter {
    /// Called just before `phase` runs.
    fn start(&mut self, phase: Phase);
    /// Called just after.
    fn stop(&mut self, phase: Phase);
}

/// A meter that measures nothing.
pub struct NoMeter;
impl Meter for NoMeter {
    fn start(&mut self, _: Phase) {}
    fn stop(&mut self, _: Phase) {}
}

/// Why the check could not run.
#[derive(Debug)]
pub enum CheckError {
    /// The blob was refused.
    Blob(gnrel_runtime::BlobError),
    /// A runtime call failed.
    Run(RunError),
    /// The output could not be written.
    Write,
}

impl From<RunError> for CheckError {
    fn from(e: RunError) -> Self {
        CheckError::Run(e)
    }
}

impl From<core::fmt::Error> for CheckError {
    fn from(_: core::fmt::Error) -> Self {
        CheckError::Write
    }
}

fn hex(out: &mut impl Write, values: impl Iterator<Item = f32>) -> core::fmt::Result {
    for v in values {
        write!(out, " {:08x}", v.to_bits())?;
    }
    Ok(())
}

/// Runs every case of `cases` on `work` in turn ([`run`]); the first that fails is returned with
/// its error.
pub fn run_all<'c, const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize>(
    cases: &'c [Case],
    work: &mut Work<N, E, W, F, A, D>,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), (&'c Case, CheckError)> {
    cases.iter().try_for_each(|case| run(case, work, out, meter).map_err(|e| (case, e)))
}

/// Runs `case` and prints, per step, the action, the relevance matrix and the absorbed
/// relevance, then every fault's severity score and rank.
pub fn run<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize>(
    case: &Case,
    work: &mut Work<N, E, W, F, A, D>,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), CheckError> {
    let mut policy = Policy::<N, E, W, F, A>::parse(case.blob).map_err(CheckError::Blob)?;
    policy.set_kernels(work.kernels)?;
    let d = *policy.dims();
    work.acc.reset();
    let steps = case.obs.len() / (4 * case.obs_dim);
    writeln!(out, "policy {} steps {steps}", case.name)?;
    let mut obs = [0.0f32; MAX_OBS];
    for t in 0..steps {
        let row = &case.obs[4 * case.obs_dim * t..4 * case.obs_dim * (t + 1)];
        for (o, c) in obs.iter_mut().zip(row.chunks_exact(4)) {
            *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        meter.start(Phase::Act);
        let action = policy.act(&obs[..case.obs_dim], &mut work.ws);
        meter.stop(Phase::Act);
        write!(out, "t {t} a")?;
        hex(out, action?.iter().copied())?;
        meter.start(Phase::Relevance);
        let r = policy.relevance(&work.ws, &mut work.rw, Rule::BlobEpsilon, &mut work.rel);
        meter.stop(Phase::Relevance);
        r?;
        write!(out, " r")?;
        hex(out, (0..d.actions).flat_map(|a| work.rel.row(a).iter().copied()))?;
        write!(out, " ab")?;
        hex(out, (0..d.actions).map(|a| work.rel.absorbed_bias(a) + work.rel.absorbed_stabilizer(a)))?;
        writeln!(out)?;
        meter.start(Phase::Severity);
        work.acc.add(&work.rel);
        // One read-out per step, every fault's severity from it (as a robot would).
        let readout = work.acc.readout()?;
        let mut rank_sum = 0;
        for c in 0..d.components {
            rank_sum += readout.severity(Fault::Sensor(c), policy.thresholds())?.rank;
        }
        for a in 0..d.actions {
            rank_sum += readout.severity(Fault::Actuator(a), policy.thresholds())?.rank;
        }
        meter.stop(Phase::Severity);
        debug_assert!(rank_sum > 0);
    }
    for (kind, n, fault) in [("sensor", d.components, Fault::Sensor as fn(usize) -> Fault), ("actuator", d.actions, Fault::Actuator)] {
        write!(out, "severity {kind}")?;
        for i in 0..n {
            let s = policy.severity(&work.acc, fault(i))?;
            write!(out, " {}:{:08x}", s.rank, s.score.to_bits())?;
        }
        writeln!(out)?;
    }
    assess(&policy, &work.acc, out, meter)?;
    detect(case, &policy, work, out, meter)
}

/// The recorded observation of step `t`.
fn observation(case: &Case, t: usize, obs: &mut [f32; MAX_OBS]) {
    let row = &case.obs[4 * case.obs_dim * t..4 * case.obs_dim * (t + 1)];
    for (o, c) in obs.iter_mut().zip(row.chunks_exact(4)) {
        *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
    }
}

/// The step at which the check's faults start.
pub const DETECT_ONSET: usize = 16;

/// The detector (the blob's profile) over the recorded observations in four passes — nominal;
/// component 1's sensors occluded from [`DETECT_ONSET`]; actuator 0 delivering half its command
/// from then (the detector is told twice what produced the observations); commissioned on the
/// steps before then, detecting after — printing every step's status.
fn detect<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize, const D: usize>(
    case: &Case,
    policy: &Policy<'_, N, E, W, F, A>,
    work: &mut Work<N, E, W, F, A, D>,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), CheckError> {
    let Some(profile) = policy.detector() else {
        writeln!(out, "detect none")?;
        return Ok(());
    };
    let d = *policy.dims();
    let steps = case.obs.len() / (4 * case.obs_dim);
    let mut obs = [0.0f32; MAX_OBS];
    for pass in 0..4 {
        work.det.forget();
        write!(out, "detect {pass}")?;
        for t in 0..steps {
            observation(case, t, &mut obs);
            if pass == 1 && t >= DETECT_ONSET {
                for (i, o) in obs[..case.obs_dim].iter_mut().enumerate() {
                    if policy.obs_component(i) == Some(1) {
                        *o = 0.0;
                    }
                }
            }
            let mut command = [0.0f32; A];
            command[..d.actions].copy_from_slice(&policy.act(&obs[..case.obs_dim], &mut work.ws)?[..d.actions]);
            if pass == 2 && t >= DETECT_ONSET {
                command[0] *= 2.0;
            }
            if pass == 3 && t < DETECT_ONSET {
                work.det.learn(&profile, &obs[..case.obs_dim], &command[..d.actions])?;
                continue;
            }
            meter.start(Phase::Detect);
            let s = work.det.step(&profile, &obs[..case.obs_dim], &command[..d.actions]);
            meter.stop(Phase::Detect);
            status(out, &s?)?;
        }
        writeln!(out)?;
    }
    Ok(())
}

/// A status as hex bits: verdict, alarm step, suspect (kind, index, mode code, strength, score,
/// isolation, onset), confidence, explained share and the physics read-out.
fn status(out: &mut impl Write, s: &Status) -> core::fmt::Result {
    let alarm = s.alarm_step.map_or(-1, |a| a as i64);
    write!(out, " {}:{alarm}", s.verdict as u8)?;
    if let Some(x) = s.suspect {
        let (kind, index) = match x.fault {
            Fault::Sensor(i) => (0, i),
            Fault::Actuator(i) => (1, i),
        };
        let (code, strength) = match x.mode {
            None => (9, 0.0),
            Some(Mode::Zero) => (0, 0.0),
            Some(Mode::Stuck) => (1, 0.0),
            Some(Mode::Noisy(v)) => (2, v as f32),
            Some(Mode::Biased(v)) => (3, v as f32),
            Some(Mode::Weak(v)) => (4, v as f32),
            Some(Mode::Locked) => (5, 0.0),
            Some(Mode::Limp) => (6, 0.0),
        };
        write!(
            out,
            ":{kind}{index}:{code}:{:08x}:{:08x}:{:08x}:{}",
            strength.to_bits(),
            x.score.to_bits(),
            x.isolation.to_bits(),
            x.onset
        )?;
    }
    write!(out, ":{:08x}:{:08x}:{:08x}", s.confidence.to_bits(), s.explained.to_bits(), s.conditions.to_bits())
}

/// A mode at `scale` × its severity: σ and b scaled, a weak actuator's weakness 1 − k scaled
/// (zero and stuck unchanged) — a strength between the measured ones of a fault table. Also
/// the x86-64 guard's `assess` queries (`benches/src/bin/instr_shipped.rs`).
pub fn scaled(mode: Mode, scale: f64) -> Mode {
    match mode {
        Mode::Noisy(s) => Mode::Noisy(s * scale),
        Mode::Biased(b) => Mode::Biased(b * scale),
        Mode::Weak(k) => Mode::Weak(1.0 - (1.0 - k) * scale),
        m => m,
    }
}

/// Every fault of the table, at its measured strength and at 0.8 × it, assessed with the run's
/// accumulator: loss, interval, levels and source per query, the drift once.
fn assess<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize>(
    policy: &Policy<'_, N, E, W, F, A>,
    acc: &Accumulator<N, A>,
    out: &mut impl Write,
    meter: &mut impl Meter,
) -> Result<(), CheckError> {
    let Some(table) = policy.fault_table() else {
        writeln!(out, "assess none")?;
        return Ok(());
    };
    write!(out, "assess {}", table.len())?;
    let mut drift = None;
    for r in table.records() {
        for scale in [1.0, 0.8] {
            meter.start(Phase::Assess);
            let a = policy.assess(r.fault, scaled(r.mode, scale), Some(acc));
            meter.stop(Phase::Assess);
            let a = a?;
            write!(
                out,
                " {:08x}:{:08x}:{:08x}:{}{}{}",
                a.loss.to_bits(),
                a.interval[0].to_bits(),
                a.interval[1].to_bits(),
                a.levels[0] as u8,
                a.levels[1] as u8,
                a.source as u8
            )?;
            drift = drift.or(a.drift);
        }
    }
    writeln!(out)?;
    if let Some(d) = drift {
        writeln!(out, "drift {:08x} {:08x} {}", d.value.to_bits(), d.threshold.to_bits(), u8::from(d.exceeded()))?;
    }
    Ok(())
}
