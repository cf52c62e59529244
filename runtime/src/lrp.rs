//! Layer-wise relevance propagation: [`Policy::relevance`] fills a [`Relevance`] with the
//! whole matrix `R[action][component]` for the observation of the last `act`.
//!
//! # Method
//! * The seed for action `i` is its pre-tanh mean `μ_i` alone (`r = μ ⊙ e_i`); tanh and the
//!   control-range scaling are not explained.
//! * Every linear layer `z_j = Σ_i x_i w_ij + b_j` redistributes the relevance `R_j` of its
//!   outputs to its inputs by the chosen [`Rule`]:
//!   * ε-rule: `R_i = Σ_j x_i w_ij / (z_j + ε·sign(z_j)) · R_j` (sign(0) = +1);
//!   * αβ-rule on contributions `z_ij = x_i w_ij`: `R_i = Σ_j (α z_ij⁺ / z_j⁺ − β z_ij⁻ / z_j⁻) R_j`
//!     with `z_j^± = b_j^± + Σ_i z_ij^±` (α − β = 1; z⁺ is α = 1, β = 0).
//! * ReLU passes relevance unchanged. Sum and mean aggregations, and concatenated inputs,
//!   split relevance in proportion to each member's contribution; max gives it all to the
//!   (first) winner.
//! * What does not reach an input is **absorbed**: by the biases (`b_j s_j`), and by the ε
//!   stabiliser (or, in αβ, by a side with no contributions); both are reported, so that for
//!   every action `Σ input relevance + absorbed = μ_i` to float precision.
//! * Per-component relevance is the sum over that component's observation features.
//!
//! # Cost
//! All action seeds go down together: each layer first turns the relevance of its outputs into
//! per-unit factors `s[a][j]` (ε: `R_j / (z_j ± ε)`), then one transposed product gives
//! `c[a][i] = Σ_j w_ij s[a][j]` for every action, reading each weight row once; the relevance
//! of input `i` is `x_i · c[a][i]`. Forward activations are reused (a ReLU unit's `z_j` is its
//! output), and inputs that are exactly 0 are skipped (their relevance is 0). With the ε-rule
//! this is, per action, the work of one backward pass — see `benches/README.md` for the
//! measured multiple of one `act`.
use crate::blob::Aggregation;
use crate::error::RunError;
use crate::forward::Workspace;
use crate::kernel::{dense_pm, dense_t, dense_t_pm};
use crate::policy::{Policy, id};

/// A relevance rule.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Rule {
    /// ε-rule with the given ε (> 0), sign-matched stabiliser.
    Epsilon(f32),
    /// αβ-rule (α − β = 1 conserves relevance; α = 1, β = 0 is the z⁺ rule).
    AlphaBeta {
        /// Weight of positive contributions.
        alpha: f32,
        /// Weight of negative contributions.
        beta: f32,
    },
}

impl Rule {
    /// The z⁺ rule (αβ with α = 1, β = 0).
    pub const Z_PLUS: Rule = Rule::AlphaBeta { alpha: 1.0, beta: 0.0 };
}

/// The output of one relevance call, for a policy of capacity `<N, E, _, F, A>`: RAM
/// [`Relevance::BYTES`] = `4·A·(N + F·(E + N) + 3)` bytes + 2 words (2.3 KiB for HalfCheetah).
#[derive(Clone, Debug)]
pub struct Relevance<const N: usize, const E: usize, const F: usize, const A: usize> {
    pub(crate) matrix: [[f32; N]; A],
    pub(crate) xe: [[[f32; F]; E]; A],
    pub(crate) xv: [[[f32; F]; N]; A],
    pub(crate) absorbed: [[f32; 2]; A],
    pub(crate) mu: [f32; A],
    pub(crate) actions: usize,
    pub(crate) components: usize,
}

impl<const N: usize, const E: usize, const F: usize, const A: usize> Default for Relevance<N, E, F, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const E: usize, const F: usize, const A: usize> Relevance<N, E, F, A> {
    /// RAM cost in bytes.
    pub const BYTES: usize = core::mem::size_of::<Self>();

