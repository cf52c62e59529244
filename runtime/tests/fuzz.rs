//! Arbitrary and mutated bytes fed to the parser, then (when they parse) to act and
//! relevance: never a panic, in bounded time.
mod common;
use common::{blob, leak, random_net};
use gnrel_runtime::{Accumulator, Aggregation, Fault, Policy, Relevance, RelevanceWorkspace, Rule, Workspace, crc32};
use proptest::prelude::*;

type P = Policy<'static, 9, 8, 16, 5, 4>;

fn exercise(bytes: Vec<u8>, obs: &[f32]) {
    if let Ok(p) = P::parse(leak(bytes)) {
        let (mut ws, mut rw, mut rel, mut acc) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new(), Accumulator::new());
        let n = p.dims().obs;
        let obs: Vec<f32> = (0..n).map(|i| obs.get(i % obs.len().max(1)).copied().unwrap_or(0.5)).collect();
        if p.act(&obs, &mut ws).is_ok() {
            for rule in [Rule::Epsilon(p.epsilon()), Rule::Z_PLUS] {
                let _ = p.relevance(&ws, &mut rw, rule, &mut rel);
                acc.add(&rel);
            }
            let _ = p.severity(&acc, Fault::Sensor(0));
            let _ = p.severity(&acc, Fault::Actuator(99));
        }
    }
}

fn seeds() -> Vec<Vec<u8>> {
    // The fourth: format 6, with a robot file digest and a model digest in its header.
    let mut recorded = random_net(4, 5, 3, 0, 8, 3, Aggregation::Sum, 0.1);
    recorded.topology.robot_file = (0..32).collect();
    recorded.topology.model = (32..64).collect();
    vec![
        blob(&random_net(1, 5, 3, 0, 8, 3, Aggregation::Sum, 0.1)),
        blob(&random_net(2, 9, 5, 3, 16, 4, Aggregation::Max, 0.1)),
        blob(&random_net(3, 2, 1, 0, 1, 1, Aggregation::Mean, 0.0)),
        blob(&recorded),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, .. ProptestConfig::default() })]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..512), obs in proptest::collection::vec(-10.0f32..10.0, 1..8)) {
        exercise(bytes.clone(), &obs);
        // Same bytes behind a valid prefix, so parsing gets past the magic and version.
        let mut framed = b"GNRL\x01\x00".to_vec();
        framed.extend((bytes.len() as u32).to_le_bytes());
        framed.extend(&bytes);
        while !framed.len().is_multiple_of(4) { framed.push(0); }
        let crc = crc32(&framed);
        framed.extend(crc.to_le_bytes());
        exercise(framed, &obs);
    }

    #[test]
    fn mutated_blobs_never_panic(which in 0usize..4, edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..6),
                                 cut in any::<prop::sample::Index>(), fix_crc in any::<bool>(), obs in proptest::collection::vec(-10.0f32..10.0, 1..8)) {
        let mut b = seeds()[which].clone();
        // Mutate the header region mostly: that is where structure lives.
        for (at, v) in &edits {
            let header_end = (14 + (b.len() - 14) / 8).min(b.len());
            let i = at.index(header_end);
            b[i] = *v;
        }
        if fix_crc {
            let n = b.len() - 4;
            let crc = crc32(&b[..n]);
            b[n..].copy_from_slice(&crc.to_le_bytes());
        }
        exercise(b.clone(), &obs);
        let k = cut.index(b.len() + 1);
        exercise(b[..k].to_vec(), &obs);
    }
}
