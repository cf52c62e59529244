//! gnrel's analyses as a library: what the CLI's `faults`, `explain`, `calibrate` and
//! `study-report` compute, each product a typed, versioned `Serialize + Deserialize` struct
//! that its readers deserialize. The binary keeps flags, file staging and printing only.
//!
//! * [`faults`]: fault sweeps — the nominal episodes and every predictor of a fault's cost
//!   measured on them ([`faults::predictors`]: one small type each behind one trait), every
//!   single fault in every mode, the training critics' value loss, and the report
//!   (`faults.json`: [`faults::FaultsReport`]).
//! * [`detect`]: online fault detection measured — the runtime's detector against three
//!   baselines on faults with onsets and nominal episodes (`detect.json`).
//! * [`explain`]: the thesis's Algorithm 4 over episodes (`explain.json`:
//!   [`explain::ExplainReport`]).
//! * [`levels`]: the measured bands a severity level means, level agreement and the fit of a
//!   blob's thresholds to sweeps ([`levels::fit_thresholds`]).
//! * [`compare`]: two blobs of one robot side by side — actions and relevance on the same
//!   inputs, closed-loop returns, and their sweeps' fault levels (`compare.json`).
//! * [`trace`]: the typed lines of `gnrel trace`, with the runtime's and the reference model's
//!   view of each step.
//! * [`calibration`]: `gnrel calibrate`'s fit of a blob's thresholds to sweeps, as its manifest
//!   records it.
//! * [`study`]: a Ray study's plan (`study.json`) and its report (`report.json`).
//! * [`sweep_study`]: a sweep study's plan (policies × shifts × seeds of `gnrel faults`) and the
//!   report over all of its sweeps.
//! * [`stats`]: the statistics every report uses — confidence intervals, rank correlations with
//!   permutation p-values, Welch's t-test — pure functions, tested against closed forms.
//! * [`Ordered`]: a JSON object whose keys are data (predictor or mode names), in order.
//!
//! Every episode runs through the models' harness ([`gnrel_models::episodes`]), every picture
//! through [`gnrel_plot`].
#![deny(missing_docs)]

pub mod assessment;
pub mod calibration;
pub mod compare;
pub mod detect;
mod error;
pub mod explain;
pub mod faults;
pub mod levels;
mod ordered;
pub mod par;
pub mod readout;
pub mod stats;
pub mod study;
pub mod sweep_study;
pub mod table;
pub mod trace;

pub use error::{Error, Result};
pub use ordered::Ordered;

/// Seeds of the reports' permutation tests and random baselines, fixed so that a report
/// reproduces bit for bit; one per statistic, named for what it seeds.
pub mod seeds {
    /// Spearman permutation p of the severity, sensor faults.
    pub const SEVERITY_SENSOR: u64 = 17;
    /// Spearman permutation p of the severity, actuator faults.
    pub const SEVERITY_ACTUATOR: u64 = 18;
    /// Spearman permutation p of the severity, every fault.
    pub const SEVERITY_POOLED: u64 = 19;
    /// Spearman permutation p of the severity within one kind and mode.
    pub const SEVERITY_BY_MODE: u64 = 23;
    /// Every predictor's mode-blind scores.
    pub const PREDICTORS: u64 = 29;
    /// Every predictor's scores times the mode weight.
    pub const PREDICTORS_MODE_WEIGHTED: u64 = 31;
    /// The critics' value loss in each fault's own mode.
    pub const CRITIC_IN_MODE: u64 = 37;
    /// A study report's severity against the zero-shot drop.
    pub const STUDY_ZERO_SHOT: u64 = 1;
    /// A study report's severity against the drop after adaptation.
    pub const STUDY_ADAPTED: u64 = 2;
    /// A study report's zero-shot against adapted drop.
    pub const STUDY_ZERO_VS_ADAPTED: u64 = 3;
    /// The random-ranking baseline of a correlation derives its seed from the correlation's
    /// own by this xor.
    pub const RANDOM_BASELINE_XOR: u64 = 1;
}
