//! `gnrel trace --env NAME --policy random --steps N --seed S [--fault sensor:NAME|actuator:NAME]`.
//!
//! Writes one JSON object per environment step (schema and version: docs/trace.md).
use anyhow::{Context, Result};
use gnrel_models::env::Env;
use gnrel_models::fault::{Fault, FaultyEnv};
use gnrel_models::robot::Robot;
use rand::{Rng, SeedableRng};
use serde_json::json;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

/// Version of the trace line schema (docs/trace.md).
pub const TRACE_SCHEMA: u32 = 1;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// Environment, e.g. half-cheetah or HalfCheetah-v5.
    #[arg(long)]
    env: String,
    /// Policy: `random` (uniform actions in the control range).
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
    let robot = Robot::from_name(&args.env)?.require_env()?;
    if args.policy != "random" {
        anyhow::bail!("unknown policy '{}'; accepted: random", args.policy);
    }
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
        let action: Vec<f64> = graph.actions.iter().map(|a| rng.random_range(a.ctrl_range[0]..=a.ctrl_range[1])).collect();
        let (qpos, qvel) = (env.inner().qpos().to_vec(), env.inner().qvel().to_vec());
        let (s, applied) = env.step(&action)?;
        let line = json!({
            "schema": TRACE_SCHEMA,
            "env": robot.id(),
            "policy": "random",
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
