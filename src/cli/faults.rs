//! `gnrel faults --policy FILE --episodes K --seed S --out DIR`: the nominal run and every single
//! fault of the robot (each component's sensors, each actuator, in every mode), K fixed-seed
//! episodes each on the no_std runtime; per fault the mean return with its 95 % confidence
//! interval, the drop against nominal, and the runtime's predicted severity; per fault kind and
//! pooled the rank correlations of prediction and drop, with permutation p-values, for the
//! runtime's severity and for every other read-out and baseline measured on the same steps.
//! Writes `DIR/faults.json` (schema: docs/faults.md), `DIR/faults.csv` and `DIR/faults.png`.
use super::shared::{PolicyEpisodes, PolicyFile, ReportArgs, bad_input, check_outputs, print_stdout, robot_of};
use crate::faults::{critic, nominal, report, sweep};
use anyhow::Result;
use gnrel_files::Staged;
use gnrel_models::RobotGraph;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    report: ReportArgs,
    /// Only the thesis's modes (occluded sensors, blocked actuators).
    #[arg(long)]
    thesis_modes: bool,
    /// A training checkpoint of the policy (`RUN/checkpoint.bin`): its critics' one-step value
    /// loss of each fault on the nominal steps joins the predictors as `critic_value_loss`
    /// (a host-side predictor; the blob carries no critics).
    #[arg(long, value_name = "CHECKPOINT")]
    critic: Option<std::path::PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    a.report.runs.validate()?;
    let PolicyEpisodes { policy: policy_path, episodes, seed } = &a.report.runs;
    let (episodes, seed) = (*episodes, *seed);
    let (json_path, csv_path, png_path) =
        (a.report.out.join("faults.json"), a.report.out.join("faults.csv"), a.report.out.join("faults.png"));
    let inputs: Vec<&std::path::Path> = std::iter::once(policy_path.as_path()).chain(a.critic.as_deref()).collect();
    check_outputs(&inputs, &[("faults.json", &json_path), ("faults.csv", &csv_path), ("faults.png", &png_path)], a.report.force)?;
    let file = PolicyFile::read(policy_path)?;
    let policy = file.parse()?;
    let name = policy_path.display().to_string();
    let robot = robot_of(&policy, &name)?;
    let graph = RobotGraph::for_robot(robot)?;
    let faults = sweep::faults(&graph, a.thesis_modes);
    let mut critic = a.critic.as_deref().map(critic::Critic::load).transpose()?;
    if let Some(c) = &critic {
        let want = (policy.dims().obs, graph.actions.len());
        if c.dims() != want {
            bad_input!(
                "--critic {}: its critics take {} observations and {} actions, the policy {} and {}",
                a.critic.as_deref().map(|p| p.display().to_string()).unwrap_or_default(),
                c.dims().0,
                c.dims().1,
                want.0,
                want.1
            );
        }
    }

    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) { ProgressBar::new(0) } else { ProgressBar::hidden() };
    bar.set_length((episodes + faults.len()) as u64);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} [{elapsed_precise}<{eta_precise}] {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_message("nominal episodes (relevance, baselines)");
    let mut nominal = nominal::measure(&policy, robot, episodes, seed, critic.is_some(), &|| bar.inc(1))?;
    let evaluation = match (critic.as_mut(), &nominal.steps) {
        (Some(c), Some(steps)) => {
            bar.set_message("the critics' value loss of every fault in its mode");
            Some(critic::evaluate(c, &policy, &graph, steps, &nominal.spread, &faults, seed)?)
        }
        _ => None,
    };
    if let Some(e) = &evaluation {
        nominal.predictors.push(("critic_value_loss", e.component.clone()));
    }
    let mut measured = Vec::with_capacity(faults.len());
    for inj in faults {
        bar.set_message(gnrel_models::fault::describe(inj, &graph));
        measured.push(sweep::measure(&policy, robot, inj, episodes, seed, &nominal.spread)?);
        bar.inc(1);
    }
    bar.finish_and_clear();

    let mut rows = report::rows(&policy, &graph, &nominal, &measured)?;
    for (row, &loss) in rows.iter_mut().zip(evaluation.iter().flat_map(|e| &e.in_mode)) {
        row.critic_in_mode = Some(loss);
    }
    let mut head = json!({
        "policy": name,
        "env": robot.id(),
        "engine": "runtime",
        "episodes": episodes,
        "seed": seed,
        "epsilon": policy.epsilon(),
        "severity": "the runtime's Policy::severity_in: the relevance share accumulated over the nominal episodes times the fault mode's weight",
    });
    if let (Some(path), Some(e)) = (&a.critic, &evaluation) {
        head["critic"] = json!({ "checkpoint": path.display().to_string(), "actor_gap": e.actor_gap });
    }
    let report_json = report::json(&rows, &nominal, head, None);
    std::fs::create_dir_all(&a.report.out)?;
    let mut parts = Vec::new();
    for (path, bytes) in [(&json_path, serde_json::to_string_pretty(&report_json)? + "\n"), (&csv_path, report::csv(&rows))] {
        let mut s = Staged::new(path)?;
        s.write_all(bytes.as_bytes())?;
        parts.push(s);
    }
    let png = Staged::new(&png_path)?;
    let points: Vec<(f64, f64, String, bool)> =
        rows.iter().map(|r| (f64::from(r.severity.score), r.share, format!("{} {}", r.target, r.mode), r.kind == "sensor")).collect();
    let title = format!("{}: predicted severity vs measured return loss ({} episodes per fault)", robot.id(), episodes);
    crate::plot::scatter(
        png.tmp_path(),
        &title,
        "runtime severity score (filled: sensor faults; rings: actuator faults)",
        "return loss (share of nominal)",
        &points,
    )
    .map_err(|e| anyhow::anyhow!("{}: {e}", png_path.display()))?;
    parts.push(png);
    gnrel_files::commit_all(parts)?;

    let c = &report_json["correlation"];
    let fmt =
        |k: &str| format!("{:+.2} (p {:.4})", c[k]["spearman"].as_f64().unwrap_or(f64::NAN), c[k]["p_value"].as_f64().unwrap_or(f64::NAN));
    let la = &report_json["level_agreement"];
    print_stdout(&format!(
        "{}: nominal return {:.1}; {} faults × {} episodes\nSpearman ρ (severity vs drop): sensor {}, actuator {}, pooled {}\nlevels within the measured band: {}/{}\nreport: {}\n",
        robot.id(),
        report_json["nominal"]["return_mean"].as_f64().unwrap_or(f64::NAN),
        rows.len(),
        episodes,
        fmt("sensor"),
        fmt("actuator"),
        fmt("pooled"),
        la["matching"],
        la["of"],
        a.report.out.display()
    ))
}
