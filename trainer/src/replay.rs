//! The replay buffer: a fixed-capacity ring of transitions, sampled uniformly.
use rand::Rng;
use serde::{Deserialize, Serialize};

/// Transitions `(s, a, r, s', terminated)` in a ring of fixed capacity (f32 storage).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Replay {
    capacity: usize,
    obs_dim: usize,
    act_dim: usize,
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    act: Vec<f32>,
    rew: Vec<f32>,
    term: Vec<f32>,
    pos: usize,
    len: usize,
}

/// A sampled minibatch, row-major.
#[derive(Clone, Debug, Default)]
pub struct Batch {
    /// Rows.
    pub len: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub act_dim: usize,
    /// `len × obs_dim`.
    pub obs: Vec<f32>,
    /// `len × act_dim`.
    pub act: Vec<f32>,
    /// Rewards.
    pub rew: Vec<f32>,
    /// `len × obs_dim`.
    pub next_obs: Vec<f32>,
    /// 1 where the episode *terminated* (no bootstrap); 0 otherwise, truncation included.
    pub term: Vec<f32>,
}

impl Replay {
    /// An empty buffer (storage is allocated as it fills).
    pub fn new(capacity: usize, obs_dim: usize, act_dim: usize) -> Self {
        Replay {
            capacity: capacity.max(1),
            obs_dim,
            act_dim,
            obs: Vec::new(),
            next_obs: Vec::new(),
            act: Vec::new(),
            rew: Vec::new(),
            term: Vec::new(),
            pos: 0,
            len: 0,
        }
    }
    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.len
    }
    /// Whether the ring's storage is what its sizes say (`len` rows of `obs_dim` / `act_dim`
    /// stored, at most `capacity`, the position the next free row while filling and within
    /// the ring once full): a decoded buffer is checked with this.
    pub fn is_consistent(&self, obs_dim: usize, act_dim: usize) -> bool {
        let n = self.len;
        let rows = |v: &Vec<f32>, w: usize| Some(v.len()) == n.checked_mul(w);
        self.obs_dim == obs_dim
            && self.act_dim == act_dim
            && self.capacity >= 1
            && n <= self.capacity
            && rows(&self.obs, obs_dim)
            && rows(&self.next_obs, obs_dim)
            && rows(&self.act, act_dim)
            && rows(&self.rew, 1)
            && rows(&self.term, 1)
            && self.pos < self.capacity
            && (n == self.capacity || self.pos == n)
    }
    /// True when no transition is stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Capacity.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Adds one transition, overwriting the oldest once full.
    pub fn push(&mut self, obs: &[f32], act: &[f32], rew: f32, next_obs: &[f32], terminated: bool) {
        let (od, ad, p) = (self.obs_dim, self.act_dim, self.pos);
        if self.len < self.capacity && p == self.rew.len() {
            self.obs.extend_from_slice(obs);
            self.next_obs.extend_from_slice(next_obs);
            self.act.extend_from_slice(act);
            self.rew.push(rew);
            self.term.push(f32::from(u8::from(terminated)));
        } else {
            self.obs[p * od..(p + 1) * od].copy_from_slice(obs);
            self.next_obs[p * od..(p + 1) * od].copy_from_slice(next_obs);
            self.act[p * ad..(p + 1) * ad].copy_from_slice(act);
            self.rew[p] = rew;
            self.term[p] = f32::from(u8::from(terminated));
        }
        self.pos = (p + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// Samples `n` transitions uniformly with replacement into `out`.
    pub fn sample(&self, n: usize, rng: &mut impl Rng, out: &mut Batch) {
        let (od, ad) = (self.obs_dim, self.act_dim);
        out.len = n;
        out.obs_dim = od;
        out.act_dim = ad;
        for v in [&mut out.obs, &mut out.act, &mut out.rew, &mut out.next_obs, &mut out.term] {
            v.clear();
        }
        for _ in 0..n {
            let i = rng.random_range(0..self.len.max(1));
            out.obs.extend_from_slice(&self.obs[i * od..(i + 1) * od]);
            out.next_obs.extend_from_slice(&self.next_obs[i * od..(i + 1) * od]);
            out.act.extend_from_slice(&self.act[i * ad..(i + 1) * ad]);
            out.rew.push(self.rew[i]);
            out.term.push(self.term[i]);
        }
    }
}
