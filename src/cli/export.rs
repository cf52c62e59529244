//! `gnrel export CHECKPOINT --out FILE.gnrl [--json FILE.json] [--best] [--weights f32|f16|int8]`:
//! the trained GN actor of a checkpoint as a runtime blob, with `FILE.manifest.json` beside it
//! (format version, environment, graph, shapes, parameter count, bytes, CRC-32, SHA-256,
//! provenance) and, with `--json`, the open dump of topology and weights (schema:
//! docs/policy-json.md).
//!
//! `gnrel export BLOB.gnrl --weights f16|int8 --out NEW.gnrl` re-encodes a blob's weights in
//! another type (`gnrel_runtime::quant`: f16, or int8 with one scale per output column) and
//! keeps everything else — thresholds, fault table, detector, robot file digest — so a shipped,
//! calibrated policy has its small-part twin. The manifest carries the source's provenance, a
//! `quantised` record (source, its SHA-256 and evaluation) and the new blob's own evaluations.
//!
//! The manifest's evaluation returns are measured on the written blob itself: it is parsed by
//! the no_std runtime and run closed-loop for `--eval-episodes` deterministic episodes, on the
//! runtime and on the f64 reference model built from it (the same seeds as `gnrel eval`).
use super::shared::{MAX_EPISODES, PolicyFile, bad_input, check_file_outputs, print_stdout};
use anyhow::{Context, Result};
use gnrel_exporter::manifest::{Provenance, Quantised, sha256_hex};
use gnrel_exporter::{Manifest, PolicyWeights, manifest_path, write_product};
use gnrel_models::RobotGraph;
use gnrel_models::env::Env;
use gnrel_models::episodes::{Engine, blob_episodes};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_runtime::WeightType;
use gnrel_trainer::checkpoint::load_checkpoint;
use gnrel_trainer::evaluate::Evaluation;
use gnrel_trainer::summary::Summary;
use std::path::{Path, PathBuf};

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A training checkpoint (results/runs/NAME/checkpoint.bin) or its run directory, or a
    /// blob (.gnrl) to re-encode with --weights.
    checkpoint: PathBuf,
    /// What to store the weight matrices as: f32, f16 or int8 (symmetric, one scale per
    /// output column). f16 and int8 blobs are format 5.
    #[arg(long, default_value = "f32", value_parser = parse_weights)]
    weights: WeightType,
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

fn parse_weights(s: &str) -> Result<WeightType, String> {
    WeightType::from_name(s).ok_or_else(|| format!("'{s}' is not a weight type: f32, f16 or int8"))
}

/// Runtime and host evaluations of `policy` for the manifest.
fn evaluate(policy: &gnrel_runtime::host::HostPolicy<'_>, robot: &Robot, a: &Args) -> Result<[Evaluation; 2]> {
    let eval = |engine| -> Result<Evaluation> {
        let env = FaultyEnv::nominal(Env::new(robot, a.eval_seed)?);
        Ok(Evaluation::of_episodes(&blob_episodes(policy, env, engine, a.eval_episodes, a.eval_seed)?))
    };
    Ok([eval(Engine::Runtime)?, eval(Engine::Host)?])
}

