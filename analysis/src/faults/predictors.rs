//! Every predictor of a fault's cost measured on the nominal steps: one small type each behind
//! [`Predictor`], in the order reports list them ([`standard`]).
//!
//! | name | per component (sensor faults) | per action (actuator faults) |
//! |---|---|---|
//! | `thesis` | the thesis's entity importance | its joint importance |
//! | `abs_mean_relevance` | Σ over actions of mean \|R\| | Σ over components of mean \|R\| |
//! | `abs_of_mean_relevance` | the same of \|mean R\| | the same of \|mean R\| |
//! | `relevance_share_x_mu` | each action's \|R\| row as shares, × mean \|μ\| | the same, per action |
//! | `applied_relevance` | mean \|R\| × the control each part of μ becomes through the tanh | the same |
//! | `gradient_x_input` | \|gradient × input\| of μ (central differences, f64 model) | the same |
//! | `occlusion` | mean ‖a(obs with the component at 0) − a(obs)‖₁ | — |
//! | `mean_abs_mu` | — | mean \|μ\| |
//! | `torque`, `power` | — | mean \|torque\|, mean \|torque · q̇\| |
//!
//! The runtime's own severity is not among them: it is what the reports compare them with.
use crate::Result;
use gnrel_models::RobotGraph;
use gnrel_models::rollout::Transition;
use gnrel_reference::GnPolicy;
use gnrel_runtime::host::{HostAccumulator, HostPolicy, HostRelevance, HostWorkspace};

/// Per-component (sensor) and per-action (actuator) scores of one predictor; a kind the
/// predictor says nothing of is empty.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Scores {
    /// One per component.
    pub sensor: Vec<f64>,
    /// One per action element.
    pub actuator: Vec<f64>,
}

impl Scores {
    /// The scores of faults of `sensor` kind (true) or actuator kind.
    pub fn of_kind(&self, sensor: bool) -> &[f64] {
        if sensor { &self.sensor } else { &self.actuator }
    }
}

/// One nominal step as every predictor sees it.
pub struct NominalStep<'s, 'p> {
    /// The policy that acted.
    pub policy: &'s HostPolicy<'p>,
    /// The f32 observation the runtime acted on.
    pub obs: &'s [f32],
    /// μ of that action.
    pub mu: &'s [f32],
    /// The relevance of every component to it (the blob's ε-rule).
    pub relevance: &'s HostRelevance,
    /// The environment step.
    pub transition: &'s Transition<'s>,
}

/// A predictor of a fault's cost from the nominal steps.
pub trait Predictor {
    /// Its name in `faults.json`.
    fn name(&self) -> &'static str;
    /// Takes in one nominal step.
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()>;
    /// Its scores after the steps (`acc`: the runtime's accumulator over the same steps).
    fn scores(&self, acc: &HostAccumulator) -> Result<Scores>;
}

/// Every standard predictor of `policy` on `graph`, in report order.
pub fn standard(policy: &HostPolicy<'_>, graph: &RobotGraph) -> Vec<Box<dyn Predictor>> {
    let (na, nc) = (graph.actions.len(), graph.components.len());
    let half: Vec<f64> = policy.actions().iter().map(|a| 0.5 * f64::from(a.ctrl[1] - a.ctrl[0])).collect();
    vec![
        Box::new(Thesis),
        Box::new(AbsMeanRelevance(Matrix::new(na, nc))),
        Box::new(AbsOfMeanRelevance(Matrix::new(na, nc))),
        Box::new(RelevanceShareXMu { abs_r: Matrix::new(na, nc), abs_mu: vec![0.0; na] }),
        Box::new(AppliedRelevance { sums: Matrix::new(na, nc), half }),
        Box::new(GradientXInput { sums: Matrix::new(na, nc), model: GnPolicy::from_runtime(policy), components: component_obs(graph) }),
        Box::new(Occlusion { means: Means::new(nc), ws: Box::new(HostWorkspace::new()), components: component_obs(graph) }),
        Box::new(MeanAbsMu(Means::new(na))),
        Box::new(Torque { means: Means::new(na), gear: gears(graph) }),
        Box::new(Power {
            means: Means::new(na),
            gear: gears(graph),
            dof: graph.actions.iter().map(|a| joint_dof(graph, &a.joint)).collect(),
        }),
    ]
}

fn component_obs(graph: &RobotGraph) -> Vec<Vec<usize>> {
    graph.components.iter().map(|c| c.obs.clone()).collect()
}

fn gears(graph: &RobotGraph) -> Vec<f64> {
    graph.actions.iter().map(|a| a.gear).collect()
}

