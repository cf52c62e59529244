//! Soft Actor-Critic (Haarnoja et al. 2018, with the automatic temperature of the 2018
//! follow-up), in the form of CleanRL's `sac_continuous_action.py` and Stable-Baselines3:
//! twin Q critics with Polyak-averaged targets, a tanh-squashed Gaussian actor with bounded
//! log-std, and α tuned towards the target entropy −|A|.
//!
//! One [`Sac::update`] is: critic step on the soft Bellman target, actor step through the
//! (just updated) critics by the reparameterisation trick, temperature step, Polyak averaging.
//! Every gradient is written out by hand below and checked end to end against central finite
//! differences in `trainer/tests/gradients.rs`.
use crate::gn::{Gn, GnCache};
use crate::nn::{Adam, Mlp, MlpCache};
use crate::replay::Batch;
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Bounds of the actor's log σ (CleanRL's): `log σ = min + (max − min)·(tanh(raw) + 1)/2`.
pub const LOG_STD_MIN: f32 = -5.0;
/// See [`LOG_STD_MIN`].
pub const LOG_STD_MAX: f32 = 2.0;
/// Added inside the log of the tanh Jacobian (CleanRL's and SB3's 1e-6).
const JACOBIAN_EPS: f32 = 1e-6;
const HALF_LN_2PI: f32 = 0.918_938_5;

/// A network: the graph network or an MLP.
// Built once per run; the variants' size difference costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Net {
    /// Graph network (heads concatenated into the output row).
    Gn(Gn),
    /// Multi-layer perceptron.
    Mlp(Mlp),
}

/// A forward pass's activations, for either kind of [`Net`].
#[derive(Clone, Debug, Default)]
pub struct NetCache {
    gn: GnCache,
    mlp: MlpCache,
    /// Output rows, `b × output`.
    pub out: Vec<f32>,
    heads: Vec<Vec<f32>>,
}

impl Net {
    /// Parameter count.
    pub fn params(&self) -> usize {
        match self {
            Net::Gn(g) => g.params(),
            Net::Mlp(m) => m.params(),
        }
    }
    /// Input width.
    pub fn input(&self) -> usize {
        match self {
            Net::Gn(g) => g.input(),
            Net::Mlp(m) => m.input(),
        }
    }
    /// Output width.
    pub fn output(&self) -> usize {
        match self {
            Net::Gn(g) => g.output(),
            Net::Mlp(m) => m.output(),
        }
    }
    /// Freshly initialised parameters (PyTorch's `nn.Linear` default per layer).
    pub fn init(&self, rng: &mut impl Rng) -> Vec<f32> {
        let mut p = vec![0.0; self.params()];
        let layers = match self {
            Net::Gn(g) => &g.layers,
            Net::Mlp(m) => &m.layers,
        };
        for l in layers {
            l.init(&mut p, rng);
        }
        p
    }
    /// Rebuilds derived tables after deserialising.
    pub fn rebuild(&mut self) {
        if let Net::Gn(g) = self {
            g.build_groups();
        }
    }

    /// Forward pass of `b` rows; output in `c.out`.
    pub fn forward(&self, p: &[f32], x: &[f32], b: usize, c: &mut NetCache) {
        match self {
            Net::Mlp(m) => {
                m.forward(p, x, b, &mut c.mlp);
                c.out.clear();
                c.out.extend_from_slice(c.mlp.output());
            }
            Net::Gn(g) => {
                g.forward(p, x, b, &mut c.gn);
                let o = g.output();
                c.out.resize(b * o, 0.0);
                let mut col = 0;
                for (h, &hw) in g.spec.heads.iter().enumerate() {
                    for r in 0..b {
                        c.out[r * o + col..r * o + col + hw].copy_from_slice(&c.gn.out[h][r * hw..(r + 1) * hw]);
                    }
                    col += hw;
                }
            }
        }
    }