/// `gnrel export BLOB.gnrl --weights T`: the blob's weights in type `T`, everything else kept.
fn re_encode(a: &Args, given: Option<&Robot>) -> Result<()> {
    let mp = manifest_path(&a.out);
    let mut outputs = vec![("--out", a.out.as_path()), ("the manifest", mp.as_path())];
    outputs.extend(a.json.as_deref().map(|j| ("--json", j)));
    // The input blob's manifest belongs to the input: never an output.
    let input_manifest = manifest_path(&a.checkpoint);
    let _locked = check_file_outputs(&[&a.checkpoint, &input_manifest], &outputs, a.force)?;
    if a.best {
        bad_input!("--best chooses an actor of a checkpoint; {} is a blob", a.checkpoint.display());
    }
    let source = PolicyFile::read(&a.checkpoint)?;
    let policy = source.parse()?;
    let name = a.checkpoint.display().to_string();
    let robot = super::shared::robot_of(&policy, &name, given)?;
    if policy.weight_type() == a.weights {
        bad_input!("{name} already stores its weights as {}; give --weights f16 or int8 (or another type)", a.weights.name());
    }
    let (weights, blob) = gnrel_exporter::re_encode(&policy, a.weights).context("the re-encoded blob")?;
    let file = PolicyFile::from_bytes(&a.out.display().to_string(), blob);
    let parsed = file.parse()?;
    let [runtime, host] = evaluate(&parsed, &robot, a)?;
    let old = Manifest::read(&manifest_path(&a.checkpoint)).map(|m| m.provenance).unwrap_or_default();
    let [ev_runtime, ev_host] = [(Engine::Runtime, &runtime), (Engine::Host, &host)].map(|(e, ev)| ev.for_manifest(e, a.eval_seed));
    let from_evaluation = old.evaluation.clone().filter(|e| e.seed == a.eval_seed && e.episodes == a.eval_episodes);
    let provenance = Provenance {
        evaluation: Some(ev_runtime),
        evaluation_host: Some(ev_host),
        quantised: Some(Quantised {
            from: name.clone(),
            from_sha256: sha256_hex(source.bytes()),
            from_weights: policy.weight_type(),
            weights: a.weights,
            method: a.weights.method().into(),
            from_evaluation: from_evaluation.clone(),
        }),
        ..old
    };
    let m = Manifest::new(&weights, file.bytes(), provenance);
    write_product(&weights, &a.out, file.bytes(), &m, a.json.as_deref())?;
    let was = from_evaluation.map_or(String::new(), |e| format!(" (the source: {:.1} ± {:.1})", e.return_mean, e.return_std));
    print_stdout(&format!(
        "{}: {} bytes ({} as {}; the source {} bytes), CRC-32 {}, from {name}\n{}",
        a.out.display(),
        file.bytes().len(),
        m.parameters,
        a.weights.name(),
        source.bytes().len(),
        m.crc32.as_deref().unwrap_or(""),
        outcome(&runtime, &host, &was, &mp, a.json.as_deref()),
    ))
}

/// The evaluation and the files written, as both forms of export print them.
fn outcome(runtime: &Evaluation, host: &Evaluation, was: &str, manifest: &Path, json: Option<&Path>) -> String {
    format!(
        "evaluation over {} episodes: runtime {:.1} ± {:.1}{}{was}, host model {:.1} ± {:.1}{}\nmanifest: {}\n{}",
        runtime.episodes,
        runtime.return_mean,
        runtime.return_std,
        runtime.success_text(),
        host.return_mean,
        host.return_std,
        host.success_text(),
        manifest.display(),
        json.map_or(String::new(), |j| format!("json: {}\n", j.display())),
    )
}

pub fn run(a: Args, given: Option<&Robot>) -> Result<()> {
    if !(1..=MAX_EPISODES).contains(&a.eval_episodes) {
        bad_input!("--eval-episodes must be in 1..={MAX_EPISODES}, got {}", a.eval_episodes);
    }
    if a.checkpoint.extension().is_some_and(|e| e == "gnrl") {
        return re_encode(&a, given);
    }
    let ckpt = if a.checkpoint.is_dir() { a.checkpoint.join("checkpoint.bin") } else { a.checkpoint.clone() };
    let mp = manifest_path(&a.out);
    let mut outputs = vec![("--out", a.out.as_path()), ("the manifest", mp.as_path())];
    outputs.extend(a.json.as_deref().map(|j| ("--json", j)));
    let _locked = check_file_outputs(&[&ckpt, &ckpt.with_file_name("summary.json")], &outputs, a.force)?;
    let (state, robot) = load_checkpoint(&ckpt, given)?;
    let graph = RobotGraph::for_robot(&robot)?;
    let (weights, which) = gnrel_trainer::export::actor(&state, &graph, a.best, &ckpt)?;
    let actor_step = which.step;
    let weights = PolicyWeights { weights: a.weights, ..weights };
    let blob = weights.to_blob()?;
    let file = PolicyFile::from_bytes(&a.out.display().to_string(), blob);
    let policy = file.parse().context("the exported blob does not parse")?;
    let [runtime, host] = evaluate(&policy, &robot, &a)?;
    let summary = Summary::read(&ckpt.with_file_name("summary.json"));
    let evaluations = [(Engine::Runtime, &runtime), (Engine::Host, &host)].map(|(engine, e)| e.for_manifest(engine, a.eval_seed));
    let provenance = gnrel_trainer::export::provenance(&state, &ckpt, which, evaluations, summary)?;
    let m = Manifest::new(&weights, file.bytes(), provenance);
    write_product(&weights, &a.out, file.bytes(), &m, a.json.as_deref())?;
    print_stdout(&format!(
        "{}: {} bytes ({} parameters), CRC-32 {}, from {}: the actor of step {}\n{}",
        a.out.display(),
        file.bytes().len(),
        m.parameters,
        m.crc32.as_deref().unwrap_or(""),
        ckpt.display(),
        actor_step,
        outcome(&runtime, &host, "", &mp, a.json.as_deref()),
    ))
}
