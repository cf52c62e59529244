//! Online fault detection, measured (`gnrel detect`, docs/detect.md): every single fault in
//! every mode injected at onsets spread over the episode, and nominal episodes on the robot as
//! built and under domain shifts, each watched by the runtime's detector
//! ([`gnrel_runtime::Detector`]) and three baselines on the same steps.
//!
//! * [`fit`]: a blob's detector profile from nominal episodes of its policy.
//! * [`baselines`]: the per-feature z-score, action-change and relevance-only detectors.
//! * [`report`]: detection, delay, isolation and false alarms (`detect.json`:
//!   [`report::DetectReport`]), the confusion matrix.
//! * [`story`]: what the detector said in one run, as `gnrel demo` tells it.
pub mod baselines;
pub mod fit;
pub mod report;
pub mod story;

use crate::faults::Conditions;
use crate::{Error, Result};
use baselines::Baselines;
use gnrel_models::RobotGraph;
use gnrel_models::controllers::DetectedRuntime;
use gnrel_models::episodes::{Observer, fixed_seeds, run_episodes};
use gnrel_models::fault::{Fault, Injection};
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{Episode, Transition};
use gnrel_models::shift::Shift;
use gnrel_models::written::{FaultName, ModeName};
use gnrel_runtime::Rule;
use gnrel_runtime::host::HostPolicy;
use gnrel_runtime::{Mode, Verdict};

/// Steps of one of `robot`'s episodes at most (its time limit).
pub fn episode_steps(robot: &Robot) -> usize {
    robot.episode_steps().min(gnrel_models::env::MAX_EPISODE_STEPS)
}

/// One step of unperturbed nominal episodes as the runtime saw it: the f32 observation, the
/// command it issued, and each component's and action's share of the step's relevance magnitude
/// (what the profile's thresholds and the baselines are calibrated on).
pub(crate) struct Recorded {
    pub(crate) episode: usize,
    pub(crate) obs: Vec<f32>,
    pub(crate) action: Vec<f32>,
    pub(crate) shares: Vec<f64>,
}

/// Each component's and each action's share of the step's relevance magnitude (components, then
/// actions; zeros when the relevance is all zero).
pub(crate) fn shares(rel: &gnrel_runtime::host::HostRelevance, components: usize, actions: usize) -> Vec<f64> {
    let mut v = vec![0.0; components + actions];
    for a in 0..actions {
        for c in 0..components {
            let m = f64::from(rel.get(a, c).abs());
            v[c] += m;
            v[components + a] += m;
        }
    }
    let total: f64 = v[components..].iter().sum();
    if total > 0.0 {
        v.iter_mut().for_each(|x| *x /= total);
    }
    v
}

/// Every step of `episodes` unperturbed nominal episodes of `policy` from seed `first` on the
/// runtime (the blob's ε-rule for the shares).
pub(crate) fn record_nominal(policy: &HostPolicy<'_>, conditions: &Conditions, first: u64, episodes: usize) -> Result<Vec<Recorded>> {
    let d = *policy.dims();
    let (na, nc) = (d.actions, d.components);
    let mut rec = Vec::new();
    let mut ctl = gnrel_models::controllers::ExplainedRuntime::new(policy.clone(), Rule::BlobEpsilon);
    let mut env = conditions.env(first, None, None)?;
    let mut watch = gnrel_models::episodes::OnStep(
        |episode, ctl: &mut gnrel_models::controllers::ExplainedRuntime<'_>, _: &Transition<'_>| -> Result<()> {
            let rt = ctl.runtime();
            rec.push(Recorded {
                episode,
                obs: rt.obs_f32().to_vec(),
                action: rt.workspace().action()[..na].to_vec(),
                shares: shares(ctl.relevance(), nc, na),
            });
            Ok(())
        },
    );
    run_episodes::<_, _, Error>(&mut env, &mut ctl, fixed_seeds(first, episodes), episode_steps(&conditions.robot), &mut watch)?;
    Ok(rec)
}

