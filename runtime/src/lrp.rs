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
//! # Precision
//! Everything is f32, and the relevance explains the μ the runtime computed (and acted on):
//! `Σ R + absorbed = μ_i` holds for that μ. Propagation itself is well conditioned: against an
//! f64 propagation of the same μ (the reference model's `relevance_of`, and an ε-LRP written in
//! numpy from the JSON dump alone, `tests/python/json_lrp.py`) every shipped policy agrees to
//! ≤ 2.3e-5 of the step's max |R|. The forward pass is not, where the policy is at rest: when
//! |μ_i| is far below the magnitude of its terms (`Σ_j |h_j w_ji|` ≈ 8 on the Fetch arm, whose
//! μ falls to 1e-7–1e-5 on its goal), the f32 μ differs from the f64 μ by its rounding, up to
//! 2.4e-6 absolute, which is up to 83 % of such a μ. With `|μ| ≪ ε` the ε-rule makes the whole
//! row proportional to `μ / (|μ| + ε)`, so the row inherits that relative difference: 2.0e-3 of
//! the step's max |R| on the arm (seed 77, steps 81–93), where the actions still agree to
//! 2.4e-6. The bound, then: relevance row `i` is within ≈ `|δμ_i| / (|μ_i| + ε)` relatively
//! of the f64 row, `|δμ_i|` ≤ 1e-5 (the runtime's μ tolerance). Accumulating the head in f64
//! does not remove it (the rounding comes from every layer below, measured); an f64 forward pass
//! would, at the price of software doubles on an M4F — not paid, as the rows concerned explain
//! actions of 1e-5 of the control range. Tests: `tests/tests/suite/closed_loop.rs`
//! (`fetch_reach_resting_relevance_is_its_mu_rounding`) and `tests/tests/suite/lrp_dump.rs`.
//!
//! # Cost
//! All action seeds go down together, and the forward activations are reused (a ReLU unit's
//! `z_j` is its output). Each layer first turns the relevance of its outputs into per-unit
//! factors `s[a][j]` (ε: `R_j / (z_j ± ε)`) and lists the units with a non-zero factor; then
//! one transposed product gives `c[a][i] = Σ_j w_ij s[a][j]` for every action at once (the
//! actions are the vector lanes), visiting only active outputs and non-zero inputs; the
//! relevance of input `i` is `x_i · c[a][i]`. With the ε-rule this is per action about one
//! backward pass; `benches/README.md` has the measured multiple of one `act`.
use crate::blob::Aggregation;
use crate::blob::layer as id;
use crate::error::RunError;
use crate::forward::Workspace;
use crate::kernel::{dense_pm, dense_t_in, dense_t_pm};
use crate::policy::Policy;

/// A relevance rule.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub enum Rule {
    /// ε-rule with the ε the blob carries ([`Policy::epsilon`]; writers default to
    /// [`DEFAULT_EPSILON`](crate::blob::DEFAULT_EPSILON)).
    #[default]
    BlobEpsilon,
    /// ε-rule with the given ε (finite, > 0), sign-matched stabiliser.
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

    /// The ε-rule with `epsilon`, checked as [`Policy::relevance`](crate::Policy::relevance)
    /// checks it: a non-finite or non-positive ε is [`RunError::BadRule`]. The one place a
    /// caller-given ε (the CLI's `--epsilon`) is validated.
    pub fn checked_epsilon(epsilon: f32) -> Result<Rule, RunError> {
        Rule::Epsilon(epsilon).resolve(1.0).map(|_| Rule::Epsilon(epsilon))
    }

    /// The ε this rule uses with a blob whose own ε is `blob_epsilon` (`None` for αβ rules).
    pub fn epsilon_in_force(self, blob_epsilon: f32) -> Option<f32> {
        match self {
            Rule::BlobEpsilon => Some(blob_epsilon),
            Rule::Epsilon(e) => Some(e),
            Rule::AlphaBeta { .. } => None,
        }
    }

    /// The rule with [`Rule::BlobEpsilon`] replaced by the blob's `epsilon`; a non-finite or
    /// non-positive ε, or non-finite α, β, is refused.
    fn resolve(self, epsilon: f32) -> Result<Resolved, RunError> {
        match self {
            Rule::BlobEpsilon => Ok(Resolved::Epsilon(epsilon)),
            Rule::Epsilon(e) if e.is_finite() && e > 0.0 => Ok(Resolved::Epsilon(e)),
            Rule::AlphaBeta { alpha, beta } if alpha.is_finite() && beta.is_finite() => Ok(Resolved::AlphaBeta { alpha, beta }),
            _ => Err(RunError::BadRule),
        }
    }
}

