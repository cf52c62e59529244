//! The weights of a GN policy and their blob.
use crate::tables::GraphTables;
use gnrel_runtime::write::{ActionSpec, BlobSpec, EncodeError, encode, encoded_len};
use gnrel_runtime::{Aggregation, Dims};
use rand::{Rng, SeedableRng};

/// Why a policy could not be exported.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The runtime's writer refused the spec.
    #[error("blob encoding failed: {0}")]
    Encode(#[from] EncodeError),
    /// A layer has the wrong number of values.
    #[error("layer {layer} has {actual} values, the shapes need {expected}")]
    LayerSize {
        /// Layer index.
        layer: usize,
        /// Values needed.
        expected: usize,
        /// Values given.
        actual: usize,
    },
}

/// A GN policy: the graph tables, width, aggregation and the eight layers in blob order, each
/// its `rows × cols` weight matrix (row = input) followed by its `bias_rows × cols` bias.
#[derive(Clone, Debug)]
pub struct PolicyWeights {
    /// Topology, maps and names.
    pub tables: GraphTables,
    /// Hidden width.
    pub width: usize,
    /// Aggregation.
    pub aggregation: Aggregation,
    /// Layer values.
    pub layers: [Vec<f32>; 8],
}

impl PolicyWeights {
    /// The network's dimensions.
    pub fn dims(&self) -> Dims {
        let t = &self.tables;
        Dims {
            nodes: t.nodes,
            edges: t.edges(),
            edge_in: t.edge_in,
            node_in: t.node_in,
            width: self.width,
            actions: t.actions.len(),
            obs: t.obs_slot.len(),
            components: t.components.len(),
        }
    }

    /// PyTorch's default `nn.Linear` initialisation, `U(−1/√fan_in, 1/√fan_in)` for weights
    /// and biases, seeded.
    pub fn random(tables: GraphTables, width: usize, aggregation: Aggregation, seed: u64) -> Self {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let mut p = PolicyWeights { tables, width, aggregation, layers: Default::default() };
        let shapes = p.dims().layer_shapes();
        for (layer, [r, c, b]) in p.layers.iter_mut().zip(shapes) {
            let bound = 1.0 / (r.max(1) as f32).sqrt();
            *layer = (0..(r + b) * c).map(|_| rng.random_range(-bound..=bound)).collect();
        }
        p
    }

    /// The `.gnrl` blob.
    pub fn to_blob(&self) -> Result<Vec<u8>, ExportError> {
        let d = self.dims();
        for (layer, (values, [r, c, b])) in self.layers.iter().zip(d.layer_shapes()).enumerate() {
            if values.len() != (r + b) * c {
                return Err(ExportError::LayerSize { layer, expected: (r + b) * c, actual: values.len() });
            }
        }
        let t = &self.tables;
        let components: Vec<&str> = t.components.iter().map(String::as_str).collect();
        let actions: Vec<ActionSpec<'_>> = t
            .actions
            .iter()
            .map(|(a, j, c, lo, hi)| ActionSpec { actuator: a, joint: j, component: *c, ctrl_lo: *lo, ctrl_hi: *hi })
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
            layers: [0, 1, 2, 3, 4, 5, 6, 7].map(|l| self.layers[l].as_slice()),
        };
        let mut out = vec![0u8; encoded_len(&spec)?];
        encode(&spec, &mut out)?;
        Ok(out)
    }
}
