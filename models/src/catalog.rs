//! Where a robot comes from: a built-in's name, a user's robot file, or a run's or a blob's
//! record of the robot it was made with. Each constructor parses and checks the robot once and
//! returns it as a value ([`Robot`]); nothing is registered for the process, so a robot from a
//! user's file is whatever the caller passes on (the CLI's `--robot FILE`).
//!
//! Names are accepted in either style, case-insensitively: the gymnasium id
//! (`HalfCheetah-v5`) or the kebab-case alias (`half-cheetah`); `_`/`-` and a version suffix
//! (`-v5`, `-v0`) are ignored, so `half_cheetah` and `halfcheetah` work too.
use crate::env::fetch;
use crate::error::Error;
use crate::robot::{ActionLayout, Assets, BuiltIn, FETCH_ARM_JOINTS, Mjcf, ObsLayout, Robot, RobotSpec, Source, hex};
use std::path::Path;

impl BuiltIn {
    /// Its robot file in the repository and the file's text, compiled in (the Fetch arm has
    /// none: its task is Rust).
    fn file(self) -> Option<(&'static str, &'static str)> {
        match self {
            BuiltIn::HalfCheetah => Some(("robots/half_cheetah.toml", include_str!("../../robots/half_cheetah.toml"))),
            BuiltIn::Walker2d => Some(("robots/walker2d.toml", include_str!("../../robots/walker2d.toml"))),
            BuiltIn::Hopper => Some(("robots/hopper.toml", include_str!("../../robots/hopper.toml"))),
            BuiltIn::Ant => Some(("robots/ant.toml", include_str!("../../robots/ant.toml"))),
            BuiltIn::Swimmer => Some(("robots/swimmer.toml", include_str!("../../robots/swimmer.toml"))),
            BuiltIn::FetchReach => None,
        }
    }

    /// The gymnasium id and alias, without parsing the robot's file.
    fn names(self) -> (&'static str, &'static str) {
        match self {
            BuiltIn::HalfCheetah => ("HalfCheetah-v5", "half-cheetah"),
            BuiltIn::Walker2d => ("Walker2d-v5", "walker2d"),
            BuiltIn::Hopper => ("Hopper-v5", "hopper"),
            BuiltIn::Ant => ("Ant-v5", "ant"),
            BuiltIn::FetchReach => ("FetchReachJoints-v0", "fetch-reach"),
            BuiltIn::Swimmer => ("Swimmer-v5", "swimmer"),
        }
    }

    /// The robot, parsed from its compiled-in file.
    pub fn robot(self) -> Robot {
        let Some((file, text)) = self.file() else {
            return Robot::new(RobotSpec {
                id: self.names().0.to_owned(),
                alias: self.names().1.to_owned(),
                mjcf: Mjcf::Package { assets: Assets::Robotics, file: "fetch/reach.xml".to_owned() },
                obs: ObsLayout { qpos_skip: 0, joints: FETCH_ARM_JOINTS.map(str::to_owned).to_vec(), goal: true, ..ObsLayout::LOCOMOTION },
                actions: ActionLayout::CTRL_RANGE,
                task: None,
                episode_steps: fetch::EPISODE_STEPS,
                source: Source::BuiltIn(self),
            });
        };
        // The shipped files are tested to parse with the names above (`built_in_files_parse`); a
        // failure is a defect of this build, not of any input.
        #[allow(clippy::expect_used)]
        Robot::new(crate::robot_file::parse(text, Path::new(file), Source::BuiltIn(self)).expect("a built-in robot file parses"))
    }

    fn is_named(self, want: &str) -> bool {
        let (id, alias) = self.names();
        normalize(id) == want || normalize(alias) == want
    }
}

fn normalize(name: &str) -> String {
    let flat: String = name.chars().filter(|c| *c != '-' && *c != '_').flat_map(char::to_lowercase).collect();
    // A version suffix `v<digits>` is ignored.
    let digits = flat.len() - flat.trim_end_matches(|c: char| c.is_ascii_digit()).len();
    match flat[..flat.len() - digits].strip_suffix('v') {
        Some(stem) if digits > 0 && !stem.is_empty() => stem.to_owned(),
        _ => flat,
    }
}

fn is_named(robot: &Robot, want: &str) -> bool {
    normalize(&robot.spec().id) == want || normalize(&robot.spec().alias) == want
}

impl Robot {
    /// The built-in robot of a gymnasium id or alias (see the module docs for the accepted
    /// forms).
    pub fn from_name(name: &str) -> Result<Self, Error> {
        Robot::named(name, None)
    }

