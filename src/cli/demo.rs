//! `gnrel demo`: the main job. Runs a GN policy closed-loop in MuJoCo on the no_std runtime,
//! prints the episode return, the relevance heatmap (thesis read-out) and the fault-severity
//! rankings.
//!
//! Until trained policies ship (models/*.gnrl), the policy is **randomly initialised**, and
//! every line of output says so.
use anyhow::{Context, Result};
use gnrel_exporter::{GraphTables, PolicyWeights};
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use gnrel_runtime::{Accumulator, Aggregation, Fault, Policy, Relevance, Rule, Workspace};

/// Capacities of the host CLI's runtime: every supported planar robot at width ≤ 256.
pub type HostPolicy<'a> = Policy<'a, 16, 16, 256, 16, 8>;
type HostWorkspace = Workspace<16, 16, 256, 16, 8>;
type HostRelevance = Relevance<16, 16, 16, 8>;
type HostAccumulator = Accumulator<16, 8>;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Environment.
    #[arg(long, default_value = "half-cheetah")]
    env: String,
    /// Environment steps (one episode, cut short).
    #[arg(long, default_value_t = 300)]
    steps: usize,
    /// Seed of the reset noise and of the random initialisation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Hidden width of the randomly initialised GN policy.
    #[arg(long, default_value_t = 64)]
    width: usize,
}

pub fn run(args: Args) -> Result<()> {
    let robot = Robot::from_name(&args.env)?.require_env()?;
    anyhow::ensure!((1..=256).contains(&args.width), "--width must be in 1..=256, got {}", args.width);
    let mut env = Env::new(robot, args.seed)?;
    let tables = GraphTables::from_graph(env.graph());
    let weights = PolicyWeights::random(tables, args.width, Aggregation::Sum, args.seed);
    let blob: &'static [u8] = Box::leak(weights.to_blob()?.into_boxed_slice());
    let policy = HostPolicy::parse(blob).context("the runtime refused the generated blob")?;
    let mut ws = Box::new(HostWorkspace::new());
    let mut rel = Box::new(HostRelevance::new());
    let mut acc = Box::new(HostAccumulator::new());

    let label = "RANDOMLY INITIALISED policy (untrained; trained policies come with the trainer)";
    println!("gnrel demo: {} — GN width {} on the no_std runtime — {label}", robot.id(), args.width);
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
    println!("episode: {steps} steps, return {ret:.2}  [{label}]");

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
    println!("\n[{label}]");
    Ok(())
}
