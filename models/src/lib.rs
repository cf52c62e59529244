//! Robot models of gnrel: the host side's view of a MuJoCo robot.
//!
//! * [`robot`]: the table of supported gymnasium v5 robots and their names.
//! * [`sim`]: loading a compiled MuJoCo model (with MuJoCo's own error text) and the log hook.
//! * [`graph`]: [`RobotGraph`], the graph view of a compiled model: bodies as nodes, links as
//!   edges, components, and the observation and action maps.
//! * [`env`]: Rust implementations of gymnasium's HalfCheetah-v5, Walker2d-v5 and Hopper-v5.
//! * [`fault`]: sensor and actuator fault injection by component name (the runtime's `Fault`).
//! * [`rollout`]: the one closed-loop episode over any [`Controller`]; [`episodes`]: the one
//!   harness of K fixed-seed episodes observed per step; [`controllers`]: the no_std runtime
//!   (also explaining every action), the f64 reference model and a random policy as controllers.
//! * [`RobotGraph::topology`]: the graph as the blob's topology ([`topology`]).
//! * [`error`]: the typed errors of this crate.
//!
//! ```no_run
//! use gnrel_models::{env::Env, robot::Robot};
//! let robot = Robot::from_name("half-cheetah")?;
//! let mut env = Env::new(robot, 0)?;
//! let obs = env.reset();
//! let step = env.step(&vec![0.0; env.action_dim()])?;
//! assert_eq!(obs.len(), step.obs.len());
//! # Ok::<(), gnrel_models::error::Error>(())
//! ```
#![deny(missing_docs)]
// The only unsafe calls are the documented MuJoCo log-hook installation in `sim`.
#![allow(unsafe_code)]

pub mod controllers;
pub mod env;
pub mod episodes;
pub mod error;
pub mod fault;
pub mod graph;
pub mod robot;
pub mod rollout;
pub mod shift;
pub mod sim;
pub mod topology;

pub use error::Error;
pub use graph::RobotGraph;
pub use rollout::{Controller, End, Episode, Transition, run_episode};
