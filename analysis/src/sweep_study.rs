//! A sweep study's products (`kind = "sweep"` in `tools/study/gnrel_study.py`): the plan the
//! driver writes (`study.json`: [`SweepPlan`], policies × shifts × seeds as `gnrel faults` jobs)
//! and the report over all of its sweeps ([`SweepStudyReport`], `report.json`, schema
//! `gnrel-sweep-study-report` v1, documented in `tools/study/README.md`): a row per sweep (the
//! nominal return, the severity's Spearman ρ against the measured loss per kind and pooled, the
//! share of faults whose printed level is their measured band), a summary per shift over every
//! policy and seed, and every fault's loss per shift over the policies and seeds, with 95 %
//! confidence intervals.
use crate::faults::FaultsReport;
use crate::stats::mean_ci95;
use crate::study::{FlagValue, StudyPlan, Timing, read, study_robot};
use crate::{Error, Ordered, Result};
use gnrel_models::shift::Shift;
use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::path::Path;

/// `report.json`'s schema name.
pub const SCHEMA: &str = "gnrel-sweep-study-report";
/// Its version.
pub const SCHEMA_VERSION: u32 = 1;
/// What a study is (`kind` in its file and in `study.json`; tools/study/README.md): training
/// runs under faults (`train`, the default) or fault sweeps of given policies (`sweep`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StudyKind {
    /// `gnrel train` jobs: one per (condition, seed).
    Train,
    /// `gnrel faults` jobs: one per (policy, shift, seed).
    Sweep,
}

/// `study.json` of a sweep study, as the driver writes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// The study file's settings, resolved.
    pub study: SweepSpec,
    /// The study file.
    pub study_file: String,
    /// Every job, in order.
    pub jobs: Vec<SweepJob>,
    /// The study's copy of every policy (`policies/LABEL.gnrl`): its label, source and SHA-256.
    pub policy_sources: Vec<PolicyCopy>,
    /// The study's robot, loaded once when the plan is read (not in the file).
    #[serde(skip)]
    pub robot: Option<gnrel_models::robot::Robot>,
}

/// A sweep study file's settings (tools/study/README.md), as the driver resolved them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSpec {
    /// The study's name.
    pub name: String,
    /// [`StudyKind::Sweep`].
    pub kind: StudyKind,
    /// The robot's gymnasium id.
    pub robot: String,
    /// The robot file of a robot from a user's file (absolute path).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub robot_file: Option<String>,
    /// Every policy's path (globs expanded).
    pub policies: Vec<String>,
    /// Their labels, in the same order.
    pub labels: Vec<String>,
    /// `none` (the robot as built) or a shift spec, as `gnrel faults --shift` takes it.
    pub shifts: Vec<String>,
    /// Each sweep's `--seed`.
    pub seeds: Vec<u64>,
    /// Each sweep's `--episodes`.
    pub episodes: usize,
    /// More `gnrel faults` flags, by name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<Ordered<FlagValue>>,
}

/// One `gnrel faults` job of the plan.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepJob {
    /// The policy's label.
    pub policy: String,
    /// `none` or the shift spec.
    pub shift: String,
    /// The sweep's seed.
    pub seed: u64,
    /// Its episodes per condition.
    pub episodes: usize,
    /// Its report directory, relative to the study directory.
    pub out: String,
    /// Its `gnrel` arguments.
    pub args: Vec<String>,
}

/// `policy_sources[]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyCopy {
    /// The label jobs name it by.
    pub label: String,
    /// Where it was copied from.
    pub path: String,
    /// SHA-256 of the copy the jobs read.
    pub sha256: String,
}

