//! # The Fetch arm reaching a goal: gymnasium-robotics' FetchReach-v4, and gnrel's joint-space variant
//!
//! Both load gymnasium-robotics' `fetch/reach.xml` (the Fetch mobile manipulator: a base on
//! three heavily damped slides, a torso lift, a pan/tilt head, a 7-joint arm, a two-finger
//! gripper; a table and a floor) from the installed package. `timestep` 0.002 s,
//! `n_substeps` 20, so `dt` = 0.04 s; episodes are truncated after [`EPISODE_STEPS`] = 50
//! steps and never terminate.
//!
//! ## Shared: set-up, start state, goal, reward, success
//! *Set-up* (gymnasium-robotics' `_env_setup`, once per environment): the base slides are set
//! to `slide0 = 0.4049`, `slide1 = 0.48`, `slide2 = 0`; the mocap weld's `eq_data[0..7]` is
//! set to `[0, 0, 0, 0, 0, 0, 1]` (`reset_mocap_welds`), `mj_forward` twice; the mocap body
//! is placed at `grip + [−0.498, 0.005, −0.431 + 0.2]` with quaternion `[1, 0, 1, 0]`, and
//! 10 × 20 physics steps let the arm settle under it. The resulting `qpos`, `qvel` and time
//! are the **start state** of every episode, and the grip site's position there is
//! `initial_gripper_xpos`.
//!
//! *Reset*: `mj_resetData`, time, `qpos`, `qvel` ← the start state, `mj_forward`; then the goal
//! `g = initial_gripper_xpos + U(−0.15, 0.15)³`.
//!
//! *Achieved goal*: the grip site `robot0:grip` position `p`; `d = ‖p − g‖`. *Success*:
//! `d < 0.05`. *Reward*: sparse `−(d > 0.05)` (gymnasium-robotics' FetchReach-v4), dense `−d`
//! (FetchReachDense-v4).
//!
//! *Blocked gripper*: after every step both finger joints are set to 0 and `mj_forward` runs.
//!
//! ## [`MocapReach`]: FetchReach-v4
//! Action `Box(−1, 1, (4,))`, clipped: `[dx, dy, dz, gripper]`; the mocap body is moved to the
//! gripper link's current pose plus `0.05 · [dx, dy, dz]` (quaternion `+ [1, 0, 1, 0]`, as
//! gymnasium-robotics adds it), the gripper command is ignored (blocked), then 20 physics
//! steps. Observation (10): grip position (3), finger positions (2), grip velocity `J·qvel·dt`
//! (3), finger velocities `· dt` (2); achieved and desired goal (3 each). Tested against
//! gymnasium-robotics 1.4.2 in `tests/`.
//!
//! ## FetchReachJoints-v0 ([`crate::robot::Robot::FetchReach`], through [`crate::env::Env`])
//! The thesis's variant: one action element per arm joint, the policy's heat-map rows.
//!
//! ### Action space: `Box(−1, 1, (7,))`, joint position servo
//! | idx | joint (all `robot0:`…) | limits (rad) |
//! |-----|----------------------|--------------|
//! | 0   | shoulder_pan_joint   | ±1.6056 |
//! | 1   | shoulder_lift_joint  | −1.221 … 1.518 |
//! | 2   | upperarm_roll_joint  | none |
//! | 3   | elbow_flex_joint     | ±2.251 |
//! | 4   | forearm_roll_joint   | none |
//! | 5   | wrist_flex_joint     | ±2.16 |
//! | 6   | wrist_roll_joint     | none |
//!
//! Control law: at each step the action (clipped to ±1) sets every arm joint's target
//! `q* = q + `[`SERVO_STEP`]` · a` (q at the start of the step), and at every one of the 20
//! physics steps (500 Hz) the servo applies
//! `τ = clamp(`[`SERVO_KP`]` · (q* − q), ±`[`SERVO_TORQUE`]`)` on top of a feed-forward that
//! cancels gravity and Coriolis forces of the whole robot (`qfrc_bias` of the last physics
//! step, through `qfrc_applied`); the joints' own damping (50 N·m·s/rad, forearm roll 3.5)
//! damps the motion. The mocap weld is disabled. So an action of 0 holds the arm where it is:
//! an actuator fault that zeroes a joint's command locks that joint.
//!
//! ### Observation space: `Box(−inf, inf, (17,))`
//! | idx   | meaning | unit |
//! |-------|---------|------|
//! | 0–6   | the seven arm joints' positions (action order) | rad |
//! | 7–13  | their velocities | rad/s |
//! | 14–16 | the goal relative to `initial_gripper_xpos` (x, y, z) | m |
//!
//! The goal is given relative to where the grip starts, so that it is centred (±0.15 m).
//!
//! ### Reward, success, episode end
//! Dense: `reward = −d` (what the shipped policy is trained on); [`Step::success`] is
//! `d < 0.05`, and the sparse reward `−(d > 0.05)` is `success − 1`. Truncated after 50
//! steps, never terminated.
//!
//! ## Version history
//! * gnrel 0.1: FetchReach-v4 matches gymnasium-robotics 1.4.2 with MuJoCo 3.17.0;
//!   FetchReachJoints-v0 introduced.
use crate::error::Error;
use crate::robot::FETCH_ARM_JOINTS;
use mujoco_rs::prelude::*;
use rand::Rng;
use rand_pcg::Pcg64;
use std::sync::Arc;

