//! The Rust environments (every locomotion robot from its robot file, `robots/`) against
//! gymnasium 1.4.0 (run from the repo-local venv): the same
//! start state and the same actions give the same observation, reward, reward terms and
//! episode end, step by step, for 5 random start states × 1000 steps per environment; and
//! the Fetch arm against gymnasium-robotics 1.4.2's FetchReach-v4 and FetchReachDense-v4 (the
//! same set-up, start state, goal and actions give the same observation, achieved and desired
//! goal, reward, success and truncation, 8 episodes × 50 steps).
use gnrel_models::env::fetch::{self, MocapReach, Reward};
use gnrel_models::env::{Env, MAX_EPISODE_STEPS, RewardTerms};
use gnrel_models::robot::{BuiltIn, Robot};
use rand::{Rng, SeedableRng};
use serde_json::{Value, json};

const EPISODES: u64 = 5;
const TOL: f64 = 1e-9;

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn parity(robot: Robot) {
    parity_with(robot.clone(), robot.id(), json!({}));
}

/// `robot` against gymnasium's `gym_env` made with `kwargs`.
fn parity_with(robot: Robot, gym_env: &str, kwargs: Value) {
    let mut env = Env::new(&robot, 7).expect("env");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    let mut episodes = Vec::new();
    let mut ours = Vec::new();
    for _ in 0..EPISODES {
        env.reset();
        let (qpos, qvel) = (env.qpos().to_vec(), env.qvel().to_vec());
        // Actions a little outside the control range too: MuJoCo clamps, the cost does not.
        let ranges: Vec<[f64; 2]> = env.graph().actions.iter().map(|a| a.ctrl_range).collect();
        let actions: Vec<Vec<f64>> = (0..MAX_EPISODE_STEPS)
            .map(|_| ranges.iter().map(|&[lo, hi]| rng.random_range(lo - 0.025 * (hi - lo)..hi + 0.025 * (hi - lo))).collect())
            .collect();
        env.reset_to(&qpos, &qvel).expect("reset_to");
        let steps: Vec<_> = actions.iter().map(|a| env.step(a).expect("step")).collect();
        episodes.push(json!({ "qpos": qpos, "qvel": qvel, "actions": actions }));
        ours.push(steps);
    }
    let gym = gnrel_tests::run_python("gym_replay.py", &json!({ "env": gym_env, "kwargs": kwargs, "episodes": episodes }));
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
            let RewardTerms::Locomotion { reward_forward, reward_survive, reward_ctrl, reward_contact } = s.terms else {
                panic!("{}: not locomotion terms", robot.id());
            };
            let pairs = [
                ("reward_forward", Some(reward_forward)),
                ("reward_ctrl", Some(reward_ctrl)),
                ("reward_survive", reward_survive),
                ("reward_contact", reward_contact),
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
    if robot.spec().task.clone().is_some_and(|t| t.health.is_some()) {
        assert!(terminations > 0, "random actions make {} fall: termination must be exercised", robot.id());
    }
}

#[test]
fn half_cheetah_matches_gymnasium() {
    parity(BuiltIn::HalfCheetah.robot());
}

#[test]
fn walker2d_matches_gymnasium() {
    parity(BuiltIn::Walker2d.robot());
}

#[test]
fn hopper_matches_gymnasium() {
    parity(BuiltIn::Hopper.robot());
}

/// Ant-v5 from `robots/ant.toml`: a free root joint, the torso frame's x velocity, contact
/// forces observed (clipped) and costed, the closed healthy height range.
#[test]
fn ant_matches_gymnasium() {
    parity(BuiltIn::Ant.robot());
}

/// MuJoCo Menagerie's Unitree Go1 from `examples/robots/menagerie/go1.toml` against gymnasium's
/// own way of loading it (its tutorial "Load custom quadruped robot environments"): Ant-v5 with
/// `xml_file` the Go1 scene and the tutorial's arguments. Twelve position servos, a free trunk,
/// contact forces observed and costed, positions not excluded, frame skip 25.
#[test]
fn go1_matches_gymnasiums_tutorial() {
    let file = gnrel_tests::repo_path("examples/robots/menagerie/go1.toml");
    let robot = Robot::load(&file).expect("the Go1 robot file loads");
    let xml = gnrel_models::sim::model_path(&robot).expect("the Go1 scene");
    let kwargs = json!({
        "xml_file": xml.display().to_string(),
        "forward_reward_weight": 1.0,
        "ctrl_cost_weight": 0.05,
        "contact_cost_weight": 5e-4,
        "healthy_reward": 1.0,
        "main_body": 1,
        "healthy_z_range": [0.195, 0.75],
        "include_cfrc_ext_in_observation": true,
        "exclude_current_positions_from_observation": false,
        "reset_noise_scale": 0.1,
        "frame_skip": 25,
        "max_episode_steps": 1000,
    });
    parity_with(robot, "Ant-v5", kwargs);
}

/// Swimmer-v5 from `robots/swimmer.toml`: the viscous fluid, no termination.
#[test]
fn swimmer_matches_gymnasium() {
    parity(BuiltIn::Swimmer.robot());
}

fn fetch_parity(env_id: &str, reward: Reward) {
    let mut env = MocapReach::new(reward).expect("FetchReach");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
    let initial_grip = env.arm().initial_grip;
    let (mut qpos, mut qvel) = (env.arm().qpos.clone(), env.arm().qvel.clone());
    let mut episodes = Vec::new();
    let mut ours = Vec::new();
    for e in 0..8 {
        // Episode 0 and 1 start at the start state; later ones where the previous one ended.
        // Goals: the start grip itself (success from the first step), then sampled ones.
        let goal = if e == 0 { initial_grip } else { env.arm().sample_goal(&mut rng) };
        let actions: Vec<Vec<f64>> = (0..fetch::EPISODE_STEPS).map(|_| (0..4).map(|_| rng.random_range(-1.05..1.05)).collect()).collect();
        let reset = env.reset_to(&qpos, &qvel, goal).expect("reset_to");
        let steps: Vec<_> = actions.iter().map(|a| env.step(a).expect("step")).collect();
        episodes.push(json!({ "qpos": qpos, "qvel": qvel, "goal": goal, "actions": actions }));
        ours.push((reset, steps));
        if e > 0 {
            (qpos, qvel) = (env.qpos().to_vec(), env.qvel().to_vec());
        }
    }
    let gym = gnrel_tests::run_python("fetch_replay.py", &json!({ "env": env_id, "episodes": episodes }));
    assert_eq!(gym["shim_needed"], json!(true), "mujoco now matches gymnasium-robotics' joint-type check: drop tests/python/fetch_shim.py");
    // The set-up: start state and the grip's start position.
    let mut worst = 0.0f64;
    let mut close = |what: &str, a: &[f64], b: &Value| {
        let b = floats(b);
        assert_eq!(a.len(), b.len(), "{what}");
        for (i, (x, y)) in a.iter().zip(&b).enumerate() {
            worst = worst.max((x - y).abs());
            assert!((x - y).abs() <= TOL, "{env_id} {what}[{i}]: {x} vs gymnasium-robotics {y}");
        }
    };
    close("start qpos", &env.arm().qpos, &gym["start"]["qpos"]);
    close("start qvel", &env.arm().qvel, &gym["start"]["qvel"]);
    close("start time", &[env.arm().time], &json!([gym["start"]["time"]]));
    close("initial_gripper_xpos", &initial_grip, &gym["initial_gripper_xpos"]);
    let mut successes = 0;
    for (e, ((reset, steps), theirs)) in ours.iter().zip(gym["episodes"].as_array().expect("episodes")).enumerate() {
        close(&format!("ep {e} reset observation"), &reset.observation, &theirs["reset"]["observation"]);
        let theirs = theirs["steps"].as_array().expect("steps");
        assert_eq!(steps.len(), theirs.len());
        for (t, (s, g)) in steps.iter().zip(theirs).enumerate() {
            close(&format!("ep {e} step {t} observation"), &s.observation, &g["observation"]);
            close(&format!("ep {e} step {t} achieved_goal"), &s.achieved_goal, &g["achieved_goal"]);
            close(&format!("ep {e} step {t} desired_goal"), &s.desired_goal, &g["desired_goal"]);
            close(&format!("ep {e} step {t} reward"), &[s.reward], &json!([g["reward"]]));
            assert_eq!(s.is_success, g["is_success"].as_bool().expect("bool"), "{env_id} is_success at {e}/{t}");
            assert_eq!(s.truncated, g["truncated"].as_bool().expect("bool"), "{env_id} truncated at {e}/{t}");
            assert!(!g["terminated"].as_bool().expect("bool"));
            successes += usize::from(s.is_success);
        }
        assert!(steps.last().expect("steps").truncated, "the 50th step truncates");
    }
    eprintln!("{env_id}: 8 episodes x 50 steps, worst |difference| {worst:e}, {successes} successful steps");
    assert!(successes > 0 && successes < 400, "both success and failure must be exercised ({successes} of 400)");
}

#[test]
fn fetch_reach_matches_gymnasium_robotics() {
    fetch_parity("FetchReach-v4", Reward::Sparse);
}

#[test]
fn fetch_reach_dense_matches_gymnasium_robotics() {
    fetch_parity("FetchReachDense-v4", Reward::Dense);
}