    /// The robot a name gives: `given` (the robot of a user's file) if the name is its, else
    /// a built-in robot.
    pub fn named(name: &str, given: Option<&Robot>) -> Result<Self, Error> {
        let want = normalize(name);
        if let Some(r) = given.filter(|r| is_named(r, &want)) {
            return Ok(r.clone());
        }
        BuiltIn::ALL
            .into_iter()
            .find(|b| b.is_named(&want))
            .map(BuiltIn::robot)
            .ok_or_else(|| Error::UnknownRobot { name: name.to_owned(), valid: valid_names(given) })
    }

    /// The robot a configuration's `env` names ([`Robot::config_name`]): a robot name, or a
    /// robot file with its digest — `given`, the robot file the caller loaded, if it is that
    /// file, else the file the record names, loaded and checked to have that digest.
    pub fn resolve(env: &str, given: Option<&Robot>) -> Result<Self, Error> {
        let Some((file, digest)) = env.rsplit_once("@sha256:") else { return Robot::named(env, given) };
        let robot = match given {
            Some(r) => r.clone(),
            None => Robot::load(Path::new(file))?,
        };
        let have = robot.file_sha256().map(|d| hex(&d)).unwrap_or_default();
        if have != digest {
            let which = robot.file_path().map_or_else(|| robot.id().to_owned(), |p| p.display().to_string());
            return Err(Error::RobotMismatch { why: format!("the run was made with {file} of SHA-256 {digest}; {which} has {have}") });
        }
        Ok(robot)
    }

    /// The robot a policy was exported for: its blob's robot name and robot file digest. A
    /// built-in robot is found by name; a robot from a user's file must be `given` (the CLI's
    /// `--robot FILE`) with the digest the blob records — any other is refused.
    pub fn of_policy(name: &str, robot_file: Option<&[u8; 32]>, given: Option<&Robot>) -> Result<Self, Error> {
        let short = |d: &[u8; 32]| hex(&d[..8]);
        match (robot_file, given) {
            (Some(want), Some(r)) if r.file_sha256().as_ref() == Some(want) => Ok(r.clone()),
            (Some(want), Some(r)) => Err(Error::RobotMismatch {
                why: format!(
                    "the policy was exported for the robot file of '{name}' with SHA-256 {}…; {} has {}…",
                    short(want),
                    r.file_path().map(|p| p.display().to_string()).unwrap_or_default(),
                    r.file_sha256().map(|d| short(&d)).unwrap_or_default()
                ),
            }),
            (Some(want), None) => Err(Error::RobotMismatch {
                why: match Robot::from_name(name) {
                    Ok(_) => format!("the policy was exported for a robot file named '{name}', not for the built-in robot"),
                    Err(_) => format!(
                        "the policy is for '{name}', described by a robot file (SHA-256 {}…): give that file with --robot FILE",
                        hex(want)
                    ),
                },
            }),
            (None, _) => match Robot::from_name(name) {
                Ok(r) => Ok(r),
                Err(e) => match given.filter(|g| is_named(g, &normalize(name))) {
                    Some(g) => Err(Error::RobotMismatch {
                        why: format!(
                            "the policy is for the built-in robot '{name}'; the robot file {} describes another",
                            g.file_path().map(|p| p.display().to_string()).unwrap_or_default()
                        ),
                    }),
                    None => Err(e),
                },
            },
        }
    }

    /// The robot of a blob named `name` in messages ([`Robot::of_policy`]), checked to have the
    /// blob's observation and action sizes; with `--robot FILE` (`given`) the blob must be of it.
    pub fn of_blob(policy: &gnrel_runtime::host::HostPolicy<'_>, name: &str, given: Option<&Robot>) -> Result<Self, Error> {
        Self::of_blob_and_model(policy, name, given).map(|(robot, _)| robot)
    }

