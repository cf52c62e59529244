//! `gnrel study-report --study DIR [--faults FAULTS.json] [--out DIR]`: the report of a study
//! run by `tools/study/gnrel_study.py`: learning curves per condition with the standard error
//! over seeds, final returns with 95 % confidence intervals, Welch t-test p-value matrices
//! between conditions (as the thesis's figures 5.3–5.6), and — given the `gnrel faults` report of
//! the policy the study fine-tuned — the Spearman correlation of the runtime's predicted severity
//! with the zero-shot return drop and with the drop that remains after adaptation.
//!
//! Writes `report.json` (schema `gnrel-study-report` v1, documented in `tools/study/README.md`),
//! `final.csv`, `welch.csv`, `curves.png` (or `curves_sensor.png` and `curves_actuator.png`
//! when the study has faults of both kinds, each with the nominal condition) and `welch.png`.
//! The analysis is `gnrel_analysis::study`.
//!
//! A sweep study's directory (`kind = "sweep"`: policies × shifts × seeds of `gnrel faults`) gets
//! the report over all of its sweeps instead: `report.json` (schema `gnrel-sweep-study-report`
//! v1), `sweeps.csv`, `faults.csv`, `spearman.png` (`gnrel_analysis::sweep_study`).
use super::shared::{bad_input, check_outputs, print_stdout};
use anyhow::{Context, Result};
use gnrel_analysis::faults::FaultsReport;
use gnrel_analysis::study::{StudyReport, severity, timing};
use gnrel_analysis::sweep_study::{AnyPlan, SweepPlan, SweepStudyReport};
use gnrel_files::{ReportDir, Staged, commit_all};
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The study directory (`study.json`, `runs/`, `jobs.jsonl`), as `gnrel_study.py run --out` made it.
    #[arg(long)]
    study: PathBuf,
    /// The `faults.json` of `gnrel faults` on the policy the study fine-tuned: predicted severity
    /// and zero-shot drop per fault, correlated with the drop after adaptation.
    #[arg(long)]
    faults: Option<PathBuf>,
    /// The report directory (default: STUDY/report).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing report.
    #[arg(long)]
    force: bool,
}

pub fn run(a: Args) -> Result<()> {
    let plan_path = a.study.join("study.json");
    let plan = match AnyPlan::read(&plan_path)? {
        AnyPlan::Sweep(plan) => return sweeps(a, &plan_path, &plan),
        AnyPlan::Train(plan) => plan,
    };
    let conditions = plan.load(&a.study)?;
    let out = a.out.clone().unwrap_or_else(|| a.study.join("report"));
    let (_, picture_names) = gnrel_analysis::study::pictures(&conditions);
    let names = ["report.json", "final.csv", "welch.csv", "welch.png"].into_iter().chain(picture_names.iter().copied());
    let paths: Vec<PathBuf> = names.map(|n| out.join(n)).collect();
    let outputs: Vec<(&'static str, &Path)> = paths.iter().map(|p| ("report file", p.as_path())).collect();
    let mut inputs = vec![plan_path.as_path()];
    inputs.extend(a.faults.as_deref());
    check_outputs(&inputs, &outputs, a.force)?;
    let dir = ReportDir::open(&out)?;
    check_outputs(&inputs, &outputs, a.force)?;
    let severity = match a.faults.as_deref() {
        Some(f) => Some(severity(f, &FaultsReport::read(f)?, &plan, &conditions)?),
        None => None,
    };
    let report = StudyReport::build(&plan, &conditions, severity, timing(&a.study));

    let s = &plan.study;
    let title = format!("{} ({}, {}, {} steps per run)", s.name, s.robot, s.mode, s.steps);
    // Pictures into a scratch directory beside their destination, then every file staged and
    // committed together.
    let staging = out.join(format!("{}study-report-{}", gnrel_files::TMP_PREFIX, std::process::id()));
    let _ = std::fs::remove_dir_all(&staging);
    std::fs::create_dir_all(&staging).with_context(|| format!("creating {}", staging.display()))?;
    let drawn = report.draw(&staging, &title, &conditions).map_err(anyhow::Error::from);
    let committed = drawn.and_then(|drawn| {
        let stage = |name: &str, bytes: &[u8]| Staged::holding(&out.join(name), bytes);
        let mut parts = vec![
            stage("report.json", report.to_json().as_bytes())?,
            stage("final.csv", report.final_csv().as_bytes())?,
            stage("welch.csv", report.welch_csv().as_bytes())?,
        ];
        for (name, path) in &drawn {
            parts.push(stage(name, &std::fs::read(path)?)?);
        }
        Ok(commit_all(parts)?)
    });
    let _ = std::fs::remove_dir_all(&staging);
    committed?;
    // A report replaced with --force keeps no picture of the old one's layout.
    dir.remove_others(&gnrel_analysis::study::CURVE_PICTURES, &picture_names);
    print_stdout(&(report.text(&title, &conditions) + &format!("report: {}\n", out.display())))
}

/// The report of a sweep study (`kind = "sweep"`): every job's `faults.json` checked against the
/// plan, `report.json` (schema `gnrel-sweep-study-report` v1), `sweeps.csv`, `faults.csv` and
/// `spearman.png` (the pooled ρ per policy and shift).
fn sweeps(a: Args, plan_path: &Path, plan: &SweepPlan) -> Result<()> {
    if a.faults.is_some() {
        bad_input!("--faults is the sweep a training study is compared with; a sweep study's report reads its own sweeps");
    }
    let out = a.out.clone().unwrap_or_else(|| a.study.join("report"));
    let names = ["report.json", "sweeps.csv", "faults.csv", "spearman.png"];
    let paths: Vec<PathBuf> = names.iter().map(|n| out.join(n)).collect();
    let outputs: Vec<(&'static str, &Path)> = paths.iter().map(|p| ("report file", p.as_path())).collect();
    check_outputs(&[plan_path], &outputs, a.force)?;
    let reports = plan.load(&a.study)?;
    let _dir = ReportDir::open(&out)?;
    check_outputs(&[plan_path], &outputs, a.force)?;
    let report = SweepStudyReport::build(plan, &reports, timing(&a.study));
    let s = &plan.study;
    let title = format!(
        "{} ({}, {} policies × {} shifts × {} seeds, {} episodes)",
        s.name,
        s.robot,
        s.labels.len(),
        s.shifts.len(),
        s.seeds.len(),
        s.episodes
    );
    let picture = Staged::new(&paths[3])?;
    let (rows, cols): (Vec<&str>, Vec<&str>) =
        (s.labels.iter().map(String::as_str).collect(), s.shifts.iter().map(String::as_str).collect());
    let note = "cell = Spearman ρ of the printed severity against the measured loss, every fault (mean over seeds)";
    gnrel_plot::matrix(
        picture.tmp_path(),
        &format!("{}: ρ per policy and shift", s.name),
        ("shift →", "policy ↓"),
        &rows,
        &cols,
        &report.rho_matrix(),
        note,
    )
    .map_err(|e| anyhow::anyhow!("spearman.png: {e}"))?;
    commit_all(vec![
        Staged::holding(&paths[0], report.to_json().as_bytes())?,
        Staged::holding(&paths[1], report.sweeps_csv().as_bytes())?,
        Staged::holding(&paths[2], report.faults_csv().as_bytes())?,
        picture,
    ])?;
    print_stdout(&(report.text(&title) + &format!("report: {}\n", out.display())))
}
