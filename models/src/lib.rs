//! Robot models of gnrel: the host side's view of a MuJoCo robot.
//!
//! * [`robot`]: what a robot is ([`robot::Robot`], a value loaded and checked once);
//!   [`catalog`]: where one comes from (a built-in's name, a user's robot file, a run's or a
//!   blob's record); [`robot_file`]: the robot file format, parsed and checked; [`task`]: what
//!   a robot is asked to do.
//! * [`sim`]: loading a compiled MuJoCo model (with MuJoCo's own error text) and the log hook.
//! * [`graph`]: [`RobotGraph`], the graph view of a compiled model: bodies as nodes, links as
//!   edges, components, and the observation and action maps.
//! * [`env`]: the environments: gymnasium's v5 locomotion robots (HalfCheetah, Walker2d,
//!   Hopper, Ant, Swimmer) and any robot file's, and the Fetch arm's reaching task.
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
//! let mut env = Env::new(&robot, 0)?;
//! let obs = env.reset();
//! let step = env.step(&vec![0.0; env.action_dim()])?;
//! assert_eq!(obs.len(), step.obs.len());
//! # Ok::<(), gnrel_models::error::Error>(())
//! ```
#![deny(missing_docs)]
// The only unsafe calls are the documented MuJoCo log-hook installation in `sim`.
#![allow(unsafe_code)]

pub mod catalog;
pub mod controllers;
pub mod env;
pub mod episodes;
pub mod error;
pub mod fault;
pub mod graph;
pub mod robot;
pub mod robot_file;
pub mod rollout;
pub mod shift;
pub mod sim;
pub mod task;
pub mod topology;
pub mod written;

pub use error::Error;
pub use graph::RobotGraph;
pub use rollout::{Controller, End, Episode, Transition, run_episode};
