//! [`Policy`]: a parsed, validated view of a blob, borrowing everything from it.
use crate::blob::{self, Aggregation, Dims, LAYER_NAMES, Reader, U16Table, layer};
use crate::cpu::Kernels;
use crate::error::{BlobError, RunError};
use crate::quant::{MAX_INT8_ROWS, WeightType};
use crate::table::FaultTable;
pub use crate::weights::Layer;
use heapless::Vec;

/// One action element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ActionInfo<'a> {
    /// Actuator name.
    pub actuator: &'a str,
    /// Joint it drives.
    pub joint: &'a str,
    /// Component of that joint.
    pub component: usize,
    /// Control range `[lo, hi]`.
    pub ctrl: [f32; 2],
}

/// A policy loaded from a blob, with compile-time capacities: at most `N` nodes, `E` edges,
/// hidden width `W`, `F` input features per edge or node, and `A` action elements.
///
/// It holds only borrowed slices and small index tables (`size_of` is a few hundred bytes);
/// the weights stay where the blob is.
#[derive(Clone, Debug)]
pub struct Policy<'a, const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> {
    pub(crate) robot: &'a str,
    pub(crate) aggregation: Aggregation,
    pub(crate) dims: Dims,
    pub(crate) senders: [u16; E],
    pub(crate) receivers: [u16; E],
    pub(crate) obs_slot: U16Table<'a>,
    pub(crate) obs_component: U16Table<'a>,
    pub(crate) components: Vec<&'a str, N>,
    pub(crate) actions: Vec<ActionInfo<'a>, A>,
    pub(crate) thresholds: [f32; 3],
    pub(crate) epsilon: f32,
    pub(crate) layers: [Layer<'a>; layer::COUNT],
    pub(crate) table: Option<FaultTable<'a>>,
    pub(crate) detector: Option<crate::profile::Profile<'a>>,
    pub(crate) robot_file: Option<&'a [u8; 32]>,
    pub(crate) model: Option<&'a [u8; 32]>,
    pub(crate) weight_type: WeightType,
    /// The build of the float passes `act` and `relevance` run ([`Kernels::detect`] at parse).
    pub(crate) kernels: Kernels,
}

/// The optional sections after the weight length: fault table, detector, robot file digest,
/// and the weight type.
type Sections<'a> = (Option<FaultTable<'a>>, Option<crate::profile::Profile<'a>>, Option<&'a [u8; 32]>, WeightType, Option<&'a [u8; 32]>);

fn cap(what: &'static str, value: usize, capacity: usize) -> Result<usize, BlobError> {
    if value > capacity { Err(BlobError::OverCapacity { what, value, capacity }) } else { Ok(value) }
}

/// Index of the first non-finite f32 of `w` then `b` (little-endian words). An f32 is NaN or
/// ±∞ exactly when its exponent bits are all ones; the scan tests that on whole words, a form
/// the compiler vectorises, and looks for the index only when one was found.
fn first_non_finite(w: &[u8], b: &[u8]) -> Option<usize> {
    const EXP: u32 = 0x7F80_0000;
    let bad = |c: &[u8]| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) & EXP == EXP;
    let any = |s: &[u8]| s.chunks_exact(4).fold(false, |acc, c| acc | bad(c));
    if !any(w) && !any(b) {
        return None;
    }
    w.chunks_exact(4).chain(b.chunks_exact(4)).position(bad)
}

/// [`first_non_finite`] for a layer of type `ty`: the index among its weights, then biases,
/// then (int8) scales, which must also be ≥ 0. int8 codes are always finite.
fn first_bad_value(ty: WeightType, w: &[u8], s: &[u8], b: &[u8]) -> Option<usize> {
    match ty {
        WeightType::F32 => first_non_finite(w, b),
        WeightType::F16 => {
            let bad = |c: &[u8]| u16::from_le_bytes([c[0], c[1]]) & 0x7C00 == 0x7C00;
            w.chunks_exact(2).chain(b.chunks_exact(2)).position(bad)
        }
        WeightType::Int8 => s
            .chunks_exact(4)
            .position(|c| {
                let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                !(v.is_finite() && v >= 0.0)
            })
            .map(|j| w.len() + b.len() + j),
    }
}

