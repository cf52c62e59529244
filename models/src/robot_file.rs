//! Robot files: a robot described by its MJCF and a small TOML file, format `gnrel-robot/1`.
//!
//! The reference, table by table, is `docs/robots.md`; the built-in robots' files are in
//! `robots/`, the worked example of a robot in no benchmark in `examples/robots/`. A robot
//! file is untrusted input: [`read`] takes a regular file of at most [`MAX_BYTES`], [`parse`]
//! turns it into a [`RobotSpec`] (unknown keys, wrong types, out-of-range or non-finite
//! numbers refused), [`check_model`] compiles its MJCF and checks every name and index it
//! gives against the model and the graph against the runtime's capacities. Every refusal is
//! [`Error::RobotFile`]: the file, the key, what is wrong.
//!
//! ```toml
//! format = "gnrel-robot/1"
//!
//! [robot]
//! name = "Ant-v5"                 # the id blobs, reports and --env use
//! alias = "ant"                   # optional; default: the name
//! mjcf = "gymnasium:ant.xml"      # or a path relative to this file
//!
//! [task]
//! template = "locomotion"          # or "reach", with [task.reach] instead of the forward reward
//! frame_skip = 5
//! episode_steps = 1000
//! keyframe = "home"               # optional: resets start from this MJCF keyframe
//! forward_reward = { weight = 1.0, velocity_of = "body:torso" }   # or "qpos[0]", "joint:rootx"
//! ctrl_cost = { weight = 0.5 }
//! contact_cost = { weight = 5e-4, clip = [-1.0, 1.0] }           # optional
//! healthy = { reward = 1.0, terminate_when_unhealthy = true, finite = true,
//!             ranges = [{ of = "qpos[2]", closed = [0.2, 1.0] }] }  # optional
//! reset_noise = { scale = 0.1, qpos = "uniform", qvel = "normal" }
//!
//! [observation]
//! exclude_qpos = 2
//! qvel_clip = 10.0                # optional
//! cfrc_ext = { clip = [-1.0, 1.0] }   # optional: contact forces of every body but the world
//! sensors = ["imu_gyro"]          # optional: named MJCF sensors
//!
//! [actions]                       # optional: actions around a keyframe's controls
//! center = "keyframe"
//! half_range = 0.6                # in each actuator's own units
//! fixed = { gripper = 255.0 }     # held at a control, out of the policy
//!
//! [components]                    # optional: body name = component name
//! torso = "body"
//! ```
use crate::error::Error;
use crate::robot::{ActionCenter, ActionLayout, Assets, Mjcf, ObsLayout, RobotSpec, Source};
use crate::task::{
    ContactCost, CtrlCostOf, Forward, Health, HealthRange, MAX_EPISODE_STEPS, Noise, Point, Position, Reach, StateRef, Task,
};
use mujoco_rs::prelude::MjtObjBase;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::Path;

/// The format line every robot file starts with.
pub const FORMAT: &str = "gnrel-robot/1";
/// The largest robot file read (64 KiB: a robot file is a few dozen lines).
pub const MAX_BYTES: u64 = 64 << 10;
/// The most named sensors one robot file observes.
pub const MAX_SENSORS: usize = 64;
/// The largest `frame_skip`.
pub const MAX_FRAME_SKIP: usize = 1000;

/// The typed refusal of `path` at `key`.
pub fn refuse(path: &Path, key: &str, why: impl Into<String>) -> Error {
    Error::RobotFile { path: path.to_owned(), key: key.to_owned(), why: why.into() }
}

