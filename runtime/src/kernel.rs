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
//! * Every kernel reads the weights as [`Cell`]s of the blob's type ([`crate::quant`]): f32
//!   and f16 run the same float code; int8 runs [`dense_i8`]'s integer inner loop forward and,
//!   backward, the float code on its codes with the column scales folded into the factors
//!   (`w_ij = s_j q_ij`, so `Σ_j w_ij f_j = Σ_j q_ij (s_j f_j)`).
use crate::blob::f32_element;
use crate::quant::WeightType;
use crate::weights::{Bias, Layer};

/// How one stored weight is read: the raw cell type and its value (an int8 cell's value is its
/// code; the column scale is applied by the caller).
pub(crate) trait Cell {
    /// The stored cell.
    type Raw: Copy;
    /// A layer's weight bytes as cells (a trailing partial cell is dropped; parsed blobs have
    /// none).
    fn cells(w: &[u8]) -> &[Self::Raw];
    /// A cell's value.
    fn value(c: Self::Raw) -> f32;
}

/// f32 little-endian cells.
pub(crate) struct F32Cell;
/// f16 little-endian cells.
pub(crate) struct F16Cell;
/// int8 codes.
pub(crate) struct I8Cell;

impl Cell for F32Cell {
    type Raw = [u8; 4];
    #[inline(always)]
    fn cells(w: &[u8]) -> &[[u8; 4]] {
        w.as_chunks::<4>().0
    }
    #[inline(always)]
    fn value(c: [u8; 4]) -> f32 {
        f32::from_le_bytes(c)
    }
}

impl Cell for F16Cell {
    type Raw = [u8; 2];
    #[inline(always)]
    fn cells(w: &[u8]) -> &[[u8; 2]] {
        w.as_chunks::<2>().0
    }
    #[inline(always)]
    fn value(c: [u8; 2]) -> f32 {
        crate::quant::f16_to_f32(u16::from_le_bytes(c))
    }
}

impl Cell for I8Cell {
    type Raw = u8;
    #[inline(always)]
    fn cells(w: &[u8]) -> &[u8] {
        w
    }
    #[inline(always)]
    fn value(c: u8) -> f32 {
        f32::from(c as i8)
    }
}

#[inline(always)]
fn tile<C: Cell, const T: usize>(w: &[C::Raw], cols: usize, j0: usize, xs: &[&[f32]], y: &mut [f32]) {
    let mut acc = [0.0f32; T];
    if let Some(init) = y.get(j0..j0 + T) {
        acc.copy_from_slice(init);
    }
    let mut at = j0;
    for x in xs {
        for &xi in *x {
            if xi != 0.0
                && let Some(row) = w.get(at..at + T)
            {
                for (a, &c) in acc.iter_mut().zip(row) {
                    *a += xi * C::value(c);
                }
            }
            at += cols;
        }
    }
    if let Some(out) = y.get_mut(j0..j0 + T) {
        out.copy_from_slice(&acc);
    }
}

/// `y[..cols] = bias + Σ_i x_i W[i, :]`, where `x` is the concatenation of `xs` (`rows`
/// values in all); `w` and `bias` are the blob's little-endian f32 bytes. Public so that
/// benchmarks can count it against other matrix-vector products (`benches/nalgebra.sh`).
#[inline]
pub fn dense(w: &[u8], bias: &[u8], _rows: usize, cols: usize, xs: &[&[f32]], y: &mut [f32]) {
    dense_cells::<F32Cell>(w, bias, cols, xs, y);
}

/// [`dense`] for a layer of any weight type, with the bias row of `item`.
#[inline]
pub(crate) fn dense_layer(l: &Layer<'_>, item: usize, cols: usize, xs: &[&[f32]], y: &mut [f32]) {
    dense_layer_in::<true>(l, item, cols, xs, y);
}

/// [`dense_layer`] inlined into its caller when `INLINE` (the AVX2 build, whose caller is
/// compiled for AVX2: `crate::cpu`); called as the portable build always called it otherwise.
#[inline(always)]
pub(crate) fn dense_layer_in<const INLINE: bool>(l: &Layer<'_>, item: usize, cols: usize, xs: &[&[f32]], y: &mut [f32]) {
    if !INLINE {
        return dense_layer(l, item, cols, xs, y);
    }
    let bias = l.bias(item);
    match l.ty {
        WeightType::F32 => dense_cells::<F32Cell>(l.w, bias.row, cols, xs, y),
        WeightType::F16 => outlined(|| dense_cells::<F16Cell>(l.w, bias.row, cols, xs, y)),
        WeightType::Int8 => outlined(|| dense_i8(l.w, l.s, bias, cols, xs, y)),
    }
}

