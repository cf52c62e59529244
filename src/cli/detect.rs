//! `gnrel detect --policy FILE --episodes K --seed S --out DIR`: every single fault in every mode
//! injected at onsets spread over the episode (episode k of a fault at 10, 30, 50 or 70 % of
//! the episode's length), and K nominal episodes on the robot as built and under each benign
//! shift, watched by the runtime's online detector and three baselines on the same steps.
//! Writes `DIR/detect.json` (schema: docs/detect.md), `DIR/confusion.csv` and
//! `DIR/confusion.png` (the runtime detector's true fault against its suspect at the alarm).
//!
//! The detector's profile is the blob's (`gnrel calibrate --detector` writes it); a blob
//! without one gets a profile fitted here from nominal episodes at seeds from
//! [`FIT_SEED`](gnrel_analysis::detect::fit::FIT_SEED), and the report says so.
use super::shared::{PolicyEpisodes, PolicyFile, ReportArgs, bad_input, check_outputs, print_stdout};
use anyhow::Result;
use gnrel_analysis::detect::fit::FitPlan;
use gnrel_analysis::detect::report::{self, ProfileRecord};
use gnrel_analysis::detect::{self, BENIGN_SHIFTS, Plan};
use gnrel_analysis::faults::Conditions;
use gnrel_files::{ReportDir, Staged};
use gnrel_models::RobotGraph;
use gnrel_models::robot::Robot;
use gnrel_models::shift::Shift;
use gnrel_runtime::DetectorParams;
use gnrel_runtime::host::HostPolicy;
use std::path::Path;

#[derive(clap::Args, Debug)]
pub struct Args {
    #[command(flatten)]
    report: ReportArgs,
    /// The shifts the nominal episodes also run under (comma-separated `gnrel faults --shift`
    /// specs; `none` for none). Default: mass=1.25, friction=0.7, actuator=0.8, damping=2,
    /// obs-noise=0.1, obs-delay.
    #[arg(long, value_name = "SPECS")]
    shifts: Option<String>,
    /// Threads (default: every core). The report is byte-identical whatever the count.
    #[arg(long, value_parser = gnrel_analysis::par::parse_threads)]
    threads: Option<usize>,
    /// Fit a profile here even when the blob has one.
    #[arg(long)]
    refit: bool,
    #[command(flatten)]
    fit: FitArgs,
}

/// How a detector profile is fitted (`gnrel detect` for a blob without one or with `--refit`,
/// `gnrel calibrate --detector`): a flag per [`DetectorParams::PARAMS`] and the fit's own two;
/// defaults: docs/detect.md.
#[derive(clap::Args, Debug, Clone)]
pub struct FitArgs {
    #[command(flatten)]
    params: DetectorFlags,
    /// Threshold margin over the largest nominal CUSUM.
    #[arg(long, default_value_t = FitPlan::default().margin)]
    pub margin: f64,
    /// Perturbation of the commands while fitting the predictor (share of the half-range).
    #[arg(long, default_value_t = FitPlan::default().explore)]
    pub explore: f64,
}

/// The detector's parameters as flags, made from the runtime's one list of them.
#[derive(Debug, Clone)]
struct DetectorFlags(DetectorParams);

impl clap::Args for DetectorFlags {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        DetectorParams::PARAMS.iter().fold(cmd, |c, p| {
            let help = format!("{} [default: {}]", p.doc, (p.get)(&DetectorParams::DEFAULT) as f32);
            c.arg(clap::Arg::new(p.name).long(p.flag).value_name("VALUE").help(help))
        })
    }
    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

impl clap::FromArgMatches for DetectorFlags {
    fn from_arg_matches(m: &clap::ArgMatches) -> std::result::Result<Self, clap::Error> {
        let mut flags = DetectorFlags(DetectorParams::DEFAULT);
        flags.update_from_arg_matches(m)?;
        Ok(flags)
    }
    fn update_from_arg_matches(&mut self, m: &clap::ArgMatches) -> std::result::Result<(), clap::Error> {
        for p in &DetectorParams::PARAMS {
            if let Some(text) = m.get_one::<String>(p.name)
                && !(p.set)(&mut self.0, text)
            {
                return Err(clap::Error::raw(
                    clap::error::ErrorKind::ValueValidation,
                    format!("invalid value '{text}' for '--{}'\n", p.flag),
                ));
            }
        }
        Ok(())
    }
}

