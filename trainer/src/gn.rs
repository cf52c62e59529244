//! The batched graph network of docs/design.md (*The network*), with its backward pass.
//!
//! ```text
//! block 1: e¹_k = relu(W_e1·x_k + b_e1[k])                          (per edge k)
//!          v¹_i = relu(W_v1·[ρ_in(e¹)_i, ρ_out(e¹)_i, x_i] + b_v1[i]) (per node i)
//!          u¹   = relu(W_u1·[ρ(e¹), ρ(v¹)] + b_u1)
//! block 2: e²_k = relu(W_e2·e¹_k + b_e2[k])
//!          v²_i = relu(W_v2·[ρ_in(e²)_i, ρ_out(e²)_i, v¹_i] + b_v2[i])
//!          u²   = relu(W_u2·[ρ(e²), ρ(v²), u¹] + b_u2)
//! heads:   y_h  = W_h·[ρ(e²), ρ(v²), u²] + b_h                      (no activation)
//! ```
//!
//! ρ is the configured aggregation (sum, mean, max — max over ReLU outputs starting from 0,
//! its gradient going to the first maximal member). This is exactly the runtime's and the
//! reference model's network (`runtime/src/forward.rs`, `reference/src/model.rs`); the actor has two
//! heads (mean, log-std), the GN critic one (Q). Layers are stored in blob order, so the actor's
//! parameter buffer *is* the blob's eight layers.
//!
//! Inputs arrive as flat vectors (an observation, or observation ⊕ action for a critic) and
//! are scattered to edge and node feature slots by a slot table; unused slots (padding of
//! multi-joint edges, welded links) stay zero.
use crate::nn::{Dense, relu, relu_mask};
use gnrel_runtime::Aggregation;
use serde::{Deserialize, Serialize};

/// Topology, input map and widths of a GN.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct GnSpec {
    /// Nodes.
    pub nodes: usize,
    /// Sender node of each edge.
    pub senders: Vec<usize>,
    /// Receiver node of each edge.
    pub receivers: Vec<usize>,
    /// Input features per edge.
    pub edge_in: usize,
    /// Input features per node.
    pub node_in: usize,
    /// Hidden width.
    pub width: usize,
    /// Output width of each head.
    pub heads: Vec<usize>,
    /// Aggregation ρ.
    pub aggregation: Aggregation,
    /// Slot of each input element: `< edges·edge_in` an edge slot, else a node slot.
    pub slot: Vec<usize>,
}

/// A GN's layers inside a flat parameter buffer (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gn {
    /// The spec.
    pub spec: GnSpec,
    /// edge1, node1, global1, edge2, node2, global2, then the heads.
    pub layers: Vec<Dense>,
    #[serde(skip)]
    groups: Groups,
}

/// Member lists of every aggregation, one list per output row, built once per network.
#[derive(Clone, Debug, Default, PartialEq)]
struct Groups {
    /// Per node, its incoming edges.
    inc: Vec<Vec<usize>>,
    /// Per node, its outgoing edges.
    out: Vec<Vec<usize>>,
    /// One group: every edge.
    all_e: Vec<Vec<usize>>,
    /// One group: every node.
    all_v: Vec<Vec<usize>>,
}

/// The activations of one batched forward pass.
#[derive(Clone, Debug, Default)]
pub struct GnCache {
    b: usize,
    xe: Vec<f32>,
    xv: Vec<f32>,
    e1: Vec<f32>,
    xn1: Vec<f32>,
    v1: Vec<f32>,
    xg1: Vec<f32>,
    u1: Vec<f32>,
    e2: Vec<f32>,
    xn2: Vec<f32>,
    v2: Vec<f32>,
    xg2: Vec<f32>,
    u2: Vec<f32>,
    xh: Vec<f32>,
    /// Output of each head.
    pub out: Vec<Vec<f32>>,
    /// Argmax of each max aggregation: node1 in/out, global e1, global v1, node2 in/out,
    /// global e2, global v2.
    arg: [Vec<u32>; 8],
    // Backward scratch.
    d: [Vec<f32>; 13],
}

const NONE: u32 = u32::MAX;

