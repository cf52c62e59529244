//! `gnrel explain --policy FILE --episodes 20 --seed S --out DIR [--epsilon E] [--threads N]`: the thesis's
//! Algorithm 4 — the policy's relevance averaged over closed-loop episodes on the no_std
//! runtime — and beside it the runtime's severity. Writes `DIR/explain.json` (schema in
//! docs/faults.md), `DIR/heatmap.csv`, `DIR/heatmap.png` (actions × components, colour bar,
//! the unexplained share) and `DIR/importance.png` (entity and joint importance, thesis
//! read-out beside the severity, ±1 standard deviation over episodes). The analysis is
//! `gnrel_analysis::explain`.
use super::shared::{PolicyEpisodes, PolicyFile, ReportArgs, check_outputs, epsilon_rule, print_stdout};
use anyhow::Result;
use gnrel_files::{ReportDir, Staged};
use gnrel_models::robot::Robot;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    report: ReportArgs,
    /// ε of the ε-rule (default: the blob's).
    #[arg(long)]
    epsilon: Option<f32>,
    /// Threads the episodes run on (default: every core). The report is byte-identical
    /// whatever the count.
    #[arg(long, value_parser = gnrel_analysis::par::parse_threads)]
    threads: Option<usize>,
}

pub fn run(a: Args, given: Option<&Robot>) -> Result<()> {
    a.report.runs.validate()?;
    let rule = epsilon_rule(a.epsilon)?;
    let threads = gnrel_analysis::par::threads(a.threads);
    let PolicyEpisodes { policy: path, episodes, seed } = &a.report.runs;
    let names = ["explain.json", "heatmap.csv", "heatmap.png", "importance.png"];
    let outs: Vec<PathBuf> = names.iter().map(|n| a.report.out.join(n)).collect();
    let flags: Vec<(&'static str, &std::path::Path)> = names.iter().zip(&outs).map(|(n, p)| (*n, p.as_path())).collect();
    check_outputs(&[path], &flags, a.report.force)?;
    let file = PolicyFile::read(path)?;
    let policy = file.parse()?;
    let name = path.display().to_string();
    let robot = super::shared::robot_of(&policy, &name, given)?;
    let _dir = ReportDir::open(&a.report.out)?;
    check_outputs(&[path], &flags, a.report.force)?;
    let report = gnrel_analysis::explain::explain(&policy, &name, &robot, (*episodes, *seed), rule, threads)?;

    let (heatmap, importance) = (Staged::new(&outs[2])?, Staged::new(&outs[3])?);
    report.draw_heatmap(heatmap.tmp_path())?;
    report.draw_importance(importance.tmp_path())?;
    let parts = vec![
        Staged::holding(&outs[0], report.to_json().as_bytes())?,
        Staged::holding(&outs[1], report.heatmap_csv().as_bytes())?,
        heatmap,
        importance,
    ];
    gnrel_files::commit_all(parts)?;
    let assessed = report.assessment.as_ref().map(|a| a.text()).unwrap_or_default();
    print_stdout(&format!(
        "{}: {episodes} episodes, return {:.1} ± {:.1}; unexplained share {:.0} %\n{assessed}report: {}\n",
        robot.id(),
        report.return_mean,
        report.return_std,
        100.0 * report.unexplained_share.all,
        a.report.out.display()
    ))
}
