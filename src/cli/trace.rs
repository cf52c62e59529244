//! `gnrel trace [--env NAME] --policy random|FILE.gnrl --steps N --seed S
//! [--fault sensor:NAME|actuator:NAME] [--epsilon E]`.
//!
//! Writes one JSON object per environment step (schema and version: docs/trace.md). With a
//! blob, the runtime drives the robot and each line adds the runtime's and the reference
//! model's actions, μ, and the runtime's ε-rule relevance matrix (the blob's ε unless
//! `--epsilon` is given).
use super::shared::{PolicyFile, bad_input, check_outputs, epsilon_rule, robot_of, write_stdout};
use anyhow::{Context, Result};
use gnrel_files::Staged;
use gnrel_models::controllers::{ExplainedRuntime, RandomController};
use gnrel_models::env::{Env, RewardTerms};
use gnrel_models::episodes::nominal_spread;
use gnrel_models::fault::{self, FaultyEnv};
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{Controller, Transition, run_episode};
use gnrel_reference::GnPolicy;
use serde::Serialize;
use std::io::{BufWriter, Write};
use std::path::PathBuf;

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
    /// Inject a fault: sensor:COMPONENT[:occluded|:stuck|:noisy=SIGMA|:bias=B] or
    /// actuator:ACTUATOR[:blocked|:weak=K|:stuck] (docs/faults.md).
    #[arg(long)]
    fault: Option<String>,
    /// ε of the ε-rule for the relevance matrix (default: the blob's).
    #[arg(long)]
    epsilon: Option<f32>,
    /// Write the lines to this file instead of stdout (whole or not at all: it appears when
    /// the trace is complete).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Replace an existing --out file.
    #[arg(long)]
    force: bool,
}

/// Where the lines go: stdout (a closed pipe ends the trace quietly) or a staged file.
enum Sink {
    Stdout(BufWriter<std::io::StdoutLock<'static>>),
    File(BufWriter<Staged>),
}

/// Where lines go, and the fields every line of this trace shares.
struct Lines<'a> {
    out: Sink,
    /// The reader of stdout went away (`gnrel trace | head`).
    closed: bool,
    env: &'static str,
    policy: &'a str,
    fault: Option<String>,
    episode: usize,
    step: usize,
}

/// One line of a trace (docs/trace.md).
#[derive(Serialize)]
struct TraceLine<'a> {
    schema: u32,
    env: &'a str,
    policy: &'a str,
    fault: Option<&'a str>,
    episode: usize,
    t: usize,
    step: usize,
    qpos: &'a [f64],
    qvel: &'a [f64],
    obs: &'a [f64],
    action: &'a [f64],
    applied_action: &'a [f64],
    reward: f64,
    reward_terms: &'a RewardTerms,
    terminated: bool,
    truncated: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    success: Option<bool>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    engines: Option<Engines>,
}

/// With a blob: the runtime's and the reference model's view of the step the runtime acted on.
#[derive(Serialize)]
struct Engines {
    runtime_action: Vec<f64>,
    host_action: Vec<f64>,
    mu: Vec<f64>,
    host_mu: Vec<f64>,
    relevance: Vec<Vec<f64>>,
    relevance_absorbed: Vec<f64>,
    epsilon: Option<f64>,
}

impl Lines<'_> {
    /// Writes one step's line, with a blob's engines and relevance when given.
    fn write(&mut self, tr: &Transition<'_>, engines: Option<Engines>) -> Result<()> {
        let s = tr.step;
        let line = TraceLine {
            schema: TRACE_SCHEMA,
            env: self.env,
            policy: self.policy,
            fault: self.fault.as_deref(),
            episode: self.episode,
            t: tr.t,
            step: self.step,
            qpos: tr.qpos,
            qvel: tr.qvel,
            obs: tr.obs,
            action: tr.action,
            applied_action: tr.applied,
            reward: s.reward,
            reward_terms: &s.terms,
            terminated: s.terminated,
            truncated: s.truncated,
            success: s.success,
            engines,
        };
        let mut text = serde_json::to_vec(&line)?;
        text.push(b'\n');
        match &mut self.out {
            Sink::Stdout(w) => {
                if write_stdout(w, &text)? {
                    self.closed = true;
                    anyhow::bail!("stdout closed");
                }
            }
            Sink::File(w) => w.write_all(&text).with_context(|| format!("writing {}", w.get_ref().dest().display()))?,
        }
        self.step += 1;
        Ok(())
    }

    /// Flushes stdout, or commits the file (renames it into place).
    fn finish(self) -> Result<()> {
        match self.out {
            Sink::Stdout(mut w) => {
                write_stdout(&mut w, b"")?;
                if let Err(e) = w.flush()
                    && e.kind() != std::io::ErrorKind::BrokenPipe
                {
                    return Err(e.into());
                }
                Ok(())
            }
            Sink::File(w) => {
                let dest = w.get_ref().dest().to_owned();
                let staged = w.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {}", dest.display(), e.error()))?;
                Ok(staged.commit()?)
            }
        }
    }
}