/// Where an aggregation writes: row-major `[rows × cols]`, columns `off..off + w`.
#[derive(Clone, Copy)]
struct Cols {
    cols: usize,
    off: usize,
}

impl Gn {
    /// The network of `spec`, its layers laid out from offset 0.
    pub fn new(spec: GnSpec) -> Self {
        let (w, e, n) = (spec.width, spec.senders.len(), spec.nodes);
        let mut shapes = vec![[spec.edge_in, w, e], [2 * w + spec.node_in, w, n], [2 * w, w, 1], [w, w, e], [3 * w, w, n], [3 * w, w, 1]];
        shapes.extend(spec.heads.iter().map(|&h| [3 * w, h, 1]));
        let mut offset = 0;
        let layers = shapes
            .into_iter()
            .map(|[rows, cols, bias_rows]| {
                let d = Dense { offset, rows, cols, bias_rows };
                offset += d.len();
                d
            })
            .collect();
        let mut gn = Gn { spec, layers, groups: Groups::default() };
        gn.build_groups();
        gn
    }

    /// Rebuilds the derived member lists (after deserialising).
    pub fn build_groups(&mut self) {
        let s = &self.spec;
        let members = |ends: &[usize], i: usize| (0..ends.len()).filter(|&k| ends[k] == i).collect();
        self.groups = Groups {
            inc: (0..s.nodes).map(|i| members(&s.receivers, i)).collect(),
            out: (0..s.nodes).map(|i| members(&s.senders, i)).collect(),
            all_e: vec![(0..s.senders.len()).collect()],
            all_v: vec![(0..s.nodes).collect()],
        };
    }

    /// Parameter count.
    pub fn params(&self) -> usize {
        self.layers.iter().map(Dense::len).sum()
    }
    /// Input width.
    pub fn input(&self) -> usize {
        self.spec.slot.len()
    }
    /// Sum of the heads' widths.
    pub fn output(&self) -> usize {
        self.spec.heads.iter().sum()
    }

    #[allow(clippy::too_many_arguments)]
    fn aggregate(&self, src: &[f32], per: usize, groups: &[Vec<usize>], b: usize, dst: &mut [f32], at: Cols, arg: &mut Vec<u32>) {
        let w = self.spec.width;
        let g = groups.len();
        let max = self.spec.aggregation == Aggregation::Max;
        if max {
            arg.clear();
            arg.resize(b * g * w, NONE);
        }
        for s in 0..b {
            for (gi, members) in groups.iter().enumerate() {
                let row = s * g + gi;
                let out = &mut dst[row * at.cols + at.off..][..w];
                out.fill(0.0);
                for &m in members.iter() {
                    let x = &src[(s * per + m) * w..][..w];
                    if max {
                        let a = &mut arg[row * w..][..w];
                        for j in 0..w {
                            if x[j] > out[j] {
                                out[j] = x[j];
                                a[j] = m as u32;
                            }
                        }
                    } else {
                        for j in 0..w {
                            out[j] += x[j];
                        }
                    }
                }
                if self.spec.aggregation == Aggregation::Mean && !members.is_empty() {
                    let inv = 1.0 / members.len() as f32;
                    out.iter_mut().for_each(|o| *o *= inv);
                }
            }
        }
    }

    /// Adds the gradient `d` of an aggregation's output (laid out as `at`) to `dsrc`.
    #[allow(clippy::too_many_arguments)]
    fn aggregate_back(&self, d: &[f32], at: Cols, per: usize, groups: &[Vec<usize>], b: usize, arg: &[u32], dsrc: &mut [f32]) {
        let w = self.spec.width;
        let g = groups.len();
        for s in 0..b {
            for (gi, members) in groups.iter().enumerate() {
                let row = s * g + gi;
                let dr = &d[row * at.cols + at.off..][..w];
                match self.spec.aggregation {
                    Aggregation::Max => {
                        let a = &arg[row * w..][..w];
                        for j in 0..w {
                            if a[j] != NONE {
                                dsrc[(s * per + a[j] as usize) * w + j] += dr[j];
                            }
                        }
                    }
                    kind => {
                        let scale = if kind == Aggregation::Mean && !members.is_empty() { 1.0 / members.len() as f32 } else { 1.0 };
                        for &m in members.iter() {
                            let ds = &mut dsrc[(s * per + m) * w..][..w];
                            for j in 0..w {
                                ds[j] += scale * dr[j];
                            }
                        }
                    }
                }
            }
        }
    }