    /// [`Robot::of_blob`], and what the blob's record of the model it was trained on (format 6)
    /// says of this robot's model, from the same compile: `None` when their physics digests
    /// ([`crate::sim::physics_sha256`]) agree or the blob records none; else the report every
    /// command prints — the policy runs, but its fault table was measured on the other model.
    pub fn of_blob_and_model(
        policy: &gnrel_runtime::host::HostPolicy<'_>,
        name: &str,
        given: Option<&Robot>,
    ) -> Result<(Self, Option<String>), Error> {
        let robot = Robot::of_policy(policy.robot(), policy.robot_file(), given)?;
        if let Some(f) = given
            && *f != robot
        {
            return Err(Error::RobotMismatch { why: format!("{name} is a policy for {}; --robot gives {}", robot.id(), f.id()) });
        }
        let g = crate::RobotGraph::for_robot(&robot)?;
        let d = policy.dims();
        if g.obs.len() != d.obs || g.actions.len() != d.actions {
            return Err(Error::RobotMismatch {
                why: format!(
                    "{name} was exported for {} with {} observations and {} actions; the environment has {} and {}",
                    policy.robot(),
                    d.obs,
                    d.actions,
                    g.obs.len(),
                    g.actions.len()
                ),
            });
        }
        let changed = policy.model().zip(g.model).filter(|(want, have)| *want != have).map(|(want, have)| {
            format!(
                "{name} was trained on a model of {} with physics SHA-256 {}…; this model has {}… (an edited MJCF, mesh or include): \
                 the policy runs on it, but its fault table was measured on the other model",
                robot.id(),
                hex(&want[..8]),
                hex(&have[..8])
            )
        });
        Ok((robot, changed))
    }

    /// Reads and checks a robot file (see [`crate::robot_file`]): a regular file of at most
    /// [`crate::robot_file::MAX_BYTES`], parsed into its type, its MJCF compiled and every
    /// name it gives checked against the model, its graph within the runtime's capacities —
    /// refused with [`Error::RobotFile`] (naming the file, the key and what is wrong) before
    /// anything simulates. A file may not take a built-in robot's name. Loading the same file
    /// twice gives equal robots.
    pub fn load(path: &Path) -> Result<Self, Error> {
        let (text, sha256) = crate::robot_file::read(path)?;
        let spec = crate::robot_file::parse(&text, path, Source::File { path: path.to_owned(), sha256 })?;
        let (id, alias) = (normalize(&spec.id), normalize(&spec.alias));
        if let Some(b) = BuiltIn::ALL.into_iter().find(|b| b.is_named(&id) || b.is_named(&alias)) {
            return Err(crate::robot_file::refuse(
                path,
                "robot.name",
                format!("'{}' is the built-in robot {}; give the file another name", spec.id, b.names().0),
            ));
        }
        Ok(Robot::new(crate::robot_file::check_model(spec, path)?))
    }
}

/// Every accepted name pair, for error messages: the built-ins and `given`'s.
pub fn valid_names(given: Option<&Robot>) -> String {
    let mut names: Vec<String> = BuiltIn::ALL.iter().map(|b| format!("{} ({})", b.names().1, b.names().0)).collect();
    if let Some(r) = given {
        let file = r.file_path().map(|p| p.display().to_string()).unwrap_or_default();
        names.push(format!("{} ({}, {file})", r.spec().alias, r.id()));
    }
    names.join(", ") + "; or a robot file with --robot FILE"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_name_styles_are_accepted() {
        for (name, robot) in [
            ("half-cheetah", BuiltIn::HalfCheetah),
            ("HalfCheetah-v5", BuiltIn::HalfCheetah),
            ("half_cheetah", BuiltIn::HalfCheetah),
            ("Walker2d-v5", BuiltIn::Walker2d),
            ("walker2d", BuiltIn::Walker2d),
            ("hopper", BuiltIn::Hopper),
            ("Ant-v5", BuiltIn::Ant),
            ("swimmer", BuiltIn::Swimmer),
            ("Swimmer-v5", BuiltIn::Swimmer),
            ("fetch-reach", BuiltIn::FetchReach),
            ("FetchReachJoints-v0", BuiltIn::FetchReach),
            ("fetch_reach_joints", BuiltIn::FetchReach),
        ] {
            assert_eq!(Robot::from_name(name).ok().and_then(|r| r.built_in()), Some(robot), "{name}");
        }
    }

    #[test]
    fn unknown_name_lists_the_valid_ones() {
        let err = Robot::from_name("humanoid").expect_err("must be refused").to_string();
        assert!(err.contains("humanoid") && err.contains("half-cheetah (HalfCheetah-v5)") && err.contains("--robot FILE"), "{err}");
    }

    #[test]
    fn built_in_files_parse() {
        for b in BuiltIn::ALL {
            let robot = b.robot();
            let (id, alias) = b.names();
            assert_eq!((robot.id(), robot.spec().alias.as_str(), robot.built_in()), (id, alias, Some(b)));
            let Some((file, _)) = b.file() else { continue };
            let task = robot.task().unwrap_or_else(|e| panic!("{file}: {e}"));
            assert_eq!(robot.episode_steps(), task.episode_steps, "{file}");
            // Built-in files are parsed without their model: they index qpos, never by joint name.
            assert_eq!(task.unresolved_joint(), None, "{file}");
        }
    }
}