    /// An empty result (`const`, for `static`s).
    pub const fn new() -> Self {
        Relevance {
            matrix: [[0.0; N]; A],
            xe: [[[0.0; F]; E]; A],
            xv: [[[0.0; F]; N]; A],
            absorbed: [[0.0; 2]; A],
            mu: [0.0; A],
            actions: 0,
            components: 0,
        }
    }
    /// Number of action rows.
    pub fn actions(&self) -> usize {
        self.actions
    }
    /// Number of component columns.
    pub fn components(&self) -> usize {
        self.components
    }
    /// `R[action][component]` (0 out of range).
    pub fn get(&self, action: usize, component: usize) -> f32 {
        if action < self.actions && component < self.components { self.matrix[action][component] } else { 0.0 }
    }
    /// Row `action` of the matrix (`components()` entries).
    pub fn row(&self, action: usize) -> &[f32] {
        self.matrix.get(action).map_or(&[], |r| &r[..self.components])
    }
    /// The seed `μ_action`.
    pub fn mu(&self, action: usize) -> f32 {
        self.mu.get(action).copied().unwrap_or(0.0)
    }
    /// Relevance absorbed by biases for `action`.
    pub fn absorbed_bias(&self, action: usize) -> f32 {
        self.absorbed.get(action).map_or(0.0, |a| a[0])
    }
    /// Relevance absorbed by the stabiliser (ε) or a side without contributions (αβ).
    pub fn absorbed_stabilizer(&self, action: usize) -> f32 {
        self.absorbed.get(action).map_or(0.0, |a| a[1])
    }
    /// Relevance of edge `edge`'s input feature `slot` for `action`.
    pub fn edge_input(&self, action: usize, edge: usize, slot: usize) -> f32 {
        self.xe.get(action).and_then(|r| r.get(edge)).and_then(|r| r.get(slot)).copied().unwrap_or(0.0)
    }
    /// Relevance of node `node`'s input feature `slot` for `action`.
    pub fn node_input(&self, action: usize, node: usize, slot: usize) -> f32 {
        self.xv.get(action).and_then(|r| r.get(node)).and_then(|r| r.get(slot)).copied().unwrap_or(0.0)
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Policy<'_, N, E, W, F, A> {
    /// Relevance of the input feature that observation element `i` feeds, for `action`.
    pub fn obs_relevance(&self, rel: &Relevance<N, E, F, A>, action: usize, i: usize) -> f32 {
        let (fe, fv, es) = (self.dims.edge_in, self.dims.node_in, self.dims.edge_slots());
        match self.obs_slot(i) {
            Some(s) if s < es => rel.edge_input(action, s / fe, s % fe),
            Some(s) if fv > 0 => rel.node_input(action, (s - es) / fv, (s - es) % fv),
            _ => 0.0,
        }
    }
}

/// The per-unit factor buffers of one layer: `s` (ε, or αβ's positive side), αβ's negative
/// side, and αβ's `z⁺`, `z⁻`.
type Scratch<'s, const W: usize, const A: usize> = (&'s mut [[f32; W]; A], &'s mut [[f32; W]; A], &'s mut [f32; W], &'s mut [f32; W]);

fn sign1(z: f32) -> f32 {
    if z < 0.0 { -1.0 } else { 1.0 }
}

/// Turns the relevance `r(a, j)` of a layer's `cols` outputs into the per-unit factors of the
/// rule, runs the transposed product over the layer's inputs `xs`, and books what is absorbed.
#[allow(clippy::too_many_arguments)]
#[inline]
fn back<const W: usize, const A: usize>(
    rule: Rule,
    (w, bias, cols): (&[u8], &[u8], usize),
    xs: &[&[f32]],
    z: impl Fn(usize) -> f32,
    r: impl Fn(usize, usize) -> f32,
    na: usize,
    scratch: Scratch<'_, W, A>,
    absorbed: &mut [[f32; 2]; A],
    sink: impl FnMut(usize, f32, &[f32; A]),
) {
    let (s, sn, zp, zn) = scratch;
    let cols = cols.min(W);
    match rule {
        Rule::Epsilon(eps) => {
            for (a, (s_a, ab)) in s.iter_mut().zip(absorbed.iter_mut()).enumerate() {
                for j in 0..cols {
                    let rj = if a < na { r(a, j) } else { 0.0 };
                    if rj == 0.0 {
                        s_a[j] = 0.0;
                        continue;
                    }
                    let zj = z(j);
                    let sj = rj / (zj + eps * sign1(zj));
                    let bj = crate::blob::f32_at(bias, j);
                    s_a[j] = sj;
                    ab[0] += bj * sj;
                    ab[1] += rj - zj * sj;
                }
            }
            dense_t(w, cols, s, xs, sink);
        }
        Rule::AlphaBeta { alpha, beta } => {
            dense_pm(w, bias, cols, xs, zp, zn);
            for (a, ((sp_a, sn_a), ab)) in s.iter_mut().zip(sn.iter_mut()).zip(absorbed.iter_mut()).enumerate() {
                for j in 0..cols {
                    let rj = if a < na { r(a, j) } else { 0.0 };
                    let sp = if zp[j] > 0.0 { alpha * rj / zp[j] } else { 0.0 };
                    let sm = if zn[j] < 0.0 { beta * rj / zn[j] } else { 0.0 };
                    sp_a[j] = sp;
                    sn_a[j] = sm;
                    if rj != 0.0 {
                        let bj = crate::blob::f32_at(bias, j);
                        let bias_part = sp * bj.max(0.0) - sm * bj.min(0.0);
                        ab[0] += bias_part;
                        ab[1] += rj - sp * zp[j] + sm * zn[j];
                    }
                }
            }
            dense_t_pm(w, cols, s, sn, xs, sink);
        }
    }
}

/// Adds the aggregate's `c` (per action, `w` units) to the members `pick`ed among `rows`:
/// all of it for sum, `1/n` for mean, all to the first maximal member per unit for max.
#[allow(clippy::too_many_arguments)]
#[inline]
fn distribute<const W: usize, const A: usize, const M: usize>(
    agg: Aggregation,
    c: &[[[f32; W]; 3]; A],
    seg: usize,
    rows: &[[f32; W]],
    value: &[f32; W],
    pick: impl Fn(usize) -> bool,
    w: usize,
    dst: &mut [[[f32; W]; M]; A],
) {
    match agg {
        Aggregation::Sum | Aggregation::Mean => {
            let n = rows.iter().enumerate().filter(|(k, _)| pick(*k)).count();
            let g = if agg == Aggregation::Mean && n > 0 { 1.0 / n as f32 } else { 1.0 };
            for k in (0..rows.len()).filter(|k| pick(*k)) {
                for (dst_a, c_a) in dst.iter_mut().zip(c.iter()) {
                    if let Some(d) = dst_a.get_mut(k) {
                        for (o, v) in d[..w].iter_mut().zip(&c_a[seg][..w]) {
                            *o += g * v;
                        }
                    }
                }
            }
        }
        Aggregation::Max => {
            for j in 0..w {
                if value[j] <= 0.0 {
                    continue;
                }
                if let Some(k) = (0..rows.len()).find(|&k| pick(k) && rows[k][j] == value[j]) {
                    for (dst_a, c_a) in dst.iter_mut().zip(c.iter()) {
                        if let Some(d) = dst_a.get_mut(k) {
                            d[j] += c_a[seg][j];
                        }
                    }
                }
            }
        }
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Policy<'_, N, E, W, F, A> {
    /// Computes the relevance of every component to every action for the observation of the
    /// last successful [`Policy::act`] on `ws`, with `rule`, into `out`.
    pub fn relevance(&self, ws: &mut Workspace<N, E, W, F, A>, rule: Rule, out: &mut Relevance<N, E, F, A>) -> Result<(), RunError> {
        self.check_ws(ws)?;
        let d = self.dims;
        let (ne, nn, w, na, fe, fv) = (d.edges, d.nodes, d.width, d.actions, d.edge_in, d.node_in);
        let agg = self.aggregation;
        let (send, recv) = (&self.senders, &self.receivers);
        out.xe = [[[0.0; F]; E]; A];
        out.xv = [[[0.0; F]; N]; A];
        out.absorbed = [[0.0; 2]; A];
        out.mu = ws.mu;
        out.actions = na;
        out.components = d.components;
        ws.ce = [[[0.0; W]; E]; A];
        ws.cv = [[[0.0; W]; N]; A];
        ws.cu = [[0.0; W]; A];
        let ws = &mut *ws;
        macro_rules! scratch {
            () => {
                (&mut ws.s, &mut ws.sn, &mut ws.zp, &mut ws.zn)
            };
        }
        // The sink of layers whose inputs are W-wide segments: c goes to `tmp[a][seg]`.
        macro_rules! to_tmp {
            ($tmp:expr) => {
                |r: usize, _x: f32, c: &[f32; A]| {
                    let (seg, j) = (r / w, r % w);
                    for (t, cv) in $tmp.iter_mut().zip(c.iter()) {
                        if let Some(row) = t.get_mut(seg) {
                            row[j] = *cv;
                        }
                    }
                }
            };
        }

        // Mean head: seed μ_a on output a only.
        let l = &self.layers[id::MEAN];
        ws.tmp = [[[0.0; W]; 3]; A];
        let mu = ws.mu;
        back(rule, (l.w, l.bias(0), na), &[&ws.gagg2[0][..w], &ws.gagg2[1][..w], &ws.u2[..w]], |j| mu[j], |a, j| if a == j { mu[a] } else { 0.0 }, na, scratch!(), &mut out.absorbed, to_tmp!(ws.tmp));
        distribute(agg, &ws.tmp, 0, &ws.e2[..ne], &ws.gagg2[0], |_| true, w, &mut ws.ce);
        distribute(agg, &ws.tmp, 1, &ws.v2[..nn], &ws.gagg2[1], |_| true, w, &mut ws.cv);
        for (cu, t) in ws.cu.iter_mut().zip(ws.tmp.iter()) {
            *cu = t[2];
        }

        // global2: R(u²_j) = u²_j · cu_j.
        let l = &self.layers[id::GLOBAL2];
        ws.tmp = [[[0.0; W]; 3]; A];
        let (u2, cu) = (&ws.u2, &ws.cu);
        back(rule, (l.w, l.bias(0), w), &[&ws.gagg2[0][..w], &ws.gagg2[1][..w], &ws.u1[..w]], |j| u2[j], |a, j| u2[j] * cu[a][j], na, scratch!(), &mut out.absorbed, to_tmp!(ws.tmp));
        distribute(agg, &ws.tmp, 0, &ws.e2[..ne], &ws.gagg2[0], |_| true, w, &mut ws.ce);
        distribute(agg, &ws.tmp, 1, &ws.v2[..nn], &ws.gagg2[1], |_| true, w, &mut ws.cv);
        for (cu, t) in ws.cu.iter_mut().zip(ws.tmp.iter()) {
            *cu = t[2];
        }

        // node2, node by node: c of v¹_i replaces the consumed c of v²_i in place.
        let l = &self.layers[id::NODE2];
        for i in 0..nn {
            ws.tmp = [[[0.0; W]; 3]; A];
            let (v2, cv) = (&ws.v2[i], &ws.cv);
            back(rule, (l.w, l.bias(i), w), &[&ws.agg2[i][0][..w], &ws.agg2[i][1][..w], &ws.v1[i][..w]], |j| v2[j], |a, j| v2[j] * cv[a][i][j], na, scratch!(), &mut out.absorbed, to_tmp!(ws.tmp));
            distribute(agg, &ws.tmp, 0, &ws.e2[..ne], &ws.agg2[i][0], |k| usize::from(recv[k]) == i, w, &mut ws.ce);
            distribute(agg, &ws.tmp, 1, &ws.e2[..ne], &ws.agg2[i][1], |k| usize::from(send[k]) == i, w, &mut ws.ce);
            for (cv, t) in ws.cv.iter_mut().zip(ws.tmp.iter()) {
                cv[i] = t[2];
            }
        }

        // edge2, edge by edge: c of e¹_k replaces the consumed c of e²_k.
        let l = &self.layers[id::EDGE2];
        for k in 0..ne {
            ws.tmp = [[[0.0; W]; 3]; A];
            let (e2, ce) = (&ws.e2[k], &ws.ce);
            back(rule, (l.w, l.bias(k), w), &[&ws.e1[k][..w]], |j| e2[j], |a, j| e2[j] * ce[a][k][j], na, scratch!(), &mut out.absorbed, to_tmp!(ws.tmp));
            for (ce, t) in ws.ce.iter_mut().zip(ws.tmp.iter()) {
                ce[k] = t[0];
            }
        }

        // global1.
        let l = &self.layers[id::GLOBAL1];
        ws.tmp = [[[0.0; W]; 3]; A];
        let (u1, cu) = (&ws.u1, &ws.cu);
        back(rule, (l.w, l.bias(0), w), &[&ws.gagg1[0][..w], &ws.gagg1[1][..w]], |j| u1[j], |a, j| u1[j] * cu[a][j], na, scratch!(), &mut out.absorbed, to_tmp!(ws.tmp));
        distribute(agg, &ws.tmp, 0, &ws.e1[..ne], &ws.gagg1[0], |_| true, w, &mut ws.ce);
        distribute(agg, &ws.tmp, 1, &ws.v1[..nn], &ws.gagg1[1], |_| true, w, &mut ws.cv);

        // node1: its third input segment is the node's raw features.
        let l = &self.layers[id::NODE1];
        for i in 0..nn {
            ws.tmp = [[[0.0; W]; 3]; A];
            let (v1, cv) = (&ws.v1[i], &ws.cv);
            let (tmp, xv_out) = (&mut ws.tmp, &mut out.xv);
            back(
                rule,
                (l.w, l.bias(i), w),
                &[&ws.agg1[i][0][..w], &ws.agg1[i][1][..w], &ws.xv[i][..fv]],
                |j| v1[j],
                |a, j| v1[j] * cv[a][i][j],
                na,
                scratch!(),
                &mut out.absorbed,
                |r: usize, x: f32, c: &[f32; A]| {
                    if r < 2 * w {
                        for (t, cv) in tmp.iter_mut().zip(c.iter()) {
                            t[r / w][r % w] = *cv;
                        }
                    } else {
                        for (o, cv) in xv_out.iter_mut().zip(c.iter()) {
                            if let Some(slot) = o[i].get_mut(r - 2 * w) {
                                *slot = x * cv;
                            }
                        }
                    }
                },
            );
            distribute(agg, &ws.tmp, 0, &ws.e1[..ne], &ws.agg1[i][0], |k| usize::from(recv[k]) == i, w, &mut ws.ce);
            distribute(agg, &ws.tmp, 1, &ws.e1[..ne], &ws.agg1[i][1], |k| usize::from(send[k]) == i, w, &mut ws.ce);
        }

        // edge1: relevance of the raw edge features.
        let l = &self.layers[id::EDGE1];
        for k in 0..ne {
            let (e1, ce) = (&ws.e1[k], &ws.ce);
            let xe_out = &mut out.xe;
            back(rule, (l.w, l.bias(k), w), &[&ws.xe[k][..fe]], |j| e1[j], |a, j| e1[j] * ce[a][k][j], na, scratch!(), &mut out.absorbed, |r: usize, x: f32, c: &[f32; A]| {
                for (o, cv) in xe_out.iter_mut().zip(c.iter()) {
                    if let Some(slot) = o[k].get_mut(r) {
                        *slot = x * cv;
                    }
                }
            });
        }

        // Per-component sums over each component's observation features.
        out.matrix = [[0.0; N]; A];
        for i in 0..d.obs {
            let c = self.obs_component.get(i);
            for a in 0..na {
                let r = self.obs_relevance(out, a, i);
                if let Some(cell) = out.matrix[a].get_mut(c) {
                    *cell += r;
                }
            }
        }
        Ok(())
    }
}
