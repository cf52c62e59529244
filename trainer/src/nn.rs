//! Dense layers over flat parameter buffers, the MLP, and Adam.
//!
//! Every network keeps all of its parameters in one `Vec<f32>`, layer after layer, each layer
//! its `rows × cols` weight matrix with one row per *input* (`w[i * cols + j]`, the blob's
//! layout, so export is a copy) followed by `bias_rows × cols` biases. Activations are row-major
//! `[samples·items × features]` matrices; products go through `ndarray`'s `general_mat_mul`
//! (single-threaded `matrixmultiply` sgemm). Gradients live in a buffer shaped like the
//! parameters, so Adam and Polyak averaging are single loops.
//!
//! Every backward pass here is checked against central finite differences in
//! `trainer/tests/gradients.rs`, layer by layer and end to end.
use ndarray::linalg::general_mat_mul;
use ndarray::{ArrayView2, ArrayViewMut2};
use rand::Rng;
use serde::{Deserialize, Serialize};

/// The matrix-multiply library behind [`gemm`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    /// `matrixmultiply` (through ndarray): AVX2/FMA kernels at most.
    MatrixMultiply,
    /// The `gemm` crate: AVX-512 kernels where the CPU has them (runtime dispatch).
    Gemm,
}

static BACKEND: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(1);

/// Selects the matrix-multiply library for the whole process (for side-by-side benchmarks;
/// each gives deterministic results on a given machine, not bit-equal to the other's).
pub fn set_backend(b: Backend) {
    BACKEND.store(b as u8, std::sync::atomic::Ordering::Relaxed);
}

/// The library in use.
pub fn backend() -> Backend {
    if BACKEND.load(std::sync::atomic::Ordering::Relaxed) == 0 { Backend::MatrixMultiply } else { Backend::Gemm }
}

/// `C = op(A)·op(B) + β·C` on row-major slices; `op(A)` is `m × k` (stored `k × m` when `ta`),
/// `op(B)` is `k × n` (stored `n × k` when `tb`).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gemm(m: usize, n: usize, k: usize, a: &[f32], ta: bool, b: &[f32], tb: bool, beta: f32, c: &mut [f32]) {
    if backend() == Backend::Gemm {
        return gemm_crate(m, n, k, a, ta, b, tb, beta, c);
    }
    fn view(x: &[f32], r: usize, c: usize, t: bool) -> ArrayView2<'_, f32> {
        if t {
            ArrayView2::from_shape((c, r), &x[..r * c]).expect("gemm operand shape").reversed_axes()
        } else {
            ArrayView2::from_shape((r, c), &x[..r * c]).expect("gemm operand shape")
        }
    }
    let (a, b) = (view(a, m, k, ta), view(b, k, n, tb));
    let mut c = ArrayViewMut2::from_shape((m, n), &mut c[..m * n]).expect("gemm output shape");
    general_mat_mul(1.0, &a, &b, beta, &mut c);
}

/// [`gemm`] through the `gemm` project's f32 kernels (`gemm-f32`: the crate `gemm` dispatches
/// f32 products to, without its f64 and complex kernels, which this trainer never runs), whose
/// raw-pointer interface is wrapped here once.
///
/// The kernels prefer a column-major destination, so a row-major `C` (column stride 1, row
/// stride `n`) is computed as its transpose, `Cᵀ = op(B)ᵀ·op(A)ᵀ`, with `m` and `n` and the
/// operands swapped — the orientation the `gemm` crate's front end picks for it, so results are
/// the same bits as through that front end (`n = 1` is already column-major and is not swapped).
#[allow(clippy::too_many_arguments)]
#[allow(unsafe_code)]
fn gemm_crate(m: usize, n: usize, k: usize, a: &[f32], ta: bool, b: &[f32], tb: bool, beta: f32, c: &mut [f32]) {
    assert!(a.len() >= m * k && b.len() >= k * n && c.len() >= m * n, "gemm operand shapes");
    let (a_rs, a_cs) = if ta { (1, m as isize) } else { (k as isize, 1) };
    let (b_rs, b_cs) = if tb { (1, k as isize) } else { (n as isize, 1) };
    // (rows, cols, dst column stride, dst row stride, lhs, its column and row strides, rhs, its
    // column and row strides) of the product the kernels compute.
    let (rows, cols, dst_cs, dst_rs, lhs, lhs_cs, lhs_rs, rhs, rhs_cs, rhs_rs) = if 1 < n {
        (n, m, n as isize, 1, b.as_ptr(), b_rs, b_cs, a.as_ptr(), a_rs, a_cs)
    } else {
        (m, n, 1, n as isize, a.as_ptr(), a_cs, a_rs, b.as_ptr(), b_cs, b_rs)
    };
    // SAFETY: the asserts above keep every index the strides reach inside its slice: element
    // (i, l) of op(A) is at i·a_rs + l·a_cs ≤ (m − 1)·k + (k − 1) < m·k (or the transposed
    // bound), likewise for op(B) and C (row-major m × n, row stride n); every stride is
    // positive; `c` is borrowed mutably and does not alias `a` or `b`. The kernels compute
    // dst = α·dst + β·lhs·rhs, reading dst only when `read_dst`.
    unsafe {
        gemm_f32::gemm::f32::get_gemm_fn()(
            rows,
            cols,
            k,
            c.as_mut_ptr(),
            dst_cs,
            dst_rs,
            beta != 0.0,
            lhs,
            lhs_cs,
            lhs_rs,
            rhs,
            rhs_cs,
            rhs_rs,
            beta,
            1.0,
            false,
            false,
            false,
            gemm_common::Parallelism::None,
        );
    }
}

