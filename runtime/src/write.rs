//! Writing blobs (the format is specified in [`crate::blob`]).
//!
//! No allocation: [`encoded_len`] says how many bytes [`encode`] needs, and [`encode`] fills
//! a caller's buffer. The exporter wraps these in a `Vec`; an on-robot tool could write
//! into a static buffer. The header is written in postcard's wire format (varints, raw
//! little-endian `f32`, length-prefixed strings) and read back with postcard itself.
use crate::blob::{
    Aggregation, Dims, FORMAT_VERSION, FORMAT_VERSION_DETECTOR, FORMAT_VERSION_QUANTISED, FORMAT_VERSION_ROBOT_FILE, FORMAT_VERSION_TABLE,
    MAGIC, PREFIX_LEN,
};
use crate::crc::crc32;
use crate::quant::{MAX_INT8_ROWS, WeightType, f32_to_f16, int8_code, int8_scale};
use core::fmt;

/// One action element's description.
#[derive(Clone, Copy, Debug)]
pub struct ActionSpec<'s> {
    /// Actuator name.
    pub actuator: &'s str,
    /// Name of the joint it drives.
    pub joint: &'s str,
    /// Component index of that joint.
    pub component: u16,
    /// Control range low end.
    pub ctrl_lo: f32,
    /// Control range high end.
    pub ctrl_hi: f32,
}

/// Everything a blob holds, borrowed from the caller.
#[derive(Clone, Copy, Debug)]
pub struct BlobSpec<'s> {
    /// Gymnasium id of the environment.
    pub robot: &'s str,
    /// Aggregation of every layer.
    pub aggregation: Aggregation,
    /// Dimensions.
    pub dims: Dims,
    /// Sender node of each edge.
    pub senders: &'s [u16],
    /// Receiver node of each edge.
    pub receivers: &'s [u16],
    /// Slot code of each observation element (see the format).
    pub obs_slot: &'s [u16],
    /// Component of each observation element.
    pub obs_component: &'s [u16],
    /// Component names.
    pub components: &'s [&'s str],
    /// Action elements.
    pub actions: &'s [ActionSpec<'s>],
    /// Severity thresholds (minor, major, critical).
    pub thresholds: [f32; 3],
    /// Default LRP ε.
    pub epsilon: f32,
    /// Per layer, in blob order: the weight matrix then the bias, flattened.
    pub layers: [&'s [f32]; crate::blob::layer::COUNT],
    /// The fault table section ([`crate::table::encode`]); empty for none (then the blob is
    /// written in format version 1).
    pub fault_table: &'s [u8],
    /// The detector section ([`crate::profile::encode`]); empty for none (then the blob is
    /// written in format version 1 or 2).
    pub detector: &'s [u8],
    /// SHA-256 of the robot file of a robot from a user's file (32 bytes); empty for the
    /// built-in robots (then the blob is written in format version 1, 2 or 3).
    pub robot_file: &'s [u8],
    /// SHA-256 of the physical content of the model the policy was trained on (32 bytes);
    /// empty for none (then the blob is written in a format before 6).
    pub model: &'s [u8],
    /// What to store the weight matrices as ([`crate::quant`]): f32 keeps the blob in the
    /// lowest of formats 1–4 that holds it; f16 and int8 are format 5 (both are format 6 with a
    /// model digest), quantised here from the
    /// f32 values of `layers`.
    pub weights: WeightType,
}

/// Why a spec could not be encoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The output buffer is too small.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
    },
    /// A table's length does not match the dimensions.
    LengthMismatch {
        /// Which table.
        what: &'static str,
        /// Length needed.
        expected: usize,
        /// Length given.
        actual: usize,
    },
    /// A dimension does not fit the format's `u16`.
    TooLarge {
        /// Which dimension.
        what: &'static str,
    },
    /// A value cannot be stored in the chosen weight type (a weight beyond f16's range, a
    /// non-finite value, an int8 layer wider than [`MAX_INT8_ROWS`] inputs).
    NotRepresentable {
        /// Which layer.
        layer: &'static str,
        /// The weight type.
        weights: WeightType,
    },
}

impl fmt::Display for EncodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            EncodeError::BufferTooSmall { needed } => write!(f, "output buffer too small: {needed} bytes needed"),
            EncodeError::LengthMismatch { what, expected, actual } => {
                write!(f, "{what} has {actual} entries, the dimensions need {expected}")
            }
            EncodeError::TooLarge { what } => write!(f, "{what} does not fit in u16"),
            EncodeError::NotRepresentable { layer, weights } => {
                write!(
                    f,
                    "layer {layer} cannot be stored as {} (a value out of range, or more than {MAX_INT8_ROWS} inputs for int8)",
                    weights.name()
                )
            }
        }
    }
}

