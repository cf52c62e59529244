//! `gnrel demo`: the main job. Runs the shipped, trained HalfCheetah GN policy
//! (`policies/half_cheetah.gnrl`) closed-loop in MuJoCo on the no_std runtime, prints the
//! episode return, the relevance heatmap (thesis read-out) as a table and as a PNG it names,
//! the assessment of every lost sensor and blocked actuator (`Policy::assess`: the blob's
//! measured loss, its interval, level and source, and the drift of this run's relevance from
//! the table's conditions), then the relevance shares it is computed beside (a share, never a
//! second level).
//!
//! `--policy FILE.gnrl` runs another blob; `--policy random` a randomly initialised GN, and
//! every line of its output says so.
use super::shared::{PolicyFile, bad_input, check_file_outputs, epsilon_rule, robot_arg, robot_of};
use anyhow::{Context, Result};
use gnrel_analysis::detect::story::Story;
use gnrel_exporter::manifest::Calibration;
use gnrel_exporter::{Manifest, manifest_path};
use gnrel_files::Staged;
use gnrel_models::controllers::{DetectedRuntime, ExplainedRuntime};
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::fault::{self, FaultyEnv};
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_models::rollout::run_episode;
use gnrel_reference::PolicyWeights;
use gnrel_runtime::host::{HostAccumulator, HostPolicy};
use gnrel_runtime::{Aggregation, Fault, Severity};
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The policy: a .gnrl blob (default: the shipped HalfCheetah policy), or `random`.
    #[arg(long)]
    policy: Option<String>,
    /// Environment of `--policy random` (default half-cheetah, or the --robot FILE's; a blob
    /// names its own).
    #[arg(long)]
    env: Option<String>,
    /// Environment steps (1..=1000: at most one episode).
    #[arg(long, default_value_t = MAX_EPISODE_STEPS)]
    steps: usize,
    /// Seed of the reset noise (and of the random initialisation).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hidden width of `--policy random`.
    #[arg(long, default_value_t = 64)]
    width: usize,
    /// ε of the ε-rule (default: the blob's).
    #[arg(long)]
    epsilon: Option<f32>,
    /// Where to write the heatmap PNG.
    #[arg(long, default_value = "gnrel-heatmap.png")]
    heatmap: PathBuf,
    /// Replace an existing heatmap PNG.
    #[arg(long)]
    force: bool,
    /// Inject a fault, usually mid-run: sensor:COMPONENT[:MODE][@STEP] or
    /// actuator:ACTUATOR[:MODE][@STEP] (docs/faults.md). The runtime's detector (the blob's
    /// profile) reports, step by step, the alarm, the isolated fault and its assessment.
    #[arg(long)]
    fault: Option<String>,
}

/// The shipped HalfCheetah policy.
pub fn shipped_half_cheetah() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("policies").join("half_cheetah.gnrl")
}

/// The blob to run, its label on every line, and its name.
fn policy_file(args: &Args, given: Option<&Robot>) -> Result<(PolicyFile, &'static str, String)> {
    match args.policy.as_deref() {
        Some("random") => {
            let robot = robot_arg(args.env.as_deref(), given)?.unwrap_or(BuiltIn::HalfCheetah.robot());
            if !(1..=256).contains(&args.width) {
                bad_input!("--width must be in 1..=256, got {}", args.width);
            }
            let graph = gnrel_models::RobotGraph::for_robot(&robot)?;
            let weights = PolicyWeights::random(graph.topology(), args.width, Aggregation::Sum, args.seed);
            let name = format!("random GN width {}", args.width);
            Ok((PolicyFile::from_bytes(&name, weights.to_blob()?), " [RANDOMLY INITIALISED policy, untrained]", name))
        }
        other => {
            if let Some(env) = &args.env {
                bad_input!("--env {env} applies to --policy random only: a blob names its own robot");
            }
            if other.is_none()
                && let Some(r) = robot_arg(None, given)?
            {
                bad_input!(
                    "the shipped demo policy is HalfCheetah's; give --policy FILE (a blob of {}) or --policy random with --robot",
                    r.id()
                );
            }
            let path = other.map_or_else(shipped_half_cheetah, PathBuf::from);
            Ok((PolicyFile::read(&path)?, "", path.display().to_string()))
        }
    }
}

