//! Rust implementations of gymnasium's MuJoCo locomotion environments (v5), and of the Fetch
//! arm reaching a goal ([`fetch`]: gymnasium-robotics' FetchReach-v4, and the joint-space
//! FetchReachJoints-v0 that the explained policies use, which runs through [`Env`] too).
//!
//! Each environment file is the spec of one environment, as gymnasium's own files are:
//! [`half_cheetah`], [`walker2d`], [`hopper`], [`fetch`]. The locomotion robots share one
//! engine, [`Env`], which follows gymnasium's `MujocoEnv` call for call, so that the same
//! state and action give the same next state bit for bit (tested against gymnasium in
//! `tests/`):
//!
//! * **reset**: `mj_resetData`, then qpos = `qpos0` + noise, qvel = 0 + noise (distribution
//!   per environment), then `mj_forward`; a task with a keyframe starts from the keyframe's
//!   qpos and qvel instead, and its controls (a servo's home targets) are set. The random
//!   streams differ from numpy's; the distributions and scales are the same.
//! * **step**: `ctrl ← action` (unclipped: MuJoCo clamps to `ctrlrange` internally, the
//!   control cost uses the action as given), `frame_skip` × `mj_step`, then the observation,
//!   reward terms and episode end. gymnasium also calls `mj_rnePostConstraint` after
//!   stepping; that fills only derived force quantities (`cacc`, `cfrc_*`) that no observation
//!   of these robots reads and that never feed back into the dynamics, so it is skipped.
//! * **truncation** at [`MAX_EPISODE_STEPS`] steps (gymnasium's `TimeLimit` from `make`).
//! * **divergence**: MuJoCo silently resets a simulation whose accelerations blow up and only
//!   bumps a warning counter; [`Env::step`] checks the counters after every physics step and
//!   returns [`Error::Diverged`] instead of carrying on with a reset state.
use crate::error::Error;
use crate::graph::RobotGraph;
use crate::robot::Robot;
use crate::sim::set_state;
pub use crate::task::{
    ContactCost, CtrlCostOf, Forward, Health, HealthRange, MAX_EPISODE_STEPS, Noise, Point, Position, Reach, StateRef, Task,
};
use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64;
use std::sync::Arc;

pub mod fetch;
pub mod half_cheetah;
pub mod hopper;
pub mod walker2d;

/// The reward of one step, term by term (gymnasium's `info["reward_*"]`); serialised as the
/// plain object of the variant's fields.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
#[serde(untagged)]
pub enum RewardTerms {
    /// The locomotion robots.
    Locomotion {
        /// `forward_reward_weight · Δx / dt` (or its target-velocity form, [`crate::task::Forward`]).
        reward_forward: f64,
        /// `healthy_reward` while healthy, else 0 (robots that can fall; `None` otherwise).
        reward_survive: Option<f64>,
        /// `−ctrl_cost_weight · Σ a²`.
        reward_ctrl: f64,
        /// `−contact_cost_weight · Σ clip(cfrc_ext)²` (robots that pay one; not serialised
        /// otherwise).
        #[serde(skip_serializing_if = "Option::is_none")]
        reward_contact: Option<f64>,
    },
    /// The Fetch arm, and a robot file's `reach` template.
    Reach {
        /// `−‖grip − goal‖` (m).
        reward_distance: f64,
        /// `−ctrl_cost_weight · Σ a²` (a robot file's reach task; not serialised for the Fetch
        /// arm, which pays none).
        #[serde(skip_serializing_if = "Option::is_none")]
        reward_ctrl: Option<f64>,
    },
}

impl RewardTerms {
    /// The step reward: the terms summed in gymnasium's order, `(forward + survive) + ctrl`,
    /// or `(forward + survive) − (ctrl cost + contact cost)` with a contact cost, so that it
    /// equals gymnasium's `rewards − costs` exactly.
    pub fn total(&self) -> f64 {
        match *self {
            RewardTerms::Locomotion { reward_forward, reward_survive, reward_ctrl, reward_contact } => {
                let rewards = reward_survive.map_or(reward_forward, |s| reward_forward + s);
                match reward_contact {
                    Some(c) => rewards - (-reward_ctrl + -c),
                    None => rewards + reward_ctrl,
                }
            }
            RewardTerms::Reach { reward_distance, reward_ctrl } => reward_ctrl.map_or(reward_distance, |c| reward_distance + c),
        }
    }
}

