//! The reference model of a GN policy, in f64, with plain `Vec` storage and straightforward
//! loops: the host model the runtime is checked against (same architecture as `gnrel_runtime`'s
//! forward pass and blob: see `runtime/src/forward.rs` and `runtime/src/blob.rs`).
//!
//! Weights follow the blob's layout: per layer a `rows × cols` matrix with one row per input
//! (`w[i * cols + j]` from input `i` to output `j`), then `bias_rows × cols` biases.

use crate::weights::PolicyWeights;
use gnrel_runtime::Aggregation;
use gnrel_runtime::blob::layer;

/// A GN policy in f64, built only from a [`PolicyWeights`] ([`GnPolicy::new`]) or a parsed blob:
/// its fields are private index tables derived once from the weights' [`crate::Topology`] (the
/// one description of the graph), widened for the model's loops, not a second description.
#[derive(Clone, Debug)]
pub struct GnPolicy {
    /// Number of nodes.
    nodes: usize,
    /// Sender and receiver node of each edge.
    edges: Vec<(usize, usize)>,
    /// Input features per edge.
    edge_in: usize,
    /// Input features per node.
    node_in: usize,
    /// Hidden width.
    width: usize,
    /// Action elements.
    actions: usize,
    /// Input slot of each observation element (edge slots first, then node slots).
    obs_slot: Vec<usize>,
    /// Component of each observation element.
    obs_component: Vec<usize>,
    /// Number of components.
    components: usize,
    /// Control range of each action element.
    ctrl: Vec<[f64; 2]>,
    /// Aggregation.
    aggregation: Aggregation,
    /// The eight layers, indexed by [`layer`].
    layers: [Vec<f64>; layer::COUNT],
}

/// One layer's output for every item, with its inputs kept for the backward pass.
#[derive(Clone, Debug, Default)]
struct LayerTrace {
    inputs: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
}

/// The activations of one forward pass.
#[derive(Clone, Debug)]
pub struct Forward {
    /// Pre-tanh mean μ.
    pub mu: Vec<f64>,
    /// log σ.
    pub log_std: Vec<f64>,
    /// Squashed, scaled action.
    pub action: Vec<f64>,
    traces: Vec<LayerTrace>,
    e1: Vec<Vec<f64>>,
    v1: Vec<Vec<f64>>,
    e2: Vec<Vec<f64>>,
    v2: Vec<Vec<f64>>,
    agg: Vec<Vec<Vec<f64>>>,
}

/// The host model's relevance for one observation.
#[derive(Clone, Debug)]
pub struct HostRelevance {
    /// `R[action][component]`.
    pub matrix: Vec<Vec<f64>>,
    /// Relevance of each observation element, per action.
    pub obs: Vec<Vec<f64>>,
    /// Absorbed by biases and the stabiliser, per action.
    pub absorbed: Vec<f64>,
}

impl GnPolicy {
    /// The reference model of `weights`: the same topology, maps and control ranges, and the
    /// weights widened to f64.
    pub fn new(weights: &PolicyWeights) -> Self {
        let t = &weights.topology;
        GnPolicy {
            nodes: t.nodes,
            edges: t.edge_pairs(),
            edge_in: t.edge_in,
            node_in: t.node_in,
            width: weights.width,
            actions: t.actions.len(),
            obs_slot: t.obs_slot.iter().map(|&s| usize::from(s)).collect(),
            obs_component: t.obs_component.iter().map(|&c| usize::from(c)).collect(),
            components: t.components.len(),
            ctrl: t.actions.iter().map(|a| a.ctrl.map(f64::from)).collect(),
            aggregation: weights.aggregation,
            layers: std::array::from_fn(|l| weights.layers[l].iter().map(|&x| f64::from(x)).collect()),
        }
    }

    /// The reference model of a blob parsed by the runtime.
    pub fn from_runtime<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize>(
        p: &gnrel_runtime::Policy<'_, N, E, W, F, A>,
    ) -> Self {
        Self::new(&PolicyWeights::from_policy(p))
    }

