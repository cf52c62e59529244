//! gnrel's runtime: a graph-network policy that computes, every control step, the action
//! **and** the relevance of every robot component to it — `no_std`, no allocation, no panics.
//!
//! ```
//! # fn main() -> Result<(), Box<dyn core::error::Error>> {
//! # let blob: &'static [u8] = include_bytes!("../testdata/tiny.gnrl");
//! use gnrel_runtime::{Policy, Relevance, RelevanceWorkspace, Rule, Workspace};
//! // Capacities are compile-time: nodes, edges, width, input features, actions.
//! type P<'a> = Policy<'a, 4, 3, 8, 2, 2>;
//! let policy = P::parse(blob)?;                       // borrows the blob (e.g. in flash)
//! let mut ws = Workspace::<4, 3, 8, 2, 2>::new();     // caller-owned, may be `static`
//! let obs = [0.1, -0.2, 0.3, 0.4, 0.5];
//! let action = policy.act(&obs, &mut ws)?;
//! assert_eq!(action.len(), 2);
//! // Relevance needs its own scratch: a robot that only acts does not pay for it.
//! let mut rw = RelevanceWorkspace::<4, 3, 8, 2, 2>::new();
//! let mut rel = Relevance::<4, 3, 2, 2>::new();
//! policy.relevance(&ws, &mut rw, Rule::BlobEpsilon, &mut rel)?;
//! let r = rel.get(0, 1);                              // relevance of component 1 to action 0
//! # let _ = r; Ok(()) }
//! ```
//!
//! * [`blob`]: the `.gnrl` format (spec and version history) and [`mod@write`] its writer;
//!   [`quant`]: its f16 and int8 weight types.
//! * [`Policy`]: a parsed, validated, borrowing view of a blob ([`policy`]).
//! * [`Workspace`], [`Policy::act`]: the forward pass ([`forward`]).
//! * [`Relevance`], [`RelevanceWorkspace`], [`Policy::relevance`], [`Rule`]: LRP ([`lrp`]).
//! * [`Accumulator`], [`Readout`], [`Severity`]: running mean, heatmap and fault severity
//!   ([`severity`]).
//! * [`Policy::assess`], [`Assessment`]: a fault's measured loss from the blob's fault table
//!   ([`table`]), its level and the drift of the live conditions ([`assess`]).
//! * [`Detector`]: online fault detection and isolation from each step's observation and action
//!   against the blob's nominal profile ([`detect`]).
//! * [`Kernels`]: the build of the float passes, chosen for the CPU at parse ([`cpu`]).
//! * [`error`]: typed errors.
//! * [`host`]: the one set of capacities every host command reads blobs with.
//!
//! Why: constant time and memory per step, no allocator to fail, and every malformed blob or
//! bad observation is a typed error, never a panic.
#![no_std]
#![deny(missing_docs)]

pub mod assess;
pub mod blob;
pub mod cpu;
mod crc;
pub mod detect;
pub mod error;
pub mod fault;
pub mod forward;
pub mod host;
pub mod kernel;
pub mod lrp;
pub mod policy;
pub mod profile;
pub mod quant;
pub mod severity;
pub mod table;
pub mod weights;
pub mod write;

pub use assess::{Assessment, Drift, LOSS_BANDS, LossText, Source, drift_between, loss_level};
pub use blob::{Aggregation, Dims};
pub use cpu::Kernels;
pub use crc::{Crc32, crc32};
pub use detect::{CONDITIONS_MEMORY, Detector, DetectorParams, Profile, Status, Suspect, Verdict};
pub use error::{BlobError, ObsError, RunError};
pub use fault::{Family, Fault, Kind, Mode};
pub use forward::Workspace;
pub use lrp::{Relevance, RelevanceWorkspace, Rule};
pub use policy::{ActionInfo, Policy};
pub use quant::WeightType;
pub use severity::{Accumulator, Level, LevelSpan, Readout, Severity};
pub use table::FaultTable;

/// The eight layers' indices, count and names ([`blob::layer`]).
pub use blob::layer;
