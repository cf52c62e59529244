//! Fitting a blob's detector profile ([`gnrel_runtime::detect`]) on nominal episodes of its
//! policy: the one-step predictor on episodes whose commands are perturbed (so that each
//! actuator's effect is identifiable: a deterministic policy's command is a function of its
//! observation), then the features' levels, spreads, residual scales and flags and every
//! hypothesis's threshold on unperturbed episodes, replayed through the runtime's own detector.
use super::{Recorded, episode_steps};
use crate::faults::Conditions;
use crate::{Error, Result};
use gnrel_models::controllers::HostRuntime;
use gnrel_models::episodes::{OnStep, run_episodes};
use gnrel_models::rollout::{Controller, Moments, Transition};
use gnrel_runtime::detect::{self, DetectorParams, FLAG_MAY_REPEAT, FLAG_MAY_ZERO, ProfileSpec};
use gnrel_runtime::host::{HostDetector, HostPolicy};
use gnrel_runtime::{Fault, RunError};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;

/// How a profile is fitted. Every constant here was chosen on HalfCheetah seed 2's policy and
/// the held-out seeds and robots are reported apart (docs/detect.md).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitPlan {
    /// First seed of the fitting episodes (the perturbed ones, then the unperturbed ones).
    pub seed: u64,
    /// Steps per stage (at least; whole episodes).
    pub steps: usize,
    /// Perturbation of the commands while fitting the predictor: Gaussian, σ this share of
    /// each control's half-range.
    pub explore: f64,
    /// A hypothesis's threshold: this margin times the largest CUSUM seen on the unperturbed
    /// episodes (at least `cap`).
    pub margin: f64,
    /// The detector's parameters the profile carries.
    pub params: DetectorParams,
}

/// The seed the CLI fits profiles from: far from every seed a sweep or a table uses.
pub const FIT_SEED: u64 = 5_000_000;

impl Default for FitPlan {
    fn default() -> Self {
        FitPlan { seed: FIT_SEED, steps: 20_000, explore: 0.3, margin: 1.5, params: DetectorParams::DEFAULT }
    }
}

/// A fitted profile: the section's bytes and what went into it.
#[derive(Clone, Debug)]
pub struct Fitted {
    /// The detector section ([`gnrel_runtime::detect`]).
    pub bytes: Vec<u8>,
    /// Episodes of each stage.
    pub episodes: [usize; 2],
    /// Steps of each stage.
    pub steps: [usize; 2],
    /// The unperturbed episodes' largest CUSUM per hypothesis (components, then actions).
    pub nominal_max: Vec<f64>,
    /// The predictor's R² per feature on the unperturbed episodes.
    pub r2: Vec<f64>,
}

impl Fitted {
    /// The manifest's record of this fit by `plan`.
    pub fn source(&self, plan: &FitPlan) -> gnrel_exporter::manifest::DetectorSource {
        gnrel_exporter::manifest::DetectorSource {
            seed: plan.seed,
            episodes: self.episodes,
            steps: self.steps,
            explore: plan.explore,
            margin: plan.margin,
            r2_min: self.r2.iter().copied().fold(f64::INFINITY, f64::min),
            bytes: self.bytes.len(),
        }
    }
}

/// The runtime acting with Gaussian perturbation of its commands, clamped to the control range.
struct Explore<'b> {
    runtime: HostRuntime<'b>,
    noise: Vec<Normal<f64>>,
    ranges: Vec<[f64; 2]>,
    rng: Pcg64,
}

impl Controller for Explore<'_> {
    type Error = RunError;
    fn act(&mut self, obs: &[f64], action: &mut [f64]) -> Result<(), RunError> {
        self.runtime.act(obs, action)?;
        for ((a, n), [lo, hi]) in action.iter_mut().zip(&self.noise).zip(&self.ranges) {
            *a = (*a + n.sample(&mut self.rng)).clamp(*lo, *hi);
        }
        Ok(())
    }
}

/// Seeds of whole episodes from `first` until `steps` steps: an episode has at most `per` steps.
fn episodes_for(steps: usize, per: usize) -> usize {
    steps.div_ceil(per.max(1)).max(1)
}

