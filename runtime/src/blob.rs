//! The `.gnrl` blob: a compact, versioned, checksummed container of one policy.
//!
//! # Format, version 6 (all integers little-endian)
//!
//! | offset          | size         | content                                             |
//! |-----------------|--------------|-----------------------------------------------------|
//! | 0               | 4            | magic `b"GNRL"`                                     |
//! | 4               | 2            | format version `u16` (1 to 6)                       |
//! | 6               | 4            | header length `H`, `u32`                            |
//! | 10              | `H`          | header, a sequence of postcard values (below)       |
//! | 10 + `H`        | 0–3          | zero padding to a multiple of 4 from the blob start |
//! | `P`             | `L`          | weights, layer by layer (f32, f16 or int8: below)   |
//! | `P + L`         | 4            | CRC-32 (IEEE, as zlib) of bytes `0 .. P + L`        |
//!
//! The header holds, in order (postcard encoding: unsigned integers as varints, `f32` as 4
//! little-endian bytes, strings and byte strings as a varint length then the bytes):
//!
//! 1. `robot`: str — gymnasium id of the environment, e.g. `HalfCheetah-v5`.
//! 2. `aggregation`: u8 — 0 sum, 1 mean, 2 max (every aggregation of the network).
//! 3. `nodes`, `edges`, `edge_in`, `node_in`, `width`, `actions`, `obs`, `components`: u16 each.
//! 4. `senders`, `receivers`: bytes, `edges` × u16 LE each (node indices).
//! 5. `obs_slot`: bytes, `obs` × u16 LE — where observation element `i` goes: slot code
//!    `k < edges·edge_in` is edge `k / edge_in` feature `k % edge_in`; otherwise `k − edges·edge_in`
//!    is node `/ node_in`, feature `% node_in`. Slots no element maps to are zero (padding).
//! 6. `obs_component`: bytes, `obs` × u16 LE — the component of each observation element.
//! 7. `components` × str — component names.
//! 8. `actions` × (str actuator, str joint, u16 component, f32 ctrl_lo, f32 ctrl_hi).
//! 9. `thresholds`: 3 × f32 — severity level bounds minor ≤ major ≤ critical, in \[0, 1\].
//! 10. `epsilon`: f32 — default ε of the LRP ε-rule (> 0).
//! 11. 8 × (u16 rows, u16 cols, u16 bias_rows) — layer shapes, in the order below.
//! 12. `weights_len`: u32 — `L`, bytes of the weight section.
//! 13. (version ≥ 2) `fault_table`: bytes — empty, or the measured fault table
//!     ([`crate::table`]: its own section version, fixed-size records, read in place).
//! 14. (version ≥ 3) `detector`: bytes — empty, or the nominal profile of the online fault
//!     detector ([`crate::detect`]: its own section version, read in place).
//! 15. (version 4) `robot_file`: bytes — empty, or the SHA-256 (32 bytes) of the robot file
//!     that described the robot (a robot from a user's file, not a built-in name): the host
//!     refuses to run the policy on a robot file with another digest.
//! 16. (version ≥ 5) `weights`: u8 — what the weight matrices are stored as: 0 f32, 1 f16,
//!     2 int8 ([`crate::quant`]); version 5 is written only for f16 and int8, so its 0 is
//!     refused (f32 is the type of every blob of an older version).
//! 17. (version 6) `model`: bytes — empty, or the SHA-256 (32 bytes) of the physical content of
//!     the compiled model the policy was trained on (masses, inertias, geometry, friction,
//!     joints, actuators, timestep, keyframes: `gnrel_models::sim::physics_sha256`): the host
//!     reports a policy run on a model with another digest, whose fault table was measured on
//!     the other model.
//!
//! A writer writes the lowest version that holds what the blob has — 1 without a fault table,
//! detector or robot file, 2 with a table only, 3 with a detector, 4 with a robot file, 5 with
//! quantised weights, 6 with a model digest — so that a blob without the newer sections is
//! byte-identical to what earlier gnrel wrote; this runtime reads all six.
//!
//! Layers (`W` = width, `A` = actions, `E` = edges, `N` = nodes); each is its weight matrix,
//! `rows × cols` row-major (row = input, column = output), then its bias, `bias_rows × cols`
//! (one bias row per edge or node: the per-item bias breaks the symmetry between items of
//! identical topology, e.g. a robot's two legs), in the blob's weight type — f32, f16, or
//! int8 codes followed by the layer's `cols` f32 weight scales and `cols` f32 bias scales:
//!
//! | # | layer   | rows                 | cols | bias rows | inputs (concatenated, in order)      |
//! |---|---------|----------------------|------|-----------|--------------------------------------|
//! | 0 | edge1   | edge_in              | W    | E         | edge features                        |
//! | 1 | node1   | 2W + node_in         | W    | N         | Σin e¹, Σout e¹, node features       |
//! | 2 | global1 | 2W                   | W    | 1         | Σ e¹, Σ v¹                           |
//! | 3 | edge2   | W                    | W    | E         | e¹                                   |
//! | 4 | node2   | 3W                   | W    | N         | Σin e², Σout e², v¹                  |
//! | 5 | global2 | 3W                   | W    | 1         | Σ e², Σ v², u¹                       |
//! | 6 | mean    | 3W                   | A    | 1         | Σ e², Σ v², u²                       |
//! | 7 | log_std | 3W                   | A    | 1         | Σ e², Σ v², u²                       |
//!
//! (Σ is the blob's aggregation; layers 0–5 are followed by ReLU, the heads are linear.)
//!
//! Parsing borrows: names, tables and weights are read in place from the blob (e.g. from
//! `include_bytes!` in flash); nothing is copied into RAM but the small index tables.
//!
//! # Version history
//! * 1 — first version (gnrel 0.1).
//! * 2 — the optional measured fault table (header field 13).
//! * 3 — the optional detector profile (header field 14).
//! * 4 — the optional robot file digest (header field 15).
//! * 5 — f16 and int8 weight sections (header field 16).
//! * 6 — the optional model digest (header field 17).
use crate::crc::crc32;
use crate::error::BlobError;

