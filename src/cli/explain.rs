//! `gnrel explain --policy FILE --episodes 20 --seed S --out DIR [--epsilon E]`: the thesis's
//! Algorithm 4 — the policy's relevance averaged over closed-loop episodes on the no_std
//! runtime — and beside it the runtime's severity. Writes `DIR/explain.json` (schema below and
//! in docs/faults.md), `DIR/heatmap.csv`, `DIR/heatmap.png` (actions × components, colour bar,
//! the unexplained share) and `DIR/importance.png` (entity and joint importance, thesis
//! read-out beside the severity, ±1 standard deviation over episodes).
use super::shared::{PolicyEpisodes, PolicyFile, ReportArgs, check_outputs, epsilon_of, epsilon_rule, print_stdout, robot_of};
use anyhow::Result;
use gnrel_files::Staged;
use gnrel_models::controllers::{HostAccumulator, HostRelevance, HostRelevanceWorkspace, HostRuntime};
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::rollout::{mean_std, run_episode};
use serde_json::json;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    report: ReportArgs,
    /// ε of the ε-rule (default: the blob's).
    #[arg(long)]
    epsilon: Option<f32>,
}

/// Per-episode read-outs: (entity importance, joint importance, sensor severity, actuator severity).
type PerEpisode = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

/// Means and standard deviations over episodes, element by element.
fn spread(rows: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
    let n = rows.first().map_or(0, Vec::len);
    (0..n).map(|i| mean_std(&rows.iter().map(|r| r[i]).collect::<Vec<_>>())).unzip()
}

