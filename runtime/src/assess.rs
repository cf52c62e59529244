//! [`Policy::assess`]: how badly a fault will hurt the running policy — the loss its blob's
//! fault table measured (interpolated to the strength the robot reports), with its interval and
//! level, and how far the live operating conditions have drifted from those it was measured
//! under; relevance alone where the blob carries no measurement of the fault.
//!
//! # Loss and level
//! The loss is on the table's scale (0 nominal, 1 a random policy: [`crate::table`]). The level
//! is the band the expected loss falls in ([`LOSS_BANDS`]: negligible < 0.10, minor < 0.30,
//! major < 0.60, critical from 0.60); when the 95 % interval reaches into other bands,
//! [`Assessment::levels`] gives the lowest and highest (printed `major–critical`).
//!
//! # Strength
//! Zero and stuck modes are looked up as measured. A parametrised mode is measured at several
//! strengths (σ of noisy, |b| of biased, 1 − k of weak: its *weakness*, so that larger is
//! worse for all three): the table's points in increasing strength, made monotone by a running
//! maximum (a stronger fault of one kind is assumed to cost at least as much — measured losses
//! that dip are noise), are interpolated linearly, from loss 0 at strength 0 (no fault) to the
//! first point; past the strongest point the strongest is held (source [`Source::Beyond`]).
//! A negative bias is looked up by |b|: the sweeps measure positive biases only.
//!
//! # Drift
//! The table records the share of relevance magnitude of every component's sensors and of every
//! action over its nominal episodes ([`crate::Readout`]'s severity shares). Given the robot's
//! live [`Accumulator`], the drift is the total-variation distance between the live shares and
//! the recorded ones, averaged over the two profiles (`½·(½Σ_c|p_c − q_c| + ½Σ_a|p_a − q_a|)`,
//! in \[0, 1\]); the table's threshold was measured as what single fault-free episodes of the
//! sweep reach (`gnrel faults`; docs/faults.md). Above it, the robot's conditions are not the
//! table's, and the table's figure may not hold.
//!
//! # Cost
//! A binary search of the table's sorted records, at most [`MAX_POINTS`] points read, and (with
//! a live accumulator) one pass over its `A × N` magnitudes: no allocation, bounded time, no
//! panic (measured instructions per query: `benches/README.md`).
use crate::error::RunError;
use crate::fault::{Fault, Mode};
use crate::policy::Policy;
use crate::severity::{Accumulator, Level};
use crate::table::{FaultTable, mode_code};

/// Loss bands `[minor, major, critical]` of the table scale: a level means a measured band of
/// loss (the bands every sweep reports its measured faults in).
pub const LOSS_BANDS: [f32; 3] = [0.10, 0.30, 0.60];
/// The most strengths of one fault and mode read (further ones are ignored).
pub const MAX_POINTS: usize = 8;

/// Where an assessment's figure comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// Measured at this fault, mode and strength.
    Measured,
    /// Interpolated between measured strengths of this fault and mode.
    Interpolated,
    /// Stronger than any measured strength: the strongest measured is held.
    Beyond,
    /// Not in the table (or the blob has none): the relevance severity ([`Policy::severity_in`])
    /// under the blob's thresholds, a score and not a measured loss.
    Relevance,
}

impl Source {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Source::Measured => "measured",
            Source::Interpolated => "interpolated",
            Source::Beyond => "beyond",
            Source::Relevance => "relevance",
        }
    }
}

/// How far the live conditions are from the table's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drift {
    /// The drift figure (module docs), in \[0, 1\].
    pub value: f32,
    /// The table's threshold.
    pub threshold: f32,
}

impl Drift {
    /// Whether the live conditions have left the table's.
    pub fn exceeded(&self) -> bool {
        self.value > self.threshold
    }
}

/// The assessment of one fault in one mode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Assessment {
    /// Expected loss (table scale), or the relevance score ([`Source::Relevance`]).
    pub loss: f32,
    /// Its 95 % interval (the score itself for relevance).
    pub interval: [f32; 2],
    /// Level of the expected loss.
    pub level: Level,
    /// Lowest and highest level within the interval (both `level` when it is inside one band).
    pub levels: [Level; 2],
    /// Where the figure comes from.
    pub source: Source,
    /// Episodes behind a table figure (the fewer of two interpolated points; 0 for relevance).
    pub episodes: u16,
    /// Goal tasks: the success rate lost (interpolated like the loss).
    pub success_lost: Option<f32>,
    /// With a live accumulator and a table: the drift of the live conditions.
    pub drift: Option<Drift>,
}

