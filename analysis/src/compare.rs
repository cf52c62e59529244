//! Two blobs of one robot side by side (`gnrel compare BASE OTHER`): what a re-encoded
//! (quantised) or retrained policy changes in what the robot does and what it says.
//!
//! * **Actions and relevance on the same inputs**: BASE runs closed-loop on the runtime for
//!   `episodes` fixed-seed episodes; every `every`-th observation it acted on is given to both
//!   blobs. Per step: `|Δaction|` (max and RMS over steps and actions), the relevance matrices'
//!   difference `max |ΔR| / max |R_BASE|` (each at its blob's own ε), and whether each action's
//!   most relevant component is the same.
//! * **Closed loop**: both blobs' own episodes on the same seeds, their returns and the
//!   relative difference of the means (and success rates for goal-conditioned tasks).
//! * **What the runtime prints about faults** (optional): two `gnrel faults` sweeps, one of
//!   each blob on the same seeds and episodes; per fault the predicted score and level
//!   (`predicted`: the assessment, or the relevance severity without a table) and the
//!   relevance severity; Kendall's τ of each score over the faults, and the share of faults
//!   whose level is unchanged, with the faults that changed.
use crate::error::Error;
use crate::faults::FaultsReport;
use crate::stats::{kendall, mean};
use gnrel_models::controllers::HostRuntime;
use gnrel_models::env::{Env, MAX_EPISODE_STEPS};
use gnrel_models::episodes::{Engine, OnStep, blob_episodes, fixed_seeds, run_episodes};
use gnrel_models::fault::FaultyEnv;
use gnrel_models::robot::Robot;
use gnrel_runtime::Rule;
use gnrel_runtime::host::{HostPolicy, HostRelevance, HostRelevanceWorkspace, HostWorkspace};
use serde::{Deserialize, Serialize};

/// `schema` of [`CompareReport`].
pub const SCHEMA: &str = "gnrel-compare-report";
/// `schema_version` of [`CompareReport`].
pub const SCHEMA_VERSION: u32 = 1;

/// One of the two blobs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Side {
    /// The blob, as given.
    pub policy: String,
    /// SHA-256 of its bytes.
    pub sha256: String,
    /// Its weight type (`f32`, `f16`, `int8`).
    pub weights: gnrel_runtime::WeightType,
    /// Bytes of the blob.
    pub bytes: usize,
    /// Its closed-loop episodes on the runtime.
    pub returns: Vec<f64>,
    /// Their mean.
    pub return_mean: f64,
    /// Goal-conditioned tasks: the share of episodes at the goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_rate: Option<f64>,
}

/// `inputs`: the two blobs on BASE's recorded observations.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SameInputs {
    /// Observations compared.
    pub steps: usize,
    /// Every how many steps of BASE's episodes one was taken.
    pub every: usize,
    /// Largest `|a_OTHER − a_BASE|` over steps and actions.
    pub action_max_abs: f64,
    /// Its root mean square.
    pub action_rms: f64,
    /// The largest action half-range (what `action_max_abs` compares to).
    pub action_half_range: f64,
    /// Largest `max |R_OTHER − R_BASE| / max |R_BASE|` over steps (relevance matrices,
    /// actions × components).
    pub relevance_max_rel: f64,
    /// The root mean square of that per-step ratio.
    pub relevance_rms_rel: f64,
    /// Share of (step, action) whose most relevant component is the same in both.
    pub top_component_same: f64,
}

/// `faults`: what the runtime prints about faults, on each blob's sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultsAgreement {
    /// BASE's sweep.
    pub base: String,
    /// OTHER's sweep.
    pub other: String,
    /// Faults in both.
    pub faults: usize,
    /// Kendall's τ of the predicted scores (`predicted.score`) over the faults.
    pub predicted_tau: f64,
    /// Share of faults whose predicted level is unchanged.
    pub predicted_levels_same: f64,
    /// Kendall's τ of the relevance severity scores.
    pub relevance_tau: f64,
    /// Share of faults whose relevance severity level is unchanged.
    pub relevance_levels_same: f64,
    /// Each changed level: `fault: BASE level → OTHER level (which)`.
    pub changed: Vec<String>,
}

/// `gnrel compare`'s `compare.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompareReport {
    /// [`SCHEMA`].
    pub schema: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The environment's gymnasium id.
    pub env: String,
    /// Episodes of each closed loop (and of BASE's recording).
    pub episodes: usize,
    /// Seed of the first (episode k: seed + k).
    pub seed: u64,
    /// The reference blob.
    pub base: Side,
    /// The blob compared with it.
    pub other: Side,
    /// `(OTHER − BASE) / |BASE|` of the mean returns.
    pub return_change: f64,
    /// The two on the same inputs.
    pub inputs: SameInputs,
    /// The two sweeps, when given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub faults: Option<FaultsAgreement>,
}

/// A blob and what identifies it in the report.
pub struct Blob<'p, 'b> {
    /// Parsed.
    pub policy: &'p HostPolicy<'b>,
    /// Its name, as given.
    pub name: String,
    /// Its bytes.
    pub bytes: &'p [u8],
}

