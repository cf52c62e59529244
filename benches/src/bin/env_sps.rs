//! Environment steps per second with uniformly random actions, resetting as episodes end:
//! `env_sps ROBOT STEPS`. Prints `ROBOT rust STEPS/s`. The gymnasium counterpart is
//! `benches/python/gym_sps.py`; `benches/env_sps.sh` runs both in turn.
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use rand::{Rng, SeedableRng};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let robot = Robot::from_name(args.get(1).map_or("half-cheetah", String::as_str)).expect("robot");
    let steps: usize = args.get(2).map_or("20000", String::as_str).parse().expect("steps");
    let mut env = Env::new(robot, 0).expect("env");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    let nu = env.action_dim();
    let mut action = vec![0.0; nu];
    env.reset();
    let start = Instant::now();
    for _ in 0..steps {
        for a in &mut action {
            *a = rng.random_range(-1.0..1.0);
        }
        let s = env.step(&action).expect("step");
        if s.terminated || s.truncated {
            env.reset();
        }
    }
    let sps = steps as f64 / start.elapsed().as_secs_f64();
    println!("{} rust {sps:.0}", robot.id());
}