    /// Backward pass of the last forward on `c` from `dout` (`b × output`).
    pub fn backward(&self, p: &[f32], c: &mut NetCache, dout: &[f32], grads: Option<&mut [f32]>, dx: Option<&mut Vec<f32>>) {
        self.backward_split(p, c, dout, grads, dx, false);
    }

    /// [`Net::backward`]; a GN computes its parameter gradients on a second thread when
    /// `split`, bit-identically ([`Gn::backward_split`]).
    pub fn backward_split(
        &self,
        p: &[f32],
        c: &mut NetCache,
        dout: &[f32],
        grads: Option<&mut [f32]>,
        dx: Option<&mut Vec<f32>>,
        split: bool,
    ) {
        match self {
            Net::Mlp(m) => m.backward(p, &mut c.mlp, dout, grads, dx),
            Net::Gn(g) => {
                let o = g.output();
                let b = dout.len() / o.max(1);
                c.heads.resize_with(g.spec.heads.len(), Vec::new);
                let mut col = 0;
                for (h, &hw) in g.spec.heads.iter().enumerate() {
                    let d = &mut c.heads[h];
                    d.clear();
                    d.extend((0..b).flat_map(|r| dout[r * o + col..r * o + col + hw].iter().copied()));
                    col += hw;
                }
                let heads: Vec<&[f32]> = c.heads.iter().map(Vec::as_slice).collect();
                g.backward_split(p, &mut c.gn, &heads, grads, dx, split);
            }
        }
    }
}

/// SAC's hyper-parameters (defaults: CleanRL / Stable-Baselines3).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SacConfig {
    /// Discount γ.
    pub gamma: f32,
    /// Polyak coefficient τ of the target critics.
    pub tau: f32,
    /// Minibatch size.
    pub batch: usize,
    /// Actor learning rate.
    pub actor_lr: f32,
    /// Critic learning rate.
    pub critic_lr: f32,
    /// Temperature learning rate.
    pub alpha_lr: f32,
    /// Initial temperature α.
    pub alpha: f32,
    /// Tune α towards the target entropy (otherwise α stays fixed).
    pub autotune: bool,
    /// Target entropy; `None` means −|A|.
    pub target_entropy: Option<f32>,
}

impl Default for SacConfig {
    fn default() -> Self {
        SacConfig {
            gamma: 0.99,
            tau: 0.005,
            batch: 256,
            actor_lr: 3e-4,
            critic_lr: 3e-4,
            alpha_lr: 3e-4,
            alpha: 1.0,
            autotune: true,
            target_entropy: None,
        }
    }
}

/// The losses and values of one update (means over the minibatch).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Losses {
    /// Mean squared Bellman error of critic 1.
    pub qf1: f32,
    /// Same for critic 2.
    pub qf2: f32,
    /// Mean Q₁(s, a) over the minibatch.
    pub qf1_values: f32,
    /// Mean Q₂(s, a).
    pub qf2_values: f32,
    /// Actor loss `E[α log π − min Q]`.
    pub actor: f32,
    /// Temperature α used in this update.
    pub alpha: f32,
    /// Temperature loss.
    pub alpha_loss: f32,
    /// Mean log π of the fresh actions (−entropy estimate).
    pub log_pi: f32,
}

/// A sampled squashed-Gaussian action batch with what its backward pass needs.
#[derive(Clone, Debug, Default)]
pub struct Sampled {
    /// Scaled actions, `b × A`.
    pub action: Vec<f32>,
    /// `log π(a|s)` per row.
    pub log_pi: Vec<f32>,
    /// `tanh(μ + σε)`.
    y: Vec<f32>,
    /// Noise ε.
    eps: Vec<f32>,
    /// σ.
    sigma: Vec<f32>,
    /// `tanh(raw log-std)`.
    t_ls: Vec<f32>,
}

