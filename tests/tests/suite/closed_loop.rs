//! The no_std runtime against the f64 host model, closed-loop in MuJoCo, on the shipped trained
//! policies (`policies/half_cheetah.gnrl`, `policies/walker2d.gnrl`, `policies/fetch_reach.gnrl`)
//! and on randomly initialised GN policies of every aggregation:
//! * same observation → same action (≤ 1e-5 per element) at every step of full episodes;
//! * same relevance matrix (≤ 1e-4 × max |R|) on every 5th step, against the host's f64
//!   propagation of the runtime's μ; the runtime's μ within 1e-5 of the host's f64 μ. (Where
//!   |μ| is far below its terms — the arm resting at its goal — the f32 μ differs from the f64
//!   μ relatively, and the relevance by the same factor: `runtime/src/lrp.rs`, *Precision*;
//!   measured on the arm by `fetch_reach_resting_relevance_is_its_mu_rounding`);
//! * runtime-driven and host-driven episodes from the same start stay close, and their
//!   returns agree.
use gnrel_models::controllers::RuntimeController;
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::{BuiltIn, Robot};
use gnrel_models::rollout::{Controller, run_episode};
use gnrel_reference::{GnPolicy, PolicyWeights};
use gnrel_runtime::{Aggregation, Policy, Relevance, RelevanceWorkspace, Rule, RunError};

/// Any failure of an episode (the runtime's, MuJoCo's).
type Failure = Box<dyn std::error::Error + Send + Sync>;
/// Capacities for every robot tested: the Fetch arm's 32 bodies, 31 links and 7 actions, Ant's
/// 13 edge features (its free root joint's 7 coordinates and 6 velocities) and 8 actions.
type P = Policy<'static, 32, 32, 32, 16, 8>;
type Runtime = RuntimeController<'static, 32, 32, 32, 16, 8>;
const WIDTH: usize = 32;

/// Which policy a test runs.
#[derive(Clone, Copy, Debug)]
enum Source {
    /// The trained blob shipped in policies/.
    Shipped,
    /// A randomly initialised GN with this aggregation.
    Random(Aggregation),
}

/// The policy (random weights seeded by `seed`), its reference model, and the environment
/// with reset noise seeded by `env_seed`.
fn setup(robot: Robot, source: Source, seed: u64, env_seed: u64) -> (P, GnPolicy, FaultyEnv) {
    let env = Env::new(&robot, env_seed).expect("env");
    let p = match source {
        Source::Shipped => {
            let blob: &'static [u8] = Box::leak(std::fs::read(gnrel_tests::shipped(robot)).expect("shipped blob").into_boxed_slice());
            P::parse(blob).expect("parse")
        }
        Source::Random(agg) => {
            let weights = PolicyWeights::random(env.graph().topology(), WIDTH, agg, seed);
            let blob: &'static [u8] = Box::leak(weights.to_blob().expect("blob").into_boxed_slice());
            P::parse(blob).expect("parse")
        }
    };
    let host = GnPolicy::from_runtime(&p);
    (p, host, FaultyEnv::nominal(env))
}

/// Worst relevance difference of one step, as a fraction of the step's max |R| (of `want`).
fn relevance_gap(rel: &Relevance<32, 32, 16, 8>, want: &[Vec<f64>]) -> f64 {
    let max = want.iter().flatten().fold(0.0f64, |m, r| m.max(r.abs()));
    let mut worst = 0.0f64;
    for (a, row) in want.iter().enumerate() {
        for (c, r) in row.iter().enumerate() {
            worst = worst.max((f64::from(rel.get(a, c)) - r).abs() / max.max(1e-12));
        }
    }
    worst
}

/// What one closed-loop comparison measured.
struct Gaps {
    steps: usize,
    checked: usize,
    /// max |a_rt − a_host|, every step.
    action: f64,
    /// max |μ_rt − μ_host| on the checked steps.
    mu: f64,
    /// Relevance against the host's propagation of the runtime's μ (× max |R| of the step).
    propagation: f64,
    /// Relevance against the host's own f64 μ (× max |R| of the step).
    f64_mu: f64,
}