/// Where the faults of a detection sweep start: these shares of the episode's length, episode
/// `k` of a fault at share `k mod 4`.
pub const ONSET_SHARES: [f64; 4] = [0.1, 0.3, 0.5, 0.7];

/// The onset of episode `k` of a fault on `robot`.
pub fn onset(robot: &Robot, k: usize) -> usize {
    (ONSET_SHARES[k % ONSET_SHARES.len()] * episode_steps(robot) as f64).round() as usize
}

/// The shifts the nominal episodes are also run under by default: the assessment's single-factor
/// shifts (docs/faults.md, "Domain shift"), under which a detector must not report a fault.
pub const BENIGN_SHIFTS: [Shift; 6] =
    [Shift::Mass(1.25), Shift::Friction(0.7), Shift::Actuator(0.8), Shift::Damping(2.0), Shift::ObsNoise(0.1), Shift::ObsDelay];

/// What one detector said in one episode.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Call {
    /// Step of the first alarm at or after the onset (fault episodes), `None` without one. The
    /// fields after `changed_alarms` describe that alarm, or in a nominal episode the first
    /// false alarm.
    pub alarm: Option<usize>,
    /// Alarms raised before the onset (or in a nominal episode): false alarms (the detector is
    /// re-armed after each).
    pub false_alarms: usize,
    /// Those of them whose verdict was "conditions changed".
    pub changed_alarms: usize,
    /// The verdict at the alarm (`fault` or `conditions_changed`).
    pub verdict: Option<Verdict>,
    /// Its suspect and runner-up (`sensor:NAME`, `actuator:NAME`).
    pub suspect: Option<FaultName>,
    /// See `suspect`.
    pub runner_up: Option<FaultName>,
    /// The suspect's mode (`occluded`, `stuck`, `noisy=…`, `bias=…`, `blocked`, `weak=…`,
    /// `locked`, `limp`; strengths to two decimals), when told.
    pub mode: Option<ModeName>,
    /// The mode told [`SETTLE_STEPS`] steps after the alarm (or at the episode's end if sooner).
    pub mode_settled: Option<ModeName>,
    /// Confidence at the alarm.
    pub confidence: Option<f64>,
    /// Estimated onset.
    pub onset_estimate: Option<usize>,
    /// The suspect's share of the residual's excess energy at the alarm (the runtime's).
    pub explained: Option<f64>,
    /// Hypotheses at half their threshold or more at the alarm (the runtime's).
    pub elevated: Option<u16>,
}

/// A detector's verdict of one step, common to the runtime's and the baselines'.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepCall {
    /// Whether it alarms now.
    pub alarm: bool,
    /// Conditions changed rather than a fault.
    pub changed: bool,
    /// Suspect and runner-up.
    pub suspect: Option<Fault>,
    /// See `suspect`.
    pub runner_up: Option<Fault>,
    /// The suspect's mode.
    pub mode: Option<Mode>,
    /// Confidence.
    pub confidence: f32,
    /// Onset estimate.
    pub onset: usize,
    /// Share of the excess energy the suspect explains (the runtime's; 1 for baselines).
    pub explained: f32,
    /// Hypotheses at half their threshold or more.
    pub elevated: u16,
}

/// One episode's record of every detector.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Trial {
    /// The fault (`None`: a nominal episode).
    pub fault: Option<FaultName>,
    /// Its onset.
    pub onset: usize,
    /// The reset seed.
    pub seed: u64,
    /// Steps the episode ran.
    pub steps: usize,
    /// Whether it ended early (the robot fell).
    pub terminated: bool,
    /// The shift of a nominal episode under changed conditions (as `--shift` takes it).
    #[serde(with = "shift_text::option")]
    pub shift: Option<Shift>,
    /// Each detector's call, in [`DETECTORS`] order.
    pub calls: Vec<Call>,
    /// A nominal episode under a shift follows one commissioning episode under it (the robot
    /// known healthy under its new conditions; the runtime's detector learns them,
    /// [`gnrel_runtime::Detector::learn`]; the baselines do not): its steps.
    pub commissioned_steps: Option<usize>,
}

/// Seed offset of a shifted nominal episode's commissioning episode.
pub const WARMUP_SEED_OFFSET: u64 = 1_000_000;