/// The first dof of the joint named `name` (every actuated joint of these robots is a hinge).
fn joint_dof(g: &RobotGraph, name: &str) -> usize {
    g.edges.iter().flat_map(|e| &e.joints).find(|j| j.name == name).map_or(0, |j| j.qvel_adr)
}

/// Sums over steps of an actions × components quantity.
struct Matrix {
    sums: Vec<Vec<f64>>,
    steps: f64,
}

impl Matrix {
    fn new(na: usize, nc: usize) -> Self {
        Matrix { sums: vec![vec![0.0; nc]; na], steps: 0.0 }
    }
    /// Adds `f(a, c)` for every cell, and counts the step.
    fn add(&mut self, f: impl Fn(usize, usize) -> f64) {
        self.steps += 1.0;
        for (a, row) in self.sums.iter_mut().enumerate() {
            for (c, x) in row.iter_mut().enumerate() {
                *x += f(a, c);
            }
        }
    }
    /// The mean over steps.
    fn mean(&self) -> Vec<Vec<f64>> {
        let n = self.steps.max(1.0);
        self.sums.iter().map(|r| r.iter().map(|x| x / n).collect()).collect()
    }
}

/// Column sums (per component) and row sums (per action) of a matrix.
fn margins(m: &[Vec<f64>]) -> Scores {
    let nc = m.first().map_or(0, Vec::len);
    Scores { sensor: (0..nc).map(|c| m.iter().map(|row| row[c]).sum()).collect(), actuator: m.iter().map(|row| row.iter().sum()).collect() }
}

fn relevance(step: &NominalStep<'_, '_>, a: usize, c: usize) -> f64 {
    f64::from(step.relevance.get(a, c))
}

/// The thesis's read-out of the runtime's accumulator (entity and joint importance).
struct Thesis;

impl Predictor for Thesis {
    fn name(&self) -> &'static str {
        "thesis"
    }
    fn observe(&mut self, _: &NominalStep<'_, '_>) -> Result<()> {
        Ok(())
    }
    fn scores(&self, acc: &HostAccumulator) -> Result<Scores> {
        let r = acc.readout()?;
        Ok(Scores {
            sensor: r.entity_importance().iter().map(|&x| f64::from(x)).collect(),
            actuator: r.joint_importance().iter().map(|&x| f64::from(x)).collect(),
        })
    }
}

/// Mean |R| summed over the other axis.
struct AbsMeanRelevance(Matrix);

impl Predictor for AbsMeanRelevance {
    fn name(&self) -> &'static str {
        "abs_mean_relevance"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        self.0.add(|a, c| relevance(step, a, c).abs());
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(margins(&self.0.mean()))
    }
}

/// The thesis read-out without its per-row normalisation: |mean R| summed.
struct AbsOfMeanRelevance(Matrix);

impl Predictor for AbsOfMeanRelevance {
    fn name(&self) -> &'static str {
        "abs_of_mean_relevance"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        self.0.add(|a, c| relevance(step, a, c));
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(margins(&self.0.mean().iter().map(|r| r.iter().map(|x| x.abs()).collect()).collect::<Vec<_>>()))
    }
}

/// Relevance shares: each action's |R| row as shares of its total, weighted by how much that
/// action is used (mean |μ|): a component matters as much as the actions it drives.
struct RelevanceShareXMu {
    abs_r: Matrix,
    abs_mu: Vec<f64>,
}

impl Predictor for RelevanceShareXMu {
    fn name(&self) -> &'static str {
        "relevance_share_x_mu"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        self.abs_r.add(|a, c| relevance(step, a, c).abs());
        for (s, &m) in self.abs_mu.iter_mut().zip(step.mu) {
            *s += f64::from(m).abs();
        }
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        let n = self.abs_r.steps.max(1.0);
        let mu = self.abs_mu.iter().map(|x| x / n);
        let shares: Vec<Vec<f64>> = self
            .abs_r
            .mean()
            .iter()
            .zip(mu)
            .map(|(row, m)| {
                let t: f64 = row.iter().sum::<f64>().max(1e-12);
                row.iter().map(|x| m * x / t).collect()
            })
            .collect();
        Ok(margins(&shares))
    }
}

/// The relevance of the applied control (LRP through the squashing): |R| × h·tanh(μ)/μ, each of
/// μ's parts scaled by the control it becomes (h: half the control range).
struct AppliedRelevance {
    sums: Matrix,
    half: Vec<f64>,
}

