//! A Ray study's products (`tools/study/gnrel_study.py`, `gnrel study-report`): the plan the
//! driver writes (`study.json`: [`StudyPlan`]), what each job leaves (`summary.json`,
//! `curve.jsonl`, the driver's `jobs.jsonl` and `sessions.jsonl`), and the report computed from
//! them ([`StudyReport`], `report.json`, schema `gnrel-study-report` v1, documented in
//! `tools/study/README.md`): learning curves with standard errors, final returns with 95 %
//! confidence intervals, Welch p-value matrices, and the runtime's severity against the
//! zero-shot and the adapted drop.
use crate::faults::FaultsReport;
use crate::stats::{mean, mean_ci95, permutation_p, spearman, std_err, welch};
use crate::{Error, Ordered, Result, seeds};
use gnrel_trainer::summary::Summary;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// `report.json`'s schema name.
pub const SCHEMA: &str = "gnrel-study-report";
/// Its version.
pub const SCHEMA_VERSION: u32 = 1;
/// Permutation rounds of the Spearman p-values (seeded: the report reproduces).
pub const ROUNDS: usize = 20_000;
/// The largest `study.json`, `summary.json` or line file read.
pub const MAX_BYTES: u64 = 64 << 20;

/// `study.json`, as the driver writes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyPlan {
    /// The study file's settings.
    pub study: StudySpec,
    /// The study file.
    pub study_file: String,
    /// Every job, in order.
    pub jobs: Vec<Job>,
    /// The policy or checkpoint fine-tuned from (its path and SHA-256).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy_source: Option<PolicySource>,
}

/// A study file's settings (tools/study/README.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudySpec {
    /// The study's name.
    pub name: String,
    /// The robot.
    pub robot: String,
    /// The robot file of a robot from a user's file (absolute path, as the driver resolved it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_file: Option<String>,
    /// Seeds of every condition.
    pub seeds: Vec<u64>,
    /// `"all"` or a list of faults.
    pub faults: FaultList,
    /// Whether the fault-free condition runs too.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nominal: Option<bool>,
    /// `fine-tune` or `scratch`.
    pub mode: String,
    /// What fine-tuning starts from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<String>,
    /// Environment steps per run.
    pub steps: u64,
    /// Steps between periodic evaluations.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_every: Option<u64>,
    /// Episodes per periodic evaluation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_episodes: Option<u64>,
    /// More `gnrel train` flags, by name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub train: Option<Ordered<FlagValue>>,
}

/// A study's faults: every one of the robot, or a list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FaultList {
    /// `"all"`.
    Every(String),
    /// Faults as written (`sensor:torso`, …).
    List(Vec<String>),
}

/// The value of a `gnrel train` flag in a study file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum FlagValue {
    /// A switch.
    Bool(bool),
    /// A count.
    Int(i64),
    /// A number.
    Float(f64),
    /// A name or path.
    Text(String),
    /// A list (e.g. hidden layer sizes).
    List(Vec<FlagValue>),
}

/// One job of the plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Job {
    /// Its condition (`nominal`, `sensor:torso`, …).
    pub condition: String,
    /// Its seed.
    pub seed: u64,
    /// Its run directory, relative to the study directory.
    pub out: String,
    /// Its `gnrel` arguments.
    pub args: Vec<String>,
}

/// `policy_source`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicySource {
    /// The file.
    pub path: String,
    /// Its SHA-256.
    pub sha256: String,
}

/// `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyReport {
    /// [`SCHEMA`].
    pub schema: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The study's settings.
    pub study: StudySpec,
    /// Steps per run.
    pub steps: u64,
    /// Every condition.
    pub conditions: Vec<ConditionReport>,
    /// Welch p-values of the final returns between conditions.
    pub welch: WelchMatrix,
    /// The severity section (`--faults`), `null` without one.
    pub severity: Option<SeveritySection>,
    /// Ray's overhead and the wall time.
    pub timing: Timing,
}

