//! The policy artifact as one product: a blob, its manifest beside it and optionally the open
//! JSON dump, written whole or not at all ([`write_product`]); and a blob's thresholds replaced
//! with its weights checked unchanged ([`with_thresholds`], what `gnrel calibrate` writes).
use crate::manifest::{Manifest, PolicyJson};
use crate::{ExportError, PolicyWeights};
use gnrel_files::{IoError, Staged, commit_all};
use gnrel_runtime::BlobError;
use gnrel_runtime::host::HostPolicy;
use std::path::{Path, PathBuf};

/// The manifest path of a blob: `FILE.gnrl` → `FILE.manifest.json`.
pub fn manifest_path(blob: &Path) -> PathBuf {
    blob.with_extension("manifest.json")
}

/// Writes `blob` to `out` with `manifest` at [`manifest_path`]`(out)` and, when `json` is
/// given, the open JSON dump of `weights` there, as one product: every part is staged
/// (written and synced beside its destination) before any is renamed, the blob last.
pub fn write_product(weights: &PolicyWeights, out: &Path, blob: &[u8], manifest: &Manifest, json: Option<&Path>) -> Result<(), IoError> {
    let mut parts = Vec::new();
    if let Some(j) = json {
        parts.push(Staged::holding(j, PolicyJson::of(weights).to_json().as_bytes())?);
    }
    parts.push(Staged::holding(&manifest_path(out), manifest.to_json().as_bytes())?);
    parts.push(Staged::holding(out, blob)?);
    commit_all(parts)
}

/// Why a blob could not be rewritten.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RewriteError {
    /// The weights could not be written as a blob.
    #[error(transparent)]
    Export(#[from] ExportError),
    /// The written blob does not parse (e.g. a threshold the format refuses).
    #[error("the rewritten blob does not parse: {0}")]
    Parse(BlobError),
    /// The written blob does not hold the input's weights (or their new type), thresholds and
    /// sections.
    #[error("the rewritten blob does not hold the input's weights, thresholds and sections")]
    Changed,
}

/// `policy`'s weights re-encoded as `weights` (`gnrel export BLOB --weights T`), everything else
/// kept, and their blob, parsed back and checked to hold that type and the same tables and
/// sections.
pub fn re_encode(policy: &HostPolicy<'_>, weights: gnrel_runtime::WeightType) -> Result<(PolicyWeights, Vec<u8>), RewriteError> {
    let mut w = PolicyWeights::from_policy(policy);
    w.weights = weights;
    let blob = w.to_blob()?;
    let same = {
        let check = HostPolicy::parse(&blob).map_err(RewriteError::Parse)?;
        check.weight_type() == weights && PolicyWeights::from_policy(&check).topology == w.topology
    };
    if !same {
        return Err(RewriteError::Changed);
    }
    Ok((w, blob))
}

/// `policy`'s weights with severity thresholds `thresholds`, and their blob: everything but the
/// thresholds copied (its fault table and detector too), and the written blob parsed back and
/// checked to hold the same weights.
pub fn with_thresholds(policy: &HostPolicy<'_>, thresholds: [f32; 3]) -> Result<(PolicyWeights, Vec<u8>), RewriteError> {
    rewrite(policy, thresholds, Sections::of(policy))
}

/// The optional sections of a blob, as bytes (empty: none).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Sections {
    /// The measured fault table (`gnrel_runtime::table`).
    pub table: Vec<u8>,
    /// The detector profile (`gnrel_runtime::detect`).
    pub detector: Vec<u8>,
}

impl Sections {
    /// `policy`'s own.
    pub fn of(policy: &HostPolicy<'_>) -> Self {
        Sections {
            table: policy.fault_table().map_or_else(Vec::new, |t| t.bytes().to_vec()),
            detector: policy.detector().map_or_else(Vec::new, |d| d.bytes().to_vec()),
        }
    }
}

/// `policy`'s weights with `thresholds` and the optional `sections`, and their blob, parsed
/// back and checked to hold the same weights, thresholds and sections.
pub fn rewrite(policy: &HostPolicy<'_>, thresholds: [f32; 3], sections: Sections) -> Result<(PolicyWeights, Vec<u8>), RewriteError> {
    let mut weights = PolicyWeights::from_policy(policy);
    weights.topology.thresholds = thresholds;
    weights.topology.fault_table = sections.table;
    weights.topology.detector = sections.detector;
    let blob = weights.to_blob()?;
    let same = {
        let check = HostPolicy::parse(&blob).map_err(RewriteError::Parse)?;
        PolicyWeights::from_policy(&check).layers == weights.layers
            && check.thresholds() == thresholds
            && Sections::of(&check) == Sections { table: weights.topology.fault_table.clone(), detector: weights.topology.detector.clone() }
    };
    if !same {
        return Err(RewriteError::Changed);
    }
    Ok((weights, blob))
}
