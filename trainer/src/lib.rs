//! Host side of gnrel's learning.
//!
//! * [`nn`]: dense layers over flat parameter buffers, the MLP, Adam.
//! * [`gn`]: the batched graph network (the thesis architecture) with its backward pass.
//! * [`sac`]: Soft Actor-Critic (twin critics, Polyak targets, tanh Gaussian, auto-α).
//! * [`replay`]: the replay buffer.
//! * [`run`]: the training loop, learning curve, evaluations, atomic resumable checkpoints.
//! * [`plot`]: learning-curve PNGs.
//! * [`model`]: the host model of a GN policy ("the full trainer's model"): f64 forward pass at
//!   batch 1 and batched, and its own LRP (ε-rule), written independently of the no_std
//!   runtime so that each checks the other.
#![deny(missing_docs)]

pub mod gn;
pub mod model;
pub mod nn;
pub mod plot;
pub mod replay;
pub mod run;
pub mod sac;

pub use model::{Aggregation, GnPolicy, HostRelevance};
pub use run::{Arch, Start, TrainConfig, TrainError, train};