/// One condition of the report.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConditionReport {
    /// Its name.
    pub condition: String,
    /// `nominal`, `sensor` or `actuator`.
    pub kind: ConditionKind,
    /// Its seeds.
    pub seeds: Vec<u64>,
    /// Each seed's final mean return.
    pub final_returns: Vec<f64>,
    /// Their mean.
    pub final_mean: f64,
    /// Its 95 % confidence interval.
    pub final_ci95: [f64; 2],
    /// Its standard error.
    pub final_std_err: f64,
    /// Mean and standard error over seeds at every evaluation every seed reached.
    pub curve: Vec<CurvePoint>,
}

/// A point of a condition's curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// Environment step.
    pub step: u64,
    /// Mean evaluation return over seeds.
    pub mean: f64,
    /// Its standard error.
    pub std_err: f64,
}

/// `welch`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WelchMatrix {
    /// Row and column conditions.
    pub conditions: Vec<String>,
    /// `p[i][j]`; `null` on the diagonal and where undefined.
    pub p: Vec<Vec<Option<f64>>>,
    /// Which test.
    pub test: String,
}

/// `severity`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeveritySection {
    /// The `faults.json`, as given.
    pub faults_report: String,
    /// The policy it swept.
    pub policy: String,
    /// The nominal condition's final mean (what adapted drops are measured against).
    pub nominal_adapted_return: f64,
    /// One row per fault condition found in the report.
    pub rows: Vec<SeverityRow>,
    /// ρ per kind and pooled.
    pub spearman: SeveritySpearman,
}

/// A fault condition's predicted score and drops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeverityRow {
    /// The condition.
    pub condition: String,
    /// `sensor` or `actuator`.
    pub kind: ConditionKind,
    /// The runtime's severity score.
    pub predicted: f64,
    /// Zero-shot drop share (from the sweep).
    pub zero_shot_drop: f64,
    /// Share of the adapted nominal return lost after adaptation.
    pub adapted_drop: f64,
}

/// `spearman`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SeveritySpearman {
    /// Sensor conditions.
    pub sensor: RhoSet,
    /// Actuator conditions.
    pub actuator: RhoSet,
    /// Both.
    pub pooled: RhoSet,
}

/// The three correlations of one set of conditions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RhoSet {
    /// Severity vs zero-shot drop.
    pub predicted_vs_zero_shot: Option<Rho>,
    /// Severity vs adapted drop.
    pub predicted_vs_adapted: Option<Rho>,
    /// Zero-shot vs adapted drop.
    pub zero_shot_vs_adapted: Option<Rho>,
}

/// Spearman's ρ with its one-sided permutation p.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rho {
    /// ρ.
    pub rho: f64,
    /// p.
    pub p: f64,
    /// Points.
    pub n: usize,
}

/// `timing`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Job runs that finished.
    pub job_runs: usize,
    /// Their training seconds.
    pub train_seconds: f64,
    /// Their seconds in Ray's queue.
    pub queued_seconds: f64,
    /// Median hand-off between a job's end and the next start.
    pub handoff_seconds_median: Option<f64>,
    /// Driver sessions.
    pub sessions: usize,
    /// Their wall seconds.
    pub wall_seconds: f64,
    /// Their seconds starting Ray.
    pub ray_init_seconds: f64,
}

/// One seed's run of a condition.
pub struct Run {
    /// Its seed.
    pub seed: u64,
    /// `(step, eval/return_mean)` of every periodic evaluation.
    pub evals: Vec<(u64, f64)>,
    /// The final evaluation's mean return.
    pub final_return: f64,
}

/// All seeds of one condition.
pub struct Condition {
    /// Its name.
    pub name: String,
    /// Its runs.
    pub runs: Vec<Run>,
}

