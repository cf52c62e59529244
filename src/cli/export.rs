//! `gnrel export CHECKPOINT --out FILE.gnrl [--json FILE.json] [--best]`: the trained GN actor
//! of a checkpoint as a runtime blob, with `FILE.manifest.json` beside it (format version,
//! environment, graph, shapes, parameter count, bytes, CRC-32, SHA-256, provenance) and, with
//! `--json`, the open dump of topology and weights (schema: docs/policy-json.md).
//!
//! The manifest's evaluation returns are measured on the written blob itself: it is parsed by
//! the no_std runtime and run closed-loop for `--eval-episodes` deterministic episodes, on the
//! runtime and on the f64 reference model built from it (the same seeds as `gnrel eval`).
use super::shared::{MAX_EPISODES, PolicyFile, bad_input, check_file_outputs, print_stdout};
use anyhow::{Context, Result};
use gnrel_exporter::manifest::{BlobEvaluation, Exported, Provenance, Recorded};
use gnrel_exporter::{Manifest, manifest_path, write_product};
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_models::episodes::{Engine, blob_episodes};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_trainer::checkpoint::{TrainState, load_checkpoint};
use gnrel_trainer::evaluate::Evaluation;
use gnrel_trainer::export::policy_weights;
use gnrel_trainer::summary::Summary;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A training checkpoint (results/runs/NAME/checkpoint.bin) or its run directory.
    checkpoint: PathBuf,
    /// The blob to write (.gnrl); the manifest goes to the same name with .manifest.json.
    #[arg(long)]
    out: PathBuf,
    /// Also write the open JSON dump of topology and weights here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Export the best periodically evaluated actor instead of the latest.
    #[arg(long)]
    best: bool,
    /// Deterministic episodes run on the written blob for the manifest's evaluation return.
    #[arg(long, default_value_t = 10)]
    eval_episodes: usize,
    /// Seed of the first evaluation episode (episode k uses seed + k, as `gnrel eval`).
    #[arg(long, default_value_t = 0)]
    eval_seed: u64,
    /// Replace existing output files.
    #[arg(long)]
    force: bool,
}

/// A deterministic evaluation of the written blob as the manifest records it.
fn blob_evaluation(engine: Engine, e: &Evaluation, seed: u64) -> BlobEvaluation {
    BlobEvaluation {
        engine: engine.name().into(),
        episodes: e.episodes,
        seed,
        return_mean: e.return_mean,
        return_std: e.return_std,
        returns: e.returns.clone(),
        success_rate: e.success_rate,
    }
}

/// Where the exported weights came from: the checkpoint, which actor, the run's records and the
/// written blob's evaluations (runtime, host).
fn provenance(
    state: &TrainState,
    ckpt: &Path,
    which: Exported,
    [runtime, host]: [BlobEvaluation; 2],
    summary: Option<Summary>,
) -> Result<Provenance> {
    let cfg = &state.config;
    let record = |v: Result<serde_json::Value, serde_json::Error>| v.context("recording the run's configuration");
    Ok(Provenance {
        checkpoint: Some(ckpt.display().to_string()),
        exported: Some(which),
        arch: Some(serde_name(cfg.arch)?),
        critic: Some(serde_name(cfg.critic)?),
        steps: Some(state.step),
        updates: Some(state.sac.updates),
        seed: Some(cfg.seed),
        fault: Recorded::Present(cfg.fault.clone()),
        init_from: Recorded::Present(record(serde_json::to_value(&cfg.init_from))?),
        config: Some(cfg.to_json()),
        evaluation: Some(runtime),
        evaluation_host: Some(host),
        training_final_eval: Recorded::Present(record(serde_json::to_value(summary.map(|s| s.final_eval)))?),
        calibration: None,
        fault_table: None,
        detector: None,
    })
}

/// The name a value serialises to (an architecture: `Gn`, `Mlp`, as the run's config writes it).
fn serde_name(v: impl serde::Serialize) -> Result<String> {
    match serde_json::to_value(v)? {
        serde_json::Value::String(s) => Ok(s),
        other => anyhow::bail!("not a name: {other}"),
    }
}

pub fn run(a: Args) -> Result<()> {
    if !(1..=MAX_EPISODES).contains(&a.eval_episodes) {
        bad_input!("--eval-episodes must be in 1..={MAX_EPISODES}, got {}", a.eval_episodes);
    }
    let ckpt = if a.checkpoint.is_dir() { a.checkpoint.join("checkpoint.bin") } else { a.checkpoint.clone() };
    let mp = manifest_path(&a.out);
    let mut outputs = vec![("--out", a.out.as_path()), ("the manifest", mp.as_path())];
    outputs.extend(a.json.as_deref().map(|j| ("--json", j)));
    check_file_outputs(&[&ckpt, &ckpt.with_file_name("summary.json")], &outputs, a.force)?;
    let state = load_checkpoint(&ckpt)?;
    let cfg = &state.config;
    let robot = Robot::resolve(&cfg.env)?;
    let graph = RobotGraph::for_robot(robot)?;
    let (params, which) = match (&state.best, a.best) {
        (Some((step, mean, p)), true) => {
            (p.as_slice(), Exported { actor: "best periodic evaluation".into(), step: *step, eval_return_mean: Some(*mean) })
        }
        (None, true) => {
            bad_input!("{}: the run has no periodic evaluation yet, so there is no best actor; export without --best", ckpt.display())
        }
        (_, false) => (state.sac.actor_p.as_slice(), Exported { actor: "latest".into(), step: state.step, eval_return_mean: None }),
    };
    let actor_step = which.step;
    let Some(weights) = policy_weights(&state.sac, &graph, cfg.width, cfg.aggregation, params) else {
        bad_input!("{}: the actor is an MLP ({:?}); only GN actors have a blob format", ckpt.display(), cfg.arch);
    };
    let blob = weights.to_blob()?;
    let file = PolicyFile::from_bytes(&a.out.display().to_string(), blob);
    let policy = file.parse().context("the exported blob does not parse")?;
    let eval = |engine| -> Result<Evaluation> {
        let env = FaultyEnv::nominal(Env::new(robot, a.eval_seed)?);
        Ok(Evaluation::of_episodes(&blob_episodes(&policy, env, engine, a.eval_episodes, a.eval_seed)?))
    };
    let (runtime, host) = (eval(Engine::Runtime)?, eval(Engine::Host)?);
    let summary = Summary::read(&ckpt.with_file_name("summary.json"));
    let evaluations = [(Engine::Runtime, &runtime), (Engine::Host, &host)].map(|(engine, e)| blob_evaluation(engine, e, a.eval_seed));
    let provenance = provenance(&state, &ckpt, which, evaluations, summary)?;
    let m = Manifest::new(&weights, file.bytes(), provenance);
    write_product(&weights, &a.out, file.bytes(), &m, a.json.as_deref())?;
    print_stdout(&format!(
        "{}: {} bytes ({} parameters), CRC-32 {}, from {}: the actor of step {}\nevaluation over {} episodes: runtime {:.1} ± {:.1}{}, host model {:.1} ± {:.1}{}\nmanifest: {}\n{}",
        a.out.display(),
        file.bytes().len(),
        m.parameters,
        m.crc32.as_deref().unwrap_or(""),
        ckpt.display(),
        actor_step,
        runtime.episodes,
        runtime.return_mean,
        runtime.return_std,
        runtime.success_text(),
        host.return_mean,
        host.return_std,
        host.success_text(),
        mp.display(),
        a.json.as_ref().map_or(String::new(), |j| format!("json: {}\n", j.display())),
    ))
}
