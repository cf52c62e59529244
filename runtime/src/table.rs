//! The measured fault table: what a `gnrel faults` sweep measured each fault to cost the policy,
//! carried in the blob (format version 2, header field 13) and read in place.
//!
//! # Section format, table version 1 (all little-endian; no alignment needed)
//!
//! | offset | size | content |
//! |---|---|---|
//! | 0 | 1 | table version `u8` (= 1) |
//! | 1 | 1 | flags `u8`: bit 0 — a goal task (records carry the success rate lost) |
//! | 2 | 2 | records `R`, `u16` (≤ [`MAX_RECORDS`]) |
//! | 4 | 2 | nominal episodes behind the table, `u16` (≥ 1) |
//! | 6 | 2 | components `C`, `u16` (= the blob's) |
//! | 8 | 2 | actions `A`, `u16` (= the blob's) |
//! | 10 | 2 | conditions: shift kind `u16` (0 = the simulation as built; [`Conditions`]) |
//! | 12 | 4 | conditions: shift strength `f32` (0 without a shift) |
//! | 16 | 4 | first episode seed `u32` (episode k: seed + k) |
//! | 20 | 4 | nominal return `f32` (mean) |
//! | 24 | 4 | random-policy return `f32` (mean, same seeds): the loss scale's 1 |
//! | 28 | 4 | drift threshold `f32` (> 0, finite; [`crate::assess`]) |
//! | 32 | 4·C | recorded sensor profile: each component's share of relevance magnitude (≥ 0) |
//! | 32 + 4C | 4·A | recorded actuator profile: each action's share (≥ 0) |
//! | 32 + 4(C+A) | 24·R | records, sorted by (kind, index, mode, strength), no two alike |
//!
//! A record (24 bytes): `u8` kind (0 sensor, 1 actuator), `u8` mode (0 zero — occluded /
//! blocked, 1 stuck, 2 noisy, 3 biased, 4 weak, 5 locked, 6 limp), `u16` index (component or
//! action), `f32` strength (σ, b or k; 0 for zero, stuck, locked and limp), `f32` loss, `f32` its 95 % interval low, `f32`
//! high (finite, low ≤ loss ≤ high), `u16` episodes (≥ 1), `i16` success rate lost in
//! 1/10,000 (`i16::MIN` when not a goal task).
//!
//! **Loss** is the return lost on a scale where 0 is the nominal return and 1 the return of a
//! uniformly random policy on the same seeds: `(nominal − faulted) / (nominal − random)`. It is
//! defined whatever the sign of the returns (the Fetch arm's are negative distance sums), and
//! can exceed 1 (worse than random) or fall below 0 (a fault that helps).
//!
//! Capacity: [`MAX_RECORDS`] records; a 53-fault table with 14 components and actions is
//! 32 + 56 + 1,272 = 1,360 bytes of flash. Nothing is copied: [`FaultTable`] borrows the bytes.
use crate::blob::{f32_le, u16_le, u32_le};
use crate::error::BlobError;
use crate::fault::{Fault, Mode};

/// Table section version this runtime reads.
pub const TABLE_VERSION: u8 = 1;
/// The most records a table holds.
pub const MAX_RECORDS: usize = 1024;
/// Bytes of the section head.
pub const HEAD_BYTES: usize = 32;
/// Bytes of one record.
pub const RECORD_BYTES: usize = 24;
/// `success_lost` of a record of a task without a goal.
pub const NO_SUCCESS: i16 = i16::MIN;

/// The conditions a table was measured under: the simulation as built, or one domain shift
/// (`gnrel faults --shift`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Conditions {
    /// Shift kind code (0 none; the host's `gnrel_models::shift::Shift` names the others).
    pub shift: u16,
    /// Its strength (0 without a shift).
    pub strength: f32,
}

/// One measured fault of a table.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    /// The fault.
    pub fault: Fault,
    /// Its mode, with the strength it was measured at.
    pub mode: Mode,
    /// Loss on the table's scale (module docs).
    pub loss: f32,
    /// Its 95 % interval.
    pub interval: [f32; 2],
    /// Episodes behind it.
    pub episodes: u16,
    /// Success rate lost (goal tasks), in \[−1, 1\].
    pub success_lost: Option<f32>,
}

/// Mode code and strength of a record.
pub(crate) fn mode_code(mode: Mode) -> (u8, f32) {
    let code = match mode {
        Mode::Zero => 0,
        Mode::Stuck => 1,
        Mode::Noisy(_) => 2,
        Mode::Biased(_) => 3,
        Mode::Weak(_) => 4,
        Mode::Locked => 5,
        Mode::Limp => 6,
    };
    (code, mode.strength().unwrap_or(0.0) as f32)
}