impl FitArgs {
    /// The fit plan of these flags (the rest: defaults).
    pub fn plan(&self) -> Result<FitPlan> {
        let params = self.params.0;
        let fit_ok = self.margin.is_finite() && self.margin >= 1.0 && self.explore > 0.0 && self.explore <= 1.0;
        if params.check().is_err() || !fit_ok {
            bad_input!(
                "detector fit: --kappa, --kappa-isolation and --cap must be > 0, --confirm >= 1, --bias-ratio in (0, 1), --margin >= 1, --memory in (0, 1), --changed-share and --adapt in [0, 1), --explore in (0, 1]"
            );
        }
        Ok(FitPlan { params, margin: self.margin, explore: self.explore, ..FitPlan::default() })
    }
}

pub fn run(a: Args, given: Option<&Robot>) -> Result<()> {
    a.report.runs.validate()?;
    let PolicyEpisodes { policy: path, episodes, seed } = &a.report.runs;
    let (episodes, seed) = (*episodes, *seed);
    let out = &a.report.out;
    let (json_path, csv_path, png_path) = (out.join("detect.json"), out.join("confusion.csv"), out.join("confusion.png"));
    let outputs = [("detect.json", json_path.as_path()), ("confusion.csv", &csv_path), ("confusion.png", &png_path)];
    check_outputs(&[path.as_path()], &outputs, a.report.force)?;
    let shifts = a.shifts.as_deref().map_or_else(|| Ok(BENIGN_SHIFTS.to_vec()), Shift::parse_list)?;
    // Every flag is checked before the report directory exists.
    let fit_plan = a.fit.plan()?;
    let file = PolicyFile::read(path)?;
    let policy = file.parse()?;
    let name = path.display().to_string();
    let robot = super::shared::robot_of(&policy, &name, given)?;
    if policy.detector().is_some() && !a.refit && fit_plan != FitPlan::default() {
        bad_input!(
            "{name} has its own detector profile, which this sweep measures: the fit's flags (--kappa, --cap, --margin, …) take effect only with --refit"
        );
    }
    let graph = RobotGraph::for_robot(&robot)?;
    let _dir = ReportDir::open(out)?;
    check_outputs(&[path.as_path()], &outputs, a.report.force)?;

    let conditions = Conditions::nominal(&robot);
    let (profiled_bytes, source, baselines) = detect::prepare(&policy, file.bytes(), &name, a.refit, &fit_plan, &conditions)?;
    let profiled = HostPolicy::parse(&profiled_bytes).map_err(|e| anyhow::anyhow!("the profiled blob: {e}"))?;
    let Some(p) = profiled.detector() else { bad_input!("{name}: no detector profile") };
    let threads = gnrel_analysis::par::threads(a.threads);
    eprintln!("{name}: detection sweep, {episodes} episodes per fault and condition, on {threads} thread(s)");
    let trials = detect::run(&policy, &profiled, &robot, &baselines, &Plan { episodes, seed, shifts, threads })?;
    let faulted: Vec<&detect::Trial> = trials.iter().filter(|t| t.fault.is_some()).collect();
    let unreached = faulted.iter().filter(|t| t.steps <= t.onset).count();
    if unreached > 0 {
        eprintln!(
            "warning: {unreached} of {} faulted episodes ended (the robot fell) before their fault's onset: \
             those faults never happened and are not counted as detected; a policy that stays up longer is needed to measure them",
            faulted.len()
        );
    }
    let record = ProfileRecord::of(source, &p);
    let sha = gnrel_exporter::manifest::sha256_hex(file.bytes());
    let r = report::build(&policy, &graph, &name, &sha, record, trials, episodes, seed)?;
    let (names, m) = report::confusion(&r, &graph);
    let png = Staged::new(&png_path)?;
    report::confusion_png(png.tmp_path(), &format!("{}: the runtime detector's isolation", robot.id()), &names, &m)?;
    let json = Staged::holding(&json_path, (serde_json::to_string_pretty(&r)? + "\n").as_bytes())?;
    let csv = Staged::holding(&csv_path, report::confusion_csv(&names, &m).as_bytes())?;
    gnrel_files::commit_all(vec![json, csv, png])?;
    print_stdout(&(report::text(&r) + &format!("report: {}\n", Path::new(out).join("detect.json").display())))
}
