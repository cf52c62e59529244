//! The no_std runtime against the f64 host model, closed-loop in MuJoCo, on randomly
//! initialised GN policies (trained blobs replace them once the trainer ships them):
//! * same observation → same action (≤ 1e-5 per element) at every step of full episodes;
//! * same relevance matrix (≤ 1e-4 × max |R|) on every 5th step;
//! * runtime-driven and host-driven episodes from the same start stay close, and their
//!   returns agree.
use gnrel_exporter::{GraphTables, PolicyWeights};
use gnrel_models::env::Env;
use gnrel_models::robot::Robot;
use gnrel_runtime::{Aggregation, Policy, Relevance, Rule, Workspace};

type P = Policy<'static, 8, 7, 32, 6, 6>;
const WIDTH: usize = 32;

fn setup(robot: Robot, agg: Aggregation, seed: u64) -> (P, gnrel_trainer::GnPolicy, Env) {
    let env = Env::new(robot, seed).expect("env");
    let weights = PolicyWeights::random(GraphTables::from_graph(env.graph()), WIDTH, agg, seed);
    let host = gnrel_tests::host_model(&weights);
    let blob: &'static [u8] = Box::leak(weights.to_blob().expect("blob").into_boxed_slice());
    (P::parse(blob).expect("parse"), host, env)
}

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

fn runtime_matches_host(robot: Robot, agg: Aggregation) {
    let (p, host, mut env) = setup(robot, agg, 3);
    let (mut ws, mut rel) = (Box::new(Workspace::new()), Box::new(Relevance::new()));
    let mut obs = env.reset();
    let (mut worst_a, mut worst_r, mut steps, mut checked) = (0.0f64, 0.0f64, 0, 0);
    loop {
        // Both see the same observation (the host in f64, the runtime its f32 rounding).
        let o32 = f32s(&obs);
        let o64: Vec<f64> = o32.iter().map(|&x| f64::from(x)).collect();
        let a_rt: Vec<f64> = p.act(&o32, &mut ws).expect("act").iter().map(|&x| f64::from(x)).collect();
        let fwd = host.forward(&o64);
        for (x, y) in a_rt.iter().zip(&fwd.action) {
            worst_a = worst_a.max((x - y).abs());
        }
        if steps % 5 == 0 {
            p.relevance(&mut ws, Rule::Epsilon(1e-6), &mut rel).expect("relevance");
            let h = host.relevance(&o64, 1e-6);
            let max = h.matrix.iter().flatten().fold(0.0f64, |m, r| m.max(r.abs()));
            for (a, row) in h.matrix.iter().enumerate() {
                for (c, r) in row.iter().enumerate() {
                    worst_r = worst_r.max((f64::from(rel.get(a, c)) - r).abs() / max.max(1e-12));
                }
            }
            checked += 1;
        }
        let s = env.step(&a_rt).expect("step");
        steps += 1;
        obs = s.obs;
        if s.terminated || s.truncated {
            break;
        }
    }
    eprintln!("{} {agg:?}: {steps} steps, max |a_rt - a_host| = {worst_a:e}, max relevance difference {worst_r:e} × max|R| over {checked} steps", robot.id());
    assert!(worst_a <= 1e-5, "actions differ by {worst_a}");
    assert!(worst_r <= 1e-4, "relevance differs by {worst_r} × max |R|");
    if robot == Robot::HalfCheetah {
        assert_eq!(steps, 1000, "a full episode");
    }
}

#[test]
fn half_cheetah_runtime_equals_host_model() {
    for agg in [Aggregation::Sum, Aggregation::Mean, Aggregation::Max] {
        runtime_matches_host(Robot::HalfCheetah, agg);
    }
}

#[test]
fn walker2d_runtime_equals_host_model() {
    for agg in [Aggregation::Sum, Aggregation::Mean, Aggregation::Max] {
        runtime_matches_host(Robot::Walker2d, agg);
    }
}

/// Runs one episode driven by either engine from the start `env.reset()` gives for `seed`;
/// returns the states and the return.
fn episode(robot: Robot, seed: u64, runtime: bool) -> (Vec<Vec<f64>>, f64) {
    let (p, host, mut env) = setup(robot, Aggregation::Sum, 11);
    let mut env_seeded = Env::new(robot, seed).expect("env");
    let obs0 = env_seeded.reset();
    let (q, v) = (env_seeded.qpos().to_vec(), env_seeded.qvel().to_vec());
    let mut obs = env.reset_to(&q, &v).expect("state");
    assert_eq!(obs, obs0);
    let mut ws = Box::new(Workspace::new());
    let (mut states, mut ret) = (Vec::new(), 0.0);
    loop {
        let a: Vec<f64> = if runtime {
            p.act(&f32s(&obs), &mut ws).expect("act").iter().map(|&x| f64::from(x)).collect()
        } else {
            host.forward(&obs).action
        };
        let s = env.step(&a).expect("step");
        ret += s.reward;
        states.push(env.qpos().iter().chain(env.qvel()).copied().collect());
        obs = s.obs;
        if s.terminated || s.truncated {
            return (states, ret);
        }
    }
}

#[test]
fn runtime_and_host_driven_episodes_agree() {
    for robot in [Robot::HalfCheetah, Robot::Walker2d] {
        let mut close_steps = Vec::new();
        for seed in 0..5 {
            let (s_rt, r_rt) = episode(robot, seed, true);
            let (s_host, r_host) = episode(robot, seed, false);
            let close = s_rt.iter().zip(&s_host).take_while(|(a, b)| a.iter().zip(b.iter()).all(|(x, y)| (x - y).abs() <= 1e-4)).count();
            close_steps.push(close);
            let rel = (r_rt - r_host).abs() / r_host.abs().max(1.0);
            eprintln!("{} seed {seed}: states within 1e-4 for {close}/{} steps; returns {r_rt:.3} vs {r_host:.3} ({:.3}%)", robot.id(), s_rt.len().min(s_host.len()), 100.0 * rel);
            assert!(close >= 200.min(s_rt.len().min(s_host.len())), "states diverge after {close} steps");
            assert!(rel <= 0.01, "returns differ by {:.2}%", 100.0 * rel);
        }
    }
}
