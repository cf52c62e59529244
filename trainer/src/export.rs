//! A GN learner's actor as blob weights (the runtime's eight layers, in blob order).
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
