//! The baselines the runtime's detector is measured against, on the same steps and with the same
//! statistics — one CUSUM per hypothesis, `S ← max(0, S + Σ min(z², cap) − κ·dim)`, alarm at a
//! threshold of the same margin over the largest `S` of the same nominal episodes — so that only
//! the evidence differs:
//!
//! * `zscore`: each observation feature against its nominal level and spread (a sensor group per
//!   component; names sensors only);
//! * `action_change`: each command's change from the previous step against its nominal spread
//!   (names actuators only);
//! * `relevance`: each component's and each action's share of the step's relevance magnitude
//!   against its nominal mean and spread (names both).
use super::fit::FitPlan;
use super::{StepCall, shares};
use crate::Result;
use crate::faults::Conditions;
use gnrel_models::fault::Fault;
use gnrel_models::rollout::Moments;
use gnrel_runtime::host::{HostPolicy, HostRelevance};

/// One CUSUM per hypothesis.
#[derive(Clone, Debug)]
struct Bank {
    hyps: Vec<Fault>,
    dims: Vec<f64>,
    s: Vec<f64>,
    start: Vec<usize>,
    thr: Vec<f64>,
    alarmed: bool,
}

impl Bank {
    fn new(hyps: Vec<Fault>, dims: Vec<f64>) -> Self {
        let n = hyps.len();
        Bank { hyps, dims, s: vec![0.0; n], start: vec![0; n], thr: vec![1.0; n], alarmed: false }
    }
    fn reset(&mut self) {
        self.s.iter_mut().for_each(|s| *s = 0.0);
        self.alarmed = false;
    }
    /// One step of evidence `energy` (per hypothesis, capped already) at step `t`.
    fn update(&mut self, energy: &[f64], t: usize, kappa: f64) -> StepCall {
        for h in 0..self.s.len() {
            let was = self.s[h];
            let s = (was + energy[h] - kappa * self.dims[h]).max(0.0);
            if was == 0.0 && s > 0.0 {
                self.start[h] = t;
            }
            self.s[h] = s;
        }
        let mut order: Vec<usize> = (0..self.s.len()).filter(|&h| self.s[h] > 0.0).collect();
        order.sort_by(|&a, &b| (self.s[b] / self.thr[b]).total_cmp(&(self.s[a] / self.thr[a])).then(a.cmp(&b)));
        let score = |h: usize| self.s[h] / self.thr[h];
        if order.first().is_some_and(|&h| score(h) >= 1.0) {
            self.alarmed = true;
        }
        let (best, second) = (order.first().copied(), order.get(1).copied());
        let confidence = match (best, second) {
            (Some(b), Some(s)) => score(b) / (score(b) + score(s)),
            _ => 1.0,
        };
        StepCall {
            alarm: self.alarmed,
            changed: false,
            suspect: best.map(|h| self.hyps[h]),
            runner_up: second.map(|h| self.hyps[h]),
            mode: None,
            confidence: confidence as f32,
            onset: best.map_or(t, |h| self.start[h]),
            explained: 1.0,
            elevated: 0,
        }
    }
}

/// The three baselines, calibrated ([`Baselines::calibrate`]), and their state in an episode.
#[derive(Clone, Debug)]
pub struct Baselines {
    kappa: f64,
    cap: f64,
    components: usize,
    actions: usize,
    obs_component: Vec<usize>,
    level: Vec<f64>,
    spread: Vec<f64>,
    da_spread: Vec<f64>,
    share_mean: Vec<f64>,
    share_std: Vec<f64>,
    banks: [Bank; 3],
    prev_action: Option<Vec<f64>>,
    t: usize,
}