/// The four magic bytes.
pub const MAGIC: [u8; 4] = *b"GNRL";
/// The newest format version this runtime reads and writes (it reads every version from 1).
pub const FORMAT_VERSION: u16 = 6;
/// The version written for a blob with quantised weights and no model digest.
pub const FORMAT_VERSION_QUANTISED: u16 = 5;
/// The version written for a blob with a robot file digest and f32 weights.
pub const FORMAT_VERSION_ROBOT_FILE: u16 = 4;
/// The version written for a blob with a detector and no robot file digest.
pub const FORMAT_VERSION_DETECTOR: u16 = 3;
/// The version written for a blob without a fault table or detector.
pub const FORMAT_VERSION_NO_TABLE: u16 = 1;
/// The version written for a blob with a fault table and no detector.
pub const FORMAT_VERSION_TABLE: u16 = 2;
/// The lowest format version that holds a blob with (or without) a fault table, a detector,
/// a robot file digest, quantised weights and a model digest.
pub const fn version_for(table: bool, detector: bool, robot_file: bool, quantised: bool, model: bool) -> u16 {
    if model {
        FORMAT_VERSION
    } else if quantised {
        FORMAT_VERSION_QUANTISED
    } else if robot_file {
        FORMAT_VERSION_ROBOT_FILE
    } else if detector {
        FORMAT_VERSION_DETECTOR
    } else if table {
        FORMAT_VERSION_TABLE
    } else {
        FORMAT_VERSION_NO_TABLE
    }
}

/// Bytes before the header (magic, version, header length).
pub const PREFIX_LEN: usize = 10;
/// Default severity thresholds (minor, major, critical).
pub const DEFAULT_THRESHOLDS: [f32; 3] = [0.25, 0.5, 0.75];
/// Default ε of the LRP ε-rule, written into every blob unless the writer chooses another.
///
/// Trained networks have hidden units with pre-activations near zero, where
/// `x·w / (z + ε)` amplifies f32 rounding: measured on the shipped Walker2d policy (1000 steps,
/// every 5th), the runtime's relevance differs from the f64 reference model's by
/// 2.1e-4 × max |R| at ε = 1e-6, 7.2e-5 at 1e-4 and 3.9e-5 at 1e-2. 1e-2 is still small
/// against the units' typical |z| of 0.1–10. A caller may override it per call
/// ([`Rule::Epsilon`](crate::Rule::Epsilon); the CLI's `--epsilon`).
pub const DEFAULT_EPSILON: f32 = 1e-2;

/// How a set of edge or node features is reduced to one vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Aggregation {
    /// Element-wise sum.
    Sum = 0,
    /// Element-wise mean (0 for an empty set).
    Mean = 1,
    /// Element-wise maximum (0 for an empty set; the inputs are ReLU outputs, ≥ 0).
    Max = 2,
}

