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
//!   `c[i][a] = Σ_{j active} W[i, j] · s[j][a]`, with the actions as the vector lanes: each
//!   weight is broadcast against the active outputs' factor vectors (`compact[n]`, `A` lanes),
//!   four input rows at a time so that each factor vector is loaded once per four rows.
//!   Inactive outputs (ReLU-off units: `s = 0` for every action) are never visited, and rows
//!   whose input is 0 are skipped (their relevance is `x · c = 0`).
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

/// A layer's weights as 4-byte little-endian cells (a trailing partial cell is dropped; parsed
/// blobs have none).
#[inline(always)]
fn cells(w: &[u8]) -> &[[u8; 4]] {
    w.as_chunks::<4>().0
}

/// `c[i][a] = Σ_n W[off + i, j_n] · compact[n][a]` for the inputs `i` of the segment `x` (at
/// row offset `off`) with `x_i ≠ 0`; 0 for the others. `j_n = active[n]`. The actions are the
/// lanes: `c[i]` and `compact[n]` are `A`-wide vectors, and the non-zero rows go in blocks, so
/// each `compact[n]` load serves several rows: 4 rows for up to 8 lanes (8 accumulators of
/// 4-wide SSE registers, the factor vector in 2 more), 2 for wider lane counts so that the
/// accumulators still fit the 16 vector registers (x86-64) without spilling.
#[inline]
pub(crate) fn dense_t<const A: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (active, compact): (&[u16], &[[f32; A]]),
    c: &mut [[f32; A]],
) {
    if A <= 8 {
        dense_t_blocks::<4, A>(w, cols, off, x, (active, compact), c);
    } else {
        dense_t_blocks::<2, A>(w, cols, off, x, (active, compact), c);
    }
}

/// [`dense_t`] with the non-zero rows in blocks of `K`.
#[inline(always)]
fn dense_t_blocks<const K: usize, const A: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (active, compact): (&[u16], &[[f32; A]]),
    c: &mut [[f32; A]],
) {
    let w = cells(w);
    let row = |i: usize| w.get((off + i) * cols..(off + i + 1) * cols).unwrap_or(&[]);
    let mut block = [0usize; K];
    let mut held = 0;
    for i in 0..x.len().min(c.len()) {
        c[i] = [0.0; A];
        if x[i] != 0.0 {
            block[held] = i;
            held += 1;
            if held == K {
                let acc = rows_t(block.map(row), cols, active, compact);
                for (&i, a) in block.iter().zip(acc) {
                    if let Some(ci) = c.get_mut(i) {
                        *ci = a;
                    }
                }
                held = 0;
            }
        }
    }
    for &i in &block[..held] {
        let [acc] = rows_t([row(i)], cols, active, compact);
        if let Some(ci) = c.get_mut(i) {
            *ci = acc;
        }
    }
}

/// The accumulators of `K` weight rows (each `cols` cells, or empty for a short blob) against
/// the active units' factors.
#[inline(always)]
fn rows_t<const K: usize, const A: usize>(rows: [&[[u8; 4]]; K], cols: usize, active: &[u16], compact: &[[f32; A]]) -> [[f32; A]; K] {
    let mut acc = [[0.0f32; A]; K];
    if rows.iter().any(|r| r.len() != cols) {
        return acc;
    }
    for (&j, s) in active.iter().zip(compact) {
        let j = usize::from(j);
        if j >= cols {
            continue;
        }
        for (acc_k, r) in acc.iter_mut().zip(rows) {
            let wv = f32::from_le_bytes(r[j]);
            for (o, sa) in acc_k.iter_mut().zip(s) {
                *o += wv * sa;
            }
        }
    }
    acc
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
/// `c[i][a] = Σ_j W⁺[i,j] sp[j][a] − W⁻[i,j] sn[j][a]`; for `x_i < 0` the parts swap (there
/// `(x w)⁺ = x w⁻`); zero inputs get 0. Actions are the lanes, as in [`dense_t`].
pub(crate) fn dense_t_pm<const A: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (sp, sn): (&[[f32; A]], &[[f32; A]]),
    active: &[u16],
    c: &mut [[f32; A]],
) {
    let w = cells(w);
    for (i, (&xi, ci)) in x.iter().zip(c.iter_mut()).enumerate() {
        let mut acc = [0.0f32; A];
        if xi != 0.0
            && let Some(row) = w.get((off + i) * cols..(off + i + 1) * cols)
        {
            for &j in active {
                let j = usize::from(j);
                let (Some(&cell), Some(p), Some(n)) = (row.get(j), sp.get(j), sn.get(j)) else { continue };
                let wv = f32::from_le_bytes(cell);
                let (pos, neg) = if xi > 0.0 { (wv.max(0.0), wv.min(0.0)) } else { (wv.min(0.0), wv.max(0.0)) };
                for ((o, p), n) in acc.iter_mut().zip(p).zip(n) {
                    *o += pos * p - neg * n;
                }
            }
        }
        *ci = acc;
    }
}
