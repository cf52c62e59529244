//! Host side of the `.gnrl` blob (format: `gnrel_runtime::blob`).
//!
//! * [`tables`]: a [`RobotGraph`](gnrel_models::RobotGraph) turned into the blob's topology,
//!   observation map, names and action table.
//! * [`PolicyWeights`]: the eight layers of a GN policy, written with [`PolicyWeights::to_blob`].
//! * [`PolicyWeights::random`]: a randomly initialised policy (PyTorch's default
//!   `Linear` initialisation), for demos and benchmarks.
//! * [`manifest`]: the blob's manifest (shapes, sizes, CRC, SHA-256, provenance) and the open
//!   JSON dump of its topology and weights.
#![deny(missing_docs)]

pub mod manifest;
pub mod tables;
mod weights;

pub use tables::GraphTables;
pub use weights::{ExportError, PolicyWeights};
