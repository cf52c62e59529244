//! The statistics of every report: means, standard errors and confidence intervals, rank
//! correlations with permutation p-values and a random-ranking baseline, Welch's t-test. Pure
//! functions, tested against hand-computed values and closed forms. (Population moments of
//! episode returns, which the trainer records too, are `gnrel_models::rollout::mean_std`.)
use rand::SeedableRng;
use rand::seq::SliceRandom;
use serde::{Deserialize, Serialize};

/// The mean (0 for none).
pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// Standard error of the mean: sample standard deviation / √n (0 below two values).
pub fn std_err(v: &[f64]) -> f64 {
    let n = v.len() as f64;
    if v.len() < 2 {
        return 0.0;
    }
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
}

/// Mean and the half-width of its 95 % confidence interval (Student t, n − 1 degrees of
/// freedom; 0 for fewer than two values).
pub fn mean_ci95(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    let mean = mean(v);
    if n < 2 {
        return (mean, 0.0);
    }
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, t975(n - 1) * (var / n as f64).sqrt())
}

/// The 97.5 % quantile of Student's t with `df` degrees of freedom (table to 30, then the
/// normal's 1.96 with a first-order correction).
fn t975(df: usize) -> f64 {
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101,
        2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042,
    ];
    T.get(df.saturating_sub(1)).copied().unwrap_or(1.96 + 2.4 / df as f64)
}

/// Ranks from 1, ties sharing their mean rank.
pub fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut r = vec![0.0; v.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let mean = (i + j) as f64 / 2.0 + 1.0;
        for &k in &idx[i..=j] {
            r[k] = mean;
        }
        i = j + 1;
    }
    r
}

fn pearson(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let cov: f64 = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let (vx, vy): (f64, f64) = (x.iter().map(|a| (a - mx).powi(2)).sum(), y.iter().map(|b| (b - my).powi(2)).sum());
    if vx == 0.0 || vy == 0.0 { 0.0 } else { cov / (vx * vy).sqrt() }
}

/// Spearman's ρ (Pearson correlation of the ranks; 0 when either side is constant).
pub fn spearman(x: &[f64], y: &[f64]) -> f64 {
    pearson(&ranks(x), &ranks(y))
}

/// Kendall's τ-b.
pub fn kendall(x: &[f64], y: &[f64]) -> f64 {
    let (mut concordant, mut discordant, mut tx, mut ty) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let (a, b) = ((x[i] - x[j]).signum(), (y[i] - y[j]).signum());
            match (a == 0.0, b == 0.0) {
                (true, true) => {}
                (true, false) => tx += 1.0,
                (false, true) => ty += 1.0,
                (false, false) if a == b => concordant += 1.0,
                _ => discordant += 1.0,
            }
        }
    }
    let d = ((concordant + discordant + tx) * (concordant + discordant + ty)).sqrt();
    if d == 0.0 { 0.0 } else { (concordant - discordant) / d }
}

/// One-sided permutation p-value of Spearman's ρ ≥ the observed: the share of `rounds` random
/// pairings (seeded, so reports reproduce) whose ρ is at least the observed one, with the
/// observed pairing counted (so p ≥ 1 / (rounds + 1)).
pub fn permutation_p(x: &[f64], y: &[f64], rounds: usize, seed: u64) -> f64 {
    let observed = spearman(x, y);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut shuffled = y.to_vec();
    let mut hits = 1;
    for _ in 0..rounds {
        shuffled.shuffle(&mut rng);
        if spearman(x, &shuffled) >= observed - 1e-12 {
            hits += 1;
        }
    }
    hits as f64 / (rounds + 1) as f64
}

/// The 95th percentile of |ρ| between `y` and random rankings of it: what a random severity
/// ranking reaches by chance on these points.
pub fn random_rho95(y: &[f64], rounds: usize, seed: u64) -> f64 {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut x: Vec<f64> = (0..y.len()).map(|i| i as f64).collect();
    let mut rhos: Vec<f64> = (0..rounds)
        .map(|_| {
            x.shuffle(&mut rng);
            spearman(&x, y).abs()
        })
        .collect();
    rhos.sort_by(f64::total_cmp);
    rhos.get(rounds * 95 / 100).copied().unwrap_or(0.0)
}

/// Rounds of the permutation p-values of a fault report's correlations.
pub const PERMUTATIONS: usize = 10_000;
/// Rounds of the random-ranking baseline.
pub const RANDOM_ROUNDS: usize = 2_000;

/// A rank correlation of a predictor with the measured drops, as reports write it: `n`, and
/// with at least three points Spearman's ρ, Kendall's τ, the one-sided permutation p of ρ and
/// the 95th percentile of |ρ| a random ranking reaches on the same drops.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Correlation {
    /// Points.
    pub n: usize,
    /// Spearman's ρ (`null` below three points).
    pub spearman: Option<f64>,
    /// Kendall's τ-b.
    pub kendall: Option<f64>,
    /// One-sided permutation p of ρ ([`PERMUTATIONS`] rounds).
    pub p_value: Option<f64>,
    /// [`random_rho95`] of the drops (absent below three points).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub random_rho95: Option<f64>,
}

impl Correlation {
    /// The correlation of `x` with `y`, its permutations seeded by `seed` (and the random
    /// baseline by `seed ^ RANDOM_BASELINE_XOR`).
    pub fn of(x: &[f64], y: &[f64], seed: u64) -> Self {
        if x.len() < 3 {
            return Correlation { n: x.len(), spearman: None, kendall: None, p_value: None, random_rho95: None };
        }
        Correlation {
            n: x.len(),
            spearman: Some(spearman(x, y)),
            kendall: Some(kendall(x, y)),
            p_value: Some(permutation_p(x, y, PERMUTATIONS, seed)),
            random_rho95: Some(random_rho95(y, RANDOM_ROUNDS, seed ^ crate::seeds::RANDOM_BASELINE_XOR)),
        }
    }
}