/// The SAC learner: actor, twin critics and targets, temperature, optimisers.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Sac {
    /// Hyper-parameters.
    pub cfg: SacConfig,
    /// Actor network (output `[μ | raw log-std]`).
    pub actor: Net,
    /// Critic network (both critics share it; output Q).
    pub critic: Net,
    /// Actor parameters.
    pub actor_p: Vec<f32>,
    /// Critic parameters.
    pub q_p: [Vec<f32>; 2],
    /// Target critic parameters.
    pub q_target: [Vec<f32>; 2],
    /// log α.
    pub log_alpha: f32,
    opt_actor: Adam,
    opt_q: [Adam; 2],
    opt_alpha: Adam,
    /// Centre of each action's control range.
    pub centre: Vec<f32>,
    /// Half width of each action's control range.
    pub half: Vec<f32>,
    /// Gradient updates done.
    pub updates: u64,
    #[serde(skip)]
    s: Scratch,
    /// Run an update on two threads: the two critics' passes side by side, the actor's two
    /// forward passes side by side, the actor's backward chain beside its parameter gradients
    /// (results are bit-identical either way: each piece of work is its own, writes only its
    /// own outputs, and they are combined in a fixed order).
    #[serde(skip)]
    parallel: bool,
}

/// One critic's scratch: its forward cache, output gradient, parameter and input gradients.
#[derive(Clone, Debug, Default)]
struct CriticScratch {
    cache: NetCache,
    dq: Vec<f32>,
    grads: Vec<f32>,
    dx: Vec<f32>,
}

#[derive(Clone, Debug, Default)]
struct Scratch {
    /// The actor's pass on the observations (kept for its backward pass).
    actor: NetCache,
    /// The actor's pass on the next observations (for the soft target).
    next: NetCache,
    q: [CriticScratch; 2],
    qin: Vec<f32>,
    target: Vec<f32>,
    dact: Vec<f32>,
    dout: Vec<f32>,
    grads: Vec<f32>,
    sampled: Sampled,
}

/// `f(0, a)` and `f(1, b)`: on two threads when `parallel` (joined before returning), else
/// one after the other. The work of each call must depend only on its own arguments, so that
/// the outcome does not depend on the thread timing.
fn both<T: Send>(parallel: bool, [a, b]: [T; 2], f: impl Fn(usize, T) + Sync) {
    if parallel {
        std::thread::scope(|scope| {
            let f = &f;
            scope.spawn(move || f(1, b));
            f(0, a);
        });
    } else {
        f(0, a);
        f(1, b);
    }
}

impl Sac {
    /// Whether the optimisers keep moments of exactly the parameters they update.
    pub fn optimisers_fit(&self) -> bool {
        self.opt_actor.len() == self.actor_p.len()
            && self.opt_q.iter().zip(&self.q_p).all(|(o, p)| o.len() == p.len())
            && self.opt_alpha.len() == 1
    }

    /// A fresh learner; `ctrl` is each action's control range.
    pub fn new(cfg: SacConfig, actor: Net, critic: Net, ctrl: &[[f32; 2]], rng: &mut impl Rng) -> Self {
        let actor_p = actor.init(rng);
        let q_p = [critic.init(rng), critic.init(rng)];
        let q_target = q_p.clone();
        let opt_actor = Adam::new(actor_p.len(), cfg.actor_lr);
        let opt_q = [Adam::new(q_p[0].len(), cfg.critic_lr), Adam::new(q_p[1].len(), cfg.critic_lr)];
        let opt_alpha = Adam::new(1, cfg.alpha_lr);
        Sac {
            log_alpha: cfg.alpha.ln(),
            cfg,
            actor,
            critic,
            actor_p,
            q_p,
            q_target,
            opt_actor,
            opt_q,
            opt_alpha,
            centre: ctrl.iter().map(|[lo, hi]| 0.5 * (lo + hi)).collect(),
            half: ctrl.iter().map(|[lo, hi]| 0.5 * (hi - lo)).collect(),
            updates: 0,
            s: Scratch::default(),
            parallel: false,
        }
    }

    /// Rebuilds derived tables after deserialising.
    pub fn rebuild(&mut self) {
        self.actor.rebuild();
        self.critic.rebuild();
    }

