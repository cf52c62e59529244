//! The blob format: round trip, an independent writer (serde + postcard) that must produce
//! the same bytes, every error path, and the golden `testdata/tiny.gnrl`.
mod common;
use common::{Net, blob, leak, random_net, random_obs};
use gnrel_runtime::blob::{FORMAT_VERSION, FORMAT_VERSION_NO_TABLE, FORMAT_VERSION_ROBOT_FILE, PREFIX_LEN};
use gnrel_runtime::{BlobError, ObsError, Policy, RunError, Workspace, crc32};
use serde::Serialize;

type P = Policy<'static, 9, 8, 16, 5, 4>;

fn net() -> Net {
    random_net(42, 6, 3, 2, 8, 3, gnrel_runtime::Aggregation::Mean, 0.2)
}

/// The header as a serde struct: what postcard itself makes of the format's field list.
#[derive(Serialize)]
struct Header<'a> {
    robot: &'a str,
    aggregation: u8,
    dims: [u16; 8],
    senders: &'a [u8],
    receivers: &'a [u8],
    obs_slot: &'a [u8],
    obs_component: &'a [u8],
    components: Seq<&'a str>,
    actions: Seq<(&'a str, &'a str, u16, f32, f32)>,
    thresholds: [f32; 3],
    epsilon: f32,
    shapes: [[u16; 3]; 8],
    weights_len: u32,
}

/// A list whose length the header's dimensions give: a tuple, without a length prefix.
struct Seq<T>(Vec<T>);

impl<T: Serialize> Serialize for Seq<T> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(self.0.len())?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

fn same_bytes(a: &[u8], b: &[u8]) {
    let first = a.iter().zip(b).position(|(x, y)| x != y);
    assert!(first.is_none() && a.len() == b.len(), "blobs differ at byte {first:?} (lengths {} and {})", a.len(), b.len());
}

fn le(t: &[u16]) -> Vec<u8> {
    t.iter().flat_map(|v| v.to_le_bytes()).collect()
}