/// The float product over weights of cell type `C`; `bias` is the row's cells of the same
/// type (f32 and f16 layers store their biases as their weights).
#[inline(always)]
fn dense_cells<C: Cell>(w: &[u8], bias: &[u8], cols: usize, xs: &[&[f32]], y: &mut [f32]) {
    let y = match y.get_mut(..cols) {
        Some(y) => y,
        None => return,
    };
    let bias = C::cells(bias);
    for (j, o) in y.iter_mut().enumerate() {
        *o = bias.get(j).map_or(0.0, |&c| C::value(c));
    }
    let w = C::cells(w);
    let mut j0 = 0;
    while j0 + 32 <= cols {
        tile::<C, 32>(w, cols, j0, xs, y);
        j0 += 32;
    }
    while j0 + 8 <= cols {
        tile::<C, 8>(w, cols, j0, xs, y);
        j0 += 8;
    }
    while j0 < cols {
        tile::<C, 1>(w, cols, j0, xs, y);
        j0 += 1;
    }
}

/// The int8 forward product: `y[..cols] = b_j + (s_x · s_j) · Σ_i x_q,i · q_ij`, with the
/// input quantised to i16 at one scale `s_x = max |x| / 32767` and the sums in i32 (exact; no
/// overflow for the ≤ [`crate::quant::MAX_INT8_ROWS`] rows a parsed blob has). Inputs that
/// quantise to 0 (ReLU-inactive units among them) are skipped, which is exact.
pub(crate) fn dense_i8(w: &[u8], scales: &[u8], bias: Bias<'_>, cols: usize, xs: &[&[f32]], y: &mut [f32]) {
    let y = match y.get_mut(..cols) {
        Some(y) => y,
        None => return,
    };
    for (j, o) in y.iter_mut().enumerate() {
        *o = bias.get(j);
    }
    let m = xs.iter().flat_map(|x| x.iter()).fold(0.0f32, |m, v| m.max(v.abs()));
    if !(m > 0.0 && m.is_finite()) {
        return;
    }
    let (sx, inv) = (m / 32767.0, 32767.0 / m);
    let mut j0 = 0;
    while j0 + 32 <= cols {
        tile_i8::<32>(w, scales, cols, j0, xs, (sx, inv), y);
        j0 += 32;
    }
    while j0 + 8 <= cols {
        tile_i8::<8>(w, scales, cols, j0, xs, (sx, inv), y);
        j0 += 8;
    }
    while j0 + 2 <= cols {
        tile_i8::<2>(w, scales, cols, j0, xs, (sx, inv), y);
        j0 += 2;
    }
    while j0 < cols {
        tile_i8::<1>(w, scales, cols, j0, xs, (sx, inv), y);
        j0 += 1;
    }
}

/// `libm::roundf(v) as i32` (half away from zero, saturating, NaN to 0), inline and without
/// the call: `v as i32` truncates, and `v − trunc(v)` is exact (for |v| < 2²³ both are
/// multiples of v's ulp and the difference is below 1; from 2²³ up v is an integer and the
/// difference 0; beyond the i32 range the truncation saturates and so does the step).
/// Tested equal to `roundf` on every 251st f32 bit pattern and on both sides of every
/// half-integer to 70,000 (`runtime/tests/quant.rs`).
#[inline(always)]
pub fn round_to_i32(v: f32) -> i32 {
    let t = v as i32;
    let f = v - t as f32;
    if f >= 0.5 {
        t.saturating_add(1)
    } else if f <= -0.5 {
        t.saturating_sub(1)
    } else {
        t
    }
}

#[inline(always)]
fn tile_i8<const T: usize>(w: &[u8], scales: &[u8], cols: usize, j0: usize, xs: &[&[f32]], (sx, inv): (f32, f32), y: &mut [f32]) {
    let mut acc = [0i32; T];
    let mut at = j0;
    for x in xs {
        for &xi in *x {
            let q = round_to_i32(xi * inv).clamp(-32767, 32767);
            if q != 0
                && let Some(row) = w.get(at..at + T)
            {
                for (a, &c) in acc.iter_mut().zip(row) {
                    *a += q * i32::from(c as i8);
                }
            }
            at += cols;
        }
    }
    for (k, (o, &a)) in y.iter_mut().skip(j0).take(T).zip(&acc).enumerate() {
        *o += (sx * f32_element(scales, j0 + k)) * a as f32;
    }
}