impl Assessment {
    /// Its level as gnrel writes it (`major`, or `major–critical` when the interval reaches
    /// into other bands).
    pub fn level_span(&self) -> crate::LevelSpan {
        crate::LevelSpan { level: self.level, levels: self.levels }
    }
    /// Its loss and interval as gnrel writes them, in percent: `54 % [53, 55 %]`.
    pub fn loss_text(&self) -> LossText {
        LossText { loss: self.loss, interval: self.interval }
    }
}

/// An assessment's loss and its interval, written in percent ([`Assessment::loss_text`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossText {
    /// The expected loss.
    pub loss: f32,
    /// Its 95 % interval.
    pub interval: [f32; 2],
}

impl core::fmt::Display for LossText {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{:.0} % [{:.0}, {:.0} %]", 100.0 * self.loss, 100.0 * self.interval[0], 100.0 * self.interval[1])
    }
}

/// A measured point: strength on the worse-is-larger axis, loss, interval, success lost.
#[derive(Clone, Copy)]
struct Point {
    x: f32,
    loss: f32,
    lo: f32,
    hi: f32,
    success: Option<f32>,
    episodes: u16,
}

/// A mode's strength on the worse-is-larger axis (module docs).
fn weakness(mode: Mode) -> f32 {
    match mode {
        Mode::Zero | Mode::Stuck | Mode::Locked | Mode::Limp => 0.0,
        Mode::Noisy(s) => s as f32,
        Mode::Biased(b) => (b as f32).abs(),
        Mode::Weak(k) => 1.0 - k as f32,
    }
}

fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

/// The level of `loss` under [`LOSS_BANDS`].
pub fn loss_level(loss: f32) -> Level {
    Level::of(loss, LOSS_BANDS)
}

/// The table's points of `fault` in `mode`'s kind of mode, monotone in strength.
fn points(table: &FaultTable<'_>, fault: Fault, mode: Mode) -> ([Point; MAX_POINTS], usize) {
    let (code, _) = mode_code(mode);
    let mut out = [Point { x: 0.0, loss: 0.0, lo: 0.0, hi: 0.0, success: None, episodes: 0 }; MAX_POINTS];
    let mut n = 0;
    let (kind, index) = match fault {
        Fault::Sensor(i) => (0u8, i),
        Fault::Actuator(i) => (1u8, i),
    };
    // An index past u16 is in no table.
    let Ok(index) = u16::try_from(index) else { return (out, 0) };
    let want = (kind, index, code);
    // Records are sorted by (kind, index, mode code, strength): binary search for the first,
    // on the keys alone.
    let (mut lo, mut hi) = (0, table.len());
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        match table.kind_index_mode(mid) {
            Some(k) if k < want => lo = mid + 1,
            _ => hi = mid,
        }
    }
    let mut i = lo;
    while table.kind_index_mode(i) == Some(want) && n < MAX_POINTS {
        let Some(r) = table.record(i) else { break };
        out[n] = Point {
            x: weakness(r.mode),
            loss: r.loss,
            lo: r.interval[0],
            hi: r.interval[1],
            success: r.success_lost,
            episodes: r.episodes,
        };
        n += 1;
        i += 1;
    }
    // Increasing weakness (weak is stored by increasing k, i.e. decreasing weakness).
    out[..n].sort_unstable_by(|a, b| a.x.total_cmp(&b.x));
    for j in 1..n {
        let p = out[j - 1];
        let q = &mut out[j];
        q.loss = q.loss.max(p.loss);
        q.lo = q.lo.max(p.lo);
        q.hi = q.hi.max(p.hi);
    }
    (out, n)
}

/// The table's figure for `fault` in `mode`, or `None` when it has no record of them.
fn from_table(table: &FaultTable<'_>, fault: Fault, mode: Mode) -> Option<(Point, Source)> {
    let (mut pts, mut n) = points(table, fault, mode);
    if n == 0 && mode == Mode::Zero && matches!(fault, Fault::Actuator(_)) {
        // An actuator the detector finds without effect ("blocked") is, for a servo whose table
        // measured no blocked mode, one that gives no force: limp.
        (pts, n) = points(table, fault, Mode::Limp);
    }
    let pts = &pts[..n];
    let x = weakness(mode);
    if matches!(mode, Mode::Zero | Mode::Stuck | Mode::Locked | Mode::Limp) {
        return pts.first().map(|p| (*p, Source::Measured));
    }
    let last = *pts.last()?;
    if let Some(p) = pts.iter().find(|p| p.x == x) {
        return Some((*p, Source::Measured));
    }
    if x > last.x {
        return Some((last, Source::Beyond));
    }
    let j = pts.iter().position(|p| p.x > x)?;
    let a = if j == 0 {
        Point { x: 0.0, loss: 0.0, lo: 0.0, hi: 0.0, success: pts[0].success.map(|_| 0.0), episodes: pts[0].episodes }
    } else {
        pts[j - 1]
    };
    let b = pts[j];
    let t = if b.x > a.x { (x - a.x) / (b.x - a.x) } else { 1.0 };
    let success = match (a.success, b.success) {
        (Some(s), Some(u)) => Some(lerp(s, u, t)),
        _ => None,
    };
    let p = Point {
        x,
        loss: lerp(a.loss, b.loss, t),
        lo: lerp(a.lo, b.lo, t),
        hi: lerp(a.hi, b.hi, t),
        success,
        episodes: a.episodes.min(b.episodes),
    };
    Some((p, Source::Interpolated))
}

