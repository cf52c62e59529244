//! Fault sweeps: what every single fault of a robot costs its policy, against what the
//! runtime's severity and every other read-out predicted (`gnrel faults`, docs/faults.md).
//!
//! * [`nominal`]: the fault-free episodes on the runtime, accumulating the runtime's severity
//!   and feeding every [`predictors::Predictor`] on the same steps.
//! * [`sweep`]: every fault in every mode, on the same reset seeds.
//! * [`critic`]: a training checkpoint's critics as a host-side predictor of a fault's cost,
//!   on the nominal [`steps`].
//! * [`report`]: correlations and the typed `faults.json` ([`FaultsReport`]), its CSV and
//!   scatter.
pub mod critic;
pub mod nominal;
pub mod predictors;
pub mod report;
pub mod steps;
pub mod sweep;

pub use report::{FaultRecord, FaultsReport, Kind};

use crate::Result;
use gnrel_models::RobotGraph;
use gnrel_models::controllers::DetectedRuntime;
use gnrel_models::env::Env;
use gnrel_models::env::MAX_EPISODE_STEPS;
use gnrel_models::episodes::{Outcome, Unobserved, fixed_seeds, run_episodes};
use gnrel_models::fault::{FaultyEnv, Injection};
use gnrel_models::robot::Robot;
use gnrel_models::shift::{Factors, Shift};
use gnrel_runtime::Rule;
use gnrel_runtime::host::HostPolicy;

/// What a robot can tell of its conditions after one more fault-free episode
/// ([`Conditions::watched`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Watched {
    /// The detector's physics read-out so far ([`gnrel_runtime::Detector::conditions`]: the
    /// as-built model's mean residual energy per feature, 1 nominally; kept over the episodes).
    pub physics: f64,
    /// This episode's relevance drift from the fault table's profile (with a table).
    pub drift: Option<f64>,
    /// Whether it exceeds the table's drift threshold: the table's assessment is not for
    /// these conditions.
    pub drift_exceeded: Option<bool>,
}

/// The robot a sweep runs on: as built, or under a domain shift (`gnrel_models::shift`).
#[derive(Clone, Debug)]
pub struct Conditions {
    /// The robot.
    pub robot: Robot,
    /// The shift, if any.
    pub shift: Option<Shift>,
    factors: Factors,
    /// The observation noise's unit: the policy's nominal spread on the robot as built.
    unit: Option<Vec<f64>>,
}

impl Conditions {
    /// `robot` as built.
    pub fn nominal(robot: &Robot) -> Self {
        Conditions { robot: robot.clone(), shift: None, factors: Factors::NONE, unit: None }
    }

    /// `robot` under `shift`; an observation-noise shift measures its unit, `policy`'s nominal
    /// spread on the robot as built, over `episodes` episodes from `seed`. A physical change the
    /// robot's model cannot take (a payload on a body it does not have) is refused here, before
    /// any episode.
    pub fn shifted(policy: &HostPolicy<'_>, robot: &Robot, shift: Shift, episodes: usize, seed: u64) -> Result<Self> {
        Self::check(robot, &shift)?;
        let factors = shift.factors();
        let unit =
            if factors.obs_noise > 0.0 { Some(gnrel_models::episodes::nominal_spread(policy, robot, episodes, seed)?) } else { None };
        Ok(Conditions { robot: robot.clone(), shift: Some(shift), factors, unit })
    }

    /// What the shift changes.
    pub fn factors(&self) -> &Factors {
        &self.factors
    }

    /// Refuses a physical change `robot`'s model cannot take (a payload on a body it does not
    /// have): the model is loaded and changed once, before any episode.
    pub fn check(robot: &Robot, shift: &Shift) -> Result<()> {
        let factors = shift.factors();
        if factors.physical() {
            Env::shifted(robot, 0, &factors)?;
        }
        Ok(())
    }

    /// Fault-free episodes of `policy` under these conditions on the runtime, watched as a
    /// robot would watch them while commissioned (`gnrel eval --shift`): the outcomes and, per
    /// episode, [`Watched`]. Refused for a blob without a detector profile.
    pub fn watched(&self, policy: &HostPolicy<'_>, episodes: usize, seed: u64) -> Result<(Vec<Outcome>, Vec<Watched>)> {
        let mut env = self.env(seed, None, None)?;
        let mut ctl = DetectedRuntime::new(policy.clone(), policy.clone(), Rule::BlobEpsilon)?;
        ctl.set_learning(true);
        let (mut outcomes, mut watched) = (Vec::with_capacity(episodes), Vec::with_capacity(episodes));
        for s in fixed_seeds(seed, episodes) {
            ctl.reset();
            let eps = run_episodes::<_, _, crate::Error>(&mut env, &mut ctl, std::iter::once(s), MAX_EPISODE_STEPS, &mut Unobserved)?;
            outcomes.extend(gnrel_models::episodes::outcomes(eps)?);
            let acc = ctl.explained_mut().take_accumulator();
            let drift = match (policy.fault_table(), nominal::Profile::of(&acc)) {
                (Some(t), Some(live)) => {
                    let recorded = report::TableRecord::recorded_profile(t, live.sensor.len(), live.actuator.len());
                    let d = live.drift_from(&recorded);
                    Some((d, d > f64::from(t.drift_threshold())))
                }
                _ => None,
            };
            watched.push(Watched {
                physics: f64::from(ctl.detector().conditions().0),
                drift: drift.map(|d| d.0),
                drift_exceeded: drift.map(|d| d.1),
            });
        }
        Ok((outcomes, watched))
    }