fn mode_of(code: u8, strength: f32) -> Option<Mode> {
    let s = f64::from(strength);
    match code {
        0 if strength == 0.0 => Some(Mode::Zero),
        1 if strength == 0.0 => Some(Mode::Stuck),
        2 => Some(Mode::Noisy(s)),
        3 => Some(Mode::Biased(s)),
        4 => Some(Mode::Weak(s)),
        5 if strength == 0.0 => Some(Mode::Locked),
        6 if strength == 0.0 => Some(Mode::Limp),
        _ => None,
    }
}

/// A blob's fault table, borrowed and validated ([`FaultTable::parse`]).
#[derive(Clone, Copy, Debug)]
pub struct FaultTable<'a> {
    bytes: &'a [u8],
    records: usize,
    components: usize,
    actions: usize,
}

/// Sort key of a record: kind, index, mode code, then strength (a total order on finite f32).
fn key(kind: u8, index: u16, mode: u8, strength: f32) -> (u8, u16, u8, i32) {
    let bits = strength.to_bits() as i32;
    // Flip negative floats so that integer order is float order.
    (kind, index, mode, if bits < 0 { !(bits & i32::MAX) } else { bits })
}

/// Whether a table's returns give its losses a scale: both finite, the nominal mean return above
/// the random policy's by more than 1e-6 · (1 + |nominal|) (a loss is the share of that gap a
/// fault takes; a policy no better than random has none).
pub fn has_loss_scale(nominal: f32, random: f32) -> bool {
    nominal.is_finite() && random.is_finite() && nominal - random > 1e-6 * (1.0 + nominal.abs())
}

impl<'a> FaultTable<'a> {
    /// Validates a table section for a policy of `components` components and `actions`
    /// actions; every malformed table is a typed error.
    pub fn parse(bytes: &'a [u8], components: usize, actions: usize) -> Result<Self, BlobError> {
        if bytes.len() < HEAD_BYTES {
            return Err(BlobError::Malformed { field: "fault table" });
        }
        if bytes[0] != TABLE_VERSION {
            return Err(BlobError::BadValue { what: "fault table version", value: bytes[0].into() });
        }
        if bytes[1] & !1 != 0 {
            return Err(BlobError::BadValue { what: "fault table flags", value: bytes[1].into() });
        }
        let records = usize::from(u16_le(bytes, 2));
        if records > MAX_RECORDS {
            return Err(BlobError::OverCapacity { what: "fault table records", value: records, capacity: MAX_RECORDS });
        }
        if u16_le(bytes, 4) == 0 {
            return Err(BlobError::BadValue { what: "fault table episodes", value: 0 });
        }
        if usize::from(u16_le(bytes, 6)) != components || usize::from(u16_le(bytes, 8)) != actions {
            return Err(BlobError::InconsistentTopology { what: "fault table is for other dimensions", index: 0 });
        }
        let len = HEAD_BYTES + 4 * (components + actions) + RECORD_BYTES * records;
        if bytes.len() != len {
            return Err(BlobError::Malformed { field: "fault table length" });
        }
        let t = FaultTable { bytes, records, components, actions };
        let strength = f32_le(bytes, 12);
        if !strength.is_finite() || (u16_le(bytes, 10) == 0 && strength != 0.0) {
            return Err(BlobError::bad("fault table conditions"));
        }
        if records == 0 {
            return Err(BlobError::BadValue { what: "fault table records", value: 0 });
        }
        if !has_loss_scale(f32_le(bytes, 20), f32_le(bytes, 24)) {
            return Err(BlobError::bad("fault table returns (finite, the nominal above the random policy's)"));
        }
        let threshold = f32_le(bytes, 28);
        if !(threshold.is_finite() && threshold > 0.0) {
            return Err(BlobError::bad("fault table drift threshold"));
        }
        if (0..components + actions).any(|i| {
            let p = f32_le(bytes, HEAD_BYTES + 4 * i);
            !(p.is_finite() && p >= 0.0)
        }) {
            return Err(BlobError::bad("fault table profile"));
        }
        let goal = t.goal_task();
        let mut previous: Option<(u8, u16, u8, i32)> = None;
        for i in 0..records {
            let r = t.at(i);
            let (kind, mode, index, s) = (r[0], r[1], u16_le(r, 2), f32_le(r, 4));
            let count = if kind == 0 { components } else { actions };
            if kind > 1 || usize::from(index) >= count {
                return Err(BlobError::InconsistentTopology { what: "fault table record names no fault", index: i });
            }
            let fault = if kind == 0 { Fault::Sensor(index.into()) } else { Fault::Actuator(index.into()) };
            // A mode of the record's kind with a valid strength (`Mode::weight` is the one check).
            if !s.is_finite() || mode_of(mode, s).is_none_or(|m| m.weight(fault).is_err()) {
                return Err(BlobError::InconsistentTopology { what: "fault table record has no valid mode", index: i });
            }
            let (loss, lo, hi) = (f32_le(r, 8), f32_le(r, 12), f32_le(r, 16));
            if !(loss.is_finite() && lo.is_finite() && hi.is_finite() && lo <= loss && loss <= hi) {
                return Err(BlobError::InconsistentTopology { what: "fault table record has no finite loss in its interval", index: i });
            }
            if u16_le(r, 20) == 0 {
                return Err(BlobError::InconsistentTopology { what: "fault table record has no episodes", index: i });
            }
            let success = u16_le(r, 22) as i16;
            if (success == NO_SUCCESS) == goal || !(-10_000..=10_000).contains(&success) && success != NO_SUCCESS {
                return Err(BlobError::InconsistentTopology { what: "fault table record's success rate", index: i });
            }
            let k = key(kind, index, mode, s);
            if previous.is_some_and(|p| p >= k) {
                return Err(BlobError::InconsistentTopology { what: "fault table records out of order or repeated", index: i });
            }
            previous = Some(k);
        }
        Ok(t)
    }