/// Steps after the alarm at which the mode told is recorded again (`mode_settled`): the mode's
/// statistics need a few steps of the fault.
pub const SETTLE_STEPS: usize = 10;

/// A detector of a sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detector {
    /// The runtime's ([`gnrel_runtime::Detector`]).
    Runtime,
    /// The per-feature z-score baseline.
    Zscore,
    /// The action-change baseline.
    ActionChange,
    /// The relevance-only baseline.
    Relevance,
}

impl Detector {
    /// Its name in reports: `runtime`, `zscore`, `action_change`, `relevance`.
    pub const fn name(self) -> &'static str {
        match self {
            Detector::Runtime => "runtime",
            Detector::Zscore => "zscore",
            Detector::ActionChange => "action_change",
            Detector::Relevance => "relevance",
        }
    }
}

impl std::fmt::Display for Detector {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.name())
    }
}

/// The detectors of a sweep, in report order: the runtime's, then the baselines.
pub const DETECTORS: [Detector; 4] = [Detector::Runtime, Detector::Zscore, Detector::ActionChange, Detector::Relevance];

/// A shift written as `--shift` takes it (`mass=1.25`), in the trials and the report's rows.
pub(crate) mod shift_text {
    use gnrel_models::shift::Shift;
    pub(crate) fn serialize<S: serde::Serializer>(v: &Shift, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&v.name())
    }
    pub(crate) fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Shift, D::Error> {
        let text: String = serde::Deserialize::deserialize(d)?;
        Shift::parse(&text).map_err(serde::de::Error::custom)
    }
    /// The same of an optional shift.
    pub(crate) mod option {
        use gnrel_models::shift::Shift;
        pub(crate) fn serialize<S: serde::Serializer>(v: &Option<Shift>, s: S) -> Result<S::Ok, S::Error> {
            match v {
                Some(x) => s.serialize_some(&x.name()),
                None => s.serialize_none(),
            }
        }
        pub(crate) fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Shift>, D::Error> {
            let text: Option<String> = serde::Deserialize::deserialize(d)?;
            text.map(|t| Shift::parse(&t).map_err(serde::de::Error::custom)).transpose()
        }
    }
}

/// Watches one episode: every detector's calls.
struct Watch<'g> {
    graph: &'g RobotGraph,
    onset: usize,
    baselines: Baselines,
    calls: Vec<Call>,
    /// Armed: no alarm yet (at or after the onset).
    done: Vec<bool>,
}

fn name_of(graph: &RobotGraph, f: Fault) -> FaultName {
    FaultName::target(f, graph)
}

/// A told mode as written, its strength to two decimals (`noisy=0.53`, `blocked`).
fn mode_name(f: Fault, m: Mode) -> ModeName {
    ModeName::rounded(f, m, 2)
}

impl Watch<'_> {
    /// Records detector `d`'s call of step `t`; returns whether to re-arm it (a false alarm).
    fn record(&mut self, d: usize, t: usize, c: &StepCall) -> bool {
        if self.done[d] {
            // The mode as it settles, while the suspect stays the one of the alarm.
            let call = &mut self.calls[d];
            if let Some(a) = call.alarm
                && t <= a + SETTLE_STEPS
                && c.suspect.map(|f| name_of(self.graph, f)) == call.suspect
            {
                call.mode_settled = c.suspect.zip(c.mode).map(|(f, m)| mode_name(f, m));
            }
            return false;
        }
        if !c.alarm {
            return false;
        }
        let early = t < self.onset;
        let first_false = early && self.calls[d].false_alarms == 0;
        if early {
            self.calls[d].false_alarms += 1;
            self.calls[d].changed_alarms += usize::from(c.changed);
            if !first_false {
                return true;
            }
        } else {
            self.done[d] = true;
        }
        let g = self.graph;
        self.calls[d] = Call {
            alarm: (!early).then_some(t),
            false_alarms: self.calls[d].false_alarms,
            changed_alarms: self.calls[d].changed_alarms,
            verdict: Some(if c.changed { Verdict::ConditionsChanged } else { Verdict::Fault }),
            suspect: c.suspect.map(|f| name_of(g, f)),
            runner_up: c.runner_up.map(|f| name_of(g, f)),
            mode: c.suspect.zip(c.mode).map(|(f, m)| mode_name(f, m)),
            mode_settled: c.suspect.zip(c.mode).map(|(f, m)| mode_name(f, m)),
            confidence: Some(f64::from(c.confidence)),
            onset_estimate: Some(c.onset),
            explained: Some(f64::from(c.explained)),
            elevated: Some(c.elevated),
        };
        early
    }
}