    /// The environment of an episode batch from `seed`, with `injection` (noisy and biased
    /// sensors in units of `spread`).
    pub fn env(&self, seed: u64, injection: Option<Injection>, spread: Option<Vec<f64>>) -> Result<FaultyEnv> {
        let env = Env::shifted(&self.robot, seed, &self.factors)?;
        Ok(FaultyEnv::new(env, injection, spread)?.shifted(&self.factors, self.unit.clone())?)
    }
}

/// What a sweep reports as it goes (a progress bar): each stage, and each episode batch done
/// (the nominal episodes one by one, then one per fault).
pub trait Progress {
    /// A new stage begins (`what`: the nominal run, the critics, a fault's name).
    fn stage(&self, what: &str);
    /// One more unit done.
    fn advance(&self);
}

/// A finished sweep: the nominal run, every fault's row, and what the critics said.
pub struct Sweep {
    /// The nominal episodes and every predictor's scores (the critics' per-component score
    /// among them when given).
    pub nominal: nominal::Nominal,
    /// Every fault, in sweep order, with the critics' in-mode loss when given.
    pub rows: Vec<report::Row>,
    /// The critics' evaluation, when given.
    pub critic: Option<critic::Evaluation>,
    /// The uniformly random policy on the same seeds.
    pub random: report::NominalRecord,
}

/// How a sweep runs: `episodes` per condition from `seed`, `thesis_only` (occluded and blocked
/// only), every fault from step `onset` of each episode, on `threads` threads (the report is the
/// same on any number).
#[derive(Clone, Copy, Debug)]
pub struct Plan {
    /// Episodes per condition.
    pub episodes: usize,
    /// Seed of the first episode.
    pub seed: u64,
    /// Only the thesis's modes.
    pub thesis_only: bool,
    /// Threads.
    pub threads: usize,
    /// The step every fault starts at (0: the first).
    pub onset: usize,
    /// Settle the levels ([`settle`]): the nominal and random runs take this many episodes, and
    /// each fault gets more batches of `episodes` (the next seeds) while its own loss interval
    /// ([`decided`]) spans a band edge, up to this many in all.
    pub settle: Option<usize>,
}

/// Refuses a `--settle` cap below the first batch of `episodes` (it could never add one);
/// returns the episodes of the nominal run (the cap when settling).
pub fn check_settle(cap: Option<usize>, episodes: usize) -> Result<usize> {
    match cap {
        Some(c) if c < episodes => Err(crate::Error::BadInput(format!("--settle {c} is fewer episodes than --episodes {episodes}"))),
        c => Ok(c.unwrap_or(episodes)),
    }
}

/// Whether the fault's own loss interval — its returns' on `scale`, without the nominal mean's
/// uncertainty, which every fault shares and the settled nominal run bounds — lies inside one
/// band.
pub fn decided(returns: &[f64], scale: report::Scale) -> bool {
    let (mean, ci95) = crate::stats::mean_ci95(returns);
    let (loss, half) = (scale.loss(mean), report::Scale { nominal_ci95: 0.0, ..scale }.loss_ci95(ci95));
    gnrel_runtime::loss_level((loss - half) as f32) == gnrel_runtime::loss_level((loss + half) as f32)
}

/// Runs more episodes of every fault of `measured` whose level is not [`decided`] on `scale`: a
/// batch of `batch` episodes at a time on the seeds after its last, until it is decided or has
/// `cap` episodes. Deterministic: a fault's batches depend on its own returns alone.
#[allow(clippy::too_many_arguments)]
pub fn settle(
    policy: &HostPolicy<'_>,
    conditions: &Conditions,
    mut measured: Vec<sweep::Measured>,
    scale: report::Scale,
    (batch, seed, cap): (usize, u64, usize),
    spread: &[f64],
    threads: usize,
    progress: &(dyn Progress + Sync),
) -> Result<Vec<sweep::Measured>> {
    loop {
        let open: Vec<usize> =
            (0..measured.len()).filter(|&i| measured[i].returns.len() < cap && !decided(&measured[i].returns, scale)).collect();
        if open.is_empty() || batch == 0 {
            return Ok(measured);
        }
        progress.stage(&format!("settling {} fault level(s) (up to {cap} episodes each)", open.len()));
        let more = crate::par::map(&open, threads, |&i| {
            let have = measured[i].returns.len();
            sweep::measure(policy, conditions, measured[i].injection, batch.min(cap - have), seed + have as u64, spread)
        })?;
        for (&i, m) in open.iter().zip(more) {
            measured[i].extend(m);
        }
    }
}