impl core::error::Error for EncodeError {}

/// Byte sink that counts when it has no buffer.
struct Sink<'o> {
    out: Option<&'o mut [u8]>,
    at: usize,
}

impl Sink<'_> {
    fn put(&mut self, bytes: &[u8]) {
        if let Some(out) = self.out.as_deref_mut()
            && let Some(dst) = out.get_mut(self.at..self.at + bytes.len())
        {
            dst.copy_from_slice(bytes);
        }
        self.at += bytes.len();
    }
    fn varint(&mut self, mut v: u64) {
        loop {
            let b = (v & 0x7F) as u8;
            v >>= 7;
            if v == 0 {
                self.put(&[b]);
                return;
            }
            self.put(&[b | 0x80]);
        }
    }
    fn str(&mut self, s: &str) {
        self.varint(s.len() as u64);
        self.put(s.as_bytes());
    }
    fn u16_table(&mut self, t: &[u16]) {
        self.varint(2 * t.len() as u64);
        for v in t {
            self.put(&v.to_le_bytes());
        }
    }
    fn f32(&mut self, v: f32) {
        self.put(&v.to_le_bytes());
    }
}

fn check(what: &'static str, expected: usize, actual: usize) -> Result<(), EncodeError> {
    if expected == actual { Ok(()) } else { Err(EncodeError::LengthMismatch { what, expected, actual }) }
}

fn dim(what: &'static str, v: usize) -> Result<u64, EncodeError> {
    u16::try_from(v).map(u64::from).map_err(|_| EncodeError::TooLarge { what })
}

fn header(spec: &BlobSpec<'_>, s: &mut Sink<'_>) -> Result<(), EncodeError> {
    let d = &spec.dims;
    s.str(spec.robot);
    s.put(&[spec.aggregation as u8]);
    for (what, v) in [
        ("nodes", d.nodes),
        ("edges", d.edges),
        ("edge_in", d.edge_in),
        ("node_in", d.node_in),
        ("width", d.width),
        ("actions", d.actions),
        ("obs", d.obs),
        ("components", d.components),
    ] {
        s.varint(dim(what, v)?);
    }
    s.u16_table(spec.senders);
    s.u16_table(spec.receivers);
    s.u16_table(spec.obs_slot);
    s.u16_table(spec.obs_component);
    for name in spec.components {
        s.str(name);
    }
    for a in spec.actions {
        s.str(a.actuator);
        s.str(a.joint);
        s.varint(u64::from(a.component));
        s.f32(a.ctrl_lo);
        s.f32(a.ctrl_hi);
    }
    for t in spec.thresholds {
        s.f32(t);
    }
    s.f32(spec.epsilon);
    for [r, c, b] in d.layer_shapes() {
        for v in [r, c, b] {
            s.varint(dim("layer shape", v)?);
        }
    }
    let weights: usize = d.layer_shapes().iter().map(|&[r, c, b]| spec.weights.layer_bytes(r, c, b)).sum();
    s.varint(u32::try_from(weights).map_err(|_| EncodeError::TooLarge { what: "weights" })?.into());
    let version = version_of(spec);
    if version >= FORMAT_VERSION_TABLE {
        s.varint(spec.fault_table.len() as u64);
        s.put(spec.fault_table);
    }
    if version >= FORMAT_VERSION_DETECTOR {
        s.varint(spec.detector.len() as u64);
        s.put(spec.detector);
    }
    if version >= FORMAT_VERSION_ROBOT_FILE {
        s.varint(spec.robot_file.len() as u64);
        s.put(spec.robot_file);
    }
    if version >= FORMAT_VERSION_QUANTISED {
        s.put(&[spec.weights as u8]);
    }
    if version >= FORMAT_VERSION {
        s.varint(spec.model.len() as u64);
        s.put(spec.model);
    }
    Ok(())
}

/// The lowest format version that holds what `spec` has ([`crate::blob`]).
pub fn version_of(spec: &BlobSpec<'_>) -> u16 {
    crate::blob::version_for(
        !spec.fault_table.is_empty(),
        !spec.detector.is_empty(),
        !spec.robot_file.is_empty(),
        spec.weights != WeightType::F32,
        !spec.model.is_empty(),
    )
}

