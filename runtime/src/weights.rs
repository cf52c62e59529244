//! A layer's parameters as the blob stores them — f32, f16 or int8 cells with their column
//! scales — borrowed, and read as the values the network computes with ([`Layer::weight`],
//! `Bias::get`). The kernels (`crate::kernel`) run on these views.
use crate::blob::f32_element;
use crate::quant::WeightType;

/// One layer's parameters, borrowed from the blob.
#[derive(Clone, Copy, Debug)]
pub struct Layer<'a> {
    /// `rows × cols` weights, row-major, little-endian cells of type `ty`.
    pub(crate) w: &'a [u8],
    /// `bias_rows × cols` biases, cells of type `ty`.
    pub(crate) b: &'a [u8],
    /// int8: the `cols` weight scales then the `cols` bias scales (`f32`); empty otherwise.
    pub(crate) s: &'a [u8],
    /// What the weights are stored as.
    pub(crate) ty: WeightType,
    /// Input width.
    pub rows: usize,
    /// Output width.
    pub cols: usize,
}

impl<'a> Layer<'a> {
    /// Weight from input `i` to output `j`, as the network computes with it (an f16 weight's
    /// exact value, an int8 weight's `s_j · q_ij`; 0 out of range).
    pub fn weight(&self, i: usize, j: usize) -> f32 {
        if i >= self.rows || j >= self.cols {
            return 0.0;
        }
        let k = i * self.cols + j;
        match self.ty {
            WeightType::F32 => crate::blob::f32_element(self.w, k),
            WeightType::F16 => match self.w.get(2 * k..2 * k + 2) {
                Some(&[lo, hi]) => crate::quant::f16_to_f32(u16::from_le_bytes([lo, hi])),
                _ => 0.0,
            },
            WeightType::Int8 => self.w.get(k).map_or(0.0, |&q| f32::from(q as i8) * self.scale(j)),
        }
    }
    /// What the weights are stored as.
    pub fn weight_type(&self) -> WeightType {
        self.ty
    }
    /// The int8 scale of output column `j` (1 for the float types; 0 out of range).
    #[inline]
    pub fn scale(&self, j: usize) -> f32 {
        match self.ty {
            WeightType::Int8 => crate::blob::f32_element(self.s, j),
            _ if j < self.cols => 1.0,
            _ => 0.0,
        }
    }
    /// Bias of output `j` for item `item`, as the network computes with it (0 out of range).
    pub fn bias_value(&self, item: usize, j: usize) -> f32 {
        if j < self.cols { self.bias(item).get(j) } else { 0.0 }
    }
    /// Number of bias rows.
    pub fn bias_rows(&self) -> usize {
        self.b.len() / (self.ty.weight_bytes() * self.cols.max(1))
    }
    /// Bias row `item` (row 0 for single-row biases).
    #[inline]
    pub(crate) fn bias(&self, item: usize) -> Bias<'a> {
        let n = self.ty.weight_bytes() * self.cols;
        let row = self.b.get(item * n..item * n + n).unwrap_or(&[]);
        Bias { ty: self.ty, row, scales: self.s.get(4 * self.cols..).unwrap_or(&[]) }
    }
}

/// One bias row (of an edge, a node or the global vector) in the layer's type.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Bias<'a> {
    pub(crate) ty: WeightType,
    /// The row's `cols` cells.
    pub(crate) row: &'a [u8],
    /// int8: the layer's `cols` bias scales; empty otherwise.
    pub(crate) scales: &'a [u8],
}

impl Bias<'_> {
    /// Bias `j` (0 out of range).
    #[inline(always)]
    pub(crate) fn get(&self, j: usize) -> f32 {
        match self.ty {
            WeightType::F32 => f32_element(self.row, j),
            WeightType::F16 => match self.row.get(2 * j..2 * j + 2) {
                Some(&[lo, hi]) => crate::quant::f16_to_f32(u16::from_le_bytes([lo, hi])),
                _ => 0.0,
            },
            WeightType::Int8 => self.row.get(j).map_or(0.0, |&q| f32::from(q as i8) * f32_element(self.scales, j)),
        }
    }
}