/// What a study's condition is: the nominal one, or a fault of a kind (serialised `nominal`,
/// `sensor`, `actuator`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ConditionKind {
    /// No fault.
    Nominal,
    /// A sensor fault.
    Sensor,
    /// An actuator fault.
    Actuator,
}

impl std::fmt::Display for ConditionKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ConditionKind::Nominal => "nominal",
            ConditionKind::Sensor => "sensor",
            ConditionKind::Actuator => "actuator",
        })
    }
}

impl Condition {
    /// Nominal, or the kind of the condition's fault.
    pub fn kind(&self) -> ConditionKind {
        match self.name.split(':').next() {
            Some("sensor") => ConditionKind::Sensor,
            Some("actuator") => ConditionKind::Actuator,
            _ => ConditionKind::Nominal,
        }
    }
    /// Each seed's final return.
    pub fn finals(&self) -> Vec<f64> {
        self.runs.iter().map(|r| r.final_return).collect()
    }
    /// Mean and standard error over seeds at every evaluation step all seeds reached, with the
    /// final evaluation as the last point.
    pub fn curve(&self, steps: u64) -> Vec<CurvePoint> {
        let mut by_step: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for r in &self.runs {
            for &(s, v) in &r.evals {
                by_step.entry(s).or_default().push(v);
            }
        }
        by_step.insert(steps, self.finals());
        by_step
            .into_iter()
            .filter(|(_, v)| v.len() == self.runs.len())
            .map(|(step, v)| CurvePoint { step, mean: mean(&v), std_err: std_err(&v) })
            .collect()
    }
}

/// A study's robot: the built-in `robot`, or the robot of `robot_file` (which must name `robot`).
pub(crate) fn study_robot(robot: &str, robot_file: Option<&str>) -> std::result::Result<gnrel_models::robot::Robot, String> {
    let r = match robot_file {
        Some(file) => gnrel_models::robot::Robot::load(std::path::Path::new(file)).map_err(|e| e.to_string())?,
        None => gnrel_models::robot::Robot::from_name(robot).map_err(|e| e.to_string())?,
    };
    if robot_file.is_some() && r.id() != robot {
        return Err(format!("the robot file names {}, the study {robot}", r.id()));
    }
    Ok(r)
}

pub(crate) fn read(path: &Path, what: &'static str) -> Result<Vec<u8>> {
    gnrel_files::read_bounded(path, MAX_BYTES, what).map_err(|e| Error::BadInput(e.to_string()))
}

impl StudyPlan {
    /// Reads `study.json` and checks it: a known robot, at least one job, every job's
    /// condition `nominal` or a fault of that robot, no (condition, seed) or run directory
    /// twice, and every run directory inside the study.
    pub fn read(path: &Path) -> Result<Self> {
        Self::parse(path, &read(path, "study plan")?)
    }

    /// [`StudyPlan::read`] of bytes already read from `path`.
    pub(crate) fn parse(path: &Path, bytes: &[u8]) -> Result<Self> {
        let plan: StudyPlan = serde_json::from_slice(bytes).map_err(|e| Error::bad_product(path, format!("not a study plan: {e}")))?;
        plan.check().map_err(|what| Error::bad_product(path, what))?;
        Ok(plan)
    }

    fn check(&self) -> std::result::Result<(), String> {
        let robot = study_robot(&self.study.robot, self.study.robot_file.as_deref())?;
        let graph = gnrel_models::RobotGraph::for_robot(&robot).map_err(|e| e.to_string())?;
        if self.jobs.is_empty() {
            return Err("no jobs".into());
        }
        let mut seen = std::collections::BTreeSet::new();
        let mut dirs = std::collections::BTreeSet::new();
        for job in &self.jobs {
            if job.condition != "nominal" {
                gnrel_models::fault::parse(&job.condition, &graph).map_err(|e| format!("job {} seed {}: {e}", job.condition, job.seed))?;
            }
            if !seen.insert((job.condition.clone(), job.seed)) {
                return Err(format!("the job {} seed {} appears twice (one run would count as two seeds)", job.condition, job.seed));
            }
            let out = Path::new(&job.out);
            let inside =
                !job.out.is_empty() && out.components().all(|c| matches!(c, std::path::Component::Normal(_))) && !out.is_absolute();
            if !inside {
                return Err(format!(
                    "the job {} seed {}: run directory {:?} is not a path inside the study",
                    job.condition, job.seed, job.out
                ));
            }
            if !dirs.insert(job.out.clone()) {
                return Err(format!("two jobs share the run directory {:?}", job.out));
            }
        }
        Ok(())
    }