/// A [`Rule`] with its ε known and checked.
#[derive(Clone, Copy)]
enum Resolved {
    Epsilon(f32),
    AlphaBeta { alpha: f32, beta: f32 },
}

/// The scratch of one relevance pass, for a policy of capacity `<N, E, W, F, _>`, with `L`
/// lanes: the accumulated factors `c` of every edge, node and global unit, the transposed
/// products' outputs and the per-layer factors, each an `L`-lane vector (one lane per action,
/// so that `L` actions' relevance goes down the graph in the same vector instructions; a robot
/// of more actions takes `⌈actions / L⌉` passes). A board sized for one robot takes `L` = its
/// action capacity; the host takes [`crate::host::RELEVANCE_LANES`].
/// Caller-owned (`const fn new`, may be a `static`), and needed only by a robot that computes
/// relevance. RAM: [`RelevanceWorkspace::BYTES`] = `4·(L·(W·(E + N + 7) + F) + 2W) + 2W + 8`
/// bytes — 34,584 for HalfCheetah at width 64, 17,368 at width 32 (checked in `tests/ram.rs`).
#[derive(Clone)]
pub struct RelevanceWorkspace<const N: usize, const E: usize, const W: usize, const F: usize, const L: usize> {
    /// Accumulated `c` of every edge / node / global unit, per action lane.
    ce: [[[f32; L]; W]; E],
    cv: [[[f32; L]; W]; N],
    cu: [[f32; L]; W],
    /// The transposed product's output, per input segment of a layer.
    tmp: [[[f32; L]; W]; 3],
    raw: [[f32; L]; F],
    scratch: Scratch<W, L>,
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Default for RelevanceWorkspace<N, E, W, F, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> RelevanceWorkspace<N, E, W, F, A> {
    /// RAM cost in bytes.
    pub const BYTES: usize = core::mem::size_of::<Self>();

    /// A zeroed scratch (`const`, so it can initialise a `static`).
    pub const fn new() -> Self {
        RelevanceWorkspace {
            ce: [[[0.0; A]; W]; E],
            cv: [[[0.0; A]; W]; N],
            cu: [[0.0; A]; W],
            tmp: [[[0.0; A]; W]; 3],
            raw: [[0.0; A]; F],
            scratch: Scratch::new(),
        }
    }
}

/// The output of one relevance call, for a policy of capacity `<N, E, _, F, A>`: RAM
/// [`Relevance::BYTES`] = `4·A·(N + F·(E + N) + 3)` bytes + 6 words (2,472 bytes for
/// HalfCheetah).
#[derive(Clone, Debug)]
pub struct Relevance<const N: usize, const E: usize, const F: usize, const A: usize> {
    pub(crate) matrix: [[f32; N]; A],
    pub(crate) xe: [[[f32; F]; E]; A],
    pub(crate) xv: [[[f32; F]; N]; A],
    pub(crate) absorbed: [[f32; 2]; A],
    pub(crate) mu: [f32; A],
    pub(crate) actions: usize,
    pub(crate) components: usize,
    /// The live shape of `xe` and `xv` (edges, edge features, nodes, node features): what the
    /// last pass wrote; the getters read nothing outside it.
    pub(crate) inputs: [usize; 4],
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
            inputs: [0; 4],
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
        if action < self.actions { self.matrix.get(action).map_or(&[], |r| &r[..self.components.min(N)]) } else { &[] }
    }
    /// The seed `μ_action`.
    pub fn mu(&self, action: usize) -> f32 {
        if action < self.actions { self.mu.get(action).copied().unwrap_or(0.0) } else { 0.0 }
    }
    /// Each component's share of the relevance magnitude of every action,
    /// `Σ_a |R[a][c]| / Σ_a Σ_c |R[a][c]|`, written to `out` (its first `components()` entries,
    /// all 0 when the matrix is; entries past them are left): the components written.
    pub fn shares_into(&self, out: &mut [f32]) -> usize {
        let n = self.components.min(N).min(out.len());
        out[..n].fill(0.0);
        for row in self.matrix.iter().take(self.actions.min(A)) {
            for (s, r) in out[..n].iter_mut().zip(row) {
                *s += r.abs();
            }
        }
        let total: f32 = out[..n].iter().sum();
        let inv = if total.is_finite() && total > 0.0 { 1.0 / total } else { 0.0 };
        out[..n].iter_mut().for_each(|s| *s *= inv);
        n
    }
    /// Relevance absorbed by biases for `action`.
    pub fn absorbed_bias(&self, action: usize) -> f32 {
        if action < self.actions { self.absorbed.get(action).map_or(0.0, |a| a[0]) } else { 0.0 }
    }
    /// Relevance absorbed by the stabiliser (ε) or a side without contributions (αβ).
    pub fn absorbed_stabilizer(&self, action: usize) -> f32 {
        if action < self.actions { self.absorbed.get(action).map_or(0.0, |a| a[1]) } else { 0.0 }
    }
    /// Relevance of edge `edge`'s input feature `slot` for `action`.
    pub fn edge_input(&self, action: usize, edge: usize, slot: usize) -> f32 {
        let [ne, fe, _, _] = self.inputs;
        if action >= self.actions || edge >= ne || slot >= fe {
            return 0.0;
        }
        self.xe.get(action).and_then(|r| r.get(edge)).and_then(|r| r.get(slot)).copied().unwrap_or(0.0)
    }
    /// Relevance of node `node`'s input feature `slot` for `action`.
    pub fn node_input(&self, action: usize, node: usize, slot: usize) -> f32 {
        let [_, _, nn, fv] = self.inputs;
        if action >= self.actions || node >= nn || slot >= fv {
            return 0.0;
        }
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

/// Per-layer scratch of the relevance pass: αβ's per-unit factors (`s` for the positive side,
/// `sn` for the negative) and `z⁺`/`z⁻`, and the active units with their factors (ε: the
/// factors themselves) as `A`-lane vectors side by side.
#[derive(Clone)]
struct Scratch<const W: usize, const A: usize> {
    s: [[f32; A]; W],
    sn: [[f32; A]; W],
    zp: [f32; W],
    zn: [f32; W],
    active: [u16; W],
    compact: [[f32; A]; W],
    n_active: usize,
}

impl<const W: usize, const A: usize> Scratch<W, A> {
    const fn new() -> Self {
        Scratch { s: [[0.0; A]; W], sn: [[0.0; A]; W], zp: [0.0; W], zn: [0.0; W], active: [0; W], compact: [[0.0; A]; W], n_active: 0 }
    }

    /// Lists unit `j` as active, with factor vector `s`.
    #[inline(always)]
    fn push(&mut self, j: usize, s: [f32; A]) {
        if let (Some(a), Some(c)) = (self.active.get_mut(self.n_active), self.compact.get_mut(self.n_active)) {
            *a = j as u16;
            *c = s;
            self.n_active += 1;
        }
    }
}

fn sign1(z: f32) -> f32 {
    if z < 0.0 { -1.0 } else { 1.0 }
}

/// One layer's backward step: its weights, bias row, shapes and the rule.
#[derive(Clone, Copy)]
struct Back<'l> {
    rule: Resolved,
    layer: crate::weights::Layer<'l>,
    bias: crate::weights::Bias<'l>,
    cols: usize,
}

impl<'l> Back<'l> {
    fn new(rule: Resolved, l: &crate::weights::Layer<'l>, item: usize, cols: usize) -> Self {
        Back { rule, layer: *l, bias: l.bias(item), cols }
    }

