//! What a severity level means: the band of measured return loss it predicts, how many faults
//! print their band, and the fit of a blob's thresholds to measured sweeps (`gnrel calibrate`).
use gnrel_runtime::Level;
use serde::{Deserialize, Serialize};

/// Measured bands of return loss that the levels mean (share of the nominal return): each
/// level's lower edge.
pub const BANDS: [(Level, f64); 3] = [(Level::Minor, 0.10), (Level::Major, 0.30), (Level::Critical, 0.60)];

/// The measured band of a loss share: negligible below 10 %, minor to 30 %, major to 60 %,
/// critical above.
pub fn band(share: f64) -> Level {
    BANDS.iter().rev().find(|(_, lo)| share >= *lo).map_or(Level::Negligible, |(l, _)| *l)
}

/// The bands as reports write them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bands {
    /// `< 10 %`.
    pub negligible: String,
    /// `10–30 %`.
    pub minor: String,
    /// `30–60 %`.
    pub major: String,
    /// `> 60 % of the nominal return`.
    pub critical: String,
}

impl Default for Bands {
    fn default() -> Self {
        Bands {
            negligible: "< 10 %".into(),
            minor: "10–30 %".into(),
            major: "30–60 %".into(),
            critical: "> 60 % of the nominal return".into(),
        }
    }
}

/// A fault as calibration sees it: the runtime's score and the band its measured loss fell in.
pub type Point = (f32, Level);

/// How many points print their band under thresholds `t` (`Level::of`, the runtime's rule).
pub fn agreement(points: &[Point], t: [f32; 3]) -> usize {
    points.iter().filter(|(score, b)| Level::of(*score, t) == *b).count()
}

/// The candidate cuts of a fit, in order: 0, every midpoint between neighbouring sorted
/// scores, and a cut past every score (a level no score reaches), each at most 1 — a blob's
/// thresholds lie in [0, 1], so a score at or above 1 (possible: a score is a share times the
/// mode's weight) reaches a level cut at 1.
fn candidates(points: &[Point]) -> Vec<f32> {
    let mut cuts: Vec<f32> = points.iter().map(|p| p.0).collect();
    cuts.sort_by(f32::total_cmp);
    // f32, as a blob stores them.
    let mut c: Vec<f32> = vec![0.0];
    c.extend(cuts.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    c.push(cuts.last().map_or(1.0, |&top| top.max(1.0)) + 1e-6);
    c.iter().map(|&x| x.clamp(0.0, 1.0)).collect()
}

/// The thresholds `[minor, major, critical]` under which the most `(score, measured band)`
/// points print their band (`Level::of`, the runtime's rule), and how many do. Every triple of
/// [`candidates`] `t₁ ≤ t₂ ≤ t₃` (by position) is a possible fit; among equal counts the first
/// in the order (t₁, t₂, t₃) — the lowest cuts — wins.
///
/// In O(n log n): with `P_L(c)` the points of band L scoring below `c`, a triple's count is
/// `A(i) + B(j) + C(k) + N_critical` with `A = P_negligible − P_minor`, `B = P_minor − P_major`,
/// `C = P_major − P_critical` at the three cuts, so the best triple follows from suffix maxima
/// (the exhaustive search it replaces, O(n⁴), is the test's oracle).
pub fn fit_thresholds(points: &[Point]) -> ([f32; 3], usize) {
    let c = candidates(points);
    // Scores of each band, sorted: P_L(x) is a partition point.
    let mut by_band: [Vec<f32>; 4] = Default::default();
    for &(score, level) in points {
        by_band[level as usize].push(score);
    }
    for v in &mut by_band {
        v.sort_by(f32::total_cmp);
    }
    let below = |l: Level, x: f32| by_band[l as usize].partition_point(|&s| s < x) as i64;
    let f = |l1: Level, l2: Level| c.iter().map(|&x| below(l1, x) - below(l2, x)).collect::<Vec<i64>>();
    let (a, b, cc) = (f(Level::Negligible, Level::Minor), f(Level::Minor, Level::Major), f(Level::Major, Level::Critical));
    let m = c.len();
    // best_k[j]: the leftmost k ≥ j maximising C; d[j] = B(j) + C(best_k[j]); best_j[i]: the
    // leftmost j ≥ i maximising d.
    let mut best_k = vec![m - 1; m];
    for j in (0..m - 1).rev() {
        best_k[j] = if cc[j] >= cc[best_k[j + 1]] { j } else { best_k[j + 1] };
    }
    let d: Vec<i64> = (0..m).map(|j| b[j] + cc[best_k[j]]).collect();
    let mut best_j = vec![m - 1; m];
    for i in (0..m - 1).rev() {
        best_j[i] = if d[i] >= d[best_j[i + 1]] { i } else { best_j[i + 1] };
    }
    let critical = by_band[Level::Critical as usize].len() as i64;
    let (mut best, mut at) = (i64::MIN, 0);
    for i in 0..m {
        let v = a[i] + d[best_j[i]];
        if v > best {
            (best, at) = (v, i);
        }
    }
    let (j, k) = (best_j[at], best_k[best_j[at]]);
    let matching = (best + critical) as usize;
    // The exhaustive search kept its initial guess when no triple reached a point.
    if matching == 0 { ([0.25, 0.5, 0.75], 0) } else { ([c[at], c[j], c[k]], matching) }
}

/// A count of faults whose level is their measured band, of how many.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    /// Faults whose level is their band.
    pub matching: usize,
    /// Faults.
    pub of: usize,
    /// `matching / of` (0 for none).
    pub share: f64,
}