pub fn run(args: Args, given: Option<&Robot>) -> Result<()> {
    let rule = epsilon_rule(args.epsilon)?;
    if !(1..=MAX_EPISODE_STEPS).contains(&args.steps) {
        bad_input!("--steps must be in 1..={MAX_EPISODE_STEPS} (one episode), got {}", args.steps);
    }
    let (file, label, name) = policy_file(&args, given)?;
    check_file_outputs(&[&file.path], &[("--heatmap", &args.heatmap)], args.force)?;
    // Staged now, so that a place the PNG cannot be written fails before the run.
    let png = Staged::new(&args.heatmap)?;
    let policy = file.parse().context("the runtime refused the blob")?;
    let robot = robot_of(&policy, &name, given)?;
    let (d, agg) = (policy.dims(), policy.aggregation().name());
    println!("gnrel demo: {} — {name} (GN width {}, {agg} aggregation) on the no_std runtime{label}", robot.id(), d.width);

    let graph = gnrel_models::RobotGraph::for_robot(&robot)?;
    let fault = args.fault.as_deref().map(|f| fault::parse(f, &graph)).transpose()?;
    let spread = match fault {
        Some(f) if f.needs_spread() => Some(gnrel_models::episodes::nominal_spread(&policy, &robot, 1, args.seed)?),
        _ => None,
    };
    let mut env = FaultyEnv::new(Env::new(&robot, args.seed)?, fault, spread)?;
    let (ep, acc) = match policy.detector() {
        Some(_) => {
            let mut ctl = DetectedRuntime::new(policy.clone(), policy.clone(), rule)?;
            let mut log = Story::default();
            let ep = run_episode(&mut env, &mut ctl, args.steps, |ctl, tr| -> Result<()> {
                log.step(&policy, &graph, fault, tr.t, ctl.status());
                Ok(())
            })?;
            print!("{}", log.finish(&graph, fault, ep.steps));
            (ep, ctl.explained_mut().take_accumulator())
        }
        None => {
            if fault.is_some() {
                println!(
                    "detector: {name} has no detector profile (gnrel calibrate --detector writes one); the fault is injected, not detected"
                );
            }
            let mut ctl = ExplainedRuntime::new(policy.clone(), rule);
            let ep = run_episode(&mut env, &mut ctl, args.steps, |_, _| Ok::<(), anyhow::Error>(()))?;
            (ep, ctl.take_accumulator())
        }
    };
    let success = super::shared::goal_text(ep.success);
    let (steps, ret) = (ep.steps, ep.into_return()?);
    println!("episode: {steps} steps, return {ret:.2}{success}{label}");
    print_heatmap(&policy, &acc)?;
    let assessed = gnrel_analysis::assessment::assess(&policy, &graph, &gnrel_analysis::assessment::thesis_faults(&graph), Some(&acc))?;
    print!("\n{}", assessed.text());
    print_shares(&policy, &acc, calibration(&file.path, policy.thresholds()).as_ref(), label)?;

    let readout = acc.readout()?;
    let (comps, acts) = (policy.components(), policy.actions());
    let names: Vec<&str> = acts.iter().map(|a| a.actuator).collect();
    let values: Vec<Vec<f64>> = (0..acts.len()).map(|a| (0..comps.len()).map(|c| f64::from(readout.heat(a, c))).collect()).collect();
    let title = format!("{} relevance heatmap (ε-LRP, {steps} steps; row / max |R|){label}", robot.id());
    gnrel_plot::heatmap(png.tmp_path(), &title, &names, comps, &values, "")
        .map_err(|e| anyhow::anyhow!("{}: the heatmap PNG could not be written: {e}", args.heatmap.display()))?;
    png.commit()?;
    println!("\nheatmap PNG: {}{label}", args.heatmap.display());
    Ok(())
}

/// The `calibration` record of the blob's manifest (`FILE.manifest.json`, written by
/// `gnrel calibrate`), if it is there and records the thresholds the blob carries.
fn calibration(blob: &std::path::Path, thresholds: [f32; 3]) -> Option<Calibration> {
    let c = Manifest::read(&manifest_path(blob))?.provenance.calibration?;
    (c.thresholds.map(|t| t as f32) == thresholds).then_some(c)
}

