//! # HalfCheetah-v5
//!
//! A planar cat-like robot of 7 bodies (torso, back and front thigh/shin/foot) and 6
//! actuated hinges; the goal is to run forward (+x) as fast as possible. MJCF:
//! gymnasium's `half_cheetah.xml`; `timestep` 0.01 s, `frame_skip` 5, so `dt` = 0.05 s.
//!
//! ## Action space: `Box(-1, 1, (6,))`, torque = gear · action
//! | idx | actuator | joint  | gear | unit |
//! |-----|----------|--------|------|------|
//! | 0   | bthigh   | bthigh | 120  | N·m  |
//! | 1   | bshin    | bshin  | 90   | N·m  |
//! | 2   | bfoot    | bfoot  | 60   | N·m  |
//! | 3   | fthigh   | fthigh | 120  | N·m  |
//! | 4   | fshin    | fshin  | 60   | N·m  |
//! | 5   | ffoot    | ffoot  | 30   | N·m  |
//!
//! ## Observation space: `Box(-inf, inf, (17,))` (rootx excluded)
//! | idx   | meaning                                  | joint           | unit  |
//! |-------|------------------------------------------|-----------------|-------|
//! | 0     | torso z                                  | rootz (slide)   | m     |
//! | 1     | torso angle                              | rooty (hinge)   | rad   |
//! | 2–7   | bthigh, bshin, bfoot, fthigh, fshin, ffoot angles | hinges | rad   |
//! | 8     | torso x velocity                         | rootx           | m/s   |
//! | 9     | torso z velocity                         | rootz           | m/s   |
//! | 10    | torso angular velocity                   | rooty           | rad/s |
//! | 11–16 | the six leg joints' angular velocities   | hinges          | rad/s |
//!
//! Velocities are not clipped.
//!
//! ## Reward
//! `reward = reward_forward + reward_ctrl` with
//! * `reward_forward = 1.0 · (x_after − x_before) / dt` (x = `qpos[0]`, rootx),
//! * `reward_ctrl = −0.1 · Σ action²`.
//!
//! ## Start state
//! `qpos = qpos0 + U(−0.1, 0.1)` per coordinate, `qvel = 0.1 · N(0, 1)` per coordinate.
//!
//! ## Episode end
//! Never terminates. Truncated after 1000 steps.
//!
//! ## Version history
//! * gnrel 0.1: matches gymnasium 1.4.0 `HalfCheetah-v5` with MuJoCo 3.17.0.
//!
//! ## Constants
//! The robot file `robots/half_cheetah.toml` (the built-in `--env` name reads it; `docs/robots.md`).