    /// Forward pass of `b` input rows (`b × input`); the heads' outputs are `cache.out`.
    pub fn forward(&self, params: &[f32], x: &[f32], b: usize, c: &mut GnCache) {
        let s = &self.spec;
        let (w, ne, nn, ein, nin) = (s.width, s.senders.len(), s.nodes, s.edge_in, s.node_in);
        let inp = self.input();
        c.b = b;
        c.xe.clear();
        c.xe.resize(b * ne * ein, 0.0);
        c.xv.clear();
        c.xv.resize(b * nn * nin, 0.0);
        for r in 0..b {
            for (i, &slot) in s.slot.iter().enumerate() {
                let v = x[r * inp + i];
                if slot < ne * ein {
                    c.xe[r * ne * ein + slot] = v;
                } else {
                    c.xv[r * nn * nin + slot - ne * ein] = v;
                }
            }
        }
        let l = &self.layers;
        let Groups { inc, out, all_e, all_v } = &self.groups;
        let [a_in1, a_out1, a_ge1, a_gv1, a_in2, a_out2, a_ge2, a_gv2] = &mut c.arg;

        // Block 1.
        l[0].forward(params, &c.xe, b * ne, &mut c.e1);
        relu(&mut c.e1);
        let k1 = 2 * w + nin;
        c.xn1.resize(b * nn * k1, 0.0);
        self.aggregate(&c.e1, ne, inc, b, &mut c.xn1, Cols { cols: k1, off: 0 }, a_in1);
        self.aggregate(&c.e1, ne, out, b, &mut c.xn1, Cols { cols: k1, off: w }, a_out1);
        for r in 0..b * nn {
            c.xn1[r * k1 + 2 * w..(r + 1) * k1].copy_from_slice(&c.xv[r * nin..(r + 1) * nin]);
        }
        l[1].forward(params, &c.xn1, b * nn, &mut c.v1);
        relu(&mut c.v1);
        c.xg1.resize(b * 2 * w, 0.0);
        self.aggregate(&c.e1, ne, all_e, b, &mut c.xg1, Cols { cols: 2 * w, off: 0 }, a_ge1);
        self.aggregate(&c.v1, nn, all_v, b, &mut c.xg1, Cols { cols: 2 * w, off: w }, a_gv1);
        l[2].forward(params, &c.xg1, b, &mut c.u1);
        relu(&mut c.u1);

        // Block 2.
        l[3].forward(params, &c.e1, b * ne, &mut c.e2);
        relu(&mut c.e2);
        c.xn2.resize(b * nn * 3 * w, 0.0);
        self.aggregate(&c.e2, ne, inc, b, &mut c.xn2, Cols { cols: 3 * w, off: 0 }, a_in2);
        self.aggregate(&c.e2, ne, out, b, &mut c.xn2, Cols { cols: 3 * w, off: w }, a_out2);
        for r in 0..b * nn {
            c.xn2[r * 3 * w + 2 * w..(r + 1) * 3 * w].copy_from_slice(&c.v1[r * w..(r + 1) * w]);
        }
        l[4].forward(params, &c.xn2, b * nn, &mut c.v2);
        relu(&mut c.v2);
        c.xg2.resize(b * 3 * w, 0.0);
        self.aggregate(&c.e2, ne, all_e, b, &mut c.xg2, Cols { cols: 3 * w, off: 0 }, a_ge2);
        self.aggregate(&c.v2, nn, all_v, b, &mut c.xg2, Cols { cols: 3 * w, off: w }, a_gv2);
        for r in 0..b {
            c.xg2[r * 3 * w + 2 * w..(r + 1) * 3 * w].copy_from_slice(&c.u1[r * w..(r + 1) * w]);
        }
        l[5].forward(params, &c.xg2, b, &mut c.u2);
        relu(&mut c.u2);

        // Heads on [ρ(e²), ρ(v²), u²].
        c.xh.clear();
        c.xh.extend_from_slice(&c.xg2);
        for r in 0..b {
            c.xh[r * 3 * w + 2 * w..(r + 1) * 3 * w].copy_from_slice(&c.u2[r * w..(r + 1) * w]);
        }
        c.out.resize_with(s.heads.len(), Vec::new);
        for (h, out) in c.out.iter_mut().enumerate() {
            l[6 + h].forward(params, &c.xh, b, out);
        }
    }

