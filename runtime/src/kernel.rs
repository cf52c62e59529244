//! The dense kernels every layer runs on, written so the compiler vectorises them.
//!
//! Weights are read straight from the blob's little-endian bytes (no copy into RAM).
//!
//! * [`dense`]: `y = b + Σ_i x_i · W[i, :]` over concatenated input segments. The output is
//!   processed in tiles of 32 (then 8, then 1) columns held in a local accumulator array,
//!   which the compiler keeps in vector registers across the whole row loop; rows whose input
//!   is exactly 0 (ReLU-inactive units, padding) are skipped, which is exact.
//! * [`dense_t`]: the transposed product for all action seeds at once,
//!   `c[a][i] = Σ_j W[i, j] · s[a][j]`, for the rows `i` whose input is non-zero (a zero
//!   input gets zero relevance whatever `c` is). Each weight row is loaded once and used for
//!   every action, with 8-lane partial sums per action.
//! * [`dense_pm`] / [`dense_t_pm`]: the same with the weights split into positive and negative
//!   parts, as the αβ rule needs.
use crate::blob::f32_at;

#[inline(always)]
fn w4(c: &[u8]) -> f32 {
    match c {
        &[a, b, c, d] => f32::from_le_bytes([a, b, c, d]),
        _ => 0.0,
    }
}

#[inline(always)]
fn tile<const T: usize>(w: &[u8], cols: usize, j0: usize, xs: &[&[f32]], y: &mut [f32]) {
    let mut acc = [0.0f32; T];
    if let Some(init) = y.get(j0..j0 + T) {
        acc.copy_from_slice(init);
    }
    let stride = 4 * cols;
    let mut at = 4 * j0;
    for x in xs {
        for &xi in *x {
            if xi != 0.0
                && let Some(row) = w.get(at..at + 4 * T)
            {
                for (a, c) in acc.iter_mut().zip(row.chunks_exact(4)) {
                    *a += xi * w4(c);
                }
            }
            at += stride;
        }
    }
    if let Some(out) = y.get_mut(j0..j0 + T) {
        out.copy_from_slice(&acc);
    }
}

/// `y[..cols] = bias + Σ_i x_i W[i, :]`, where `x` is the concatenation of `xs` and `W` is
/// `rows × cols` row-major (`rows` = total input length).
#[inline]
pub(crate) fn dense(w: &[u8], bias: &[u8], cols: usize, xs: &[&[f32]], y: &mut [f32]) {
    let y = match y.get_mut(..cols) {
        Some(y) => y,
        None => return,
    };
    for (j, o) in y.iter_mut().enumerate() {
        *o = f32_at(bias, j);
    }
    let mut j0 = 0;
    while j0 + 32 <= cols {
        tile::<32>(w, cols, j0, xs, y);
        j0 += 32;
    }
    while j0 + 8 <= cols {
        tile::<8>(w, cols, j0, xs, y);
        j0 += 8;
    }
    while j0 < cols {
        tile::<1>(w, cols, j0, xs, y);
        j0 += 1;
    }
}

/// Dot products of one weight row with every action's seed row, 8 lanes at a time.
#[inline(always)]
fn row_dots<const W: usize, const A: usize>(row: &[u8], s: &[[f32; W]; A], cols: usize, out: &mut [f32; A]) {
    let mut acc = [[0.0f32; 8]; A];
    let full = cols / 8 * 8;
    let (head, tail) = row.split_at(4 * full.min(row.len() / 4));
    for (blk, wb) in head.chunks_exact(32).enumerate() {
        let mut wv = [0.0f32; 8];
        for (v, c) in wv.iter_mut().zip(wb.chunks_exact(4)) {
            *v = w4(c);
        }
        let j = 8 * blk;
        for (acc_a, s_a) in acc.iter_mut().zip(s.iter()) {
            if let Some(sv) = s_a.get(j..j + 8) {
                for l in 0..8 {
                    acc_a[l] += wv[l] * sv[l];
                }
            }
        }
    }
    for (o, acc_a) in out.iter_mut().zip(acc.iter()) {
        *o = ((acc_a[0] + acc_a[4]) + (acc_a[1] + acc_a[5])) + ((acc_a[2] + acc_a[6]) + (acc_a[3] + acc_a[7]));
    }
    for (t, c) in tail.chunks_exact(4).enumerate() {
        let wv = w4(c);
        for (o, s_a) in out.iter_mut().zip(s.iter()) {
            *o += wv * s_a.get(full + t).copied().unwrap_or(0.0);
        }
    }
}

