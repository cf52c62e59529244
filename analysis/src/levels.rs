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

/// The thresholds `[minor, major, critical]` under which the most points print their band
/// (`Level::of`, the runtime's rule), and how many do: every cut between sorted scores (and 0,
/// and past every score and 1.0: a level no score reaches) is tried; among equal counts the
/// first found (lowest cuts) wins. (A fault in a mode scores its share times the mode's weight,
/// so scores may pass 1.)
pub fn fit_thresholds(points: &[Point]) -> ([f32; 3], usize) {
    let mut cuts: Vec<f32> = points.iter().map(|p| p.0).collect();
    cuts.sort_by(f32::total_cmp);
    // f32, as a blob stores them.
    let mut candidates: Vec<f32> = vec![0.0];
    candidates.extend(cuts.windows(2).map(|w| 0.5 * (w[0] + w[1])));
    candidates.push(cuts.last().map_or(1.0, |&top| top.max(1.0)) + 1e-6);
    let mut best = ([0.25, 0.5, 0.75], 0);
    for (i, &t1) in candidates.iter().enumerate() {
        for (j, &t2) in candidates.iter().enumerate().skip(i) {
            for &t3 in &candidates[j..] {
                let n = agreement(points, [t1, t2, t3]);
                if n > best.1 {
                    best = ([t1, t2, t3], n);
                }
            }
        }
    }
    best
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
