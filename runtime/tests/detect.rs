//! The online fault detector (format version 3, `detect`): the section round-trips and every
//! malformed one is refused; on a known linear system driven step by step it stays quiet on
//! nominal steps, names an occluded, a stuck and a biased sensor and a blocked and a weak
//! actuator with their modes and onsets, learns changed conditions while commissioning; and no
//! bytes or inputs make it panic.
mod common;
use common::{Net, blob, leak, random_net};
use gnrel_runtime::detect::{self, EXACT_SCORE, FLAG_MAY_REPEAT, ProfileSpec};
use gnrel_runtime::{Aggregation, BlobError, Detector, Fault, Mode, Policy, RunError, Verdict};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

type P = Policy<'static, 9, 8, 16, 5, 4>;
type D = Detector<32, 9, 4>;

/// The detector profile of a test blob.
fn profile(p: &P) -> gnrel_runtime::Profile<'static> {
    p.detector().expect("the blob has a detector profile")
}

/// 6 nodes → 5 components; 3 actions.
fn net() -> Net {
    random_net(11, 6, 3, 0, 12, 3, Aggregation::Sum, 0.2)
}

/// The system the tests drive: x' = 0.9·x + B·u + noise (σ 0.01), B[j][i] = 0.5 when
/// feature i belongs to action j's component's features' index class (i mod 3 == j), else 0.05.
struct System {
    obs: usize,
    actions: usize,
}

impl System {
    fn b(&self, j: usize, i: usize) -> f32 {
        if i % self.actions == j { 0.5 } else { 0.05 }
    }
    fn next(&self, x: &[f32], u: &[f32], gain: f32, rng: &mut Pcg64) -> Vec<f32> {
        let n = Normal::new(0.0f32, 0.01).expect("normal");
        (0..self.obs).map(|i| 0.9 * x[i] + gain * (0..self.actions).map(|j| self.b(j, i) * u[j]).sum::<f32>() + n.sample(rng)).collect()
    }
}

fn profile_bytes(n: &Net, thresholds: f32, adapt: f32) -> Vec<u8> {
    let d = n.dims();
    let (o, a, c) = (d.obs, d.actions, d.components);
    let sys = System { obs: o, actions: a };
    let mut model = vec![0.0f32; (o + a + 1) * o];
    for i in 0..o {
        model[i * o + i] = 0.9;
        for j in 0..a {
            model[(o + j) * o + i] = sys.b(j, i);
        }
    }
    let spec = ProfileSpec {
        params: gnrel_runtime::DetectorParams { adapt, ..gnrel_runtime::DetectorParams::DEFAULT },
        episodes: 4,
        seed: 7,
        level: &vec![0.0; o],
        spread: &vec![0.1; o],
        sigma: &vec![0.01; o],
        flags: &vec![0; o],
        thresholds: &vec![thresholds; c + a],
        model: &model,
        actions: a,
    };
    let mut out = vec![0u8; detect::encoded_len(&spec)];
    assert_eq!(detect::encode(&spec, &mut out), Some(out.len()));
    out
}

fn with_profile(bytes: Vec<u8>) -> Vec<u8> {
    let mut n = net();
    n.topology.detector = bytes;
    blob(&n)
}

fn policy(thresholds: f32, adapt: f32) -> P {
    P::parse(leak(with_profile(profile_bytes(&net(), thresholds, adapt)))).expect("parse")
}

/// What a run of the system shows the detector: per step the observation (possibly faulted)
/// and the command sent, from `seed`; `fault(t, x, u_sent) -> (x_seen, u_applied)`.
fn drive(
    p: &P,
    det: &mut D,
    steps: usize,
    seed: u64,
    gain: f32,
    mut fault: impl FnMut(usize, &[f32], &[f32]) -> (Vec<f32>, Vec<f32>),
) -> Vec<gnrel_runtime::Status> {
    let d = *p.dims();
    let sys = System { obs: d.obs, actions: d.actions };
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut x: Vec<f32> = (0..d.obs).map(|_| rng.random_range(-0.1..0.1)).collect();
    let mut out = Vec::new();
    for t in 0..steps {
        let u: Vec<f32> = (0..d.actions).map(|j| (0.05 * t as f32 + j as f32).sin()).collect();
        let (seen, applied) = fault(t, &x, &u);
        out.push(det.step(&profile(p), &seen, &u).expect("step"));
        x = sys.next(&x, &applied, gain, &mut rng);
    }
    out
}