impl Predictor for AppliedRelevance {
    fn name(&self) -> &'static str {
        "applied_relevance"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        // h·tanh(μ)/μ → h as μ → 0.
        let squash: Vec<f64> = step
            .mu
            .iter()
            .zip(&self.half)
            .map(|(&m, h)| {
                let m = f64::from(m);
                h * if m.abs() > 1e-9 { m.tanh() / m } else { 1.0 }
            })
            .collect();
        self.sums.add(|a, c| relevance(step, a, c).abs() * squash[a]);
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(margins(&self.sums.mean()))
    }
}

/// Gradient × input of μ, summed over each component's features, by central differences of
/// the f64 reference model.
struct GradientXInput {
    sums: Matrix,
    model: GnPolicy,
    components: Vec<Vec<usize>>,
}

impl Predictor for GradientXInput {
    fn name(&self) -> &'static str {
        "gradient_x_input"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        let x: Vec<f64> = step.obs.iter().map(|&v| f64::from(v)).collect();
        let na = self.sums.sums.len();
        let mut g = vec![vec![0.0; self.components.len()]; na];
        for (c, obs) in self.components.iter().enumerate() {
            for &i in obs {
                let h = 1e-4 * x[i].abs().max(1.0);
                let (mut lo, mut hi) = (x.clone(), x.clone());
                lo[i] -= h;
                hi[i] += h;
                let (ml, mh) = (self.model.forward(&lo).mu, self.model.forward(&hi).mu);
                for a in 0..na {
                    g[a][c] += x[i] * (mh[a] - ml[a]) / (2.0 * h);
                }
            }
        }
        self.sums.add(|a, c| g[a][c].abs());
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(margins(&self.sums.mean()))
    }
}

/// Occlusion sensitivity: the action change when one component's sensors read 0.
struct Occlusion {
    means: Means,
    ws: Box<HostWorkspace>,
    components: Vec<Vec<usize>>,
}

impl Predictor for Occlusion {
    fn name(&self) -> &'static str {
        "occlusion"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        let mut change = Vec::with_capacity(self.components.len());
        for obs in &self.components {
            let mut o = step.obs.to_vec();
            for &i in obs {
                o[i] = 0.0;
            }
            let a2 = step.policy.act(&o, &mut self.ws)?;
            change.push(a2.iter().zip(step.transition.action).map(|(x, y)| (f64::from(*x) - y).abs()).sum::<f64>());
        }
        self.means.add(|c| change[c]);
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(Scores { sensor: self.means.mean(), actuator: vec![] })
    }
}

/// Sums over steps of a per-component or per-action quantity.
struct Means {
    sums: Vec<f64>,
    steps: f64,
}

impl Means {
    fn new(n: usize) -> Self {
        Means { sums: vec![0.0; n], steps: 0.0 }
    }
    /// Adds `f(i)` for every element, and counts the step.
    fn add(&mut self, f: impl Fn(usize) -> f64) {
        self.steps += 1.0;
        for (i, s) in self.sums.iter_mut().enumerate() {
            *s += f(i);
        }
    }
    /// The mean over steps.
    fn mean(&self) -> Vec<f64> {
        let n = self.steps.max(1.0);
        self.sums.iter().map(|x| x / n).collect()
    }
}

/// Mean |μ| per action.
struct MeanAbsMu(Means);

impl Predictor for MeanAbsMu {
    fn name(&self) -> &'static str {
        "mean_abs_mu"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        self.0.add(|a| f64::from(step.mu[a]).abs());
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(Scores { sensor: vec![], actuator: self.0.mean() })
    }
}

/// Mean |torque| per actuator (applied control × gear).
struct Torque {
    means: Means,
    gear: Vec<f64>,
}

impl Predictor for Torque {
    fn name(&self) -> &'static str {
        "torque"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        self.means.add(|a| (step.transition.applied[a] * self.gear[a]).abs());
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(Scores { sensor: vec![], actuator: self.means.mean() })
    }
}

/// Mean |torque · joint velocity| per actuator.
struct Power {
    means: Means,
    gear: Vec<f64>,
    dof: Vec<usize>,
}

impl Predictor for Power {
    fn name(&self) -> &'static str {
        "power"
    }
    fn observe(&mut self, step: &NominalStep<'_, '_>) -> Result<()> {
        let tr = step.transition;
        self.means.add(|a| (tr.applied[a] * self.gear[a] * tr.qvel[self.dof[a]]).abs());
        Ok(())
    }
    fn scores(&self, _: &HostAccumulator) -> Result<Scores> {
        Ok(Scores { sensor: vec![], actuator: self.means.mean() })
    }
}
