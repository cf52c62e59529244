//! The measured fault table (format version 2) and `Policy::assess`: round trip, every refusal
//! of a malformed table, lookups, monotone interpolation in strength, the relevance fallback,
//! the drift figure, and no panic on any table bytes or any mode.
mod common;
use common::{Net, blob, leak, random_net, random_obs};
use gnrel_runtime::table::{self, Conditions, Record, TableSpec};
use gnrel_runtime::{
    Accumulator, Aggregation, BlobError, Fault, Level, Mode, Policy, Relevance, RelevanceWorkspace, Rule, RunError, Source, Workspace,
};
use proptest::prelude::*;

type P = Policy<'static, 9, 8, 16, 5, 4>;

/// 6 nodes → 5 components; 3 actions.
fn net() -> Net {
    random_net(11, 6, 3, 0, 12, 3, Aggregation::Sum, 0.2)
}

fn rec(fault: Fault, mode: Mode, loss: f32, half: f32) -> Record {
    Record { fault, mode, loss, interval: [loss - half, loss + half], episodes: 10, success_lost: None }
}

/// A table over `net()`'s 5 components and 3 actions, records deliberately unsorted.
fn records() -> Vec<Record> {
    vec![
        rec(Fault::Actuator(1), Mode::Weak(0.5), 0.30, 0.05),
        rec(Fault::Sensor(2), Mode::Noisy(1.0), 0.50, 0.05),
        rec(Fault::Sensor(2), Mode::Noisy(0.25), 0.05, 0.02),
        rec(Fault::Sensor(2), Mode::Noisy(0.5), 0.20, 0.03),
        rec(Fault::Sensor(0), Mode::Zero, 0.62, 0.04),
        rec(Fault::Actuator(1), Mode::Weak(0.25), 0.45, 0.05),
        // A dip: k = 0.75 (milder) measured more than k = 0.5; the curve holds the maximum.
        rec(Fault::Actuator(1), Mode::Weak(0.75), 0.35, 0.03),
        rec(Fault::Actuator(1), Mode::Zero, 0.90, 0.08),
        rec(Fault::Sensor(2), Mode::Biased(1.0), 0.25, 0.06),
    ]
}

const SENSOR_PROFILE: [f32; 5] = [0.4, 0.1, 0.2, 0.2, 0.1];
const ACTUATOR_PROFILE: [f32; 3] = [0.5, 0.3, 0.2];

fn table_bytes(records: &[Record]) -> Vec<u8> {
    let spec = TableSpec {
        episodes: 10,
        conditions: Conditions { shift: 0, strength: 0.0 },
        seed: 0,
        nominal_return: 100.0,
        random_return: -20.0,
        drift_threshold: 0.05,
        goal_task: false,
        sensor_profile: &SENSOR_PROFILE,
        actuator_profile: &ACTUATOR_PROFILE,
        records,
    };
    let mut out = vec![0u8; table::encoded_len(&spec)];
    assert_eq!(table::encode(&spec, &mut out), Some(out.len()));
    out
}

fn with_table(bytes: Vec<u8>) -> Vec<u8> {
    let mut n = net();
    n.topology.fault_table = bytes;
    blob(&n)
}

fn policy() -> P {
    P::parse(leak(with_table(table_bytes(&records())))).expect("parse")
}

#[test]
fn a_table_round_trips_sorted_and_an_earlier_blob_still_parses() {
    let b = with_table(table_bytes(&records()));
    assert_eq!(u16::from_le_bytes([b[4], b[5]]), 2, "a blob with a table is format version 2");
    let p = P::parse(leak(b)).expect("parse");
    let t = p.fault_table().expect("table");
    assert_eq!(t.len(), 9);
    assert_eq!((t.nominal_return(), t.random_return(), t.drift_threshold(), t.episodes()), (100.0, -20.0, 0.05, 10));
    assert_eq!(t.sensor_profile(0), 0.4);
    assert_eq!(t.actuator_profile(2), 0.2);
    let got: Vec<Record> = t.records().collect();
    let mut want = records();
    let key = |r: &Record| {
        let (k, i) = match r.fault {
            Fault::Sensor(i) => (0, i),
            Fault::Actuator(i) => (1, i),
        };
        let (m, s) = match r.mode {
            Mode::Zero => (0, 0.0),
            Mode::Stuck => (1, 0.0),
            Mode::Noisy(s) => (2, s),
            Mode::Biased(b) => (3, b),
            Mode::Weak(w) => (4, w),
            Mode::Locked => (5, 0.0),
            Mode::Limp => (6, 0.0),
        };
        (k, i, m, (s * 1e6) as i64)
    };
    want.sort_by_key(key);
    assert_eq!(got, want);
    // Re-encoding what was read gives the same bytes (the writer's order is the format's).
    assert_eq!(table_bytes(&got), t.bytes());
    // The writer keeps version 1 without a table, byte for byte what gnrel wrote before.
    let plain = blob(&net());
    assert_eq!(u16::from_le_bytes([plain[4], plain[5]]), 1);
    assert!(P::parse(leak(plain)).expect("v1").fault_table().is_none());
}