impl Baselines {
    /// Calibrated on `episodes` nominal episodes from seed `first` (the ones the runtime
    /// detector's thresholds were measured on: its profile's seed and episodes), with `plan`'s
    /// κ, cap and margin.
    pub fn calibrate(policy: &HostPolicy<'_>, conditions: &Conditions, first: u64, episodes: usize, plan: &FitPlan) -> Result<Self> {
        let d = *policy.dims();
        let (no, na, nc) = (d.obs, d.actions, d.components);
        let rec = super::record_nominal(policy, conditions, first, episodes.max(1))?;
        let (mut obs, mut da, mut sh) = (Moments::default(), Moments::default(), Moments::default());
        for (s, r) in rec.iter().enumerate() {
            obs.add(&r.obs.iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
            sh.add(&r.shares);
            if let Some(p) = s.checked_sub(1).map(|p| &rec[p]).filter(|p| p.episode == r.episode) {
                da.add(&r.action.iter().zip(&p.action).map(|(a, b)| f64::from(a - b)).collect::<Vec<_>>());
            }
        }
        let floor = |v: Vec<f64>| v.into_iter().map(|x| x.max(1e-9)).collect::<Vec<_>>();
        let obs_component: Vec<usize> = (0..no).map(|i| policy.obs_component(i).unwrap_or(0)).collect();
        let mut dims = vec![0.0; nc];
        for &c in &obs_component {
            dims[c] += 1.0;
        }
        let sensors: Vec<Fault> = (0..nc).map(Fault::Sensor).collect();
        let actuators: Vec<Fault> = (0..na).map(Fault::Actuator).collect();
        let mut b = Baselines {
            kappa: f64::from(plan.params.kappa),
            cap: f64::from(plan.params.cap),
            components: nc,
            actions: na,
            obs_component,
            level: obs.mean().to_vec(),
            spread: floor(obs.std()),
            da_spread: floor(da.std()),
            share_mean: sh.mean().to_vec(),
            share_std: floor(sh.std()),
            banks: [
                Bank::new(sensors.clone(), dims),
                Bank::new(actuators.clone(), vec![1.0; na]),
                Bank::new(sensors.into_iter().chain(actuators).collect(), vec![1.0; nc + na]),
            ],
            prev_action: None,
            t: 0,
        };
        // Thresholds: the largest CUSUM of each hypothesis over the same steps, times the margin.
        let mut max: Vec<Vec<f64>> = b.banks.iter().map(|k| vec![0.0; k.s.len()]).collect();
        for (s, r) in rec.iter().enumerate() {
            if s == 0 || rec[s - 1].episode != r.episode {
                b.reset();
            }
            b.evidence_step(&r.obs, &r.action, &r.shares);
            for (m, bank) in max.iter_mut().zip(&b.banks) {
                for (x, s) in m.iter_mut().zip(&bank.s) {
                    *x = x.max(*s);
                }
            }
        }
        for (bank, m) in b.banks.iter_mut().zip(max) {
            bank.thr = m.into_iter().map(|x| plan.margin * x.max(b.cap)).collect();
        }
        b.reset();
        Ok(b)
    }

    fn evidence_step(&mut self, obs: &[f32], action: &[f32], shares: &[f64]) -> [StepCall; 3] {
        let (cap, t) = (self.cap, self.t);
        self.t += 1;
        let mut e_obs = vec![0.0; self.components];
        for (i, &x) in obs.iter().enumerate() {
            let z = (f64::from(x) - self.level[i]) / self.spread[i];
            e_obs[self.obs_component[i]] += (z * z).min(cap);
        }
        let a: Vec<f64> = action.iter().map(|&x| f64::from(x)).collect();
        // The first step of an episode has no change: its evidence is the nominal expectation.
        let e_act: Vec<f64> = match &self.prev_action {
            Some(p) => a.iter().zip(p).zip(&self.da_spread).map(|((x, y), s)| ((x - y) / s).powi(2).min(cap)).collect(),
            None => vec![self.kappa; self.actions],
        };
        self.prev_action = Some(a);
        let e_rel: Vec<f64> =
            shares.iter().zip(&self.share_mean).zip(&self.share_std).map(|((x, m), s)| ((x - m) / s).powi(2).min(cap)).collect();
        let k = self.kappa;
        [self.banks[0].update(&e_obs, t, k), self.banks[1].update(&e_act, t, k), self.banks[2].update(&e_rel, t, k)]
    }

    /// One step: the observation and command the runtime had, and its relevance.
    pub fn step(&mut self, obs: &[f32], action: &[f32], relevance: &HostRelevance) -> [StepCall; 3] {
        let s = shares(relevance, self.components, self.actions);
        self.evidence_step(obs, action, &s)
    }

    /// Re-arms baseline `k` after a false alarm.
    pub fn rearm(&mut self, k: usize) {
        if let Some(b) = self.banks.get_mut(k) {
            b.reset();
        }
    }

    /// A new episode.
    pub fn reset(&mut self) {
        self.banks.iter_mut().for_each(Bank::reset);
        self.prev_action = None;
        self.t = 0;
    }
}
