//! `gnrel trace [--env NAME] --policy random|FILE.gnrl --steps N --seed S
//! [--fault sensor:NAME|actuator:NAME]`.
//!
//! Writes one JSON object per environment step (schema and version: docs/trace.md). With a
//! blob, the runtime drives the robot and each line adds the runtime's and the host model's
//! actions, μ, and the runtime's ε-rule relevance matrix (the blob's default ε).
use anyhow::{Context, Result};
use gnrel_models::env::Env;
use gnrel_models::fault::{Fault, FaultyEnv};
use gnrel_models::robot::Robot;
use gnrel_runtime::{Rule, Workspace};
use rand::{Rng, SeedableRng};
use serde_json::json;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

use super::demo::HostRelevance;

/// Version of the trace line schema (docs/trace.md).
pub const TRACE_SCHEMA: u32 = 2;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Environment, e.g. half-cheetah or HalfCheetah-v5 (default with a blob: the blob's).
    #[arg(long)]
    env: Option<String>,
    /// Policy: `random` (uniform actions in the control range) or a .gnrl blob.
    #[arg(long, default_value = "random")]
    policy: String,
    /// Number of environment steps to record (episodes are reset as they end).
    #[arg(long, default_value_t = 1000)]
    steps: usize,
    /// Seed of the reset noise and of the random policy.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Inject a fault: sensor:COMPONENT or actuator:ACTUATOR.
    #[arg(long)]
    fault: Option<String>,
    /// Write the lines to this file instead of stdout.
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn run(args: Args) -> Result<()> {
    let blob = if args.policy == "random" {
        None
    } else {
        let path = PathBuf::from(&args.policy);
        if !path.exists() {
            super::bad_input!("unknown policy '{}'; accepted: random, or the path of a .gnrl blob", args.policy);
        }
        Some(super::eval::load(&path)?)
    };
    let robot = match (&args.env, &blob) {
        (Some(e), _) => Robot::from_name(e)?.require_env()?,
        (None, Some(b)) => Robot::from_name(b.robot())?.require_env()?,
        (None, None) => super::bad_input!("--env is required with --policy random"),
    };
    if let Some(b) = &blob
        && Robot::from_name(b.robot()).ok() != Some(robot)
    {
        super::bad_input!("{} is a {} policy, not {}", args.policy, b.robot(), robot.id());
    }
    let host = blob.as_ref().map(super::eval::host_model);
    let mut ws = Box::new(Workspace::new());
    let mut rel = Box::new(HostRelevance::new());
    let env = Env::new(robot, args.seed)?;
    let fault = args.fault.as_deref().map(|f| Fault::parse(f, env.graph())).transpose()?;
    let graph = env.graph().clone();
    let mut env = FaultyEnv::new(env, fault);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(args.seed ^ 0x9e37_79b9_7f4a_7c15);
    let mut out: Box<dyn Write> = match &args.out {
        Some(p) => Box::new(BufWriter::new(std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?)),
        None => Box::new(BufWriter::new(std::io::stdout().lock())),
    };
    let fault_name = fault.map(|f| f.describe(&graph));
    let (mut obs, mut episode, mut t) = (env.reset(), 0usize, 0usize);
    for step in 0..args.steps {
        let mut extra = None;
        let action: Vec<f64> = match (&blob, &host) {
            (Some(p), Some(h)) => {
                // The runtime acts on the f32 observation; the host model sees the same values.
                let o32: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
                let a: Vec<f64> = p
                    .act(&o32, &mut ws)
                    .map_err(|e| anyhow::anyhow!("runtime refused the observation: {e}"))?
                    .iter()
                    .map(|&x| f64::from(x))
                    .collect();
                let na = p.dims().actions;
                let mu: Vec<f32> = ws.mu()[..na].to_vec();
                let hf = h.forward(&o32.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
                p.relevance(&mut ws, Rule::Epsilon(p.epsilon()), &mut rel).map_err(|e| anyhow::anyhow!("relevance: {e}"))?;
                let matrix: Vec<Vec<f32>> = (0..na).map(|i| rel.row(i)[..p.dims().components].to_vec()).collect();
                let absorbed: Vec<f32> = (0..na).map(|i| rel.absorbed_bias(i) + rel.absorbed_stabilizer(i)).collect();
                extra = Some(json!({
                    "runtime_action": a,
                    "host_action": hf.action,
                    "mu": mu,
                    "host_mu": hf.mu,
                    "relevance": matrix,
                    "relevance_absorbed": absorbed,
                    "epsilon": p.epsilon(),
                }));
                a
            }
            _ => graph.actions.iter().map(|a| rng.random_range(a.ctrl_range[0]..=a.ctrl_range[1])).collect(),
        };
        let (qpos, qvel) = (env.inner().qpos().to_vec(), env.inner().qvel().to_vec());
        let (s, applied) = env.step(&action)?;
        let mut line = json!({
            "schema": TRACE_SCHEMA,
            "env": robot.id(),
            "policy": if blob.is_some() { args.policy.as_str() } else { "random" },
            "fault": fault_name,
            "episode": episode,
            "t": t,
            "step": step,
            "qpos": qpos,
            "qvel": qvel,
            "obs": obs,
            "action": action,
            "applied_action": applied,
            "reward": s.reward,
            "reward_terms": s.terms,
            "terminated": s.terminated,
            "truncated": s.truncated,
        });
        if let Some(serde_json::Value::Object(e)) = extra
            && let Some(m) = line.as_object_mut()
        {
            m.extend(e);
        }
        serde_json::to_writer(&mut out, &line)?;
        out.write_all(b"\n")?;
        t += 1;
        obs = s.obs;
        if s.terminated || s.truncated {
            obs = env.reset();
            episode += 1;
            t = 0;
        }
    }
    out.flush()?;
    Ok(())
}