impl Agreement {
    /// `matching` of `of`.
    pub fn new(matching: usize, of: usize) -> Self {
        Agreement { matching, of, share: matching as f64 / of.max(1) as f64 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// The exhaustive search over every triple of candidates, in order (the fit's oracle).
    fn exhaustive(points: &[Point]) -> ([f32; 3], usize) {
        let c = candidates(points);
        let mut best = ([0.25, 0.5, 0.75], 0);
        for i in 0..c.len() {
            for j in i..c.len() {
                for k in j..c.len() {
                    let n = agreement(points, [c[i], c[j], c[k]]);
                    if n > best.1 {
                        best = ([c[i], c[j], c[k]], n);
                    }
                }
            }
        }
        best
    }

    #[test]
    fn the_fit_is_the_exhaustive_search() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let levels = [Level::Negligible, Level::Minor, Level::Major, Level::Critical];
        for case in 0..400 {
            let n = rng.random_range(0..14);
            // Scores on a coarse grid (ties), some past 1 (mode-weighted shares).
            let points: Vec<Point> = (0..n).map(|_| (rng.random_range(0..30) as f32 * 0.05, levels[rng.random_range(0..4)])).collect();
            let (t, m) = fit_thresholds(&points);
            assert_eq!((t, m), exhaustive(&points), "case {case}: {points:?}");
            assert!(t.iter().all(|x| (0.0..=1.0).contains(x)) && t[0] <= t[1] && t[1] <= t[2], "{t:?}");
            assert_eq!(agreement(&points, t), m);
        }
    }

    #[test]
    fn ten_thousand_faults_fit_in_well_under_a_second() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(8);
        let levels = [Level::Negligible, Level::Minor, Level::Major, Level::Critical];
        let points: Vec<Point> = (0..10_000).map(|_| (rng.random::<f32>() * 1.5, levels[rng.random_range(0..4)])).collect();
        let t0 = std::time::Instant::now();
        let (_, m) = fit_thresholds(&points);
        let took = t0.elapsed();
        // Side by side with the exhaustive search it replaced, where that still finishes.
        let few = &points[..150];
        let t1 = std::time::Instant::now();
        let fast = fit_thresholds(few);
        let t_fast = t1.elapsed();
        let t2 = std::time::Instant::now();
        let slow = exhaustive(few);
        let t_slow = t2.elapsed();
        assert_eq!(fast, slow);
        eprintln!("fit of 10,000 faults: {took:?}; of 150: {t_fast:?} (the exhaustive search: {t_slow:?})");
        assert!(m > 0);
        assert!(took.as_secs_f64() < 1.0, "{took:?}");
    }

    #[test]
    fn bands_and_the_fit_follow_the_runtime_rule() {
        assert_eq!(band(0.05), Level::Negligible);
        assert_eq!(band(0.1), Level::Minor);
        assert_eq!(band(0.45), Level::Major);
        assert_eq!(band(0.6), Level::Critical);
        let points = [(0.1, Level::Negligible), (0.2, Level::Minor), (0.3, Level::Major), (0.9, Level::Critical)];
        let (t, n) = fit_thresholds(&points);
        assert_eq!(n, 4);
        assert_eq!(agreement(&points, t), 4);
        assert!(t[0] > 0.1 && t[0] <= 0.2 && t[2] > 0.3 && t[2] <= 0.9, "{t:?}");
    }
}
