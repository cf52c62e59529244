//! `gnrel demo`: the main job. Runs the shipped, trained HalfCheetah GN policy
//! (`policies/half_cheetah.gnrl`) closed-loop in MuJoCo on the no_std runtime, prints the episode
//! return, the relevance heatmap (thesis read-out) as a table and as a PNG it names, and the
//! fault-severity rankings.
//!
//! `--policy FILE.gnrl` runs another blob; `--policy random` a randomly initialised GN, and
//! every line of its output says so.
use anyhow::{Context, Result};
use gnrel_exporter::{GraphTables, PolicyWeights};
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use gnrel_runtime::{Accumulator, Aggregation, Fault, Policy, Relevance, Rule, Workspace};
use std::path::PathBuf;

/// Capacities of the host CLI's runtime: every supported planar robot at width ≤ 256.
pub type HostPolicy<'a> = Policy<'a, 16, 16, 256, 16, 8>;
type HostWorkspace = Workspace<16, 16, 256, 16, 8>;
/// Relevance storage for [`HostPolicy`].
pub type HostRelevance = Relevance<16, 16, 16, 8>;
type HostAccumulator = Accumulator<16, 8>;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The policy: a .gnrl blob (default: the shipped HalfCheetah policy), or `random`.
    #[arg(long)]
    policy: Option<String>,
    /// Environment of `--policy random` (a blob names its own).
    #[arg(long, default_value = "half-cheetah")]
    env: String,
    /// Environment steps (at most one episode).
    #[arg(long, default_value_t = 1000)]
    steps: usize,
    /// Seed of the reset noise (and of the random initialisation).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hidden width of `--policy random`.
    #[arg(long, default_value_t = 64)]
    width: usize,
    /// Where to write the heatmap PNG.
    #[arg(long, default_value = "gnrel-heatmap.png")]
    heatmap: PathBuf,
}

/// The shipped HalfCheetah policy.
pub fn shipped_half_cheetah() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("policies").join("half_cheetah.gnrl")
}

pub fn run(args: Args) -> Result<()> {
    let (policy, label, name) = match args.policy.as_deref() {
        Some("random") => {
            let robot = Robot::from_name(&args.env)?.require_env()?;
            if !(1..=256).contains(&args.width) {
                super::bad_input!("--width must be in 1..=256, got {}", args.width);
            }
            let env = Env::new(robot, args.seed)?;
            let weights = PolicyWeights::random(GraphTables::from_graph(env.graph()), args.width, Aggregation::Sum, args.seed);
            let blob: &'static [u8] = Box::leak(weights.to_blob()?.into_boxed_slice());
            let policy = HostPolicy::parse(blob).context("the runtime refused the generated blob")?;
            (policy, " [RANDOMLY INITIALISED policy, untrained]", format!("random GN width {}", args.width))
        }
        other => {
            let path = other.map_or_else(shipped_half_cheetah, PathBuf::from);
            (super::eval::load(&path)?, "", path.display().to_string())
        }
    };
    let robot = Robot::from_name(policy.robot())?.require_env()?;
    let mut env = Env::new(robot, args.seed)?;
    let mut ws = Box::new(HostWorkspace::new());
    let mut rel = Box::new(HostRelevance::new());
    let mut acc = Box::new(HostAccumulator::new());
    println!(
        "gnrel demo: {} — {name} (GN width {}, {:?} aggregation) on the no_std runtime{label}",
        robot.id(),
        policy.dims().width,
        policy.aggregation()
    );
    let mut obs = env.reset();
    let (mut ret, mut steps) = (0.0, 0);
    let mut obs32 = Vec::with_capacity(obs.len());
    for _ in 0..args.steps {
        obs32.clear();
        obs32.extend(obs.iter().map(|&x| x as f32));
        let action: Vec<f64> = match policy.act(&obs32, &mut ws) {
            Ok(a) => a.iter().map(|&x| f64::from(x)).collect(),
            Err(e) => anyhow::bail!("runtime refused the observation at step {steps}: {e}"),
        };
        policy.relevance(&mut ws, Rule::Epsilon(policy.epsilon()), &mut rel)?;
        acc.add(&rel);
        let s = env.step(&action)?;
        ret += s.reward;
        steps += 1;
        obs = s.obs;
        if s.terminated || s.truncated {
            break;
        }
    }
    println!("episode: {steps} steps, return {ret:.2}{label}");

    let readout = acc.readout()?;
    let comps = policy.components();
    let acts = policy.actions();
    println!("\nrelevance heatmap (ε-rule; mean over steps, each action row / its max |R|):");
    print!("{:>18}", "action \\ component");
    for c in comps {
        print!(" {:>10}", c);
    }
    println!();
    for (a, info) in acts.iter().enumerate() {
        print!("{:>18}", info.actuator);
        for c in 0..comps.len() {
            print!(" {:>10.3}", readout.heat(a, c));
        }
        println!();
    }
    let rank = |fault: fn(usize) -> Fault, n: usize| -> Result<Vec<(usize, gnrel_runtime::Severity)>> {
        let mut v: Vec<_> = (0..n).map(|i| Ok((i, policy.severity(&acc, fault(i))?))).collect::<Result<_>>()?;
        v.sort_by_key(|(_, s)| s.rank);
        Ok(v)
    };
    println!("\nsensor-fault severity (entity importance), most severe first:");
    for (c, s) in rank(Fault::Sensor, comps.len())? {
        println!("  {:>2}. {:<14} score {:.3}  {}", s.rank, comps[c], s.score, s.level.name());
    }
    println!("\nactuator-fault severity (joint importance), most severe first:");
    for (a, s) in rank(Fault::Actuator, acts.len())? {
        println!("  {:>2}. {:<14} score {:.3}  {}", s.rank, acts[a].actuator, s.score, s.level.name());
    }
    let names: Vec<&str> = acts.iter().map(|a| a.actuator).collect();
    let values: Vec<Vec<f64>> = (0..acts.len()).map(|a| (0..comps.len()).map(|c| f64::from(readout.heat(a, c))).collect()).collect();
    let title = format!("{} relevance heatmap (ε-LRP, {steps} steps; row / max |R|){label}", robot.id());
    match gnrel_trainer::plot::heatmap(&args.heatmap, &title, &names, comps, &values) {
        Ok(()) => println!("\nheatmap PNG: {}{label}", args.heatmap.display()),
        Err(e) => println!("\nheatmap PNG not written ({}: {e})", args.heatmap.display()),
    }
    Ok(())
}