/// Solves `(A + λI) x = b` for every column of `b` (`A` symmetric positive semi-definite,
/// `d × d` row-major; `b` `d × m`) by Cholesky; `None` when not positive definite.
fn solve_ridge(a: &[f64], b: &[f64], d: usize, m: usize) -> Option<Vec<f64>> {
    let trace: f64 = (0..d).map(|i| a[i * d + i]).sum();
    let lambda = 1e-6 * trace / d as f64 + 1e-12;
    let mut l = vec![0.0; d * d];
    for i in 0..d {
        for j in 0..=i {
            let mut s = a[i * d + j] + if i == j { lambda } else { 0.0 };
            for k in 0..j {
                s -= l[i * d + k] * l[j * d + k];
            }
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return None;
                }
                l[i * d + i] = s.sqrt();
            } else {
                l[i * d + j] = s / l[j * d + j];
            }
        }
    }
    let mut x = b.to_vec();
    for c in 0..m {
        for i in 0..d {
            let mut s = x[i * m + c];
            for k in 0..i {
                s -= l[i * d + k] * x[k * m + c];
            }
            x[i * m + c] = s / l[i * d + i];
        }
        for i in (0..d).rev() {
            let mut s = x[i * m + c];
            for k in i + 1..d {
                s -= l[k * d + i] * x[k * m + c];
            }
            x[i * m + c] = s / l[i * d + i];
        }
    }
    Some(x)
}

