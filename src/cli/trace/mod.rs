//! `gnrel trace [--env NAME] --policy random|FILE.gnrl --steps N --seed S
//! [--fault sensor:NAME|actuator:NAME] [--epsilon E]`.
//!
//! Writes one JSON object per environment step (schema and version: docs/trace.md). With a
//! blob, the runtime drives the robot and each line adds the runtime's and the reference
//! model's actions, μ, and the runtime's ε-rule relevance matrix (the blob's ε unless
//! `--epsilon` is given).
use super::shared::{PolicyFile, bad_input, check_file_outputs, epsilon_rule, robot_arg};
use anyhow::Result;
use gnrel_analysis::trace::{DetectorState, Engines, engines};
use gnrel_files::Staged;
use gnrel_models::controllers::{DetectedRuntime, ExplainedRuntime, RandomController};
use gnrel_models::env::Env;
use gnrel_models::episodes::nominal_spread;
use gnrel_models::fault::{self, FaultyEnv};
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{Controller, run_episode};
use gnrel_reference::GnPolicy;
use lines::{Lines, Sink};
use std::io::BufWriter;
use std::path::PathBuf;

mod lines;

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
    /// actuator:ACTUATOR[:blocked|:weak=K|:stuck], with @STEP to start it at that step of each
    /// episode (docs/faults.md).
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

/// Runs episodes of `ctl` until `lines` holds `steps` lines; `extra` adds fields per step.
fn record<C: Controller>(
    env: &mut FaultyEnv,
    ctl: &mut C,
    steps: usize,
    lines: &mut Lines<'_>,
    mut extra: impl FnMut(&C) -> Result<Option<Engines>>,
    mut new_episode: impl FnMut(&mut C),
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
        new_episode(ctl);
    }
    Ok(())
}

pub fn run(args: Args, given: Option<&Robot>) -> Result<()> {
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
    let named = robot_arg(args.env.as_deref(), given)?;
    let robot = match (named.clone(), &policy) {
        (Some(r), None) => r,
        (_, Some(p)) => crate::cli::shared::robot_of(p, &args.policy, given)?,
        (None, None) => bad_input!("--env (or --robot FILE) is required with --policy random"),
    };
    if let (Some(p), Some(named)) = (&policy, named)
        && named != robot
    {
        bad_input!("{} is a {} policy, not {}", args.policy, p.robot(), named.id());
    }
    let env = Env::new(&robot, args.seed)?;
    let graph = env.graph().clone();
    let fault = args.fault.as_deref().map(|f| fault::parse(f, &graph)).transpose()?;
    let spread = match (fault, &policy) {
        (Some(f), Some(p)) if f.needs_spread() => Some(nominal_spread(p, &robot, 1, args.seed)?),
        (Some(f), None) if f.needs_spread() => bad_input!("noisy and biased sensors need a policy blob (their unit is its nominal spread)"),
        _ => None,
    };
    let mut env = FaultyEnv::new(env, fault, spread)?;
    let mut _locked = Vec::new();
    let out = match &args.out {
        Some(p) => {
            let inputs: Vec<&std::path::Path> = file.iter().map(|f| f.path.as_path()).collect();
            _locked = check_file_outputs(&inputs, &[("--out", p)], args.force)?;
            Sink::File(BufWriter::new(Staged::new(p)?))
        }
        None => Sink::Stdout(BufWriter::new(std::io::stdout().lock())),
    };
    let policy_name = if policy.is_some() { args.policy.as_str() } else { "random" };
    let fault_name = fault.map(|f| gnrel_models::written::FaultName::of(f, &graph));
    let mut lines = Lines { out, closed: false, env: robot.id(), policy: policy_name, fault: fault_name, episode: 0, step: 0 };
    match &policy {
        Some(p) => {
            let host = GnPolicy::from_runtime(p);
            if p.detector().is_some() {
                // The runtime's detector runs too; each line adds its state.
                let mut ctl = DetectedRuntime::new(p.clone(), p.clone(), rule)?;
                let extra = |c: &DetectedRuntime<'_>| {
                    let mut e = engines(c.explained(), &host, rule);
                    e.detector = c.status().map(|s| DetectorState::of(s, &graph));
                    Ok(Some(e))
                };
                record(&mut env, &mut ctl, args.steps, &mut lines, extra, DetectedRuntime::reset)?;
            } else {
                let mut ctl = ExplainedRuntime::new(p.clone(), rule);
                record(&mut env, &mut ctl, args.steps, &mut lines, |c| Ok(Some(engines(c, &host, rule))), |_| ())?;
            }
        }
        None => {
            let mut ctl = RandomController::new(&graph, args.seed ^ 0x9e37_79b9_7f4a_7c15);
            record(&mut env, &mut ctl, args.steps, &mut lines, |_| Ok(None), |_| ())?;
        }
    }
    if lines.closed {
        return Ok(());
    }
    lines.finish()
}