/// `report.json` of a sweep study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepStudyReport {
    /// [`SCHEMA`].
    pub schema: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The study's settings.
    pub study: SweepSpec,
    /// What the per-sweep ρ correlates: each sweep's `severity` against the measured loss.
    pub severity: String,
    /// One row per sweep, in the plan's order.
    pub sweeps: Vec<SweepRow>,
    /// Per shift, over every policy and seed.
    pub shifts: Vec<ShiftSummary>,
    /// Every fault's loss per shift, over every policy and seed.
    pub faults: Vec<FaultAcross>,
    /// Ray's overhead and the wall time.
    pub timing: Timing,
}

/// `sweeps[]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepRow {
    /// The policy's label.
    pub policy: String,
    /// `none` or the shift.
    pub shift: String,
    /// The sweep's seed.
    pub seed: u64,
    /// The nominal episodes' mean return.
    pub nominal_return: f64,
    /// Its 95 % confidence interval.
    pub nominal_ci95: [f64; 2],
    /// The random policy's mean return on the same seeds (absent in reports before it).
    pub random_return: Option<f64>,
    /// Faults swept.
    pub faults: usize,
    /// Spearman ρ of the severity against the measured loss: sensor faults, actuator faults,
    /// every fault (`null` below three points).
    pub spearman: KindRho,
    /// The pooled ρ's one-sided permutation p.
    pub pooled_p: Option<f64>,
    /// Share of faults whose printed level is their measured band.
    pub level_agreement: f64,
}

/// ρ per kind and pooled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KindRho {
    /// Sensor faults.
    pub sensor: Option<f64>,
    /// Actuator faults.
    pub actuator: Option<f64>,
    /// Every fault.
    pub pooled: Option<f64>,
}

/// `shifts[]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShiftSummary {
    /// `none` or the shift.
    pub shift: String,
    /// Sweeps under it (policies × seeds).
    pub sweeps: usize,
    /// Mean nominal return over them.
    pub nominal_return: f64,
    /// Its 95 % confidence interval (over sweeps).
    pub nominal_ci95: [f64; 2],
    /// Mean pooled ρ over the sweeps that have one.
    pub pooled_spearman: Option<f64>,
    /// Its 95 % confidence interval.
    pub pooled_spearman_ci95: Option<[f64; 2]>,
    /// Mean level agreement.
    pub level_agreement: f64,
}

/// `faults[]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultAcross {
    /// `sensor:NAME:MODE` / `actuator:NAME:MODE`.
    pub fault: gnrel_models::written::FaultName,
    /// `none` or the shift.
    pub shift: String,
    /// Sweeps that measured it.
    pub n: usize,
    /// Mean loss (each sweep's `loss`: the drop on the nominal − random scale).
    pub loss: f64,
    /// Its 95 % confidence interval over the sweeps.
    pub loss_ci95: [f64; 2],
    /// Each sweep's loss, in the plan's order.
    pub losses: Vec<f64>,
}

/// A study directory's `study.json`, of either kind.
pub enum AnyPlan {
    /// A training study's ([`StudyPlan`]).
    Train(StudyPlan),
    /// A sweep study's ([`SweepPlan`]).
    Sweep(SweepPlan),
}

impl AnyPlan {
    /// Reads `study.json` once, as every input is (a regular file, size-capped), and parses it
    /// as the kind it names ([`is_sweep_plan`]), checked.
    pub fn read(path: &Path) -> Result<Self> {
        let bytes = read(path, "study plan")?;
        if is_sweep_plan(&bytes) {
            SweepPlan::parse(path, &bytes).map(AnyPlan::Sweep)
        } else {
            StudyPlan::parse(path, &bytes).map(AnyPlan::Train)
        }
    }
}

/// Whether `study.json`'s bytes are a sweep study's (`study.kind == "sweep"`).
pub fn is_sweep_plan(bytes: &[u8]) -> bool {
    #[derive(Deserialize)]
    struct Head {
        study: Kind,
    }
    #[derive(Deserialize)]
    struct Kind {
        kind: Option<StudyKind>,
    }
    serde_json::from_slice::<Head>(bytes).is_ok_and(|h| h.study.kind == Some(StudyKind::Sweep))
}