    /// Backward pass from the heads' output gradients `dout[h]` (`b × heads[h]`): accumulates
    /// parameter gradients into `grads` when given, writes the input gradient (`b × input`)
    /// into `dx` when given.
    pub fn backward(&self, params: &[f32], c: &mut GnCache, dout: &[&[f32]], grads: Option<&mut [f32]>, dx: Option<&mut Vec<f32>>) {
        self.backward_split(params, c, dout, grads, dx, false);
    }

    /// [`Gn::backward`], with the parameter gradients on a second thread when `split`: the
    /// calling thread runs the chain of output gradients from the heads down (each layer's
    /// `dz`, the input-side products, the aggregations' transposes) and hands each finished
    /// layer's `(x, dz)` to a scoped thread that computes that layer's `xᵀ·dz` and `Σ dz`.
    /// The two halves are about equal in products, every layer's gradient is the same call on
    /// the same operands into its own slice of `grads`, so the result is bit-identical to one
    /// thread (tested in `trainer/tests/gradients.rs`).
    pub fn backward_split(
        &self,
        params: &[f32],
        c: &mut GnCache,
        dout: &[&[f32]],
        grads: Option<&mut [f32]>,
        dx: Option<&mut Vec<f32>>,
        split: bool,
    ) {
        let layers = &self.layers;
        match grads {
            None => self.chain(params, c, dout, &mut |_, _, _, _| {}, dx),
            Some(g) if !split => self.chain(params, c, dout, &mut |i, x, dz, m| layers[i].backward_params(x, dz, m, g), dx),
            Some(g) => std::thread::scope(|scope| {
                let (tx, rx) = std::sync::mpsc::channel::<(usize, &[f32], &[f32], usize)>();
                scope.spawn(move || {
                    for (i, x, dz, m) in rx {
                        layers[i].backward_params(x, dz, m, g);
                    }
                });
                // The worker only goes before the sender does if it panicked, and the scope
                // passes that panic on when it joins it.
                self.chain(
                    params,
                    c,
                    dout,
                    &mut |i, x, dz, m| {
                        let _ = tx.send((i, x, dz, m));
                    },
                    dx,
                );
            }),
        }
    }

