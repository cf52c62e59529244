//! Test support: random networks, an independent blob writer, an f64 reference model.
#![allow(dead_code, missing_docs)]
use gnrel_runtime::write::{ActionSpec, BlobSpec, encode, encoded_len};
use gnrel_runtime::{Aggregation, Dims};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// A network description with owned tables, convertible to a blob.
#[derive(Clone, Debug)]
pub struct Net {
    pub robot: String,
    pub agg: Aggregation,
    pub dims: Dims,
    pub senders: Vec<u16>,
    pub receivers: Vec<u16>,
    pub obs_slot: Vec<u16>,
    pub obs_component: Vec<u16>,
    pub components: Vec<String>,
    pub actions: Vec<(String, String, u16, f32, f32)>,
    pub thresholds: [f32; 3],
    pub epsilon: f32,
    /// Per layer: weights (rows × cols) then bias (bias_rows × cols).
    pub layers: [Vec<f32>; 8],
}

impl Net {
    /// A random tree network. `bias` scales the biases (0 → none).
    #[allow(clippy::too_many_arguments)]
    pub fn random(
        seed: u64,
        nodes: usize,
        edge_in: usize,
        node_in: usize,
        width: usize,
        actions: usize,
        agg: Aggregation,
        bias: f32,
    ) -> Net {
        let mut rng = Pcg64::seed_from_u64(seed);
        let edges = nodes - 1;
        let senders: Vec<u16> = (1..nodes).map(|i| rng.random_range(0..i) as u16).collect();
        let receivers: Vec<u16> = (1..nodes as u16).collect();
        // Observe every edge slot except slot 0 of edge 0 (masked, like rootx), and every node
        // slot of the non-world nodes.
        let mut obs_slot = Vec::new();
        let mut obs_component = Vec::new();
        for k in 0..edges {
            for f in 0..edge_in {
                if !(k == 0 && f == 0 && edge_in > 1) {
                    obs_slot.push((k * edge_in + f) as u16);
                    obs_component.push(k as u16);
                }
            }
        }
        for i in 1..nodes {
            for f in 0..node_in {
                obs_slot.push((edges * edge_in + i * node_in + f) as u16);
                obs_component.push((i - 1) as u16);
            }
        }
        let dims = Dims { nodes, edges, edge_in, node_in, width, actions, obs: obs_slot.len(), components: nodes - 1 };
        let layers = dims.layer_shapes().map(|[r, c, b]| {
            let scale = (2.0 / r.max(1) as f32).sqrt();
            let mut v: Vec<f32> = (0..r * c).map(|_| rng.random_range(-1.0..1.0) * scale).collect();
            v.extend((0..b * c).map(|_| rng.random_range(-1.0..1.0) * bias));
            v
        });
        Net {
            robot: "Test-v0".into(),
            agg,
            dims,
            senders,
            receivers,
            obs_slot,
            obs_component,
            components: (1..nodes).map(|i| format!("body{i}")).collect(),
            actions: (0..actions).map(|a| (format!("act{a}"), format!("joint{a}"), (a % (nodes - 1)) as u16, -1.0, 1.0)).collect(),
            thresholds: [0.25, 0.5, 0.75],
            epsilon: 1e-6,
            layers,
        }
    }

    pub fn blob(&self) -> Vec<u8> {
        let components: Vec<&str> = self.components.iter().map(String::as_str).collect();
        let actions: Vec<ActionSpec<'_>> = self
            .actions
            .iter()
            .map(|(a, j, c, lo, hi)| ActionSpec { actuator: a, joint: j, component: *c, ctrl_lo: *lo, ctrl_hi: *hi })
            .collect();
        let spec = BlobSpec {
            robot: &self.robot,
            aggregation: self.agg,
            dims: self.dims,
            senders: &self.senders,
            receivers: &self.receivers,
            obs_slot: &self.obs_slot,
            obs_component: &self.obs_component,
            components: &components,
            actions: &actions,
            thresholds: self.thresholds,
            epsilon: self.epsilon,
            layers: [0, 1, 2, 3, 4, 5, 6, 7].map(|l| self.layers[l].as_slice()),
        };
        let mut out = vec![0u8; encoded_len(&spec).expect("len")];
        let n = encode(&spec, &mut out).expect("encode");
        assert_eq!(n, out.len());
        out
    }

    pub fn random_obs(&self, seed: u64) -> Vec<f32> {
        let mut rng = Pcg64::seed_from_u64(seed);
        (0..self.dims.obs).map(|_| rng.random_range(-1.5..1.5)).collect()
    }
}

/// Blobs are borrowed for `'static` in tests, as `include_bytes!` would be.
pub fn leak(v: Vec<u8>) -> &'static [u8] {
    Box::leak(v.into_boxed_slice())
}

// ---------------------------------------------------------------------------------------
// An independent f64 reference of the forward pass (plain loops over Vecs).