    /// The robot's gymnasium id.
    pub fn robot_id(&self) -> String {
        gnrel_models::robot::Robot::from_name(&self.study.robot).map_or_else(|_| self.study.robot.clone(), |r| r.id().to_owned())
    }

    /// Every condition's runs, in the study's order; a job without a finished run is an error
    /// (the report is of a whole study).
    pub fn load(&self, study: &Path) -> Result<Vec<Condition>> {
        let steps = self.study.steps;
        let mut conditions: Vec<Condition> = Vec::new();
        for job in &self.jobs {
            let dir = study.join(&job.out);
            let summary_path = dir.join("summary.json");
            if !summary_path.is_file() {
                return Err(Error::BadInput(format!(
                    "{}: the job {} seed {} has not finished (no summary.json); run the study to its end first",
                    dir.display(),
                    job.condition,
                    job.seed
                )));
            }
            let summary: Summary = serde_json::from_slice(&read(&summary_path, "run summary")?)
                .map_err(|e| Error::bad_product(&summary_path, format!("not a run summary: {e}")))?;
            if summary.steps != steps {
                return Err(Error::bad_product(&summary_path, format!("{} steps, the study asks for {steps}", summary.steps)));
            }
            if !summary.final_eval.return_mean.is_finite() {
                return Err(Error::bad_product(&summary_path, "a final return that is not a finite number"));
            }
            let curve_path = dir.join("curve.jsonl");
            let curve = read(&curve_path, "learning curve")?;
            let evals =
                lines::<CurveLine>(&curve).filter_map(|l| Some((l.step?, l.eval_return_mean?))).filter(|e| e.1.is_finite()).collect();
            let run = Run { seed: job.seed, evals, final_return: summary.final_eval.return_mean };
            match conditions.iter_mut().find(|c| c.name == job.condition) {
                Some(c) => c.runs.push(run),
                None => conditions.push(Condition { name: job.condition.clone(), runs: vec![run] }),
            }
        }
        Ok(conditions)
    }
}

/// The lines of a JSON-lines file that parse as `T` (others, e.g. a torn last line, are
/// skipped).
fn lines<T: for<'de> Deserialize<'de>>(bytes: &[u8]) -> impl Iterator<Item = T> + '_ {
    bytes.split(|&b| b == b'\n').filter_map(|l| serde_json::from_slice(l).ok())
}

/// What the report reads of a `curve.jsonl` line.
#[derive(Deserialize)]
struct CurveLine {
    step: Option<u64>,
    #[serde(rename = "eval/return_mean")]
    eval_return_mean: Option<f64>,
}

/// What the report reads of a `jobs.jsonl` line.
#[derive(Deserialize)]
struct JobLine {
    returncode: Option<i64>,
    train_s: Option<f64>,
    queued_s: Option<f64>,
    start_time: Option<f64>,
    end_time: Option<f64>,
}

/// What the report reads of a `sessions.jsonl` line.
#[derive(Deserialize)]
struct SessionLine {
    wall_s: Option<f64>,
    ray_init_s: Option<f64>,
}