fn positive(what: &'static str, value: usize) -> Result<usize, BlobError> {
    if value == 0 { Err(BlobError::BadValue { what, value }) } else { Ok(value) }
}

impl<'a, const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Policy<'a, N, E, W, F, A> {
    /// Parses and validates a blob. Every malformed blob is refused with a typed error;
    /// nothing panics, whatever the bytes.
    ///
    /// The stages follow the blob's field order (`crate::blob`): frame (magic, version,
    /// length, CRC), robot and aggregation, dimensions against the capacities, edges,
    /// observation map, names and action table, read-out parameters, layer shapes, weights,
    /// and (version 2) the fault table.
    pub fn parse(blob: &'a [u8]) -> Result<Self, BlobError> {
        let (version, header, weights) = blob::frame(blob)?;
        let mut r = Reader::new(header);
        let robot: &'a str = r.take("robot")?;
        let aggregation = Self::parse_aggregation(&mut r)?;
        let dims = Self::parse_dims(&mut r)?;
        let (senders, receivers) = Self::parse_edges(&mut r, &dims)?;
        let (obs_slot, obs_component) = Self::parse_obs_map(&mut r, &dims)?;
        let (components, actions) = Self::parse_names(&mut r, &dims)?;
        let (thresholds, epsilon) = Self::parse_readout(&mut r)?;
        let (layers, (table, detector, robot_file, weight_type, model)) =
            Self::parse_layers(&mut r, &dims, weights, version, obs_component)?;
        Ok(Policy {
            robot,
            aggregation,
            dims,
            senders,
            receivers,
            obs_slot,
            obs_component,
            components,
            actions,
            thresholds,
            epsilon,
            layers,
            table,
            detector,
            robot_file,
            model,
            weight_type,
            kernels: Kernels::detect(),
        })
    }

    fn parse_aggregation(r: &mut Reader<'a>) -> Result<Aggregation, BlobError> {
        match r.take::<u8>("aggregation")? {
            0 => Ok(Aggregation::Sum),
            1 => Ok(Aggregation::Mean),
            2 => Ok(Aggregation::Max),
            v => Err(BlobError::BadValue { what: "aggregation", value: v.into() }),
        }
    }

    /// The eight dimensions, each within this type's capacity.
    fn parse_dims(r: &mut Reader<'a>) -> Result<Dims, BlobError> {
        let nodes = cap("nodes", positive("nodes", r.u16("nodes")?)?, N)?;
        let edges = cap("edges", r.u16("edges")?, E)?;
        let edge_in = cap("edge_in", r.u16("edge_in")?, F)?;
        let node_in = cap("node_in", r.u16("node_in")?, F)?;
        let width = cap("width", positive("width", r.u16("width")?)?, W)?;
        let actions = cap("actions", positive("actions", r.u16("actions")?)?, A)?;
        let obs = positive("obs", r.u16("obs")?)?;
        let components = cap("components", positive("components", r.u16("components")?)?, N)?;
        Ok(Dims { nodes, edges, edge_in, node_in, width, actions, obs, components })
    }

    /// Senders and receivers: node indices, no self-loops.
    fn parse_edges(r: &mut Reader<'a>, d: &Dims) -> Result<([u16; E], [u16; E]), BlobError> {
        let send_t = r.u16_table("senders", d.edges)?;
        let recv_t = r.u16_table("receivers", d.edges)?;
        let (mut senders, mut receivers) = ([0u16; E], [0u16; E]);
        for k in 0..d.edges {
            let (s, t) = (send_t.get(k), recv_t.get(k));
            if s >= d.nodes || t >= d.nodes {
                return Err(BlobError::InconsistentTopology { what: "edge endpoint is not a node", index: k });
            }
            if s == t {
                return Err(BlobError::InconsistentTopology { what: "edge is a self-loop", index: k });
            }
            // Both came from u16 values.
            senders[k] = s as u16;
            receivers[k] = t as u16;
        }
        Ok((senders, receivers))
    }