/// Builds a blob from parts with serde + postcard; `edit` may change the header first.
fn independent_blob(n: &Net, edit: impl FnOnce(&mut Header<'_>)) -> Vec<u8> {
    let d = n.dims();
    let (s, r, os, oc) = (le(&n.topology.senders), le(&n.topology.receivers), le(&n.topology.obs_slot), le(&n.topology.obs_component));
    let weights: Vec<u8> = n.layers.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    let mut h = Header {
        robot: &n.topology.robot,
        aggregation: n.aggregation as u8,
        dims: [d.nodes, d.edges, d.edge_in, d.node_in, d.width, d.actions, d.obs, d.components].map(|v| v as u16),
        senders: &s,
        receivers: &r,
        obs_slot: &os,
        obs_component: &oc,
        components: Seq(n.topology.components.iter().map(String::as_str).collect()),
        actions: Seq(n
            .topology
            .actions
            .iter()
            .map(|a| (a.actuator.as_str(), a.joint.as_str(), a.component, a.ctrl[0], a.ctrl[1]))
            .collect()),
        thresholds: n.topology.thresholds,
        epsilon: n.topology.epsilon,
        shapes: d.layer_shapes().map(|s| s.map(|v| v as u16)),
        weights_len: weights.len() as u32,
    };
    edit(&mut h);
    let header = postcard::to_allocvec(&h).expect("postcard");
    let mut blob = b"GNRL".to_vec();
    blob.extend(FORMAT_VERSION_NO_TABLE.to_le_bytes());
    blob.extend((header.len() as u32).to_le_bytes());
    blob.extend(&header);
    while !blob.len().is_multiple_of(4) {
        blob.push(0);
    }
    blob.extend(weights);
    let crc = crc32(&blob);
    blob.extend(crc.to_le_bytes());
    blob
}

fn refix_crc(blob: &mut [u8]) {
    let n = blob.len() - 4;
    let crc = crc32(&blob[..n]);
    blob[n..].copy_from_slice(&crc.to_le_bytes());
}

fn parse(blob: Vec<u8>) -> Result<P, BlobError> {
    P::parse(leak(blob))
}

#[test]
fn writer_matches_an_independent_postcard_writer() {
    let n = net();
    same_bytes(&blob(&n), &independent_blob(&n, |_| {}));
}

#[test]
fn round_trip_keeps_everything() {
    let n = net();
    let blob = blob(&n);
    let p = parse(blob.clone()).expect("parse");
    assert_eq!(p.robot(), "Test-v0");
    assert_eq!(*p.dims(), n.dims());
    assert_eq!(p.components(), n.topology.components.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(p.actions()[2].actuator, "act2");
    assert_eq!(p.thresholds(), n.topology.thresholds);
    for i in 0..n.dims().obs {
        assert_eq!(p.obs_slot(i), Some(n.topology.obs_slot[i] as usize));
    }
    // Weights are not copied: the layer slices point into the blob.
    let size = core::mem::size_of::<P>();
    assert!(size < 1280, "Policy holds no weights ({size} bytes)");
    // Blob size is the weights plus a small header.
    let weights = 4 * n.dims().parameters();
    assert!(blob.len() <= weights + 512, "{} bytes for {} of weights", blob.len(), weights);
}

/// A robot file's digest makes the blob format 4 (header field 15), read back as written and
/// re-encoded to the same bytes; without one the blob stays the lower version it was.
#[test]
fn robot_file_digest_round_trips_as_format_4() {
    let mut n = net();
    let plain = blob(&n);
    assert_eq!(u16::from_le_bytes([plain[4], plain[5]]), FORMAT_VERSION_NO_TABLE);
    assert_eq!(parse(plain).expect("parse").robot_file(), None);
    n.topology.robot_file = (0..32).collect();
    let b = blob(&n);
    assert_eq!(u16::from_le_bytes([b[4], b[5]]), FORMAT_VERSION_ROBOT_FILE);
    let p = parse(b.clone()).expect("parse");
    assert_eq!(p.robot_file().map(|d| d.to_vec()), Some((0..32).collect::<Vec<u8>>()));
    same_bytes(&gnrel_reference::PolicyWeights::from_policy(&p).to_blob().expect("re-encode"), &b);
    // A digest of another length is refused by the writer, and by the reader.
    n.topology.robot_file = vec![1; 31];
    assert!(n.to_blob().is_err(), "a 31-byte digest must not be written");
    let mut bad = b.clone();
    let at = bad.windows(33).position(|w| w[0] == 32 && w[1..] == (0..32).collect::<Vec<u8>>()[..]).expect("the digest field");
    bad[at] = 31;
    // The header is one byte shorter in content, not in length: the reader finds the field
    // malformed or the header's end wrong, never a digest.
    refix_crc(&mut bad);
    assert!(parse(bad).is_err());
}

/// A model digest makes the blob format 6 (header field 17) whatever its weight type, read
/// back as written and re-encoded to the same bytes; a digest of another length is refused by
/// the writer and the reader.
#[test]
fn model_digest_round_trips_as_format_6() {
    for weights in [gnrel_runtime::WeightType::F32, gnrel_runtime::WeightType::Int8] {
        let mut n = net();
        n.weights = weights;
        assert_eq!(parse(blob(&n)).expect("parse").model(), None);
        n.topology.model = (100..132).collect();
        let b = blob(&n);
        assert_eq!(u16::from_le_bytes([b[4], b[5]]), FORMAT_VERSION);
        let p = parse(b.clone()).expect("parse");
        assert_eq!(p.model().map(|d| d.to_vec()), Some((100..132).collect::<Vec<u8>>()));
        assert_eq!(p.weight_type(), weights);
        same_bytes(&gnrel_reference::PolicyWeights::from_policy(&p).to_blob().expect("re-encode"), &b);
        n.topology.model = vec![1; 33];
        assert!(n.to_blob().is_err(), "a 33-byte digest must not be written");
        let mut bad = b.clone();
        let at = bad.windows(33).position(|w| w[0] == 32 && w[1..] == (100..132).collect::<Vec<u8>>()[..]).expect("the digest field");
        bad[at] = 31;
        refix_crc(&mut bad);
        assert!(parse(bad).is_err());
    }
}

#[test]
fn golden_tiny_blob_is_current() {
    // runtime/testdata/tiny.gnrl backs the crate docs and the no_std proof binary.
    let n = random_net(7, 4, 2, 0, 8, 2, gnrel_runtime::Aggregation::Sum, 0.1);
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/testdata/tiny.gnrl");
    let blob = blob(&n);
    if std::env::var_os("GNREL_BLESS").is_some() {
        std::fs::write(path, &blob).expect("write golden");
    }
    let golden = std::fs::read(path).expect("testdata/tiny.gnrl (regenerate with GNREL_BLESS=1)");
    // Stale? Regenerate with GNREL_BLESS=1 cargo test -p gnrel-runtime --test blob.
    same_bytes(&golden, &blob);
    Policy::<4, 3, 8, 2, 2>::parse(leak(golden)).expect("golden parses at its own capacity");
}

#[test]
fn framing_errors() {
    let good = blob(&net());
    assert!(matches!(parse(good[..5].to_vec()), Err(BlobError::Truncated { .. })));
    let mut b = good.clone();
    b[0] = b'X';
    assert!(matches!(parse(b), Err(BlobError::BadMagic { found }) if &found == b"XNRL"));
    let mut b = good.clone();
    b[4] = 7;
    assert_eq!(parse(b).map(|_| ()), Err(BlobError::UnsupportedVersion { found: 7, supported: FORMAT_VERSION }));
    let mut b = good.clone();
    let mid = b.len() / 2;
    b[mid] ^= 0x40;
    assert!(matches!(parse(b), Err(BlobError::CrcMismatch { .. })));
    for cut in [PREFIX_LEN + 4, good.len() / 2, good.len() - 1] {
        let e = parse(good[..cut].to_vec()).map(|_| ());
        assert!(matches!(e, Err(BlobError::Truncated { .. }) | Err(BlobError::CrcMismatch { .. })), "cut at {cut}: {e:?}");
    }
    // Header length pointing past the end.
    let mut b = good.clone();
    b[6..10].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(matches!(parse(b), Err(BlobError::Truncated { .. })));
    // Extra bytes before the CRC.
    let mut b = good.clone();
    let n = b.len() - 4;
    b.splice(n..n, [0u8; 4]);
    refix_crc(&mut b);
    assert_eq!(parse(b).map(|_| ()), Err(BlobError::TrailingBytes { count: 4 }));
}

#[test]
fn capacity_is_enforced() {
    let b = leak(blob(&net()));
    assert_eq!(Policy::<5, 8, 16, 5, 4>::parse(b).map(|_| ()), Err(BlobError::OverCapacity { what: "nodes", value: 6, capacity: 5 }));
    assert_eq!(Policy::<9, 4, 16, 5, 4>::parse(b).map(|_| ()), Err(BlobError::OverCapacity { what: "edges", value: 5, capacity: 4 }));
    assert_eq!(Policy::<9, 8, 4, 5, 4>::parse(b).map(|_| ()), Err(BlobError::OverCapacity { what: "width", value: 8, capacity: 4 }));
    assert_eq!(Policy::<9, 8, 16, 2, 4>::parse(b).map(|_| ()), Err(BlobError::OverCapacity { what: "edge_in", value: 3, capacity: 2 }));
    assert_eq!(Policy::<9, 8, 16, 5, 2>::parse(b).map(|_| ()), Err(BlobError::OverCapacity { what: "actions", value: 3, capacity: 2 }));
}

#[test]
fn header_errors() {
    let n = net();
    let e = |edit: fn(&mut Header<'_>)| parse(independent_blob(&n, edit)).map(|_| ());
    assert_eq!(e(|h| h.aggregation = 7), Err(BlobError::BadValue { what: "aggregation", value: 7 }));
    assert_eq!(e(|h| h.dims[4] = 0), Err(BlobError::BadValue { what: "width", value: 0 }));
    assert!(matches!(
        e(|h| h.senders = &[9, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
        Err(BlobError::InconsistentTopology { what: "edge endpoint is not a node", .. })
    ));
    assert!(matches!(
        e(|h| h.senders = &[1, 0, 0, 0, 0, 0, 0, 0, 0, 0]),
        Err(BlobError::InconsistentTopology { what: "edge is a self-loop", index: 0 })
    ));
    assert!(matches!(e(|h| h.senders = &[0, 0]), Err(BlobError::Malformed { field: "senders" })));
    assert!(matches!(e(|h| h.obs_slot = &[0, 0, 0, 0]), Err(BlobError::Malformed { field: "obs_slot" })));
    assert!(matches!(
        e(|h| h.shapes[3] = [8, 8, 1]),
        Err(BlobError::ShapeMismatch { layer: "edge2", expected: [8, 8, 5], found: [8, 8, 1] })
    ));
    assert!(matches!(e(|h| h.weights_len += 4), Err(BlobError::WeightLength { .. })));
    assert_eq!(e(|h| h.thresholds = [0.5, 0.4, 0.9]), Err(BlobError::BadParameter { what: "thresholds" }));
    assert_eq!(e(|h| h.epsilon = f32::NAN), Err(BlobError::BadParameter { what: "epsilon" }));
    assert_eq!(e(|h| h.actions.0[0].3 = 2.0), Err(BlobError::BadParameter { what: "ctrl range" }));
    assert!(matches!(
        e(|h| h.actions.0[1].2 = 99),
        Err(BlobError::InconsistentTopology { what: "action component out of range", index: 1 })
    ));
    assert!(matches!(
        e(|h| {
            h.components.0.pop();
        }),
        Err(BlobError::Malformed { .. })
    ));
}

#[test]
fn observation_map_errors() {
    let mut n = net();
    n.topology.obs_slot[3] = n.topology.obs_slot[2];
    assert!(matches!(parse(blob(&n)), Err(BlobError::InconsistentTopology { what: "two observation elements share a slot", index: 3 })));
    let mut n = net();
    n.topology.obs_slot[0] = 999;
    assert!(matches!(parse(blob(&n)), Err(BlobError::InconsistentTopology { what: "observation slot out of range", index: 0 })));
    let mut n = net();
    n.topology.obs_component[1] = 50;
    assert!(matches!(parse(blob(&n)), Err(BlobError::InconsistentTopology { what: "observation component out of range", index: 1 })));
}

#[test]
fn non_finite_weights_are_refused() {
    for (layer, bad) in [(0, f32::NAN), (4, f32::INFINITY), (7, f32::NEG_INFINITY)] {
        let mut n = net();
        n.layers[layer][1] = bad;
        let e = parse(blob(&n)).map(|_| ());
        assert_eq!(e, Err(BlobError::NonFiniteWeight { layer: gnrel_runtime::blob::LAYER_NAMES[layer], index: 1 }));
    }
}

#[test]
fn bad_observations_never_reach_the_torques() {
    let n = net();
    let p = parse(blob(&n)).expect("parse");
    let mut ws = Workspace::new();
    let mut obs = random_obs(&n, 1);
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        obs[4] = bad;
        assert_eq!(p.act(&obs, &mut ws).map(|_| ()), Err(RunError::Obs(ObsError::NonFinite { index: 4 })));
    }
    assert_eq!(p.act(&obs[..3], &mut ws).map(|_| ()), Err(RunError::Obs(ObsError::WrongLength { expected: n.dims().obs, actual: 3 })));
    let mut safe = [1.0; 4];
    p.safe_action(&mut safe);
    assert_eq!(safe, [0.0; 4]);
    // Huge but finite inputs that overflow inside the network are refused, not passed on.
    let huge = vec![f32::MAX; n.dims().obs];
    match p.act(&huge, &mut ws) {
        Ok(a) => assert!(a.iter().all(|x| x.is_finite())),
        Err(e) => assert_eq!(e, RunError::Obs(ObsError::Overflow)),
    }
    assert!(p.act(&huge, &mut ws).is_err(), "f32::MAX inputs overflow this network");
}

#[test]
fn every_error_has_a_message_naming_the_problem() {
    let msgs = [
        BlobError::BadMagic { found: *b"ABCD" }.to_string(),
        BlobError::OverCapacity { what: "nodes", value: 9, capacity: 8 }.to_string(),
        BlobError::CrcMismatch { stored: 1, computed: 2 }.to_string(),
    ];
    assert!(msgs[0].contains("GNRL") && msgs[1].contains("at most 8") && msgs[2].contains("corrupted"), "{msgs:?}");
}
