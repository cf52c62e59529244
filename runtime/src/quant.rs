//! Quantised weight sections: what a blob's weights are stored as ([`WeightType`]), the
//! conversions, and the exact rules the writer quantises by (so that a quantised blob
//! re-encoded is the same blob, byte for byte).
//!
//! * **f32** — 4 bytes per weight, as every blob before format 5.
//! * **f16** — IEEE 754 binary16, 2 bytes per weight, round to nearest even; a weight outside
//!   f16's range (|w| > 65504) cannot be written. Read as the exact f32 of the half.
//! * **int8** — symmetric, one scale per output column of each layer (`s_j`, f32, ≥ 0):
//!   `w_ij ≈ s_j · q_ij`, `q_ij ∈ [−127, 127]`, `s_j = max_i |w_ij| / 127` rounded up to 17
//!   significant bits, which makes `127 · s_j` exact in f32 — and so quantising the
//!   dequantised weights again gives the same `q` and `s` (idempotent). Per output column
//!   rather than per layer: the columns of a trained layer differ in range by 10× and more, and
//!   one scale would spend the 8 bits of the small ones on the large one's range.
//!
//! Biases are stored in the blob's type too (int8 with their own scale per column, over the
//! layer's bias rows): the GN layers carry one bias row per edge or node, 8–25 % of a policy's
//! parameters, and at f32 they alone would hold an int8 blob above 0.3× its f32 size.
//!
//! The int8 forward pass ([`crate::kernel`]) multiplies integers: each input vector is
//! quantised to i16 with one scale (`max |x| / 32767`), the products `x_q · q` are summed in
//! i32, and each output is `b_j + (s_x · s_j) · Σ`. On a part without an FPU that is an integer
//! multiply-accumulate per weight instead of two soft-float calls; on every target it is exact
//! integer arithmetic, so bit-identical across them. A layer's input is at most
//! [`MAX_INT8_ROWS`] values, so the sum cannot overflow (`32767 · 127 · 512 < 2³¹`).

/// What a blob's weight matrices are stored as (header field 16 of format 5; blobs of older
/// formats are f32).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WeightType {
    /// 32-bit IEEE floats.
    #[default]
    F32 = 0,
    /// 16-bit IEEE floats.
    F16 = 1,
    /// 8-bit signed integers with one f32 scale per output column.
    Int8 = 2,
}

/// The widest layer input of an int8 blob (see the module docs).
pub const MAX_INT8_ROWS: usize = 512;

impl WeightType {
    /// Every type, in code order.
    pub const ALL: [WeightType; 3] = [WeightType::F32, WeightType::F16, WeightType::Int8];

    /// The name the CLI and manifests use: `f32`, `f16`, `int8`.
    pub const fn name(self) -> &'static str {
        match self {
            WeightType::F32 => "f32",
            WeightType::F16 => "f16",
            WeightType::Int8 => "int8",
        }
    }

    /// How weights are stored in this type, as a manifest describes it.
    pub const fn method(self) -> &'static str {
        match self {
            WeightType::F32 => "f32",
            WeightType::F16 => "f16, round to nearest even",
            WeightType::Int8 => "int8, symmetric, one f32 scale per output column (max |w| / 127 rounded up to 17 bits)",
        }
    }

    /// The type named `name` ([`WeightType::name`]).
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// The type of header code `code`.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(WeightType::F32),
            1 => Some(WeightType::F16),
            2 => Some(WeightType::Int8),
            _ => None,
        }
    }

    /// Bytes per weight.
    pub const fn weight_bytes(self) -> usize {
        match self {
            WeightType::F32 => 4,
            WeightType::F16 => 2,
            WeightType::Int8 => 1,
        }
    }

    /// Bytes of one layer of `rows × cols` weights and `bias_rows × cols` biases: the weight
    /// cells, the bias cells, then (int8) the `cols` f32 weight scales and the `cols` f32 bias
    /// scales.
    pub const fn layer_bytes(self, rows: usize, cols: usize, bias_rows: usize) -> usize {
        self.weight_bytes() * (rows + bias_rows) * cols + self.scale_bytes(cols)
    }

    /// Bytes of a layer's scales (int8: weights' then biases', `cols` f32 each; none otherwise).
    pub const fn scale_bytes(self, cols: usize) -> usize {
        match self {
            WeightType::Int8 => 8 * cols,
            _ => 0,
        }
    }
}

/// The f32 value of the binary16 `h` (exact; NaN and infinities are refused at parse time and
/// read as the largest finite magnitude here, so nothing non-finite can come out).
#[inline(always)]
pub fn f16_to_f32(h: u16) -> f32 {
    // Moving the 15 magnitude bits to an f32's exponent-and-mantissa position gives the value
    // times 2^-112 for normal and subnormal halves alike; one multiplication by 2^112 restores
    // it exactly.
    let mag = u32::from(h & 0x7FFF).min(0x7BFF);
    let v = f32::from_bits(mag << 13) * f32::from_bits(0x7780_0000);
    if h & 0x8000 != 0 { -v } else { v }
}

/// The binary16 nearest to `v` (ties to even), or `None` if `v` is not finite or rounds
/// beyond f16's largest finite value (65504).
pub fn f32_to_f16(v: f32) -> Option<u16> {
    if !v.is_finite() {
        return None;
    }
    let bits = v.to_bits();
    let sign = ((bits >> 16) & 0x8000) as u16;
    let a = bits & 0x7FFF_FFFF;
    let exp = (a >> 23) as i32 - 127;
    let mag: u32 = if exp < -25 {
        0
    } else if exp < -14 {
        // Subnormal half: the mantissa with its implicit bit, shifted to units of 2^-24.
        let m = (a & 0x007F_FFFF) | 0x0080_0000;
        // The value is m · 2^(exp − 23); in units of 2^-24 (the half's subnormal step) that is
        // m >> (−exp − 1), a shift of 14 to 24.
        round_shift(m, (-exp - 1) as u32)
    } else {
        // Normal: rebias the exponent, round the mantissa to 10 bits (a carry may bump the
        // exponent, which is exactly right).
        let rebased = a - ((127 - 15) << 23);
        round_shift(rebased, 13)
    };
    if mag > 0x7BFF { None } else { Some(sign | mag as u16) }
}

/// `m >> s` rounded to nearest, ties to even.
fn round_shift(m: u32, s: u32) -> u32 {
    if s >= 32 {
        return 0;
    }
    let q = m >> s;
    let rem = m & ((1u32 << s) - 1);
    let half = 1u32 << (s - 1);
    if rem > half || (rem == half && q & 1 == 1) { q + 1 } else { q }
}

/// The int8 scale of a column whose largest magnitude is `max` (finite, ≥ 0): `max / 127`
/// rounded up to 17 significant bits (see the module docs).
pub fn int8_scale(max: f32) -> f32 {
    let s = max / 127.0;
    if s == 0.0 || !s.is_finite() {
        return 0.0;
    }
    // Clear the low 7 of the 24 significant bits (17 remain: 127 = 7 bits, so 127·s has at
    // most 24 and is exact), rounding up.
    let low = (1u32 << 7) - 1;
    let bits = s.to_bits();
    let up = if bits & low == 0 { bits } else { (bits | low) + 1 };
    f32::from_bits(up)
}

/// The int8 code of `w` at scale `s` (`round(w / s)`, within ±127; 0 for a zero scale).
pub fn int8_code(w: f32, s: f32) -> i8 {
    if s == 0.0 {
        return 0;
    }
    libm::roundf(w / s).clamp(-127.0, 127.0) as i8
}