pub fn run(a: Args) -> Result<()> {
    a.report.runs.validate()?;
    let rule = epsilon_rule(a.epsilon)?;
    let PolicyEpisodes { policy: path, episodes, seed } = &a.report.runs;
    let names = ["explain.json", "heatmap.csv", "heatmap.png", "importance.png"];
    let outs: Vec<PathBuf> = names.iter().map(|n| a.report.out.join(n)).collect();
    let flags: Vec<(&'static str, &std::path::Path)> = names.iter().zip(&outs).map(|(n, p)| (*n, p.as_path())).collect();
    check_outputs(&[path], &flags, a.report.force)?;
    let file = PolicyFile::read(path)?;
    let policy = file.parse()?;
    let robot = robot_of(&policy, &path.display().to_string())?;
    let (comps, acts) = (policy.components(), policy.actions());
    let (na, nc) = (acts.len(), comps.len());

    let mut env = FaultyEnv::new(Env::new(robot, *seed)?, None);
    let mut ctl = HostRuntime::new(policy.clone());
    let (mut rw, mut rel) = (Box::new(HostRelevanceWorkspace::new()), Box::new(HostRelevance::new()));
    let (mut all, mut per) = (Box::new(HostAccumulator::new()), Vec::<PerEpisode>::new());
    let (mut abs_mu, mut abs_absorbed) = (vec![0.0f64; na], vec![0.0f64; na]);
    let mut returns = Vec::new();
    for k in 0..*episodes {
        env.reseed(seed + k as u64);
        let mut acc = Box::new(HostAccumulator::new());
        let ep = run_episode(&mut env, &mut ctl, MAX_EPISODE_STEPS, |rt, _| -> Result<()> {
            rt.policy().relevance(rt.workspace(), &mut rw, rule, &mut rel)?;
            acc.add(&rel);
            all.add(&rel);
            for i in 0..na {
                abs_mu[i] += f64::from(rel.mu(i)).abs();
                abs_absorbed[i] += f64::from(rel.absorbed_bias(i) + rel.absorbed_stabilizer(i)).abs();
            }
            Ok(())
        })?;
        returns.push(ep.into_return()?);
        let r = acc.readout()?;
        let f = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
        per.push((f(r.entity_importance()), f(r.joint_importance()), f(r.sensor_scores()), f(r.actuator_scores())));
    }
    let r = all.readout()?;
    let heat: Vec<Vec<f64>> = (0..na).map(|i| (0..nc).map(|c| f64::from(r.heat(i, c))).collect()).collect();
    let pick = |f: fn(&PerEpisode) -> &Vec<f64>| spread(&per.iter().map(|p| f(p).clone()).collect::<Vec<_>>());
    let (entity, entity_sd) = pick(|p| &p.0);
    let (joint, joint_sd) = pick(|p| &p.1);
    let (sensor, sensor_sd) = pick(|p| &p.2);
    let (actuator, actuator_sd) = pick(|p| &p.3);
    let unexplained: Vec<f64> = abs_absorbed.iter().zip(&abs_mu).map(|(b, m)| b / m.max(1e-12)).collect();
    let unexplained_all = abs_absorbed.iter().sum::<f64>() / abs_mu.iter().sum::<f64>().max(1e-12);
    let (ret_mean, ret_std) = mean_std(&returns);
    let actuators: Vec<&str> = acts.iter().map(|x| x.actuator).collect();
    let epsilon = epsilon_of(rule, &policy);
    let report = json!({
        "schema": "gnrel-explain",
        "schema_version": 1,
        "policy": path.display().to_string(),
        "env": robot.id(),
        "episodes": episodes,
        "seed": seed,
        "epsilon": epsilon,
        "return_mean": ret_mean,
        "return_std": ret_std,
        "actions": actuators,
        "components": comps,
        "heatmap": heat,
        "thesis": {"entity_importance": entity, "entity_importance_std": entity_sd, "joint_importance": joint, "joint_importance_std": joint_sd},
        "severity": {"sensor": sensor, "sensor_std": sensor_sd, "actuator": actuator, "actuator_std": actuator_sd},
        "unexplained_share": {"per_action": unexplained, "all": unexplained_all},
    });

    let mut csv = format!("action,{}\n", comps.join(","));
    for (i, row) in heat.iter().enumerate() {
        csv += &format!("{},{}\n", actuators[i], row.iter().map(|v| format!("{v:.5}")).collect::<Vec<_>>().join(","));
    }
    std::fs::create_dir_all(&a.report.out)?;
    let mut parts = Vec::new();
    for (p, text) in [(&outs[0], serde_json::to_string_pretty(&report)? + "\n"), (&outs[1], csv)] {
        let mut s = Staged::new(p)?;
        s.write_all(text.as_bytes())?;
        parts.push(s);
    }
    let title =
        format!("{} relevance heatmap: ε-LRP (ε = {epsilon}), mean over {episodes} episodes, each action row / its max", robot.id());
    let note = format!("unexplained share |absorbed| / |μ| (biases and stabiliser): {:.0} % of all relevance", 100.0 * unexplained_all);
    let png = Staged::new(&outs[2])?;
    crate::plot::heatmap(png.tmp_path(), &title, &actuators, comps, &heat, &note)
        .map_err(|e| anyhow::anyhow!("{}: {e}", outs[2].display()))?;
    parts.push(png);
    let png = Staged::new(&outs[3])?;
    let groups = vec![
        (
            "sensor faults: entity importance (thesis) and severity (share of |R|)",
            comps.iter().map(|c| (*c).to_owned()).collect(),
            vec![("thesis: entity importance", entity, entity_sd), ("severity", sensor, sensor_sd)],
        ),
        (
            "actuator faults: joint importance (thesis) and severity",
            actuators.iter().map(|c| (*c).to_owned()).collect(),
            vec![("thesis: joint importance", joint, joint_sd), ("severity", actuator, actuator_sd)],
        ),
    ];
    crate::plot::bars(png.tmp_path(), &format!("{}: importance over {episodes} episodes (±1 sd)", robot.id()), &groups)
        .map_err(|e| anyhow::anyhow!("{}: {e}", outs[3].display()))?;
    parts.push(png);
    gnrel_files::commit_all(parts)?;
    print_stdout(&format!(
        "{}: {episodes} episodes, return {ret_mean:.1} ± {ret_std:.1}; unexplained share {:.0} %\nreport: {}\n",
        robot.id(),
        100.0 * unexplained_all,
        a.report.out.display()
    ))
}
