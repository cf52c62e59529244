//! Host side of gnrel's learning: Soft Actor-Critic with a graph-network (or MLP) actor.
//!
//! * [`nn`]: dense layers over flat parameter buffers, the MLP, Adam.
//! * [`gn`]: the batched graph network (the thesis architecture) with its backward pass.
//! * [`sac`]: Soft Actor-Critic (twin critics, Polyak targets, tanh Gaussian, auto-α).
//! * [`replay`]: the replay buffer.
//! * [`config`]: [`TrainConfig`], every hyper-parameter's one default, validation, seeding.
//! * [`learner`]: the networks of a run for a robot graph; [`init`]: starting them from a
//!   trained policy or run (fine-tuning).
//! * [`run`]: the training loop ([`train`]); [`curve`]: its learning curve;
//!   [`checkpoint`]: atomic, resumable checkpoints; [`summary`]: the typed `summary.json`.
//! * [`evaluate`]: deterministic evaluation (the actor as a rollout controller).
//! * [`export`]: a GN actor as blob weights.
//! * [`plot`]: learning-curve PNGs.
//!
//! The f64 reference model of a GN policy lives in `gnrel_reference`.
#![deny(missing_docs)]

pub mod checkpoint;
pub mod config;
pub mod curve;
mod error;
pub mod evaluate;
pub mod export;
pub mod gn;
pub mod init;
pub mod learner;
pub mod nn;

pub mod replay;
pub mod run;
pub mod sac;
pub mod summary;

pub use config::{Arch, TrainConfig};
pub use error::TrainError;
pub use gnrel_runtime::Aggregation;
pub use run::{Start, train};
pub use summary::Summary;
