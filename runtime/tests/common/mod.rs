//! Test support: random tree networks as `gnrel_reference::PolicyWeights` (the host's one
//! topology description), and an independent oracle for LRP: gradient × input of the f64
//! reference model by central finite differences.
#![allow(dead_code, missing_docs)]
use gnrel_reference::{ActionRow, GnPolicy, PolicyWeights, Topology};
use gnrel_runtime::Aggregation;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// A network with owned tables, convertible to a blob.
pub type Net = PolicyWeights;

/// A random tree network. `bias` scales the biases (0 → none); ε is 1e-6.
#[allow(clippy::too_many_arguments)]
pub fn random_net(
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
    let topology = Topology {
        robot: "Test-v0".into(),
        nodes,
        edge_in,
        node_in,
        senders,
        receivers,
        obs_slot,
        obs_component,
        components: (1..nodes).map(|i| format!("body{i}")).collect(),
        actions: (0..actions)
            .map(|a| ActionRow {
                actuator: format!("act{a}"),
                joint: format!("joint{a}"),
                component: (a % (nodes - 1)) as u16,
                ctrl: [-1.0, 1.0],
            })
            .collect(),
        thresholds: [0.25, 0.5, 0.75],
        epsilon: 1e-6,
        fault_table: Vec::new(),
        detector: Vec::new(),
        robot_file: Vec::new(),
        model: Vec::new(),
    };
    let layers = topology.dims(width).layer_shapes().map(|[r, c, b]| {
        let scale = (2.0 / r.max(1) as f32).sqrt();
        let mut v: Vec<f32> = (0..r * c).map(|_| rng.random_range(-1.0..1.0) * scale).collect();
        v.extend((0..b * c).map(|_| rng.random_range(-1.0..1.0) * bias));
        v
    });
    PolicyWeights { topology, width, aggregation: agg, layers, weights: gnrel_runtime::WeightType::F32 }
}

/// The blob of `net`.
pub fn blob(net: &Net) -> Vec<u8> {
    net.to_blob().expect("encode")
}

/// A random observation for `net`.
pub fn random_obs(net: &Net, seed: u64) -> Vec<f32> {
    let mut rng = Pcg64::seed_from_u64(seed);
    (0..net.dims().obs).map(|_| rng.random_range(-1.5..1.5)).collect()
}

/// Blobs are borrowed for `'static` in tests, as `include_bytes!` would be.
pub fn leak(v: Vec<u8>) -> &'static [u8] {
    Box::leak(v.into_boxed_slice())
}

/// μ for `obs` from the f64 reference model, and its activation pattern (ReLU signs and max
/// winners).
pub fn forward64(net: &Net, obs: &[f64]) -> (Vec<f64>, Vec<bool>) {
    let model = GnPolicy::new(net);
    let f = model.forward(obs);
    let p = model.pattern(&f);
    (f.mu, p)
}

/// Gradient × input of μ_a with respect to each observation element, by central differences
/// of the f64 reference model; `None` if a step crosses a ReLU kink or a max switch.
pub fn grad_x_input(net: &Net, obs: &[f64], h: f64) -> Option<Vec<Vec<f64>>> {
    let (_, p0) = forward64(net, obs);
    let mut out = vec![vec![0.0; obs.len()]; net.dims().actions];
    for i in 0..obs.len() {
        let (mut lo, mut hi) = (obs.to_vec(), obs.to_vec());
        lo[i] -= h;
        hi[i] += h;
        let (ml, pl) = forward64(net, &lo);
        let (mh, ph) = forward64(net, &hi);
        if pl != p0 || ph != p0 {
            return None;
        }
        for a in 0..net.dims().actions {
            out[a][i] = obs[i] * (mh[a] - ml[a]) / (2.0 * h);
        }
    }
    Some(out)
}
