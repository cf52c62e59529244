//! Environment steps per second with uniformly random actions, resetting as episodes end:
//! `env_sps ROBOT STEPS`. Prints `ROBOT rust STEPS/s`. The gymnasium counterpart is
//! `benches/python/gym_sps.py`; `benches/env_sps.sh` runs both in turn. The steps run through
//! the one rollout loop (`gnrel_models::rollout`), as every closed-loop run in gnrel does.
use gnrel_models::controllers::RandomController;
use gnrel_models::env::Env;
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_models::rollout::run_episode;
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let robot = Robot::from_name(args.get(1).map_or("half-cheetah", String::as_str))?;
    let steps: usize = args.get(2).map_or("20000", String::as_str).parse()?;
    let env = Env::new(robot, 0)?;
    let mut ctl = RandomController::new(env.graph(), 0);
    let mut env = FaultyEnv::new(env, None);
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