fn w(net: &Net, l: usize, i: usize, j: usize) -> f64 {
    let c = net.dims.layer_shapes()[l][1];
    f64::from(net.layers[l][i * c + j])
}
fn b(net: &Net, l: usize, item: usize, j: usize) -> f64 {
    let [r, c, _] = net.dims.layer_shapes()[l];
    f64::from(net.layers[l][r * c + item * c + j])
}
fn linear(net: &Net, l: usize, item: usize, x: &[f64], relu: bool, pattern: &mut Vec<bool>) -> Vec<f64> {
    let c = net.dims.layer_shapes()[l][1];
    (0..c)
        .map(|j| {
            let z = b(net, l, item, j) + x.iter().enumerate().map(|(i, xi)| xi * w(net, l, i, j)).sum::<f64>();
            if relu {
                pattern.push(z > 0.0);
                z.max(0.0)
            } else {
                z
            }
        })
        .collect()
}
fn agg(net: &Net, rows: &[&Vec<f64>], width: usize, pattern: &mut Vec<bool>) -> Vec<f64> {
    let mut out = vec![0.0; width];
    for j in 0..width {
        out[j] = match net.agg {
            Aggregation::Sum => rows.iter().map(|r| r[j]).sum(),
            Aggregation::Mean => {
                if rows.is_empty() {
                    0.0
                } else {
                    rows.iter().map(|r| r[j]).sum::<f64>() / rows.len() as f64
                }
            }
            Aggregation::Max => {
                // Record the argmax so a finite difference that changes it can be detected.
                let (mut best, mut at) = (0.0, usize::MAX);
                for (k, r) in rows.iter().enumerate() {
                    if r[j] > best {
                        best = r[j];
                        at = k;
                    }
                }
                pattern.extend((0..rows.len()).map(|k| k == at));
                best
            }
        };
    }
    out
}
fn cat(parts: &[&[f64]]) -> Vec<f64> {
    parts.iter().flat_map(|p| p.iter().copied()).collect()
}

/// μ for `obs`, and the activation pattern (ReLU signs and max winners).
pub fn forward64(net: &Net, obs: &[f64]) -> (Vec<f64>, Vec<bool>) {
    let d = net.dims;
    let mut p = Vec::new();
    let mut xe = vec![vec![0.0; d.edge_in]; d.edges];
    let mut xv = vec![vec![0.0; d.node_in]; d.nodes];
    for (i, &s) in net.obs_slot.iter().enumerate() {
        let s = s as usize;
        if s < d.edges * d.edge_in {
            xe[s / d.edge_in][s % d.edge_in] = obs[i];
        } else {
            let s = s - d.edges * d.edge_in;
            xv[s / d.node_in][s % d.node_in] = obs[i];
        }
    }
    let (send, recv) = (&net.senders, &net.receivers);
    let wd = d.width;
    let block = |p: &mut Vec<bool>, le: usize, ln: usize, lg: usize, ein: &[Vec<f64>], vin: &[Vec<f64>], uin: &[f64]| {
        let e: Vec<Vec<f64>> = (0..d.edges).map(|k| linear(net, le, k, &ein[k], true, p)).collect();
        let v: Vec<Vec<f64>> = (0..d.nodes)
            .map(|i| {
                let inc: Vec<&Vec<f64>> = (0..d.edges).filter(|&k| recv[k] as usize == i).map(|k| &e[k]).collect();
                let out: Vec<&Vec<f64>> = (0..d.edges).filter(|&k| send[k] as usize == i).map(|k| &e[k]).collect();
                let (ai, ao) = (agg(net, &inc, wd, p), agg(net, &out, wd, p));
                linear(net, ln, i, &cat(&[&ai, &ao, &vin[i]]), true, p)
            })
            .collect();
        let ge = agg(net, &e.iter().collect::<Vec<_>>(), wd, p);
        let gv = agg(net, &v.iter().collect::<Vec<_>>(), wd, p);
        let u = linear(net, lg, 0, &cat(&[&ge, &gv, uin]), true, p);
        (e, v, u, ge, gv)
    };
    let (e1, v1, u1, _, _) = block(&mut p, 0, 1, 2, &xe, &xv, &[]);
    let (_, _, u2, ge2, gv2) = block(&mut p, 3, 4, 5, &e1, &v1, &u1);
    let mu = linear(net, 6, 0, &cat(&[&ge2, &gv2, &u2]), false, &mut p);
    (mu, p)
}

/// Gradient × input of μ_a with respect to each observation element, by central differences
/// in f64; `None` if a step crosses a ReLU kink or a max switch.
pub fn grad_x_input(net: &Net, obs: &[f64], h: f64) -> Option<Vec<Vec<f64>>> {
    let (_, p0) = forward64(net, obs);
    let mut out = vec![vec![0.0; obs.len()]; net.dims.actions];
    for i in 0..obs.len() {
        let (mut lo, mut hi) = (obs.to_vec(), obs.to_vec());
        lo[i] -= h;
        hi[i] += h;
        let (ml, pl) = forward64(net, &lo);
        let (mh, ph) = forward64(net, &hi);
        if pl != p0 || ph != p0 {
            return None;
        }
        for a in 0..net.dims.actions {
            out[a][i] = obs[i] * (mh[a] - ml[a]) / (2.0 * h);
        }
    }
    Some(out)
}