/// `c[i][a] = Σ_n W[off + i, j_n] · compact[n][a]` for the inputs `i` of the segment `x` (at
/// row offset `off`) with `x_i ≠ 0`; 0 for the others. `j_n = active[n]`. The actions are the
/// lanes: `c[i]` and `compact[n]` are `A`-wide vectors, and the non-zero rows go in blocks, so
/// each `compact[n]` load serves several rows: 4 rows for up to 8 lanes (8 accumulators of
/// 4-wide SSE registers, the factor vector in 2 more), 2 for wider lane counts so that the
/// accumulators still fit the 16 vector registers (x86-64) without spilling.
///
/// For an int8 layer the factors must carry the column scales (`compact[n] = s_j · f_j`); the
/// product is then over the codes.
#[inline]
pub(crate) fn dense_t<const A: usize>(
    l: &Layer<'_>,
    cols: usize,
    off: usize,
    x: &[f32],
    factors: (&[u16], &[[f32; A]]),
    c: &mut [[f32; A]],
) {
    dense_t_in::<true, A>(l, cols, off, x, factors, c);
}

/// [`dense_t`] inlined into its caller when `INLINE` (as [`dense_layer_in`]).
#[inline(always)]
pub(crate) fn dense_t_in<const INLINE: bool, const A: usize>(
    l: &Layer<'_>,
    cols: usize,
    off: usize,
    x: &[f32],
    factors: (&[u16], &[[f32; A]]),
    c: &mut [[f32; A]],
) {
    if !INLINE {
        return dense_t(l, cols, off, x, factors, c);
    }
    match l.ty {
        WeightType::F32 => dense_t_cells::<F32Cell, A>(l.w, cols, off, x, factors, c),
        WeightType::F16 => outlined(|| dense_t_cells::<F16Cell, A>(l.w, cols, off, x, factors, c)),
        WeightType::Int8 => outlined(|| dense_t_cells::<I8Cell, A>(l.w, cols, off, x, factors, c)),
    }
}

/// Runs `f` out of line: the quantised types' kernels are called, so that only the f32 one is
/// inlined where the kernels are used (three inlined copies cost the Cortex-M4F's f32
/// relevance 12 % more instructions, measured: the callers' loops were no longer inlined).
#[inline(never)]
fn outlined<R>(f: impl FnOnce() -> R) -> R {
    f()
}

#[inline(always)]
fn dense_t_cells<C: Cell, const A: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (active, compact): (&[u16], &[[f32; A]]),
    c: &mut [[f32; A]],
) {
    if A <= 8 {
        dense_t_blocks::<C, 4, A>(w, cols, off, x, (active, compact), c);
    } else {
        dense_t_blocks::<C, 2, A>(w, cols, off, x, (active, compact), c);
    }
}

/// [`dense_t`] with the non-zero rows in blocks of `K`.
#[inline(always)]
fn dense_t_blocks<C: Cell, const K: usize, const A: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (active, compact): (&[u16], &[[f32; A]]),
    c: &mut [[f32; A]],
) {
    let w = C::cells(w);
    let row = |i: usize| w.get((off + i) * cols..(off + i + 1) * cols).unwrap_or(&[]);
    let mut block = [0usize; K];
    let mut held = 0;
    for i in 0..x.len().min(c.len()) {
        c[i] = [0.0; A];
        if x[i] != 0.0 {
            block[held] = i;
            held += 1;
            if held == K {
                let acc = rows_t::<C, K, A>(block.map(row), cols, active, compact);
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
        let [acc] = rows_t::<C, 1, A>([row(i)], cols, active, compact);
        if let Some(ci) = c.get_mut(i) {
            *ci = acc;
        }
    }
}

/// The accumulators of `K` weight rows (each `cols` cells, or empty for a short blob) against
/// the active units' factors.
#[inline(always)]
fn rows_t<C: Cell, const K: usize, const A: usize>(
    rows: [&[C::Raw]; K],
    cols: usize,
    active: &[u16],
    compact: &[[f32; A]],
) -> [[f32; A]; K] {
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
            let wv = C::value(r[j]);
            for (o, sa) in acc_k.iter_mut().zip(s) {
                *o += wv * sa;
            }
        }
    }
    acc
}