    /// `[rows, cols, bias_rows]` per layer.
    pub fn shapes(&self) -> [[usize; 3]; layer::COUNT] {
        let (w, e, n, a) = (self.width, self.edges.len(), self.nodes, self.actions);
        [
            [self.edge_in, w, e],
            [2 * w + self.node_in, w, n],
            [2 * w, w, 1],
            [w, w, e],
            [3 * w, w, n],
            [3 * w, w, 1],
            [3 * w, a, 1],
            [3 * w, a, 1],
        ]
    }

    fn linear(&self, l: usize, item: usize, x: &[f64]) -> Vec<f64> {
        let [r, c, _] = self.shapes()[l];
        let p = &self.layers[l];
        (0..c).map(|j| p[r * c + item * c + j] + x.iter().enumerate().map(|(i, xi)| xi * p[i * c + j]).sum::<f64>()).collect()
    }

    fn aggregate(&self, rows: &[&Vec<f64>]) -> Vec<f64> {
        let mut out = vec![0.0; self.width];
        for (j, o) in out.iter_mut().enumerate() {
            *o = match self.aggregation {
                Aggregation::Sum => rows.iter().map(|r| r[j]).sum(),
                Aggregation::Mean if rows.is_empty() => 0.0,
                Aggregation::Mean => rows.iter().map(|r| r[j]).sum::<f64>() / rows.len() as f64,
                Aggregation::Max => rows.iter().map(|r| r[j]).fold(0.0, f64::max),
            };
        }
        out
    }