    /// Runs each update on `threads` threads (1 or 2; more are not used). The updates are
    /// bit-identical whatever the setting; it is not saved with the learner.
    pub fn set_threads(&mut self, threads: usize) {
        self.parallel = threads >= 2;
    }

    /// Threads an update uses (1 or 2).
    pub fn threads(&self) -> usize {
        if self.parallel { 2 } else { 1 }
    }

    /// Action dimension.
    pub fn actions(&self) -> usize {
        self.centre.len()
    }
    /// Target entropy (−|A| by default).
    pub fn target_entropy(&self) -> f32 {
        self.cfg.target_entropy.unwrap_or(-(self.actions() as f32))
    }
    /// α.
    pub fn alpha(&self) -> f32 {
        self.log_alpha.exp()
    }

    /// The deterministic action `centre + half·tanh(μ)` for one observation.
    pub fn act_deterministic(&mut self, obs: &[f32]) -> Vec<f32> {
        self.actor.forward(&self.actor_p, obs, 1, &mut self.s.actor);
        (0..self.actions()).map(|j| self.centre[j] + self.half[j] * self.s.actor.out[j].tanh()).collect()
    }

    /// The actor's heads for one observation: (μ, raw log-std head), before squashing.
    pub fn actor_heads(&mut self, obs: &[f32]) -> (Vec<f32>, Vec<f32>) {
        self.actor.forward(&self.actor_p, obs, 1, &mut self.s.actor);
        let a = self.actions();
        (self.s.actor.out[..a].to_vec(), self.s.actor.out[a..2 * a].to_vec())
    }

    /// SAC's value estimate `min(Q₁, Q₂)(s, a)` for `b` rows of observations and actions (the
    /// actions in control units, as the critics were trained on them).
    pub fn q_min(&mut self, obs: &[f32], act: &[f32], b: usize) -> Vec<f32> {
        let s = &mut self.s;
        concat_rows(obs, obs.len() / b.max(1), act, act.len() / b.max(1), b, &mut s.qin);
        let [q0, q1] = &mut s.q;
        self.critic.forward(&self.q_p[0], &s.qin, b, &mut q0.cache);
        self.critic.forward(&self.q_p[1], &s.qin, b, &mut q1.cache);
        q0.cache.out.iter().zip(&q1.cache.out).map(|(x, y)| x.min(*y)).collect()
    }

    /// A stochastic action for one observation.
    pub fn act_stochastic(&mut self, obs: &[f32], rng: &mut impl Rng) -> Vec<f32> {
        self.actor.forward(&self.actor_p, obs, 1, &mut self.s.actor);
        let mut s = std::mem::take(&mut self.s.sampled);
        sample(&self.s.actor.out, 1, &self.centre, &self.half, rng, &mut s);
        let a = s.action.clone();
        self.s.sampled = s;
        a
    }

    /// The soft Bellman target `y = r + γ(1 − terminated)(min Q̄(s', a') − α log π(a'|s'))`,
    /// `a' ~ π(s')`, into the scratch (truncated transitions are stored with terminated = 0,
    /// so they bootstrap).
    fn soft_target(&mut self, batch: &Batch, rng: &mut impl Rng) {
        self.actor.forward(&self.actor_p, &batch.next_obs, batch.len, &mut self.s.next);
        self.soft_target_from_forward(batch, rng);
    }

    /// [`Sac::soft_target`] after the actor's pass on `batch.next_obs` is in `s.next`.
    fn soft_target_from_forward(&mut self, batch: &Batch, rng: &mut impl Rng) {
        let b = batch.len;
        let (od, ad) = (batch.obs_dim, batch.act_dim);
        let (alpha, gamma) = (self.alpha(), self.cfg.gamma);
        let s = &mut self.s;
        sample(&s.next.out, b, &self.centre, &self.half, rng, &mut s.sampled);
        concat_rows(&batch.next_obs, od, &s.sampled.action, ad, b, &mut s.qin);
        let [q0, q1] = &mut s.q;
        let (critic, qin) = (&self.critic, &s.qin);
        both(self.parallel, [(&self.q_target[0], q0), (&self.q_target[1], q1)], |_, (p, q)| critic.forward(p, qin, b, &mut q.cache));
        s.target.clear();
        s.target.extend((0..b).map(|r| {
            let min_q = s.q[0].cache.out[r].min(s.q[1].cache.out[r]) - alpha * s.sampled.log_pi[r];
            batch.rew[r] + gamma * (1.0 - batch.term[r]) * min_q
        }));
    }