/// Episode length (gymnasium-robotics' `max_episode_steps` for FetchReach).
pub const EPISODE_STEPS: usize = 50;
/// Physics steps per environment step.
pub const N_SUBSTEPS: usize = 20;
/// Success radius around the goal (m).
pub const DISTANCE_THRESHOLD: f64 = 0.05;
/// Half-width of the goal's uniform box around `initial_gripper_xpos` (m).
pub const TARGET_RANGE: f64 = 0.15;
pub use crate::robot::FETCH_SERVO_STEP as SERVO_STEP;
/// Servo stiffness (N·m/rad).
pub const SERVO_KP: f64 = 1000.0;
/// Servo torque limit (N·m).
pub const SERVO_TORQUE: f64 = 100.0;
/// The mocap's largest move per step and unit action (m), FetchReach-v4.
pub const MOCAP_STEP: f64 = 0.05;

const INITIAL_QPOS: [(&str, f64); 3] = [("robot0:slide0", 0.4049), ("robot0:slide1", 0.48), ("robot0:slide2", 0.0)];
const GRIP_SITE: &str = "robot0:grip";
const GRIPPER_BODY: &str = "robot0:gripper_link";
const MOCAP_BODY: &str = "robot0:mocap";
const FINGERS: [&str; 2] = ["robot0:l_gripper_finger_joint", "robot0:r_gripper_finger_joint"];
/// gymnasium-robotics' fixed end-effector rotation, added to the mocap quaternion every step.
const MOCAP_ROTATION: [f64; 4] = [1.0, 0.0, 1.0, 0.0];

/// Sparse or dense reward.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reward {
    /// `−(d > 0.05)`: FetchReach-v4.
    Sparse,
    /// `−d`: FetchReachDense-v4, and FetchReachJoints-v0.
    Dense,
}

impl Reward {
    /// The reward of distance `d`.
    pub fn of(self, d: f64) -> f64 {
        match self {
            Reward::Sparse => -f64::from(u8::from(d > DISTANCE_THRESHOLD)),
            Reward::Dense => -d,
        }
    }
}

/// `‖a − b‖`, summed in numpy's order.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    let s: [f64; 3] = std::array::from_fn(|k| (a[k] - b[k]) * (a[k] - b[k]));
    ((s[0] + s[1]) + s[2]).sqrt()
}

fn id(model: &MjModel, kind: MjtObjBase, name: &str) -> Result<usize, Error> {
    model.name_to_id(kind, name).ok_or_else(|| Error::UnsupportedModel(format!("reach.xml has no {kind:?} named {name}")))
}

