//! The supported robots, their names and observation layouts: gymnasium's v5 locomotion
//! robots, and the Fetch arm of gymnasium-robotics in gnrel's joint-space reaching task
//! ([`crate::env::fetch`]).
//!
//! Names are accepted in either style, case-insensitively: the gymnasium id
//! (`HalfCheetah-v5`) or the kebab-case alias (`half-cheetah`); `_`/`-` and a version suffix
//! (`-v5`, `-v0`) are ignored, so `half_cheetah` and `halfcheetah` work too.
use crate::error::Error;
use serde::Serialize;

/// A supported robot.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Robot {
    /// HalfCheetah-v5: planar runner, 6 actuated hinges.
    HalfCheetah,
    /// Walker2d-v5: planar biped, 6 actuated hinges.
    Walker2d,
    /// Hopper-v5: planar one-legged hopper, 3 actuated hinges.
    Hopper,
    /// Ant-v5: quadruped with a free root joint and 8 actuated hinges (graph only).
    Ant,
    /// FetchReachJoints-v0: gymnasium-robotics' Fetch arm reaching a goal, its seven arm joints
    /// position-servoed ([`crate::env::fetch`]).
    FetchReach,
}

/// Which installed package an MJCF file comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Assets {
    /// gymnasium's `envs/mujoco/assets` ([`crate::sim::assets_dir`]).
    Gymnasium,
    /// gymnasium-robotics' `envs/assets` ([`crate::sim::robotics_assets_dir`]).
    Robotics,
}

/// How gymnasium v5 builds the flat observation vector from the simulation state.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ObsLayout {
    /// Leading qpos entries left out (`exclude_current_positions_from_observation=True`).
    pub qpos_skip: usize,
    /// Whether `qvel` is clipped to `[-10, 10]` in the observation.
    pub qvel_clip: Option<f64>,
    /// Whether the contact forces `cfrc_ext` of every body but the world follow (Ant).
    pub cfrc_ext: bool,
    /// The observed joints, if not all of them: then the observation is these joints' qpos
    /// (in this order), then their qvel, and `qpos_skip` is 0 (the Fetch arm).
    pub joints: &'static [&'static str],
    /// Whether a 3-D goal position follows (the Fetch arm): node features of the world node,
    /// reported as its own component, `goal`.
    pub goal: bool,
}

/// Static facts about one robot.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct RobotSpec {
    /// Which robot.
    pub robot: Robot,
    /// The gymnasium id.
    pub id: &'static str,
    /// The kebab-case alias.
    pub alias: &'static str,
    /// MJCF file path inside its package's assets directory.
    pub xml: &'static str,
    /// The package that holds the MJCF file.
    pub assets: Assets,
    /// Observation layout of the v5 environment.
    pub obs: ObsLayout,
    /// Whether gnrel implements the environment's dynamics, reward and episode end.
    pub has_env: bool,
}

/// The seven arm joints of the Fetch robot, shoulder to wrist: what the joint-space reaching
/// task observes and servoes.
pub const FETCH_ARM_JOINTS: [&str; 7] = [
    "robot0:shoulder_pan_joint",
    "robot0:shoulder_lift_joint",
    "robot0:upperarm_roll_joint",
    "robot0:elbow_flex_joint",
    "robot0:forearm_roll_joint",
    "robot0:wrist_flex_joint",
    "robot0:wrist_roll_joint",
];

const LOCOMOTION: ObsLayout = ObsLayout { qpos_skip: 1, qvel_clip: None, cfrc_ext: false, joints: &[], goal: false };

