//! A GN learner's actor as blob weights (the runtime's eight layers, in blob order), and where
//! an exported blob came from, as its manifest records it.
use crate::sac::{Net, Sac};
use gnrel_models::RobotGraph;
use gnrel_reference::PolicyWeights;
use gnrel_runtime::Aggregation;

/// The actor of a GN learner with parameters `params` (the current actor's, or a saved best
/// one's) as blob weights, with `graph`'s topology and the blob's default ε; `None` for an MLP
/// actor, which has no blob format.
pub fn policy_weights(sac: &Sac, graph: &RobotGraph, width: usize, aggregation: Aggregation, params: &[f32]) -> Option<PolicyWeights> {
    let Net::Gn(gn) = &sac.actor else { return None };
    let layers = std::array::from_fn(|l| gn.layers[l].values(params).to_vec());
    Some(PolicyWeights { topology: graph.topology(), width, aggregation, layers, weights: gnrel_runtime::WeightType::F32 })
}

use crate::checkpoint::TrainState;
use crate::error::TrainError;
use crate::evaluate::Evaluation;
use crate::summary::Summary;
use gnrel_exporter::manifest::{Actor, BlobEvaluation, Exported, Provenance, Recorded};
use gnrel_reference::Engine;
use std::path::Path;

/// The actor `gnrel export` writes from a checkpoint (`ckpt`, named in refusals): the best
/// periodically evaluated one with `best`, else the latest, as blob weights of `graph`, and the
/// manifest's record of which. The blob records the model the run trained on: the physics
/// digest its `config.json` beside the checkpoint records, else `graph`'s model's. Refused:
/// `best` without a periodic evaluation, an MLP actor.
pub fn actor(state: &TrainState, graph: &RobotGraph, best: bool, ckpt: &Path) -> Result<(PolicyWeights, Exported), TrainError> {
    let (params, which) = match (&state.best, best) {
        (Some((step, mean, p)), true) => {
            (p.as_slice(), Exported { actor: Actor::BestPeriodic, step: *step, eval_return_mean: Some(*mean) })
        }
        (None, true) => {
            return Err(TrainError::Invalid(format!(
                "{}: the run has no periodic evaluation yet, so there is no best actor; export without --best",
                ckpt.display()
            )));
        }
        (_, false) => (state.sac.actor_p.as_slice(), Exported { actor: Actor::Latest, step: state.step, eval_return_mean: None }),
    };
    let cfg = &state.config;
    match policy_weights(&state.sac, graph, cfg.width, cfg.aggregation, params) {
        Some(mut w) => {
            // The model the run trained on, as it recorded it (else the one the graph is of).
            let run = ckpt.parent().filter(|d| d.join("config.json").is_file());
            if let Some(model) = run.map(crate::config::recorded_model).transpose()?.flatten() {
                w.topology.model = model.to_vec();
            }
            Ok((w, which))
        }
        None => {
            Err(TrainError::Invalid(format!("{}: the actor is an MLP ({:?}); only GN actors have a blob format", ckpt.display(), cfg.arch)))
        }
    }
}

impl Evaluation {
    /// This evaluation of a written blob as its manifest records it: on `engine`, episodes from
    /// `seed`.
    pub fn for_manifest(&self, engine: Engine, seed: u64) -> BlobEvaluation {
        BlobEvaluation {
            engine,
            episodes: self.episodes,
            seed,
            return_mean: self.return_mean,
            return_std: self.return_std,
            returns: self.returns.clone(),
            success_rate: self.success_rate,
        }
    }
}

/// Where the exported weights came from: the checkpoint, which actor, the run's records and the
/// written blob's evaluations (runtime, host).
pub fn provenance(
    state: &TrainState,
    ckpt: &Path,
    which: Exported,
    [runtime, host]: [BlobEvaluation; 2],
    summary: Option<Summary>,
) -> Result<Provenance, crate::TrainError> {
    let cfg = &state.config;
    let record = |v: Result<serde_json::Value, serde_json::Error>| v.map_err(|e| crate::TrainError::Record(e.to_string()));
    Ok(Provenance {
        checkpoint: Some(ckpt.display().to_string()),
        exported: Some(which),
        arch: Some(cfg.arch),
        critic: Some(cfg.critic),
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
        quantised: None,
    })
}