/// The arm's model after set-up, its start state and the ids the tasks use.
pub struct Arm {
    /// The compiled model (the weld's `eq_data` as set-up left it).
    pub model: Arc<MjModel>,
    /// Start state.
    pub qpos: Vec<f64>,
    /// Start state.
    pub qvel: Vec<f64>,
    /// Start time.
    pub time: f64,
    /// The grip site's start position.
    pub initial_grip: [f64; 3],
    grip_site: usize,
    gripper_body: usize,
    finger_qpos: [usize; 2],
    finger_dof: [usize; 2],
    /// `(qpos address, dof address)` of the seven arm joints.
    arm: [(usize, usize); 7],
    /// The joint servo's strength factor (gain and torque limit; 1 as built).
    servo: f64,
}

impl Arm {
    /// Loads `fetch/reach.xml` and runs gymnasium-robotics' set-up (module docs); with
    /// `joint_servo` the weld is then disabled for every later reset (FetchReachJoints-v0).
    pub fn load(joint_servo: bool) -> Result<Arm, Error> {
        Arm::load_shifted(joint_servo, &crate::shift::Factors::NONE)
    }

    /// [`Arm::load`] of a changed arm (`crate::shift`): the model changed before the set-up,
    /// the joint servo's gain and torque limit × `factors.actuator`.
    pub fn load_shifted(joint_servo: bool, factors: &crate::shift::Factors) -> Result<Arm, Error> {
        let path = crate::sim::robotics_assets_dir()?.join("fetch/reach.xml");
        let mut model = crate::sim::load_xml_owned(&path)?;
        factors.apply(&mut model, false)?;
        let joint = |m: &MjModel, name: &str| -> Result<(usize, usize), Error> {
            let j = id(m, MjtObjBase::mjOBJ_JOINT, name)?;
            Ok((m.jnt_qposadr()[j] as usize, m.jnt_dofadr()[j] as usize))
        };
        let weld: Vec<usize> = (0..model.ffi().neq as usize).filter(|&i| model.eq_type()[i] == MjtEq::mjEQ_WELD).collect();
        if weld.len() != 1 || model.ffi().nmocap != 1 {
            return Err(Error::UnsupportedModel("reach.xml must have one mocap body and one weld".into()));
        }
        // reset_mocap_welds: the weld's anchor and relative pose.
        // SAFETY: eq_data is numeric constraint data; no MjData of this model exists yet, and
        // the values are the ones gymnasium-robotics writes.
        unsafe { model.eq_data_mut()[weld[0]][..7].copy_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]) };
        let grip_site = id(&model, MjtObjBase::mjOBJ_SITE, GRIP_SITE)?;
        let gripper_body = id(&model, MjtObjBase::mjOBJ_BODY, GRIPPER_BODY)?;
        let mocap = model.body_mocapid()[id(&model, MjtObjBase::mjOBJ_BODY, MOCAP_BODY)?];
        if mocap != 0 {
            return Err(Error::UnsupportedModel(format!("{MOCAP_BODY} is not the mocap body")));
        }
        let fingers = [joint(&model, FINGERS[0])?, joint(&model, FINGERS[1])?];
        let mut arm = [(0, 0); 7];
        for (a, name) in arm.iter_mut().zip(FETCH_ARM_JOINTS) {
            *a = joint(&model, name)?;
        }
        let initial = INITIAL_QPOS.iter().map(|(n, v)| joint(&model, n).map(|(q, _)| (q, *v))).collect::<Result<Vec<_>, _>>()?;

        let (qpos, qvel, time, initial_grip) = {
            let mut data = MjData::new(&model);
            for (q, v) in initial {
                data.qpos_mut()[q] = v;
            }
            data.forward();
            data.forward();
            let grip = data.site_xpos()[grip_site];
            data.mocap_pos_mut()[0] = [-0.498 + grip[0], 0.005 + grip[1], (-0.431 + 0.2) + grip[2]];
            data.mocap_quat_mut()[0] = MOCAP_ROTATION;
            for _ in 0..10 * N_SUBSTEPS {
                data.step();
            }
            (data.qpos().to_vec(), data.qvel().to_vec(), data.time(), data.site_xpos()[grip_site])
        };
        if joint_servo {
            model.eq_active0_mut()[weld[0]] = false;
        }
        Ok(Arm {
            model: Arc::new(model),
            qpos,
            qvel,
            time,
            initial_grip,
            grip_site,
            gripper_body,
            finger_qpos: [fingers[0].0, fingers[1].0],
            finger_dof: [fingers[0].1, fingers[1].1],
            arm,
            servo: factors.actuator,
        })
    }

    /// A goal sampled as gymnasium-robotics does (module docs).
    pub fn sample_goal(&self, rng: &mut Pcg64) -> [f64; 3] {
        std::array::from_fn(|k| self.initial_grip[k] + rng.random_range(-TARGET_RANGE..TARGET_RANGE))
    }

    /// gymnasium-robotics' `_reset_sim`: `mj_resetData`, the given state at the start time,
    /// `mj_forward`.
    pub fn reset_data(&self, data: &mut MjData<Arc<MjModel>>, qpos: &[f64], qvel: &[f64]) -> Result<(), Error> {
        super::set_state(data, qpos, qvel, Some(self.time))
    }

    /// The grip site's position (the achieved goal).
    pub fn grip(&self, data: &MjData<Arc<MjModel>>) -> [f64; 3] {
        data.site_xpos()[self.grip_site]
    }

    /// The blocked gripper: both fingers back to 0, `mj_forward` (gymnasium-robotics'
    /// `_step_callback`, left finger first).
    pub fn block_gripper(&self, data: &mut MjData<Arc<MjModel>>) {
        for q in self.finger_qpos {
            data.qpos_mut()[q] = 0.0;
        }
        data.forward();
    }

    /// Runs one FetchReachJoints-v0 step's physics: the joint servo toward
    /// `q + SERVO_STEP · clamp(action)` for [`N_SUBSTEPS`] physics steps, `after_each` called
    /// after every physics step (the environment checks for divergence there).
    pub fn servo_step<E>(
        &self,
        data: &mut MjData<Arc<MjModel>>,
        action: &[f64],
        mut after_each: impl FnMut(&MjData<Arc<MjModel>>) -> Result<(), E>,
    ) -> Result<(), E> {
        let target: [f64; 7] = std::array::from_fn(|i| data.qpos()[self.arm[i].0] + SERVO_STEP * action[i].clamp(-1.0, 1.0));
        for _ in 0..N_SUBSTEPS {
            let bias = data.qfrc_bias().to_vec();
            let q: [f64; 7] = std::array::from_fn(|i| data.qpos()[self.arm[i].0]);
            let applied = data.qfrc_applied_mut();
            applied.copy_from_slice(&bias);
            for (i, &(_, dof)) in self.arm.iter().enumerate() {
                let limit = SERVO_TORQUE * self.servo;
                applied[dof] += (SERVO_KP * self.servo * (target[i] - q[i])).clamp(-limit, limit);
            }
            data.step();
            after_each(data)?;
        }
        Ok(())
    }

    /// FetchReachJoints-v0's observation (module docs).
    pub fn joint_observation(&self, data: &MjData<Arc<MjModel>>, goal: &[f64; 3]) -> Vec<f64> {
        let mut obs = Vec::with_capacity(17);
        obs.extend(self.arm.iter().map(|&(q, _)| data.qpos()[q]));
        obs.extend(self.arm.iter().map(|&(_, v)| data.qvel()[v]));
        obs.extend((0..3).map(|k| goal[k] - self.initial_grip[k]));
        obs
    }
}

