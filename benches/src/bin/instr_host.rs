//! Instruction-count harness of the host's capacity sets, for callgrind:
//! `instr_host OP SET ROBOT ITERS` runs OP (`act` | `relevance_eps`) ITERS times on a randomly
//! initialised width-32 GN of ROBOT (`half-cheetah`, or a robot file's path such as
//! `examples/robots/menagerie/go1-home.toml`) read at capacity set SET:
//!
//! * `before`: the host's capacities until Menagerie's robots, `<32, 32, 256, 16, 8>`, its
//!   relevance in 8 lanes (one per action of the capacity);
//! * `host`: today's `gnrel_runtime::host`, `<64, 64, 256, 32, 32>`, relevance in
//!   [`RELEVANCE_LANES`] = 8 lanes (`Policy::relevance_in`);
//! * `host-wide`: today's capacities with relevance in 32 lanes, one per action of the capacity
//!   (what the larger capacity would cost without the lane groups).
//!
//! `instr_host sizes` prints the bytes of the host's types at each set.
//!
//! `benches/capacity.sh` runs it under callgrind at two ITERS and divides the difference, so the
//! set-up cost cancels, every set side by side in one run.
use gnrel_models::robot::Robot;
use gnrel_runtime::host::RELEVANCE_LANES;
use gnrel_runtime::{Policy, Relevance, RelevanceWorkspace, Rule, Workspace};
use std::hint::black_box;

fn run<const N: usize, const E: usize, const F: usize, const A: usize, const L: usize>(op: &str, robot: &Robot, iters: usize) -> f32 {
    let (blob, obs, _) = gnrel_benches::setup(robot, 32, 1);
    let p = Policy::<N, E, 256, F, A>::parse(blob).expect("parse");
    let mut ws = Box::new(Workspace::<N, E, 256, F, A>::new());
    let mut rw = Box::new(RelevanceWorkspace::<N, E, 256, F, L>::new());
    let mut rel = Box::new(Relevance::<N, E, F, A>::new());
    let mut sink = 0.0f32;
    let _ = p.act(&obs[0], &mut ws);
    for i in 0..iters {
        let o = &obs[i % obs.len()];
        match op {
            "act" => sink += p.act(black_box(o), &mut ws).map(|a| a[0]).unwrap_or(0.0),
            "relevance_eps" => {
                let _ = p.relevance_in(&ws, &mut rw, black_box(Rule::BlobEpsilon), &mut rel);
                sink += rel.get(0, 0);
            }
            other => panic!("unknown op {other}"),
        }
    }
    sink
}

/// The bytes of the host's types at one capacity set (`instr_host sizes`).
fn sizes<const N: usize, const E: usize, const F: usize, const A: usize, const L: usize>(name: &str) {
    println!(
        "{name}: Workspace {} RelevanceWorkspace {} Relevance {} Detector {} Accumulator {}",
        Workspace::<N, E, 256, F, A>::BYTES,
        RelevanceWorkspace::<N, E, 256, F, L>::BYTES,
        Relevance::<N, E, F, A>::BYTES,
        gnrel_runtime::Detector::<{ gnrel_runtime::host::MAX_OBS }, N, A>::BYTES,
        gnrel_runtime::Accumulator::<N, A>::BYTES
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("sizes") {
        sizes::<32, 32, 16, 8, 8>("before");
        sizes::<64, 64, 32, 32, RELEVANCE_LANES>("host");
        sizes::<64, 64, 32, 32, 32>("host-wide");
        return;
    }
    let usage = "usage: instr_host act|relevance_eps before|host|host-wide ROBOT ITERS";
    let (Some(op), Some(set), Some(robot), Some(iters)) =
        (args.get(1), args.get(2), args.get(3), args.get(4).and_then(|s| s.parse::<usize>().ok()))
    else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let robot = if robot.ends_with(".toml") {
        Robot::load(std::path::Path::new(robot)).expect("the robot file loads")
    } else {
        Robot::from_name(robot).expect("a robot name")
    };
    let sink = match set.as_str() {
        "before" => run::<32, 32, 16, 8, 8>(op, &robot, iters),
        "host" => run::<64, 64, 32, 32, RELEVANCE_LANES>(op, &robot, iters),
        "host-wide" => run::<64, 64, 32, 32, 32>(op, &robot, iters),
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    println!("{sink}");
}