/// Commissioning: `steps` steps of the healthy system (actuator `gain`) from rest, from `seed`,
/// learned by `det`.
fn commission(p: &P, det: &mut D, steps: usize, seed: u64, gain: f32) {
    let d = *p.dims();
    let sys = System { obs: d.obs, actions: d.actions };
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut x = vec![0.0f32; d.obs];
    for t in 0..steps {
        let u: Vec<f32> = (0..d.actions).map(|j| (0.05 * t as f32 + j as f32).sin()).collect();
        det.learn(&profile(p), &x, &u).expect("learn");
        x = sys.next(&x, &u, gain, &mut rng);
    }
}

fn nominal(_: usize, x: &[f32], u: &[f32]) -> (Vec<f32>, Vec<f32>) {
    (x.to_vec(), u.to_vec())
}

/// Features of component `c`.
fn features(p: &P, c: usize) -> Vec<usize> {
    (0..p.dims().obs).filter(|&i| p.obs_component(i) == Some(c)).collect()
}

#[test]
fn a_profile_round_trips_as_format_3_and_earlier_blobs_still_parse() {
    let n = net();
    let b = with_profile(profile_bytes(&n, 50.0, 0.0));
    assert_eq!(u16::from_le_bytes([b[4], b[5]]), 3, "a blob with a detector is format version 3");
    let p = P::parse(leak(b)).expect("parse");
    let prof = p.detector().expect("profile");
    let k = prof.params();
    assert_eq!((k.kappa, k.kappa_isolation, k.cap, k.confirm, prof.episodes(), prof.seed()), (2.0, 2.5, 25.0, 2, 4, 7));
    assert_eq!(prof.threshold(Fault::Actuator(2)), 50.0);
    assert_eq!(prof.threshold(Fault::Actuator(9)), 0.0);
    assert_eq!(prof.weight(0, 0), 0.9);
    assert!(p.fault_table().is_none(), "a detector without a table");
    let plain = blob(&net());
    assert_eq!(u16::from_le_bytes([plain[4], plain[5]]), 1, "no sections: still version 1, byte for byte");
    assert!(P::parse(leak(plain)).expect("v1").detector().is_none());
}

#[test]
fn every_malformed_profile_is_refused() {
    let n = net();
    let good = profile_bytes(&n, 50.0, 0.0);
    let d = n.dims();
    let o = d.obs;
    let set = |at: usize, v: &[u8]| {
        let mut b = good.clone();
        b[at..at + v.len()].copy_from_slice(v);
        b
    };
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("version", set(0, &[2])),
        ("obs", set(2, &(o as u16 + 1).to_le_bytes())),
        ("kappa NaN", set(8, &f32::NAN.to_le_bytes())),
        ("cap 0", set(12, &0.0f32.to_le_bytes())),
        ("confirm 0", set(16, &0u16.to_le_bytes())),
        ("bias ratio 1", set(24, &1.0f32.to_le_bytes())),
        ("memory 1", set(32, &1.0f32.to_le_bytes())),
        ("adapt -1", set(36, &(-1.0f32).to_le_bytes())),
        ("kappa_isolation 0", set(40, &0.0f32.to_le_bytes())),
        ("sigma 0", set(detect::HEAD_BYTES + 8, &0.0f32.to_le_bytes())),
        ("flag 4", set(detect::HEAD_BYTES + 12, &4u32.to_le_bytes())),
        ("threshold inf", set(detect::HEAD_BYTES + 16 * o, &f32::INFINITY.to_le_bytes())),
        ("model NaN", set(good.len() - 4, &f32::NAN.to_le_bytes())),
        ("short", good[..good.len() - 1].to_vec()),
        ("head only", good[..detect::HEAD_BYTES - 1].to_vec()),
    ];
    for (what, bytes) in cases {
        let e = P::parse(leak(with_profile(bytes))).expect_err(what);
        assert!(matches!(e, BlobError::BadParameter { .. } | BlobError::BadValue { .. } | BlobError::Malformed { .. }), "{what}: {e:?}");
    }
}

#[test]
fn quiet_on_nominal_steps_and_refuses_bad_inputs() {
    let p = policy(60.0, 0.0);
    let mut det = D::new();
    let statuses = drive(&p, &mut det, 5_000, 1, 1.0, nominal);
    assert!(statuses.iter().all(|s| s.verdict == Verdict::Nominal && s.alarm_step.is_none()), "no alarm on 5,000 nominal steps");
    let o = p.dims().obs;
    assert!(matches!(det.step(&profile(&p), &vec![0.0; o - 1], &[0.0; 3]), Err(RunError::Obs(_))));
    assert!(matches!(det.step(&profile(&p), &vec![f32::NAN; o], &[0.0; 3]), Err(RunError::Obs(_))));
    assert!(matches!(det.step(&profile(&p), &vec![0.0; o], &[0.0; 2]), Err(RunError::UnknownIndex { .. })));
    let mut small = Detector::<4, 9, 4>::new();
    assert!(matches!(small.step(&profile(&p), &vec![0.0; o], &[0.0; 3]), Err(RunError::OverCapacity { .. })));
    let bare = P::parse(leak(blob(&net()))).expect("parse");
    assert!(bare.detector().is_none(), "a blob without a detector section has no profile to detect with");
}