/// Welch's unequal-variance t-test of two samples: `(t, degrees of freedom, two-sided p)`;
/// `None` when either sample has fewer than two values or both have zero variance.
pub fn welch(a: &[f64], b: &[f64]) -> Option<(f64, f64, f64)> {
    let moments = |v: &[f64]| {
        let n = v.len() as f64;
        let m = v.iter().sum::<f64>() / n;
        (n, m, v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0))
    };
    if a.len() < 2 || b.len() < 2 {
        return None;
    }
    let ((na, ma, va), (nb, mb, vb)) = (moments(a), moments(b));
    let (sa, sb) = (va / na, vb / nb);
    if sa + sb == 0.0 {
        return None;
    }
    let t = (ma - mb) / (sa + sb).sqrt();
    let df = (sa + sb).powi(2) / (sa * sa / (na - 1.0) + sb * sb / (nb - 1.0));
    Some((t, df, student_t_two_sided(t, df)))
}

/// `P(|T| ≥ |t|)` for Student's t with `df` degrees of freedom: `I_{df/(df+t²)}(df/2, 1/2)`.
pub fn student_t_two_sided(t: f64, df: f64) -> f64 {
    beta_regularized(df / 2.0, 0.5, df / (df + t * t))
}

/// The regularised incomplete beta function `I_x(a, b)` (continued fraction, modified Lentz;
/// converges to ~1e-14 for the t-test's arguments).
fn beta_regularized(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    // The continued fraction converges fast for x < (a + 1)/(a + b + 2); else use the symmetry.
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - beta_regularized(b, a, 1.0 - x);
    }
    let front = (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp() / a;
    let tiny = 1e-300;
    let (mut c, mut d) = (1.0, 1.0 - (a + b) * x / (a + 1.0));
    d = 1.0 / if d.abs() < tiny { tiny } else { d };
    let mut f = d;
    for m in 1..500 {
        let m = f64::from(m);
        for num in
            [m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)), -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0))]
        {
            d = 1.0 + num * d;
            d = 1.0 / if d.abs() < tiny { tiny } else { d };
            c = 1.0 + num / c;
            c = if c.abs() < tiny { tiny } else { c };
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-15 {
            break;
        }
    }
    front * f
}

/// `ln Γ(x)` for `x > 0` (Lanczos, g = 7, 9 terms; relative error ~1e-15).
fn ln_gamma(x: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1 − x) = π / sin(πx).
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let s = C[1..].iter().enumerate().fold(C[0], |s, (i, c)| s + c / (x + 1.0 + i as f64));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_values() {
        assert_eq!(ranks(&[10.0, 30.0, 20.0, 20.0]), [1.0, 4.0, 2.5, 2.5]);
        assert!((spearman(&[1.0, 2.0, 3.0, 4.0], &[10.0, 20.0, 40.0, 30.0]) - 0.8).abs() < 1e-12);
        assert!((spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        // 5 concordant, 1 discordant pair of 6.
        assert!((kendall(&[1.0, 2.0, 3.0, 4.0], &[1.0, 3.0, 2.0, 4.0]) - 4.0 / 6.0).abs() < 1e-12);
        let (m, h) = mean_ci95(&[1.0, 2.0, 3.0]);
        assert!((m - 2.0).abs() < 1e-12 && (h - 4.303 / 3f64.sqrt()).abs() < 1e-9);
        // A perfect ranking of 7 points: p = 1/5040 exactly with all permutations; sampled ≈ that.
        let x: Vec<f64> = (0..7).map(f64::from).collect();
        assert!(permutation_p(&x, &x, 20_000, 1) < 0.002);
        assert!(permutation_p(&x, &x.iter().rev().copied().collect::<Vec<_>>(), 2_000, 1) > 0.99);
    }

    #[test]
    fn student_t_matches_its_closed_forms() {
        // df = 1 is the Cauchy distribution, df = 2 has an algebraic CDF: both exact.
        for t in [0.0, 0.3, 1.0, 2.5, 7.0, 40.0] {
            let cauchy = 1.0 - 2.0 * f64::atan(t) / std::f64::consts::PI;
            assert!((student_t_two_sided(t, 1.0) - cauchy).abs() < 1e-12, "df 1, t {t}");
            let two = 1.0 - t / (2.0 + t * t).sqrt();
            assert!((student_t_two_sided(t, 2.0) - two).abs() < 1e-12, "df 2, t {t}");
        }
        // Large df tends to the normal: P(|Z| ≥ 1.959964) = 0.05.
        assert!((student_t_two_sided(1.959_964, 1e7) - 0.05).abs() < 1e-5);
        // The 97.5 % quantiles of the table above give p = 0.05.
        for (df, q) in [(3.0, 3.182), (10.0, 2.228), (30.0, 2.042)] {
            assert!((student_t_two_sided(q, df) - 0.05).abs() < 2e-4, "df {df}");
        }
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13 && (ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

    #[test]
    fn welch_t_test() {
        // Equal sizes and variances: t = Δ/√(2s²/n), df = 2(n − 1).
        let (t, df, p) = welch(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]).expect("defined");
        assert!((t + 3.0 / (2.0f64 / 3.0).sqrt()).abs() < 1e-12 && (df - 4.0).abs() < 1e-12);
        assert!((p - student_t_two_sided(t, 4.0)).abs() < 1e-15 && p > 0.01 && p < 0.05);
        assert!(welch(&[1.0], &[2.0, 3.0]).is_none() && welch(&[1.0, 1.0], &[2.0, 2.0]).is_none());
    }
}
