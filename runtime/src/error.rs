//! Typed errors of the runtime. Small `Copy` enums with fields, no allocation; every
//! variant says what was wrong and what was accepted.
use core::fmt;

/// Why a blob was refused by [`Policy::parse`](crate::Policy::parse).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum BlobError {
    /// Shorter than the fixed prefix and CRC, or than a length field claims.
    Truncated {
        /// Bytes needed at least.
        needed: usize,
        /// Bytes present.
        actual: usize,
    },
    /// The first four bytes are not `GNRL`.
    BadMagic {
        /// What was found.
        found: [u8; 4],
    },
    /// A format version this runtime does not read.
    UnsupportedVersion {
        /// Version in the blob.
        found: u16,
        /// Version this runtime reads.
        supported: u16,
    },
    /// The CRC-32 over the blob does not match the stored one.
    CrcMismatch {
        /// CRC stored in the blob.
        stored: u32,
        /// CRC computed over the bytes.
        computed: u32,
    },
    /// Bytes after the declared end (before the CRC).
    TrailingBytes {
        /// How many.
        count: usize,
    },
    /// The postcard header does not decode (at the named field).
    Malformed {
        /// Field being decoded.
        field: &'static str,
    },
    /// A dimension exceeds this build's compile-time capacity.
    OverCapacity {
        /// Which dimension.
        what: &'static str,
        /// Value in the blob.
        value: usize,
        /// Capacity of this build.
        capacity: usize,
    },
    /// A dimension that must be positive is zero, or an invalid enum code.
    BadValue {
        /// Which field.
        what: &'static str,
        /// Its value.
        value: usize,
    },
    /// Topology inconsistent: an index out of range, a duplicate, a cycle or a wrong count.
    InconsistentTopology {
        /// What is inconsistent.
        what: &'static str,
        /// The offending index.
        index: usize,
    },
    /// A layer's stored shape does not match the architecture implied by the dimensions.
    ShapeMismatch {
        /// Which layer.
        layer: &'static str,
        /// Expected `[rows, cols, bias_rows]`.
        expected: [u16; 3],
        /// Found.
        found: [u16; 3],
    },
    /// The weight section length differs from what the shapes need.
    WeightLength {
        /// Bytes the shapes need.
        expected: usize,
        /// Bytes present.
        actual: usize,
    },
    /// A weight is NaN or infinite.
    NonFiniteWeight {
        /// Which layer.
        layer: &'static str,
        /// Index of the value within the layer (weights, then bias).
        index: usize,
    },
    /// An int8 layer's scale is not a finite number ≥ 0.
    BadScale {
        /// Which layer.
        layer: &'static str,
        /// Index of the scale within the layer (the weight scales, then the bias scales).
        index: usize,
    },
    /// A control range or threshold that is NaN, infinite or out of order.
    BadParameter {
        /// Which parameter.
        what: &'static str,
    },
}

impl fmt::Display for BlobError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            BlobError::Truncated { needed, actual } => write!(f, "blob truncated: needs at least {needed} bytes, has {actual}"),
            BlobError::BadMagic { found } => write!(f, "not a gnrel blob: magic {found:02x?}, expected \"GNRL\""),
            BlobError::UnsupportedVersion { found, supported } => {
                write!(f, "unsupported blob format version {found}; this runtime reads versions 1 to {supported}")
            }
            BlobError::CrcMismatch { stored, computed } => {
                write!(f, "blob CRC mismatch: stored {stored:#010x}, computed {computed:#010x} (corrupted)")
            }
            BlobError::TrailingBytes { count } => write!(f, "blob has {count} unexpected bytes after the weights"),
            BlobError::Malformed { field } => write!(f, "blob header malformed at field '{field}'"),
            BlobError::OverCapacity { what, value, capacity } => {
                write!(
                    f,
                    "blob needs {what} = {value}, this runtime was built for at most {capacity} \
                     (build it with larger capacities: the const parameters of Policy<'_, N, E, W, F, A>)"
                )
            }
            BlobError::BadValue { what, value } => write!(f, "blob field '{what}' has invalid value {value}"),
            BlobError::InconsistentTopology { what, index } => write!(f, "blob topology inconsistent: {what} (index {index})"),
            BlobError::ShapeMismatch { layer, expected, found } => {
                write!(f, "layer {layer} has shape {found:?}, the architecture needs {expected:?} ([rows, cols, bias rows])")
            }
            BlobError::WeightLength { expected, actual } => write!(f, "weight section is {actual} bytes, the shapes need {expected}"),
            BlobError::NonFiniteWeight { layer, index } => write!(f, "layer {layer} value {index} is NaN or infinite"),
            BlobError::BadScale { layer, index } => write!(f, "layer {layer} int8 scale {index} is not a finite number ≥ 0"),
            BlobError::BadParameter { what } => write!(f, "blob parameter '{what}' is not finite or out of order"),
        }
    }
}

