//! A trained run's critics as a fault-cost predictor (`gnrel faults --critic CHECKPOINT`).
//!
//! SAC's critics estimate Q(s, a), the discounted return of taking action `a` in state `s` and
//! following the policy afterwards. A fault changes the action the robot applies: a blocked
//! actuator applies 0 in its element, an occluded sensor makes the policy act on a blinded
//! observation. `Q(s, a) − Q(s, a_fault)` on the nominal run's states is then the critics'
//! estimate of the value the fault loses at that step — learnt from the robot's returns, so it
//! carries what the actor's relevance cannot: how much the motion depends on a joint's work.
//! It is a one-step deviation (the critics assume the policy acts unfaulted afterwards), and the
//! critics are the training run's, not part of the blob: a host-side predictor, measured beside
//! the runtime's severity. Two scores, both from [`evaluate`]: per fault, the loss of the action
//! the fault leaves in its own mode (`critic_value_loss_in_mode`), and per component, that of
//! its blocked / occluded fault (`critic_value_loss`, taken × the mode weight like every
//! component score).
use super::predictors::Scores;
use super::steps::Steps;
use crate::Result;
use gnrel_models::RobotGraph;
use gnrel_models::fault::{Fault, Injection, faulted_command, faulted_feature};
use gnrel_runtime::host::{HostPolicy, HostWorkspace};
use gnrel_trainer::sac::Sac;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use std::path::Path;

/// The sensor noise of the counterfactuals is drawn from a generator seeded by the sweep's seed
/// xor this (a stream of its own, apart from the environment's).
const NOISE_XOR: u64 = 0xC0FF_EE00_C417_1C00;

/// The critics of a training checkpoint.
pub struct Critic {
    sac: Sac,
}

impl Critic {
    /// Loads the learner of the checkpoint at `path` (a `gnrel train` run's `checkpoint.bin`),
    /// refused unless it was trained on `robot`.
    pub fn load(path: &Path, robot: &gnrel_models::robot::Robot) -> Result<Self> {
        let (state, trained) = gnrel_trainer::checkpoint::load_checkpoint(path, Some(robot))?;
        if trained != *robot {
            return Err(crate::Error::bad_product(path, format!("a checkpoint of {}, the policy is for {}", trained.id(), robot.id())));
        }
        Ok(Critic { sac: state.sac })
    }

    /// [`Critic::load`] for `--critic PATH` of a sweep of `episodes` of a policy of `obs` and
    /// `actions`: refused when the critics take other widths, or when recording every nominal
    /// step for them would not fit in memory ([`super::steps::MAX_RECORDED_BYTES`]).
    pub fn for_sweep(path: &Path, robot: &gnrel_models::robot::Robot, episodes: usize, obs: usize, actions: usize) -> Result<Self> {
        use super::steps::{MAX_RECORDED_BYTES, recorded_bytes};
        let bytes = recorded_bytes(episodes * gnrel_models::env::MAX_EPISODE_STEPS, obs, actions);
        if bytes > MAX_RECORDED_BYTES {
            return Err(crate::Error::BadInput(format!(
                "--critic records every nominal step: {episodes} episodes would take {:.1} GiB, more than {} GiB; use fewer episodes",
                bytes as f64 / f64::from(1 << 30),
                MAX_RECORDED_BYTES >> 30
            )));
        }
        let c = Critic::load(path, robot)?;
        if c.dims() != (obs, actions) {
            let (o, a) = c.dims();
            return Err(crate::Error::BadInput(format!(
                "--critic {}: its critics take {o} observations and {a} actions, the policy {obs} and {actions}",
                path.display()
            )));
        }
        Ok(c)
    }

    /// Observation and action widths the critics take.
    pub fn dims(&self) -> (usize, usize) {
        let a = self.sac.actions();
        (self.sac.critic.input().saturating_sub(a), a)
    }

    /// `min(Q₁, Q₂)` at one state `obs` for each action in `actions` (rows of the action width).
    pub fn q(&mut self, obs: &[f32], actions: &[f32]) -> Vec<f32> {
        let (_, a) = self.dims();
        let b = actions.len() / a.max(1);
        let rows: Vec<f32> = (0..b).flat_map(|_| obs.iter().copied()).collect();
        self.sac.q_min(&rows, actions, b)
    }
}

/// What the critics say of a sweep's faults.
pub struct Evaluation {
    /// Per fault (in the sweep's order), the value loss in its own mode.
    pub in_mode: Vec<f64>,
    /// Per component and per actuator, the value loss of its blocked / occluded fault (the
    /// sweep's thesis-mode faults: every sweep has them).
    pub component: Scores,
    /// The largest difference between the checkpoint actor's deterministic action and the swept
    /// policy's over the nominal steps (0 when the checkpoint holds the swept actor; larger
    /// when the policy is, say, the run's best periodic actor instead).
    pub actor_gap: f64,
}

