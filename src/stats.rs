//! Statistics of fault sweeps: confidence intervals, rank correlations and their permutation
//! p-values. Pure functions, tested against hand-computed values.
use rand::SeedableRng;
use rand::seq::SliceRandom;

/// Mean and the half-width of its 95 % confidence interval (Student t, n − 1 degrees of
/// freedom; 0 for fewer than two values).
pub fn mean_ci95(v: &[f64]) -> (f64, f64) {
    let n = v.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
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
}