/// An actuator fault that acts on the simulation in every physics step rather than on the
/// command (`crate::fault`): what a servo's lost power or a seized joint does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ActuatorFault {
    /// Actuator `actuator`'s force × `k` on the joint dof `dof` it drives (limp: k = 0): the
    /// rest of the force MuJoCo computes from its gain, bias and the current state is cancelled
    /// by an applied joint force, before every physics step.
    Force {
        /// The MuJoCo actuator.
        actuator: usize,
        /// Its joint's qpos address (its length is `gear · qpos`).
        qpos: usize,
        /// Its joint's dof.
        dof: usize,
        /// The force kept.
        k: f64,
    },
    /// The joint seized at `at`: its coordinate held and its velocity 0 around every physics
    /// step, and its actuator's force cancelled (a seized gearbox passes no drive; a servo still
    /// pushing a joint held in place would put energy into the robot every step, measured:
    /// Spot's locked `hl_hy` made the simulation diverge).
    Locked {
        /// The MuJoCo actuator driving the joint.
        actuator: usize,
        /// The joint's qpos address.
        qpos: usize,
        /// Its dof.
        dof: usize,
        /// Where it seized.
        at: f64,
    },
}

/// What one environment step returns.
#[derive(Clone, Debug)]
pub struct Step {
    /// Observation after the step.
    pub obs: Vec<f64>,
    /// Reward ([`RewardTerms::total`]).
    pub reward: f64,
    /// The reward's terms.
    pub terms: RewardTerms,
    /// The robot fell (unhealthy); the episode ended inside the MDP.
    pub terminated: bool,
    /// The time limit was reached; the episode was cut, not ended.
    pub truncated: bool,
    /// Forward velocity of the torso `Δx / dt` (locomotion).
    pub x_velocity: Option<f64>,
    /// Whether the goal is reached (`d < 0.05`, the Fetch arm): gymnasium-robotics'
    /// `info["is_success"]`.
    pub success: Option<bool>,
}

/// numpy's `np.sum` for a contiguous float64 vector: a plain loop below 8 elements, eight
/// interleaved partial sums up to 128, pairwise above. Reproduced so that the control cost is
/// gymnasium's to the last bit.
fn numpy_sum(a: &[f64]) -> f64 {
    if a.len() < 8 {
        let mut s = 0.0;
        for &x in a {
            s += x;
        }
        s
    } else if a.len() <= 128 {
        let mut r = [0.0; 8];
        r.copy_from_slice(&a[..8]);
        let mut i = 8;
        while i + 8 <= a.len() {
            for k in 0..8 {
                r[k] += a[i + k];
            }
            i += 8;
        }
        let mut s = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for &x in &a[i..] {
            s += x;
        }
        s
    } else {
        let half = a.len() / 2;
        let half = half - half % 8;
        numpy_sum(&a[..half]) + numpy_sum(&a[half..])
    }
}

/// What moves the robot and what it is rewarded for.
enum Dynamics {
    /// A gymnasium v5 locomotion task.
    Locomotion(Arc<Task>),
    /// FetchReachJoints-v0: the arm, its current goal.
    Reach(Box<fetch::Arm>, [f64; 3]),
}

fn warning_count(data: &MjData<Arc<MjModel>>) -> i64 {
    let w = data.warning();
    DIVERGENCE_WARNINGS.iter().map(|(k, _)| i64::from(w[*k as usize].number)).sum()
}

/// [`Error::Diverged`] (at environment step `step`) if MuJoCo's divergence warnings went up
/// since `seen`, which is updated.
fn check_divergence(data: &MjData<Arc<MjModel>>, seen: &mut i64, step: usize) -> Result<(), Error> {
    let count = warning_count(data);
    if count != *seen {
        *seen = count;
        let w = data.warning();
        let warning = DIVERGENCE_WARNINGS.iter().find(|(k, _)| w[*k as usize].number > 0).map_or("a divergence warning", |(_, name)| name);
        return Err(Error::Diverged { step, time: data.ffi().time, warning });
    }
    Ok(())
}

/// A simulated environment (see the module docs).
pub struct Env {
    dynamics: Dynamics,
    graph: Arc<RobotGraph>,
    data: MjData<Arc<MjModel>>,
    rng: Pcg64,
    init_qpos: Vec<f64>,
    /// The reset's qvel before noise (zeros, or the keyframe's).
    init_qvel: Vec<f64>,
    /// The controls a reset sets (the keyframe's servo targets); `None`: MuJoCo's zeros.
    init_ctrl: Option<Vec<f64>>,
    /// Each action's center, for a control cost of the offset from it.
    action_center: Vec<f64>,
    /// The body id of every healthy range that reads a body (height, uprightness), in range
    /// order (`usize::MAX` for the others).
    health_bodies: Vec<usize>,
    /// Whether each body may not touch the ground (`Health::ground_contact`), by body id;
    /// empty when none is listed.
    off_ground: Vec<bool>,
    dt: f64,
    steps: usize,
    warnings_seen: i64,
    /// The observation layout.
    layout: crate::robot::ObsLayout,
    /// The body whose x the forward reward differentiates (`Position::Body`).
    forward_body: Option<usize>,
    /// The `sensordata` index of every observed sensor element, in observation order (from
    /// the graph's observation map, which resolved the sensors' names).
    sensors: Vec<usize>,
    /// Whether `mj_rnePostConstraint` runs after each step (`cfrc_ext` is read).
    contact_forces: bool,
    /// An actuator fault acting on the simulation (cleared by a reset).
    actuator_fault: Option<ActuatorFault>,
    /// A reach task's point (`true`: a site) and its current goal.
    reach: Option<((bool, usize), [f64; 3])>,
    /// The MuJoCo actuator of every action element, in action order.
    ctrl_of: Vec<usize>,
    /// Actuators held at a fixed control (a robot file's `actions.fixed`): `(actuator, control)`.
    fixed_ctrl: Vec<(usize, f64)>,
}

