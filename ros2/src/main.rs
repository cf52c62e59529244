//! `gnrel-ros2`: the ROS 2 bridge of gnrel (docs/ros2.md). It runs a `.gnrl` blob on the no_std
//! runtime beside a robot — observations from a ROS 2 topic (`live`) or a recorded `gnrel trace`
//! (`replay`) — and publishes on `/diagnostics` one `diagnostic_msgs/msg/DiagnosticStatus` per
//! component of the robot: OK, WARN when the runtime says the fault table's assessment may not
//! hold, ERROR on the component whose fault the detector isolated (mode, strength, onset and the
//! assessment as key-values), STALE when the inputs stop.
//!
//! Exit codes: 0 done, 1 a failure while running (DDS, the runtime, no subscriber in time), 2 a
//! refused input (flags, files, a trace that is not the blob's), always before any DDS work.
mod dds;
mod diagnose;
mod error;
mod live;
mod monitor;
mod msg;
mod replay;
mod trace;

use clap::{Args, Parser, Subcommand};
use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::process::ExitCode;

/// The ROS 2 bridge of gnrel: the runtime's verdicts as ROS 2 diagnostics (docs/ros2.md).
#[derive(Parser)]
#[command(name = "gnrel-ros2", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Flags both commands take.
#[derive(Args)]
struct Common {
    /// The policy blob (.gnrl) with a detector profile
    #[arg(long)]
    policy: PathBuf,
    /// ROS 2 domain id, 0–232 (default: $ROS_DOMAIN_ID, else 0)
    #[arg(long)]
    domain: Option<u16>,
    /// Use only this IPv4 interface for multicast and announce only it to peers, e.g. 127.0.0.1
    /// for this host alone (default: every interface; peers on this host are found over loopback
    /// in any case)
    #[arg(long)]
    interface: Option<Ipv4Addr>,
    /// The ROS 2 topic of the diagnostics
    #[arg(long, default_value = "/diagnostics")]
    topic: String,
    /// Steps of relevance (without an alarm) each drift figure is judged on; the fault table's
    /// threshold is for one episode's (docs/faults.md, "Drift")
    #[arg(long, default_value_t = monitor::DRIFT_WINDOW)]
    drift_window: u32,
    /// Also print every array published to stdout, one JSON object a line
    #[arg(long)]
    print: bool,
}

#[derive(Subcommand)]
enum Command {
    /// Replay a `gnrel trace` of the blob (JSON lines, schema 3): each line's observation through
    /// the runtime, one DiagnosticArray per step, then every component STALE
    Replay {
        #[command(flatten)]
        common: Common,
        /// The trace (`gnrel trace --policy BLOB --out FILE`)
        #[arg(long)]
        trace: PathBuf,
        /// Steps published per second (default: real time, 1 / dt)
        #[arg(long)]
        rate: Option<f64>,
        /// The robot's control period in seconds: step k is stamped k·dt (gymnasium's `dt`:
        /// HalfCheetah-v5 and Ant-v5 0.05, Walker2d-v5 0.008)
        #[arg(long, default_value_t = 0.05)]
        dt: f64,
        /// Wait until this many subscribers have matched before the first step
        #[arg(long, default_value_t = 0)]
        wait_subscribers: u32,
        /// Seconds to wait for them (then exit 1)
        #[arg(long, default_value_t = 30.0)]
        wait_timeout: f64,
    },
    /// Run beside a robot: each std_msgs/msg/Float64MultiArray on the observation topic is one
    /// step; every component STALE when none has arrived for --stale-after seconds
    Live {
        #[command(flatten)]
        common: Common,
        /// The ROS 2 topic of the observations (Float64MultiArray, the blob's observation order)
        #[arg(long, default_value = "/gnrel/observation")]
        observation_topic: String,
        /// Seconds without an observation after which every component is STALE
        #[arg(long, default_value_t = 1.0)]
        stale_after: f64,
        /// Stop after this many observations (default: run until killed)
        #[arg(long)]
        steps: Option<u64>,
    },
}

/// The domain: the flag, else `$ROS_DOMAIN_ID`, else 0.
fn domain(flag: Option<u16>) -> Result<u16, error::Error> {
    if let Some(d) = flag {
        return Ok(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => {
            v.trim().parse().map_err(|_| error::Error::Flag(format!("ROS_DOMAIN_ID={v:?} is not a domain id (0–{})", dds::MAX_DOMAIN)))
        }
        _ => Ok(0),
    }
}

fn network(c: &Common) -> Result<dds::Network, error::Error> {
    Ok(dds::Network { domain: domain(c.domain)?, interface: c.interface })
}

fn run(cli: Cli) -> Result<(), error::Error> {
    match cli.command {
        Command::Replay { common, trace, rate, dt, wait_subscribers, wait_timeout } => {
            if !(wait_timeout.is_finite() && (0.0..=86_400.0).contains(&wait_timeout)) {
                return Err(error::Error::Flag(format!("--wait-timeout {wait_timeout}: seconds in [0, 86400]")));
            }
            let r = replay::Replay {
                network: network(&common)?,
                policy: common.policy,
                trace,
                rate,
                dt,
                topic: common.topic,
                wait_subscribers,
                wait_timeout: std::time::Duration::from_secs_f64(wait_timeout),
                drift_window: common.drift_window,
                print: common.print,
            };
            let s = replay::run(&r)?;
            eprintln!(
                "gnrel-ros2: published {} steps and the end (STALE) on {} (domain {}){}{}",
                s.steps,
                s.topic,
                r.network.domain,
                match &s.first_error {
                    Some((step, name, message)) => format!("; first ERROR at step {step}: {name}: {message}"),
                    None => "; no ERROR".to_owned(),
                },
                if s.acknowledged { "" } else { "; not every subscriber acknowledged everything within 5 s" }
            );
            Ok(())
        }
        Command::Live { common, observation_topic, stale_after, steps } => live::run(&live::Live {
            network: network(&common)?,
            policy: common.policy,
            observation_topic,
            topic: common.topic,
            stale_after,
            steps,
            drift_window: common.drift_window,
            print: common.print,
        }),
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("gnrel-ros2: {e}");
            ExitCode::from(u8::try_from(e.exit_code()).unwrap_or(1))
        }
    }
}
