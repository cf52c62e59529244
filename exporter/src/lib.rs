//! Host side of the `.gnrl` blob's companions (format: `gnrel_runtime::blob`).
//!
//! * [`manifest`]: the blob's manifest (shapes, sizes, CRC, SHA-256, provenance) and the open
//!   JSON dump of its topology and weights (schema: `docs/policy-json.md`).
//! * [`PolicyWeights`], [`Topology`]: the policy and its graph tables (from
//!   `gnrel_reference`; a robot's topology is `gnrel_models::RobotGraph::topology`).
#![deny(missing_docs)]

pub mod manifest;

pub use gnrel_reference::{ActionRow, ExportError, PolicyWeights, Topology};