/// Reads a robot file: a regular file of at most [`MAX_BYTES`] of UTF-8; its text and SHA-256.
pub fn read(path: &Path) -> Result<(String, [u8; 32]), Error> {
    let no = |why: String| refuse(path, "-", why);
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(no("no such file".into())),
        Err(e) => return Err(no(e.to_string())),
        Ok(m) if m.is_dir() => return Err(no("a directory, not a robot file".into())),
        Ok(m) if !m.is_file() => return Err(no("not a regular file (a FIFO or device is not read)".into())),
        Ok(m) if m.len() > MAX_BYTES => return Err(no(format!("{} bytes, more than the {MAX_BYTES} a robot file may have", m.len()))),
        Ok(_) => {}
    }
    let bytes = std::fs::read(path).map_err(|e| no(e.to_string()))?;
    if bytes.len() as u64 > MAX_BYTES {
        return Err(no(format!("more than the {MAX_BYTES} bytes a robot file may have")));
    }
    use sha2::Digest;
    let sha256: [u8; 32] = sha2::Sha256::digest(&bytes).into();
    let text = String::from_utf8(bytes).map_err(|_| no("not UTF-8 text (a robot file is TOML)".into()))?;
    Ok((text, sha256))
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    format: String,
    robot: RobotTable,
    task: TaskTable,
    observation: ObsTable,
    actions: Option<ActionsTable>,
    #[serde(default)]
    components: BTreeMap<String, String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ActionsTable {
    center: Option<String>,
    half_range: Option<f64>,
    #[serde(default)]
    fixed: BTreeMap<String, f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotTable {
    name: String,
    alias: Option<String>,
    mjcf: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TaskTable {
    template: String,
    frame_skip: usize,
    episode_steps: usize,
    keyframe: Option<String>,
    forward_reward: Option<ForwardTable>,
    reach: Option<ReachTable>,
    ctrl_cost: CtrlTable,
    contact_cost: Option<ContactTable>,
    healthy: Option<HealthyTable>,
    reset_noise: NoiseTable,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ReachTable {
    point: String,
    #[serde(deserialize_with = "exactly")]
    goal_low: [f64; 3],
    #[serde(deserialize_with = "exactly")]
    goal_high: [f64; 3],
    success_radius: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ForwardTable {
    weight: f64,
    velocity_of: String,
    target_velocity: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CtrlTable {
    weight: f64,
    of: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactTable {
    weight: f64,
    #[serde(deserialize_with = "exactly")]
    clip: [f64; 2],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct HealthyTable {
    reward: f64,
    terminate_when_unhealthy: bool,
    #[serde(default)]
    finite: bool,
    #[serde(default)]
    ranges: Vec<RangeTable>,
    #[serde(default)]
    ground_contact: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeTable {
    of: String,
    #[serde(default, deserialize_with = "exactly_some")]
    open: Option<[f64; 2]>,
    #[serde(default, deserialize_with = "exactly_some")]
    closed: Option<[f64; 2]>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NoiseTable {
    scale: f64,
    qpos: String,
    qvel: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ObsTable {
    #[serde(default)]
    exclude_qpos: usize,
    #[serde(default)]
    exclude: Vec<String>,
    qvel_clip: Option<f64>,
    cfrc_ext: Option<CfrcTable>,
    #[serde(default)]
    sensors: Vec<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CfrcTable {
    #[serde(default, deserialize_with = "exactly_some")]
    clip: Option<[f64; 2]>,
}

/// An array of exactly `N` numbers (serde's fixed arrays ignore what follows the `N`-th).
fn exactly<'de, D: serde::Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let v: Vec<f64> = Vec::deserialize(d)?;
    let n = v.len();
    v.try_into().map_err(|_| serde::de::Error::invalid_length(n, &format!("an array of {N} numbers").as_str()))
}

/// [`exactly`], of a key that may be left out.
fn exactly_some<'de, D: serde::Deserializer<'de>, const N: usize>(d: D) -> Result<Option<[f64; N]>, D::Error> {
    exactly(d).map(Some)
}

/// Parses a robot file's text into the robot's facts (no MJCF is read: [`check_model`] does
/// that). `path` names the file in errors and anchors a relative `mjcf`.
pub fn parse(text: &str, path: &Path, source: Source) -> Result<RobotSpec, Error> {
    let de = toml::Deserializer::parse(text).map_err(|e| toml_error(path, text, e))?;
    let file: File = serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        let inner = e.into_inner();
        refuse(path, if key == "." { "-" } else { &key }, toml_message(text, &inner))
    })?;
    let no = |key: &str, why: String| refuse(path, key, why);
    if file.format != FORMAT {
        return Err(no("format", format!("'{}' is not a format this gnrel reads (it reads \"{FORMAT}\")", file.format)));
    }
    let r = &file.robot;
    if !name_ok(&r.name) {
        return Err(no("robot.name", format!("'{}': 1–64 ASCII letters, digits, '-', '_' or '.'", r.name)));
    }
    let alias = r.alias.clone().unwrap_or_else(|| r.name.clone());
    if !name_ok(&alias) {
        return Err(no("robot.alias", format!("'{alias}': 1–64 ASCII letters, digits, '-', '_' or '.'")));
    }
    let mjcf = mjcf_of(&r.mjcf, path).map_err(|why| no("robot.mjcf", why))?;

    let (task, actions, reach_template) = task_of(&file.task, file.actions.as_ref(), path)?;
    let obs = obs_of(&file.observation, file.components, reach_template, path)?;
    let episode_steps = task.episode_steps;
    Ok(RobotSpec { id: r.name.clone(), alias, mjcf, obs, actions, task: Some(task), episode_steps, source })
}

/// `[task]` (and `[actions]`, whose centers may be the task's keyframe): the task, the action
/// layout, and whether it is the reach template.
fn task_of(t: &TaskTable, actions: Option<&ActionsTable>, path: &Path) -> Result<(Task, ActionLayout, bool), Error> {
    let no = |key: &str, why: String| refuse(path, key, why);
    let weight = |key: &str, w: f64| weight(path, key, w);
    let reach_template = match t.template.as_str() {
        "locomotion" => false,
        "reach" => true,
        other => return Err(no("task.template", format!("'{other}' is not a template (templates: locomotion, reach)"))),
    };
    if !(1..=MAX_FRAME_SKIP).contains(&t.frame_skip) {
        return Err(no("task.frame_skip", format!("{} is not in 1..={MAX_FRAME_SKIP}", t.frame_skip)));
    }
    if !(1..=MAX_EPISODE_STEPS).contains(&t.episode_steps) {
        return Err(no("task.episode_steps", format!("{} is not in 1..={}", t.episode_steps, MAX_EPISODE_STEPS)));
    }
    let forward = match (&t.forward_reward, reach_template) {
        (Some(f), false) => Forward {
            weight: weight("task.forward_reward.weight", f.weight)?,
            of: position_of(&f.velocity_of).map_err(|why| no("task.forward_reward.velocity_of", why))?,
            target: match f.target_velocity {
                Some(t) if !(t.is_finite() && t > 0.0 && t <= 100.0) => {
                    return Err(no("task.forward_reward.target_velocity", format!("{t} is not a velocity in (0, 100] m/s")));
                }
                t => t,
            },
        },
        (None, false) => return Err(no("task.forward_reward", "the locomotion template needs a forward reward".into())),
        (Some(_), true) => {
            return Err(no("task.forward_reward", "the reach template has no forward reward (its reward is −distance)".into()));
        }
        (None, true) => Forward { weight: 0.0, of: Position::Qpos(0), target: None },
    };
    let reach = match (&t.reach, reach_template) {
        (Some(r), true) => Some(reach_of(r, path)?),
        (None, true) => {
            return Err(no("task.reach", "the reach template needs [task.reach] (point, goal_low, goal_high, success_radius)".into()));
        }
        (Some(_), false) => return Err(no("task.reach", "[task.reach] belongs to the reach template".into())),
        (None, false) => None,
    };
    if reach_template && (t.healthy.is_some() || t.contact_cost.is_some()) {
        return Err(no(
            if t.healthy.is_some() { "task.healthy" } else { "task.contact_cost" },
            "the reach template has no health or contact cost".into(),
        ));
    }
    let ctrl_cost_weight = weight("task.ctrl_cost.weight", t.ctrl_cost.weight)?;
    if ctrl_cost_weight < 0.0 {
        return Err(no("task.ctrl_cost.weight", format!("{ctrl_cost_weight} is negative (a cost's weight is ≥ 0)")));
    }
    let contact_cost = match &t.contact_cost {
        None => None,
        Some(c) => {
            let w = weight("task.contact_cost.weight", c.weight)?;
            if w < 0.0 {
                return Err(no("task.contact_cost.weight", format!("{w} is negative (a cost's weight is ≥ 0)")));
            }
            Some(ContactCost { weight: w, clip: interval("task.contact_cost.clip", c.clip, path)? })
        }
    };
    let health = match &t.healthy {
        None => None,
        Some(h) => Some(health_of(h, path)?),
    };
    let n = &t.reset_noise;
    if !(n.scale.is_finite() && (0.0..=10.0).contains(&n.scale)) {
        return Err(no("task.reset_noise.scale", format!("{} is not in [0, 10]", n.scale)));
    }
    let ctrl_cost_of = match t.ctrl_cost.of.as_deref() {
        None | Some("ctrl") => CtrlCostOf::Ctrl,
        Some("offset") => CtrlCostOf::Offset,
        Some(other) => {
            return Err(no(
                "task.ctrl_cost.of",
                format!("'{other}': expected ctrl (Σ ctrl², gymnasium's) or offset (Σ (ctrl − the action's center)²)"),
            ));
        }
    };
    let keyframe = match &t.keyframe {
        None => None,
        Some(k) if k.is_empty() || k.len() > 64 || k.chars().any(char::is_control) => {
            return Err(no("task.keyframe", format!("{k:?}: a keyframe's name (1–64 characters)")));
        }
        Some(k) => Some(k.clone()),
    };
    let actions = actions_of(actions, keyframe.is_some(), path)?;
    let task = Task {
        frame_skip: t.frame_skip,
        episode_steps: t.episode_steps,
        forward,
        ctrl_cost_weight,
        ctrl_cost_of,
        keyframe,
        contact_cost,
        reset_noise_scale: n.scale,
        qpos_noise: noise(&n.qpos).map_err(|why| no("task.reset_noise.qpos", why))?,
        vel_noise: noise(&n.qvel).map_err(|why| no("task.reset_noise.qvel", why))?,
        health,
        reach,
    };
    Ok((task, actions, reach_template))
}

/// A robot's or a component's name: 1–64 ASCII letters, digits, '-', '_' or '.'.
fn name_ok(s: &str) -> bool {
    !s.is_empty() && s.len() <= 64 && s.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
}

/// A reward or cost weight: finite, at most 1e6 in magnitude.
fn weight(path: &Path, key: &str, w: f64) -> Result<f64, Error> {
    if w.is_finite() && w.abs() <= 1e6 {
        Ok(w)
    } else {
        Err(refuse(path, key, format!("{w} is not a finite weight of at most 1e6 in magnitude")))
    }
}

/// `[task.reach]` of the reach template.
fn reach_of(r: &ReachTable, path: &Path) -> Result<Reach, Error> {
    let no = |key: &str, why: String| refuse(path, key, why);
    let point = if let Some(b) = r.point.strip_prefix("body:").filter(|b| !b.is_empty()) {
        Point::Body(b.to_owned())
    } else if let Some(s) = r.point.strip_prefix("site:").filter(|s| !s.is_empty()) {
        Point::Site(s.to_owned())
    } else {
        return Err(no("task.reach.point", format!("'{}': expected body:NAME or site:NAME", r.point)));
    };
    for (k, (lo, hi)) in r.goal_low.iter().zip(&r.goal_high).enumerate() {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi && lo.abs() <= 1e3 && hi.abs() <= 1e3) {
            return Err(no("task.reach.goal_low", format!("axis {k}: [{lo}, {hi}] is not a finite interval within ±1000 m")));
        }
    }
    if !(r.success_radius.is_finite() && r.success_radius > 0.0 && r.success_radius <= 10.0) {
        return Err(no("task.reach.success_radius", format!("{} is not in (0, 10] m", r.success_radius)));
    }
    Ok(Reach { point, goal_low: r.goal_low, goal_high: r.goal_high, radius: r.success_radius })
}

/// `[task.healthy]`: when a locomotion task's robot is healthy.
fn health_of(h: &HealthyTable, path: &Path) -> Result<Health, Error> {
    let no = |key: &str, why: String| refuse(path, key, why);
    let mut ranges = Vec::with_capacity(h.ranges.len());
    for (i, r) in h.ranges.iter().enumerate() {
        let key = format!("task.healthy.ranges[{i}]");
        let of = state_ref(&r.of).map_err(|why| no(&format!("{key}.of"), why))?;
        let (bounds, closed) = match (r.open, r.closed) {
            (Some(b), None) => (b, false),
            (None, Some(b)) => (b, true),
            _ => {
                return Err(no(&key, "give exactly one of open = [lo, hi] (lo < x < hi) or closed = [lo, hi] (lo ≤ x ≤ hi)".into()));
            }
        };
        let [lo, hi] = bounds;
        if lo.is_nan() || hi.is_nan() || lo >= hi {
            return Err(no(&key, format!("[{lo}, {hi}] is not an interval (lo < hi, no NaN; ±inf allowed)")));
        }
        ranges.push(HealthRange { of, lo, hi, closed });
    }
    if ranges.is_empty() && !h.finite && h.ground_contact.is_empty() {
        return Err(no("task.healthy", "a healthy condition needs ranges, ground_contact or finite = true".into()));
    }
    for (i, b) in h.ground_contact.iter().enumerate() {
        if b.is_empty() || h.ground_contact[..i].contains(b) {
            return Err(no(&format!("task.healthy.ground_contact[{i}]"), format!("'{b}' is empty or given twice")));
        }
    }
    Ok(Health {
        healthy_reward: weight(path, "task.healthy.reward", h.reward)?,
        terminate_when_unhealthy: h.terminate_when_unhealthy,
        finite: h.finite,
        ranges,
        ground_contact: h.ground_contact.clone(),
    })
}

/// `[actions]`: how the policy's actions map to controls (`keyframe`: the task names one).
fn actions_of(a: Option<&ActionsTable>, keyframe: bool, path: &Path) -> Result<ActionLayout, Error> {
    let no = |key: &str, why: String| refuse(path, key, why);
    let Some(a) = a else { return Ok(ActionLayout::CTRL_RANGE) };
    let center = match a.center.as_deref() {
        None | Some("ctrlrange") => ActionCenter::CtrlRange,
        Some("keyframe") if keyframe => ActionCenter::Keyframe,
        Some("keyframe") => {
            return Err(no("actions.center", "'keyframe' needs task.keyframe (the keyframe whose controls are the centers)".into()));
        }
        Some(other) => return Err(no("actions.center", format!("'{other}': expected ctrlrange or keyframe"))),
    };
    if let Some(h) = a.half_range
        && !(h.is_finite() && h > 0.0 && h <= 1e6)
    {
        return Err(no("actions.half_range", format!("{h} is not a finite half-range in (0, 1e6]")));
    }
    for (name, c) in &a.fixed {
        if !(c.is_finite() && c.abs() <= 1e6) {
            return Err(no(&format!("actions.fixed.{name}"), format!("{c} is not a finite control of at most 1e6 in magnitude")));
        }
    }
    Ok(ActionLayout { center, half_range: a.half_range, fixed: a.fixed.iter().map(|(n, c)| (n.clone(), *c)).collect() })
}

/// `[observation]` and `[components]` (`goal`: the reach template observes its goal).
fn obs_of(o: &ObsTable, components: BTreeMap<String, String>, goal: bool, path: &Path) -> Result<ObsLayout, Error> {
    let no = |key: &str, why: String| refuse(path, key, why);
    if let Some(c) = o.qvel_clip
        && !(c.is_finite() && c > 0.0)
    {
        return Err(no("observation.qvel_clip", format!("{c} is not a finite bound > 0")));
    }
    if o.sensors.len() > MAX_SENSORS {
        return Err(no("observation.sensors", format!("{} sensors, more than the {MAX_SENSORS} a robot file observes", o.sensors.len())));
    }
    for (i, s) in o.sensors.iter().enumerate() {
        if s.is_empty() || o.sensors[..i].contains(s) {
            return Err(no(&format!("observation.sensors[{i}]"), format!("'{s}' is empty or given twice")));
        }
    }
    let cfrc_clip = match &o.cfrc_ext {
        Some(CfrcTable { clip: Some(c) }) => Some(interval("observation.cfrc_ext.clip", *c, path)?),
        _ => None,
    };
    let rename: Vec<(String, String)> = components.into_iter().collect();
    for (body, name) in &rename {
        if !name_ok(name) || name == "goal" {
            return Err(no(&format!("components.{body}"), format!("'{name}': 1–64 ASCII letters, digits, '-', '_' or '.' (not 'goal')")));
        }
    }
    Ok(ObsLayout {
        qpos_skip: o.exclude_qpos,
        qvel_clip: o.qvel_clip,
        cfrc_ext: o.cfrc_ext.is_some(),
        cfrc_clip,
        sensors: o.sensors.clone(),
        joints: Vec::new(),
        goal,
        rename,
        exclude: o.exclude.clone(),
    })
}

fn interval(key: &str, [lo, hi]: [f64; 2], path: &Path) -> Result<(f64, f64), Error> {
    if lo.is_nan() || hi.is_nan() || lo >= hi {
        return Err(refuse(path, key, format!("[{lo}, {hi}] is not an interval (lo < hi, no NaN)")));
    }
    Ok((lo, hi))
}

fn mjcf_of(text: &str, path: &Path) -> Result<Mjcf, String> {
    let package = |rest: &str, assets| -> Result<Mjcf, String> {
        let file = Path::new(rest);
        if rest.is_empty() || file.is_absolute() || file.components().any(|c| matches!(c, std::path::Component::ParentDir)) {
            return Err(format!("'{text}': a package file is a relative path inside its assets, without '..'"));
        }
        Ok(Mjcf::Package { assets, file: rest.to_owned() })
    };
    if let Some(rest) = text.strip_prefix("gymnasium:") {
        return package(rest, Assets::Gymnasium);
    }
    if let Some(rest) = text.strip_prefix("gymnasium-robotics:") {
        return package(rest, Assets::Robotics);
    }
    if let Some(rest) = text.strip_prefix("menagerie:") {
        return package(rest, Assets::Menagerie);
    }
    if text.is_empty() {
        return Err("empty: the MJCF file's path, relative to the robot file (or gymnasium:FILE)".into());
    }
    let dir = path.parent().unwrap_or(Path::new(""));
    Ok(Mjcf::Path(dir.join(text)))
}

/// `qpos[i]` → [`Position::Qpos`]; `joint:NAME` → [`Position::Joint`]; `body:NAME` →
/// [`Position::Body`].
fn position_of(text: &str) -> Result<Position, String> {
    if let Some(name) = text.strip_prefix("body:") {
        return if name.is_empty() { Err("body: needs a body name".into()) } else { Ok(Position::Body(name.to_owned())) };
    }
    if let Some(name) = text.strip_prefix("joint:") {
        return if name.is_empty() { Err("joint: needs a joint name".into()) } else { Ok(Position::Joint(name.to_owned())) };
    }
    index_of(text, "qpos").map(Position::Qpos).ok_or_else(|| format!("'{text}': expected qpos[INDEX], joint:NAME or body:NAME"))
}

/// `qpos[i]` → [`StateRef::Qpos`]; `joint:NAME` → [`StateRef::Joint`]; `state[i:]` →
/// [`StateRef::State`] (`[qpos, qvel][i..]`).
fn state_ref(text: &str) -> Result<StateRef, String> {
    if let Some(from) = text.strip_prefix("state[").and_then(|r| r.strip_suffix(":]")) {
        return from.parse().map(|from| StateRef::State { from }).map_err(|_| format!("'{text}': expected state[INDEX:]"));
    }
    if let Some(name) = text.strip_prefix("height:") {
        return if name.is_empty() { Err("height: needs a body name".into()) } else { Ok(StateRef::Height(name.to_owned())) };
    }
    if let Some(name) = text.strip_prefix("upright:") {
        return if name.is_empty() { Err("upright: needs a body name".into()) } else { Ok(StateRef::Upright(name.to_owned())) };
    }
    if let Some(name) = text.strip_prefix("joint:") {
        return if name.is_empty() { Err("joint: needs a joint name".into()) } else { Ok(StateRef::Joint(name.to_owned())) };
    }
    index_of(text, "qpos")
        .map(StateRef::Qpos)
        .ok_or_else(|| format!("'{text}': expected qpos[INDEX], joint:NAME, state[INDEX:], height:BODY or upright:BODY"))
}

/// The task with every `joint:NAME` replaced by its qpos index; the key and why of the first
/// joint that is not a slide or hinge of `model`.
fn resolve_joints(mut task: Task, model: &mujoco_rs::prelude::MjModel) -> Result<Task, (String, String)> {
    if let Position::Joint(name) = &task.forward.of {
        task.forward.of = Position::Qpos(joint_qpos(model, name).map_err(|why| ("task.forward_reward.velocity_of".to_owned(), why))?);
    }
    if let Some(h) = &mut task.health {
        for (i, r) in h.ranges.iter_mut().enumerate() {
            if let StateRef::Joint(name) = &r.of {
                r.of = StateRef::Qpos(joint_qpos(model, name).map_err(|why| (format!("task.healthy.ranges[{i}].of"), why))?);
            }
        }
    }
    Ok(task)
}

/// The qpos address of a named slide or hinge joint.
fn joint_qpos(model: &mujoco_rs::prelude::MjModel, name: &str) -> Result<usize, String> {
    let id = model.name_to_id(MjtObjBase::mjOBJ_JOINT, name).ok_or_else(|| format!("the model has no joint '{name}'"))?;
    match model.jnt_type()[id] {
        mujoco_rs::prelude::MjtJoint::mjJNT_SLIDE | mujoco_rs::prelude::MjtJoint::mjJNT_HINGE => Ok(model.jnt_qposadr()[id] as usize),
        other => Err(format!(
            "the joint '{name}' is a {other:?}: joint:NAME names a slide or hinge (use qpos[INDEX] for a coordinate of a free or ball joint)"
        )),
    }
}

fn index_of(text: &str, array: &str) -> Option<usize> {
    text.strip_prefix(array)?.strip_prefix('[')?.strip_suffix(']')?.parse().ok()
}

fn noise(text: &str) -> Result<Noise, String> {
    match text {
        "uniform" => Ok(Noise::Uniform),
        "normal" => Ok(Noise::Normal),
        _ => Err(format!("'{text}': expected uniform (U(−scale, scale)) or normal (scale · N(0, 1))")),
    }
}

fn toml_message(text: &str, e: &toml::de::Error) -> String {
    let at = e.span().map(|s| {
        let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
        format!(" (line {line})")
    });
    format!("{}{}", e.message().trim_end(), at.unwrap_or_default())
}

fn toml_error(path: &Path, text: &str, e: toml::de::Error) -> Error {
    refuse(path, "-", format!("not valid TOML: {}", toml_message(text, &e)))
}

/// Compiles the robot's MJCF and checks the file against it: every named body, joint and
/// sensor exists, every index is in range, every actuator drives a joint, and the graph fits
/// the runtime's capacities. Nothing is simulated.
pub fn check_model(mut spec: RobotSpec, path: &Path) -> Result<RobotSpec, Error> {
    let no = |key: &str, why: String| refuse(path, key, why);
    let mjcf_path = crate::sim::mjcf_path(&spec.mjcf)?;
    let model = crate::sim::load_xml(&mjcf_path).map_err(|e| no("robot.mjcf", e.to_string()))?;
    let m = model.ffi();
    let (nq, nv) = (m.nq as usize, m.nv as usize);
    if spec.obs.qpos_skip > nq {
        return Err(no("observation.exclude_qpos", format!("{} > the model's {nq} qpos coordinates", spec.obs.qpos_skip)));
    }
    let Some(task) = spec.task.take() else { return Ok(spec) };
    let task = resolve_joints(task, &model).map_err(|(key, why)| no(&key, why))?;
    match &task.forward.of {
        Position::Qpos(i) if *i >= nq => {
            return Err(no("task.forward_reward.velocity_of", format!("qpos[{i}]: the model has {nq} qpos coordinates")));
        }
        Position::Body(b) if model.name_to_id(MjtObjBase::mjOBJ_BODY, b).is_none() => {
            return Err(no("task.forward_reward.velocity_of", format!("the model has no body '{b}'")));
        }
        _ => {}
    }
    if let Some(h) = &task.health {
        for (i, r) in h.ranges.iter().enumerate() {
            let bad = match &r.of {
                StateRef::Qpos(q) => (*q >= nq).then(|| format!("qpos[{q}]: the model has {nq} qpos coordinates")),
                StateRef::Joint(_) => None,
                StateRef::State { from } => (*from >= nq + nv).then(|| format!("state[{from}:]: the state has {} elements", nq + nv)),
                StateRef::Height(b) | StateRef::Upright(b) => model
                    .name_to_id(MjtObjBase::mjOBJ_BODY, b)
                    .is_none_or(|id| id == 0)
                    .then(|| format!("the model has no body '{b}' (besides the world)")),
            };
            if let Some(why) = bad {
                return Err(no(&format!("task.healthy.ranges[{i}].of"), why));
            }
        }
        for (i, b) in h.ground_contact.iter().enumerate() {
            if model.name_to_id(MjtObjBase::mjOBJ_BODY, b).is_none_or(|id| id == 0) {
                return Err(no(&format!("task.healthy.ground_contact[{i}]"), format!("the model has no body '{b}' (besides the world)")));
            }
        }
    }
    if let Some(r) = &task.reach {
        let (kind, name, what) = match &r.point {
            Point::Body(b) => (MjtObjBase::mjOBJ_BODY, b, "body"),
            Point::Site(s) => (MjtObjBase::mjOBJ_SITE, s, "site"),
        };
        if model.name_to_id(kind, name).is_none() {
            return Err(no("task.reach.point", format!("the model has no {what} '{name}'")));
        }
    }
    for (name, _) in &spec.actions.fixed {
        if model.name_to_id(MjtObjBase::mjOBJ_ACTUATOR, name).is_none() {
            return Err(no(&format!("actions.fixed.{name}"), format!("the model has no actuator '{name}'")));
        }
    }
    if let Some(key) = &task.keyframe
        && model.name_to_id(MjtObjBase::mjOBJ_KEY, key).is_none()
    {
        return Err(no("task.keyframe", format!("the model has no keyframe '{key}'")));
    }
    for (i, s) in spec.obs.sensors.iter().enumerate() {
        if model.name_to_id(MjtObjBase::mjOBJ_SENSOR, s).is_none() {
            return Err(no(&format!("observation.sensors[{i}]"), format!("the model has no sensor '{s}'")));
        }
    }
    for (body, _) in &spec.obs.rename {
        if model.name_to_id(MjtObjBase::mjOBJ_BODY, body).is_none_or(|b| b == 0) {
            return Err(no(&format!("components.{body}"), format!("the model has no body '{body}' (besides the world)")));
        }
    }
    let graph =
        crate::graph::RobotGraph::from_model(&model, &spec.id, &spec.obs, &spec.actions, task.keyframe.as_deref()).map_err(|e| {
            let key = match &e {
                Error::UnsupportedModel(w) if w.starts_with("observation.exclude") => "observation.exclude",
                Error::UnsupportedModel(w) if w.contains("actuator") => "robot.mjcf (actuators)",
                Error::UnsupportedModel(w) if w.contains("sensor") => "observation.sensors",
                _ => "robot.mjcf",
            };
            no(key, e.to_string())
        })?;
    if graph.actions.is_empty() {
        return Err(no("robot.mjcf (actuators)", "the model has no actuator: there is nothing to control".into()));
    }
    graph.fits_runtime().map_err(|why| no("robot.mjcf", why))?;
    // A fault names its component: two components of one name would make that ambiguous.
    for (i, c) in graph.components.iter().enumerate() {
        if graph.components[..i].iter().any(|d| d.name == c.name) {
            let key = spec
                .obs
                .rename
                .iter()
                .find(|(_, to)| *to == c.name)
                .map_or("robot.mjcf".to_owned(), |(body, _)| format!("components.{body}"));
            return Err(no(&key, format!("two components are named '{}' (component names must be distinct)", c.name)));
        }
    }
    spec.task = Some(task);
    Ok(spec)
}