const SPECS: [RobotSpec; 5] = [
    RobotSpec {
        robot: Robot::HalfCheetah,
        id: "HalfCheetah-v5",
        alias: "half-cheetah",
        xml: "half_cheetah.xml",
        assets: Assets::Gymnasium,
        obs: LOCOMOTION,
        has_env: true,
    },
    RobotSpec {
        robot: Robot::Walker2d,
        id: "Walker2d-v5",
        alias: "walker2d",
        xml: "walker2d_v5.xml",
        assets: Assets::Gymnasium,
        obs: ObsLayout { qvel_clip: Some(10.0), ..LOCOMOTION },
        has_env: true,
    },
    RobotSpec {
        robot: Robot::Hopper,
        id: "Hopper-v5",
        alias: "hopper",
        xml: "hopper.xml",
        assets: Assets::Gymnasium,
        obs: ObsLayout { qvel_clip: Some(10.0), ..LOCOMOTION },
        has_env: true,
    },
    RobotSpec {
        robot: Robot::Ant,
        id: "Ant-v5",
        alias: "ant",
        xml: "ant.xml",
        assets: Assets::Gymnasium,
        obs: ObsLayout { qpos_skip: 2, cfrc_ext: true, ..LOCOMOTION },
        has_env: false,
    },
    RobotSpec {
        robot: Robot::FetchReach,
        id: "FetchReachJoints-v0",
        alias: "fetch-reach",
        xml: "fetch/reach.xml",
        assets: Assets::Robotics,
        obs: ObsLayout { qpos_skip: 0, qvel_clip: None, cfrc_ext: false, joints: &FETCH_ARM_JOINTS, goal: true },
        has_env: true,
    },
];

fn normalize(name: &str) -> String {
    let flat: String = name.chars().filter(|c| *c != '-' && *c != '_').flat_map(char::to_lowercase).collect();
    // A version suffix `v<digits>` is ignored.
    let digits = flat.len() - flat.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    match flat[..flat.len() - digits].strip_suffix('v') {
        Some(stem) if digits > 0 && !stem.is_empty() => stem.to_owned(),
        _ => flat,
    }
}

impl Robot {
    /// Every supported robot, in table order.
    pub const ALL: [Robot; 5] = [Robot::HalfCheetah, Robot::Walker2d, Robot::Hopper, Robot::Ant, Robot::FetchReach];

    /// Looks a robot up by gymnasium id or alias (see the module docs for the accepted forms).
    pub fn from_name(name: &str) -> Result<Self, Error> {
        let want = normalize(name);
        SPECS
            .iter()
            .find(|s| normalize(s.id) == want || normalize(s.alias) == want)
            .map(|s| s.robot)
            .ok_or_else(|| Error::UnknownRobot { name: name.to_owned(), valid: valid_names() })
    }

    /// This robot's static facts.
    pub fn spec(self) -> &'static RobotSpec {
        // The table holds one entry per variant, in declaration order.
        &SPECS[self as usize]
    }

    /// The gymnasium id, e.g. `HalfCheetah-v5`.
    pub fn id(self) -> &'static str {
        self.spec().id
    }

    /// Returns `self` if gnrel implements its environment, else a typed error.
    pub fn require_env(self) -> Result<Self, Error> {
        if self.spec().has_env { Ok(self) } else { Err(Error::NoEnvironment { name: self.id(), valid: env_names() }) }
    }
}

/// Every accepted name pair, for error messages.
pub fn valid_names() -> String {
    SPECS.iter().map(|s| format!("{} ({})", s.alias, s.id)).collect::<Vec<_>>().join(", ")
}

fn env_names() -> String {
    SPECS.iter().filter(|s| s.has_env).map(|s| s.id).collect::<Vec<_>>().join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_name_styles_are_accepted() {
        for (name, robot) in [
            ("half-cheetah", Robot::HalfCheetah),
            ("HalfCheetah-v5", Robot::HalfCheetah),
            ("half_cheetah", Robot::HalfCheetah),
            ("Walker2d-v5", Robot::Walker2d),
            ("walker2d", Robot::Walker2d),
            ("hopper", Robot::Hopper),
            ("Ant-v5", Robot::Ant),
            ("fetch-reach", Robot::FetchReach),
            ("FetchReachJoints-v0", Robot::FetchReach),
            ("fetch_reach_joints", Robot::FetchReach),
        ] {
            assert_eq!(Robot::from_name(name).ok(), Some(robot), "{name}");
        }
    }

    #[test]
    fn unknown_name_lists_the_valid_ones() {
        let err = Robot::from_name("humanoid").expect_err("must be refused").to_string();
        assert!(err.contains("humanoid") && err.contains("half-cheetah (HalfCheetah-v5)"), "{err}");
    }

    #[test]
    fn spec_table_is_in_variant_order() {
        for robot in Robot::ALL {
            assert_eq!(robot.spec().robot, robot);
        }
    }
}
