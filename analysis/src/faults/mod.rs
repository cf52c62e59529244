//! Fault sweeps: what every single fault of a robot costs its policy, against what the
//! runtime's severity and every other read-out predicted (`gnrel faults`, docs/faults.md).
//!
//! * [`nominal`]: the fault-free episodes on the runtime, accumulating the runtime's severity
//!   and feeding every [`predictors::Predictor`] on the same steps.
//! * [`sweep`]: every fault in every mode, on the same reset seeds.
//! * [`critic`]: a training checkpoint's critics as a host-side predictor of a fault's cost,
//!   on the nominal [`steps`].
//! * [`report`]: correlations and the typed `faults.json` ([`FaultsReport`]), its CSV and
//!   scatter.
pub mod critic;
pub mod nominal;
pub mod predictors;
pub mod report;
pub mod steps;
pub mod sweep;

pub use report::{FaultRecord, FaultsReport, Kind};
