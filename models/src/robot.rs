//! The supported gymnasium v5 robots, their names and observation layouts.
//!
//! Names are accepted in either style, case-insensitively: the gymnasium id
//! (`HalfCheetah-v5`) or the kebab-case alias (`half-cheetah`); `_`/`-` and a `-v5` suffix are
//! ignored, so `half_cheetah` and `halfcheetah` work too.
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
    /// MJCF file name inside gymnasium's `envs/mujoco/assets`.
    pub xml: &'static str,
    /// Observation layout of the v5 environment.
    pub obs: ObsLayout,
    /// Whether gnrel implements the environment's dynamics, reward and episode end.
    pub has_env: bool,
}

const SPECS: [RobotSpec; 4] = [
    RobotSpec {
        robot: Robot::HalfCheetah,
        id: "HalfCheetah-v5",
        alias: "half-cheetah",
        xml: "half_cheetah.xml",
        obs: ObsLayout { qpos_skip: 1, qvel_clip: None, cfrc_ext: false },
        has_env: true,
    },
    RobotSpec {
        robot: Robot::Walker2d,
        id: "Walker2d-v5",
        alias: "walker2d",
        xml: "walker2d_v5.xml",
        obs: ObsLayout { qpos_skip: 1, qvel_clip: Some(10.0), cfrc_ext: false },
        has_env: true,
    },
    RobotSpec {
        robot: Robot::Hopper,
        id: "Hopper-v5",
        alias: "hopper",
        xml: "hopper.xml",
        obs: ObsLayout { qpos_skip: 1, qvel_clip: Some(10.0), cfrc_ext: false },
        has_env: true,
    },
    RobotSpec {
        robot: Robot::Ant,
        id: "Ant-v5",
        alias: "ant",
        xml: "ant.xml",
        obs: ObsLayout { qpos_skip: 2, qvel_clip: None, cfrc_ext: true },
        has_env: false,
    },
];

fn normalize(name: &str) -> String {
    let flat: String = name.chars().filter(|c| *c != '-' && *c != '_').flat_map(char::to_lowercase).collect();
    flat.strip_suffix("v5").map(str::to_owned).unwrap_or(flat)
}

impl Robot {
    /// Every supported robot, in table order.
    pub const ALL: [Robot; 4] = [Robot::HalfCheetah, Robot::Walker2d, Robot::Hopper, Robot::Ant];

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