/// The shift a job names, parsed (`None`: the robot as built).
fn shift_of(spec: &str) -> std::result::Result<Option<Shift>, String> {
    if spec == "none" { Ok(None) } else { Shift::parse(spec).map(Some).map_err(|e| e.to_string()) }
}

impl SweepPlan {
    /// Reads a sweep study's `study.json` and checks it: a known robot, at least one job, every
    /// job's policy one of the copies, its shift well formed, its episodes the study's, no
    /// (policy, shift, seed) or report directory twice, every directory inside the study.
    pub fn read(path: &Path) -> Result<Self> {
        Self::parse(path, &read(path, "study plan")?)
    }

    fn parse(path: &Path, bytes: &[u8]) -> Result<Self> {
        let mut plan: SweepPlan =
            serde_json::from_slice(bytes).map_err(|e| Error::bad_product(path, format!("not a sweep study plan: {e}")))?;
        plan.robot = Some(plan.check().map_err(|what| Error::bad_product(path, what))?);
        Ok(plan)
    }

    /// The plan's robot, once every check passes.
    fn check(&self) -> std::result::Result<gnrel_models::robot::Robot, String> {
        if self.study.kind != StudyKind::Sweep {
            return Err(format!("kind {:?}, not a sweep study", self.study.kind));
        }
        let robot = study_robot(&self.study.robot, self.study.robot_file.as_deref())?;
        if self.jobs.is_empty() {
            return Err("no jobs".into());
        }
        let labels: BTreeSet<&str> = self.policy_sources.iter().map(|p| p.label.as_str()).collect();
        if labels.len() != self.policy_sources.len() {
            return Err("two policy copies share a label".into());
        }
        let (mut seen, mut dirs) = (BTreeSet::new(), BTreeSet::new());
        for j in &self.jobs {
            let name = format!("{}/{}/seed-{}", j.policy, j.shift, j.seed);
            if !labels.contains(j.policy.as_str()) {
                return Err(format!("the job {name}: no policy copy labelled {:?}", j.policy));
            }
            shift_of(&j.shift).map_err(|e| format!("the job {name}: {e}"))?;
            if j.episodes != self.study.episodes {
                return Err(format!("the job {name}: {} episodes, the study's are {}", j.episodes, self.study.episodes));
            }
            if !seen.insert((j.policy.clone(), j.shift.clone(), j.seed)) {
                return Err(format!("the job {name} appears twice"));
            }
            let out = Path::new(&j.out);
            let inside = !j.out.is_empty() && out.components().all(|c| matches!(c, std::path::Component::Normal(_)));
            if !inside {
                return Err(format!("the job {name}: report directory {:?} is not a path inside the study", j.out));
            }
            if !dirs.insert(j.out.clone()) {
                return Err(format!("two jobs share the report directory {:?}", j.out));
            }
        }
        Ok(robot)
    }