impl<'b> Observer<DetectedRuntime<'b>> for Watch<'_> {
    type Error = Error;
    fn step(&mut self, _: usize, ctl: &mut DetectedRuntime<'b>, tr: &Transition<'_>) -> Result<()> {
        let t = tr.t;
        let status = *ctl.status().ok_or_else(|| Error::BadInput("the detector saw no step".into()))?;
        let ours = StepCall {
            alarm: status.alarm_step.is_some(),
            changed: status.verdict == Verdict::ConditionsChanged,
            suspect: status.suspect.map(|s| s.fault),
            runner_up: status.runner_up.map(|s| s.fault),
            mode: status.suspect.and_then(|s| s.mode),
            confidence: status.confidence,
            onset: status.suspect.map_or(t, |s| s.onset as usize),
            explained: status.explained,
            elevated: status.elevated,
        };
        if self.record(0, t, &ours) {
            ctl.reset();
        }
        let rt = ctl.explained().runtime();
        let n = rt.policy().dims().actions;
        let calls = self.baselines.step(rt.obs_f32(), &rt.workspace().action()[..n], ctl.explained().relevance());
        for (k, c) in calls.iter().enumerate() {
            if self.record(k + 1, t, c) {
                self.baselines.rearm(k);
            }
        }
        Ok(())
    }
    fn end(&mut self, _: usize, ctl: &mut DetectedRuntime<'b>, _: &Episode) -> Result<()> {
        ctl.reset();
        self.baselines.reset();
        Ok(())
    }
}

/// How a detection sweep runs.
#[derive(Clone, Debug)]
pub struct Plan {
    /// Episodes per fault (their onsets cycle through [`ONSET_SHARES`]) and nominal episodes
    /// per condition.
    pub episodes: usize,
    /// First reset seed.
    pub seed: u64,
    /// The shifts nominal episodes also run under.
    pub shifts: Vec<Shift>,
    /// Threads (the report is the same on any number).
    pub threads: usize,
}

/// The episodes of one item of work: a fault (or none) on a condition.
struct Item {
    fault: Option<Injection>,
    shift: Option<Shift>,
}

/// The detector `gnrel detect` measures on `policy` (its blob's bytes `blob`, named `name`): the
/// blob's own profile, or with `refit` (or none in the blob) one fitted here by `plan` from
/// nominal episodes; the blob with that profile, where it came from, and the baselines,
/// calibrated on the very episodes the profile's thresholds came from with its penalty and cap
/// (and the fit's margin).
pub fn prepare(
    policy: &HostPolicy<'_>,
    blob: &[u8],
    name: &str,
    refit: bool,
    plan: &fit::FitPlan,
    conditions: &Conditions,
) -> Result<(Vec<u8>, report::ProfileSource, Baselines)> {
    let (bytes, source) = match policy.detector() {
        Some(_) if !refit => (blob.to_vec(), report::ProfileSource::Blob),
        _ => {
            eprintln!(
                "{name}: fitting a detector profile from nominal episodes at seed {} (gnrel calibrate --detector writes it into the blob)",
                plan.seed
            );
            let fitted = fit::fit(policy, conditions, plan)?;
            (fit::with_profile(policy, &fitted.bytes)?, report::ProfileSource::Fitted)
        }
    };
    let baselines = {
        let profiled = HostPolicy::parse(&bytes).map_err(|e| Error::BadInput(format!("{name}: the profiled blob: {e}")))?;
        let Some(p) = profiled.detector() else { return Err(Error::BadInput(format!("{name}: no detector profile"))) };
        let k = p.params();
        let base_plan = fit::FitPlan { params: gnrel_runtime::DetectorParams { kappa: k.kappa, cap: k.cap, ..plan.params }, ..*plan };
        Baselines::calibrate(policy, conditions, u64::from(p.seed()), usize::from(p.episodes()), &base_plan)?
    };
    Ok((bytes, source, baselines))
}