/// One affine layer inside a flat parameter buffer: `z = x·W + b[item]`, where the rows of `x`
/// are ordered (sample, item) and `item = row % bias_rows` selects a per-item bias (one bias
/// row per edge or node in a GN layer, one for a plain dense layer).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Dense {
    /// First parameter of this layer in the buffer.
    pub offset: usize,
    /// Inputs.
    pub rows: usize,
    /// Outputs.
    pub cols: usize,
    /// Bias rows (items).
    pub bias_rows: usize,
}

impl Dense {
    /// Parameters of the layer.
    pub fn len(&self) -> usize {
        (self.rows + self.bias_rows) * self.cols
    }
    /// True when the layer has no parameters.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    fn split(&self) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
        let w = self.offset..self.offset + self.rows * self.cols;
        (w.clone(), w.end..self.offset + self.len())
    }
    /// The layer's values (weights then biases) in `params`.
    pub fn values<'a>(&self, params: &'a [f32]) -> &'a [f32] {
        &params[self.offset..self.offset + self.len()]
    }

    /// PyTorch's `nn.Linear` default, `U(−1/√rows, 1/√rows)` for weights and biases.
    pub fn init(&self, params: &mut [f32], rng: &mut impl Rng) {
        let bound = 1.0 / (self.rows.max(1) as f32).sqrt();
        for p in &mut params[self.offset..self.offset + self.len()] {
            *p = rng.random_range(-bound..=bound);
        }
    }

    /// `z = x·W + b[item]` for `m` rows.
    pub fn forward(&self, params: &[f32], x: &[f32], m: usize, z: &mut Vec<f32>) {
        let (w, b) = self.split();
        let (c, b) = (self.cols, &params[b]);
        z.resize(m * c, 0.0);
        gemm(m, c, self.rows, x, false, &params[w], false, 0.0, z);
        for (r, row) in z.chunks_exact_mut(c).enumerate() {
            let item = r % self.bias_rows;
            for (z, b) in row.iter_mut().zip(&b[item * c..(item + 1) * c]) {
                *z += b;
            }
        }
    }

    /// Accumulates `∂L/∂W += xᵀ·dz` and `∂L/∂b[item] += Σ dz` into `grads`.
    pub fn backward_params(&self, x: &[f32], dz: &[f32], m: usize, grads: &mut [f32]) {
        let (w, b) = self.split();
        let c = self.cols;
        gemm(self.rows, c, m, x, true, dz, false, 1.0, &mut grads[w]);
        let gb = &mut grads[b];
        for (r, row) in dz[..m * c].chunks_exact(c).enumerate() {
            let item = r % self.bias_rows;
            for (g, d) in gb[item * c..(item + 1) * c].iter_mut().zip(row) {
                *g += d;
            }
        }
    }

    /// `dx = dz·Wᵀ` (`beta = 1` adds to `dx`).
    pub fn backward_input(&self, params: &[f32], dz: &[f32], m: usize, beta: f32, dx: &mut Vec<f32>) {
        let (w, _) = self.split();
        dx.resize(m * self.rows, 0.0);
        gemm(m, self.rows, self.cols, dz, false, &params[w], true, beta, dx);
    }
}

/// In place: `d ← d ⊙ [y > 0]` (ReLU's derivative taken from its output `y`).
pub(crate) fn relu_mask(d: &mut [f32], y: &[f32]) {
    // A select, not a conditional store, so that it vectorises.
    for (d, y) in d.iter_mut().zip(y) {
        *d = if *y > 0.0 { *d } else { 0.0 };
    }
}

/// In place ReLU.
pub(crate) fn relu(z: &mut [f32]) {
    for z in z {
        *z = z.max(0.0);
    }
}

/// A multi-layer perceptron: dense layers with ReLU between them, none after the last.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    /// The layers, input first.
    pub layers: Vec<Dense>,
}

