//! Quantised blobs (format 5, `gnrel_runtime::quant`): written and read back byte for byte,
//! computing with exactly the weights they report, conserving relevance, close to the f32
//! network they came from, and refused when malformed; and the conversions themselves (every
//! half, nearest-even rounding, int8 idempotence).
mod common;
use common::{Net, forward64, leak, random_net, random_obs};
use gnrel_reference::PolicyWeights;
use gnrel_runtime::blob::{FORMAT_VERSION_QUANTISED, PREFIX_LEN};
use gnrel_runtime::quant::{f16_to_f32, f32_to_f16, int8_code, int8_scale};
use gnrel_runtime::write::EncodeError;
use gnrel_runtime::{Aggregation, BlobError, Policy, Relevance, RelevanceWorkspace, Rule, WeightType, Workspace, crc32};

type P = Policy<'static, 7, 6, 16, 4, 3>;
const QUANTISED: [WeightType; 2] = [WeightType::F16, WeightType::Int8];

fn nets() -> impl Iterator<Item = Net> {
    (0..12u64).map(|seed| {
        let agg = Aggregation::ALL[seed as usize % 3];
        random_net(
            seed,
            3 + seed as usize % 5,
            1 + seed as usize % 4,
            seed as usize % 3,
            4 + seed as usize % 13,
            1 + seed as usize % 3,
            agg,
            0.2,
        )
    })
}

fn as_type(net: &Net, ty: WeightType) -> Net {
    Net { weights: ty, ..net.clone() }
}

fn refix_crc(b: &mut [u8]) {
    let n = b.len() - 4;
    let c = crc32(&b[..n]);
    b[n..].copy_from_slice(&c.to_le_bytes());
}

/// Start of the weight section.
fn weights_at(b: &[u8]) -> usize {
    let h = u32::from_le_bytes([b[6], b[7], b[8], b[9]]) as usize;
    (PREFIX_LEN + h + 3) & !3
}

#[test]
fn quantised_blobs_are_format_5_and_re_encode_to_the_same_bytes() {
    for net in nets() {
        for ty in QUANTISED {
            let b = as_type(&net, ty).to_blob().expect("encode");
            assert_eq!(u16::from_le_bytes([b[4], b[5]]), FORMAT_VERSION_QUANTISED);
            let p = P::parse(leak(b.clone())).expect("parse");
            assert_eq!(p.weight_type(), ty);
            // What the blob holds, written again (the calibrate and export paths), is the blob.
            let back = PolicyWeights::from_policy(&p);
            assert_eq!(back.weights, ty);
            assert_eq!(back.to_blob().expect("re-encode"), b, "{ty:?}");
            // Weights shrink by their cell size (int8 adds a scale per column).
            let d = net.dims();
            let want: usize = d.layer_shapes().iter().map(|&[r, c, bias]| ty.layer_bytes(r, c, bias)).sum();
            assert_eq!(b.len() - 4 - weights_at(&b), want, "{ty:?}: the weight section holds the weights in their type");
        }
    }
}

