//! # Hopper-v5
//!
//! A planar one-legged robot of 4 bodies (torso, thigh, leg, foot) and 3 actuated hinges;
//! the goal is to hop forward (+x). MJCF: gymnasium's `hopper.xml`; `timestep` 0.002 s,
//! `frame_skip` 4, `dt` = 0.008 s.
//!
//! ## Action space: `Box(-1, 1, (3,))`, torque = 200 · action
//! | idx | joint       | unit |
//! |-----|-------------|------|
//! | 0   | thigh_joint | N·m  |
//! | 1   | leg_joint   | N·m  |
//! | 2   | foot_joint  | N·m  |
//!
//! ## Observation space: `Box(-inf, inf, (11,))` (rootx excluded)
//! | idx  | meaning                                  | unit  |
//! |------|------------------------------------------|-------|
//! | 0    | torso z (rootz)                          | m     |
//! | 1    | torso angle (rooty)                      | rad   |
//! | 2–4  | thigh, leg, foot angles                  | rad   |
//! | 5–7  | torso x, z, angular velocity             | m/s, rad/s |
//! | 8–10 | thigh, leg, foot angular velocities      | rad/s |
//!
//! Every velocity (5–10) is clipped to `[−10, 10]`.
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
//! Terminates when unhealthy; healthy means every element of `[qpos[2..], qvel]` (unclipped)
//! lies in `(−100, 100)`, `0.7 < z < ∞` and `−0.2 < angle < 0.2`, all strict. Truncated after
//! 1000 steps.
//!
//! ## Version history
//! * gnrel 0.1: matches gymnasium 1.4.0 `Hopper-v5` with MuJoCo 3.17.0.
//!
//! ## Constants
//! The robot file `robots/hopper.toml` (the built-in `--env` name reads it; `docs/robots.md`).