    /// Observation slots (in range, distinct) and components (in range).
    fn parse_obs_map(r: &mut Reader<'a>, d: &Dims) -> Result<(U16Table<'a>, U16Table<'a>), BlobError> {
        let obs_slot = r.u16_table("obs_slot", d.obs)?;
        let obs_component = r.u16_table("obs_component", d.obs)?;
        let slots = d.input_slots();
        for i in 0..d.obs {
            let s = obs_slot.get(i);
            if s >= slots {
                return Err(BlobError::InconsistentTopology { what: "observation slot out of range", index: i });
            }
            // Duplicates: a quadratic scan keeps memory constant (obs is at most a few hundred).
            if (0..i).any(|j| obs_slot.get(j) == s) {
                return Err(BlobError::InconsistentTopology { what: "two observation elements share a slot", index: i });
            }
            if obs_component.get(i) >= d.components {
                return Err(BlobError::InconsistentTopology { what: "observation component out of range", index: i });
            }
        }
        Ok((obs_slot, obs_component))
    }

    /// Component names and the action table.
    #[allow(clippy::type_complexity)]
    fn parse_names(r: &mut Reader<'a>, d: &Dims) -> Result<(Vec<&'a str, N>, Vec<ActionInfo<'a>, A>), BlobError> {
        let mut components = Vec::new();
        for _ in 0..d.components {
            // Capacity was checked by parse_dims, so the push cannot fail.
            let _ = components.push(r.take::<&'a str>("component name")?);
        }
        let mut actions = Vec::new();
        for i in 0..d.actions {
            let actuator: &'a str = r.take("actuator name")?;
            let joint: &'a str = r.take("joint name")?;
            let component = r.u16("action component")?;
            let lo: f32 = r.take("ctrl_lo")?;
            let hi: f32 = r.take("ctrl_hi")?;
            if component >= d.components {
                return Err(BlobError::InconsistentTopology { what: "action component out of range", index: i });
            }
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return Err(BlobError::BadParameter { what: "ctrl range" });
            }
            let _ = actions.push(ActionInfo { actuator, joint, component, ctrl: [lo, hi] });
        }
        Ok((components, actions))
    }

