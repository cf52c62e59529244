//! [`PolicyWeights`]: a topology with the eight layers of a GN policy, and their blob.
use crate::topology::{ActionRow, Topology};
use gnrel_runtime::blob::layer;
use gnrel_runtime::write::{ActionSpec, BlobSpec, EncodeError, encode, encoded_len};
use gnrel_runtime::{Aggregation, Dims, Policy, WeightType};
use rand::{Rng, SeedableRng};

/// Why a policy could not be written as a blob.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The runtime's writer refused the spec.
    #[error("blob encoding failed: {0}")]
    Encode(#[from] EncodeError),
    /// A layer has the wrong number of values.
    #[error("layer {} has {actual} values, the shapes need {expected}", layer::NAMES.get(*layer).copied().unwrap_or("?"))]
    LayerSize {
        /// Layer index.
        layer: usize,
        /// Values needed.
        expected: usize,
        /// Values given.
        actual: usize,
    },
}

/// A GN policy: its topology, width, aggregation and the eight layers in blob order
/// ([`layer`]), each its `rows × cols` weight matrix (row = input) followed by its
/// `bias_rows × cols` bias.
#[derive(Clone, Debug, PartialEq)]
pub struct PolicyWeights {
    /// Topology, maps and names.
    pub topology: Topology,
    /// Hidden width.
    pub width: usize,
    /// Aggregation.
    pub aggregation: Aggregation,
    /// Layer values, indexed by [`layer`]: the values the network computes with (a
    /// quantised blob's dequantised weights).
    pub layers: [Vec<f32>; layer::COUNT],
    /// What the blob stores the weight matrices as (quantised from `layers` when written;
    /// quantising a quantised policy's values again gives the same blob).
    pub weights: WeightType,
}

impl PolicyWeights {
    /// The network's dimensions.
    pub fn dims(&self) -> Dims {
        self.topology.dims(self.width)
    }

    /// PyTorch's default `nn.Linear` initialisation, `U(−1/√fan_in, 1/√fan_in)` for weights
    /// and biases, seeded.
    pub fn random(topology: Topology, width: usize, aggregation: Aggregation, seed: u64) -> Self {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut p = PolicyWeights { topology, width, aggregation, layers: Default::default(), weights: WeightType::F32 };
        let shapes = p.dims().layer_shapes();
        for (values, [r, c, b]) in p.layers.iter_mut().zip(shapes) {
            let bound = 1.0 / (r.max(1) as f32).sqrt();
            *values = (0..(r + b) * c).map(|_| rng.random_range(-bound..=bound)).collect();
        }
        p
    }

    /// Everything a parsed blob holds, as owned values (the inverse of [`Self::to_blob`]).
    pub fn from_policy<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize>(
        p: &Policy<'_, N, E, W, F, A>,
    ) -> Self {
        let d = p.dims();
        let narrow = |v: usize| u16::try_from(v).unwrap_or(u16::MAX);
        let topology = Topology {
            robot: p.robot().to_owned(),
            nodes: d.nodes,
            edge_in: d.edge_in,
            node_in: d.node_in,
            senders: (0..d.edges).filter_map(|k| p.edge(k)).map(|(s, _)| narrow(s)).collect(),
            receivers: (0..d.edges).filter_map(|k| p.edge(k)).map(|(_, r)| narrow(r)).collect(),
            obs_slot: (0..d.obs).filter_map(|i| p.obs_slot(i)).map(narrow).collect(),
            obs_component: (0..d.obs).filter_map(|i| p.obs_component(i)).map(narrow).collect(),
            components: p.components().iter().map(|c| (*c).to_owned()).collect(),
            actions: p
                .actions()
                .iter()
                .map(|a| ActionRow {
                    actuator: a.actuator.to_owned(),
                    joint: a.joint.to_owned(),
                    component: narrow(a.component),
                    ctrl: a.ctrl,
                })
                .collect(),
            thresholds: p.thresholds(),
            epsilon: p.epsilon(),
            fault_table: p.fault_table().map_or_else(Vec::new, |t| t.bytes().to_vec()),
            detector: p.detector().map_or_else(Vec::new, |d| d.bytes().to_vec()),
            robot_file: p.robot_file().map_or_else(Vec::new, |d| d.to_vec()),
            model: p.model().map_or_else(Vec::new, |d| d.to_vec()),
        };
        let layers = std::array::from_fn(|l| {
            p.layer(l).map_or_else(Vec::new, |layer| {
                let (rows, cols) = (layer.rows, layer.cols);
                let mut v: Vec<f32> = (0..rows).flat_map(|i| (0..cols).map(move |j| layer.weight(i, j))).collect();
                v.extend((0..layer.bias_rows()).flat_map(|k| (0..cols).map(move |j| layer.bias_value(k, j))));
                v
            })
        });
        PolicyWeights { topology, width: d.width, aggregation: p.aggregation(), layers, weights: p.weight_type() }
    }

    /// The `.gnrl` blob.
    pub fn to_blob(&self) -> Result<Vec<u8>, ExportError> {
        let d = self.dims();
        for (layer, (values, [r, c, b])) in self.layers.iter().zip(d.layer_shapes()).enumerate() {
            if values.len() != (r + b) * c {
                return Err(ExportError::LayerSize { layer, expected: (r + b) * c, actual: values.len() });
            }
        }
        let t = &self.topology;
        let components: Vec<&str> = t.components.iter().map(String::as_str).collect();
        let actions: Vec<ActionSpec<'_>> = t
            .actions
            .iter()
            .map(|a| ActionSpec { actuator: &a.actuator, joint: &a.joint, component: a.component, ctrl_lo: a.ctrl[0], ctrl_hi: a.ctrl[1] })
            .collect();
        let spec = BlobSpec {
            robot: &t.robot,
            aggregation: self.aggregation,
            dims: d,
            senders: &t.senders,
            receivers: &t.receivers,
            obs_slot: &t.obs_slot,
            obs_component: &t.obs_component,
            components: &components,
            actions: &actions,
            thresholds: t.thresholds,
            epsilon: t.epsilon,
            layers: std::array::from_fn(|l| self.layers[l].as_slice()),
            fault_table: &t.fault_table,
            detector: &t.detector,
            robot_file: &t.robot_file,
            model: &t.model,
            weights: self.weights,
        };
        let mut out = vec![0u8; encoded_len(&spec)?];
        encode(&spec, &mut out)?;
        Ok(out)
    }
}