/// What the critics are evaluated on: the swept policy and robot, the nominal steps with the
/// features' spread, the sweep's faults and its seed.
#[derive(Clone, Copy)]
pub struct Counterfactuals<'s, 'p> {
    /// The swept policy.
    pub policy: &'s HostPolicy<'p>,
    /// Its robot's graph.
    pub graph: &'s RobotGraph,
    /// The nominal steps.
    pub steps: &'s Steps,
    /// Each observation feature's nominal spread.
    pub spread: &'s [f64],
    /// The sweep's faults, in order.
    pub faults: &'s [Injection],
    /// The sweep's seed (the counterfactual noise's).
    pub seed: u64,
}

/// The critics on a sweep: [`in_mode`], the component scores read from its thesis-mode faults,
/// and the actor gap.
pub fn evaluate(critic: &mut Critic, on: &Counterfactuals<'_, '_>) -> Result<Evaluation> {
    let (graph, steps, faults) = (on.graph, on.steps, on.faults);
    let in_mode = in_mode(critic, on)?;
    let zero = |f: Fault| faults.iter().position(|i| *i == Injection::zero(f)).map_or(f64::NAN, |k| in_mode[k]);
    let component = Scores {
        sensor: (0..graph.components.len()).map(|c| zero(Fault::Sensor(c))).collect(),
        actuator: (0..graph.actions.len()).map(|a| zero(Fault::Actuator(a))).collect(),
    };
    let mut actor_gap = 0.0f64;
    for (obs, action) in steps.obs.iter().zip(&steps.action) {
        let obs32: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
        let own = critic.sac.act_deterministic(&obs32);
        actor_gap = own.iter().zip(action).map(|(x, y)| (f64::from(*x) - y).abs()).fold(actor_gap, f64::max);
    }
    Ok(Evaluation { in_mode, component, actor_gap })
}

/// Each fault's critics' value loss *in its own mode*, averaged over the nominal `steps`:
/// `Q(s, a) − Q(s, a_fault)` with `a_fault` the control the fault leaves (an actuator blocked,
/// weakened, or holding the episode's first command) or the action the policy takes on the
/// faulted reading (a sensor occluded, holding its episode-start value, noisy or biased by the
/// features' nominal `spread`) — the fault definitions of `gnrel_models::fault`, one step deep.
/// Noise is drawn from a generator seeded by `seed`, in a fixed order.
fn in_mode(critic: &mut Critic, on: &Counterfactuals<'_, '_>) -> Result<Vec<f64>> {
    let Counterfactuals { policy, graph, steps, spread, faults, seed } = *on;
    let mut noise = Pcg64::seed_from_u64(seed ^ NOISE_XOR);
    let mut ws = Box::new(HostWorkspace::new());
    let mut loss = vec![0.0; faults.len()];
    let (mut first_obs, mut first_cmd): (&[f64], &[f64]) = (&[], &[]);
    let mut rows: Vec<f32> = Vec::new();
    for ((obs, applied), &first) in steps.obs.iter().zip(&steps.applied).zip(&steps.first) {
        if first {
            (first_obs, first_cmd) = (obs, applied);
        }
        rows.clear();
        rows.extend(applied.iter().map(|&x| x as f32));
        for inj in faults {
            match inj.fault {
                Fault::Actuator(a) => {
                    rows.extend(applied.iter().enumerate().map(|(j, &x)| {
                        (if j == a { faulted_command(inj.mode, x, first_cmd.get(j).copied().unwrap_or(x)) } else { x }) as f32
                    }))
                }
                Fault::Sensor(c) => {
                    let mut o = obs.clone();
                    for &i in graph.components.get(c).map_or(&[][..], |comp| &comp.obs) {
                        let held = first_obs.get(i).copied().unwrap_or(0.0);
                        o[i] = faulted_feature(inj.mode, obs[i], spread.get(i).copied().unwrap_or(0.0), held, &mut noise);
                    }
                    let o32: Vec<f32> = o.iter().map(|&x| x as f32).collect();
                    rows.extend_from_slice(policy.act(&o32, &mut ws)?);
                }
            }
        }
        let obs32: Vec<f32> = obs.iter().map(|&x| x as f32).collect();
        let q = critic.q(&obs32, &rows);
        for (l, qf) in loss.iter_mut().zip(&q[1..]) {
            *l += f64::from(q[0]) - f64::from(*qf);
        }
    }
    let n = steps.obs.len().max(1) as f64;
    Ok(loss.into_iter().map(|l| l / n).collect())
}