    /// `f` times an int8 layer's column scale `s_j` (the transposed products run over its
    /// codes: [`crate::kernel::dense_t`]); only int8 layers' factors are scaled.
    #[inline(always)]
    fn scaled<const A: usize>(&self, j: usize, f: [f32; A]) -> [f32; A] {
        let s = self.layer.scale(j);
        f.map(|v| v * s)
    }

    /// Turns the relevance `r(j)` of the outputs (one lane per action; pre-activation `z(j)`,
    /// inputs `xs`) into the rule's per-unit factors, lists the units that have any, and books
    /// what the bias and the stabiliser absorb.
    #[inline]
    fn seeds<const W: usize, const A: usize>(
        &self,
        xs: &[&[f32]],
        z: impl Fn(usize) -> f32,
        r: impl Fn(usize) -> [f32; A],
        sc: &mut Scratch<W, A>,
        absorbed: &mut [[f32; 2]; A],
    ) {
        let cols = self.cols.min(W);
        let (mut by_bias, mut by_stab) = ([0.0f32; A], [0.0f32; A]);
        sc.n_active = 0;
        match self.rule {
            Resolved::Epsilon(eps) => {
                for j in 0..cols {
                    let rj = r(j);
                    if rj.iter().all(|&v| v == 0.0) {
                        continue;
                    }
                    let zj = z(j);
                    let den = zj + eps * sign1(zj);
                    let bj = self.bias.get(j);
                    let mut s = [0.0f32; A];
                    for (((s, &ra), b), t) in s.iter_mut().zip(&rj).zip(&mut by_bias).zip(&mut by_stab) {
                        *s = ra / den;
                        *b += bj * *s;
                        *t += ra - zj * *s;
                    }
                    sc.push(j, s);
                }
                if self.layer.ty == crate::quant::WeightType::Int8 {
                    for n in 0..sc.n_active.min(W) {
                        sc.compact[n] = self.scaled(usize::from(sc.active[n]), sc.compact[n]);
                    }
                }
            }
            Resolved::AlphaBeta { alpha, beta } => {
                dense_pm(&self.layer, self.bias, cols, xs, &mut sc.zp, &mut sc.zn);
                for j in 0..cols {
                    let rj = r(j);
                    let (zp, zn) = (sc.zp[j], sc.zn[j]);
                    let bj = self.bias.get(j);
                    let (mut sp, mut sm) = ([0.0f32; A], [0.0f32; A]);
                    for a in 0..A {
                        let ra = rj[a];
                        sp[a] = if zp > 0.0 { alpha * ra / zp } else { 0.0 };
                        sm[a] = if zn < 0.0 { beta * ra / zn } else { 0.0 };
                        if ra != 0.0 {
                            by_bias[a] += sp[a] * bj.max(0.0) - sm[a] * bj.min(0.0);
                            by_stab[a] += ra - sp[a] * zp + sm[a] * zn;
                        }
                    }
                    sc.s[j] = sp;
                    sc.sn[j] = sm;
                    // The αβ product reads `s` and `sn` itself; the list says which units to visit.
                    if sp.iter().chain(&sm).any(|&v| v != 0.0) {
                        sc.push(j, sp);
                    }
                }
                if self.layer.ty == crate::quant::WeightType::Int8 {
                    for j in 0..cols {
                        sc.s[j] = self.scaled(j, sc.s[j]);
                        sc.sn[j] = self.scaled(j, sc.sn[j]);
                    }
                }
            }
        }
        for ((ab, b), t) in absorbed.iter_mut().zip(by_bias).zip(by_stab) {
            ab[0] += b;
            ab[1] += t;
        }
    }