/// Ray's overhead and the wall time, from `jobs.jsonl` and `sessions.jsonl` (absent files
/// count as empty).
pub fn timing(study: &Path) -> Timing {
    let file = |f: &str| read(&study.join(f), "study log").unwrap_or_default();
    let (jobs_bytes, sessions_bytes) = (file("jobs.jsonl"), file("sessions.jsonl"));
    let jobs: Vec<JobLine> =
        lines::<JobLine>(&jobs_bytes).filter(|j| j.returncode == Some(0) && j.train_s.is_some_and(|t| t > 0.0)).collect();
    let sessions: Vec<SessionLine> = lines(&sessions_bytes).collect();
    // Ray's hand-off between jobs: for each job that started after another had ended, the time
    // from the latest such end to its start (scheduling, worker reuse, process start).
    let mut spans: Vec<(f64, f64)> = jobs.iter().filter_map(|j| Some((j.start_time?, j.end_time?))).collect();
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut gaps: Vec<f64> = spans
        .iter()
        .filter_map(|&(start, _)| spans.iter().map(|s| s.1).filter(|&end| end <= start).reduce(f64::max).map(|end| start - end))
        .collect();
    gaps.sort_by(f64::total_cmp);
    Timing {
        job_runs: jobs.len(),
        train_seconds: jobs.iter().filter_map(|j| j.train_s).sum(),
        queued_seconds: jobs.iter().filter_map(|j| j.queued_s).sum(),
        handoff_seconds_median: gaps.get(gaps.len() / 2).copied(),
        sessions: sessions.len(),
        wall_seconds: sessions.iter().filter_map(|s| s.wall_s).sum(),
        ray_init_seconds: sessions.iter().filter_map(|s| s.ray_init_s).sum(),
    }
}

/// ρ with its one-sided permutation p-value, or none below three points.
fn rho(x: &[f64], y: &[f64], seed: u64) -> Option<Rho> {
    (x.len() >= 3).then(|| Rho { rho: spearman(x, y), p: permutation_p(x, y, ROUNDS, seed), n: x.len() })
}

/// The severity section: per fault condition of the study found in the sweep (thesis modes:
/// occluded sensors, blocked actuators), the runtime's predicted score, the zero-shot drop share
/// and the share of the (adapted) nominal return lost after adaptation; Spearman ρ per kind and
/// pooled.
pub fn severity(path: &Path, report: &FaultsReport, plan: &StudyPlan, conditions: &[Condition]) -> Result<SeveritySection> {
    if report.env != plan.robot_id() {
        return Err(Error::bad_product(path, format!("a sweep of {}, the study is of {}", report.env, plan.robot_id())));
    }
    let nominal = conditions.iter().find(|c| c.kind() == ConditionKind::Nominal).map(|c| mean(&c.finals()));
    let Some(nominal) = nominal else {
        return Err(Error::BadInput("the study has no nominal condition to measure the drop after adaptation against".into()));
    };
    let mut rows = Vec::new();
    for c in conditions.iter().filter(|c| c.kind() != ConditionKind::Nominal) {
        // The condition as the study file names it, the fault as the sweep wrote it.
        let Some(e) = report.faults.iter().find(|e| e.fault.to_string() == c.name) else { continue };
        let adapted = (nominal - mean(&c.finals())) / nominal.abs().max(1e-9);
        rows.push(SeverityRow {
            condition: c.name.clone(),
            kind: c.kind(),
            predicted: e.predicted.score,
            zero_shot_drop: e.drop_share,
            adapted_drop: adapted,
        });
    }
    let set = |kind: Option<ConditionKind>| {
        let r: Vec<&SeverityRow> = rows.iter().filter(|r| kind.is_none_or(|k| r.kind == k)).collect();
        let (p, z, a): (Vec<f64>, Vec<f64>, Vec<f64>) = (
            r.iter().map(|r| r.predicted).collect(),
            r.iter().map(|r| r.zero_shot_drop).collect(),
            r.iter().map(|r| r.adapted_drop).collect(),
        );
        RhoSet {
            predicted_vs_zero_shot: rho(&p, &z, seeds::STUDY_ZERO_SHOT),
            predicted_vs_adapted: rho(&p, &a, seeds::STUDY_ADAPTED),
            zero_shot_vs_adapted: rho(&z, &a, seeds::STUDY_ZERO_VS_ADAPTED),
        }
    };
    let spearman =
        SeveritySpearman { sensor: set(Some(ConditionKind::Sensor)), actuator: set(Some(ConditionKind::Actuator)), pooled: set(None) };
    Ok(SeveritySection {
        faults_report: path.display().to_string(),
        policy: report.policy.clone(),
        nominal_adapted_return: nominal,
        rows,
        spearman,
    })
}