    fn scatter(&self, obs: &[f64]) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let ne = self.edges.len();
        let mut xe = vec![vec![0.0; self.edge_in]; ne];
        let mut xv = vec![vec![0.0; self.node_in]; self.nodes];
        for (&s, &x) in self.obs_slot.iter().zip(obs) {
            if s < ne * self.edge_in {
                xe[s / self.edge_in][s % self.edge_in] = x;
            } else {
                let s = s - ne * self.edge_in;
                xv[s / self.node_in][s % self.node_in] = x;
            }
        }
        (xe, xv)
    }

    /// The forward pass for one observation.
    pub fn forward(&self, obs: &[f64]) -> Forward {
        let relu = |v: Vec<f64>| v.into_iter().map(|x| x.max(0.0)).collect::<Vec<f64>>();
        let cat = |parts: &[&[f64]]| parts.iter().flat_map(|p| p.iter().copied()).collect::<Vec<f64>>();
        let (xe, xv) = self.scatter(obs);
        let mut traces = Vec::new();
        let mut agg = Vec::new();
        let ne = self.edges.len();
        let block = |le: usize,
                     ln: usize,
                     lg: usize,
                     ein: &[Vec<f64>],
                     vin: &[Vec<f64>],
                     uin: &[f64],
                     traces: &mut Vec<LayerTrace>,
                     agg: &mut Vec<Vec<Vec<f64>>>| {
            let mut t = LayerTrace::default();
            let e: Vec<Vec<f64>> = (0..ne)
                .map(|k| {
                    let z = self.linear(le, k, &ein[k]);
                    t.inputs.push(ein[k].clone());
                    t.z.push(z.clone());
                    relu(z)
                })
                .collect();
            traces.push(t);
            let mut t = LayerTrace::default();
            let mut node_aggs = Vec::new();
            let v: Vec<Vec<f64>> = (0..self.nodes)
                .map(|i| {
                    let inc: Vec<&Vec<f64>> = self.edges.iter().enumerate().filter(|(_, (_, r))| *r == i).map(|(k, _)| &e[k]).collect();
                    let out: Vec<&Vec<f64>> = self.edges.iter().enumerate().filter(|(_, (s, _))| *s == i).map(|(k, _)| &e[k]).collect();
                    let (ai, ao) = (self.aggregate(&inc), self.aggregate(&out));
                    let x = cat(&[&ai, &ao, &vin[i]]);
                    node_aggs.push(ai);
                    node_aggs.push(ao);
                    let z = self.linear(ln, i, &x);
                    t.inputs.push(x);
                    t.z.push(z.clone());
                    relu(z)
                })
                .collect();
            traces.push(t);
            let ge = self.aggregate(&e.iter().collect::<Vec<_>>());
            let gv = self.aggregate(&v.iter().collect::<Vec<_>>());
            let x = cat(&[&ge, &gv, uin]);
            let z = self.linear(lg, 0, &x);
            traces.push(LayerTrace { inputs: vec![x], z: vec![z.clone()] });
            agg.push(node_aggs);
            agg.push(vec![ge, gv]);
            (e, v, relu(z))
        };
        let (e1, v1, u1) = block(layer::EDGE1, layer::NODE1, layer::GLOBAL1, &xe, &xv, &[], &mut traces, &mut agg);
        let (e2, v2, u2) = block(layer::EDGE2, layer::NODE2, layer::GLOBAL2, &e1, &v1, &u1, &mut traces, &mut agg);
        let head_in = cat(&[&agg[3][0], &agg[3][1], &u2]);
        let mu = self.linear(layer::MEAN, 0, &head_in);
        let log_std = self.linear(layer::LOG_STD, 0, &head_in);
        traces.push(LayerTrace { inputs: vec![head_in], z: vec![mu.clone()] });
        let action = mu.iter().zip(&self.ctrl).map(|(m, [lo, hi])| 0.5 * (lo + hi) + 0.5 * (hi - lo) * m.tanh()).collect();
        Forward { mu, log_std, action, traces, e1, v1, e2, v2, agg }
    }

    /// The smallest pre-activation of an active ReLU unit in a forward pass (∞ when none is
    /// active): how close the input is to a kink in unit space. ε-LRP with ε > 0 absorbs a
    /// share ≈ ε / z of the relevance through a unit, and f32 resolves z only to its rounding,
    /// so the ε → 0 identity with gradient × input is tested where this is well above both.
    pub fn smallest_active_preactivation(&self, f: &Forward) -> f64 {
        f.traces[..layer::MEAN].iter().flat_map(|t| t.z.iter().flatten()).filter(|&&z| z > 0.0).fold(f64::INFINITY, |m, &z| m.min(z))
    }

    /// The activation pattern of a forward pass: the sign of every ReLU unit's
    /// pre-activation and, with max aggregation, which member attains each maximum. Inputs with
    /// the same pattern lie in one linear region of the network, where ε-LRP with ε → 0 equals
    /// gradient × input (the runtime's property tests use this to discard finite differences
    /// that cross a kink).
    pub fn pattern(&self, f: &Forward) -> Vec<bool> {
        let mut p: Vec<bool> = f.traces[..layer::MEAN].iter().flat_map(|t| t.z.iter().flatten().map(|&z| z > 0.0)).collect();
        if self.aggregation != Aggregation::Max {
            return p;
        }
        let mut winners = |members: &[&Vec<f64>], value: &[f64]| {
            for (j, &v) in value.iter().enumerate() {
                let at = members.iter().position(|m| v > 0.0 && m[j] == v);
                p.extend((0..members.len()).map(|k| Some(k) == at));
            }
        };
        for (b, (e, v)) in [(&f.e1, &f.v1), (&f.e2, &f.v2)].into_iter().enumerate() {
            for i in 0..self.nodes {
                let inc: Vec<&Vec<f64>> = self.edges.iter().zip(e).filter(|((_, r), _)| *r == i).map(|(_, x)| x).collect();
                let out: Vec<&Vec<f64>> = self.edges.iter().zip(e).filter(|((s, _), _)| *s == i).map(|(_, x)| x).collect();
                winners(&inc, &f.agg[2 * b][2 * i]);
                winners(&out, &f.agg[2 * b][2 * i + 1]);
            }
            winners(&e.iter().collect::<Vec<_>>(), &f.agg[2 * b + 1][0]);
            winners(&v.iter().collect::<Vec<_>>(), &f.agg[2 * b + 1][1]);
        }
        p
    }

    /// ε-rule LRP of every action's μ, by explicit relevance messages: each layer hands each
    /// input `x_i w_ij / (z_j + ε·sign z_j) · R_j`; aggregations split in proportion (max: to
    /// the first maximal member). Computed per action, independently of the runtime's batched
    /// formulation.
    pub fn relevance(&self, obs: &[f64], eps: f64) -> HostRelevance {
        self.relevance_of(obs, eps, None)
    }

    /// [`GnPolicy::relevance`] with each action's μ replaced by `mu` (when given, one per
    /// action; another length is ignored), as seed and in the mean head's ε-denominator, everything below in f64: the f64
    /// propagation of the μ another engine computed. In a step whose |μ| is far below the
    /// magnitude of its terms, the runtime's f32 μ differs from the f64 μ by its rounding, and
    /// the relevance, which scales with μ / (|μ| + ε) there, by the same factor
    /// (`runtime/src/lrp.rs`, *Precision*).
    pub fn relevance_of(&self, obs: &[f64], eps: f64, mu: Option<&[f64]>) -> HostRelevance {
        let mut f = self.forward(obs);
        if let Some(mu) = mu.filter(|m| m.len() == self.actions) {
            f.mu = mu.to_vec();
            f.traces[layer::MEAN].z[0] = mu.to_vec();
        }
        let (ne, nn, w) = (self.edges.len(), self.nodes, self.width);
        let mut matrix = vec![vec![0.0; self.components]; self.actions];
        let mut per_obs = vec![vec![0.0; obs.len()]; self.actions];
        let mut absorbed = vec![0.0; self.actions];
        let shapes = self.shapes();
        for a in 0..self.actions {
            let mut ab = 0.0;
            // Distributes output relevance `r` of layer `l`, item `item`, to its inputs.
            let mut lin = |l: usize, t: &LayerTrace, item: usize, r: &[f64]| -> Vec<f64> {
                let [rows, cols, _] = shapes[l];
                let (x, z) = (&t.inputs[item], &t.z[item]);
                let mut out = vec![0.0; rows];
                for j in 0..cols {
                    if r[j] == 0.0 {
                        continue;
                    }
                    let den = z[j] + eps * if z[j] < 0.0 { -1.0 } else { 1.0 };
                    let mut given = 0.0;
                    for i in 0..rows {
                        let share = x[i] * self.layers[l][i * cols + j] / den * r[j];
                        out[i] += share;
                        given += share;
                    }
                    ab += r[j] - given;
                }
                out
            };
            let split = |rel: &[f64], value: &[f64], members: &[&Vec<f64>], dst: &mut [Vec<f64>], idx: &[usize]| {
                for j in 0..w {
                    if rel[j] == 0.0 || value[j] == 0.0 {
                        continue;
                    }
                    match self.aggregation {
                        Aggregation::Max => {
                            if let Some(p) = members.iter().position(|m| m[j] == value[j]) {
                                dst[idx[p]][j] += rel[j];
                            }
                        }
                        _ => {
                            let total: f64 = members.iter().map(|m| m[j]).sum();
                            for (p, m) in members.iter().enumerate() {
                                dst[idx[p]][j] += m[j] / total * rel[j];
                            }
                        }
                    }
                }
            };
            let tr = &f.traces;
            let mut seed = vec![0.0; self.actions];
            seed[a] = f.mu[a];
            let rh = lin(layer::MEAN, &tr[layer::MEAN], 0, &seed);
            let (mut re2, mut rv2) = (vec![vec![0.0; w]; ne], vec![vec![0.0; w]; nn]);
            let all_e: Vec<usize> = (0..ne).collect();
            let all_v: Vec<usize> = (0..nn).collect();
            split(&rh[..w], &f.agg[3][0], &f.e2.iter().collect::<Vec<_>>(), &mut re2, &all_e);
            split(&rh[w..2 * w], &f.agg[3][1], &f.v2.iter().collect::<Vec<_>>(), &mut rv2, &all_v);
            let r_u2 = rh[2 * w..].to_vec();
            let rg2 = lin(layer::GLOBAL2, &tr[layer::GLOBAL2], 0, &r_u2);
            split(&rg2[..w], &f.agg[3][0], &f.e2.iter().collect::<Vec<_>>(), &mut re2, &all_e);
            split(&rg2[w..2 * w], &f.agg[3][1], &f.v2.iter().collect::<Vec<_>>(), &mut rv2, &all_v);
            let r_u1 = rg2[2 * w..].to_vec();
            let mut rv1 = vec![vec![0.0; w]; nn];
            for i in 0..nn {
                let rn = lin(layer::NODE2, &tr[layer::NODE2], i, &rv2[i]);
                let inc: Vec<usize> = (0..ne).filter(|&k| self.edges[k].1 == i).collect();
                let out: Vec<usize> = (0..ne).filter(|&k| self.edges[k].0 == i).collect();
                split(&rn[..w], &f.agg[2][2 * i], &inc.iter().map(|&k| &f.e2[k]).collect::<Vec<_>>(), &mut re2, &inc);
                split(&rn[w..2 * w], &f.agg[2][2 * i + 1], &out.iter().map(|&k| &f.e2[k]).collect::<Vec<_>>(), &mut re2, &out);
                rv1[i] = rn[2 * w..].to_vec();
            }
            let mut re1: Vec<Vec<f64>> = (0..ne).map(|k| lin(layer::EDGE2, &tr[layer::EDGE2], k, &re2[k])).collect();
            let rg1 = lin(layer::GLOBAL1, &tr[layer::GLOBAL1], 0, &r_u1);
            split(&rg1[..w], &f.agg[1][0], &f.e1.iter().collect::<Vec<_>>(), &mut re1, &all_e);
            split(&rg1[w..2 * w], &f.agg[1][1], &f.v1.iter().collect::<Vec<_>>(), &mut rv1, &all_v);
            let mut rxv = vec![vec![0.0; self.node_in]; nn];
            for i in 0..nn {
                let rn = lin(layer::NODE1, &tr[layer::NODE1], i, &rv1[i]);
                let inc: Vec<usize> = (0..ne).filter(|&k| self.edges[k].1 == i).collect();
                let out: Vec<usize> = (0..ne).filter(|&k| self.edges[k].0 == i).collect();
                split(&rn[..w], &f.agg[0][2 * i], &inc.iter().map(|&k| &f.e1[k]).collect::<Vec<_>>(), &mut re1, &inc);
                split(&rn[w..2 * w], &f.agg[0][2 * i + 1], &out.iter().map(|&k| &f.e1[k]).collect::<Vec<_>>(), &mut re1, &out);
                rxv[i] = rn[2 * w..].to_vec();
            }
            let rxe: Vec<Vec<f64>> = (0..ne).map(|k| lin(layer::EDGE1, &tr[layer::EDGE1], k, &re1[k])).collect();
            for (i, &s) in self.obs_slot.iter().enumerate() {
                let r = if s < ne * self.edge_in {
                    rxe[s / self.edge_in][s % self.edge_in]
                } else {
                    let s = s - ne * self.edge_in;
                    rxv[s / self.node_in][s % self.node_in]
                };
                per_obs[a][i] = r;
                matrix[a][self.obs_component[i]] += r;
            }
            absorbed[a] = ab;
        }
        HostRelevance { matrix, obs: per_obs, absorbed }
    }
}