    fn at(&self, i: usize) -> &'a [u8] {
        let start = HEAD_BYTES + 4 * (self.components + self.actions) + RECORD_BYTES * i;
        self.bytes.get(start..start + RECORD_BYTES).unwrap_or(&[])
    }

    /// The section's bytes (as in the blob).
    pub fn bytes(&self) -> &'a [u8] {
        self.bytes
    }
    /// Number of records.
    pub fn len(&self) -> usize {
        self.records
    }
    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.records == 0
    }
    /// Whether the task has a goal (records carry the success rate lost).
    pub fn goal_task(&self) -> bool {
        self.bytes.get(1).is_some_and(|f| f & 1 == 1)
    }
    /// Nominal episodes behind the table.
    pub fn episodes(&self) -> u16 {
        u16_le(self.bytes, 4)
    }
    /// The conditions the table was measured under.
    pub fn conditions(&self) -> Conditions {
        Conditions { shift: u16_le(self.bytes, 10), strength: f32_le(self.bytes, 12) }
    }
    /// Seed of the first episode.
    pub fn seed(&self) -> u32 {
        u32_le(self.bytes, 16)
    }
    /// Mean nominal return.
    pub fn nominal_return(&self) -> f32 {
        f32_le(self.bytes, 20)
    }
    /// Mean return of a uniformly random policy on the same seeds.
    pub fn random_return(&self) -> f32 {
        f32_le(self.bytes, 24)
    }
    /// The drift figure above which the live conditions are said to have left the table's.
    pub fn drift_threshold(&self) -> f32 {
        f32_le(self.bytes, 28)
    }
    /// Recorded share of relevance magnitude of component `c`'s sensors (0 out of range).
    pub fn sensor_profile(&self, c: usize) -> f32 {
        if c < self.components { f32_le(self.bytes, HEAD_BYTES + 4 * c) } else { 0.0 }
    }
    /// Recorded share of action `a` (0 out of range).
    pub fn actuator_profile(&self, a: usize) -> f32 {
        if a < self.actions { f32_le(self.bytes, HEAD_BYTES + 4 * (self.components + a)) } else { 0.0 }
    }
    /// Record `i` (`None` out of range).
    pub fn record(&self, i: usize) -> Option<Record> {
        if i >= self.records {
            return None;
        }
        let r = self.at(i);
        let index = usize::from(u16_le(r, 2));
        let fault = if r[0] == 0 { Fault::Sensor(index) } else { Fault::Actuator(index) };
        let mode = mode_of(r[1], f32_le(r, 4))?;
        let success = u16_le(r, 22) as i16;
        Some(Record {
            fault,
            mode,
            loss: f32_le(r, 8),
            interval: [f32_le(r, 12), f32_le(r, 16)],
            episodes: u16_le(r, 20),
            success_lost: (success != NO_SUCCESS).then(|| f32::from(success) / 10_000.0),
        })
    }
    /// Record `i`'s sort key without the strength: `(kind, index, mode code)` (kind 0 sensor,
    /// 1 actuator; `None` out of range). What a lookup compares, without decoding the record.
    pub fn kind_index_mode(&self, i: usize) -> Option<(u8, u16, u8)> {
        if i >= self.records {
            return None;
        }
        let r = self.at(i);
        Some((r[0], u16_le(r, 2), r[1]))
    }

    /// Every record, in table order.
    pub fn records(&self) -> impl Iterator<Item = Record> + 'a {
        let t = *self;
        (0..t.records).filter_map(move |i| t.record(i))
    }
}

