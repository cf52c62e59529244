//! The forward pass: [`Workspace`] and [`Policy::act`].
//!
//! ```text
//! obs ──scatter──► xe (edges × edge_in), xv (nodes × node_in)
//! block 1: e¹_k = ReLU(W·xe_k + b_k)                       (edge1)
//!          v¹_i = ReLU(W·[Σin e¹, Σout e¹, xv_i] + b_i)     (node1, incoming and outgoing edges)
//!          u¹   = ReLU(W·[Σ e¹, Σ v¹] + b)                  (global1)
//! block 2: e²_k = ReLU(W·e¹_k + b_k)                        (edge2)
//!          v²_i = ReLU(W·[Σin e², Σout e², v¹_i] + b_i)     (node2)
//!          u²   = ReLU(W·[Σ e², Σ v², u¹] + b)              (global2)
//! head:    μ    = W·[Σ e², Σ v², u²] + b                    (mean; log_std likewise)
//! action_i = c_i + h_i · tanh(μ_i),  c, h = centre and half-width of the control range
//! ```
use crate::blob::Aggregation;
use crate::blob::layer as id;
use crate::error::{ObsError, RunError};
use crate::kernel::{dense_layer, dense_layer_in};
use crate::policy::{Layer, Policy};

/// The forward activations of one step, for a policy of capacity `<N, E, W, F, A>`: all that
/// [`Policy::act`] needs, and what [`Policy::relevance`] reads. The caller owns it (it may be a
/// `static`); nothing else is allocated. The relevance pass keeps its own scratch in a
/// [`RelevanceWorkspace`](crate::RelevanceWorkspace), so a robot that only acts pays only for
/// this. RAM: [`Workspace::BYTES`] = `4·(F·(E + N) + W·(2E + 6N + 6) + 2A) + 40` bytes —
/// 17,856 bytes for HalfCheetah at width 64 (`<8, 7, 64, 6, 6>`), 9,152 at width 32
/// (checked in `tests/ram.rs`).
#[derive(Clone)]
pub struct Workspace<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> {
    pub(crate) xe: [[f32; F]; E],
    pub(crate) xv: [[f32; F]; N],
    pub(crate) e1: [[f32; W]; E],
    pub(crate) v1: [[f32; W]; N],
    pub(crate) u1: [f32; W],
    pub(crate) e2: [[f32; W]; E],
    pub(crate) v2: [[f32; W]; N],
    pub(crate) u2: [f32; W],
    /// Per-node aggregates of block 1 and 2: `[incoming, outgoing]`.
    pub(crate) agg1: [[[f32; W]; 2]; N],
    pub(crate) agg2: [[[f32; W]; 2]; N],
    /// Global aggregates `[Σ e, Σ v]` of block 1 and 2.
    pub(crate) gagg1: [[f32; W]; 2],
    pub(crate) gagg2: [[f32; W]; 2],
    pub(crate) mu: [f32; A],
    pub(crate) action: [f32; A],
    pub(crate) valid: bool,
    pub(crate) dims_key: (usize, usize, usize, usize),
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Default for Workspace<N, E, W, F, A> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Workspace<N, E, W, F, A> {
    /// RAM cost in bytes.
    pub const BYTES: usize = core::mem::size_of::<Self>();

    /// A zeroed workspace (`const`, so it can initialise a `static`).
    pub const fn new() -> Self {
        Workspace {
            xe: [[0.0; F]; E],
            xv: [[0.0; F]; N],
            e1: [[0.0; W]; E],
            v1: [[0.0; W]; N],
            u1: [0.0; W],
            e2: [[0.0; W]; E],
            v2: [[0.0; W]; N],
            u2: [0.0; W],
            agg1: [[[0.0; W]; 2]; N],
            agg2: [[[0.0; W]; 2]; N],
            gagg1: [[0.0; W]; 2],
            gagg2: [[0.0; W]; 2],
            mu: [0.0; A],
            action: [0.0; A],
            valid: false,
            dims_key: (0, 0, 0, 0),
        }
    }

    /// The pre-tanh mean μ of the last successful `act`.
    pub fn mu(&self) -> &[f32; A] {
        &self.mu
    }
    /// The action of the last successful `act`.
    pub fn action(&self) -> &[f32; A] {
        &self.action
    }
}

#[inline]
fn relu(v: &mut [f32]) {
    for x in v {
        *x = x.max(0.0);
    }
}

/// `y = ReLU(W·x + b_item)` for one edge, node or the global vector.
#[inline(always)]
fn dense_relu<const WIDE: bool, const W: usize>(l: &Layer<'_>, item: usize, w: usize, xs: &[&[f32]], y: &mut [f32; W]) {
    dense_layer_in::<WIDE>(l, item, w, xs, y);
    relu(&mut y[..w]);
}

/// Aggregates rows `items` (selected by `pick`) into `out[..w]`.
#[inline]
fn aggregate<const W: usize>(agg: Aggregation, rows: &[[f32; W]], w: usize, mut pick: impl FnMut(usize) -> bool, out: &mut [f32; W]) {
    *out = [0.0; W];
    let mut n = 0u32;
    for (k, row) in rows.iter().enumerate() {
        if !pick(k) {
            continue;
        }
        n += 1;
        match agg {
            Aggregation::Sum | Aggregation::Mean => {
                for (o, v) in out[..w].iter_mut().zip(&row[..w]) {
                    *o += v;
                }
            }
            Aggregation::Max => {
                for (o, v) in out[..w].iter_mut().zip(&row[..w]) {
                    *o = o.max(*v);
                }
            }
        }
    }
    if agg == Aggregation::Mean && n > 1 {
        let inv = 1.0 / n as f32;
        for o in &mut out[..w] {
            *o *= inv;
        }
    }
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Policy<'_, N, E, W, F, A> {
    /// Computes the action for `obs` (the environment's flat observation vector) into
    /// `ws`; returns the torques-to-be, `action_i = centre_i + half_i · tanh(μ_i)`.
    ///
    /// A NaN or ±∞ element is refused with [`ObsError::NonFinite`] before anything is
    /// computed, and a finite observation so large that the network overflows is refused with
    /// [`ObsError::Overflow`]; so NaN never reaches the torques. The caller then applies
    /// [`Policy::safe_action`] (or holds its last action) and raises a sensor fault.
    pub fn act<'w>(&self, obs: &[f32], ws: &'w mut Workspace<N, E, W, F, A>) -> Result<&'w [f32], RunError> {
        #[cfg(target_arch = "x86_64")]
        if self.kernels == crate::Kernels::Avx2 {
            #[allow(unsafe_code)]
            // Safety: a policy holds `Kernels::Avx2` only after `Kernels::available` saw AVX2,
            // FMA and the OS's YMM state on this CPU (`Kernels::detect`, `Policy::set_kernels`).
            return unsafe { self.act_avx2(obs, ws) };
        }
        self.act_in::<false>(obs, ws)
    }

    /// [`Policy::act`] compiled for AVX2 and FMA ([`crate::cpu`]): the pass with its kernels
    /// inlined, so that they are compiled for this function's features.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    fn act_avx2<'w>(&self, obs: &[f32], ws: &'w mut Workspace<N, E, W, F, A>) -> Result<&'w [f32], RunError> {
        self.act_in::<true>(obs, ws)
    }

    /// The forward pass itself, inlined into each build; `WIDE` inlines the kernels too.
    #[inline(always)]
    fn act_in<'w, const WIDE: bool>(&self, obs: &[f32], ws: &'w mut Workspace<N, E, W, F, A>) -> Result<&'w [f32], RunError> {
        let d = self.dims;
        ws.valid = false;
        if obs.len() != d.obs {
            return Err(ObsError::WrongLength { expected: d.obs, actual: obs.len() }.into());
        }
        if let Some(index) = obs.iter().position(|x| !x.is_finite()) {
            return Err(ObsError::NonFinite { index }.into());
        }
        let (ne, nn, w, fe, fv) = (d.edges, d.nodes, d.width, d.edge_in, d.node_in);
        // Only the live rows and slots are read: zeroing the whole capacity would cost a large
        // host's small robots more than their act (64 × 32 slots of each, against HalfCheetah's
        // 7 × 6).
        for row in ws.xe.iter_mut().take(ne) {
            row[..fe.min(F)].fill(0.0);
        }
        for row in ws.xv.iter_mut().take(nn) {
            row[..fv.min(F)].fill(0.0);
        }
        let edge_slots = d.edge_slots();
        for (i, &x) in obs.iter().enumerate() {
            let s = self.obs_slot.get(i);
            if s < edge_slots {
                ws.xe[s / fe][s % fe] = x;
            } else {
                let s = s - edge_slots;
                ws.xv[s / fv][s % fv] = x;
            }
        }
        let agg = self.aggregation;

        // Block 1.
        let l = &self.layers[id::EDGE1];
        for k in 0..ne {
            dense_relu::<WIDE, W>(l, k, w, &[&ws.xe[k][..fe]], &mut ws.e1[k]);
        }
        self.node_aggregates(&ws.e1[..ne], w, &mut ws.agg1[..nn]);
        let l = &self.layers[id::NODE1];
        for i in 0..nn {
            let [inc, out] = &ws.agg1[i];
            dense_relu::<WIDE, W>(l, i, w, &[&inc[..w], &out[..w], &ws.xv[i][..fv]], &mut ws.v1[i]);
        }
        let [ge, gv] = &mut ws.gagg1;
        aggregate(agg, &ws.e1[..ne], w, |_| true, ge);
        aggregate(agg, &ws.v1[..nn], w, |_| true, gv);
        dense_relu::<WIDE, W>(&self.layers[id::GLOBAL1], 0, w, &[&ws.gagg1[0][..w], &ws.gagg1[1][..w]], &mut ws.u1);

        // Block 2.
        let l = &self.layers[id::EDGE2];
        for k in 0..ne {
            dense_relu::<WIDE, W>(l, k, w, &[&ws.e1[k][..w]], &mut ws.e2[k]);
        }
        self.node_aggregates(&ws.e2[..ne], w, &mut ws.agg2[..nn]);
        let l = &self.layers[id::NODE2];
        for i in 0..nn {
            let [inc, out] = &ws.agg2[i];
            dense_relu::<WIDE, W>(l, i, w, &[&inc[..w], &out[..w], &ws.v1[i][..w]], &mut ws.v2[i]);
        }
        let [ge, gv] = &mut ws.gagg2;
        aggregate(agg, &ws.e2[..ne], w, |_| true, ge);
        aggregate(agg, &ws.v2[..nn], w, |_| true, gv);
        dense_relu::<WIDE, W>(&self.layers[id::GLOBAL2], 0, w, &[&ws.gagg2[0][..w], &ws.gagg2[1][..w], &ws.u1[..w]], &mut ws.u2);

        // Mean head and squashing.
        let l = &self.layers[id::MEAN];
        dense_layer_in::<WIDE>(l, 0, d.actions, &[&ws.gagg2[0][..w], &ws.gagg2[1][..w], &ws.u2[..w]], &mut ws.mu);
        if ws.mu[..d.actions].iter().any(|m| !m.is_finite()) {
            return Err(ObsError::Overflow.into());
        }
        ws.action = [0.0; A];
        for ((a, m), info) in ws.action.iter_mut().zip(ws.mu.iter()).zip(self.actions.iter()) {
            let [lo, hi] = info.ctrl;
            *a = 0.5 * (lo + hi) + 0.5 * (hi - lo) * libm::tanhf(*m);
        }
        ws.valid = true;
        ws.dims_key = (ne, nn, w, d.actions);
        Ok(&ws.action[..d.actions])
    }

    /// The log-std head for the observation of the last `act` on `ws` (not needed to act;
    /// provided for completeness and checks against the trainer).
    pub fn log_std(&self, ws: &Workspace<N, E, W, F, A>, out: &mut [f32; A]) -> Result<(), RunError> {
        self.check_ws(ws)?;
        let w = self.dims.width;
        let l = &self.layers[id::LOG_STD];
        dense_layer(l, 0, self.dims.actions, &[&ws.gagg2[0][..w], &ws.gagg2[1][..w], &ws.u2[..w]], out);
        Ok(())
    }

    /// Per node, the aggregate of its incoming and of its outgoing edges' rows.
    fn node_aggregates(&self, edges: &[[f32; W]], w: usize, out: &mut [[[f32; W]; 2]]) {
        let (send, recv) = (&self.senders, &self.receivers);
        for (i, [inc, outg]) in out.iter_mut().enumerate() {
            aggregate(self.aggregation, edges, w, |k| usize::from(recv[k]) == i, inc);
            aggregate(self.aggregation, edges, w, |k| usize::from(send[k]) == i, outg);
        }
    }

    pub(crate) fn check_ws(&self, ws: &Workspace<N, E, W, F, A>) -> Result<(), RunError> {
        if !ws.valid {
            return Err(RunError::NoForwardPass);
        }
        let d = &self.dims;
        if ws.dims_key != (d.edges, d.nodes, d.width, d.actions) {
            return Err(RunError::WorkspaceMismatch);
        }
        Ok(())
    }
}
