//! `gnrel export CHECKPOINT --out FILE.gnrl [--json FILE.json] [--best]`: the trained GN actor
//! of a checkpoint as a runtime blob, with `FILE.manifest.json` beside it (format version,
//! environment, graph, shapes, parameter count, bytes, CRC-32, SHA-256, provenance) and, with
//! `--json`, the open dump of topology and weights (schema: docs/policy-json.md).
//!
//! The manifest's evaluation returns are measured on the written blob itself: it is parsed by
//! the no_std runtime and run closed-loop for `--eval-episodes` deterministic episodes, on the
//! runtime and on the f64 host model built from it (the same seeds as `gnrel eval`).
use anyhow::{Context, Result};
use gnrel_exporter::manifest::{json_dump, manifest};
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use gnrel_trainer::run::{load_checkpoint, policy_weights};
use serde_json::json;
use std::path::{Path, PathBuf};

use super::demo::HostPolicy;

#[derive(clap::Args, Debug)]
pub struct Args {
    /// A training checkpoint (runs/NAME/checkpoint.bin) or its run directory.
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
}

/// The manifest path of a blob: `FILE.gnrl` → `FILE.manifest.json`.
pub fn manifest_path(blob: &Path) -> PathBuf {
    blob.with_extension("manifest.json")
}

pub fn run(a: Args) -> Result<()> {
    let ckpt = if a.checkpoint.is_dir() { a.checkpoint.join("checkpoint.bin") } else { a.checkpoint.clone() };
    let state = load_checkpoint(&ckpt)?;
    let cfg = &state.config;
    let robot = Robot::from_name(&cfg.env)?.require_env()?;
    let env = Env::new(robot, 0)?;
    let (params, which) = match (&state.best, a.best) {
        (Some((step, mean, p)), true) => {
            (p.as_slice(), json!({"actor": "best periodic evaluation", "step": step, "eval_return_mean": mean}))
        }
        (None, true) => super::bad_input!(
            "{}: the run has no periodic evaluation yet, so there is no best actor; export without --best",
            ckpt.display()
        ),
        (_, false) => (state.sac.actor_p.as_slice(), json!({"actor": "latest", "step": state.step})),
    };
    let Some(weights) = policy_weights(cfg, &state.sac, env.graph(), params) else {
        super::bad_input!("{}: the actor is an MLP ({:?}); only GN actors have a blob format", ckpt.display(), cfg.arch);
    };
    let blob = weights.to_blob()?;
    std::fs::write(&a.out, &blob).with_context(|| format!("writing {}", a.out.display()))?;

    let policy = HostPolicy::parse(&blob).map_err(|e| anyhow::anyhow!("the exported blob does not parse: {e}"))?;
    let (returns, _) = super::eval::returns(&policy, &a.out.display().to_string(), None, a.eval_episodes, a.eval_seed, None)?;
    let (mean, std) = gnrel_trainer::run::mean_std(&returns);
    let host = gnrel_trainer::GnPolicy::from_runtime(&policy);
    let (host_returns, _) = super::eval::returns(&policy, &a.out.display().to_string(), Some(&host), a.eval_episodes, a.eval_seed, None)?;
    let (host_mean, host_std) = gnrel_trainer::run::mean_std(&host_returns);
    let summary =
        std::fs::read_to_string(ckpt.with_file_name("summary.json")).ok().and_then(|s| serde_json::from_str::<serde_json::Value>(&s).ok());
    let provenance = json!({
        "checkpoint": ckpt.display().to_string(),
        "exported": which,
        "arch": cfg.arch,
        "critic": cfg.critic,
        "steps": state.step,
        "updates": state.sac.updates,
        "seed": cfg.seed,
        "config": gnrel_trainer::run::config_value(cfg),
        "evaluation": {"engine": "runtime", "episodes": returns.len(), "seed": a.eval_seed, "return_mean": mean, "return_std": std, "returns": returns},
        "evaluation_host": {"engine": "host", "episodes": host_returns.len(), "seed": a.eval_seed, "return_mean": host_mean, "return_std": host_std, "returns": host_returns},
        "training_final_eval": summary.as_ref().map(|s| s["final_eval"].clone()),
    });
    let m = manifest(&weights, &blob, provenance);
    let mp = manifest_path(&a.out);
    std::fs::write(&mp, serde_json::to_string_pretty(&m)? + "\n").with_context(|| format!("writing {}", mp.display()))?;
    if let Some(j) = &a.json {
        std::fs::write(j, serde_json::to_string(&json_dump(&weights))? + "\n").with_context(|| format!("writing {}", j.display()))?;
    }
    super::print_stdout(&format!(
        "{}: {} bytes ({} parameters), CRC-32 {}, from {} at step {}\nevaluation over {} episodes: runtime {mean:.1} ± {std:.1}, host model {host_mean:.1} ± {host_std:.1}\nmanifest: {}\n{}",
        a.out.display(),
        blob.len(),
        m["parameters"],
        m["crc32"].as_str().unwrap_or(""),
        ckpt.display(),
        state.step,
        returns.len(),
        mp.display(),
        a.json.as_ref().map_or(String::new(), |j| format!("json: {}\n", j.display())),
    ))
}