    /// The output-gradient chain of the backward pass; `emit(layer, x, dz, rows)` receives every
    /// layer's input and output gradient once that `dz` is final (it is only read afterwards).
    fn chain<'a>(
        &self,
        params: &[f32],
        c: &'a mut GnCache,
        dout: &[&'a [f32]],
        emit: &mut dyn FnMut(usize, &'a [f32], &'a [f32], usize),
        dx: Option<&mut Vec<f32>>,
    ) {
        let s = &self.spec;
        let (w, ne, nn, ein, nin) = (s.width, s.senders.len(), s.nodes, s.edge_in, s.node_in);
        // The forward activations are only read (for as long as the parameter gradients may
        // read them); the backward scratch is written.
        let GnCache {
            b,
            ref xe,
            ref e1,
            ref xn1,
            ref v1,
            ref xg1,
            ref u1,
            ref e2,
            ref xn2,
            ref v2,
            ref xg2,
            ref u2,
            ref xh,
            ref arg,
            ref mut d,
            ..
        } = *c;
        let l = &self.layers;
        let Groups { inc, out, all_e, all_v } = &self.groups;
        let [a_in1, a_out1, a_ge1, a_gv1, a_in2, a_out2, a_ge2, a_gv2] = arg;
        let [dxh, dz2, dz1, dxg2, de2, dv2, dxn2, dv1, dxg1, de1, dxn1, dxe, tmp] = d;

        // Heads.
        dxh.clear();
        dxh.resize(b * 3 * w, 0.0);
        for (h, &dh) in dout.iter().enumerate() {
            emit(6 + h, xh, dh, b);
            l[6 + h].backward_input(params, dh, b, 1.0, dxh);
        }
        // One layer below the heads: its output gradient masked by its ReLU output `y`, then,
        // final, handed to `emit` and taken through the layer's weights into `out`.
        let mut through = |i: usize, x: &'a [f32], dz: &'a mut Vec<f32>, y: &[f32], m: usize, out: &mut Vec<f32>| {
            relu_mask(dz, y);
            let dz: &'a [f32] = dz;
            emit(i, x, dz, m);
            l[i].backward_input(params, dz, m, 0.0, out);
        };
        // Global 2.
        dz2.clear();
        dz2.extend((0..b).flat_map(|r| dxh[r * 3 * w + 2 * w..(r + 1) * 3 * w].iter().copied()));
        through(5, xg2, dz2, u2, b, dxg2);
        // ρ(e²), ρ(v²) feed both the heads and global 2 (columns 0..2w of both inputs).
        for r in 0..b {
            for (a, g) in dxg2[r * 3 * w..r * 3 * w + 2 * w].iter_mut().zip(&dxh[r * 3 * w..r * 3 * w + 2 * w]) {
                *a += g;
            }
        }
        de2.clear();
        de2.resize(b * ne * w, 0.0);
        dv2.clear();
        dv2.resize(b * nn * w, 0.0);
        self.aggregate_back(dxg2, Cols { cols: 3 * w, off: 0 }, ne, all_e, b, a_ge2, de2);
        self.aggregate_back(dxg2, Cols { cols: 3 * w, off: w }, nn, all_v, b, a_gv2, dv2);
        // Node 2.
        through(4, xn2, dv2, v2, b * nn, dxn2);
        self.aggregate_back(dxn2, Cols { cols: 3 * w, off: 0 }, ne, inc, b, a_in2, de2);
        self.aggregate_back(dxn2, Cols { cols: 3 * w, off: w }, ne, out, b, a_out2, de2);
        dv1.clear();
        dv1.extend((0..b * nn).flat_map(|r| dxn2[r * 3 * w + 2 * w..(r + 1) * 3 * w].iter().copied()));
        // Global 1 (its output u¹ feeds global 2).
        dz1.clear();
        dz1.extend((0..b).flat_map(|r| dxg2[r * 3 * w + 2 * w..(r + 1) * 3 * w].iter().copied()));
        through(2, xg1, dz1, u1, b, dxg1);
        // Edge 2.
        through(3, e1, de2, e2, b * ne, de1);
        self.aggregate_back(dxg1, Cols { cols: 2 * w, off: 0 }, ne, all_e, b, a_ge1, de1);
        self.aggregate_back(dxg1, Cols { cols: 2 * w, off: w }, nn, all_v, b, a_gv1, dv1);
        // Node 1.
        through(1, xn1, dv1, v1, b * nn, dxn1);
        let k1 = 2 * w + nin;
        self.aggregate_back(dxn1, Cols { cols: k1, off: 0 }, ne, inc, b, a_in1, de1);
        self.aggregate_back(dxn1, Cols { cols: k1, off: w }, ne, out, b, a_out1, de1);
        // Edge 1 (its input gradient only when asked for).
        relu_mask(de1, e1);
        let de1: &'a [f32] = de1;
        emit(0, xe, de1, b * ne);
        let Some(dx) = dx else { return };
        l[0].backward_input(params, de1, b * ne, 0.0, dxe);
        tmp.clear();
        tmp.extend((0..b * nn).flat_map(|r| dxn1[r * k1 + 2 * w..(r + 1) * k1].iter().copied()));
        let inp = self.input();
        dx.clear();
        dx.resize(b * inp, 0.0);
        for r in 0..b {
            for (i, &slot) in s.slot.iter().enumerate() {
                dx[r * inp + i] = if slot < ne * ein { dxe[r * ne * ein + slot] } else { tmp[r * nn * nin + slot - ne * ein] };
            }
        }
    }
}
