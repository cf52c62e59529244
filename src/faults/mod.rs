//! Fault sweeps: what every single fault of a robot costs its policy, against what the
//! runtime's severity and other read-outs predicted (`gnrel faults`, docs/faults.md).
//!
//! * [`nominal`]: the fault-free episodes on the runtime, accumulating the runtime's severity,
//!   the candidate relevance read-outs and the baselines on the same steps.
//! * [`sweep`]: every fault in every mode, on the same reset seeds.
//! * [`critic`]: a training checkpoint's critics as a host-side predictor of a fault's cost.
//! * [`report`]: correlations and the files (`faults.json`, `faults.csv`, `faults.png`).
pub mod critic;
pub mod nominal;
pub mod report;
pub mod sweep;