    /// Critic `i`'s loss `mean (Q_i(s, a) − y)²` against the `target`, for the critic inputs
    /// `qin` (`b` rows), its gradient left in `q.grads`; returns (loss, mean Q).
    fn critic_grad(critic: &Net, params: &[f32], qin: &[f32], target: &[f32], b: usize, q: &mut CriticScratch) -> (f32, f32) {
        critic.forward(params, qin, b, &mut q.cache);
        let out = &q.cache.out;
        let (mut loss, mut mean) = (0.0f64, 0.0f64);
        q.dq.clear();
        for r in 0..b {
            let e = out[r] - target[r];
            loss += f64::from(e) * f64::from(e);
            mean += f64::from(out[r]);
            q.dq.push(2.0 * e / b as f32);
        }
        q.grads.clear();
        q.grads.resize(params.len(), 0.0);
        critic.backward(params, &mut q.cache, &q.dq, Some(&mut q.grads), None);
        ((loss / b as f64) as f32, (mean / b as f64) as f32)
    }

    /// Both critics' losses and gradients on `batch` against the scratch target, and (when
    /// `step`) their Adam steps and the Polyak averaging of their targets (the critics do not
    /// change again in the update, and the targets are next read by the next update's soft
    /// target); returns (loss, mean Q) per critic.
    fn critics_step(&mut self, batch: &Batch, step: bool) -> [(f32, f32); 2] {
        let b = batch.len;
        let s = &mut self.s;
        concat_rows(&batch.obs, batch.obs_dim, &batch.act, batch.act_dim, b, &mut s.qin);
        let mut out = [(0.0, 0.0); 2];
        let [q0, q1] = &mut s.q;
        let [p0, p1] = &mut self.q_p;
        let [t0, t1] = &mut self.q_target;
        let [o0, o1] = &mut self.opt_q;
        let [r0, r1] = &mut out;
        let (critic, qin, target, tau) = (&self.critic, &s.qin, &s.target, self.cfg.tau);
        both(self.parallel, [(p0, t0, o0, q0, r0), (p1, t1, o1, q1, r1)], |_, (p, t, opt, q, r)| {
            *r = Self::critic_grad(critic, p, qin, target, b, q);
            if step {
                opt.step(p, &q.grads);
                for (t, p) in t.iter_mut().zip(p.iter()) {
                    *t += tau * (p - *t);
                }
            }
        });
        out
    }

    /// The actor loss `mean(α log π(ã|s) − min_i Q_i(s, ã))`, `ã = centre + half·tanh(μ + σε)`
    /// with fresh ε from `rng`, and its gradient (left in the scratch); returns the loss (f64
    /// accumulation) and the mean log π.
    fn actor_grad(&mut self, obs: &[f32], b: usize, rng: &mut impl Rng) -> (f64, f32) {
        self.actor.forward(&self.actor_p, obs, b, &mut self.s.actor);
        self.actor_grad_from_forward(obs, b, rng)
    }