#[test]
fn malformed_tables_are_refused() {
    let good = table_bytes(&records());
    let parse = |t: Vec<u8>| P::parse(leak(with_table(t))).map(|_| ());
    let edit = |f: &dyn Fn(&mut Vec<u8>)| {
        let mut t = good.clone();
        f(&mut t);
        parse(t)
    };
    assert!(matches!(edit(&|t| t[0] = 2), Err(BlobError::BadValue { what: "fault table version", .. })));
    assert!(matches!(edit(&|t| t[1] = 4), Err(BlobError::BadValue { what: "fault table flags", .. })));
    assert!(matches!(edit(&|t| t.truncate(20)), Err(BlobError::Malformed { field: "fault table" })));
    assert!(matches!(edit(&|t| t.push(0)), Err(BlobError::Malformed { field: "fault table length" })));
    assert!(matches!(edit(&|t| t[6] = 4), Err(BlobError::InconsistentTopology { what: "fault table is for other dimensions", .. })));
    assert!(matches!(edit(&|t| t[28..32].copy_from_slice(&f32::NAN.to_le_bytes())), Err(BlobError::BadParameter { .. })));
    assert!(matches!(edit(&|t| t[32..36].copy_from_slice(&(-0.1f32).to_le_bytes())), Err(BlobError::BadParameter { .. })));
    assert!(matches!(edit(&|t| t[4..6].copy_from_slice(&0u16.to_le_bytes())), Err(BlobError::BadValue { .. })));
    // Degenerate: no record; a random return equal to or above the nominal one (no loss scale).
    assert!(matches!(parse(table_bytes(&[])), Err(BlobError::BadValue { what: "fault table records", value: 0 })));
    assert!(matches!(edit(&|t| t[24..28].copy_from_slice(&100.0f32.to_le_bytes())), Err(BlobError::BadParameter { .. })));
    assert!(matches!(edit(&|t| t[24..28].copy_from_slice(&150.0f32.to_le_bytes())), Err(BlobError::BadParameter { .. })));
    assert!(edit(&|t| t[24..28].copy_from_slice(&99.0f32.to_le_bytes())).is_ok(), "a scale of 1 in 100 is a scale");
    let first = table::HEAD_BYTES + 4 * 8;
    let bad_record = |what: &'static str, f: &dyn Fn(&mut [u8])| {
        let r = edit(&|t| f(&mut t[first..first + table::RECORD_BYTES]));
        assert!(matches!(r, Err(BlobError::InconsistentTopology { what: w, index: 0 }) if w == what), "{what}: {r:?}");
    };
    bad_record("fault table record names no fault", &|r| r[2] = 9);
    bad_record("fault table record names no fault", &|r| r[0] = 2);
    // A weak (actuator) mode on a sensor; a σ that is negative.
    bad_record("fault table record has no valid mode", &|r| r[1] = 4);
    bad_record("fault table record has no valid mode", &|r| r[1] = 9);
    bad_record("fault table record has no finite loss in its interval", &|r| r[8..12].copy_from_slice(&f32::INFINITY.to_le_bytes()));
    bad_record("fault table record has no finite loss in its interval", &|r| r[12..16].copy_from_slice(&5.0f32.to_le_bytes()));
    bad_record("fault table record has no episodes", &|r| r[20..22].copy_from_slice(&0u16.to_le_bytes()));
    bad_record("fault table record's success rate", &|r| r[22..24].copy_from_slice(&100i16.to_le_bytes()));
    // Two records alike, or out of order.
    let mut twice = records();
    twice.push(records()[4]);
    assert!(matches!(
        parse(table_bytes(&twice)),
        Err(BlobError::InconsistentTopology { what: "fault table records out of order or repeated", .. })
    ));
    let r = edit(&|t| {
        let (a, b) = t[first..first + 2 * table::RECORD_BYTES].split_at_mut(table::RECORD_BYTES);
        a.swap_with_slice(b);
    });
    assert!(matches!(r, Err(BlobError::InconsistentTopology { what: "fault table records out of order or repeated", .. })), "{r:?}");
}