const DIVERGENCE_WARNINGS: [(MjtWarning, &str); 3] = [
    (MjtWarning::mjWARN_BADQACC, "mjWARN_BADQACC (NaN/Inf/huge acceleration)"),
    (MjtWarning::mjWARN_BADQVEL, "mjWARN_BADQVEL (NaN/Inf/huge velocity)"),
    (MjtWarning::mjWARN_BADQPOS, "mjWARN_BADQPOS (NaN/Inf/huge position)"),
];

impl Env {
    /// Creates the environment of `robot`, loading its MJCF from the installed gymnasium
    /// assets; `seed` seeds the reset noise. Call [`Env::reset`] before stepping.
    pub fn new(robot: &Robot, seed: u64) -> Result<Self, Error> {
        Env::shifted(robot, seed, &crate::shift::Factors::NONE)
    }

    /// [`Env::new`] of a changed robot: the physical changes of `factors` (`crate::shift`)
    /// made to its model before anything runs on it (observation changes are
    /// [`crate::fault::FaultyEnv::shifted`]'s).
    pub fn shifted(robot: &Robot, seed: u64, factors: &crate::shift::Factors) -> Result<Self, Error> {
        let (dynamics, model, frame_skip) = if robot.built_in() == Some(crate::robot::BuiltIn::FetchReach) {
            let arm = fetch::Arm::load_shifted(true, factors)?;
            let model = arm.model.clone();
            let goal = arm.initial_grip;
            (Dynamics::Reach(Box::new(arm), goal), model, fetch::N_SUBSTEPS)
        } else {
            let task = Arc::new(robot.task()?.clone());
            let model = if factors.physical() {
                let mut m = crate::sim::load_xml_owned(&crate::sim::model_path(robot)?)?;
                factors.apply(&mut m, true)?;
                std::sync::Arc::new(m)
            } else {
                crate::sim::load_robot(robot)?
            };
            if let Some(name) = task.unresolved_joint() {
                return Err(Error::UnsupportedModel(format!("{}: joint '{name}' was never resolved to its qpos index", robot.id())));
            }
            let frame_skip = task.frame_skip;
            (Dynamics::Locomotion(task), model, frame_skip)
        };
        let graph = Arc::new(RobotGraph::of_robot(&model, robot)?);
        let dt = model.ffi().opt.timestep * frame_skip as f64;
        let data = MjData::new(model);
        let (nq, nv, nu) = (data.qpos().len(), data.qvel().len(), data.ctrl().len());
        let (init_qpos, init_qvel, init_ctrl) = match &dynamics {
            Dynamics::Reach(arm, _) => (arm.qpos.clone(), vec![0.0; nv], None),
            Dynamics::Locomotion(task) if task.keyframe.is_some() => {
                let key = task.keyframe.as_deref().unwrap_or_default();
                let m = data.model();
                let k = m
                    .name_to_id(MjtObjBase::mjOBJ_KEY, key)
                    .ok_or_else(|| Error::UnsupportedModel(format!("the model has no keyframe '{key}'")))?;
                let at = |v: &[f64], n: usize| v.get(k * n..(k + 1) * n).map(<[f64]>::to_vec).unwrap_or_else(|| vec![0.0; n]);
                (at(m.key_qpos(), nq), at(m.key_qvel(), nv), Some(at(m.key_ctrl(), nu)))
            }
            Dynamics::Locomotion(_) => (data.qpos().to_vec(), vec![0.0; nv], None),
        };
        let action_center = graph.actions.iter().map(|a| 0.5 * (a.ctrl_range[0] + a.ctrl_range[1])).collect();
        let (health_bodies, off_ground) = health_bodies(data.model(), &dynamics)?;
        let layout = robot.spec().obs.clone();
        let forward_body = match &dynamics {
            Dynamics::Locomotion(task) if let Position::Body(name) = &task.forward.of => Some(
                data.model()
                    .name_to_id(MjtObjBase::mjOBJ_BODY, name)
                    .ok_or_else(|| Error::UnsupportedModel(format!("the forward reward's body '{name}' is not in the model")))?,
            ),
            _ => None,
        };
        let adr = data.model().sensor_adr();
        let sensors = graph
            .obs
            .iter()
            .filter_map(|f| match f.source {
                crate::graph::ObsSource::Sensor { sensor, k } => Some(adr[sensor] as usize + k),
                _ => None,
            })
            .collect();
        let reach = reach_point(data.model(), &dynamics)?;
        let ctrl_of = graph.actions.iter().enumerate().map(|(i, a)| a.index.unwrap_or(i)).collect();
        let fixed_ctrl = fixed_controls(data.model(), robot)?;
        let contact_forces = match &dynamics {
            Dynamics::Locomotion(task) => task.contact_cost.is_some() || layout.cfrc_ext,
            Dynamics::Reach(..) => false,
        };
        let mut env = Env {
            dynamics,
            graph,
            data,
            rng: Pcg64::seed_from_u64(seed),
            init_qpos,
            init_qvel,
            init_ctrl,
            action_center,
            health_bodies,
            off_ground,
            dt,
            steps: 0,
            warnings_seen: 0,
            layout,
            forward_body,
            sensors,
            contact_forces,
            actuator_fault: None,
            reach,
            ctrl_of,
            fixed_ctrl,
        };
        env.warnings_seen = env.warning_count();
        Ok(env)
    }

