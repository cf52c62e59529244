//! `gnrel faults --policy FILE --episodes K --seed S --out DIR`: the nominal run and every single
//! fault of the robot (each component's sensors, each actuator, in every mode), K fixed-seed
//! episodes each on the no_std runtime; per fault the mean return with its 95 % confidence
//! interval, the drop against nominal, and the runtime's predicted severity; per fault kind and
//! pooled the rank correlations of prediction and drop, with permutation p-values, for the
//! runtime's severity and for every other read-out and baseline measured on the same steps.
//! Writes `DIR/faults.json` (schema: docs/faults.md), `DIR/faults.csv` and `DIR/faults.png`.
//! The analysis is `gnrel_analysis::faults`; this file holds the flags, the staging and the
//! printing.
use super::shared::{PolicyEpisodes, PolicyFile, ReportArgs, check_outputs, print_stdout, progress_bar};
use anyhow::{Context, Result};
use gnrel_analysis::faults::report::{self, CriticRecord, Head};
use gnrel_analysis::faults::{self as analysis, FaultsReport, critic};
use gnrel_files::{ReportDir, Staged};
use gnrel_models::RobotGraph;
use gnrel_models::robot::Robot;
use indicatif::ProgressBar;
use std::path::{Path, PathBuf};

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
    critic: Option<PathBuf>,
    /// Sweep a changed robot (domain shift): mass=K, friction=K, actuator=K, damping=K,
    /// obs-noise=SIGMA, obs-delay, random=SEED, slope=DEG, gravity=K, payload=KG[@BODY],
    /// joint-friction=F, latency=N, dropout=P, or several joined by + (docs/faults.md, "Domain
    /// shift").
    #[arg(long, value_name = "SPEC", value_parser = gnrel_models::shift::Shift::parse)]
    shift: Option<gnrel_models::shift::Shift>,
    /// Threads the faults are swept on (default: every core). The report is byte-identical
    /// whatever the count.
    #[arg(long, value_parser = gnrel_analysis::par::parse_threads)]
    threads: Option<usize>,
    /// Start every fault at this step of each episode (default 0: from the first step; a sweep
    /// with an onset is refused as a fault table or a calibration, which measure faults from
    /// the first step).
    #[arg(long, value_name = "STEP", default_value_t = 0, value_parser = gnrel_models::fault::parse_onset)]
    onset: usize,
    /// Settle the levels: the nominal and random runs take this many episodes, and each fault
    /// more batches of --episodes (the next seeds) while its own loss interval spans a band
    /// edge, up to this many (docs/faults.md).
    #[arg(long, value_name = "EPISODES")]
    settle: Option<usize>,
}

/// The sweep's progress on a bar.
struct Bar(ProgressBar);

impl analysis::Progress for Bar {
    fn stage(&self, what: &str) {
        self.0.set_message(what.to_owned());
    }
    fn advance(&self) {
        self.0.inc(1);
    }
}

pub fn run(a: Args, given: Option<&Robot>) -> Result<()> {
    a.report.runs.validate()?;
    let PolicyEpisodes { policy: policy_path, episodes, seed } = &a.report.runs;
    let (episodes, seed) = (*episodes, *seed);
    let out = &a.report.out;
    let (json_path, csv_path, png_path) = (out.join("faults.json"), out.join("faults.csv"), out.join("faults.png"));
    let inputs: Vec<&Path> = std::iter::once(policy_path.as_path()).chain(a.critic.as_deref()).collect();
    let outputs = [("faults.json", json_path.as_path()), ("faults.csv", &csv_path), ("faults.png", &png_path)];
    check_outputs(&inputs, &outputs, a.report.force)?;
    let file = PolicyFile::read(policy_path)?;
    let policy = file.parse()?;
    let name = policy_path.display().to_string();
    let robot = super::shared::robot_of(&policy, &name, given)?;
    let graph = RobotGraph::for_robot(&robot)?;
    let shift = a.shift.clone();
    shift.as_ref().map(|s| analysis::Conditions::check(&robot, s)).transpose()?;
    let nominal_episodes = analysis::check_settle(a.settle, episodes)?;
    let (obs, actions) = (policy.dims().obs, graph.actions.len());
    let load = |p: &Path| critic::Critic::for_sweep(p, &robot, nominal_episodes, obs, actions).context("--critic");
    let mut critic = a.critic.as_deref().map(load).transpose()?;

    // The report directory, held before the sweep: a place that cannot take the report, or
    // another run writing into it, is refused now, not after the work.
    let _dir = ReportDir::open(out)?;
    check_outputs(&inputs, &outputs, a.report.force)?;
    let faults = analysis::sweep::faults(&graph, a.thesis_modes).len();
    let bar = Bar(progress_bar(analysis::work(episodes, faults)));
    let conditions = match &shift {
        Some(s) => analysis::Conditions::shifted(&policy, &robot, s.clone(), episodes, seed)?,
        None => analysis::Conditions::nominal(&robot),
    };
    let threads = gnrel_analysis::par::threads(a.threads);
    let plan = analysis::Plan { episodes, seed, thesis_only: a.thesis_modes, threads, onset: a.onset, settle: a.settle };
    let sweep = analysis::run(&policy, &conditions, plan, critic.as_mut(), &bar)?;
    bar.0.finish_and_clear();
    let critic = a.critic.as_ref().zip(sweep.critic.as_ref());
    let critic = critic.map(|(path, e)| CriticRecord { checkpoint: path.display().to_string(), actor_gap: e.actor_gap });
    let table = report::TableRecord::of(&policy, seed, episodes, &sweep.nominal.profile, &sweep.nominal.episode_profiles);
    let policy_sha256 = gnrel_exporter::manifest::sha256_hex(file.bytes());
    let shift = shift.map(|s| report::ShiftRecord { spec: s.name(), code: s.code(), strength: s.strength(), factors: s.factors() });
    let head =
        Head { policy: name, env: robot.id().into(), episodes, seed, epsilon: policy.epsilon(), critic, policy_sha256, table, shift };
    let report = FaultsReport::build(head, &sweep.rows, &sweep.nominal, sweep.random.clone(), threads);

    let png = Staged::new(&png_path)?;
    report::scatter(png.tmp_path(), robot.id(), episodes, &sweep.rows)?;
    let json = Staged::holding(&json_path, report.to_json().as_bytes())?;
    let csv = Staged::holding(&csv_path, report::csv(&sweep.rows).as_bytes())?;
    gnrel_files::commit_all(vec![json, csv, png])?;

    if report.nominal.return_mean <= sweep.random.return_mean {
        eprintln!(
            "warning: the policy's nominal return {:.1} is no better than a random policy's {:.1} on the same seeds: \
             the loss scale (0 nominal, 1 random) runs backwards, so the losses and levels below mean nothing; \
             sweep a trained policy",
            report.nominal.return_mean, sweep.random.return_mean
        );
    }
    print_stdout(&(report.text(robot.id(), sweep.random.return_mean, sweep.rows.len()) + &format!("report: {}\n", out.display())))
}