#[test]
fn measured_faults_come_from_the_table_with_their_levels() {
    let p = policy();
    let a = p.assess(Fault::Sensor(0), Mode::Zero, None).expect("assess");
    assert_eq!((a.source, a.loss, a.level, a.episodes), (Source::Measured, 0.62, Level::Critical, 10));
    // 0.58–0.66 straddles the critical boundary (0.60).
    assert_eq!(a.levels, [Level::Major, Level::Critical]);
    let a = p.assess(Fault::Actuator(1), Mode::Zero, None).expect("assess");
    assert_eq!((a.level, a.levels), (Level::Critical, [Level::Critical, Level::Critical]));
    assert_eq!(p.assess(Fault::Sensor(2), Mode::Noisy(0.5), None).expect("noisy").source, Source::Measured);
}

#[test]
fn strengths_between_and_beyond_are_interpolated_monotonically() {
    let p = policy();
    let at = |m: Mode, f: Fault| p.assess(f, m, None).expect("assess");
    // σ 0.75 lies halfway between 0.5 (0.20) and 1.0 (0.50).
    let a = at(Mode::Noisy(0.75), Fault::Sensor(2));
    assert_eq!(a.source, Source::Interpolated);
    assert!((a.loss - 0.35).abs() < 1e-6, "{}", a.loss);
    // Below the weakest measured: from 0 at σ = 0.
    let a = at(Mode::Noisy(0.125), Fault::Sensor(2));
    assert!((a.loss - 0.025).abs() < 1e-6, "{}", a.loss);
    assert_eq!(at(Mode::Noisy(0.0), Fault::Sensor(2)).loss, 0.0);
    // Beyond the strongest: held.
    let a = at(Mode::Noisy(3.0), Fault::Sensor(2));
    assert_eq!((a.source, a.loss), (Source::Beyond, 0.50));
    // A negative bias is looked up by |b|.
    assert_eq!(at(Mode::Biased(-1.0), Fault::Sensor(2)).loss, 0.25);
    // Weak along its weakness 1 − k: 0.25 → 0.35, 0.5 → 0.30 (a dip, held at 0.35), 0.75 → 0.45.
    assert_eq!(at(Mode::Weak(0.75), Fault::Actuator(1)).loss, 0.35);
    let a = at(Mode::Weak(0.5), Fault::Actuator(1));
    assert_eq!((a.source, a.loss), (Source::Measured, 0.35));
    assert_eq!(at(Mode::Weak(0.25), Fault::Actuator(1)).loss, 0.45);
    // Monotone in weakness over a fine sweep of k, everywhere.
    let mut last = -1.0f32;
    for i in (0..=100).rev() {
        let a = at(Mode::Weak(f64::from(i) / 100.0), Fault::Actuator(1));
        assert!(a.loss >= last - 1e-6, "k = {}: {} after {last}", i, a.loss);
        assert!(a.interval[0] <= a.loss && a.loss <= a.interval[1]);
        last = a.loss;
    }
    let mut last = -1.0f32;
    for i in 0..=300 {
        let a = at(Mode::Noisy(f64::from(i) / 100.0), Fault::Sensor(2));
        assert!(a.loss >= last - 1e-6);
        last = a.loss;
    }
}

fn live(p: &P, net: &Net, steps: u64) -> Accumulator<9, 4> {
    let (mut ws, mut rw, mut rel, mut acc) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::new(), Accumulator::new());
    for s in 0..steps {
        p.act(&random_obs(net, s), &mut ws).expect("act");
        p.relevance(&ws, &mut rw, Rule::BlobEpsilon, &mut rel).expect("relevance");
        acc.add(&rel);
    }
    acc
}