    /// The transposed product over the input segment `x` at offset `off` into `out[..]`:
    /// `out[i][a] = c[off + i][a]`, with `R_input = x · c`.
    #[inline(always)]
    fn segment<const WIDE: bool, const W: usize, const A: usize>(&self, sc: &Scratch<W, A>, off: usize, x: &[f32], out: &mut [[f32; A]]) {
        let n = sc.n_active.min(W);
        match self.rule {
            Resolved::Epsilon(_) => dense_t_in::<WIDE, A>(&self.layer, self.cols, off, x, (&sc.active[..n], &sc.compact[..n]), out),
            Resolved::AlphaBeta { .. } => dense_t_pm(&self.layer, self.cols, off, x, (&sc.s, &sc.sn), &sc.active[..n], out),
        }
    }

    /// [`Back::segment`] for each W-wide input segment of `xs` in turn, into `tmp[0..]`.
    #[inline(always)]
    fn segments<const WIDE: bool, const W: usize, const A: usize>(&self, sc: &Scratch<W, A>, xs: &[&[f32]], tmp: &mut [[[f32; A]; W]; 3]) {
        let mut off = 0;
        for (x, t) in xs.iter().zip(tmp.iter_mut()) {
            self.segment::<WIDE, W, A>(sc, off, x, t);
            off += x.len();
        }
    }
}

/// Adds the aggregate's `c` (`w` units, one lane per action) to the members `pick`ed among
/// `rows`: all of it for sum, `1/n` for mean, all to the first maximal member per unit for max.
#[allow(clippy::too_many_arguments)]
#[inline]
fn distribute<const W: usize, const A: usize, const M: usize>(
    agg: Aggregation,
    c: &[[f32; A]; W],
    rows: &[[f32; W]],
    value: &[f32; W],
    pick: impl Fn(usize) -> bool,
    w: usize,
    dst: &mut [[[f32; A]; W]; M],
) {
    let w = w.min(W);
    match agg {
        Aggregation::Sum | Aggregation::Mean => {
            let n = (0..rows.len()).filter(|k| pick(*k)).count();
            let mean = agg == Aggregation::Mean && n > 0;
            let g = if mean { 1.0 / n as f32 } else { 1.0 };
            for k in (0..rows.len()).filter(|k| pick(*k)) {
                if let Some(d) = dst.get_mut(k) {
                    for (o, v) in d[..w].iter_mut().zip(&c[..w]) {
                        for (o, v) in o.iter_mut().zip(v) {
                            // Sum adds `c` itself (× 1 is exact; the branch is per member).
                            *o += if mean { g * v } else { *v };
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
                if let Some(k) = (0..rows.len()).find(|&k| pick(k) && rows[k][j] == value[j])
                    && let Some(d) = dst.get_mut(k)
                {
                    for (o, v) in d[j].iter_mut().zip(&c[j]) {
                        *o += v;
                    }
                }
            }
        }
    }
}

/// `v · c` per lane: the relevance of a unit with output `v` and accumulated factors `c`.
#[inline(always)]
fn times<const A: usize>(v: f32, c: &[f32; A]) -> [f32; A] {
    c.map(|c| v * c)
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Policy<'_, N, E, W, F, A> {
    /// Hands node `i`'s incoming- and outgoing-aggregate `c` back to those edges.
    #[inline]
    fn distribute_node<const L: usize>(
        &self,
        i: usize,
        (c_in, c_out): (&[[f32; L]; W], &[[f32; L]; W]),
        edges: &[[f32; W]],
        aggs: &[[f32; W]; 2],
        ce: &mut [[[f32; L]; W]; E],
    ) {
        let (send, recv, w) = (&self.senders, &self.receivers, self.dims.width);
        distribute(self.aggregation, c_in, edges, &aggs[0], |k| usize::from(recv[k]) == i, w, ce);
        distribute(self.aggregation, c_out, edges, &aggs[1], |k| usize::from(send[k]) == i, w, ce);
    }

    /// Computes the relevance of every component to every action for the observation of the
    /// last successful [`Policy::act`] on `ws`, with `rule`, into `out`.
    ///
    /// `rw` is the pass's scratch (see [`RelevanceWorkspace`]), one lane per action of the
    /// capacity; `ws` is only read. [`Policy::relevance_in`] takes a scratch of fewer lanes.
    pub fn relevance(
        &self,
        ws: &Workspace<N, E, W, F, A>,
        rw: &mut RelevanceWorkspace<N, E, W, F, A>,
        rule: Rule,
        out: &mut Relevance<N, E, F, A>,
    ) -> Result<(), RunError> {
        self.relevance_in(ws, rw, rule, out)
    }

    /// [`Policy::relevance`] in a scratch of `L` lanes: the actions go down the graph `L` at a
    /// time, one pass for a robot of at most `L` actions, `⌈actions / L⌉` otherwise (a host
    /// whose action capacity is large keeps a small robot's pass as cheap as on a board sized for
    /// it). Each action's lane is computed by the same operations in the same order whatever its
    /// group, so the result does not depend on `L`.
    pub fn relevance_in<const L: usize>(
        &self,
        ws: &Workspace<N, E, W, F, A>,
        rw: &mut RelevanceWorkspace<N, E, W, F, L>,
        rule: Rule,
        out: &mut Relevance<N, E, F, A>,
    ) -> Result<(), RunError> {
        #[cfg(target_arch = "x86_64")]
        if self.kernels == crate::Kernels::Avx2 {
            #[allow(unsafe_code)]
            // Safety: a policy holds `Kernels::Avx2` only after `Kernels::available` saw AVX2,
            // FMA and the OS's YMM state on this CPU (`Kernels::detect`, `Policy::set_kernels`).
            return unsafe { self.relevance_avx2(ws, rw, rule, out) };
        }
        self.relevance_body::<false, L>(ws, rw, rule, out)
    }

    /// [`Policy::relevance_in`] compiled for AVX2 and FMA ([`crate::cpu`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn relevance_avx2<const L: usize>(
        &self,
        ws: &Workspace<N, E, W, F, A>,
        rw: &mut RelevanceWorkspace<N, E, W, F, L>,
        rule: Rule,
        out: &mut Relevance<N, E, F, A>,
    ) -> Result<(), RunError> {
        self.relevance_body::<true, L>(ws, rw, rule, out)
    }

    /// The relevance pass itself, inlined into each build; `WIDE` inlines the kernels too.
    #[inline(always)]
    fn relevance_body<const WIDE: bool, const L: usize>(
        &self,
        ws: &Workspace<N, E, W, F, A>,
        rw: &mut RelevanceWorkspace<N, E, W, F, L>,
        rule: Rule,
        out: &mut Relevance<N, E, F, A>,
    ) -> Result<(), RunError> {
        self.check_ws(ws)?;
        let rule = rule.resolve(self.epsilon)?;
        if L == 0 {
            return Err(RunError::OverCapacity { what: "relevance lanes", value: 1, capacity: 0 });
        }
        let d = self.dims;
        let (ne, nn, na, fe, fv) = (d.edges, d.nodes, d.actions, d.edge_in, d.node_in);
        out.mu = ws.mu;
        out.actions = na;
        out.components = d.components;
        out.inputs = [ne, fe, nn, fv];
        let mut first = 0;
        while first < na {
            let mut absorbed = [[0.0f32; 2]; L];
            if WIDE {
                self.relevance_lanes::<true, L>(ws, rw, rule, first, &mut absorbed, out);
            } else {
                self.relevance_lanes_portable(ws, rw, rule, first, &mut absorbed, out);
            }
            for (l, ab) in absorbed.iter().enumerate().take(na - first) {
                if let Some(o) = out.absorbed.get_mut(first + l) {
                    *o = *ab;
                }
            }
            first += L;
        }

        // Per-component sums over each component's observation features.
        for row in out.matrix.iter_mut().take(na) {
            row.fill(0.0);
        }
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

    /// [`Policy::relevance_lanes`] out of line: the portable build calls it, as it always did
    /// (the AVX2 build inlines the pass and its kernels instead: `crate::cpu`).
    fn relevance_lanes_portable<const L: usize>(
        &self,
        ws: &Workspace<N, E, W, F, A>,
        rw: &mut RelevanceWorkspace<N, E, W, F, L>,
        rule: Resolved,
        first: usize,
        ab: &mut [[f32; 2]; L],
        out: &mut Relevance<N, E, F, A>,
    ) {
        self.relevance_lanes::<false, L>(ws, rw, rule, first, ab, out)
    }

    /// One group of the relevance pass: actions `first..first + L` (those that exist) in the
    /// `L` lanes of `rw`, their input relevance into `out.xe` and `out.xv`, what biases and the
    /// stabiliser absorb into `ab`; `WIDE` inlines the kernels too.
    #[inline(always)]
    fn relevance_lanes<const WIDE: bool, const L: usize>(
        &self,
        ws: &Workspace<N, E, W, F, A>,
        rw: &mut RelevanceWorkspace<N, E, W, F, L>,
        rule: Resolved,
        first: usize,
        ab: &mut [[f32; 2]; L],
        out: &mut Relevance<N, E, F, A>,
    ) {
        let d = self.dims;
        let (ne, nn, w, na, fe, fv) = (d.edges, d.nodes, d.width, d.actions, d.edge_in, d.node_in);
        let lanes = L.min(na.saturating_sub(first));
        let agg = self.aggregation;
        // Only the live rows are read; zeroing the whole capacity would cost more than the pass
        // at small widths.
        for c in rw.ce.iter_mut().take(ne).chain(rw.cv.iter_mut().take(nn)) {
            c[..w.min(W)].fill([0.0; L]);
        }

        // Mean head: seed μ_a on output a only (lane a − first of unit a).
        let b = Back::new(rule, &self.layers[id::MEAN], 0, na);
        let mu = ws.mu;
        let xs: [&[f32]; 3] = [&ws.gagg2[0][..w], &ws.gagg2[1][..w], &ws.u2[..w]];
        let seed = |j: usize| {
            let mut r = [0.0f32; L];
            if let (Some(r), Some(&m)) = (j.checked_sub(first).and_then(|l| r.get_mut(l)), mu.get(j)) {
                *r = m;
            }
            r
        };
        b.seeds(&xs, |j| mu[j], seed, &mut rw.scratch, ab);
        b.segments::<WIDE, W, L>(&rw.scratch, &xs, &mut rw.tmp);
        let [t0, t1, t2] = &rw.tmp;
        distribute(agg, t0, &ws.e2[..ne], &ws.gagg2[0], |_| true, w, &mut rw.ce);
        distribute(agg, t1, &ws.v2[..nn], &ws.gagg2[1], |_| true, w, &mut rw.cv);
        rw.cu = *t2;

        // global2: R(u²_j) = u²_j · cu_j.
        let b = Back::new(rule, &self.layers[id::GLOBAL2], 0, w);
        let (u2, cu) = (&ws.u2, &rw.cu);
        let xs: [&[f32]; 3] = [&ws.gagg2[0][..w], &ws.gagg2[1][..w], &ws.u1[..w]];
        b.seeds(&xs, |j| u2[j], |j| times(u2[j], &cu[j]), &mut rw.scratch, ab);
        b.segments::<WIDE, W, L>(&rw.scratch, &xs, &mut rw.tmp);
        let [t0, t1, t2] = &rw.tmp;
        distribute(agg, t0, &ws.e2[..ne], &ws.gagg2[0], |_| true, w, &mut rw.ce);
        distribute(agg, t1, &ws.v2[..nn], &ws.gagg2[1], |_| true, w, &mut rw.cv);
        rw.cu = *t2;

        // node2, node by node: c of v¹_i replaces the consumed c of v²_i in place.
        let l = &self.layers[id::NODE2];
        for i in 0..nn {
            let b = Back::new(rule, l, i, w);
            let (v2, cv) = (&ws.v2[i], &rw.cv[i]);
            let xs: [&[f32]; 3] = [&ws.agg2[i][0][..w], &ws.agg2[i][1][..w], &ws.v1[i][..w]];
            b.seeds(&xs, |j| v2[j], |j| times(v2[j], &cv[j]), &mut rw.scratch, ab);
            b.segments::<WIDE, W, L>(&rw.scratch, &xs, &mut rw.tmp);
            let [t0, t1, t2] = &rw.tmp;
            self.distribute_node(i, (t0, t1), &ws.e2[..ne], &ws.agg2[i], &mut rw.ce);
            rw.cv[i] = *t2;
        }

        // edge2, edge by edge: c of e¹_k replaces the consumed c of e²_k.
        let l = &self.layers[id::EDGE2];
        for k in 0..ne {
            let b = Back::new(rule, l, k, w);
            let (e2, ce) = (&ws.e2[k], &rw.ce[k]);
            let xs: [&[f32]; 1] = [&ws.e1[k][..w]];
            b.seeds(&xs, |j| e2[j], |j| times(e2[j], &ce[j]), &mut rw.scratch, ab);
            b.segments::<WIDE, W, L>(&rw.scratch, &xs, &mut rw.tmp);
            rw.ce[k] = rw.tmp[0];
        }

        // global1.
        let b = Back::new(rule, &self.layers[id::GLOBAL1], 0, w);
        let (u1, cu) = (&ws.u1, &rw.cu);
        let xs: [&[f32]; 2] = [&ws.gagg1[0][..w], &ws.gagg1[1][..w]];
        b.seeds(&xs, |j| u1[j], |j| times(u1[j], &cu[j]), &mut rw.scratch, ab);
        b.segments::<WIDE, W, L>(&rw.scratch, &xs, &mut rw.tmp);
        let [t0, t1, _] = &rw.tmp;
        distribute(agg, t0, &ws.e1[..ne], &ws.gagg1[0], |_| true, w, &mut rw.ce);
        distribute(agg, t1, &ws.v1[..nn], &ws.gagg1[1], |_| true, w, &mut rw.cv);

        // node1: its third input segment is the node's raw features.
        let l = &self.layers[id::NODE1];
        for i in 0..nn {
            let b = Back::new(rule, l, i, w);
            let (v1, cv) = (&ws.v1[i], &rw.cv[i]);
            let xs: [&[f32]; 3] = [&ws.agg1[i][0][..w], &ws.agg1[i][1][..w], &ws.xv[i][..fv]];
            b.seeds(&xs, |j| v1[j], |j| times(v1[j], &cv[j]), &mut rw.scratch, ab);
            b.segments::<WIDE, W, L>(&rw.scratch, &xs[..2], &mut rw.tmp);
            let [t0, t1, _] = &rw.tmp;
            self.distribute_node(i, (t0, t1), &ws.e1[..ne], &ws.agg1[i], &mut rw.ce);
            if fv > 0 {
                b.segment::<WIDE, W, L>(&rw.scratch, 2 * w, xs[2], &mut rw.raw);
                for (l, o) in out.xv.iter_mut().skip(first).take(lanes).enumerate() {
                    for f in 0..fv {
                        o[i][f] = ws.xv[i][f] * rw.raw[f][l];
                    }
                }
            }
        }

        // edge1: relevance of the raw edge features.
        let l = &self.layers[id::EDGE1];
        for k in 0..ne {
            let b = Back::new(rule, l, k, w);
            let (e1, ce) = (&ws.e1[k], &rw.ce[k]);
            let xs: [&[f32]; 1] = [&ws.xe[k][..fe]];
            b.seeds(&xs, |j| e1[j], |j| times(e1[j], &ce[j]), &mut rw.scratch, ab);
            b.segment::<WIDE, W, L>(&rw.scratch, 0, xs[0], &mut rw.raw);
            for (l, o) in out.xe.iter_mut().skip(first).take(lanes).enumerate() {
                for f in 0..fe {
                    o[k][f] = ws.xe[k][f] * rw.raw[f][l];
                }
            }
        }
    }
}