    /// The locomotion task's constants (`None` for the Fetch arm).
    pub fn task(&self) -> Option<&Task> {
        match &self.dynamics {
            Dynamics::Locomotion(task) => Some(task),
            Dynamics::Reach(..) => None,
        }
    }

    /// The current goal of a reaching task (world frame): the Fetch arm's, a robot file's
    /// `reach`; `None` for the locomotion robots.
    pub fn goal(&self) -> Option<[f64; 3]> {
        match &self.dynamics {
            Dynamics::Reach(_, goal) => Some(*goal),
            Dynamics::Locomotion(_) => self.reach.map(|(_, g)| g),
        }
    }

    /// The robot's graph (components, observation and action maps).
    pub fn graph(&self) -> &Arc<RobotGraph> {
        &self.graph
    }
    /// Observation length.
    pub fn obs_dim(&self) -> usize {
        self.graph.obs.len()
    }
    /// Action length.
    pub fn action_dim(&self) -> usize {
        self.graph.actions.len()
    }
    /// The compiled model the robot runs on (what a renderer draws).
    pub fn model(&self) -> &MjModel {
        self.data.model()
    }
    /// Time between actions, `timestep · frame_skip`.
    pub fn dt(&self) -> f64 {
        self.dt
    }
    /// Current `qpos`.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }
    /// Current `qvel`.
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }
    /// Current controls, one per MuJoCo actuator (fixed actuators included).
    pub fn ctrl(&self) -> &[f64] {
        self.data.ctrl()
    }

    fn warning_count(&self) -> i64 {
        warning_count(&self.data)
    }

    /// Re-seeds the reset noise (the trainer seeds each episode on its own, so that a run can
    /// resume at an episode boundary without the generator's state).
    pub fn reseed(&mut self, seed: u64) {
        self.rng = Pcg64::seed_from_u64(seed);
    }

    /// Resets to `qpos0` plus noise of the environment's distribution (the Fetch arm: to its
    /// start state, with a new goal); returns the observation.
    pub fn reset(&mut self) -> Vec<f64> {
        let task = match &mut self.dynamics {
            Dynamics::Locomotion(task) => Arc::clone(task),
            Dynamics::Reach(arm, goal) => {
                *goal = arm.sample_goal(&mut self.rng);
                let (qpos, qvel) = (arm.qpos.clone(), arm.qvel.clone());
                return self.reset_to(&qpos, &qvel).unwrap_or_default();
            }
        };
        let scale = task.reset_noise_scale;
        let rng = &mut self.rng;
        let mut draw = |noise: Noise| match noise {
            Noise::Normal => {
                let n: f64 = StandardNormal.sample(rng);
                scale * n
            }
            Noise::Uniform => rng.random_range(-scale..=scale),
        };
        let qpos: Vec<f64> = self.init_qpos.iter().map(|q| q + draw(task.qpos_noise)).collect();
        let qvel: Vec<f64> = self.init_qvel.iter().map(|v| v + draw(task.vel_noise)).collect();
        if let (Some((_, goal)), Some(r)) = (self.reach.as_mut(), &task.reach) {
            for (k, g) in goal.iter_mut().enumerate() {
                *g = self.rng.random_range(r.goal_low[k]..=r.goal_high[k]);
            }
        }
        // Lengths come from the model itself, so this cannot fail.
        let obs = self.reset_to(&qpos, &qvel).unwrap_or_default();
        if let Some(ctrl) = &self.init_ctrl {
            // The keyframe's servo targets hold until the first action (what `mj_resetDataKeyframe`
            // sets); the observation does not read controls.
            self.data.ctrl_mut().copy_from_slice(ctrl);
            self.hold_fixed_controls();
            self.data.forward();
        }
        obs
    }

    /// Resets to the given state exactly (`mj_resetData`, set, `mj_forward`); returns the
    /// observation. This is gymnasium's `reset` followed by `set_state` (the Fetch arm: at its
    /// start time, keeping the goal).
    pub fn reset_to(&mut self, qpos: &[f64], qvel: &[f64]) -> Result<Vec<f64>, Error> {
        let time = match &self.dynamics {
            Dynamics::Reach(arm, _) => Some(arm.time),
            Dynamics::Locomotion(_) => None,
        };
        set_state(&mut self.data, qpos, qvel, time)?;
        if !self.fixed_ctrl.is_empty() {
            self.hold_fixed_controls();
            self.data.forward();
        }
        self.actuator_fault = None;
        self.steps = 0;
        self.warnings_seen = self.warning_count();
        Ok(self.observe())
    }

    /// The current observation (gymnasium's `_get_obs`): `qpos[skip..]`, `qvel` (clipped
    /// where the robot clips), the contact forces of every body but the world (clipped where the
    /// robot clips), then the named sensors' readings.
    pub fn observe(&self) -> Vec<f64> {
        if let Dynamics::Reach(arm, goal) = &self.dynamics {
            return arm.joint_observation(&self.data, goal);
        }
        let layout = &self.layout;
        let mut obs = Vec::with_capacity(self.obs_dim());
        obs.extend_from_slice(&self.data.qpos()[layout.qpos_skip..]);
        match layout.qvel_clip {
            Some(c) => obs.extend(self.data.qvel().iter().map(|v| v.clamp(-c, c))),
            None => obs.extend_from_slice(self.data.qvel()),
        }
        if layout.cfrc_ext {
            let forces = self.data.cfrc_ext().iter().skip(1).flatten();
            match layout.cfrc_clip {
                Some((lo, hi)) => obs.extend(forces.map(|f| f.clamp(lo, hi))),
                None => obs.extend(forces),
            }
        }
        let data = self.data.sensordata();
        obs.extend(self.sensors.iter().map(|&i| data[i]));
        if let Some((_, goal)) = &self.reach {
            obs.extend_from_slice(goal);
        }
        if let Some(kept) = &self.graph.kept {
            let mut k = kept.iter();
            obs.retain(|_| k.next().copied().unwrap_or(false));
        }
        obs
    }

    fn is_healthy(&self, h: &Health) -> bool {
        let (q, v) = (self.data.qpos(), self.data.qvel());
        if h.finite && !q.iter().chain(v).all(|x| x.is_finite()) {
            return false;
        }
        if self.touches_ground() {
            return false;
        }
        let body = |i: usize| self.health_bodies.get(i).copied().filter(|&b| b < self.graph.nodes.len());
        h.ranges.iter().enumerate().all(|(i, r)| match r.of {
            StateRef::Qpos(i) => r.holds(q[i]),
            // Resolved when the robot file is loaded (`Env::shifted` refuses a task with one).
            StateRef::Joint(_) => false,
            StateRef::State { from } => q.iter().chain(v).skip(from).all(|&x| r.holds(x)),
            StateRef::Height(_) => body(i).is_some_and(|b| r.holds(self.data.xpos()[b][2])),
            StateRef::Upright(_) => body(i).is_some_and(|b| r.holds(self.data.xmat()[b][8])),
        })
    }

    /// Whether a body that may not touch the ground does: a contact between one of its geoms
    /// and a geom of the world body.
    fn touches_ground(&self) -> bool {
        if self.off_ground.is_empty() {
            return false;
        }
        let geom_body = self.data.model().geom_bodyid();
        let body = |g: i32| usize::try_from(g).ok().and_then(|g| geom_body.get(g)).and_then(|&b| usize::try_from(b).ok());
        let off = |b: Option<usize>| b.and_then(|b| self.off_ground.get(b)).copied().unwrap_or(false);
        self.data.contact().iter().any(|c| {
            let (a, b) = (body(c.geom[0]), body(c.geom[1]));
            (a == Some(0) && off(b)) || (b == Some(0) && off(a))
        })
    }

    /// The x that the forward reward differentiates.
    fn forward_x(&self, of: &Position) -> f64 {
        match (of, self.forward_body) {
            (Position::Body(_), Some(b)) => self.data.xpos()[b][0],
            (Position::Qpos(i), _) => self.data.qpos()[*i],
            // `Env::shifted` resolves every body; a loaded robot file has no joint left.
            (Position::Body(_), None) | (Position::Joint(_), _) => f64::NAN,
        }
    }

    /// Applies `action` for one environment step.
    pub fn step(&mut self, action: &[f64]) -> Result<Step, Error> {
        if action.len() != self.action_dim() {
            return Err(Error::BadAction(format!("expected {} values, got {}", self.action_dim(), action.len())));
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::BadAction(format!("element {i} is {} (must be finite)", action[i])));
        }
        let task = match &self.dynamics {
            Dynamics::Locomotion(task) => Arc::clone(task),
            Dynamics::Reach(arm, goal) => return reach_step(arm, goal, &mut self.data, &mut self.warnings_seen, &mut self.steps, action),
        };
        let x_before = self.forward_x(&task.forward.of);
        let ctrl = self.data.ctrl_mut();
        for (&u, &a) in self.ctrl_of.iter().zip(action) {
            if let Some(c) = ctrl.get_mut(u) {
                *c = a;
            }
        }
        for _ in 0..task.frame_skip {
            self.apply_actuator_fault();
            self.data.step();
            self.hold_locked_joint();
            self.check_divergence()?;
        }
        if matches!(self.actuator_fault, Some(ActuatorFault::Locked { .. })) {
            // The held coordinate changed the state after MuJoCo's last forward pass: make the
            // positions, sensors and forces the observation reads agree with it.
            self.data.forward();
        }
        if self.contact_forces {
            // gymnasium's `mj_rnePostConstraint` after stepping: it fills `cfrc_ext` (read by the
            // observation or the contact cost), nothing that feeds back into the dynamics.
            self.data.rne_post_constraint();
        }
        self.steps += 1;
        let x_after = self.forward_x(&task.forward.of);
        let x_velocity = (x_after - x_before) / self.dt;
        let squares: Vec<f64> = match task.ctrl_cost_of {
            CtrlCostOf::Ctrl => action.iter().map(|a| a * a).collect(),
            CtrlCostOf::Offset => action.iter().zip(&self.action_center).map(|(a, c)| (a - c) * (a - c)).collect(),
        };
        let ctrl_cost = task.ctrl_cost_weight * numpy_sum(&squares);
        let contact_cost = task.contact_cost.map(|c| {
            let (lo, hi) = c.clip;
            let squares: Vec<f64> = self.data.cfrc_ext().iter().flatten().map(|f| f.clamp(lo, hi)).map(|f| f * f).collect();
            c.weight * numpy_sum(&squares)
        });
        if let (Some(((site, id), goal)), Some(r)) = (self.reach, &task.reach) {
            let p = if site { self.data.site_xpos()[id] } else { self.data.xpos()[id] };
            let d = ((p[0] - goal[0]).powi(2) + (p[1] - goal[1]).powi(2) + (p[2] - goal[2]).powi(2)).sqrt();
            let terms = RewardTerms::Reach { reward_distance: -d, reward_ctrl: Some(-ctrl_cost) };
            return Ok(Step {
                obs: self.observe(),
                reward: terms.total(),
                terms,
                terminated: false,
                truncated: self.steps >= task.episode_steps,
                x_velocity: None,
                success: Some(d < r.radius),
            });
        }
        let healthy = task.health.as_ref().map(|h| (h, self.is_healthy(h)));
        let terms = RewardTerms::Locomotion {
            reward_forward: task.forward.reward(x_velocity),
            reward_survive: healthy.map(|(h, ok)| if ok { h.healthy_reward } else { 0.0 }),
            reward_ctrl: -ctrl_cost,
            reward_contact: contact_cost.map(|c| -c),
        };
        Ok(Step {
            obs: self.observe(),
            reward: terms.total(),
            terms,
            terminated: healthy.is_some_and(|(h, ok)| !ok && h.terminate_when_unhealthy),
            truncated: self.steps >= task.episode_steps,
            x_velocity: Some(x_velocity),
            success: None,
        })
    }

    /// Sets (or clears) an actuator fault that acts on the simulation from the next physics
    /// step on ([`ActuatorFault`]); a reset clears it.
    pub fn set_actuator_fault(&mut self, fault: Option<ActuatorFault>) {
        if fault.is_none() {
            self.data.qfrc_applied_mut().fill(0.0);
        }
        self.actuator_fault = fault;
    }

    /// The fault in force.
    pub fn actuator_fault(&self) -> Option<ActuatorFault> {
        self.actuator_fault
    }

    /// The joint force on dof `dof` of the last physics step: what the actuators gave
    /// (`qfrc_actuator`) and what was applied beside them (`qfrc_applied`: a weak or limp
    /// actuator's cancelled force).
    pub fn joint_forces(&self, dof: usize) -> (f64, f64) {
        (self.data.qfrc_actuator().get(dof).copied().unwrap_or(0.0), self.data.qfrc_applied().get(dof).copied().unwrap_or(0.0))
    }

    /// The force actuator `u` gives in the current state, as MuJoCo computes it for an actuator
    /// without activation dynamics driving a joint: `gain · clamp(ctrl) + bias`, gain and bias
    /// affine in the length `gear · q` and velocity `gear · q̇`, clamped to the force range; then
    /// as a joint force (`gear ·`), clamped to the joint's actuator-force range.
    fn actuator_joint_force(&self, u: usize, qpos: usize, dof: usize) -> f64 {
        let m = self.data.model();
        let gear = m.actuator_gear()[u][0];
        let (q, qd) = (self.data.qpos()[qpos], self.data.qvel()[dof]);
        let (length, velocity) = (gear * q, gear * qd);
        let mut ctrl = self.data.ctrl()[u];
        if m.actuator_ctrllimited()[u] {
            let [lo, hi] = m.actuator_ctrlrange()[u];
            ctrl = ctrl.clamp(lo, hi);
        }
        let (g, b) = (m.actuator_gainprm()[u], m.actuator_biasprm()[u]);
        let gain = match m.actuator_gaintype()[u] {
            MjtGain::mjGAIN_AFFINE => g[0] + g[1] * length + g[2] * velocity,
            _ => g[0],
        };
        let bias = match m.actuator_biastype()[u] {
            MjtBias::mjBIAS_AFFINE => b[0] + b[1] * length + b[2] * velocity,
            _ => 0.0,
        };
        let mut force = gain * ctrl + bias;
        if m.actuator_forcelimited()[u] {
            let [lo, hi] = m.actuator_forcerange()[u];
            force = force.clamp(lo, hi);
        }
        let mut torque = gear * force;
        let j = m.actuator_trnid()[u][0] as usize;
        if m.jnt_actfrclimited()[j] {
            let [lo, hi] = m.jnt_actfrcrange()[j];
            torque = torque.clamp(lo, hi);
        }
        torque
    }

    /// Before a physics step: a weakened or limp actuator's lost force cancelled, a locked joint
    /// held.
    fn apply_actuator_fault(&mut self) {
        match self.actuator_fault {
            Some(ActuatorFault::Force { actuator, qpos, dof, k }) => {
                let lost = (1.0 - k) * self.actuator_joint_force(actuator, qpos, dof);
                self.data.qfrc_applied_mut()[dof] = -lost;
            }
            Some(ActuatorFault::Locked { actuator, qpos, dof, .. }) => {
                self.hold_locked_joint();
                let force = self.actuator_joint_force(actuator, qpos, dof);
                self.data.qfrc_applied_mut()[dof] = -force;
            }
            None => {}
        }
    }

    /// The fixed actuators at their controls (a reset zeroes every control).
    fn hold_fixed_controls(&mut self) {
        let ctrl = self.data.ctrl_mut();
        for &(u, c) in &self.fixed_ctrl {
            if let Some(x) = ctrl.get_mut(u) {
                *x = c;
            }
        }
    }

    /// A locked joint's coordinate at where it seized and its velocity 0.
    fn hold_locked_joint(&mut self) {
        if let Some(ActuatorFault::Locked { qpos, dof, at, .. }) = self.actuator_fault {
            self.data.qpos_mut()[qpos] = at;
            self.data.qvel_mut()[dof] = 0.0;
        }
    }

    /// [`Error::Diverged`] if MuJoCo flagged the last physics step.
    fn check_divergence(&mut self) -> Result<(), Error> {
        check_divergence(&self.data, &mut self.warnings_seen, self.steps)
    }
}