fn side(b: &Blob<'_, '_>, robot: &Robot, episodes: usize, seed: u64) -> Result<Side, Error> {
    let env = FaultyEnv::nominal(Env::new(robot, seed)?);
    let outcomes = blob_episodes(b.policy, env, Engine::Runtime, episodes, seed)?;
    let returns: Vec<f64> = outcomes.iter().map(|o| o.0).collect();
    let successes: Vec<bool> = outcomes.iter().filter_map(|o| o.1).collect();
    Ok(Side {
        policy: b.name.clone(),
        sha256: gnrel_exporter::manifest::sha256_hex(b.bytes),
        weights: b.policy.weight_type(),
        bytes: b.bytes.len(),
        return_mean: mean(&returns),
        returns,
        success_rate: (!successes.is_empty()).then(|| successes.iter().filter(|&&s| s).count() as f64 / successes.len() as f64),
    })
}

/// The two on BASE's recorded observations.
fn same_inputs(
    base: &HostPolicy<'_>,
    other: &HostPolicy<'_>,
    robot: &Robot,
    (episodes, seed): (usize, u64),
    every: usize,
) -> Result<SameInputs, Error> {
    let mut env = FaultyEnv::nominal(Env::new(robot, seed)?);
    let mut recorded: Vec<Vec<f32>> = Vec::new();
    let mut record = OnStep(|_: usize, ctl: &mut HostRuntime<'_>, tr: &gnrel_models::rollout::Transition<'_>| -> Result<(), Error> {
        if tr.t.is_multiple_of(every) {
            recorded.push(ctl.obs_f32().to_vec());
        }
        Ok(())
    });
    run_episodes::<_, _, Error>(
        &mut env,
        &mut HostRuntime::new(base.clone()),
        fixed_seeds(seed, episodes),
        MAX_EPISODE_STEPS,
        &mut record,
    )?;
    let d = *base.dims();
    let (mut wb, mut wo) = (Box::new(HostWorkspace::new()), Box::new(HostWorkspace::new()));
    let (mut rw, mut rb, mut ro) =
        (Box::new(HostRelevanceWorkspace::new()), Box::new(HostRelevance::new()), Box::new(HostRelevance::new()));
    let runtime = Error::from;
    let (mut a_max, mut a_sq, mut r_max, mut r_sq, mut same, mut pairs) = (0.0f64, 0.0f64, 0.0f64, 0.0f64, 0usize, 0usize);
    for obs in &recorded {
        let ab: Vec<f32> = base.act(obs, &mut wb).map_err(runtime)?.to_vec();
        let ao = other.act(obs, &mut wo).map_err(runtime)?;
        for (x, y) in ab.iter().zip(ao) {
            let e = f64::from((x - y).abs());
            a_max = a_max.max(e);
            a_sq += e * e;
        }
        base.relevance_in(&wb, &mut rw, Rule::BlobEpsilon, &mut rb).map_err(runtime)?;
        other.relevance_in(&wo, &mut rw, Rule::BlobEpsilon, &mut ro).map_err(runtime)?;
        let (mut scale, mut diff) = (0.0f64, 0.0f64);
        for a in 0..d.actions {
            let top = |r: &HostRelevance| (0..d.components).max_by(|&i, &j| r.get(a, i).abs().total_cmp(&r.get(a, j).abs()));
            same += usize::from(top(&rb) == top(&ro));
            pairs += 1;
            for c in 0..d.components {
                scale = scale.max(f64::from(rb.get(a, c).abs()));
                diff = diff.max(f64::from((rb.get(a, c) - ro.get(a, c)).abs()));
            }
        }
        let rel = if scale > 0.0 { diff / scale } else { 0.0 };
        r_max = r_max.max(rel);
        r_sq += rel * rel;
    }
    let n = recorded.len().max(1) as f64;
    let half = base.actions().iter().map(|a| f64::from(a.ctrl[1] - a.ctrl[0]) / 2.0).fold(0.0, f64::max);
    Ok(SameInputs {
        steps: recorded.len(),
        every,
        action_max_abs: a_max,
        action_rms: (a_sq / (n * d.actions as f64)).sqrt(),
        action_half_range: half,
        relevance_max_rel: r_max,
        relevance_rms_rel: (r_sq / n).sqrt(),
        top_component_same: same as f64 / pairs.max(1) as f64,
    })
}

