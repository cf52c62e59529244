//! `gnrel study-report --study DIR [--faults FAULTS.json] [--out DIR]`: the report of a study
//! run by `tools/study/gnrel_study.py` (issue #12): learning curves per condition with the standard
//! error over seeds, final returns with 95 % confidence intervals, Welch t-test p-value matrices
//! between conditions (as the thesis's figures 5.3–5.6), and — given the `gnrel faults` report of
//! the policy the study fine-tuned — the Spearman correlation of the runtime's predicted severity
//! with the zero-shot return drop and with the drop that remains after adaptation.
//!
//! Writes `report.json` (schema `gnrel-study-report` v1, documented in `tools/study/README.md`),
//! `final.csv`, `welch.csv`, `curves.png` (or `curves_sensor.png` and `curves_actuator.png`
//! when the study has faults of both kinds, each with the nominal condition) and `welch.png`.
use super::shared::{bad_input, check_outputs, print_stdout};
use crate::plot;
use crate::stats::{mean_ci95, permutation_p, spearman, welch};
use anyhow::{Context, Result};
use gnrel_files::{Staged, commit_all};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Schema name and version of `report.json`.
const SCHEMA: (&str, u32) = ("gnrel-study-report", 1);
/// Permutation rounds of the Spearman p-values (seeded: the report reproduces).
const ROUNDS: usize = 20_000;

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

/// One seed's run of a condition.
struct Run {
    seed: u64,
    /// `(step, eval/return_mean)` of every periodic evaluation.
    evals: Vec<(u64, f64)>,
    /// The final evaluation's mean return.
    final_return: f64,
}

/// All seeds of one condition.
struct Condition {
    name: String,
    runs: Vec<Run>,
}