/// What a calibration record says of the sweeps it was checked on but not fitted to.
fn held_out_text(c: &Calibration) -> String {
    let (matching, of) = c.held_out.iter().fold((0, 0), |(m, o), h| (m + h.matching, o + h.of));
    if of == 0 {
        "\n  (on other policies fewer are, see docs/faults.md)".into()
    } else {
        format!("\n  and {matching} of {of} faults of sweeps it was not fitted to (held out)")
    }
}

/// The heatmap table.
fn print_heatmap(policy: &HostPolicy<'_>, acc: &HostAccumulator) -> Result<()> {
    let readout = acc.readout()?;
    let (comps, acts) = (policy.components(), policy.actions());
    println!("\nrelevance heatmap (ε-rule; mean over steps, each action row / its max |R|):");
    // Columns as wide as their names (the Fetch arm's are `robot0:…_link`).
    let head = "action \\ component";
    let lw = acts.iter().map(|a| a.actuator.len()).chain([head.len()]).max().unwrap_or(0);
    let cw: Vec<usize> = comps.iter().map(|c| c.len().max(10)).collect();
    print!("{head:>lw$}");
    for (c, w) in comps.iter().zip(&cw) {
        print!(" {c:>w$}");
    }
    println!();
    for (a, info) in acts.iter().enumerate() {
        print!("{:>lw$}", info.actuator);
        for (c, w) in cw.iter().enumerate() {
            print!(" {:>w$.3}", readout.heat(a, c));
        }
        println!();
    }
    Ok(())
}

/// The relevance shares — the runtime's live read-out, shown as what it is: each component's and
/// action's share of the relevance magnitude, not a level (the assessment above is the one
/// answer to "what does this fault cost") — and how the assessment reads them where its table
/// has no row.
fn print_shares(policy: &HostPolicy<'_>, acc: &HostAccumulator, calibration: Option<&Calibration>, label: &str) -> Result<()> {
    let (comps, acts) = (policy.components(), policy.actions());
    let t = policy.thresholds();
    println!(
        "\nrelevance shares (the runtime's live read-out, not a level){label}: each component's and action's share of the relevance\n  magnitude, mean |R| per step (each kind sums to 100 %; docs/faults.md)"
    );
    let rank = |fault: fn(usize) -> Fault, n: usize| -> Result<Vec<(usize, Severity)>> {
        let mut v: Vec<_> = (0..n).map(|i| Ok((i, policy.severity(acc, fault(i))?))).collect::<Result<_>>()?;
        v.sort_by_key(|(_, s)| s.rank);
        Ok(v)
    };
    let nw = comps.iter().map(|c| c.len()).chain(acts.iter().map(|a| a.actuator.len())).max().unwrap_or(0).max(14);
    println!("  sensors (components), largest first:");
    for (c, s) in rank(Fault::Sensor, comps.len())? {
        println!("  {:>2}. {:<nw$} {:>5.1} %", s.rank, comps[c], 100.0 * s.score);
    }
    println!("  actuators (actions), largest first:");
    for (a, s) in rank(Fault::Actuator, acts.len())? {
        println!("  {:>2}. {:<nw$} {:>5.1} %", s.rank, acts[a].actuator, 100.0 * s.score);
    }
    let bands = "negligible < 10 %, minor 10–30 %, major 30–60 %, critical > 60 % of the return lost";
    match calibration {
        Some(c) => println!(
            "  a fault the table has no row for is assessed from its share (× its mode's relative size) through this blob's\n  calibrated thresholds (minor ≥ {:.1} %, major ≥ {:.1} %, critical ≥ {:.1} %), which predict the band it costs ({bands});\n  fitted with `gnrel calibrate` on {} measured faults of its sweeps, {} of them in their band there (in sample){}",
            100.0 * t[0],
            100.0 * t[1],
            100.0 * t[2],
            c.of,
            c.matching,
            held_out_text(c)
        ),
        None => println!(
            "  a fault the table has no row for is assessed from its share through this blob's thresholds (minor ≥ {:.1} %, major ≥ {:.1} %,\n  critical ≥ {:.1} %), NOT calibrated: a score range until `gnrel calibrate` fits them to measured fault sweeps ({bands})",
            100.0 * t[0],
            100.0 * t[1],
            100.0 * t[2]
        ),
    }
    Ok(())
}