    /// [`Sac::actor_grad`] after the actor's pass on `obs` is in `s.actor`.
    fn actor_grad_from_forward(&mut self, obs: &[f32], b: usize, rng: &mut impl Rng) -> (f64, f32) {
        let (od, ad) = (obs.len() / b.max(1), self.actions());
        let alpha = self.alpha();
        let s = &mut self.s;
        sample(&s.actor.out, b, &self.centre, &self.half, rng, &mut s.sampled);
        concat_rows(obs, od, &s.sampled.action, ad, b, &mut s.qin);
        let (critic, qin) = (&self.critic, &s.qin);
        let [p0, p1] = &self.q_p;
        {
            let [q0, q1] = &mut s.q;
            both(self.parallel, [(&p0[..], q0), (&p1[..], q1)], |_, (p, q)| critic.forward(p, qin, b, &mut q.cache));
        }
        // ∂L/∂ã through the smaller critic of each row (input gradient only).
        let chosen: Vec<usize> = (0..b).map(|r| usize::from(s.q[1].cache.out[r] < s.q[0].cache.out[r])).collect();
        let mut loss = 0.0f64;
        for r in 0..b {
            loss += f64::from(alpha) * f64::from(s.sampled.log_pi[r]) - f64::from(s.q[chosen[r]].cache.out[r]);
        }
        {
            let [q0, q1] = &mut s.q;
            let chosen = &chosen;
            both(self.parallel, [(&p0[..], q0), (&p1[..], q1)], |i, (p, q)| {
                q.dq.clear();
                q.dq.extend((0..b).map(|r| if chosen[r] == i { -1.0 / b as f32 } else { 0.0 }));
                critic.backward(p, &mut q.cache, &q.dq, None, Some(&mut q.dx));
            });
        }
        // Summed in a fixed order (critic 0, then 1), whatever ran where.
        s.dact.clear();
        s.dact.resize(b * ad, 0.0);
        for q in &s.q {
            for r in 0..b {
                for j in 0..ad {
                    s.dact[r * ad + j] += q.dx[r * (od + ad) + od + j];
                }
            }
        }
        // Through the squashing and the log-prob (ε fixed):
        //   log π = Σ_j −ε_j²/2 − log σ_j − ½log 2π − log(half_j(1 − y_j²) + 1e-6),  y = tanh(x),
        //   x = μ + σε,  log σ = min + (max − min)(tanh(raw) + 1)/2.
        let sm = &s.sampled;
        s.dout.clear();
        s.dout.resize(b * 2 * ad, 0.0);
        let inv_b = 1.0 / b as f32;
        for r in 0..b {
            for j in 0..ad {
                let k = r * ad + j;
                let (y, h) = (sm.y[k], self.half[j]);
                let dy_dx = 1.0 - y * y;
                // ∂(−log(h(1 − y²) + 1e-6))/∂x = 2hy(1 − y²)/(h(1 − y²) + 1e-6).
                let djac = 2.0 * h * y * dy_dx / (h * dy_dx + JACOBIAN_EPS);
                let dx = alpha * inv_b * djac + s.dact[k] * h * dy_dx;
                let dlog_sigma = dx * sm.sigma[k] * sm.eps[k] - alpha * inv_b;
                s.dout[r * 2 * ad + j] = dx;
                s.dout[r * 2 * ad + ad + j] = dlog_sigma * 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (1.0 - sm.t_ls[k] * sm.t_ls[k]);
            }
        }
        s.grads.clear();
        s.grads.resize(self.actor_p.len(), 0.0);
        self.actor.backward_split(&self.actor_p, &mut s.actor, &s.dout, Some(&mut s.grads), None, self.parallel);
        let mean_log_pi = (sm.log_pi.iter().map(|&l| f64::from(l)).sum::<f64>() / b as f64) as f32;
        (loss / b as f64, mean_log_pi)
    }

    /// For gradient checks: critic `i`'s loss against the soft target of `batch` (noise from
    /// `rng`) and its gradient with respect to `q_p[i]`.
    pub fn critic_loss_and_grad(&mut self, i: usize, batch: &Batch, rng: &mut impl Rng) -> (f64, Vec<f32>) {
        self.soft_target(batch, rng);
        let losses = self.critics_step(batch, false);
        (f64::from(losses[i].0), self.s.q[i].grads.clone())
    }

    /// For gradient checks: the actor loss on `b` observations (noise from `rng`) and its
    /// gradient with respect to `actor_p`.
    pub fn actor_loss_and_grad(&mut self, obs: &[f32], b: usize, rng: &mut impl Rng) -> (f64, Vec<f32>) {
        let (loss, _) = self.actor_grad(obs, b, rng);
        (loss, self.s.grads.clone())
    }

