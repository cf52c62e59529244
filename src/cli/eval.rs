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
    gnrel_trainer::GnPolicy::from_runtime(p)
}

/// Reads and parses a blob file with the host CLI's capacities.
pub fn load(path: &PathBuf) -> Result<HostPolicy<'static>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading policy {}", path.display()))?;
    let blob: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    HostPolicy::parse(blob).map_err(|error| BadBlob { path: path.display().to_string(), error }.into())
}

/// Deterministic returns of `episodes` episodes (episode k: reset seed `seed + k`) of `policy`
/// on the runtime, or on its f64 host model when `host` is given; with an optional fault.
/// Returns the returns and the fault's description.
pub fn returns(
    policy: &HostPolicy<'_>,
    name: &str,
    host: Option<&gnrel_trainer::GnPolicy>,
    episodes: usize,
    seed: u64,
    fault: Option<&str>,
) -> Result<(Vec<f64>, Option<String>)> {
    let robot = Robot::from_name(policy.robot())?.require_env()?;
    let mut ws = Box::new(Workspace::new());
    let mut returns = Vec::with_capacity(episodes);
    let mut fault_name = None;
    for ep in 0..episodes {
        let env = Env::new(robot, seed + ep as u64)?;
        if env.obs_dim() != policy.dims().obs || env.action_dim() != policy.dims().actions {
            bail!(
                "{name} was exported for {} with {} observations and {} actions; the environment has {} and {}",
                policy.robot(),
                policy.dims().obs,
                policy.dims().actions,
                env.obs_dim(),
                env.action_dim()
            );
        }
        let fault = fault.map(|f| Fault::parse(f, env.graph())).transpose()?;
        fault_name = fault.map(|f| f.describe(env.graph()));
        let mut env = FaultyEnv::new(env, fault);
        let (mut obs, mut ret) = (env.reset(), 0.0);
        let mut obs32 = Vec::new();
        loop {
            let action: Vec<f64> = match host {
                Some(h) => h.forward(&obs).action,
                None => {
                    obs32.clear();
                    obs32.extend(obs.iter().map(|&x| x as f32));
                    policy
                        .act(&obs32, &mut ws)
                        .map_err(|e| anyhow::anyhow!("runtime refused the observation: {e}"))?
                        .iter()
                        .map(|&x| f64::from(x))
                        .collect()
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
    Ok((returns, fault_name))
}

pub fn run(args: Args) -> Result<()> {
    let policy = load(&args.policy)?;
    let robot = Robot::from_name(policy.robot())?.require_env()?;
    let host = (args.engine == "host").then(|| host_model(&policy));
    let name = args.policy.display().to_string();
    let (returns, fault_name) = returns(&policy, &name, host.as_ref(), args.episodes, args.seed, args.fault.as_deref())?;
    let (mean, std) = gnrel_trainer::run::mean_std(&returns);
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
        let mut text = format!(
            "{} on {} ({} engine{}):\n",
            args.policy.display(),
            robot.id(),
            args.engine,
            fault_name.map(|f| format!(", fault {f}")).unwrap_or_default()
        );
        for (k, r) in returns.iter().enumerate() {
            text += &format!("  episode {k} (seed {}): return {r:.2}\n", args.seed + k as u64);
        }
        text += &format!("mean {mean:.2} ± {std:.2} over {} episodes\n", returns.len());
        super::print_stdout(&text)?;
    }
    Ok(())
}