/// Runs episodes of `ctl` until `lines` holds `steps` lines; `extra` adds fields per step.
fn record<C: Controller>(
    env: &mut FaultyEnv,
    ctl: &mut C,
    steps: usize,
    lines: &mut Lines<'_>,
    mut extra: impl FnMut(&C) -> Result<Option<Engines>>,
) -> Result<()>
where
    anyhow::Error: From<C::Error>,
{
    while lines.step < steps {
        let ep = match run_episode(env, ctl, steps - lines.step, |ctl, tr| -> Result<()> { lines.write(tr, extra(ctl)?) }) {
            Err(_) if lines.closed => return Ok(()),
            other => other?,
        };
        ep.into_return()?;
        lines.episode += 1;
    }
    Ok(())
}

/// The runtime's and the reference model's view of the step the runtime just acted on (its
/// relevance computed by the controller as it acted).
fn engines(ctl: &ExplainedRuntime<'_>, host: &GnPolicy, rule: gnrel_runtime::Rule) -> Engines {
    let (rt, rel) = (ctl.runtime(), ctl.relevance());
    let (p, ws) = (rt.policy(), rt.workspace());
    let na = p.dims().actions;
    // The reference model sees exactly the f32 values the runtime saw.
    let hf = host.forward(&rt.obs_f32().iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
    let widen = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
    Engines {
        runtime_action: widen(&ws.action()[..na]),
        host_action: hf.action,
        mu: widen(&ws.mu()[..na]),
        host_mu: hf.mu,
        relevance: (0..na).map(|i| widen(rel.row(i))).collect(),
        relevance_absorbed: (0..na).map(|i| f64::from(rel.absorbed_bias(i) + rel.absorbed_stabilizer(i))).collect(),
        epsilon: rule.epsilon_in_force(p.epsilon()).map(f64::from),
    }
}

pub fn run(args: Args) -> Result<()> {
    let rule = epsilon_rule(args.epsilon)?;
    let file = if args.policy == "random" {
        None
    } else {
        let path = PathBuf::from(&args.policy);
        if !path.exists() {
            bad_input!("unknown policy '{}'; accepted: random, or the path of a .gnrl blob", args.policy);
        }
        Some(PolicyFile::read(&path)?)
    };
    let policy = file.as_ref().map(PolicyFile::parse).transpose()?;
    let robot = match (&args.env, &policy) {
        (Some(e), _) => Robot::from_name(e)?.require_env()?,
        (None, Some(p)) => robot_of(p, &args.policy)?,
        (None, None) => bad_input!("--env is required with --policy random"),
    };
    if let Some(p) = &policy
        && Robot::from_name(p.robot()).ok() != Some(robot)
    {
        bad_input!("{} is a {} policy, not {}", args.policy, p.robot(), robot.id());
    }
    let env = Env::new(robot, args.seed)?;
    let graph = env.graph().clone();
    let fault = args.fault.as_deref().map(|f| fault::parse(f, &graph)).transpose()?;
    let spread = match (fault, &policy) {
        (Some(f), Some(p)) if f.needs_spread() => Some(nominal_spread(p, robot, 1, args.seed)?),
        (Some(f), None) if f.needs_spread() => bad_input!("noisy and biased sensors need a policy blob (their unit is its nominal spread)"),
        _ => None,
    };
    let mut env = FaultyEnv::new(env, fault, spread)?;
    let out = match &args.out {
        Some(p) => {
            let inputs: Vec<&std::path::Path> = file.iter().map(|f| f.path.as_path()).collect();
            check_outputs(&inputs, &[("--out", p)], args.force)?;
            Sink::File(BufWriter::new(Staged::new(p)?))
        }
        None => Sink::Stdout(BufWriter::new(std::io::stdout().lock())),
    };
    let policy_name = if policy.is_some() { args.policy.as_str() } else { "random" };
    let fault_name = fault.map(|f| fault::describe(f, &graph));
    let mut lines = Lines { out, closed: false, env: robot.id(), policy: policy_name, fault: fault_name, episode: 0, step: 0 };
    match &policy {
        Some(p) => {
            let host = GnPolicy::from_runtime(p);
            let mut ctl = ExplainedRuntime::new(p.clone(), rule);
            record(&mut env, &mut ctl, args.steps, &mut lines, |c| Ok(Some(engines(c, &host, rule))))?;
        }
        None => {
            let mut ctl = RandomController::new(&graph, args.seed ^ 0x9e37_79b9_7f4a_7c15);
            record(&mut env, &mut ctl, args.steps, &mut lines, |_| Ok(None))?;
        }
    }
    if lines.closed {
        return Ok(());
    }
    lines.finish()
}