/// What one FetchReach-v4 step returns (gymnasium-robotics' dictionary observation, reward,
/// `info["is_success"]`, truncation).
#[derive(Clone, Debug, PartialEq)]
pub struct GoalStep {
    /// `observation` (10 values).
    pub observation: Vec<f64>,
    /// `achieved_goal`: the grip position.
    pub achieved_goal: [f64; 3],
    /// `desired_goal`.
    pub desired_goal: [f64; 3],
    /// The reward.
    pub reward: f64,
    /// `info["is_success"]`.
    pub is_success: bool,
    /// The 50-step time limit was reached.
    pub truncated: bool,
}

/// gymnasium-robotics' FetchReach-v4 (module docs): the reference the shared arm code is
/// tested against, and the baseline of the environment benchmark.
pub struct MocapReach {
    arm: Arm,
    data: MjData<Arc<MjModel>>,
    reward: Reward,
    goal: [f64; 3],
    dt: f64,
    steps: usize,
}

impl MocapReach {
    /// The environment with the given reward (sparse is FetchReach-v4, dense
    /// FetchReachDense-v4). Call [`MocapReach::reset`] before stepping.
    pub fn new(reward: Reward) -> Result<Self, Error> {
        let arm = Arm::load(false)?;
        let data = MjData::new(arm.model.clone());
        let dt = N_SUBSTEPS as f64 * arm.model.ffi().opt.timestep;
        let goal = arm.initial_grip;
        Ok(MocapReach { arm, data, reward, goal, dt, steps: 0 })
    }