    /// Severity thresholds (ordered, in [0, 1]) and the default ε (finite, > 0).
    fn parse_readout(r: &mut Reader<'a>) -> Result<([f32; 3], f32), BlobError> {
        let thresholds: [f32; 3] = [r.take("thresholds")?, r.take("thresholds")?, r.take("thresholds")?];
        let ordered =
            thresholds.iter().all(|t| (0.0..=1.0).contains(t)) && thresholds[0] <= thresholds[1] && thresholds[1] <= thresholds[2];
        if !ordered {
            return Err(BlobError::BadParameter { what: "thresholds" });
        }
        let epsilon: f32 = r.take("epsilon")?;
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return Err(BlobError::BadParameter { what: "epsilon" });
        }
        Ok((thresholds, epsilon))
    }

    /// Layer shapes (as the dimensions imply), the weight section's length, the fault table
    /// (version 2; empty is none), and the weights themselves (finite), borrowed in place.
    fn parse_layers(
        r: &mut Reader<'a>,
        d: &Dims,
        weights: &'a [u8],
        version: u16,
        obs_component: U16Table<'a>,
    ) -> Result<([Layer<'a>; layer::COUNT], Sections<'a>), BlobError> {
        let shapes = d.layer_shapes();
        let mut found_shapes = [[0usize; 3]; layer::COUNT];
        for (l, [rows, cols, bias_rows]) in shapes.iter().copied().enumerate() {
            let found = [r.u16("layer shape")?, r.u16("layer shape")?, r.u16("layer shape")?];
            if found != [rows, cols, bias_rows] {
                let narrow = |v: [usize; 3]| v.map(|x| u16::try_from(x).unwrap_or(u16::MAX));
                return Err(BlobError::ShapeMismatch {
                    layer: LAYER_NAMES[l],
                    expected: narrow([rows, cols, bias_rows]),
                    found: narrow(found),
                });
            }
            found_shapes[l] = found;
        }
        let weights_len: u32 = r.take("weights_len")?;
        let table_bytes: &'a [u8] = if version >= 2 { r.take("fault_table")? } else { &[] };
        let detector_bytes: &'a [u8] = if version >= 3 { r.take("detector")? } else { &[] };
        let robot_file: &'a [u8] = if version >= 4 { r.take("robot_file")? } else { &[] };
        let robot_file: Option<&'a [u8; 32]> = match robot_file.len() {
            0 => None,
            _ => Some(robot_file.try_into().map_err(|_| BlobError::Malformed { field: "robot_file (a SHA-256: 32 bytes)" })?),
        };
        let ty = if version >= 5 {
            match WeightType::from_code(r.take("weights")?) {
                // Format 5 exists for quantised weights; f32 is written as an older version.
                Some(WeightType::F32) if version == 5 => return Err(BlobError::Malformed { field: "weights (1 f16 or 2 int8)" }),
                None => return Err(BlobError::Malformed { field: "weights (0 f32, 1 f16 or 2 int8)" }),
                Some(t) => t,
            }
        } else {
            WeightType::F32
        };
        let model: &'a [u8] = if version >= 6 { r.take("model")? } else { &[] };
        let model: Option<&'a [u8; 32]> = match model.len() {
            0 => None,
            _ => Some(model.try_into().map_err(|_| BlobError::Malformed { field: "model (a SHA-256: 32 bytes)" })?),
        };
        if !r.is_empty() {
            return Err(BlobError::Malformed { field: "header end" });
        }
        if ty == WeightType::Int8
            && let Some((l, &[rows, _, _])) = found_shapes.iter().enumerate().find(|(_, s)| s[0] > MAX_INT8_ROWS)
        {
            return Err(BlobError::OverCapacity { what: LAYER_NAMES[l], value: rows, capacity: MAX_INT8_ROWS });
        }
        let expected_len: usize = shapes.iter().map(|&[rows, cols, bias_rows]| ty.layer_bytes(rows, cols, bias_rows)).sum();
        if weights_len as usize != expected_len {
            return Err(BlobError::WeightLength { expected: expected_len, actual: weights_len as usize });
        }
        if weights.len() != expected_len {
            return if weights.len() > expected_len {
                Err(BlobError::TrailingBytes { count: weights.len() - expected_len })
            } else {
                Err(BlobError::WeightLength { expected: expected_len, actual: weights.len() })
            };
        }
        let mut layers = [Layer { w: &[], b: &[], s: &[], ty, rows: 0, cols: 0 }; layer::COUNT];
        let mut at = 0;
        for (l, [rows, cols, bias_rows]) in shapes.iter().copied().enumerate() {
            let (wn, bn, sn) = (ty.weight_bytes() * rows * cols, ty.weight_bytes() * bias_rows * cols, ty.scale_bytes(cols));
            // In range: the section's length was checked against the sum of these above.
            let part = |from: usize, n: usize| {
                weights.get(from..from + n).ok_or(BlobError::WeightLength { expected: expected_len, actual: weights.len() })
            };
            let (w, b, s) = (part(at, wn)?, part(at + wn, bn)?, part(at + wn + bn, sn)?);
            at += wn + bn + sn;
            if let Some(index) = first_bad_value(ty, w, s, b) {
                let layer = LAYER_NAMES[l];
                // Past the codes: an int8 column scale, which is finite and ≥ 0.
                return Err(match index.checked_sub(w.len() + b.len()) {
                    Some(scale) if ty == WeightType::Int8 => BlobError::BadScale { layer, index: scale },
                    _ => BlobError::NonFiniteWeight { layer, index },
                });
            }
            layers[l] = Layer { w, b, s, ty, rows, cols };
        }
        let table = if table_bytes.is_empty() { None } else { Some(FaultTable::parse(table_bytes, d.components, d.actions)?) };
        let detector = if detector_bytes.is_empty() {
            None
        } else {
            Some(crate::profile::Profile::parse(detector_bytes, d.obs, d.actions, d.components, obs_component)?)
        };
        Ok((layers, (table, detector, robot_file, ty, model)))
    }

    /// What the blob's weights are stored as (f32 for every blob before format 5).
    pub fn weight_type(&self) -> WeightType {
        self.weight_type
    }

    /// The build of the float passes `act` and `relevance` run: the fastest this CPU has
    /// ([`Kernels::detect`]) unless [`Policy::set_kernels`] chose another. Every build gives the
    /// same bits ([`crate::cpu`]).
    pub fn kernels(&self) -> Kernels {
        self.kernels
    }

    /// Runs `act` and `relevance` on the build `kernels` from now on; one this CPU cannot run is
    /// refused with [`RunError::KernelsUnavailable`] and the policy keeps its build.
    pub fn set_kernels(&mut self, kernels: Kernels) -> Result<(), RunError> {
        if !kernels.available() {
            return Err(RunError::KernelsUnavailable { kernels: kernels.name() });
        }
        self.kernels = kernels;
        Ok(())
    }

    /// SHA-256 of the robot file the policy's robot was described by, for a robot from a
    /// user's file (format 4, header field 15); `None` for the built-in robots.
    pub fn robot_file(&self) -> Option<&'a [u8; 32]> {
        self.robot_file
    }

    /// SHA-256 of the physical content of the model the policy was trained on (format 6,
    /// header field 17); `None` for a blob that does not record it.
    pub fn model(&self) -> Option<&'a [u8; 32]> {
        self.model
    }

    /// The blob's detector profile, if it has one ([`crate::profile`], run by [`crate::detect`]).
    pub fn detector(&self) -> Option<crate::profile::Profile<'a>> {
        self.detector
    }
    /// Gymnasium id of the environment the policy was trained on.
    pub fn robot(&self) -> &'a str {
        self.robot
    }
    /// The network's dimensions.
    pub fn dims(&self) -> &Dims {
        &self.dims
    }
    /// The aggregation of every layer.
    pub fn aggregation(&self) -> Aggregation {
        self.aggregation
    }
    /// Component names.
    pub fn components(&self) -> &[&'a str] {
        &self.components
    }
    /// Action elements.
    pub fn actions(&self) -> &[ActionInfo<'a>] {
        &self.actions
    }
    /// Severity thresholds (minor, major, critical).
    pub fn thresholds(&self) -> [f32; 3] {
        self.thresholds
    }
    /// Default ε of the LRP ε-rule.
    pub fn epsilon(&self) -> f32 {
        self.epsilon
    }
    /// Component of observation element `i` (`None` out of range).
    pub fn obs_component(&self, i: usize) -> Option<usize> {
        (i < self.dims.obs).then(|| self.obs_component.get(i))
    }
    /// Input slot of observation element `i` (`None` out of range).
    pub fn obs_slot(&self, i: usize) -> Option<usize> {
        (i < self.dims.obs).then(|| self.obs_slot.get(i))
    }
    /// Sender and receiver of edge `k`.
    pub fn edge(&self, k: usize) -> Option<(usize, usize)> {
        (k < self.dims.edges).then(|| (usize::from(self.senders[k]), usize::from(self.receivers[k])))
    }
    /// A layer (0..8, blob order).
    pub fn layer(&self, l: usize) -> Option<&Layer<'a>> {
        self.layers.get(l)
    }
    /// The action to apply when no valid action can be computed (bad observation): zero
    /// control, clamped into each control range (so zero torque where the range allows it).
    pub fn safe_action(&self, out: &mut [f32; A]) {
        *out = [0.0; A];
        for (o, a) in out.iter_mut().zip(self.actions.iter()) {
            *o = 0.0f32.clamp(a.ctrl[0], a.ctrl[1]);
        }
    }
}
