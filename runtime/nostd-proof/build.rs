//! 1. Link the binary (only: global rustflags would break build scripts) without the C start
//!    files, since it brings its own `_start`; libc still provides memcpy/memset and `_exit`.
//! 2. Write a HalfCheetah-sized blob (8 nodes, 7 edges, 6 edge features, width 64, 6 actions,
//!    the HalfCheetah-v5 observation map) with deterministic pseudo-random weights into
//!    `OUT_DIR`, so the stack is measured at a real size without committing 200 KB.
use gnrel_runtime::write::{ActionSpec, BlobSpec, encode, encoded_len};
use gnrel_runtime::{Aggregation, Dims};

fn main() {
    println!("cargo::rustc-link-arg-bins=-nostartfiles");
    println!("cargo::rustc-link-arg-bins=-lc");
    println!("cargo::rerun-if-changed=build.rs");

    let dims = Dims { nodes: 8, edges: 7, edge_in: 6, node_in: 0, width: 64, actions: 6, obs: 17, components: 7 };
    let senders = [0u16, 1, 2, 3, 1, 5, 6];
    let receivers = [1u16, 2, 3, 4, 5, 6, 7];
    // HalfCheetah-v5: rootz, rooty, 6 joint angles, then 3 root and 6 joint velocities.
    let mut obs_slot = vec![1u16, 2];
    obs_slot.extend((1..7).map(|e| e * 6));
    obs_slot.extend([3, 4, 5]);
    obs_slot.extend((1..7).map(|e| e * 6 + 3));
    let obs_component: Vec<u16> = obs_slot.iter().map(|s| s / 6).collect();
    let names = ["torso", "bthigh", "bshin", "bfoot", "fthigh", "fshin", "ffoot"];
    let actions: Vec<ActionSpec<'_>> =
        (1..7).map(|c| ActionSpec { actuator: names[c], joint: names[c], component: c as u16, ctrl_lo: -1.0, ctrl_hi: 1.0 }).collect();
    let mut state = 0x2545_F491_4F6C_DD1Du64;
    let layers: Vec<Vec<f32>> = dims
        .layer_shapes()
        .iter()
        .map(|[r, c, b]| {
            let scale = (2.0 / *r as f32).sqrt();
            (0..(r + b) * c)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    ((state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0) * scale
                })
                .collect()
        })
        .collect();
    let spec = BlobSpec {
        robot: "HalfCheetah-v5",
        aggregation: Aggregation::Sum,
        dims,
        senders: &senders,
        receivers: &receivers,
        obs_slot: &obs_slot,
        obs_component: &obs_component,
        components: &names,
        actions: &actions,
        thresholds: gnrel_runtime::blob::DEFAULT_THRESHOLDS,
        epsilon: gnrel_runtime::blob::DEFAULT_EPSILON,
        layers: [0, 1, 2, 3, 4, 5, 6, 7].map(|l| layers[l].as_slice()),
        fault_table: &[],
        detector: &[],
        robot_file: &[],
        model: &[],
        weights: gnrel_runtime::WeightType::F32,
    };
    let mut blob = vec![0u8; encoded_len(&spec).expect("length")];
    encode(&spec, &mut blob).expect("encode");
    let out = std::path::PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR")).join("cheetah64.gnrl");
    std::fs::write(out, blob).expect("write blob");
}