/// Every curve picture a `gnrel study-report` may have.
pub const CURVE_PICTURES: [&str; 3] = ["curves.png", "curves_sensor.png", "curves_actuator.png"];

/// The picture files: one of curves, or one per fault kind (each with the nominal condition).
pub fn pictures(conditions: &[Condition]) -> (Vec<ConditionKind>, Vec<&'static str>) {
    let kinds: Vec<ConditionKind> =
        [ConditionKind::Sensor, ConditionKind::Actuator].into_iter().filter(|k| conditions.iter().any(|c| c.kind() == *k)).collect();
    let names = if kinds.len() == 2 { CURVE_PICTURES[1..].to_vec() } else { CURVE_PICTURES[..1].to_vec() };
    (kinds, names)
}

impl StudyReport {
    /// Draws `gnrel study-report`'s curves and the p-value matrix into `staging`; returns
    /// `(file name, path)` of each.
    pub fn draw(&self, staging: &Path, title: &str, conditions: &[Condition]) -> Result<Vec<(String, std::path::PathBuf)>> {
        let report = self;
        let (kinds, names) = pictures(conditions);
        let steps = report.steps;
        let curve_of = |c: &Condition| (c.name.clone(), c.curve(steps).iter().map(|p| (p.step as f64, p.mean, p.std_err)).collect());
        let nominal: Vec<gnrel_plot::Curve> = conditions.iter().filter(|c| c.kind() == ConditionKind::Nominal).map(curve_of).collect();
        let mut drawn = Vec::new();
        for (k, name) in names.iter().enumerate() {
            let series: Vec<gnrel_plot::Curve> = if kinds.len() == 2 {
                nominal.iter().cloned().chain(conditions.iter().filter(|c| c.kind() == kinds[k]).map(curve_of)).collect()
            } else {
                conditions.iter().map(curve_of).collect()
            };
            let which = if kinds.len() == 2 { format!(" — {} faults", kinds[k]) } else { String::new() };
            let path = staging.join(name);
            gnrel_plot::curves(&path, &format!("{title}{which}"), "evaluation return (mean ± s.e. over seeds)", &series)
                .map_err(|e| Error::plot(&path, e))?;
            drawn.push(((*name).to_owned(), path));
        }
        // The p-values themselves in the cells (NaN where undefined: the diagonal), darker where
        // larger; short labels so that the columns do not overlap.
        let cells: Vec<Vec<f64>> = report.welch.p.iter().map(|r| r.iter().map(|v| v.unwrap_or(f64::NAN)).collect()).collect();
        let short: Vec<String> = report.welch.conditions.iter().map(|l| l.replace("sensor:", "s:").replace("actuator:", "a:")).collect();
        let short: Vec<&str> = short.iter().map(String::as_str).collect();
        let welch_png = staging.join("welch.png");
        let note = "cell = Welch t-test p of the final returns over seeds (light: the conditions differ); s: sensor, a: actuator fault";
        gnrel_plot::matrix(&welch_png, &format!("{title}: p-values"), ("condition →", "condition ↓"), &short, &short, &cells, note)
            .map_err(|e| Error::plot(&welch_png, e))?;
        drawn.push(("welch.png".into(), welch_png));
        Ok(drawn)
    }