/// Compares two sweeps fault by fault (same robot, seeds and episodes; each the sweep of its
/// blob).
pub fn faults_agreement(base: &FaultsReport, base_name: &str, other: &FaultsReport, other_name: &str) -> Result<FaultsAgreement, Error> {
    if base.env != other.env || base.seed != other.seed || base.episodes != other.episodes {
        return Err(Error::BadInput(format!(
            "{base_name} ({}, seed {}, {} episodes) and {other_name} ({}, seed {}, {} episodes) are not sweeps of the same conditions",
            base.env, base.seed, base.episodes, other.env, other.seed, other.episodes
        )));
    }
    if base.shift != other.shift {
        return Err(Error::BadInput(format!("{base_name} and {other_name} were swept under different shifts")));
    }
    let mut pairs = Vec::new();
    for f in &base.faults {
        if let Some(g) = other.faults.iter().find(|g| g.fault == f.fault) {
            pairs.push((f, g));
        }
    }
    if pairs.len() < 2 || pairs.len() != base.faults.len() || pairs.len() != other.faults.len() {
        return Err(Error::BadInput(format!(
            "{base_name} and {other_name} do not sweep the same faults ({} and {}, {} in common)",
            base.faults.len(),
            other.faults.len(),
            pairs.len()
        )));
    }
    let pick =
        |f: &crate::faults::FaultRecord, relevance: bool| if relevance { f.relevance_severity.unwrap_or(f.predicted) } else { f.predicted };
    let mut changed = Vec::new();
    let mut side = |relevance: bool| {
        let (x, y): (Vec<f64>, Vec<f64>) = pairs.iter().map(|(f, g)| (pick(f, relevance).score, pick(g, relevance).score)).unzip();
        let mut same = 0;
        for (f, g) in &pairs {
            let (lf, lg) = (pick(f, relevance).level, pick(g, relevance).level);
            if lf == lg {
                same += 1;
            } else {
                let which = if relevance { "relevance severity" } else { "predicted" };
                changed.push(format!("{}: {} → {} ({which})", f.fault, lf.name(), lg.name()));
            }
        }
        (kendall(&x, &y), same as f64 / pairs.len() as f64)
    };
    let (predicted_tau, predicted_levels_same) = side(false);
    let (relevance_tau, relevance_levels_same) = side(true);
    Ok(FaultsAgreement {
        base: base_name.into(),
        other: other_name.into(),
        faults: pairs.len(),
        predicted_tau,
        predicted_levels_same,
        relevance_tau,
        relevance_levels_same,
        changed,
    })
}

/// Compares `other` with `base` (same robot: the caller checked both are of `robot`).
pub fn compare(
    base: &Blob<'_, '_>,
    other: &Blob<'_, '_>,
    robot: &Robot,
    (episodes, seed): (usize, u64),
    every: usize,
    faults: Option<FaultsAgreement>,
) -> Result<CompareReport, Error> {
    let (b, o) = (base.policy, other.policy);
    if b.dims() != o.dims() || b.robot() != o.robot() {
        return Err(Error::BadInput(format!("{} and {} are not policies of the same robot and network", base.name, other.name)));
    }
    if every == 0 {
        return Err(Error::BadInput("--every must be at least 1".into()));
    }
    let inputs = same_inputs(b, o, robot, (episodes, seed), every)?;
    let (sb, so) = (side(base, robot, episodes, seed)?, side(other, robot, episodes, seed)?);
    Ok(CompareReport {
        schema: SCHEMA.into(),
        schema_version: SCHEMA_VERSION,
        env: b.robot().into(),
        episodes,
        seed,
        return_change: (so.return_mean - sb.return_mean) / sb.return_mean.abs().max(f64::MIN_POSITIVE),
        base: sb,
        other: so,
        inputs,
        faults,
    })
}

impl CompareReport {
    /// The report as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }

    /// What `gnrel compare` prints.
    pub fn text(&self) -> String {
        let i = &self.inputs;
        let success = |s: &Side| s.success_rate.map_or(String::new(), |r| format!(" (success {:.0} %)", 100.0 * r));
        let mut t = format!(
            "{}: {} ({}, {} bytes) against {} ({}, {} bytes)\n\
             same inputs ({} observations of {}'s {} episodes, every {}): |Δaction| max {:.2e} (of a half-range {:.2}), RMS {:.2e}; \
             relevance max |ΔR| / max |R| {:.2e} (RMS {:.2e}); most relevant component the same for {:.1} % of (step, action)\n\
             closed loop over {} episodes from seed {}: {:.1}{} against {:.1}{} ({:+.2} %)\n",
            self.env,
            self.other.policy,
            self.other.weights.name(),
            self.other.bytes,
            self.base.policy,
            self.base.weights.name(),
            self.base.bytes,
            i.steps,
            self.base.policy,
            self.episodes,
            i.every,
            i.action_max_abs,
            i.action_half_range,
            i.action_rms,
            i.relevance_max_rel,
            i.relevance_rms_rel,
            100.0 * i.top_component_same,
            self.episodes,
            self.seed,
            self.other.return_mean,
            success(&self.other),
            self.base.return_mean,
            success(&self.base),
            100.0 * self.return_change,
        );
        if let Some(f) = &self.faults {
            t += &format!(
                "faults ({} in both sweeps): predicted τ {:.3}, levels unchanged {:.1} %; relevance severity τ {:.3}, levels unchanged {:.1} %\n",
                f.faults,
                f.predicted_tau,
                100.0 * f.predicted_levels_same,
                f.relevance_tau,
                100.0 * f.relevance_levels_same
            );
            for c in &f.changed {
                t += &format!("  changed: {c}\n");
            }
        }
        t
    }
}
