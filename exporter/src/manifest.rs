//! The blob's companions: `FILE.manifest.json` (what the blob is and where it came from) and
//! the open JSON dump of topology and weights (schema: `docs/policy-json.md`).
use crate::PolicyWeights;
use gnrel_runtime::blob::{FORMAT_VERSION, LAYER_NAMES};
use serde_json::{Value, json};
use sha2::{Digest, Sha256};

/// Version of the JSON dump's schema.
pub const JSON_SCHEMA_VERSION: u32 = 1;

fn graph_json(p: &PolicyWeights) -> Value {
    let t = &p.topology;
    json!({
        "nodes": t.nodes,
        "edges": t.edges(),
        "senders": t.senders,
        "receivers": t.receivers,
        "edge_in": t.edge_in,
        "node_in": t.node_in,
        "components": t.components,
        "obs_slot": t.obs_slot,
        "obs_component": t.obs_component,
        "actions": t.actions.iter().map(|a| json!({"actuator": a.actuator, "joint": a.joint, "component": a.component, "ctrl": a.ctrl})).collect::<Vec<_>>(),
    })
}

/// The manifest of `blob` (the bytes `p.to_blob()` wrote); `provenance` is the caller's record
/// of where the weights came from (steps, seed, evaluation returns, source checkpoint).
pub fn manifest(p: &PolicyWeights, blob: &[u8], provenance: Value) -> Value {
    let d = p.dims();
    let shapes = d.layer_shapes();
    let params: usize = shapes.iter().map(|[r, c, b]| (r + b) * c).sum();
    let crc = blob.len().checked_sub(4).map(|i| u32::from_le_bytes([blob[i], blob[i + 1], blob[i + 2], blob[i + 3]]));
    json!({
        "format": "gnrl",
        "format_version": FORMAT_VERSION,
        "environment": p.topology.robot,
        "aggregation": p.aggregation.name(),
        "width": p.width,
        "graph": graph_json(p),
        "layers": LAYER_NAMES.iter().zip(shapes).map(|(n, [r, c, b])| json!({"name": n, "rows": r, "cols": c, "bias_rows": b})).collect::<Vec<_>>(),
        "parameters": params,
        "bytes": blob.len(),
        "bytes_over_4x_parameters": blob.len() as i64 - 4 * params as i64,
        "crc32": crc.map(|c| format!("{c:08x}")),
        "sha256": format!("{:x}", Sha256::digest(blob)),
        "provenance": provenance,
    })
}

/// The open dump: topology, maps, names and every layer as nested arrays,
/// `weight[i][j]` from input `i` to output `j` (`numpy.array(layer["weight"])` is `rows × cols`;
/// `y = x @ W + bias[item]`).
pub fn json_dump(p: &PolicyWeights) -> Value {
    let d = p.dims();
    let layers: Vec<Value> = LAYER_NAMES
        .iter()
        .zip(d.layer_shapes())
        .zip(&p.layers)
        .map(|((name, [r, c, b]), v)| {
            let rows = |from: usize, n: usize| (0..n).map(|i| v[(from + i) * c..(from + i + 1) * c].to_vec()).collect::<Vec<_>>();
            json!({"name": name, "rows": r, "cols": c, "bias_rows": b, "weight": rows(0, r), "bias": rows(r, b)})
        })
        .collect();
    json!({
        "schema": "gnrel-policy-json",
        "schema_version": JSON_SCHEMA_VERSION,
        "blob_format_version": FORMAT_VERSION,
        "environment": p.topology.robot,
        "aggregation": p.aggregation.name(),
        "width": p.width,
        "graph": graph_json(p),
        "thresholds": p.topology.thresholds,
        "epsilon": p.topology.epsilon,
        "action": "centre + half * tanh(mean), centre = (lo + hi) / 2, half = (hi - lo) / 2",
        "log_std": "raw head output; the trainer's log sigma is -5 + 3.5 * (tanh(raw) + 1)",
        "layers": layers,
    })
}