/// Positive and negative pre-activation parts: `zp[j] = b⁺ + Σ_i (x_i W[i,j])⁺`,
/// `zn[j] = b⁻ + Σ_i (x_i W[i,j])⁻`, with `W` the layer's weights as the network computes with
/// them (an int8 layer's `s_j q_ij`; `s_j ≥ 0`, so its parts are `s_j (x_i q_ij)^±`).
pub(crate) fn dense_pm(l: &Layer<'_>, bias: Bias<'_>, cols: usize, xs: &[&[f32]], zp: &mut [f32], zn: &mut [f32]) {
    match l.ty {
        WeightType::F32 => dense_pm_cells::<F32Cell>(l.w, bias.row, cols, xs, zp, zn),
        WeightType::F16 => outlined(|| dense_pm_cells::<F16Cell>(l.w, bias.row, cols, xs, zp, zn)),
        WeightType::Int8 => {
            let (np, nn) = (cols.min(zp.len()), cols.min(zn.len()));
            let (zp, zn) = (&mut zp[..np], &mut zn[..nn]);
            // The int8 bias is added after the sums are scaled (its own scales: `bias.get`).
            dense_pm_cells::<I8Cell>(l.w, &[], cols, xs, zp, zn);
            for (j, (p, n)) in zp.iter_mut().zip(zn.iter_mut()).enumerate() {
                let (b, s) = (bias.get(j), l.scale(j));
                *p = b.max(0.0) + s * *p;
                *n = b.min(0.0) + s * *n;
            }
        }
    }
}

fn dense_pm_cells<C: Cell>(w: &[u8], bias: &[u8], cols: usize, xs: &[&[f32]], zp: &mut [f32], zn: &mut [f32]) {
    let bias = C::cells(bias);
    for j in 0..cols.min(zp.len()).min(zn.len()) {
        let b = bias.get(j).map_or(0.0, |&c| C::value(c));
        zp[j] = b.max(0.0);
        zn[j] = b.min(0.0);
    }
    let w = C::cells(w);
    let mut at = 0;
    for x in xs {
        for &xi in *x {
            if xi != 0.0
                && let Some(row) = w.get(at..at + cols)
            {
                for ((p, n), &c) in zp.iter_mut().zip(zn.iter_mut()).zip(row) {
                    let z = xi * C::value(c);
                    *p += z.max(0.0);
                    *n += z.min(0.0);
                }
            }
            at += cols;
        }
    }
}

/// The αβ transposed product over one input segment `x` (at row offset `off`): for `x_i > 0`,
/// `c[i][a] = Σ_j W⁺[i,j] sp[j][a] − W⁻[i,j] sn[j][a]`; for `x_i < 0` the parts swap (there
/// `(x w)⁺ = x w⁻`); zero inputs get 0. Actions are the lanes, as in [`dense_t`]; for an int8
/// layer `sp`, `sn` carry the column scales, as `dense_t`'s factors do.
pub(crate) fn dense_t_pm<const A: usize>(
    l: &Layer<'_>,
    cols: usize,
    off: usize,
    x: &[f32],
    factors: (&[[f32; A]], &[[f32; A]]),
    active: &[u16],
    c: &mut [[f32; A]],
) {
    match l.ty {
        WeightType::F32 => dense_t_pm_cells::<F32Cell, A>(l.w, cols, off, x, factors, active, c),
        WeightType::F16 => outlined(|| dense_t_pm_cells::<F16Cell, A>(l.w, cols, off, x, factors, active, c)),
        WeightType::Int8 => outlined(|| dense_t_pm_cells::<I8Cell, A>(l.w, cols, off, x, factors, active, c)),
    }
}

fn dense_t_pm_cells<C: Cell, const A: usize>(
    w: &[u8],
    cols: usize,
    off: usize,
    x: &[f32],
    (sp, sn): (&[[f32; A]], &[[f32; A]]),
    active: &[u16],
    c: &mut [[f32; A]],
) {
    let w = C::cells(w);
    for (i, (&xi, ci)) in x.iter().zip(c.iter_mut()).enumerate() {
        let mut acc = [0.0f32; A];
        if xi != 0.0
            && let Some(row) = w.get((off + i) * cols..(off + i + 1) * cols)
        {
            for &j in active {
                let j = usize::from(j);
                let (Some(&cell), Some(p), Some(n)) = (row.get(j), sp.get(j), sn.get(j)) else { continue };
                let wv = C::value(cell);
                let (pos, neg) = if xi > 0.0 { (wv.max(0.0), wv.min(0.0)) } else { (wv.min(0.0), wv.max(0.0)) };
                for ((o, p), n) in acc.iter_mut().zip(p).zip(n) {
                    *o += pos * p - neg * n;
                }
            }
        }
        *ci = acc;
    }
}
