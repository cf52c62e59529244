//! The dense kernels every layer runs on, written so the compiler vectorises them.
//!
//! Weights are read straight from the blob's little-endian bytes (no copy into RAM), stored
//! input-major: row `i` holds input `i`'s weights to every output, so that both passes run
//! as broadcast-multiply-add over contiguous memory, which the compiler vectorises reliably
//! (dot-product forms reduce horizontally and vectorise poorly; measured).
//!
//! * [`dense`]: `y = b + Σ_i x_i · W[i, :]` over concatenated input segments. The output is
//!   processed in tiles of 32 (then 8, then 1) columns held in a local accumulator array,
//!   which the compiler keeps in vector registers across the whole row loop; rows whose input
//!   is exactly 0 (ReLU-inactive units, padding) are skipped, which is exact.
//! * [`dense_t`]: the transposed product for all action seeds at once,
//!   `c[a][i] = Σ_{j active} W[i, j] · s[a][j]`, with the actions as the vector lanes: each
//!   weight is broadcast against the active outputs' factors, stored side by side
//!   (`compact[n][a]`). Inactive outputs (ReLU-off units: `s = 0` for every action) are never
//!   visited, and rows whose input is 0 are skipped (their relevance is `x · c = 0`).
//! * [`dense_pm`] / [`dense_t_pm`]: the same with contributions split into positive and
//!   negative parts, as the αβ rule needs.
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

/// `y[..cols] = bias + Σ_i x_i W[i, :]`, where `x` is the concatenation of `xs` (`rows`
/// values in all); `w` and `bias` are the blob's little-endian bytes. Public so that
/// benchmarks can count it against other matrix-vector products (`benches/nalgebra.sh`).
#[inline]
pub fn dense(w: &[u8], bias: &[u8], _rows: usize, cols: usize, xs: &[&[f32]], y: &mut [f32]) {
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

/// `c[a][i] = Σ_n W[off + i, j_n] · compact[n][a]` for the inputs `i` of the segment `x` (at
/// row offset `off`) with `x_i ≠ 0`; 0 for the others. `j_n = active[n]`.
#[inline]
pub(crate) fn dense_t<const A: usize, const L: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (active, compact): (&[u16], &[[f32; A]]),
    c: &mut [[f32; L]; A],
) {
    let stride = 4 * cols;
    for (i, &xi) in x.iter().enumerate().take(L) {
        let mut acc = [0.0f32; A];
        if xi != 0.0
            && let Some(row) = w.get((off + i) * stride..(off + i + 1) * stride)
        {
            for (&j, sj) in active.iter().zip(compact) {
                let wv = f32_at(row, usize::from(j));
                for (o, s) in acc.iter_mut().zip(sj) {
                    *o += wv * s;
                }
            }
        }
        for (c_a, v) in c.iter_mut().zip(acc) {
            c_a[i] = v;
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

/// The αβ transposed product over one input segment `x` (at row offset `off`): for `x_i > 0`,
/// `c[a][i] = Σ_j W⁺[i,j] sp[a][j] − W⁻[i,j] sn[a][j]`; for `x_i < 0` the parts swap (there
/// `(x w)⁺ = x w⁻`); zero inputs get 0.
pub(crate) fn dense_t_pm<const W: usize, const A: usize, const L: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (sp, sn): (&[[f32; W]; A], &[[f32; W]; A]),
    active: &[u16],
    c: &mut [[f32; L]; A],
) {
    let stride = 4 * cols;
    for (i, &xi) in x.iter().enumerate().take(L) {
        let mut acc = [0.0f32; A];
        if xi != 0.0
            && let Some(row) = w.get((off + i) * stride..(off + i + 1) * stride)
        {
            for &j in active {
                let j = usize::from(j);
                let wv = f32_at(row, j);
                let (pos, neg) = if xi > 0.0 { (wv.max(0.0), wv.min(0.0)) } else { (wv.min(0.0), wv.max(0.0)) };
                for (a, o) in acc.iter_mut().enumerate() {
                    *o += pos * sp[a].get(j).copied().unwrap_or(0.0) - neg * sn[a].get(j).copied().unwrap_or(0.0);
                }
            }
        }
        for (c_a, v) in c.iter_mut().zip(acc) {
            c_a[i] = v;
        }
    }
}
