//! # Walker2d-v5
//!
//! A planar biped of 7 bodies (torso, right and left thigh/leg/foot) and 6 actuated hinges;
//! the goal is to walk forward (+x) without falling. MJCF: gymnasium's `walker2d_v5.xml`
//! (v5 gives both feet the same friction); `timestep` 0.002 s, `frame_skip` 4, `dt` = 0.008 s.
//!
//! ## Action space: `Box(-1, 1, (6,))`, torque = 100 · action
//! | idx | joint            | unit |
//! |-----|------------------|------|
//! | 0   | thigh_joint      | N·m  |
//! | 1   | leg_joint        | N·m  |
//! | 2   | foot_joint       | N·m  |
//! | 3   | thigh_left_joint | N·m  |
//! | 4   | leg_left_joint   | N·m  |
//! | 5   | foot_left_joint  | N·m  |
//!
//! The actuators are unnamed in the MJCF; gnrel names each after its joint.
//!
//! ## Observation space: `Box(-inf, inf, (17,))` (rootx excluded)
//! | idx   | meaning                                       | unit  |
//! |-------|-----------------------------------------------|-------|
//! | 0     | torso z (rootz)                               | m     |
//! | 1     | torso angle (rooty)                           | rad   |
//! | 2–7   | thigh, leg, foot, thigh_left, leg_left, foot_left angles | rad |
//! | 8–10  | torso x, z, angular velocity                  | m/s, rad/s |
//! | 11–16 | the six leg joints' angular velocities        | rad/s |
//!
//! Every velocity (8–16) is clipped to `[−10, 10]`.
//!
//! ## Reward
//! `reward = (reward_forward + reward_survive) + reward_ctrl` with
//! * `reward_forward = 1.0 · (x_after − x_before) / dt`,
//! * `reward_survive = 1.0` if healthy else 0,
//! * `reward_ctrl = −0.001 · Σ action²`.
//!
//! ## Start state
//! `qpos = qpos0 + U(−0.005, 0.005)`, `qvel = U(−0.005, 0.005)` per coordinate.
//!
//! ## Episode end
//! Terminates when unhealthy; healthy means `0.8 < z < 2.0` and `−1 < angle < 1` (strict,
//! z = `qpos[1]`, angle = `qpos[2]`). Truncated after 1000 steps.
//!
//! ## Version history
//! * gnrel 0.1: matches gymnasium 1.4.0 `Walker2d-v5` with MuJoCo 3.17.0.
//!
//! ## Constants
//! The robot file `robots/walker2d.toml` (the built-in `--env` name reads it; `docs/robots.md`).
