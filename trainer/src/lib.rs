//! Host side of gnrel's learning.
//!
//! * [`model`]: the host model of a GN policy ("the full trainer's model"): f64 forward pass at
//!   batch 1 and batched, and its own LRP (ε-rule), written independently of the no_std
//!   runtime so that each checks the other.
//!
//! The SAC trainer (issue #4) builds on this crate.
#![deny(missing_docs)]

pub mod model;

pub use model::{Aggregation, GnPolicy, HostRelevance};
