//! `gnrel eval --policy FILE --episodes K --seed S [--fault sensor:NAME|actuator:NAME]
//! [--engine runtime|host] [--json]`: per-episode returns, mean and std of a `.gnrl` policy.
//!
//! `--engine runtime` (default) runs the blob on the no_std runtime; `--engine host` on the
//! f64 host model built from the same blob. A corrupt, truncated or wrong-version blob is
//! refused with the runtime's typed error message and exit status 2.
use anyhow::{Context, Result, bail};
use gnrel_models::env::Env;
use gnrel_models::fault::{Fault, FaultyEnv};
use gnrel_models::robot::Robot;
use gnrel_runtime::Workspace;
use serde_json::json;
use std::path::PathBuf;

use super::demo::HostPolicy;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// The policy blob (.gnrl).
    #[arg(long)]
    policy: PathBuf,
    /// Episodes to run.
    #[arg(long, default_value_t = 10)]
    episodes: usize,
    /// Seed of the first episode's reset noise (episode k uses seed + k).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Inject a fault: sensor:COMPONENT or actuator:ACTUATOR.
    #[arg(long)]
    fault: Option<String>,
    /// Which engine computes the actions: runtime (the no_std runtime) or host (f64 model).
    #[arg(long, default_value = "runtime", value_parser = ["runtime", "host"])]
    engine: String,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Why a blob was refused: exits with status 2 (bad input), with the runtime's message.
#[derive(Debug, thiserror::Error)]
#[error("{path}: {error}")]
pub struct BadBlob {
    path: String,
    error: gnrel_runtime::BlobError,
}

/// The f64 host model of a parsed blob.
pub fn host_model(p: &HostPolicy<'_>) -> gnrel_trainer::GnPolicy {
    let d = p.dims();
    let layers: [Vec<f64>; 8] = std::array::from_fn(|l| {
        let layer = p.layer(l).expect("eight layers");
        let (rows, cols) = (layer.rows, layer.cols);
        let mut v: Vec<f64> = (0..rows).flat_map(|i| (0..cols).map(move |j| f64::from(layer.weight(i, j)))).collect();
        v.extend((0..layer.bias_rows()).flat_map(|k| (0..cols).map(move |j| f64::from(layer.bias_value(k, j)))));
        v
    });
    gnrel_trainer::GnPolicy {
        nodes: d.nodes,
        edges: (0..d.edges).filter_map(|k| p.edge(k)).collect(),
        edge_in: d.edge_in,
        node_in: d.node_in,
        width: d.width,
        actions: d.actions,
        obs_slot: (0..d.obs).filter_map(|i| p.obs_slot(i)).collect(),
        obs_component: (0..d.obs).filter_map(|i| p.obs_component(i)).collect(),
        components: d.components,
        ctrl: p.actions().iter().map(|a| [f64::from(a.ctrl[0]), f64::from(a.ctrl[1])]).collect(),
        aggregation: match p.aggregation() {
            gnrel_runtime::Aggregation::Sum => gnrel_trainer::Aggregation::Sum,
            gnrel_runtime::Aggregation::Mean => gnrel_trainer::Aggregation::Mean,
            gnrel_runtime::Aggregation::Max => gnrel_trainer::Aggregation::Max,
        },
        layers,
    }
}

/// Reads and parses a blob file with the host CLI's capacities.
pub fn load(path: &PathBuf) -> Result<HostPolicy<'static>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading policy {}", path.display()))?;
    let blob: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    HostPolicy::parse(blob).map_err(|error| BadBlob { path: path.display().to_string(), error }.into())
}

pub fn run(args: Args) -> Result<()> {
    let policy = load(&args.policy)?;
    let robot = Robot::from_name(policy.robot())?.require_env()?;
    let host = (args.engine == "host").then(|| host_model(&policy));
    let mut ws = Box::new(Workspace::new());
    let mut returns = Vec::with_capacity(args.episodes);
    let mut fault_name = None;
    for ep in 0..args.episodes {
        let env = Env::new(robot, args.seed + ep as u64)?;
        if env.obs_dim() != policy.dims().obs || env.action_dim() != policy.dims().actions {
            bail!(
                "{} was exported for {} with {} observations and {} actions; the environment has {} and {}",
                args.policy.display(),
                policy.robot(),
                policy.dims().obs,
                policy.dims().actions,
                env.obs_dim(),
                env.action_dim()
            );
        }
        let fault = args.fault.as_deref().map(|f| Fault::parse(f, env.graph())).transpose()?;
        fault_name = fault.map(|f| f.describe(env.graph()));
        let mut env = FaultyEnv::new(env, fault);
        let (mut obs, mut ret) = (env.reset(), 0.0);
        let mut obs32 = Vec::new();
        loop {
            let action: Vec<f64> = match &host {
                Some(h) => h.forward(&obs).action,
                None => {
                    obs32.clear();
                    obs32.extend(obs.iter().map(|&x| x as f32));
                    policy.act(&obs32, &mut ws).map_err(|e| anyhow::anyhow!("runtime refused the observation: {e}"))?.iter().map(|&x| f64::from(x)).collect()
                }
            };
            let (s, _) = env.step(&action)?;
            ret += s.reward;
            obs = s.obs;
            if s.terminated || s.truncated {
                break;
            }
        }
        returns.push(ret);
    }
    let n = returns.len().max(1) as f64;
    let mean = returns.iter().sum::<f64>() / n;
    let std = (returns.iter().map(|r| (r - mean).powi(2)).sum::<f64>() / n).sqrt();
    if args.json {
        let out = json!({
            "policy": args.policy.display().to_string(),
            "env": robot.id(),
            "engine": args.engine,
            "fault": fault_name,
            "seed": args.seed,
            "episodes": returns.len(),
            "returns": returns,
            "mean": mean,
            "std": std,
        });
        super::print_stdout(&(serde_json::to_string_pretty(&out)? + "\n"))?;
    } else {
        let mut text = format!("{} on {} ({} engine{}):\n", args.policy.display(), robot.id(), args.engine, fault_name.map(|f| format!(", fault {f}")).unwrap_or_default());
        for (k, r) in returns.iter().enumerate() {
            text += &format!("  episode {k} (seed {}): return {r:.2}\n", args.seed + k as u64);
        }
        text += &format!("mean {mean:.2} ± {std:.2} over {} episodes\n", returns.len());
        super::print_stdout(&text)?;
    }
    Ok(())
}