#[test]
fn a_fault_the_table_lacks_falls_back_to_relevance_and_drift_compares_profiles() {
    let p = policy();
    let acc = live(&p, &net(), 30);
    // Not measured: stuck sensors of component 1.
    assert_eq!(p.assess(Fault::Sensor(1), Mode::Stuck, None).map(|_| ()), Err(RunError::EmptyAccumulator));
    let a = p.assess(Fault::Sensor(1), Mode::Stuck, Some(&acc)).expect("relevance");
    let s = p.severity_in(&acc, Fault::Sensor(1), Mode::Stuck).expect("severity");
    assert_eq!((a.source, a.loss, a.level), (Source::Relevance, s.score, s.level));
    // Drift: the total-variation distance of the live shares from the recorded profile.
    let r = acc.readout().expect("readout");
    let tv = |live: &[f32], rec: &[f32]| 0.5 * live.iter().zip(rec).map(|(a, b)| (a - b).abs()).sum::<f32>();
    let want = 0.5 * (tv(r.sensor_scores(), &SENSOR_PROFILE) + tv(r.actuator_scores(), &ACTUATOR_PROFILE));
    let d = a.drift.expect("drift");
    assert!((d.value - want).abs() < 1e-5, "{} vs {want}", d.value);
    assert_eq!(d.threshold, 0.05);
    assert_eq!(d.exceeded(), want > 0.05);
    // A table recorded from the same live profile has no drift.
    let same = TableSpec {
        episodes: 1,
        conditions: Conditions { shift: 0, strength: 0.0 },
        seed: 0,
        nominal_return: 1.0,
        random_return: 0.0,
        drift_threshold: 0.01,
        goal_task: false,
        sensor_profile: r.sensor_scores(),
        actuator_profile: r.actuator_scores(),
        records: &records(),
    };
    let mut bytes = vec![0u8; table::encoded_len(&same)];
    table::encode(&same, &mut bytes).expect("encode");
    let q = P::parse(leak(with_table(bytes))).expect("parse");
    let d = q.assess(Fault::Sensor(0), Mode::Zero, Some(&acc)).expect("assess").drift.expect("drift");
    assert!(d.value < 1e-6 && !d.exceeded(), "{}", d.value);
    // No table: relevance, and no drift figure.
    let plain = P::parse(leak(blob(&net()))).expect("parse");
    let a = plain.assess(Fault::Sensor(0), Mode::Zero, Some(&acc)).expect("assess");
    assert_eq!((a.source, a.drift), (Source::Relevance, None));
}

#[test]
fn unknown_faults_and_bad_modes_are_typed_errors() {
    let p = policy();
    assert_eq!(
        p.assess(Fault::Sensor(5), Mode::Zero, None).map(|_| ()),
        Err(RunError::UnknownIndex { what: "component", index: 5, count: 5 })
    );
    assert_eq!(
        p.assess(Fault::Actuator(3), Mode::Zero, None).map(|_| ()),
        Err(RunError::UnknownIndex { what: "action", index: 3, count: 3 })
    );
    assert_eq!(p.assess(Fault::Sensor(2), Mode::Weak(0.5), None).map(|_| ()), Err(RunError::BadMode));
    assert_eq!(p.assess(Fault::Sensor(2), Mode::Noisy(f64::NAN), None).map(|_| ()), Err(RunError::BadMode));
    assert_eq!(p.assess(Fault::Actuator(1), Mode::Weak(1.5), None).map(|_| ()), Err(RunError::BadMode));
}

fn any_mode() -> impl Strategy<Value = Mode> {
    prop_oneof![
        Just(Mode::Zero),
        Just(Mode::Stuck),
        any::<f64>().prop_map(Mode::Noisy),
        any::<f64>().prop_map(Mode::Biased),
        any::<f64>().prop_map(Mode::Weak),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Any bytes as a table: parsed or refused, and every query of a parsed one answers or
    /// errs — never a panic.
    #[test]
    fn no_table_bytes_and_no_query_panic(
        flips in proptest::collection::vec((any::<usize>(), any::<u8>()), 0..6),
        cut in any::<usize>(),
        mode in any_mode(),
        sensor in any::<bool>(),
        index in 0usize..7,
    ) {
        let mut t = table_bytes(&records());
        for (at, v) in flips {
            let n = t.len();
            t[at % n] = v;
        }
        if cut % 4 == 0 {
            t.truncate(cut % (t.len() + 1));
        }
        if let Ok(p) = P::parse(leak(with_table(t))) {
            let fault = if sensor { Fault::Sensor(index) } else { Fault::Actuator(index) };
            if let Ok(a) = p.assess(fault, mode, None) {
                prop_assert!(a.loss.is_finite() && a.interval[0] <= a.loss && a.loss <= a.interval[1]);
            }
        }
    }
}