fn validate(spec: &BlobSpec<'_>) -> Result<(), EncodeError> {
    let d = &spec.dims;
    check("senders", d.edges, spec.senders.len())?;
    check("receivers", d.edges, spec.receivers.len())?;
    check("obs_slot", d.obs, spec.obs_slot.len())?;
    check("obs_component", d.obs, spec.obs_component.len())?;
    check("components", d.components, spec.components.len())?;
    check("actions", d.actions, spec.actions.len())?;
    if !spec.robot_file.is_empty() {
        check("robot_file", 32, spec.robot_file.len())?;
    }
    if !spec.model.is_empty() {
        check("model", 32, spec.model.len())?;
    }
    for (l, (layer, [r, c, b])) in spec.layers.iter().zip(d.layer_shapes()).enumerate() {
        check("layer values", (r + b) * c, layer.len())?;
        let name = crate::blob::LAYER_NAMES[l];
        let refuse = EncodeError::NotRepresentable { layer: name, weights: spec.weights };
        match spec.weights {
            WeightType::F16 if layer.iter().any(|&v| f32_to_f16(v).is_none()) => return Err(refuse),
            WeightType::Int8 if r > MAX_INT8_ROWS || layer.iter().any(|v| !v.is_finite()) => return Err(refuse),
            _ => {}
        }
    }
    Ok(())
}

/// The int8 scale of column `j` of the `rows × cols` matrix `m`.
fn column_scale(m: &[f32], rows: usize, cols: usize, j: usize) -> f32 {
    int8_scale((0..rows).filter_map(|i| m.get(i * cols + j)).fold(0.0, |a: f32, v| a.max(v.abs())))
}

/// Writes one layer's values (`rows × cols` weights, then `bias_rows × cols` biases) as `ty`:
/// the weight cells, the bias cells, then (int8) the weight and the bias column scales.
fn put_layer(s: &mut Sink<'_>, ty: WeightType, values: &[f32], [rows, cols, bias_rows]: [usize; 3]) {
    let (w, b) = values.split_at((rows * cols).min(values.len()));
    match ty {
        WeightType::F32 => values.iter().for_each(|&v| s.f32(v)),
        // Checked representable by `validate`.
        WeightType::F16 => values.iter().for_each(|&v| s.put(&f32_to_f16(v).unwrap_or(0).to_le_bytes())),
        WeightType::Int8 => {
            for (m, r) in [(w, rows), (b, bias_rows)] {
                for i in 0..r {
                    for j in 0..cols {
                        let v = m.get(i * cols + j).copied().unwrap_or(0.0);
                        s.put(&[int8_code(v, column_scale(m, r, cols, j)) as u8]);
                    }
                }
            }
            for (m, r) in [(w, rows), (b, bias_rows)] {
                (0..cols).for_each(|j| s.f32(column_scale(m, r, cols, j)));
            }
        }
    }
}

fn write_all(spec: &BlobSpec<'_>, out: Option<&mut [u8]>) -> Result<usize, EncodeError> {
    validate(spec)?;
    let mut counter = Sink { out: None, at: 0 };
    header(spec, &mut counter)?;
    let header_len = counter.at;
    let mut s = Sink { out, at: 0 };
    s.put(&MAGIC);
    s.put(&version_of(spec).to_le_bytes());
    s.put(&u32::try_from(header_len).map_err(|_| EncodeError::TooLarge { what: "header" })?.to_le_bytes());
    header(spec, &mut s)?;
    debug_assert_eq!(s.at, PREFIX_LEN + header_len);
    while !s.at.is_multiple_of(4) {
        s.put(&[0]);
    }
    for (layer, shape) in spec.layers.iter().zip(spec.dims.layer_shapes()) {
        put_layer(&mut s, spec.weights, layer, shape);
    }
    let body = s.at;
    let crc = match s.out.as_deref() {
        Some(out) => out.get(..body).map(crc32).unwrap_or(0),
        None => 0,
    };
    s.put(&crc.to_le_bytes());
    Ok(s.at)
}

/// Bytes [`encode`] will write for `spec`.
pub fn encoded_len(spec: &BlobSpec<'_>) -> Result<usize, EncodeError> {
    write_all(spec, None)
}

/// Writes `spec` as a blob into `out`; returns the number of bytes written.
pub fn encode(spec: &BlobSpec<'_>, out: &mut [u8]) -> Result<usize, EncodeError> {
    let needed = encoded_len(spec)?;
    if out.len() < needed {
        return Err(EncodeError::BufferTooSmall { needed });
    }
    write_all(spec, Some(&mut out[..needed]))
}