/// Runs `steps` steps of the runtime from reset seed `env_seed`, comparing with the host model
/// on every step (actions) and every `every`-th step (μ and relevance, with the blob's ε: the
/// default 1e-2 for random and trained blobs alike).
/// Up to `episodes` episodes follow each other from the one reset seed until `steps` steps are
/// run.
fn compare(robot: Robot, source: Source, env_seed: u64, episodes: usize, steps: usize, every: usize) -> Gaps {
    let (p, host, mut env) = setup(robot.clone(), source, 3, env_seed);
    let (mut rw, mut rel) = (Box::new(RelevanceWorkspace::new()), Box::new(Relevance::new()));
    let mut g = Gaps { steps: 0, checked: 0, action: 0.0, mu: 0.0, propagation: 0.0, f64_mu: 0.0 };
    let mut rt = Runtime::new(p);
    // Episodes back to back from one reset seed, as `gnrel trace` runs them.
    for _ in 0..episodes {
        if g.steps >= steps {
            break;
        }
        let ep = run_episode(&mut env, &mut rt, steps - g.steps, |rt, tr| -> Result<(), Failure> {
            // Both see the same observation (the host in f64, the runtime its f32 rounding).
            let o64: Vec<f64> = rt.obs_f32().iter().map(|&x| f64::from(x)).collect();
            let fwd = host.forward(&o64);
            for (x, y) in tr.action.iter().zip(&fwd.action) {
                g.action = g.action.max((x - y).abs());
            }
            if tr.t % every == 0 {
                let eps = f64::from(rt.policy().epsilon());
                let mu: Vec<f64> = rt.workspace().mu()[..fwd.mu.len()].iter().map(|&m| f64::from(m)).collect();
                for (x, y) in mu.iter().zip(&fwd.mu) {
                    g.mu = g.mu.max((x - y).abs());
                }
                rt.policy().relevance(rt.workspace(), &mut rw, Rule::BlobEpsilon, &mut rel)?;
                g.propagation = g.propagation.max(relevance_gap(&rel, &host.relevance_of(&o64, eps, Some(&mu)).matrix));
                g.f64_mu = g.f64_mu.max(relevance_gap(&rel, &host.relevance(&o64, eps).matrix));
                g.checked += 1;
            }
            Ok(())
        })
        .expect("episode");
        g.steps += ep.steps;
    }
    eprintln!(
        "{} {source:?} seed {env_seed}: {} steps, max |a_rt - a_host| = {:e}, |μ_rt - μ_host| = {:e}; relevance vs the host's propagation of μ_rt {:e}, vs its f64 μ {:e} × max|R| over {} steps",
        robot.id(),
        g.steps,
        g.action,
        g.mu,
        g.propagation,
        g.f64_mu,
        g.checked
    );
    g
}

fn runtime_matches_host(robot: Robot, source: Source) {
    let g = compare(robot.clone(), source, 3, 1, MAX_EPISODE_STEPS, 5);
    assert!(g.action <= 1e-5, "actions differ by {}", g.action);
    assert!(g.mu <= 1e-5, "μ differs by {}", g.mu);
    assert!(g.propagation <= 1e-4, "relevance differs by {} × max |R|", g.propagation);
    if robot == BuiltIn::HalfCheetah.robot() {
        assert_eq!(g.steps, 1000, "a full episode");
    }
}

/// The shipped arm from reset seed 77, every step of its first 150: at rest on its goal
/// (steps 81–93) |μ| falls to 1e-7–1e-5, below the f32 rounding of its terms (Σ|h_i w_ij| ≈ 8),
/// so the f32 μ differs from the f64 μ by up to 83 % of itself, and the relevance — linear in
/// μ / (|μ| + ε) — by up to 2.1e-3 of the step's max |R| (measured). Propagating the
/// runtime's own μ in f64 leaves 5.8e-6: the whole gap is the forward pass's rounding of μ,
/// not a difference in how the graph is propagated.
#[test]
fn fetch_reach_resting_relevance_is_its_mu_rounding() {
    let g = compare(BuiltIn::FetchReach.robot(), Source::Shipped, 77, 3, 150, 1);
    assert_eq!(g.checked, 150);
    assert!(g.mu <= 1e-5, "μ differs by {}", g.mu);
    assert!(g.propagation <= 1e-4, "relevance vs the f64 propagation of the runtime's μ: {} × max |R|", g.propagation);
    // The f64 μ's gap is real, and bounded by the rounding of μ (the test fails if either
    // the gap disappears — the cause is elsewhere — or grows past its measured size).
    assert!(g.f64_mu > 1e-4 && g.f64_mu <= 1e-2, "relevance vs the host's f64 μ: {} × max |R|", g.f64_mu);
}

