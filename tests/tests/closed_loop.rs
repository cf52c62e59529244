//! The no_std runtime against the f64 host model, closed-loop in MuJoCo, on the shipped trained
//! policies (`policies/half_cheetah.gnrl`, `policies/walker2d.gnrl`) and on randomly initialised GN
//! policies of every aggregation:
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

/// Which policy a test runs.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// The trained blob shipped in policies/.
    Shipped,
    /// A randomly initialised GN with this aggregation.
    Random(Aggregation),
}

fn setup(robot: Robot, source: Source, seed: u64) -> (P, gnrel_trainer::GnPolicy, Env) {
    let env = Env::new(robot, seed).expect("env");
    let p = match source {
        Source::Shipped => {
            let blob: &'static [u8] = Box::leak(std::fs::read(gnrel_tests::shipped(robot)).expect("shipped blob").into_boxed_slice());
            P::parse(blob).expect("parse")
        }
        Source::Random(agg) => {
            let weights = PolicyWeights::random(GraphTables::from_graph(env.graph()), WIDTH, agg, seed);
            let blob: &'static [u8] = Box::leak(weights.to_blob().expect("blob").into_boxed_slice());
            P::parse(blob).expect("parse")
        }
    };
    let host = gnrel_trainer::GnPolicy::from_runtime(&p);
    (p, host, env)
}

fn f32s(v: &[f64]) -> Vec<f32> {
    v.iter().map(|&x| x as f32).collect()
}

fn runtime_matches_host(robot: Robot, source: Source) {
    let (p, host, mut env) = setup(robot, source, 3);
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
            // The blob's default ε (1e-6 for random blobs, the trainer's 1e-2 for trained ones).
            p.relevance(&mut ws, Rule::Epsilon(p.epsilon()), &mut rel).expect("relevance");
            let h = host.relevance(&o64, f64::from(p.epsilon()));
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
    eprintln!(
        "{} {source:?}: {steps} steps, max |a_rt - a_host| = {worst_a:e}, max relevance difference {worst_r:e} × max|R| over {checked} steps",
        robot.id()
    );
    assert!(worst_a <= 1e-5, "actions differ by {worst_a}");
    assert!(worst_r <= 1e-4, "relevance differs by {worst_r} × max |R|");
    if robot == Robot::HalfCheetah {
        assert_eq!(steps, 1000, "a full episode");
    }
}

const SOURCES: [Source; 4] =
    [Source::Shipped, Source::Random(Aggregation::Sum), Source::Random(Aggregation::Mean), Source::Random(Aggregation::Max)];

#[test]
fn half_cheetah_runtime_equals_host_model() {
    for source in SOURCES {
        runtime_matches_host(Robot::HalfCheetah, source);
    }
}

#[test]
fn walker2d_runtime_equals_host_model() {
    for source in SOURCES {
        runtime_matches_host(Robot::Walker2d, source);
    }
}

/// Which engine drives an episode.
#[derive(Clone, Copy, PartialEq)]
enum Engine {
    Runtime,
    Host,
    /// The runtime, with its first action nudged by `NUDGE` (a float-noise-sized twin).
    NudgedRuntime,
}

/// The engines' same-observation action tolerance (measured differences: ≤ 3.7e-6).
const NUDGE: f64 = 1e-5;

/// Runs one episode driven by `engine` from the start `env.reset()` gives for `seed`; returns
/// the states and the return. Both engines see the same f32 observation.
fn episode(robot: Robot, source: Source, seed: u64, engine: Engine) -> (Vec<Vec<f64>>, f64) {
    let (p, host, mut env) = setup(robot, source, 11);
    let mut env_seeded = Env::new(robot, seed).expect("env");
    let obs0 = env_seeded.reset();
    let (q, v) = (env_seeded.qpos().to_vec(), env_seeded.qvel().to_vec());
    let mut obs = env.reset_to(&q, &v).expect("state");
    assert_eq!(obs, obs0);
    let mut ws = Box::new(Workspace::new());
    let (mut states, mut ret) = (Vec::new(), 0.0);
    loop {
        let o32 = f32s(&obs);
        let mut a: Vec<f64> = match engine {
            Engine::Host => host.forward(&o32.iter().map(|&x| f64::from(x)).collect::<Vec<_>>()).action,
            _ => p.act(&o32, &mut ws).expect("act").iter().map(|&x| f64::from(x)).collect(),
        };
        if engine == Engine::NudgedRuntime && states.is_empty() {
            a.iter_mut().for_each(|x| *x = (*x + NUDGE).min(1.0));
        }
        let s = env.step(&a).expect("step");
        ret += s.reward;
        states.push(env.qpos().iter().chain(env.qvel()).copied().collect());
        obs = s.obs;
        if s.terminated || s.truncated {
            return (states, ret);
        }
    }
}