/// The first alarm's status.
fn first_alarm(statuses: &[gnrel_runtime::Status]) -> gnrel_runtime::Status {
    *statuses.iter().find(|s| s.alarm_step.is_some()).expect("an alarm")
}

#[test]
fn names_occluded_stuck_and_biased_sensors_with_their_onsets() {
    let p = policy(60.0, 0.0);
    let c = 2;
    let fs = features(&p, c);
    let onset = 300;
    // Occluded: exact, within the confirm steps.
    let mut det = D::new();
    let st = drive(&p, &mut det, 400, 2, 1.0, |t, x, u| {
        let mut x = x.to_vec();
        if t >= onset {
            fs.iter().for_each(|&i| x[i] = 0.0);
        }
        (x, u.to_vec())
    });
    let a = first_alarm(&st);
    let at = a.alarm_step.expect("alarm") as usize;
    assert!(at <= onset + 2, "alarm at {at}");
    assert_eq!(a.suspect.expect("suspect").fault, Fault::Sensor(c), "the statistics name it at once");
    // The exact signature once confirmed (2 steps of zeros).
    let s = st[onset + 1].suspect.expect("suspect");
    assert_eq!((s.fault, s.mode, s.onset, s.isolation), (Fault::Sensor(c), Some(Mode::Zero), onset as u32, EXACT_SCORE));
    // Stuck: the onset step's reading held.
    let mut det = D::new();
    let mut held = Vec::new();
    let st = drive(&p, &mut det, 400, 3, 1.0, |t, x, u| {
        let mut x = x.to_vec();
        if t == onset {
            held = fs.iter().map(|&i| x[i]).collect();
        }
        if t >= onset {
            fs.iter().zip(&held).for_each(|(&i, &h)| x[i] = h);
        }
        (x, u.to_vec())
    });
    let s = st[onset + 2].suspect.expect("suspect");
    assert_eq!((s.fault, s.mode, s.onset), (Fault::Sensor(c), Some(Mode::Stuck), onset as u32));
    // Biased by 3 spreads (0.3): named, biased, b near 3.
    let mut det = D::new();
    let st = drive(&p, &mut det, 400, 4, 1.0, |t, x, u| {
        let mut x = x.to_vec();
        if t >= onset {
            fs.iter().for_each(|&i| x[i] += 0.3);
        }
        (x, u.to_vec())
    });
    let a = first_alarm(&st);
    assert!(a.alarm_step.expect("alarm") <= onset as u32 + 3, "{a:?}");
    let s = st[(a.alarm_step.expect("alarm") as usize + 5).min(399)].suspect.expect("suspect");
    assert_eq!(s.fault, Fault::Sensor(c));
    match s.mode {
        Some(Mode::Biased(b)) => assert!((b - 3.0).abs() < 0.5, "b {b}"),
        m => panic!("a bias told as {m:?}"),
    }
    assert!((onset as u32..=onset as u32 + 1).contains(&s.onset), "onset {}", s.onset);
}

#[test]
fn names_blocked_and_weak_actuators() {
    let p = policy(60.0, 0.0);
    let onset = 300;
    for (j, k) in [(0, 0.0f32), (1, 0.3)] {
        let mut det = D::new();
        let st = drive(&p, &mut det, 420, 5 + j as u64, 1.0, |t, x, u| {
            let mut u = u.to_vec();
            if t >= onset {
                u[j] *= k;
            }
            (x.to_vec(), u)
        });
        let a = first_alarm(&st);
        let at = a.alarm_step.expect("alarm") as usize;
        assert!((onset..onset + 10).contains(&at), "actuator {j}: alarm at {at}");
        let later = st[at + 10].suspect.expect("suspect");
        assert_eq!(later.fault, Fault::Actuator(j), "{later:?}");
        match (k, later.mode) {
            (0.0, Some(Mode::Zero)) => {}
            (k, Some(Mode::Weak(g))) if k > 0.0 => assert!((g as f32 - k).abs() < 0.1, "k {g} vs {k}"),
            (k, m) => panic!("weak {k} told as {m:?}"),
        }
    }
}