/// Runs the detection sweep of `policy` (whose detector profile `profiled` holds: the same
/// weights) on `robot`, with `baselines` calibrated beforehand; every trial in sweep order.
pub fn run(policy: &HostPolicy<'_>, profiled: &HostPolicy<'_>, robot: &Robot, baselines: &Baselines, plan: &Plan) -> Result<Vec<Trial>> {
    let graph = RobotGraph::for_robot(robot)?;
    let nominal = Conditions::nominal(robot);
    let spread = gnrel_models::episodes::nominal_spread(policy, robot, plan.episodes, plan.seed)?;
    let mut items: Vec<Item> =
        crate::faults::sweep::faults(&graph, false).into_iter().map(|f| Item { fault: Some(f), shift: None }).collect();
    items.push(Item { fault: None, shift: None });
    items.extend(plan.shifts.iter().map(|s| Item { fault: None, shift: Some(s.clone()) }));
    let trials = crate::par::map(&items, plan.threads, |item| -> Result<Vec<Trial>> {
        let conditions = match &item.shift {
            Some(s) => Conditions::shifted(policy, robot, s.clone(), plan.episodes, plan.seed)?,
            None => nominal.clone(),
        };
        let mut out = Vec::with_capacity(plan.episodes);
        for (k, seed) in fixed_seeds(plan.seed, plan.episodes).enumerate() {
            let (inj, at) = match item.fault {
                Some(f) => {
                    let at = onset(robot, k);
                    (Some(f.at(at)), at)
                }
                None => (None, usize::MAX),
            };
            let mut env = conditions.env(seed, inj, Some(spread.clone()))?;
            let mut ctl = DetectedRuntime::new(policy.clone(), profiled.clone(), Rule::BlobEpsilon)?;
            let commissioned_steps = match &item.shift {
                Some(_) => {
                    ctl.set_learning(true);
                    let w = seed.wrapping_add(WARMUP_SEED_OFFSET);
                    let mut quiet = gnrel_models::episodes::Unobserved;
                    let eps: Vec<Episode> =
                        run_episodes::<_, _, Error>(&mut env, &mut ctl, std::iter::once(w), episode_steps(robot), &mut quiet)?;
                    ctl.set_learning(false);
                    ctl.reset();
                    Some(eps.iter().map(|e| e.steps).sum())
                }
                None => None,
            };
            let mut watch = Watch {
                graph: &graph,
                onset: at,
                baselines: baselines.clone(),
                calls: vec![Call::none(); DETECTORS.len()],
                done: vec![false; DETECTORS.len()],
            };
            let eps = run_episodes::<_, _, Error>(&mut env, &mut ctl, std::iter::once(seed), episode_steps(robot), &mut watch)?;
            let ep = eps.into_iter().next().ok_or_else(|| Error::BadInput("no episode ran".into()))?;
            out.push(Trial {
                fault: inj.map(|f| FaultName::of(f.at(0), &graph)),
                onset: if inj.is_some() { at } else { 0 },
                seed,
                steps: ep.steps,
                terminated: matches!(ep.end, gnrel_models::rollout::End::Terminated),
                shift: item.shift.clone(),
                calls: watch.calls,
                commissioned_steps,
            });
        }
        Ok(out)
    })?;
    Ok(trials.into_iter().flatten().collect())
}

impl Call {
    /// No alarm, no false alarm.
    pub fn none() -> Self {
        Call {
            alarm: None,
            false_alarms: 0,
            changed_alarms: 0,
            verdict: None,
            suspect: None,
            runner_up: None,
            mode: None,
            mode_settled: None,
            confidence: None,
            onset_estimate: None,
            explained: None,
            elevated: None,
        }
    }
}