    /// One SAC update on `batch`: critic step, Polyak averaging, actor step, temperature step;
    /// `rng` draws the reparameterisation noise.
    pub fn update(&mut self, batch: &Batch, rng: &mut impl Rng) -> Losses {
        self.update_parts(batch, rng, true)
    }

    /// [`Sac::update`], with the actor and temperature steps only when `actor` (a critic
    /// warm-up step otherwise: the actor's loss is still computed and reported).
    pub fn update_parts(&mut self, batch: &Batch, rng: &mut impl Rng, actor: bool) -> Losses {
        let mut losses = Losses { alpha: self.alpha(), ..Losses::default() };
        // The actor is the same for both of its passes (it steps last), so they run side by
        // side; the noise is still drawn in the same order (next observations first).
        let s = &mut self.s;
        let (net, p, b) = (&self.actor, &self.actor_p, batch.len);
        both(self.parallel, [(&batch.next_obs, &mut s.next), (&batch.obs, &mut s.actor)], |_, (x, c)| net.forward(p, x, b, c));
        self.soft_target_from_forward(batch, rng);
        [(losses.qf1, losses.qf1_values), (losses.qf2, losses.qf2_values)] = self.critics_step(batch, true);
        let (actor_loss, mean_log_pi) = self.actor_grad_from_forward(&batch.obs, batch.len, rng);
        if actor {
            self.opt_actor.step(&mut self.actor_p, &self.s.grads);
        }
        losses.actor = actor_loss as f32;
        losses.log_pi = mean_log_pi;

        // Temperature: L(log α) = −log α · (mean log π + target entropy) (SB3's form); its
        // gradient pushes the policy's entropy towards the target.
        let target = self.target_entropy();
        losses.alpha_loss = -self.log_alpha * (mean_log_pi + target);
        if self.cfg.autotune && actor {
            let mut la = [self.log_alpha];
            self.opt_alpha.step(&mut la, &[-(mean_log_pi + target)]);
            self.log_alpha = la[0];
        }

        self.updates += 1;
        losses
    }
}

/// Draws `a = centre + half·tanh(μ + σε)` and its log-probability for `b` actor output rows.
pub fn sample(out: &[f32], b: usize, centre: &[f32], half: &[f32], rng: &mut impl Rng, s: &mut Sampled) {
    let ad = centre.len();
    for v in [&mut s.action, &mut s.y, &mut s.eps, &mut s.sigma, &mut s.t_ls] {
        v.clear();
    }
    s.log_pi.clear();
    for r in 0..b {
        let row = &out[r * 2 * ad..(r + 1) * 2 * ad];
        let mut lp = 0.0f32;
        for j in 0..ad {
            let t_ls = row[ad + j].tanh();
            let log_sigma = LOG_STD_MIN + 0.5 * (LOG_STD_MAX - LOG_STD_MIN) * (t_ls + 1.0);
            let sigma = log_sigma.exp();
            let e: f32 = rng.sample(StandardNormal);
            let y = (row[j] + sigma * e).tanh();
            // The tanh change of variables (SAC paper, appendix C), with the action scale.
            lp += -0.5 * e * e - log_sigma - HALF_LN_2PI - (half[j] * (1.0 - y * y) + JACOBIAN_EPS).ln();
            s.action.push(centre[j] + half[j] * y);
            s.y.push(y);
            s.eps.push(e);
            s.sigma.push(sigma);
            s.t_ls.push(t_ls);
        }
        s.log_pi.push(lp);
    }
}

/// Rows `[x_r | y_r]`.
fn concat_rows(x: &[f32], xd: usize, y: &[f32], yd: usize, b: usize, out: &mut Vec<f32>) {
    out.clear();
    for r in 0..b {
        out.extend_from_slice(&x[r * xd..(r + 1) * xd]);
        out.extend_from_slice(&y[r * yd..(r + 1) * yd]);
    }
}