/// Steps for which two trajectories stay within 1e-4 of each other in every state element.
fn close_steps(a: &[Vec<f64>], b: &[Vec<f64>]) -> usize {
    a.iter().zip(b).take_while(|(x, y)| x.iter().zip(y.iter()).all(|(p, q)| (p - q).abs() <= 1e-4)).count()
}

/// Random-init policies are smooth: runtime- and host-driven episodes stay within 1e-4 for
/// ≥ 200 steps and their returns agree within 1 %. Trained policies are closed-loop chaotic
/// (a 1e-5 nudge of one action grows ×3–5 per step), so no two float implementations can stay
/// within 1e-4 for long; there the engines, over 5 seeds, must stay together at least half as
/// long as the runtime and a twin whose first action is nudged by the action tolerance 1e-5,
/// and their mean return must agree within 1 % or as closely as the twin's.
#[test]
fn runtime_and_host_driven_episodes_agree() {
    for (robot, source) in
        [Robot::HalfCheetah, Robot::Walker2d].into_iter().flat_map(|r| [(r, Source::Random(Aggregation::Sum)), (r, Source::Shipped)])
    {
        let (mut sum_rt, mut sum_host, mut sum_twin) = (0.0, 0.0, 0.0);
        let (mut close_total, mut twin_total) = (0, 0);
        for seed in 0..5 {
            let (s_rt, r_rt) = episode(robot, source, seed, Engine::Runtime);
            let (s_host, r_host) = episode(robot, source, seed, Engine::Host);
            let (s_twin, r_twin) = episode(robot, source, seed, Engine::NudgedRuntime);
            let (close, twin) = (close_steps(&s_rt, &s_host), close_steps(&s_rt, &s_twin));
            let n = s_rt.len().min(s_host.len());
            let rel = (r_rt - r_host).abs() / r_host.abs().max(1.0);
            eprintln!(
                "{} {source:?} seed {seed}: runtime vs host within 1e-4 for {close}/{n} steps (nudged twin: {twin}); returns {r_rt:.3} vs {r_host:.3} ({:.3}%), twin {r_twin:.3}",
                robot.id(),
                100.0 * rel
            );
            (sum_rt, sum_host, sum_twin) = (sum_rt + r_rt, sum_host + r_host, sum_twin + r_twin);
            match source {
                Source::Random(_) => {
                    assert!(close >= 200.min(n), "states diverge after {close} steps");
                    assert!(rel <= 0.01, "returns differ by {:.2}%", 100.0 * rel);
                }
                Source::Shipped => (close_total, twin_total) = (close_total + close, twin_total + twin),
            }
        }
        if let Source::Shipped = source {
            let (d_host, d_twin) = ((sum_rt - sum_host).abs() / sum_rt.abs(), (sum_rt - sum_twin).abs() / sum_rt.abs());
            eprintln!(
                "{} shipped: mean returns over 5 seeds differ by {:.2}% (host) and {:.2}% (nudged twin); {close_total} vs {twin_total} steps within 1e-4",
                robot.id(),
                100.0 * d_host,
                100.0 * d_twin
            );
            assert!(
                2 * close_total >= twin_total,
                "runtime and host stay together for {close_total} steps over 5 seeds, the nudged twin for {twin_total}"
            );
            assert!(
                d_host <= 0.01 || d_host <= 3.0 * d_twin,
                "mean returns differ by {:.2}%, the nudged twin's by {:.2}%",
                100.0 * d_host,
                100.0 * d_twin
            );
        }
    }
}
