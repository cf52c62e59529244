//! The policy artifact, host side (format: `gnrel_runtime::blob`): weights → blob, manifest,
//! open JSON dump and calibration, written atomically as one product.
//!
//! * [`manifest`]: the typed manifest ([`manifest::Manifest`]: shapes, sizes, CRC, SHA-256,
//!   provenance, calibration) and the open JSON dump ([`manifest::PolicyJson`], schema:
//!   `docs/policy-json.md`).
//! * [`product`]: the blob, its manifest and dump written whole or not at all, and a blob's
//!   thresholds replaced with its weights checked unchanged.
//! * [`PolicyWeights`], [`Topology`]: the policy and its graph tables (from
//!   `gnrel_reference`; a robot's topology is `gnrel_models::RobotGraph::topology`).
//!
//! Reading a blob needs only the runtime and its host capacities
//! ([`gnrel_runtime::host`]): no MuJoCo.
#![deny(missing_docs)]

pub mod manifest;
pub mod product;

pub use gnrel_reference::{ActionRow, ExportError, PolicyWeights, Topology};
pub use manifest::Manifest;
pub use product::{Sections, manifest_path, re_encode, rewrite, with_thresholds, write_product};