    /// The shared arm (start state, initial grip position).
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// Resets to the start state with a goal sampled from `rng`.
    pub fn reset(&mut self, rng: &mut Pcg64) -> Result<GoalStep, Error> {
        let goal = self.arm.sample_goal(rng);
        let (qpos, qvel) = (self.arm.qpos.clone(), self.arm.qvel.clone());
        self.reset_to(&qpos, &qvel, goal)
    }

    /// Resets to the given state and goal exactly.
    pub fn reset_to(&mut self, qpos: &[f64], qvel: &[f64], goal: [f64; 3]) -> Result<GoalStep, Error> {
        self.arm.reset_data(&mut self.data, qpos, qvel)?;
        self.goal = goal;
        self.steps = 0;
        Ok(self.outcome())
    }

    /// Current `qpos`.
    pub fn qpos(&self) -> &[f64] {
        self.data.qpos()
    }
    /// Current `qvel`.
    pub fn qvel(&self) -> &[f64] {
        self.data.qvel()
    }

    fn outcome(&self) -> GoalStep {
        let grip = self.arm.grip(&self.data);
        let jacp = self.data.jac_site(true, false, self.arm.grip_site).0;
        let (qvel, nv) = (self.data.qvel(), self.data.qvel().len());
        let velp: [f64; 3] = std::array::from_fn(|r| (0..nv).map(|c| jacp[r * nv + c] * qvel[c]).sum::<f64>() * self.dt);
        let mut observation = Vec::with_capacity(10);
        observation.extend_from_slice(&grip);
        observation.extend(self.arm.finger_qpos.iter().rev().map(|&q| self.data.qpos()[q]));
        observation.extend_from_slice(&velp);
        observation.extend(self.arm.finger_dof.iter().rev().map(|&v| qvel[v] * self.dt));
        let d = distance(&grip, &self.goal);
        GoalStep {
            observation,
            achieved_goal: grip,
            desired_goal: self.goal,
            reward: self.reward.of(d),
            is_success: d < DISTANCE_THRESHOLD,
            truncated: self.steps >= EPISODE_STEPS,
        }
    }

    /// One step (module docs); the action is clipped to ±1.
    pub fn step(&mut self, action: &[f64]) -> Result<GoalStep, Error> {
        if action.len() != 4 {
            return Err(Error::BadAction(format!("expected 4 values, got {}", action.len())));
        }
        if let Some(i) = action.iter().position(|a| !a.is_finite()) {
            return Err(Error::BadAction(format!("element {i} is {} (must be finite)", action[i])));
        }
        // mocap_set_action: reset_mocap2body_xpos, then the deltas.
        let body = self.arm.gripper_body;
        let (xpos, xquat) = (self.data.xpos()[body], self.data.xquat()[body]);
        let delta: [f64; 3] = std::array::from_fn(|k| action[k].clamp(-1.0, 1.0) * MOCAP_STEP);
        self.data.mocap_pos_mut()[0] = std::array::from_fn(|k| xpos[k] + delta[k]);
        self.data.mocap_quat_mut()[0] = std::array::from_fn(|k| xquat[k] + MOCAP_ROTATION[k]);
        for _ in 0..N_SUBSTEPS {
            self.data.step();
        }
        self.arm.block_gripper(&mut self.data);
        self.steps += 1;
        Ok(self.outcome())
    }
}
