//! The host's description of a gnrel graph-network policy, independent of MuJoCo:
//!
//! * [`Topology`]: the one description of a policy's graph, observation map, names and action
//!   table that the exporter, the trainer, the runtime's tests and the CLI share
//!   ([`topology`]).
//! * [`PolicyWeights`]: a topology with its eight layers in blob order, written as a `.gnrl`
//!   blob with [`PolicyWeights::to_blob`], read back from a parsed blob with
//!   [`PolicyWeights::from_policy`], or randomly initialised ([`weights`]).
//! * [`GnPolicy`]: the f64 reference model — forward pass and its own ε-rule LRP, written with
//!   plain `Vec`s and loops, independently of the no_std runtime's batched kernels, so that
//!   each checks the other ([`model`]).
//!
//! ```
//! use gnrel_reference::{GnPolicy, PolicyWeights, Topology};
//! use gnrel_runtime::Aggregation;
//! # let topology = Topology::example();
//! let weights = PolicyWeights::random(topology, 8, Aggregation::Sum, 0);
//! let model = GnPolicy::new(&weights);
//! let obs = vec![0.1; weights.topology.obs_slot.len()];
//! let f = model.forward(&obs);
//! let r = model.relevance(&obs, 1e-2);
//! // Conservation: input relevance plus what the biases and stabiliser absorbed is μ.
//! let total: f64 = r.matrix[0].iter().sum::<f64>() + r.absorbed[0];
//! assert!((total - f.mu[0]).abs() < 1e-9);
//! ```
#![deny(missing_docs)]

pub mod model;
pub mod topology;
pub mod weights;

pub use model::{Forward, GnPolicy, HostRelevance};
pub use topology::{ActionRow, Topology};
pub use weights::{ExportError, PolicyWeights};

/// Which engine computes a blob's actions (written in products by its [`Engine::name`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Engine {
    /// The no_std runtime (f32).
    Runtime,
    /// The f64 reference model built from the same blob.
    Host,
}

impl Engine {
    /// Both, by their names.
    pub const ALL: [Engine; 2] = [Engine::Runtime, Engine::Host];
    /// The engine named `name` (`runtime`, `host`).
    pub fn from_name(name: &str) -> Option<Self> {
        Engine::ALL.into_iter().find(|e| e.name() == name)
    }
    /// The CLI name (`--engine`).
    pub fn name(self) -> &'static str {
        match self {
            Engine::Runtime => "runtime",
            Engine::Host => "host",
        }
    }
}