/// The activations of one batched MLP forward pass, kept for the backward pass.
#[derive(Clone, Debug, Default)]
pub struct MlpCache {
    m: usize,
    /// `acts[0]` is the input, `acts[i]` the output of layer `i − 1` (after ReLU if hidden).
    acts: Vec<Vec<f32>>,
    grad: [Vec<f32>; 2],
}

impl Mlp {
    /// `input → hidden… → output`.
    pub fn new(input: usize, hidden: &[usize], output: usize) -> Self {
        let mut layers = Vec::new();
        let mut offset = 0;
        let mut rows = input;
        for &cols in hidden.iter().chain([&output]) {
            let d = Dense { offset, rows, cols, bias_rows: 1 };
            offset += d.len();
            layers.push(d);
            rows = cols;
        }
        Mlp { layers }
    }
    /// Parameter count.
    pub fn params(&self) -> usize {
        self.layers.iter().map(Dense::len).sum()
    }
    /// Input width.
    pub fn input(&self) -> usize {
        self.layers[0].rows
    }
    /// Output width.
    pub fn output(&self) -> usize {
        self.layers[self.layers.len() - 1].cols
    }

    /// Forward pass of `m` rows of `x`; the output is `cache.output()`.
    pub fn forward(&self, params: &[f32], x: &[f32], m: usize, cache: &mut MlpCache) {
        cache.m = m;
        cache.acts.resize_with(self.layers.len() + 1, Vec::new);
        cache.acts[0].clear();
        cache.acts[0].extend_from_slice(&x[..m * self.input()]);
        let last = self.layers.len() - 1;
        for (l, d) in self.layers.iter().enumerate() {
            let (done, rest) = cache.acts.split_at_mut(l + 1);
            d.forward(params, &done[l], m, &mut rest[0]);
            if l < last {
                relu(&mut rest[0]);
            }
        }
    }

    /// Backward pass from `dout` (`m × output`): accumulates parameter gradients into `grads`
    /// when given, and writes the input gradient into `dx` when given.
    pub fn backward(&self, params: &[f32], cache: &mut MlpCache, dout: &[f32], mut grads: Option<&mut [f32]>, dx: Option<&mut Vec<f32>>) {
        let m = cache.m;
        let [cur, next] = &mut cache.grad;
        cur.clear();
        cur.extend_from_slice(&dout[..m * self.output()]);
        for (l, d) in self.layers.iter().enumerate().rev() {
            if l + 1 < self.layers.len() {
                relu_mask(cur, &cache.acts[l + 1]);
            }
            if let Some(g) = grads.as_deref_mut() {
                d.backward_params(&cache.acts[l], cur, m, g);
            }
            if l > 0 {
                d.backward_input(params, cur, m, 0.0, next);
                std::mem::swap(cur, next);
            } else if let Some(dx) = dx {
                d.backward_input(params, cur, m, 0.0, dx);
                return;
            }
        }
    }
}

impl MlpCache {
    /// The last forward pass's output, `m × output` row-major.
    pub fn output(&self) -> &[f32] {
        self.acts.last().map_or(&[], Vec::as_slice)
    }
}

/// Adam (Kingma & Ba; PyTorch's form, no weight decay).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Adam {
    /// Learning rate.
    pub lr: f32,
    /// First-moment decay.
    pub beta1: f32,
    /// Second-moment decay.
    pub beta2: f32,
    /// Denominator stabiliser.
    pub eps: f32,
    /// Steps taken.
    pub t: u64,
    m: Vec<f32>,
    v: Vec<f32>,
}

impl Adam {
    /// Parameters it keeps moments of.
    pub fn len(&self) -> usize {
        if self.m.len() == self.v.len() { self.m.len() } else { usize::MAX }
    }
    /// True when it keeps none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Adam for `n` parameters with PyTorch's defaults (β = 0.9, 0.999; ε = 1e-8).
    pub fn new(n: usize, lr: f32) -> Self {
        Adam { lr, beta1: 0.9, beta2: 0.999, eps: 1e-8, t: 0, m: vec![0.0; n], v: vec![0.0; n] }
    }

    /// One step along `grads`.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        self.t += 1;
        let t = self.t as i32;
        let c1 = 1.0 - self.beta1.powi(t);
        let c2 = 1.0 - self.beta2.powi(t);
        let step = self.lr / c1;
        let c2s = c2.sqrt();
        let (b1, b2, eps) = (self.beta1, self.beta2, self.eps);
        for (((p, g), m), v) in params.iter_mut().zip(grads).zip(&mut self.m).zip(&mut self.v) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *p -= step * *m / (v.sqrt() / c2s + eps);
        }
    }
}
