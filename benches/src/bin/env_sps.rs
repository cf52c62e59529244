//! Environment steps per second with uniformly random actions, resetting as episodes end:
//! `env_sps ROBOT STEPS` (ROBOT a built-in robot's name or a robot file). Prints `ROBOT rust STEPS/s`. The gymnasium counterpart is
//! `benches/python/gym_sps.py`; `benches/env_sps.sh` runs both in turn. The steps run through
//! the one rollout loop (`gnrel_models::rollout`), as every closed-loop run in gnrel does;
//! `FetchReach-v4` (the mocap arm, which has no graph and no rollout seam: it is the reference
//! the joint-space task is built on) steps `gnrel_models::env::fetch::MocapReach` directly.
use gnrel_models::controllers::RandomController;
use gnrel_models::env::Env;
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_models::rollout::run_episode;
use rand::{Rng, SeedableRng};
use std::time::Instant;

/// FetchReach-v4 with uniform random actions in [−1, 1]⁴.
fn mocap_reach(steps: usize) -> Result<f64, Box<dyn std::error::Error>> {
    let mut env = gnrel_models::env::fetch::MocapReach::new(gnrel_models::env::fetch::Reward::Sparse)?;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0);
    let start = Instant::now();
    env.reset(&mut rng)?;
    for _ in 0..steps {
        let action: Vec<f64> = (0..4).map(|_| rng.random_range(-1.0..1.0)).collect();
        if env.step(&action)?.truncated {
            env.reset(&mut rng)?;
        }
    }
    Ok(steps as f64 / start.elapsed().as_secs_f64())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map_or("half-cheetah", String::as_str);
    let steps: usize = args.get(2).map_or("20000", String::as_str).parse()?;
    if name == "FetchReach-v4" {
        println!("FetchReach-v4 rust {:.0}", mocap_reach(steps)?);
        return Ok(());
    }
    // A robot file (`examples/robots/menagerie/go1.toml`) or a built-in robot's name.
    let robot = if name.ends_with(".toml") { Robot::load(std::path::Path::new(name))? } else { Robot::from_name(name)? };
    let env = Env::new(&robot, 0)?;
    let mut ctl = RandomController::new(env.graph(), 0);
    let mut env = FaultyEnv::nominal(env);
    let start = Instant::now();
    let mut done = 0;
    while done < steps {
        let ep = run_episode(&mut env, &mut ctl, steps - done, |_, _| Ok::<(), gnrel_models::Error>(()))?;
        done += ep.steps;
        ep.into_return()?;
    }
    let sps = steps as f64 / start.elapsed().as_secs_f64();
    println!("{} rust {sps:.0}", robot.id());
    Ok(())
}