/// Fits `policy`'s detector profile on `conditions`' robot by `plan`.
pub fn fit(policy: &HostPolicy<'_>, conditions: &Conditions, plan: &FitPlan) -> Result<Fitted> {
    let d = *policy.dims();
    let (no, na, nc) = (d.obs, d.actions, d.components);
    let per = episode_steps(&conditions.robot);
    let n_fit = episodes_for(plan.steps, per);
    let seeds = |from: u64, n: usize| (0..n as u64).map(move |k| from.wrapping_add(k));
    // Stage 1: the predictor, from perturbed episodes.
    let dim = no + na + 1;
    let (mut xtx, mut xty) = (vec![0.0f64; dim * dim], vec![0.0f64; dim * no]);
    let mut fit_steps = 0usize;
    {
        let ranges: Vec<[f64; 2]> = policy.actions().iter().map(|a| a.ctrl.map(f64::from)).collect();
        let noise = ranges
            .iter()
            .map(|[lo, hi]| {
                Normal::new(0.0, plan.explore * 0.5 * (hi - lo)).map_err(|e| Error::BadInput(format!("exploration noise: {e}")))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut ctl =
            Explore { runtime: HostRuntime::new(policy.clone()), noise, ranges, rng: Pcg64::seed_from_u64(plan.seed ^ 0x00D3_7EC7) };
        let mut env = conditions.env(plan.seed, None, None)?;
        let mut x = vec![0.0f64; dim];
        let mut watch = OnStep(|_, _: &mut Explore<'_>, tr: &Transition<'_>| -> Result<()> {
            // What the robot's runtime sees: f32 observations and commands.
            for (k, v) in x.iter_mut().enumerate() {
                *v = if k < no {
                    f64::from(tr.obs[k] as f32)
                } else if k < no + na {
                    f64::from(tr.applied[k - no] as f32)
                } else {
                    1.0
                };
            }
            for i in 0..dim {
                for j in 0..dim {
                    xtx[i * dim + j] += x[i] * x[j];
                }
                for (j, y) in tr.step.obs.iter().enumerate().take(no) {
                    xty[i * no + j] += x[i] * f64::from(*y as f32);
                }
            }
            fit_steps += 1;
            Ok(())
        });
        run_episodes::<_, _, Error>(&mut env, &mut ctl, seeds(plan.seed, n_fit), per, &mut watch)?;
    }
    let model = solve_ridge(&xtx, &xty, dim, no)
        .ok_or_else(|| Error::BadInput("the detector's predictor could not be fitted (too few or degenerate steps)".into()))?;
    // Stage 2: unperturbed episodes, recorded as the runtime sees them.
    let second = plan.seed.wrapping_add(n_fit as u64);
    let n_nom = episodes_for(plan.steps, per);
    let recorded = super::record_nominal(policy, conditions, second, n_nom)?;
    let mut moments = Moments::default();
    let mut flags = vec![0u32; no];
    let mut resid = Moments::default();
    let mut target = Moments::default();
    let predict = |prev: &Recorded, i: usize| -> f64 {
        let mut v = model[(no + na) * no + i];
        for k in 0..no {
            v += f64::from(prev.obs[k]) * model[k * no + i];
        }
        for j in 0..na {
            v += f64::from(prev.action[j]) * model[(no + j) * no + i];
        }
        v
    };
    for (s, r) in recorded.iter().enumerate() {
        let o: Vec<f64> = r.obs.iter().map(|&x| f64::from(x)).collect();
        moments.add(&o);
        for (i, f) in flags.iter_mut().enumerate() {
            if r.obs[i] == 0.0 {
                *f |= FLAG_MAY_ZERO;
            }
        }
        if let Some(prev) = s.checked_sub(1).map(|p| &recorded[p]).filter(|p| p.episode == r.episode) {
            for (i, f) in flags.iter_mut().enumerate() {
                if r.obs[i] == prev.obs[i] {
                    *f |= FLAG_MAY_REPEAT;
                }
            }
            let e: Vec<f64> = (0..no).map(|i| o[i] - predict(prev, i)).collect();
            resid.add(&e);
            target.add(&o);
        }
    }
    let spread = moments.std();
    let level = moments.mean().to_vec();
    // The residual's scale about zero (its mean is near zero: the fit has a constant term).
    let sigma: Vec<f64> =
        resid.std().iter().zip(resid.mean()).zip(&spread).map(|((s, m), sp)| (s * s + m * m).sqrt().max(1e-6 * sp.max(1e-3))).collect();
    let r2: Vec<f64> = resid.std().iter().zip(target.std()).map(|(r, t)| if t > 0.0 { 1.0 - (r / t).powi(2) } else { 0.0 }).collect();
    let f = |v: &[f64]| v.iter().map(|&x| x as f32).collect::<Vec<f32>>();
    let model32 = f(&model);
    let encode = |thresholds: &[f32], adapt: f32| -> Result<Vec<u8>> {
        let spec = ProfileSpec {
            params: DetectorParams { adapt, ..plan.params },
            episodes: u16::try_from(n_nom).unwrap_or(u16::MAX),
            seed: second as u32,
            level: &f(&level),
            spread: &f(&spread),
            sigma: &f(&sigma),
            flags: &flags,
            thresholds,
            model: &model32,
            actions: na,
        };
        let mut out = vec![0u8; detect::encoded_len(&spec)];
        detect::encode(&spec, &mut out).ok_or_else(|| Error::BadInput("the detector profile does not encode".into()))?;
        Ok(out)
    };
    // Thresholds: replay the unperturbed steps through the runtime's detector with unit
    // thresholds and keep each hypothesis's largest CUSUM.
    // The nominal profile as it is: no adaptation while its thresholds are measured.
    let provisional = encode(&vec![1.0; nc + na], 0.0)?;
    let with = with_profile(policy, &provisional)?;
    let probe = HostPolicy::parse(&with).map_err(|e| Error::BadInput(format!("the provisional detector profile: {e}")))?;
    let profile = probe.detector().ok_or_else(|| Error::BadInput("the provisional blob has no detector profile".into()))?;
    let mut det = Box::new(HostDetector::new());
    let mut nominal_max = vec![0.0f64; nc + na];
    let hyps: Vec<Fault> = (0..nc).map(Fault::Sensor).chain((0..na).map(Fault::Actuator)).collect();
    for (s, r) in recorded.iter().enumerate() {
        if s == 0 || recorded[s - 1].episode != r.episode {
            det.reset();
        }
        det.step(&profile, &r.obs, &r.action)?;
        for (m, h) in nominal_max.iter_mut().zip(&hyps) {
            *m = m.max(f64::from(det.evidence(*h)));
        }
    }
    let thresholds: Vec<f32> = nominal_max.iter().map(|m| (plan.margin * m.max(f64::from(plan.params.cap))) as f32).collect();
    Ok(Fitted {
        bytes: encode(&thresholds, plan.params.adapt)?,
        episodes: [n_fit, n_nom],
        steps: [fit_steps, recorded.len()],
        nominal_max,
        r2,
    })
}

/// `policy`'s blob with the detector section `detector` (its weights, thresholds and table
/// unchanged), checked to parse.
pub fn with_profile(policy: &HostPolicy<'_>, detector: &[u8]) -> Result<Vec<u8>> {
    let sections =
        gnrel_exporter::Sections { table: policy.fault_table().map_or_else(Vec::new, |t| t.bytes().to_vec()), detector: detector.to_vec() };
    let (_, blob) = gnrel_exporter::rewrite(policy, policy.thresholds(), sections)
        .map_err(|e| Error::BadInput(format!("the blob with its detector profile: {e}")))?;
    Ok(blob)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ridge_solves_a_known_system() {
        // A = [[4, 2], [2, 3]], x = [[1, -1], [2, 0.5]] → b = A x.
        let a = [4.0, 2.0, 2.0, 3.0];
        let x = [1.0, -1.0, 2.0, 0.5];
        // b = A x, row-major 2 × 2: [[4·1 + 2·2, 4·(−1) + 2·0.5], [2·1 + 3·2, 2·(−1) + 3·0.5]].
        let b = [8.0, -3.0, 8.0, -0.5];
        let got = solve_ridge(&a, &b, 2, 2).expect("positive definite");
        for (g, w) in got.iter().zip(x) {
            assert!((g - w).abs() < 1e-5, "{g} vs {w}");
        }
        assert!(solve_ridge(&[0.0, 0.0, 0.0, -1.0], &[1.0, 1.0], 2, 1).is_none());
    }
}