#[test]
fn commissioning_learns_changed_conditions() {
    // Actuators 30 % weaker everywhere: a change of conditions, not a fault.
    let weaker = 0.7;
    let p = policy(60.0, 0.999);
    let mut fresh = D::new();
    let st = drive(&p, &mut fresh, 2_000, 9, weaker, nominal);
    assert!(st.iter().any(|s| s.alarm_step.is_some()), "unlearned, the change alarms");
    let mut det = D::new();
    commission(&p, &mut det, 2_000, 10, weaker);
    assert_eq!(det.learned(), 1_999);
    // The command's effect is slow here: this step's and the last's gains share it.
    let c = det.correction(0);
    assert!((c[0] + c[1] - (weaker - 1.0)).abs() < 0.05, "gain learned: {c:?}");
    det.reset();
    let st = drive(&p, &mut det, 2_000, 9, weaker, nominal);
    assert!(st.iter().all(|s| s.alarm_step.is_none()), "commissioned, no alarm");
    // A fault after commissioning is still named.
    det.reset();
    let st = drive(&p, &mut det, 420, 11, weaker, |t, x, u| {
        let mut u = u.to_vec();
        if t >= 300 {
            u[2] = 0.0;
        }
        (x.to_vec(), u)
    });
    let at = first_alarm(&st).alarm_step.expect("alarm") as usize;
    assert_eq!(st[at + 10].suspect.expect("suspect").fault, Fault::Actuator(2));
    det.forget();
    assert_eq!(det.learned(), 0);
}

#[test]
fn flagged_features_are_left_out_of_the_exact_checks() {
    // Every feature may repeat: a stuck sensor is then left to the statistics.
    let n = net();
    let mut bytes = profile_bytes(&n, 60.0, 0.0);
    for i in 0..n.dims().obs {
        let at = detect::HEAD_BYTES + 16 * i + 12;
        bytes[at..at + 4].copy_from_slice(&FLAG_MAY_REPEAT.to_le_bytes());
    }
    let p = P::parse(leak(with_profile(bytes))).expect("parse");
    let fs = features(&p, 1);
    let mut det = D::new();
    let mut held = Vec::new();
    let st = drive(&p, &mut det, 400, 12, 1.0, |t, x, u| {
        let mut x = x.to_vec();
        if t == 300 {
            held = fs.iter().map(|&i| x[i]).collect();
        }
        if t >= 300 {
            fs.iter().zip(&held).for_each(|(&i, &h)| x[i] = h);
        }
        (x, u.to_vec())
    });
    assert!(st.iter().all(|s| s.suspect.is_none_or(|s| s.isolation < EXACT_SCORE)), "no exact signature");
}

#[test]
fn no_bytes_or_inputs_make_it_panic() {
    let good = profile_bytes(&net(), 60.0, 0.999);
    let mut rng = Pcg64::seed_from_u64(13);
    let mut parsed = 0;
    for _ in 0..2_000 {
        let mut b = good.clone();
        for _ in 0..rng.random_range(1..6) {
            let i = rng.random_range(0..b.len());
            b[i] = rng.random();
        }
        let Ok(p) = P::parse(leak(with_profile(b))) else { continue };
        parsed += 1;
        let Some(prof) = p.detector() else { continue };
        let mut det = D::new();
        let o = p.dims().obs;
        for t in 0..50 {
            let obs: Vec<f32> = (0..o).map(|_| rng.random_range(-1e3..1e3)).collect();
            let act: Vec<f32> = (0..3).map(|_| rng.random_range(-1e3..1e3)).collect();
            if t % 7 == 0 {
                let _ = det.learn(&prof, &obs, &act);
            } else {
                let _ = det.step(&prof, &obs, &act);
            }
        }
    }
    assert!(parsed > 100, "mutations that still parse are exercised ({parsed})");
}

/// A 32-feature, 9-component, 4-action detector is under 6 KiB, whatever the blob (a compile-time
/// check: its size is a constant).
const _: () = assert!(D::BYTES < 6 * 1024);

#[test]
fn the_physics_read_out_rises_with_changed_dynamics_and_is_kept_over_episodes() {
    let p = policy(60.0, 0.999);
    let mut nominal_det = D::new();
    let st = drive(&p, &mut nominal_det, 2_000, 21, 1.0, nominal);
    let (as_built, steps) = nominal_det.conditions();
    assert_eq!(steps, 1_999, "every step after the first, none alarmed");
    assert_eq!(st.last().expect("status").conditions, as_built);
    // Actuators 30 % weaker: the as-built model no longer fits, whatever commissioning learns.
    let mut det = D::new();
    commission(&p, &mut det, 2_000, 22, 0.7);
    let (changed, _) = det.conditions();
    assert!(as_built.is_finite() && changed > 1.5 * as_built, "as built {as_built}, weaker actuators {changed}");
    det.reset();
    assert_eq!(det.conditions().0, changed, "a new episode keeps the read-out");
    det.forget();
    assert_eq!(det.conditions(), (0.0, 0));
}
