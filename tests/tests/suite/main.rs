//! The integration tests of gnrel as one test binary (one link of MuJoCo and every crate instead
//! of one per file, which the test command paid for seventeen times); one module per concern.
mod assess;
mod calibrate;
mod cli;
mod closed_loop;
mod design;
mod detect;
mod export;
mod faults;
mod faults_cli;
mod fuzz;
mod graph;
mod lrp_dump;
mod menagerie;
mod parity;
mod quantised;
mod render;
mod robots;
mod robustness;
mod study;
mod train_cli;