impl Aggregation {
    /// Every aggregation, in blob-code order.
    pub const ALL: [Aggregation; 3] = [Aggregation::Sum, Aggregation::Mean, Aggregation::Max];

    /// The lower-case name (`sum`, `mean`, `max`), as the CLI and the JSON dump write it.
    pub const fn name(self) -> &'static str {
        match self {
            Aggregation::Sum => "sum",
            Aggregation::Mean => "mean",
            Aggregation::Max => "max",
        }
    }

    /// The aggregation named `name` (see [`Aggregation::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.name() == name)
    }
}

/// The eight layers, in blob order: their indices, count and names. Every per-layer array
/// in gnrel is indexed by these constants.
pub mod layer {
    /// Edge layer of block 1.
    pub const EDGE1: usize = 0;
    /// Node layer of block 1.
    pub const NODE1: usize = 1;
    /// Global layer of block 1.
    pub const GLOBAL1: usize = 2;
    /// Edge layer of block 2.
    pub const EDGE2: usize = 3;
    /// Node layer of block 2.
    pub const NODE2: usize = 4;
    /// Global layer of block 2.
    pub const GLOBAL2: usize = 5;
    /// Mean head (μ).
    pub const MEAN: usize = 6;
    /// log-σ head.
    pub const LOG_STD: usize = 7;
    /// Number of layers.
    pub const COUNT: usize = 8;
    /// Names, indexed by the constants above.
    pub const NAMES: [&str; COUNT] = ["edge1", "node1", "global1", "edge2", "node2", "global2", "mean", "log_std"];
}

/// Names of the eight layers, in blob order (= [`layer::NAMES`]).
pub const LAYER_NAMES: [&str; layer::COUNT] = layer::NAMES;

/// The dimensions of a network.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dims {
    /// Nodes.
    pub nodes: usize,
    /// Edges.
    pub edges: usize,
    /// Input features per edge.
    pub edge_in: usize,
    /// Input features per node.
    pub node_in: usize,
    /// Hidden width.
    pub width: usize,
    /// Action elements.
    pub actions: usize,
    /// Observation elements.
    pub obs: usize,
    /// Components.
    pub components: usize,
}

impl Dims {
    /// `[rows, cols, bias_rows]` of each layer, in blob order.
    pub fn layer_shapes(&self) -> [[usize; 3]; layer::COUNT] {
        let (w, a) = (self.width, self.actions);
        [
            [self.edge_in, w, self.edges],
            [2 * w + self.node_in, w, self.nodes],
            [2 * w, w, 1],
            [w, w, self.edges],
            [3 * w, w, self.nodes],
            [3 * w, w, 1],
            [3 * w, a, 1],
            [3 * w, a, 1],
        ]
    }
    /// Total number of parameters (weights and biases).
    pub fn parameters(&self) -> usize {
        self.layer_shapes().iter().map(|[r, c, b]| (r + b) * c).sum()
    }
    /// Number of edge input slots (`edges · edge_in`).
    pub fn edge_slots(&self) -> usize {
        self.edges * self.edge_in
    }
    /// Number of input slots of the whole graph.
    pub fn input_slots(&self) -> usize {
        self.edge_slots() + self.nodes * self.node_in
    }
    /// Multiply-accumulates of one forward pass of the mean head (what `act` computes).
    pub fn act_macs(&self) -> usize {
        let s = self.layer_shapes();
        let per_item = [self.edges, self.nodes, 1, self.edges, self.nodes, 1, 1];
        s.iter().zip(per_item).map(|([r, c, _], n)| r * c * n).sum()
    }
}

/// A small cursor over the header, decoding one postcard value at a time.
pub(crate) struct Reader<'a> {
    rest: &'a [u8],
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8]) -> Self {
        Reader { rest: bytes }
    }
    pub(crate) fn take<T: serde::Deserialize<'a>>(&mut self, field: &'static str) -> Result<T, BlobError> {
        let (v, rest) = postcard::take_from_bytes::<T>(self.rest).map_err(|_| BlobError::Malformed { field })?;
        self.rest = rest;
        Ok(v)
    }
    pub(crate) fn u16(&mut self, field: &'static str) -> Result<usize, BlobError> {
        self.take::<u16>(field).map(usize::from)
    }
    /// A byte string of exactly `count` little-endian u16 values.
    pub(crate) fn u16_table(&mut self, field: &'static str, count: usize) -> Result<U16Table<'a>, BlobError> {
        let bytes: &'a [u8] = self.take(field)?;
        if bytes.len() != 2 * count {
            return Err(BlobError::Malformed { field });
        }
        Ok(U16Table { bytes })
    }
    pub(crate) fn is_empty(&self) -> bool {
        self.rest.is_empty()
    }
}