impl Condition {
    fn kind(&self) -> &'static str {
        match self.name.split(':').next() {
            Some("sensor") => "sensor",
            Some("actuator") => "actuator",
            _ => "nominal",
        }
    }
    fn finals(&self) -> Vec<f64> {
        self.runs.iter().map(|r| r.final_return).collect()
    }
    /// Mean and standard error over seeds at every evaluation step all seeds reached, with the
    /// final evaluation as the last point.
    fn curve(&self, steps: u64) -> Vec<(f64, f64, f64)> {
        let mut by_step: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
        for r in &self.runs {
            for &(s, v) in &r.evals {
                by_step.entry(s).or_default().push(v);
            }
        }
        by_step.insert(steps, self.finals());
        by_step.into_iter().filter(|(_, v)| v.len() == self.runs.len()).map(|(s, v)| (s as f64, mean(&v), std_err(&v))).collect()
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Standard error of the mean (sample standard deviation / √n; 0 below two values).
fn std_err(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
}

fn read_json(path: &Path) -> Result<Value> {
    let bytes = gnrel_files::read_bounded(path, 64 << 20, "JSON file").map_err(|e| super::BadInput(e.to_string()))?;
    serde_json::from_slice(&bytes).with_context(|| format!("{}: not JSON", path.display()))
}

/// Every condition's runs, in the study's order; a job without a finished run is an error (the
/// report is of a whole study).
fn load(study: &Path, plan: &Value) -> Result<(Vec<Condition>, u64)> {
    let steps = plan["study"]["steps"].as_u64().context("study.json: no steps")?;
    let mut conditions: Vec<Condition> = Vec::new();
    for job in plan["jobs"].as_array().context("study.json: no jobs")? {
        let (Some(name), Some(seed), Some(out)) = (job["condition"].as_str(), job["seed"].as_u64(), job["out"].as_str()) else {
            bad_input!("study.json: a job without condition, seed or out: {job}");
        };
        let dir = study.join(out);
        let summary = dir.join("summary.json");
        if !summary.is_file() {
            bad_input!("{}: the job {name} seed {seed} has not finished (no summary.json); run the study to its end first", dir.display());
        }
        let s = read_json(&summary)?;
        if s["steps"].as_u64() != Some(steps) {
            bad_input!("{}: {} steps, the study asks for {steps}", summary.display(), s["steps"]);
        }
        let final_return =
            s["final_eval"]["return_mean"].as_f64().with_context(|| format!("{}: no final evaluation", summary.display()))?;
        let curve = std::fs::read_to_string(dir.join("curve.jsonl")).with_context(|| format!("{}: no curve", dir.display()))?;
        let evals = curve
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .filter_map(|v| Some((v["step"].as_u64()?, v["eval/return_mean"].as_f64()?)))
            .collect();
        let run = Run { seed, evals, final_return };
        match conditions.iter_mut().find(|c| c.name == name) {
            Some(c) => c.runs.push(run),
            None => conditions.push(Condition { name: name.to_owned(), runs: vec![run] }),
        }
    }
    Ok((conditions, steps))
}

/// ρ with its one-sided permutation p-value, or null with fewer than three points.
fn rho(x: &[f64], y: &[f64], seed: u64) -> Value {
    if x.len() < 3 {
        return Value::Null;
    }
    json!({"rho": spearman(x, y), "p": permutation_p(x, y, ROUNDS, seed), "n": x.len()})
}

/// The severity section: per fault condition of the study found in `faults.json` (thesis modes:
/// occluded sensors, blocked actuators), the runtime's predicted score, the zero-shot drop share
/// and the share of the (adapted) nominal return lost after adaptation; Spearman ρ per kind and
/// pooled.
fn severity(path: &Path, conditions: &[Condition]) -> Result<Value> {
    let report = read_json(path)?;
    let nominal = conditions.iter().find(|c| c.kind() == "nominal").map(|c| mean(&c.finals()));
    let Some(nominal) = nominal else { bad_input!("the study has no nominal condition to measure the drop after adaptation against") };
    let entries = report["faults"].as_array().context("faults.json: no faults")?;
    let mut rows = Vec::new();
    for c in conditions.iter().filter(|c| c.kind() != "nominal") {
        let Some(e) = entries.iter().find(|e| e["fault"].as_str() == Some(c.name.as_str())) else { continue };
        let (Some(pred), Some(zero)) = (e["predicted"]["score"].as_f64(), e["drop_share"].as_f64()) else { continue };
        let adapted = (nominal - mean(&c.finals())) / nominal.abs().max(1e-9);
        rows.push((c.name.clone(), c.kind(), pred, zero, adapted));
    }
    let section = |kind: Option<&str>| {
        let r: Vec<_> = rows.iter().filter(|r| kind.is_none_or(|k| r.1 == k)).collect();
        let (p, z, a): (Vec<f64>, Vec<f64>, Vec<f64>) =
            (r.iter().map(|r| r.2).collect(), r.iter().map(|r| r.3).collect(), r.iter().map(|r| r.4).collect());
        json!({"predicted_vs_zero_shot": rho(&p, &z, 1), "predicted_vs_adapted": rho(&p, &a, 2), "zero_shot_vs_adapted": rho(&z, &a, 3)})
    };
    Ok(json!({
        "faults_report": path.display().to_string(),
        "policy": report["policy"],
        "nominal_adapted_return": nominal,
        "rows": rows.iter().map(|r| json!({"condition": r.0, "kind": r.1, "predicted": r.2, "zero_shot_drop": r.3, "adapted_drop": r.4})).collect::<Vec<_>>(),
        "spearman": {"sensor": section(Some("sensor")), "actuator": section(Some("actuator")), "pooled": section(None)},
    }))
}

/// Ray's overhead and the wall time, from `jobs.jsonl` and `sessions.jsonl`.
fn timing(study: &Path) -> Value {
    let lines = |f: &str| -> Vec<Value> {
        std::fs::read_to_string(study.join(f)).unwrap_or_default().lines().filter_map(|l| serde_json::from_str(l).ok()).collect()
    };
    let jobs: Vec<Value> = lines("jobs.jsonl").into_iter().filter(|j| j["returncode"] == 0 && j["train_s"].as_f64() > Some(0.0)).collect();
    let sessions = lines("sessions.jsonl");
    let sum = |v: &[Value], k: &str| v.iter().filter_map(|j| j[k].as_f64()).sum::<f64>();
    // Ray's hand-off between jobs: for each job that started after another had ended, the time
    // from the latest such end to its start (scheduling, worker reuse, process start).
    let mut spans: Vec<(f64, f64)> = jobs.iter().filter_map(|j| Some((j["start_time"].as_f64()?, j["end_time"].as_f64()?))).collect();
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut gaps: Vec<f64> = spans
        .iter()
        .filter_map(|&(start, _)| spans.iter().map(|s| s.1).filter(|&end| end <= start).reduce(f64::max).map(|end| start - end))
        .collect();
    gaps.sort_by(f64::total_cmp);
    json!({
        "job_runs": jobs.len(),
        "train_seconds": sum(&jobs, "train_s"),
        "queued_seconds": sum(&jobs, "queued_s"),
        "handoff_seconds_median": gaps.get(gaps.len() / 2),
        "sessions": sessions.len(),
        "wall_seconds": sum(&sessions, "wall_s"),
        "ray_init_seconds": sum(&sessions, "ray_init_s"),
    })
}

pub fn run(a: Args) -> Result<()> {
    let plan = read_json(&a.study.join("study.json"))?;
    let (conditions, steps) = load(&a.study, &plan)?;
    let out = a.out.clone().unwrap_or_else(|| a.study.join("report"));
    let kinds: Vec<&str> = ["sensor", "actuator"].into_iter().filter(|k| conditions.iter().any(|c| c.kind() == *k)).collect();
    let pictures: Vec<String> =
        if kinds.len() == 2 { vec!["curves_sensor.png".into(), "curves_actuator.png".into()] } else { vec!["curves.png".into()] };
    let names = ["report.json", "final.csv", "welch.csv", "welch.png"].into_iter().map(str::to_owned).chain(pictures.iter().cloned());
    let paths: Vec<(String, PathBuf)> = names.map(|n| (n.clone(), out.join(n))).collect();
    let outputs: Vec<(&'static str, &Path)> = paths.iter().map(|(_, p)| ("report file", p.as_path())).collect();
    check_outputs(&[&a.study.join("study.json")], &outputs, a.force)?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;

    let study = &plan["study"];
    let title = format!(
        "{} ({}, {}, {} steps per run)",
        study["name"].as_str().unwrap_or("study"),
        study["robot"].as_str().unwrap_or("?"),
        study["mode"].as_str().unwrap_or("scratch"),
        steps
    );
    // Final returns and the p-value matrix.
    let mut final_csv = String::from("condition,kind,seeds,final_mean,ci95_low,ci95_high,std_err\n");
    let mut cond_json = Vec::new();
    for c in &conditions {
        let f = c.finals();
        let (m, h) = mean_ci95(&f);
        final_csv += &format!("{},{},{},{m:.3},{:.3},{:.3},{:.3}\n", c.name, c.kind(), f.len(), m - h, m + h, std_err(&f));
        let curve: Vec<Value> = c.curve(steps).iter().map(|(s, m, e)| json!({"step": *s as u64, "mean": m, "std_err": e})).collect();
        cond_json.push(json!({
            "condition": c.name, "kind": c.kind(), "seeds": c.runs.iter().map(|r| r.seed).collect::<Vec<_>>(),
            "final_returns": f, "final_mean": m, "final_ci95": [m - h, m + h], "final_std_err": std_err(&f), "curve": curve,
        }));
    }
    let n = conditions.len();
    let p: Vec<Vec<Option<f64>>> = (0..n)
        .map(|i| (0..n).map(|j| if i == j { None } else { welch(&conditions[i].finals(), &conditions[j].finals()).map(|w| w.2) }).collect())
        .collect();
    let labels: Vec<&str> = conditions.iter().map(|c| c.name.as_str()).collect();
    let mut welch_csv = format!("condition,{}\n", labels.join(","));
    for (i, row) in p.iter().enumerate() {
        let cells: Vec<String> = row.iter().map(|v| v.map_or(String::new(), |v| format!("{v:.4}"))).collect();
        welch_csv += &format!("{},{}\n", labels[i], cells.join(","));
    }
    let severity = a.faults.as_deref().map(|f| severity(f, &conditions)).transpose()?;
    let report = json!({
        "schema": SCHEMA.0, "schema_version": SCHEMA.1,
        "study": study, "steps": steps,
        "conditions": cond_json,
        "welch": {"conditions": labels, "p": p, "test": "Welch's two-sided t-test of the final returns over seeds"},
        "severity": severity,
        "timing": timing(&a.study),
    });

    // Pictures into temporaries, then every file staged and committed together.
    let staging = tempdir_in(&out)?;
    let curve_of = |c: &Condition| (c.name.clone(), c.curve(steps));
    let nominal: Vec<_> = conditions.iter().filter(|c| c.kind() == "nominal").map(curve_of).collect();
    let mut drawn = Vec::new();
    for (k, name) in pictures.iter().enumerate() {
        let series: Vec<plot::Curve> = if kinds.len() == 2 {
            nominal.iter().cloned().chain(conditions.iter().filter(|c| c.kind() == kinds[k]).map(curve_of)).collect()
        } else {
            conditions.iter().map(curve_of).collect()
        };
        let which = if kinds.len() == 2 { format!(" — {} faults", kinds[k]) } else { String::new() };
        let path = staging.join(name);
        plot::curves(&path, &format!("{title}{which}"), "evaluation return (mean ± s.e. over seeds)", &series)
            .map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
        drawn.push((name.clone(), path));
    }
    // The p-values themselves in the cells (NaN where undefined: the diagonal), darker where
    // larger; short labels so that the columns do not overlap.
    let cells: Vec<Vec<f64>> = p.iter().map(|r| r.iter().map(|v| v.unwrap_or(f64::NAN)).collect()).collect();
    let short: Vec<String> = labels.iter().map(|l| l.replace("sensor:", "s:").replace("actuator:", "a:")).collect();
    let short: Vec<&str> = short.iter().map(String::as_str).collect();
    let welch_png = staging.join("welch.png");
    let note = "cell = Welch t-test p of the final returns over seeds (light: the conditions differ); s: sensor, a: actuator fault";
    plot::matrix(&welch_png, &format!("{title}: p-values"), ("condition →", "condition ↓"), &short, &short, &cells, note)
        .map_err(|e| anyhow::anyhow!("welch.png: {e}"))?;
    drawn.push(("welch.png".into(), welch_png));

    let stage = |name: &str, bytes: &[u8]| Staged::holding(&out.join(name), bytes);
    let mut parts = vec![
        stage("report.json", (serde_json::to_string_pretty(&report)? + "\n").as_bytes())?,
        stage("final.csv", final_csv.as_bytes())?,
        stage("welch.csv", welch_csv.as_bytes())?,
    ];
    for (name, path) in &drawn {
        parts.push(stage(name, &std::fs::read(path)?)?);
    }
    commit_all(parts)?;
    let _ = std::fs::remove_dir_all(&staging);

    // As wide as the longest condition (the arm's are `sensor:robot0:shoulder_lift_link`), and
    // two decimals when the returns are small (the arm's are a few units below 0).
    let w = conditions.iter().map(|c| c.name.chars().count()).max().unwrap_or(0).max(28);
    let small = conditions.iter().flat_map(|c| c.finals()).all(|x| x.abs() < 100.0);
    let d = if small { 2 } else { 1 };
    let mut text = format!("{title}\n{:<w$} {:>5} {:>12} {:>22}\n", "condition", "seeds", "final mean", "95 % CI");
    for c in &conditions {
        let (m, h) = mean_ci95(&c.finals());
        text += &format!("{:<w$} {:>5} {m:>12.d$} {:>22}\n", c.name, c.runs.len(), format!("[{:.d$}, {:.d$}]", m - h, m + h));
    }
    if let Some(s) = &report["severity"].as_object() {
        for kind in ["sensor", "actuator", "pooled"] {
            let row = &s["spearman"][kind];
            let f = |k: &str| {
                row[k]["rho"].as_f64().map_or("–".to_owned(), |r| format!("{r:+.2} (p {:.3})", row[k]["p"].as_f64().unwrap_or(1.0)))
            };
            text += &format!(
                "severity ρ, {kind}: vs zero-shot drop {}, vs drop after adaptation {}\n",
                f("predicted_vs_zero_shot"),
                f("predicted_vs_adapted")
            );
        }
    }
    text += &format!("report: {}\n", out.display());
    print_stdout(&text)
}

/// A fresh scratch directory inside `dir` (removed by the caller), so pictures are drawn beside
/// their destination.
fn tempdir_in(dir: &Path) -> Result<PathBuf> {
    let p = dir.join(format!("{}study-report-{}", gnrel_files::TMP_PREFIX, std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).with_context(|| format!("creating {}", p.display()))?;
    Ok(p)
}