/// The drift figure between a live profile and a recorded one (module docs): each the sensor
/// shares (one per component) and the actuator shares (one per action); the one definition,
/// used by the runtime and by the sweeps that measure its threshold.
pub fn drift_between(live_sensor: &[f32], live_actuator: &[f32], recorded_sensor: &[f32], recorded_actuator: &[f32]) -> f32 {
    let tv = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f32>();
    0.25 * (tv(live_sensor, recorded_sensor) + tv(live_actuator, recorded_actuator))
}

/// The drift of `live`'s shares from the table's recorded ones (module docs).
fn drift<const N: usize, const A: usize>(
    table: &FaultTable<'_>,
    live: &Accumulator<N, A>,
    components: usize,
    actions: usize,
) -> Option<Drift> {
    let (components, actions) = (components.min(N), actions.min(A));
    if live.steps() == 0 {
        return None;
    }
    let (mut sensor, mut actuator) = ([0.0f32; N], [0.0f32; A]);
    for a in 0..actions {
        for c in 0..components {
            let m = live.abs_mean(a, c);
            sensor[c] += m;
            actuator[a] += m;
        }
    }
    let total: f32 = actuator[..actions].iter().sum();
    if !(total.is_finite() && total > 0.0) {
        return None;
    }
    let inv = 1.0 / total;
    let (mut rs, mut ra) = ([0.0f32; N], [0.0f32; A]);
    for c in 0..components {
        sensor[c] *= inv;
        rs[c] = table.sensor_profile(c);
    }
    for a in 0..actions {
        actuator[a] *= inv;
        ra[a] = table.actuator_profile(a);
    }
    let value = drift_between(&sensor[..components], &actuator[..actions], &rs[..components], &ra[..actions]);
    Some(Drift { value, threshold: table.drift_threshold() })
}

impl<const N: usize, const E: usize, const W: usize, const F: usize, const A: usize> Policy<'_, N, E, W, F, A> {
    /// The blob's fault table, when it carries one (format version 2).
    pub fn fault_table(&self) -> Option<&FaultTable<'_>> {
        self.table.as_ref()
    }

    /// The assessment of `fault` failing in `mode` (module docs): the table's measured loss,
    /// interpolated to the mode's strength, with its interval, level(s) and — given the robot's
    /// `live` accumulator — the drift of its conditions; or, for a fault the table lacks, the
    /// relevance severity of `live` (then `live` must have seen a step).
    ///
    /// Errors: [`RunError::UnknownIndex`] for a fault the policy does not have,
    /// [`RunError::BadMode`] for a mode of the other kind or out of range,
    /// [`RunError::EmptyAccumulator`] when only relevance could answer and `live` is absent or
    /// empty.
    pub fn assess(&self, fault: Fault, mode: Mode, live: Option<&Accumulator<N, A>>) -> Result<Assessment, RunError> {
        let (index, count, what) = match fault {
            Fault::Sensor(c) => (c, self.dims.components, "component"),
            Fault::Actuator(a) => (a, self.dims.actions, "action"),
        };
        if index >= count {
            return Err(RunError::UnknownIndex { what, index, count });
        }
        mode.weight(fault)?;
        let (nc, na) = (self.dims.components, self.dims.actions);
        if let Some(table) = &self.table
            && let Some((p, source)) = from_table(table, fault, mode)
        {
            return Ok(Assessment {
                loss: p.loss,
                interval: [p.lo, p.hi],
                level: loss_level(p.loss),
                levels: [loss_level(p.lo), loss_level(p.hi)],
                source,
                episodes: p.episodes,
                success_lost: p.success,
                drift: live.and_then(|l| drift(table, l, nc, na)),
            });
        }
        let live = live.ok_or(RunError::EmptyAccumulator)?;
        let s = self.severity_in(live, fault, mode)?;
        Ok(Assessment {
            loss: s.score,
            interval: [s.score, s.score],
            level: s.level,
            levels: [s.level, s.level],
            source: Source::Relevance,
            episodes: 0,
            success_lost: None,
            drift: self.table.as_ref().and_then(|t| drift(t, live, nc, na)),
        })
    }
}