/// A borrowed table of little-endian `u16` values.
#[derive(Clone, Copy, Debug)]
pub struct U16Table<'a> {
    bytes: &'a [u8],
}

impl<'a> U16Table<'a> {
    /// The little-endian `u16` values of `bytes` (an odd trailing byte is not a value).
    pub const fn new(bytes: &'a [u8]) -> Self {
        U16Table { bytes }
    }
    /// Number of values.
    pub fn len(&self) -> usize {
        self.bytes.len() / 2
    }
    /// Whether it is empty.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
    /// Value `i` (0 past the end; callers index only below `len`, checked at parse time).
    #[inline]
    pub fn get(&self, i: usize) -> usize {
        match self.bytes.get(2 * i..2 * i + 2) {
            Some(&[lo, hi]) => usize::from(u16::from_le_bytes([lo, hi])),
            _ => 0,
        }
    }
    /// All values.
    pub fn iter(&self) -> impl Iterator<Item = usize> + 'a {
        self.bytes.chunks_exact(2).map(|c| usize::from(u16::from_le_bytes([c[0], c[1]])))
    }
}

/// Splits a blob into its format version and its verified header and weight sections: magic,
/// version, lengths and CRC are checked here, in that order, so that the error names the first
/// thing wrong.
pub(crate) fn frame(blob: &[u8]) -> Result<(u16, &[u8], &[u8]), BlobError> {
    if blob.len() < PREFIX_LEN + 4 {
        return Err(BlobError::Truncated { needed: PREFIX_LEN + 4, actual: blob.len() });
    }
    let magic = [blob[0], blob[1], blob[2], blob[3]];
    if magic != MAGIC {
        return Err(BlobError::BadMagic { found: magic });
    }
    let version = u16::from_le_bytes([blob[4], blob[5]]);
    if !(1..=FORMAT_VERSION).contains(&version) {
        return Err(BlobError::UnsupportedVersion { found: version, supported: FORMAT_VERSION });
    }
    let header_len = u32::from_le_bytes([blob[6], blob[7], blob[8], blob[9]]) as usize;
    let header_end = PREFIX_LEN.saturating_add(header_len);
    let weights_at = header_end.saturating_add(3) & !3;
    let needed = weights_at.saturating_add(4);
    if blob.len() < needed {
        return Err(BlobError::Truncated { needed, actual: blob.len() });
    }
    let body_len = blob.len() - 4;
    let stored = u32::from_le_bytes([blob[body_len], blob[body_len + 1], blob[body_len + 2], blob[body_len + 3]]);
    let computed = crc32(&blob[..body_len]);
    if stored != computed {
        return Err(BlobError::CrcMismatch { stored, computed });
    }
    if blob[header_end..weights_at].iter().any(|&b| b != 0) {
        return Err(BlobError::Malformed { field: "padding" });
    }
    Ok((version, &blob[PREFIX_LEN..header_end], &blob[weights_at..body_len]))
}

/// Reads little-endian `f32` element `i` (at byte `4·i`) of a weight byte slice (0 past the end).
#[inline(always)]
pub(crate) fn f32_element(bytes: &[u8], i: usize) -> f32 {
    match bytes.get(4 * i..4 * i + 4) {
        Some(&[a, b, c, d]) => f32::from_le_bytes([a, b, c, d]),
        _ => 0.0,
    }
}

/// Little-endian `u16` at byte offset `at` (0 past the end; callers check lengths at parse).
pub(crate) fn u16_le(b: &[u8], at: usize) -> u16 {
    match b.get(at..at + 2) {
        Some(&[x, y]) => u16::from_le_bytes([x, y]),
        _ => 0,
    }
}

/// Little-endian `u32` at byte offset `at` (0 past the end; callers check lengths at parse).
pub(crate) fn u32_le(b: &[u8], at: usize) -> u32 {
    match b.get(at..at + 4) {
        Some(&[w, x, y, z]) => u32::from_le_bytes([w, x, y, z]),
        _ => 0,
    }
}

/// Little-endian `f32` at byte offset `at` (0 past the end; callers check lengths at parse).
pub(crate) fn f32_le(b: &[u8], at: usize) -> f32 {
    f32::from_bits(u32_le(b, at))
}