/// FetchReachJoints-v0's step ([`fetch`]): the joint servo, the blocked gripper, the dense
/// reward and success.
fn reach_step(
    arm: &fetch::Arm,
    goal: &[f64; 3],
    data: &mut MjData<Arc<MjModel>>,
    seen: &mut i64,
    steps: &mut usize,
    action: &[f64],
) -> Result<Step, Error> {
    let step = *steps;
    arm.servo_step(data, action, |data| check_divergence(data, seen, step))?;
    arm.block_gripper(data);
    *steps += 1;
    let d = fetch::distance(&arm.grip(data), goal);
    let terms = RewardTerms::Reach { reward_distance: fetch::Reward::Dense.of(d), reward_ctrl: None };
    Ok(Step {
        obs: arm.joint_observation(data, goal),
        reward: terms.total(),
        terms,
        terminated: false,
        truncated: *steps >= fetch::EPISODE_STEPS,
        x_velocity: None,
        success: Some(d < fetch::DISTANCE_THRESHOLD),
    })
}

/// The bodies a locomotion task's healthy ranges name (`usize::MAX` for a range of no body), and
/// which bodies must stay off the ground (by body id; empty when none must).
fn health_bodies(m: &MjModel, dynamics: &Dynamics) -> Result<(Vec<usize>, Vec<bool>), Error> {
    let Dynamics::Locomotion(task) = dynamics else { return Ok((Vec::new(), Vec::new())) };
    let health_bodies = task
        .health
        .iter()
        .flat_map(|h| &h.ranges)
        .map(|r| match r.of.body() {
            None => Ok(usize::MAX),
            Some(b) => m
                .name_to_id(MjtObjBase::mjOBJ_BODY, b)
                .ok_or_else(|| Error::UnsupportedModel(format!("the healthy range's body '{b}' is not in the model"))),
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut off_ground = Vec::new();
    if let Some(h) = task.health.as_ref().filter(|h| !h.ground_contact.is_empty()) {
        off_ground = vec![false; m.ffi().nbody as usize];
        for b in &h.ground_contact {
            let id = m
                .name_to_id(MjtObjBase::mjOBJ_BODY, b)
                .filter(|&id| id > 0)
                .ok_or_else(|| Error::UnsupportedModel(format!("the healthy condition's body '{b}' is not in the model")))?;
            off_ground[id] = true;
        }
    }
    Ok((health_bodies, off_ground))
}

/// A reach task's point (a site or not, its id) and the centre of its goal box.
#[allow(clippy::type_complexity)]
fn reach_point(m: &MjModel, dynamics: &Dynamics) -> Result<Option<((bool, usize), [f64; 3])>, Error> {
    let Dynamics::Locomotion(task) = dynamics else { return Ok(None) };
    let Some(r) = &task.reach else { return Ok(None) };
    let point = match &r.point {
        Point::Body(b) => (false, m.name_to_id(MjtObjBase::mjOBJ_BODY, b)),
        Point::Site(s) => (true, m.name_to_id(MjtObjBase::mjOBJ_SITE, s)),
    };
    let id = point.1.ok_or_else(|| Error::UnsupportedModel(format!("the reach task's point {:?} is not in the model", r.point)))?;
    let centre = [0.5 * (r.goal_low[0] + r.goal_high[0]), 0.5 * (r.goal_low[1] + r.goal_high[1]), 0.5 * (r.goal_low[2] + r.goal_high[2])];
    Ok(Some(((point.0, id), centre)))
}

/// The actuators a robot file holds at a fixed control, by actuator id.
fn fixed_controls(m: &MjModel, robot: &Robot) -> Result<Vec<(usize, f64)>, Error> {
    robot
        .spec()
        .actions
        .fixed
        .iter()
        .map(|(name, c)| {
            m.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, name)
                .map(|u| (u, *c))
                .ok_or_else(|| Error::UnsupportedModel(format!("the fixed actuator '{name}' is not in the model")))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::numpy_sum;

    #[test]
    fn numpy_sum_orders() {
        let a: Vec<f64> = (0..300).map(|i| 0.1 * i as f64 + 1e-3).collect();
        for n in [0, 1, 6, 8, 13, 128, 129, 300] {
            let exact: f64 = a[..n].iter().sum();
            assert!((numpy_sum(&a[..n]) - exact).abs() < 1e-9, "{n}");
        }
        // Below 8 it is the plain left-to-right loop.
        assert_eq!(numpy_sum(&a[..6]), a[..6].iter().fold(0.0, |s, x| s + x));
    }
}

#[cfg(test)]
mod divergence_tests {
    use super::*;
    use crate::robot::BuiltIn;

    #[test]
    fn a_diverging_simulation_is_reported_not_silently_reset() {
        let mut env = Env::new(&BuiltIn::HalfCheetah.robot(), 0).expect("env");
        env.reset();
        let qpos = env.qpos().to_vec();
        let qvel = vec![1e30; env.qvel().len()];
        env.reset_to(&qpos, &qvel).expect("state");
        let err = env.step(&[0.0; 6]).expect_err("must diverge");
        assert!(matches!(err, Error::Diverged { .. }), "{err}");
        assert!(err.to_string().contains("mjWARN_BAD"), "{err}");
        // After a fresh reset the environment is usable again.
        env.reset();
        env.step(&[0.0; 6]).expect("steps after reset");
    }

    #[test]
    fn bad_actions_are_typed_errors() {
        let mut env = Env::new(&BuiltIn::Walker2d.robot(), 0).expect("env");
        env.reset();
        assert!(matches!(env.step(&[0.0; 5]), Err(Error::BadAction(_))));
        assert!(matches!(env.step(&[0.0, 0.0, f64::NAN, 0.0, 0.0, 0.0]), Err(Error::BadAction(_))));
    }
}