/// For every input row `r` of the concatenated `xs` with `x_r ≠ 0`, calls
/// `sink(r, x_r, c)` with `c[a] = Σ_j W[r, j] s[a][j]`.
#[inline]
pub(crate) fn dense_t<const W: usize, const A: usize>(
    w: &[u8],
    cols: usize,
    s: &[[f32; W]; A],
    xs: &[&[f32]],
    mut sink: impl FnMut(usize, f32, &[f32; A]),
) {
    let stride = 4 * cols;
    let mut r = 0;
    let mut c = [0.0f32; A];
    for x in xs {
        for &xi in *x {
            if xi != 0.0
                && let Some(row) = w.get(r * stride..(r + 1) * stride)
            {
                row_dots(row, s, cols, &mut c);
                sink(r, xi, &c);
            }
            r += 1;
        }
    }
}

/// Positive and negative pre-activation parts: `zp[j] = b⁺ + Σ_i (x_i W[i,j])⁺`,
/// `zn[j] = b⁻ + Σ_i (x_i W[i,j])⁻`.
pub(crate) fn dense_pm(w: &[u8], bias: &[u8], cols: usize, xs: &[&[f32]], zp: &mut [f32], zn: &mut [f32]) {
    for j in 0..cols.min(zp.len()).min(zn.len()) {
        let b = f32_at(bias, j);
        zp[j] = b.max(0.0);
        zn[j] = b.min(0.0);
    }
    let stride = 4 * cols;
    let mut at = 0;
    for x in xs {
        for &xi in *x {
            if xi != 0.0
                && let Some(row) = w.get(at..at + stride)
            {
                for ((p, n), c) in zp.iter_mut().zip(zn.iter_mut()).zip(row.chunks_exact(4)) {
                    let z = xi * w4(c);
                    *p += z.max(0.0);
                    *n += z.min(0.0);
                }
            }
            at += stride;
        }
    }
}

/// The αβ transposed product: for each row `r` with `x_r ≠ 0`, `c[a] = Σ_j (W⁺ sp[a][j] −
/// W⁻ sn[a][j])` for `x_r > 0`, and with `W⁺`, `W⁻` swapped for `x_r < 0` (where
/// `(x w)⁺ = x w⁻`); then `sink(r, x_r, c)`.
pub(crate) fn dense_t_pm<const W: usize, const A: usize>(
    w: &[u8],
    cols: usize,
    sp: &[[f32; W]; A],
    sn: &[[f32; W]; A],
    xs: &[&[f32]],
    mut sink: impl FnMut(usize, f32, &[f32; A]),
) {
    let stride = 4 * cols;
    let mut r = 0;
    for x in xs {
        for &xi in *x {
            if xi != 0.0
                && let Some(row) = w.get(r * stride..(r + 1) * stride)
            {
                let mut c = [0.0f32; A];
                for (j, cw) in row.chunks_exact(4).enumerate() {
                    let wv = w4(cw);
                    let (pos, neg) = if xi > 0.0 { (wv.max(0.0), wv.min(0.0)) } else { (wv.min(0.0), wv.max(0.0)) };
                    for (a, ca) in c.iter_mut().enumerate() {
                        *ca += pos * sp[a].get(j).copied().unwrap_or(0.0) - neg * sn[a].get(j).copied().unwrap_or(0.0);
                    }
                }
                sink(r, xi, &c);
            }
            r += 1;
        }
    }
}