    /// Every job's `faults.json`, in the plan's order, each checked to be the sweep the job asked
    /// for: the study's robot, the job's blob (SHA-256 of the study's copy), seed, episodes and
    /// shift. A job without its report is an error (the report is of a whole study).
    pub fn load(&self, study: &Path) -> Result<Vec<FaultsReport>> {
        let robot = match &self.robot {
            Some(r) => r.clone(),
            None => study_robot(&self.study.robot, self.study.robot_file.as_deref()).map_err(Error::BadInput)?,
        };
        let mut reports = Vec::with_capacity(self.jobs.len());
        for j in &self.jobs {
            let path = study.join(&j.out).join("faults.json");
            if !path.is_file() {
                return Err(Error::BadInput(format!(
                    "{}: the sweep {}/{}/seed-{} has not finished (no faults.json); run the study to its end first",
                    path.display(),
                    j.policy,
                    j.shift,
                    j.seed
                )));
            }
            let r = FaultsReport::read(&path)?;
            let sha = self.policy_sources.iter().find(|p| p.label == j.policy).map(|p| p.sha256.as_str());
            let wrong = |what: String| Err(Error::bad_product(&path, what));
            if r.env != robot.id() {
                return wrong(format!("a sweep of {}, the study is of {}", r.env, robot.id()));
            }
            if r.policy_sha256.as_deref() != sha {
                return wrong(format!(
                    "a sweep of another blob (SHA-256 {:?}, the study's copy of {} is {:?})",
                    r.policy_sha256, j.policy, sha
                ));
            }
            if r.seed != j.seed || r.episodes != j.episodes {
                return wrong(format!("seed {} and {} episodes, the job's are {} and {}", r.seed, r.episodes, j.seed, j.episodes));
            }
            let want = shift_of(&j.shift).map_err(Error::BadInput)?.map(|s| s.name());
            let found = r.shift.as_ref().map(|s| s.spec.clone());
            if found != want {
                return wrong(format!("swept under shift {:?}, the job's is {:?}", found, want));
            }
            reports.push(r);
        }
        Ok(reports)
    }
}

/// Mean and 95 % interval of `v` as `(mean, [lo, hi])`.
fn interval(v: &[f64]) -> (f64, [f64; 2]) {
    let (m, h) = mean_ci95(v);
    (m, [m - h, m + h])
}

impl SweepStudyReport {
    /// Its figures per shift as text under `title` (what `gnrel study-report` prints).
    pub fn text(&self, title: &str) -> String {
        let w = self.shifts.iter().map(|x| x.shift.chars().count()).max().unwrap_or(0).max(12);
        let mut text =
            format!("{title}\n{:<w$} {:>6} {:>14} {:>22} {:>10}\n", "shift", "sweeps", "nominal", "pooled ρ (95 % CI)", "levels");
        for x in &self.shifts {
            let rho = match (x.pooled_spearman, x.pooled_spearman_ci95) {
                (Some(m), Some([lo, hi])) => format!("{m:+.2} [{lo:+.2}, {hi:+.2}]"),
                _ => "–".into(),
            };
            text += &format!("{:<w$} {:>6} {:>14.1} {rho:>22} {:>9.0} %\n", x.shift, x.sweeps, x.nominal_return, 100.0 * x.level_agreement);
        }
        text
    }