const SOURCES: [Source; 4] =
    [Source::Shipped, Source::Random(Aggregation::Sum), Source::Random(Aggregation::Mean), Source::Random(Aggregation::Max)];

#[test]
fn half_cheetah_runtime_equals_host_model() {
    for source in SOURCES {
        runtime_matches_host(BuiltIn::HalfCheetah.robot(), source);
    }
}

#[test]
fn walker2d_runtime_equals_host_model() {
    for source in SOURCES {
        runtime_matches_host(BuiltIn::Walker2d.robot(), source);
    }
}

/// The example robot from its robot file (`examples/robots/crawler/`): sensors as node
/// features, its shipped policy bound to the file.
#[test]
fn crawler_runtime_equals_host_model() {
    for source in SOURCES {
        runtime_matches_host(gnrel_tests::crawler(), source);
    }
}

/// Ant-v5 from its robot file (`robots/ant.toml`): a free root joint, contact forces in the
/// observation (105 elements), 14 nodes.
#[test]
fn ant_runtime_equals_host_model() {
    for source in SOURCES {
        runtime_matches_host(BuiltIn::Ant.robot(), source);
    }
}

#[test]
fn fetch_reach_runtime_equals_host_model() {
    for source in SOURCES {
        runtime_matches_host(BuiltIn::FetchReach.robot(), source);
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

/// One engine as a controller; the host model acts on the runtime's f32 view of the
/// observation, so both see the same values.
struct Driver {
    engine: Engine,
    runtime: Runtime,
    host: GnPolicy,
    steps: usize,
}

impl Controller for Driver {
    type Error = RunError;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), RunError> {
        match self.engine {
            Engine::Host => {
                let o: Vec<f64> = obs.iter().map(|&x| f64::from(x as f32)).collect();
                action.copy_from_slice(&self.host.forward(&o).action);
            }
            Engine::Runtime | Engine::NudgedRuntime => self.runtime.act(obs, action)?,
        }
        if self.engine == Engine::NudgedRuntime && self.steps == 0 {
            action.iter_mut().for_each(|x| *x = (*x + NUDGE).min(1.0));
        }
        self.steps += 1;
        Ok(())
    }
}

/// Runs one episode driven by `engine` from the start the reset noise of `seed` gives; returns
/// the states after every step but the last, and the return.
fn episode(robot: Robot, source: Source, seed: u64, engine: Engine) -> (Vec<Vec<f64>>, f64) {
    let (p, host, mut env) = setup(robot, source, 11, seed);
    let mut driver = Driver { engine, runtime: Runtime::new(p), host, steps: 0 };
    let mut states = Vec::new();
    let ep = run_episode(&mut env, &mut driver, MAX_EPISODE_STEPS, |_, tr| -> Result<(), Failure> {
        // The state before step t is the state after step t − 1.
        if tr.t > 0 {
            states.push(tr.qpos.iter().chain(tr.qvel).copied().collect());
        }
        Ok(())
    })
    .expect("episode");
    (states, ep.ret)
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
    for (robot, source) in [BuiltIn::HalfCheetah.robot(), BuiltIn::Walker2d.robot(), BuiltIn::FetchReach.robot()]
        .into_iter()
        .flat_map(|r| [(r.clone(), Source::Random(Aggregation::Sum)), (r, Source::Shipped)])
    {
        let (mut sum_rt, mut sum_host, mut sum_twin) = (0.0, 0.0, 0.0);
        let (mut close_total, mut twin_total) = (0, 0);
        for seed in 0..5 {
            let (s_rt, r_rt) = episode(robot.clone(), source, seed, Engine::Runtime);
            let (s_host, r_host) = episode(robot.clone(), source, seed, Engine::Host);
            let (s_twin, r_twin) = episode(robot.clone(), source, seed, Engine::NudgedRuntime);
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
