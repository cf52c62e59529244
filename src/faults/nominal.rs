//! The nominal (fault-free) episodes: returns, the runtime's accumulated relevance and
//! severity, and, on the same steps, every candidate read-out and baseline a fault's cost could
//! be predicted from.
use super::critic::Steps;
use anyhow::Result;
use gnrel_models::RobotGraph;
use gnrel_models::controllers::{HostAccumulator, HostPolicy, HostRelevance, HostRelevanceWorkspace, HostRuntime, HostWorkspace};
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_models::rollout::{Moments, run_episode};
use gnrel_reference::GnPolicy;
use gnrel_runtime::Rule;

/// Per-component (sensor) and per-action (actuator) scores of one predictor.
#[derive(Clone, Debug, Default)]
pub struct Scores {
    /// One per component.
    pub sensor: Vec<f64>,
    /// One per action element.
    pub actuator: Vec<f64>,
}

/// What the nominal episodes measured.
pub struct Nominal {
    /// Episode returns (episode k: reset seed `seed + k`).
    pub returns: Vec<f64>,
    /// Share of the episodes that end at the goal (goal-conditioned tasks).
    pub success_rate: Option<f64>,
    /// The runtime's accumulator over every step.
    pub acc: HostAccumulator,
    /// Each observation feature's spread (unit of noisy and biased sensors).
    pub spread: Vec<f64>,
    /// Every predictor, by name (relevance read-outs first, then baselines).
    pub predictors: Vec<(&'static str, Scores)>,
    /// With `record_steps`: every nominal step, for the critics' counterfactuals (`--critic`).
    pub steps: Option<Steps>,
}

/// Sums over steps of the per-step quantities the predictors are built from.
struct Sums {
    steps: f64,
    /// Σ_t |R_t[a][c]|.
    abs_r: Vec<Vec<f64>>,
    /// Σ_t R_t[a][c] (the thesis read-out's mean, before |·|).
    signed_r: Vec<Vec<f64>>,
    /// Σ_t |R_t[a][c]| · |h_a·tanh(μ_a) / μ_a|: the relevance of the applied control (LRP
    /// through the squashing: each of μ_a's parts scaled by the control it becomes).
    applied_r: Vec<Vec<f64>>,
    /// Σ_t |G_t[a][c]|, gradient × input of μ summed over each component's features.
    abs_g: Vec<Vec<f64>>,
    /// Σ_t ‖a(obs with c occluded) − a(obs)‖₁.
    occlusion: Vec<f64>,
    /// Σ_t |μ_a|.
    abs_mu: Vec<f64>,
    /// Σ_t |torque_a| and Σ_t |torque_a · q̇_a|.
    torque: Vec<f64>,
    power: Vec<f64>,
}

/// Runs `episodes` nominal episodes of `policy` on the runtime and measures every predictor;
/// `record_steps` keeps every step for the critics (`Nominal::steps`).
pub fn measure(
    policy: &HostPolicy<'_>,
    robot: Robot,
    episodes: usize,
    seed: u64,
    record_steps: bool,
    progress: &dyn Fn(),
) -> Result<Nominal> {
    let graph = RobotGraph::for_robot(robot)?;
    let (na, nc) = (graph.actions.len(), graph.components.len());
    let host = GnPolicy::from_runtime(policy);
    let dof: Vec<usize> = graph.actions.iter().map(|a| joint_dof(&graph, &a.joint)).collect();
    let half: Vec<f64> = policy.actions().iter().map(|a| 0.5 * f64::from(a.ctrl[1] - a.ctrl[0])).collect();
    let gear: Vec<f64> = graph.actions.iter().map(|a| a.gear).collect();
    let zero = || vec![vec![0.0; nc]; na];
    let mut s = Sums {
        steps: 0.0,
        abs_r: zero(),
        signed_r: zero(),
        applied_r: zero(),
        abs_g: zero(),
        occlusion: vec![0.0; nc],
        abs_mu: vec![0.0; na],
        torque: vec![0.0; na],
        power: vec![0.0; na],
    };
    let (mut rw, mut rel, mut acc) =
        (Box::new(HostRelevanceWorkspace::new()), Box::new(HostRelevance::new()), Box::new(HostAccumulator::new()));
    let mut ws2 = Box::new(HostWorkspace::new());
    let mut moments = Moments::default();
    let mut env = FaultyEnv::new(Env::new(robot, seed)?, None);
    let mut ctl = HostRuntime::new(policy.clone());
    let mut returns = Vec::with_capacity(episodes);
    let mut steps = record_steps.then(Steps::default);
    for k in 0..episodes {
        env.reseed(seed + k as u64);
        let ep = run_episode(&mut env, &mut ctl, MAX_EPISODE_STEPS, |rt, tr| -> Result<()> {
            let p = rt.policy();
            p.relevance(rt.workspace(), &mut rw, Rule::BlobEpsilon, &mut rel)?;
            acc.add(&rel);
            moments.add(tr.obs);
            s.steps += 1.0;
            let mu = rt.workspace().mu();
            for a in 0..na {
                let m = f64::from(mu[a]);
                s.abs_mu[a] += m.abs();
                // h·tanh(μ)/μ → h as μ → 0.
                let squash = half[a] * if m.abs() > 1e-9 { m.tanh() / m } else { 1.0 };
                for c in 0..nc {
                    let r = f64::from(rel.get(a, c));
                    s.abs_r[a][c] += r.abs();
                    s.signed_r[a][c] += r;
                    s.applied_r[a][c] += r.abs() * squash;
                }
                s.torque[a] += (tr.applied[a] * gear[a]).abs();
                s.power[a] += (tr.applied[a] * gear[a] * tr.qvel[dof[a]]).abs();
            }
            if let Some(steps) = steps.as_mut() {
                steps.push(tr.t, tr.obs, tr.action, tr.applied);
            }
            // Occlusion sensitivity: the action change when one component's sensors read 0.
            let obs = rt.obs_f32().to_vec();
            for (c, comp) in graph.components.iter().enumerate() {
                let mut o = obs.clone();
                for &i in &comp.obs {
                    o[i] = 0.0;
                }
                let a2 = p.act(&o, &mut ws2)?;
                s.occlusion[c] += a2.iter().zip(tr.action).map(|(x, y)| (f64::from(*x) - y).abs()).sum::<f64>();
            }
            // Gradient × input of μ by central differences of the f64 reference model.
            let x: Vec<f64> = obs.iter().map(|&v| f64::from(v)).collect();
            for (c, comp) in graph.components.iter().enumerate() {
                let mut g = vec![0.0; na];
                for &i in &comp.obs {
                    let h = 1e-4 * x[i].abs().max(1.0);
                    let (mut lo, mut hi) = (x.clone(), x.clone());
                    lo[i] -= h;
                    hi[i] += h;
                    let (ml, mh) = (host.forward(&lo).mu, host.forward(&hi).mu);
                    for a in 0..na {
                        g[a] += x[i] * (mh[a] - ml[a]) / (2.0 * h);
                    }
                }
                for a in 0..na {
                    s.abs_g[a][c] += g[a].abs();
                }
            }
            Ok(())
        })?;
        let success = ep.success;
        returns.push((ep.into_return()?, success));
        progress();
    }
    let predictors = predictors(&s, &acc)?;
    let success_rate = crate::cli::shared::success_rate(&returns);
    Ok(Nominal { returns: returns.into_iter().map(|e| e.0).collect(), success_rate, acc: *acc, spread: moments.std(), predictors, steps })
}

/// The first dof of the joint named `name` (every actuated joint of these robots is a hinge).
fn joint_dof(g: &RobotGraph, name: &str) -> usize {
    g.edges.iter().flat_map(|e| &e.joints).find(|j| j.name == name).map_or(0, |j| j.qvel_adr)
}

/// Row sums (per action) and column sums (per component) of a matrix.
fn margins(m: &[Vec<f64>]) -> Scores {
    let nc = m.first().map_or(0, Vec::len);
    Scores { sensor: (0..nc).map(|c| m.iter().map(|row| row[c]).sum()).collect(), actuator: m.iter().map(|row| row.iter().sum()).collect() }
}

fn predictors(s: &Sums, acc: &HostAccumulator) -> Result<Vec<(&'static str, Scores)>> {
    let n = s.steps.max(1.0);
    let mean = |m: &[Vec<f64>]| -> Vec<Vec<f64>> { m.iter().map(|r| r.iter().map(|x| x / n).collect()).collect() };
    let readout = acc.readout()?;
    let thesis = Scores {
        sensor: readout.entity_importance().iter().map(|&x| f64::from(x)).collect(),
        actuator: readout.joint_importance().iter().map(|&x| f64::from(x)).collect(),
    };
    let abs_r = mean(&s.abs_r);
    // The thesis read-out without its per-row normalisation: |mean R| summed.
    let signed = mean(&s.signed_r);
    let abs_of_mean = margins(&signed.iter().map(|r| r.iter().map(|x| x.abs()).collect()).collect::<Vec<_>>());
    // Relevance shares: each action's |R| row as shares of its total, then weighted by how much
    // that action is used (mean |μ|): a component matters as much as the actions it drives.
    let mu: Vec<f64> = s.abs_mu.iter().map(|x| x / n).collect();
    let shares_weighted: Vec<Vec<f64>> = abs_r
        .iter()
        .zip(&mu)
        .map(|(row, m)| {
            let t: f64 = row.iter().sum::<f64>().max(1e-12);
            row.iter().map(|x| m * x / t).collect()
        })
        .collect();
    let per = |v: &[f64]| v.iter().map(|x| x / n).collect::<Vec<f64>>();
    let torque = per(&s.torque);
    let power = per(&s.power);
    let g = margins(&mean(&s.abs_g));
    Ok(vec![
        ("thesis", thesis),
        ("abs_mean_relevance", margins(&abs_r)),
        ("abs_of_mean_relevance", abs_of_mean),
        ("relevance_share_x_mu", margins(&shares_weighted)),
        ("applied_relevance", margins(&mean(&s.applied_r))),
        ("gradient_x_input", g),
        ("occlusion", Scores { sensor: per(&s.occlusion), actuator: vec![] }),
        ("mean_abs_mu", Scores { sensor: vec![], actuator: mu.clone() }),
        ("torque", Scores { sensor: vec![], actuator: torque }),
        ("power", Scores { sensor: vec![], actuator: power }),
    ])
}