/// Why an observation was refused by [`Policy::act`](crate::Policy::act).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum ObsError {
    /// The observation has the wrong length.
    WrongLength {
        /// Length the policy needs.
        expected: usize,
        /// Length given.
        actual: usize,
    },
    /// Element `index` is NaN or ±∞. No action is computed; the caller must fall back to a
    /// safe action (see [`Policy::safe_action`](crate::Policy::safe_action)).
    NonFinite {
        /// The first offending element.
        index: usize,
    },
    /// Every element is finite, but so large that the network overflowed (μ is not finite);
    /// treated like [`ObsError::NonFinite`].
    Overflow,
}

impl fmt::Display for ObsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            ObsError::WrongLength { expected, actual } => write!(f, "observation has {actual} elements, the policy needs {expected}"),
            ObsError::NonFinite { index } => write!(f, "observation element {index} is NaN or infinite"),
            ObsError::Overflow => write!(f, "observation is finite but overflows the network (non-finite mean)"),
        }
    }
}

/// Errors of the runtime's calls after loading.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RunError {
    /// A bad observation.
    Obs(ObsError),
    /// `relevance`/`log_std` called before a successful `act` on this workspace.
    NoForwardPass,
    /// A component or joint index out of range.
    UnknownIndex {
        /// What was indexed.
        what: &'static str,
        /// The index.
        index: usize,
        /// How many exist.
        count: usize,
    },
    /// Severity asked of an accumulator that has seen no step.
    EmptyAccumulator,
    /// The workspace was last used with another policy's dimensions.
    WorkspaceMismatch,
    /// A relevance rule with a non-finite or non-positive ε, or a non-finite α or β.
    BadRule,
    /// No component (sensor fault) or actuator/joint (actuator fault) has the given name.
    UnknownName {
        /// What was looked up: `"component"` or `"actuator or joint"`.
        what: &'static str,
    },
    /// A fault mode of the other kind (noisy and biased are sensor modes, weak an actuator
    /// mode), or a strength out of range (σ finite ≥ 0, b finite, k in \[0, 1\]).
    BadMode,
    /// The blob has no detector profile (`gnrel calibrate --detector` writes one).
    NoDetector,
    /// A dimension of the blob exceeds a capacity of the caller's type (e.g. a detector's).
    OverCapacity {
        /// Which capacity.
        what: &'static str,
        /// The blob's value.
        value: usize,
        /// The capacity.
        capacity: usize,
    },
    /// A build of the float passes this CPU or OS cannot run ([`crate::Kernels::available`]).
    KernelsUnavailable {
        /// The build's name.
        kernels: &'static str,
    },
}

impl From<ObsError> for RunError {
    fn from(e: ObsError) -> Self {
        RunError::Obs(e)
    }
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            RunError::Obs(e) => e.fmt(f),
            RunError::NoForwardPass => write!(f, "no forward pass in this workspace: call act first"),
            RunError::UnknownIndex { what, index, count } => write!(f, "{what} index {index} out of range (0..{count})"),
            RunError::EmptyAccumulator => write!(f, "the accumulator has seen no step"),
            RunError::WorkspaceMismatch => write!(f, "workspace holds another policy's forward pass"),
            RunError::BadRule => write!(f, "relevance rule needs a finite ε > 0 (or finite α, β)"),
            RunError::UnknownName { what } => write!(f, "no {what} of this policy has that name"),
            RunError::NoDetector => write!(f, "the blob has no detector profile: write one with `gnrel calibrate --detector`"),
            RunError::OverCapacity { what, value, capacity } => write!(f, "{what}: {value} over this build's capacity {capacity}"),
            RunError::KernelsUnavailable { kernels } => write!(f, "this CPU cannot run the {kernels} kernels"),
            RunError::BadMode => {
                write!(f, "fault mode does not apply: noisy (σ ≥ 0) and bias are sensor modes, weak (0 ≤ k ≤ 1) an actuator mode")
            }
        }
    }
}

impl core::error::Error for BlobError {}
impl core::error::Error for ObsError {}
impl core::error::Error for RunError {}

impl BlobError {
    /// A section parameter out of its range.
    pub(crate) const fn bad(what: &'static str) -> Self {
        BlobError::BadParameter { what }
    }
}
