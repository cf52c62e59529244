//! The Rust environments against gymnasium 1.4.0 (run from the repo-local venv): the same
//! start state and the same actions give the same observation, reward, reward terms and
//! episode end, step by step, for 5 random start states × 1000 steps per environment.
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::robot::Robot;
use rand::{Rng, SeedableRng};
use serde_json::{Value, json};

const EPISODES: u64 = 5;
const TOL: f64 = 1e-9;

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn parity(robot: Robot) {
    let mut env = Env::new(robot, 7).expect("env");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let mut episodes = Vec::new();
    let mut ours = Vec::new();
    for _ in 0..EPISODES {
        env.reset();
        let (qpos, qvel) = (env.qpos().to_vec(), env.qvel().to_vec());
        // Actions a little outside the control range too: MuJoCo clamps, the cost does not.
        let actions: Vec<Vec<f64>> =
            (0..MAX_EPISODE_STEPS).map(|_| (0..env.action_dim()).map(|_| rng.random_range(-1.05..1.05)).collect()).collect();
        env.reset_to(&qpos, &qvel).expect("reset_to");
        let steps: Vec<_> = actions.iter().map(|a| env.step(a).expect("step")).collect();
        episodes.push(json!({ "qpos": qpos, "qvel": qvel, "actions": actions }));
        ours.push(steps);
    }
    let gym = gnrel_tests::run_python("gym_replay.py", &json!({ "env": robot.id(), "episodes": episodes }));
    let mut worst = 0.0f64;
    let mut terminations = 0;
    for (e, (steps, theirs)) in ours.iter().zip(gym["episodes"].as_array().expect("episodes")).enumerate() {
        let theirs = theirs["steps"].as_array().expect("steps");
        assert_eq!(steps.len(), theirs.len());
        for (t, (s, g)) in steps.iter().zip(theirs).enumerate() {
            let obs = floats(&g["obs"]);
            assert_eq!(s.obs.len(), obs.len());
            for (i, (a, b)) in s.obs.iter().zip(&obs).enumerate() {
                let d = (a - b).abs();
                worst = worst.max(d);
                assert!(d <= TOL, "{} ep {e} step {t} obs[{i}]: {a} vs gymnasium {b}", robot.id());
            }
            let reward = g["reward"].as_f64().expect("reward");
            worst = worst.max((s.reward - reward).abs());
            assert!((s.reward - reward).abs() <= TOL, "{} ep {e} step {t} reward {} vs {reward}", robot.id(), s.reward);
            let terms = &g["terms"];
            let pairs = [
                ("reward_forward", Some(s.terms.reward_forward)),
                ("reward_ctrl", Some(s.terms.reward_ctrl)),
                ("reward_survive", s.terms.reward_survive),
            ];
            for (name, ours) in pairs {
                match (ours, terms.get(name).and_then(Value::as_f64)) {
                    (Some(a), Some(b)) => assert!((a - b).abs() <= TOL, "{name} at {e}/{t}: {a} vs {b}"),
                    (None, None) => {}
                    (a, b) => panic!("{name} at {e}/{t}: ours {a:?}, gymnasium {b:?}"),
                }
            }
            // The terms sum to the reward exactly (bit for bit), on our side.
            assert_eq!(s.terms.total().to_bits(), s.reward.to_bits());
            assert_eq!(s.terminated, g["terminated"].as_bool().expect("bool"), "terminated at {e}/{t}");
            assert_eq!(s.truncated, g["truncated"].as_bool().expect("bool"), "truncated at {e}/{t}");
            terminations += usize::from(s.terminated);
        }
        assert!(steps.last().expect("steps").truncated, "the 1000th step truncates");
    }
    eprintln!(
        "{}: {} episodes x {} steps, worst |difference| {worst:e}, {terminations} terminated steps",
        robot.id(),
        EPISODES,
        MAX_EPISODE_STEPS
    );
    if robot != Robot::HalfCheetah {
        assert!(terminations > 0, "random actions make {} fall: termination must be exercised", robot.id());
    }
}

#[test]
fn half_cheetah_matches_gymnasium() {
    parity(Robot::HalfCheetah);
}

#[test]
fn walker2d_matches_gymnasium() {
    parity(Robot::Walker2d);
}

#[test]
fn hopper_matches_gymnasium() {
    parity(Robot::Hopper);
}