/// Units of work a sweep of `faults` faults over `episodes` episodes reports.
pub fn work(episodes: usize, faults: usize) -> u64 {
    (episodes + 1 + faults) as u64
}

/// Sweeps `policy` on `conditions`' robot by `plan`: the nominal episodes from its seed, the
/// random policy's, then every fault of [`sweep::faults`] on the same seeds, with the training
/// `critic`'s value loss when given.
pub fn run(
    policy: &HostPolicy<'_>,
    conditions: &Conditions,
    plan: Plan,
    critic: Option<&mut critic::Critic>,
    progress: &(dyn Progress + Sync),
) -> Result<Sweep> {
    let Plan { episodes, seed, thesis_only, threads, onset, settle: cap } = plan;
    // The loss scale's runs: settled, the cap's episodes.
    let scale_episodes = check_settle(cap, episodes)?;
    let graph = RobotGraph::for_robot(&conditions.robot)?;
    let faults: Vec<Injection> = sweep::faults(&graph, thesis_only).into_iter().map(|f| f.at(onset)).collect();
    // Each fault's episodes are a pure function of their own seeds, and results are kept in
    // sweep order, so the report is the same on any number of threads. The faults that need no
    // nominal spread (all but noisy and biased sensors) and the random policy's episodes run
    // beside the nominal episodes; the rest follow on every thread.
    let (free, need): (Vec<usize>, Vec<usize>) = (0..faults.len()).partition(|&i| !faults[i].needs_spread());
    let measure_at = |i: &usize, spread: &[f64]| -> Result<sweep::Measured> {
        let m = sweep::measure(policy, conditions, faults[*i], episodes, seed, spread)?;
        progress.advance();
        Ok(m)
    };
    let random_run = || -> Result<report::NominalRecord> {
        let r = gnrel_models::episodes::random_episodes(conditions.env(seed, None, None)?, scale_episodes, seed)?;
        progress.advance();
        Ok(report::NominalRecord::of(&r))
    };
    progress.stage(&format!("nominal episodes (relevance, baselines), {} faults on {threads} thread(s)", faults.len()));
    let record = critic.is_some();
    let (nominal, early, random) = if threads > 1 {
        std::thread::scope(|s| {
            let nominal = s.spawn(|| nominal::measure(policy, conditions, scale_episodes, seed, record, &|| progress.advance()));
            let random = random_run();
            let early = crate::par::map(&free, threads - 1, |i| measure_at(i, &[]));
            let nominal = nominal.join().map_err(|_| crate::Error::BadInput("the nominal episodes' thread panicked".into()))?;
            Ok::<_, crate::Error>((nominal?, early?, random?))
        })?
    } else {
        let nominal = nominal::measure(policy, conditions, scale_episodes, seed, record, &|| progress.advance())?;
        let random = random_run()?;
        let early = crate::par::map(&free, 1, |i| measure_at(i, &[]))?;
        (nominal, early, random)
    };
    let mut nominal = nominal;
    let late = crate::par::map(&need, threads, |i| measure_at(i, &nominal.spread))?;
    let mut slots: Vec<Option<sweep::Measured>> = (0..faults.len()).map(|_| None).collect();
    for (i, m) in free.iter().zip(early).chain(need.iter().zip(late)) {
        slots[*i] = Some(m);
    }
    let measured: Vec<sweep::Measured> = slots.into_iter().flatten().collect();
    let (nominal_mean, nominal_ci95) = crate::stats::mean_ci95(&nominal.returns);
    let scale = report::Scale { nominal: nominal_mean, nominal_ci95, random: random.return_mean };
    let measured = match cap {
        Some(cap) => settle(policy, conditions, measured, scale, (episodes, seed, cap), &nominal.spread, threads, progress)?,
        None => measured,
    };
    let evaluation = match (critic, &nominal.steps) {
        (Some(c), Some(steps)) => {
            progress.stage("the critics' value loss of every fault in its mode");
            let on = critic::Counterfactuals { policy, graph: &graph, steps, spread: &nominal.spread, faults: &faults, seed };
            Some(critic::evaluate(c, &on)?)
        }
        _ => None,
    };
    if let Some(e) = &evaluation {
        nominal.predictors.push((report::CRITIC_COMPONENT, e.component.clone()));
    }
    let mut rows = report::rows(policy, &graph, &nominal, scale, &measured)?;
    for (row, &loss) in rows.iter_mut().zip(evaluation.iter().flat_map(|e| &e.in_mode)) {
        row.critic_in_mode = Some(loss);
    }
    Ok(Sweep { nominal, rows, critic: evaluation, random })
}