    /// The report of `plan`'s sweeps (`reports`, in the plan's order, from [`SweepPlan::load`]).
    pub fn build(plan: &SweepPlan, reports: &[FaultsReport], timing: Timing) -> Self {
        let sweeps: Vec<SweepRow> = plan
            .jobs
            .iter()
            .zip(reports)
            .map(|(j, r)| {
                let (nominal_return, nominal_ci95) = (r.nominal.return_mean, r.nominal.return_ci95);
                let c = &r.correlation;
                SweepRow {
                    policy: j.policy.clone(),
                    shift: j.shift.clone(),
                    seed: j.seed,
                    nominal_return,
                    nominal_ci95,
                    random_return: r.random.as_ref().map(|x| x.return_mean),
                    faults: r.faults.len(),
                    spearman: KindRho { sensor: c.sensor.spearman, actuator: c.actuator.spearman, pooled: c.pooled.spearman },
                    pooled_p: c.pooled.p_value,
                    level_agreement: r.level_agreement.share,
                }
            })
            .collect();
        let shifts = plan
            .study
            .shifts
            .iter()
            .map(|s| {
                let rows: Vec<&SweepRow> = sweeps.iter().filter(|r| &r.shift == s).collect();
                let (nominal_return, nominal_ci95) = interval(&rows.iter().map(|r| r.nominal_return).collect::<Vec<_>>());
                let rhos: Vec<f64> = rows.iter().filter_map(|r| r.spearman.pooled).collect();
                let rho = (!rhos.is_empty()).then(|| interval(&rhos));
                ShiftSummary {
                    shift: s.clone(),
                    sweeps: rows.len(),
                    nominal_return,
                    nominal_ci95,
                    pooled_spearman: rho.map(|r| r.0),
                    pooled_spearman_ci95: rho.map(|r| r.1),
                    level_agreement: crate::stats::mean(&rows.iter().map(|r| r.level_agreement).collect::<Vec<_>>()),
                }
            })
            .collect();
        // Faults in the order of the first sweep that measured them, per shift.
        let mut faults: Vec<FaultAcross> = Vec::new();
        for shift in &plan.study.shifts {
            let mut order: Vec<gnrel_models::written::FaultName> = Vec::new();
            for (_, r) in plan.jobs.iter().zip(reports).filter(|(j, _)| &j.shift == shift) {
                for f in &r.faults {
                    if !order.contains(&f.fault) {
                        order.push(f.fault.clone());
                    }
                }
            }
            for fault in order {
                let losses: Vec<f64> = plan
                    .jobs
                    .iter()
                    .zip(reports)
                    .filter(|(j, _)| &j.shift == shift)
                    .filter_map(|(_, r)| r.faults.iter().find(|f| f.fault == fault).and_then(|f| f.loss))
                    .filter(|l| l.is_finite())
                    .collect();
                let (loss, loss_ci95) = interval(&losses);
                faults.push(FaultAcross { fault, shift: shift.clone(), n: losses.len(), loss, loss_ci95, losses });
            }
        }
        SweepStudyReport {
            schema: SCHEMA.into(),
            schema_version: SCHEMA_VERSION,
            study: plan.study.clone(),
            severity: reports.first().map(|r| r.severity.clone()).unwrap_or_default(),
            sweeps,
            shifts,
            faults,
            timing,
        }
    }

    /// The report as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// `sweeps.csv`: one line per sweep.
    pub fn sweeps_csv(&self) -> String {
        let f = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:.4}"));
        let mut s = String::from(
            "policy,shift,seed,nominal_return,ci95_low,ci95_high,random_return,faults,rho_sensor,rho_actuator,rho_pooled,p_pooled,level_agreement\n",
        );
        for r in &self.sweeps {
            s += &format!(
                "{},{},{},{:.3},{:.3},{:.3},{},{},{},{},{},{},{:.4}\n",
                r.policy,
                r.shift,
                r.seed,
                r.nominal_return,
                r.nominal_ci95[0],
                r.nominal_ci95[1],
                r.random_return.map_or(String::new(), |x| format!("{x:.3}")),
                r.faults,
                f(r.spearman.sensor),
                f(r.spearman.actuator),
                f(r.spearman.pooled),
                f(r.pooled_p),
                r.level_agreement
            );
        }
        s
    }

    /// `faults.csv`: one line per fault and shift.
    pub fn faults_csv(&self) -> String {
        let mut s = String::from("fault,shift,n,loss,ci95_low,ci95_high\n");
        for f in &self.faults {
            s += &format!("{},{},{},{:.4},{:.4},{:.4}\n", f.fault, f.shift, f.n, f.loss, f.loss_ci95[0], f.loss_ci95[1]);
        }
        s
    }

    /// The pooled ρ per policy (rows) and shift (columns), averaged over seeds (NaN where no
    /// sweep has one): what `spearman.png` shows.
    pub fn rho_matrix(&self) -> Vec<Vec<f64>> {
        self.study
            .labels
            .iter()
            .map(|p| {
                self.study
                    .shifts
                    .iter()
                    .map(|s| {
                        let v: Vec<f64> =
                            self.sweeps.iter().filter(|r| &r.policy == p && &r.shift == s).filter_map(|r| r.spearman.pooled).collect();
                        if v.is_empty() { f64::NAN } else { crate::stats::mean(&v) }
                    })
                    .collect()
            })
            .collect()
    }
}