    /// The printed summary (`gnrel study-report`): one line per condition, as wide as the longest condition (the arm's
    /// are `sensor:robot0:shoulder_lift_link`), two decimals when the returns are small (the arm's
    /// are a few units below 0), and the severity's correlations.
    pub fn text(&self, title: &str, conditions: &[Condition]) -> String {
        let report = self;
        let w = conditions.iter().map(|c| c.name.chars().count()).max().unwrap_or(0).max(28);
        let small = conditions.iter().flat_map(|c| c.finals()).all(|x| x.abs() < 100.0);
        let d = if small { 2 } else { 1 };
        let mut text = format!("{title}\n{:<w$} {:>5} {:>12} {:>22}\n", "condition", "seeds", "final mean", "95 % CI");
        for c in conditions {
            let (m, h) = mean_ci95(&c.finals());
            text += &format!("{:<w$} {:>5} {m:>12.d$} {:>22}\n", c.name, c.runs.len(), format!("[{:.d$}, {:.d$}]", m - h, m + h));
        }
        if let Some(s) = &report.severity {
            for (kind, set) in [("sensor", &s.spearman.sensor), ("actuator", &s.spearman.actuator), ("pooled", &s.spearman.pooled)] {
                let f = |r: &Option<Rho>| r.map_or("–".to_owned(), |r| format!("{:+.2} (p {:.3})", r.rho, r.p));
                text += &format!(
                    "severity ρ, {kind}: vs zero-shot drop {}, vs drop after adaptation {}\n",
                    f(&set.predicted_vs_zero_shot),
                    f(&set.predicted_vs_adapted)
                );
            }
        }
        text
    }

    /// The report of a loaded study, with its severity section when given.
    pub fn build(plan: &StudyPlan, conditions: &[Condition], severity: Option<SeveritySection>, timing: Timing) -> Self {
        let steps = plan.study.steps;
        let conds = conditions
            .iter()
            .map(|c| {
                let f = c.finals();
                let (m, h) = mean_ci95(&f);
                ConditionReport {
                    condition: c.name.clone(),
                    kind: c.kind(),
                    seeds: c.runs.iter().map(|r| r.seed).collect(),
                    final_std_err: std_err(&f),
                    final_returns: f,
                    final_mean: m,
                    final_ci95: [m - h, m + h],
                    curve: c.curve(steps),
                }
            })
            .collect();
        let n = conditions.len();
        let p = (0..n)
            .map(|i| {
                (0..n).map(|j| if i == j { None } else { welch(&conditions[i].finals(), &conditions[j].finals()).map(|w| w.2) }).collect()
            })
            .collect();
        StudyReport {
            schema: SCHEMA.into(),
            schema_version: SCHEMA_VERSION,
            study: plan.study.clone(),
            steps,
            conditions: conds,
            welch: WelchMatrix {
                conditions: conditions.iter().map(|c| c.name.clone()).collect(),
                p,
                test: "Welch's two-sided t-test of the final returns over seeds".into(),
            },
            severity,
            timing,
        }
    }

    /// The report as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// `final.csv`.
    pub fn final_csv(&self) -> String {
        let mut s = String::from("condition,kind,seeds,final_mean,ci95_low,ci95_high,std_err\n");
        for c in &self.conditions {
            let [lo, hi] = c.final_ci95;
            s += &format!("{},{},{},{:.3},{lo:.3},{hi:.3},{:.3}\n", c.condition, c.kind, c.seeds.len(), c.final_mean, c.final_std_err);
        }
        s
    }

    /// `welch.csv`.
    pub fn welch_csv(&self) -> String {
        let labels = &self.welch.conditions;
        let mut s = format!("condition,{}\n", labels.join(","));
        for (i, row) in self.welch.p.iter().enumerate() {
            let cells: Vec<String> = row.iter().map(|v| v.map_or(String::new(), |v| format!("{v:.4}"))).collect();
            s += &format!("{},{}\n", labels[i], cells.join(","));
        }
        s
    }
}