/// A quantised blob computes with the weights it reports (`Layer::weight`, the JSON dump, the
/// f64 reference model): f16 exactly (f32 arithmetic), int8 up to its 16-bit activations.
#[test]
fn quantised_networks_compute_with_their_reported_weights() {
    for (k, net) in nets().enumerate() {
        for ty in QUANTISED {
            let p = P::parse(leak(as_type(&net, ty).to_blob().expect("encode"))).expect("parse");
            let reported = PolicyWeights::from_policy(&p);
            let mut ws = Workspace::new();
            for s in 0..8 {
                let obs = random_obs(&net, 100 * k as u64 + s);
                p.act(&obs, &mut ws).expect("act");
                let (mu64, _) = forward64(&reported, &obs.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
                let scale = mu64.iter().fold(1.0f64, |m, v| m.max(v.abs()));
                let tol = match ty {
                    WeightType::F16 => 1e-5,
                    _ => 2e-3,
                };
                for (a, m) in mu64.iter().enumerate() {
                    let got = f64::from(ws.mu()[a]);
                    assert!((got - m).abs() <= tol * scale, "net {k} {ty:?} action {a}: runtime {got}, f64 model {m}");
                }
            }
        }
    }
}

/// And it stays close to the f32 network it was quantised from (random networks; the shipped
/// policies' figures are in benches/README.md).
#[test]
fn quantised_actions_stay_close_to_f32() {
    let mut worst = [0.0f64; 2];
    for (k, net) in nets().enumerate() {
        let p32 = P::parse(leak(net.to_blob().expect("f32"))).expect("parse");
        for (t, ty) in QUANTISED.into_iter().enumerate() {
            let p = P::parse(leak(as_type(&net, ty).to_blob().expect("encode"))).expect("parse");
            let (mut w32, mut wq) = (Workspace::new(), Workspace::new());
            for s in 0..8 {
                let obs = random_obs(&net, 7 + 100 * k as u64 + s);
                p32.act(&obs, &mut w32).expect("act");
                p.act(&obs, &mut wq).expect("act");
                let scale = w32.mu().iter().fold(1.0f32, |m, v| m.max(v.abs()));
                for a in 0..net.dims().actions {
                    worst[t] = worst[t].max(f64::from((w32.mu()[a] - wq.mu()[a]).abs() / scale));
                }
            }
        }
    }
    assert!(worst[0] < 2e-3, "f16: worst |Δμ| / max(1, |μ|) = {}", worst[0]);
    assert!(worst[1] < 5e-2, "int8: worst |Δμ| / max(1, |μ|) = {}", worst[1]);
}

/// Σ input relevance + absorbed = μ for every rule on quantised blobs (int8's activations are
/// 16-bit, so within their resolution).
#[test]
fn quantised_relevance_is_conserved() {
    for (k, net) in nets().enumerate() {
        for ty in QUANTISED {
            let p = P::parse(leak(as_type(&net, ty).to_blob().expect("encode"))).expect("parse");
            let (mut ws, mut rw, mut rel) = (Workspace::new(), RelevanceWorkspace::new(), Relevance::<7, 6, 4, 3>::new());
            p.act(&random_obs(&net, 31 + k as u64), &mut ws).expect("act");
            for rule in [Rule::Epsilon(1e-6), Rule::Z_PLUS, Rule::AlphaBeta { alpha: 2.0, beta: 1.0 }] {
                p.relevance(&ws, &mut rw, rule, &mut rel).expect("relevance");
                for a in 0..net.dims().actions {
                    let inputs: Vec<f64> = (0..p.dims().obs).map(|i| f64::from(p.obs_relevance(&rel, a, i))).collect();
                    let absorbed = f64::from(rel.absorbed_bias(a)) + f64::from(rel.absorbed_stabilizer(a));
                    let magnitude = inputs.iter().map(|r| r.abs()).sum::<f64>() + absorbed.abs();
                    let mu = f64::from(ws.mu()[a]);
                    let tol = match ty {
                        WeightType::F16 => 5e-5,
                        _ => 1e-3,
                    } * mu.abs().max(magnitude).max(1e-3);
                    let sum = inputs.iter().sum::<f64>() + absorbed;
                    assert!((sum - mu).abs() <= tol, "net {k} {ty:?} {rule:?} action {a}: Σ = {sum}, μ = {mu}");
                }
            }
        }
    }
}

#[test]
fn malformed_quantised_blobs_are_refused() {
    let net = random_net(3, 5, 3, 2, 8, 2, Aggregation::Sum, 0.2);
    let int8 = as_type(&net, WeightType::Int8).to_blob().expect("int8");
    let f16 = as_type(&net, WeightType::F16).to_blob().expect("f16");
    let h_end = |b: &[u8]| PREFIX_LEN + u32::from_le_bytes([b[6], b[7], b[8], b[9]]) as usize;
    // The weight type code, the header's last byte: f32 (never written as format 5) and
    // unknown codes are refused.
    for code in [0u8, 3, 255] {
        let mut b = int8.clone();
        let at = h_end(&b) - 1;
        assert_eq!(b[at], 2);
        b[at] = code;
        refix_crc(&mut b);
        assert!(matches!(P::parse(leak(b)), Err(BlobError::Malformed { .. })), "code {code}");
    }
    // f16 read as int8 (or the reverse): the section length is wrong.
    let mut b = f16.clone();
    let at = h_end(&b) - 1;
    b[at] = 2;
    refix_crc(&mut b);
    assert!(matches!(P::parse(leak(b)), Err(BlobError::WeightLength { .. })));
    // A NaN, infinite or negative column scale (edge1's scales follow its edge_in × W weight
    // codes and E × W bias codes; the second weight scale, and the first bias scale).
    let d = net.dims();
    let codes = (d.edge_in + d.edges) * d.width;
    for (bad, k) in [(f32::NAN, 1), (f32::INFINITY, d.width), (-0.5, 1)] {
        let mut b = int8.clone();
        let at = weights_at(&b) + codes + 4 * k;
        b[at..at + 4].copy_from_slice(&bad.to_le_bytes());
        refix_crc(&mut b);
        assert_eq!(P::parse(leak(b)).map(|_| ()), Err(BlobError::BadScale { layer: "edge1", index: k }), "scale {bad}");
    }
    // A NaN or infinite half.
    for bad in [0x7C00u16, 0xFE00] {
        let mut b = f16.clone();
        let at = weights_at(&b) + 2 * 3;
        b[at..at + 2].copy_from_slice(&bad.to_le_bytes());
        refix_crc(&mut b);
        assert_eq!(P::parse(leak(b)).map(|_| ()), Err(BlobError::NonFiniteWeight { layer: "edge1", index: 3 }));
    }
    // Every truncation and every single-byte corruption is a typed error, never a panic.
    for cut in (0..int8.len()).step_by(7) {
        assert!(P::parse(leak(int8[..cut].to_vec())).is_err());
    }
    for at in 0..f16.len() {
        let mut b = f16.clone();
        b[at] ^= 0x5A;
        refix_crc(&mut b);
        let _ = P::parse(leak(b));
    }
}

#[test]
fn the_writer_refuses_what_a_type_cannot_hold() {
    let mut net = random_net(4, 4, 2, 1, 8, 2, Aggregation::Mean, 0.1);
    net.layers[3][5] = 1e6;
    let e = as_type(&net, WeightType::F16).to_blob().map(|_| ());
    assert!(
        matches!(e, Err(gnrel_reference::ExportError::Encode(EncodeError::NotRepresentable { layer: "edge2", weights: WeightType::F16 }))),
        "{e:?}"
    );
    // int8 holds any finite range (the scale takes it).
    as_type(&net, WeightType::Int8).to_blob().expect("int8 holds 1e6");
}

#[test]
fn f16_round_trips_every_finite_half() {
    for h in 0..=u16::MAX {
        if h & 0x7C00 == 0x7C00 {
            continue;
        }
        let v = f16_to_f32(h);
        let back = f32_to_f16(v).expect("a finite half's value is representable");
        // ±0 both map to themselves.
        assert_eq!(back, h, "half {h:#06x} → {v} → {back:#06x}");
    }
}

#[test]
fn f16_rounds_to_nearest_even_and_refuses_out_of_range() {
    assert_eq!(f32_to_f16(1.0), Some(0x3C00));
    // 1 + 2^-11 is halfway between 1 and 1 + 2^-10: ties to even (1).
    assert_eq!(f32_to_f16(1.0 + 2f32.powi(-11)), Some(0x3C00));
    // 1 + 3·2^-11 is halfway between 1 + 2^-10 (odd) and 1 + 2^-9: rounds up.
    assert_eq!(f32_to_f16(1.0 + 3.0 * 2f32.powi(-11)), Some(0x3C02));
    assert_eq!(f32_to_f16(65504.0), Some(0x7BFF));
    assert_eq!(f32_to_f16(65520.0), None);
    assert_eq!(f32_to_f16(f32::NAN), None);
    assert_eq!(f32_to_f16(1e-9), Some(0));
    assert_eq!(f32_to_f16(-2f32.powi(-24)), Some(0x8001));
    // Every f32 goes to its nearest half: check against f64 distance on a sweep.
    let mut v = 1e-8f32;
    while v < 6e4 {
        let h = f32_to_f16(v).expect("in range");
        let d = (f64::from(f16_to_f32(h)) - f64::from(v)).abs();
        for n in [h.wrapping_sub(1), h + 1] {
            if n & 0x7C00 != 0x7C00 {
                assert!(d <= (f64::from(f16_to_f32(n)) - f64::from(v)).abs(), "{v}: {h:#x} is not nearest");
            }
        }
        v *= 1.0137;
    }
}

#[test]
fn int8_quantisation_is_idempotent() {
    let mut x = 0.3171f32;
    for _ in 0..5000 {
        x = (x * 7919.0 + 0.123).fract();
        let max = x * 10f32.powi((x * 97.0) as i32 % 9 - 6);
        let s = int8_scale(max);
        assert!(s * 127.0 >= max && int8_code(max, s) == 127);
        // The dequantised column's maximum is 127·s exactly, so the scale comes back.
        assert_eq!(int8_scale(127.0 * s), s, "max {max}");
        for q in [-127i8, -5, 0, 1, 64, 127] {
            assert_eq!(int8_code(f32::from(q) * s, s), q);
        }
    }
    assert_eq!(int8_scale(0.0), 0.0);
    assert_eq!(int8_code(1.0, 0.0), 0);
}

/// The int8 kernel's inline rounding of its inputs is `libm::roundf(v) as i32`, bit for bit:
/// on every 251st f32 bit pattern (all exponents, both signs, NaNs and infinities among
/// them), and on each side of every half-integer up to 70,000 (the kernel's inputs lie within
/// ±32,767), where rounding goes wrong most easily.
#[test]
fn int8_input_rounding_is_roundf() {
    use gnrel_runtime::kernel::round_to_i32;
    let check = |v: f32| assert_eq!(round_to_i32(v), libm::roundf(v) as i32, "{v:e} ({:#010x})", v.to_bits());
    for bits in (0..=u32::MAX).step_by(251) {
        check(f32::from_bits(bits));
    }
    for n in 0..=70_000u32 {
        for v in [n as f32, n as f32 + 0.5] {
            for w in [v, f32::from_bits(v.to_bits() + 1), f32::from_bits(v.to_bits().saturating_sub(1))] {
                check(w);
                check(-w);
            }
        }
    }
    for v in [
        0.499_999_97f32,
        0.5,
        1.5,
        2.5,
        8_388_607.5,
        8_388_608.0,
        2_147_483_500.0,
        3e9,
        f32::MAX,
        f32::INFINITY,
        f32::NAN,
        f32::MIN_POSITIVE,
        -0.0,
    ] {
        check(v);
        check(-v);
    }
}