/// What [`encode`] writes: the head's values and the records (any order; sorted on writing).
#[derive(Clone, Copy, Debug)]
pub struct TableSpec<'s> {
    /// Nominal episodes.
    pub episodes: u16,
    /// Conditions.
    pub conditions: Conditions,
    /// First seed.
    pub seed: u32,
    /// Mean nominal return.
    pub nominal_return: f32,
    /// Mean random-policy return.
    pub random_return: f32,
    /// Drift threshold.
    pub drift_threshold: f32,
    /// Whether the task has a goal.
    pub goal_task: bool,
    /// Sensor profile (one share per component).
    pub sensor_profile: &'s [f32],
    /// Actuator profile (one share per action).
    pub actuator_profile: &'s [f32],
    /// The records.
    pub records: &'s [Record],
}

/// Bytes [`encode`] writes for `spec`.
pub fn encoded_len(spec: &TableSpec<'_>) -> usize {
    HEAD_BYTES + 4 * (spec.sensor_profile.len() + spec.actuator_profile.len()) + RECORD_BYTES * spec.records.len()
}

/// Writes `spec` into `out` (at least [`encoded_len`] bytes), records sorted as the format
/// needs; returns the bytes written. `None` when `out` is too small or a count does not fit
/// its field. The result is checked by [`FaultTable::parse`] when the blob is read.
pub fn encode(spec: &TableSpec<'_>, out: &mut [u8]) -> Option<usize> {
    let n = encoded_len(spec);
    let out = out.get_mut(..n)?;
    let u16_of = |v: usize| u16::try_from(v).ok();
    out.fill(0);
    out[0] = TABLE_VERSION;
    out[1] = u8::from(spec.goal_task);
    out[2..4].copy_from_slice(&u16_of(spec.records.len())?.to_le_bytes());
    out[4..6].copy_from_slice(&spec.episodes.to_le_bytes());
    out[6..8].copy_from_slice(&u16_of(spec.sensor_profile.len())?.to_le_bytes());
    out[8..10].copy_from_slice(&u16_of(spec.actuator_profile.len())?.to_le_bytes());
    out[10..12].copy_from_slice(&spec.conditions.shift.to_le_bytes());
    out[12..16].copy_from_slice(&spec.conditions.strength.to_le_bytes());
    out[16..20].copy_from_slice(&spec.seed.to_le_bytes());
    out[20..24].copy_from_slice(&spec.nominal_return.to_le_bytes());
    out[24..28].copy_from_slice(&spec.random_return.to_le_bytes());
    out[28..32].copy_from_slice(&spec.drift_threshold.to_le_bytes());
    let mut at = HEAD_BYTES;
    for p in spec.sensor_profile.iter().chain(spec.actuator_profile) {
        out[at..at + 4].copy_from_slice(&p.to_le_bytes());
        at += 4;
    }
    let start = at;
    for r in spec.records {
        let (kind, index) = match r.fault {
            Fault::Sensor(i) => (0u8, i),
            Fault::Actuator(i) => (1u8, i),
        };
        let (mode, strength) = mode_code(r.mode);
        let b = &mut out[at..at + RECORD_BYTES];
        b[0] = kind;
        b[1] = mode;
        b[2..4].copy_from_slice(&u16_of(index)?.to_le_bytes());
        b[4..8].copy_from_slice(&strength.to_le_bytes());
        b[8..12].copy_from_slice(&r.loss.to_le_bytes());
        b[12..16].copy_from_slice(&r.interval[0].to_le_bytes());
        b[16..20].copy_from_slice(&r.interval[1].to_le_bytes());
        b[20..22].copy_from_slice(&r.episodes.to_le_bytes());
        let success = r.success_lost.map_or(NO_SUCCESS, |s| {
            // Round half away from zero (no `f32::round` in core).
            let v = s.clamp(-1.0, 1.0) * 10_000.0;
            (v + if v < 0.0 { -0.5 } else { 0.5 }) as i16
        });
        b[22..24].copy_from_slice(&success.to_le_bytes());
        at += RECORD_BYTES;
    }
    // Insertion sort of the fixed-size records by key (no allocation; tables are small).
    let rec = |o: &[u8], i: usize| {
        let b = &o[start + RECORD_BYTES * i..start + RECORD_BYTES * (i + 1)];
        key(b[0], u16::from_le_bytes([b[2], b[3]]), b[1], f32::from_le_bytes([b[4], b[5], b[6], b[7]]))
    };
    for i in 1..spec.records.len() {
        let mut j = i;
        while j > 0 && rec(out, j - 1) > rec(out, j) {
            let (a, b) = out[start + RECORD_BYTES * (j - 1)..start + RECORD_BYTES * (j + 1)].split_at_mut(RECORD_BYTES);
            a.swap_with_slice(b);
            j -= 1;
        }
    }
    Some(n)
}
