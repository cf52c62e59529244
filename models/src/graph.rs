//! [`RobotGraph`]: the graph view of a compiled MuJoCo model.
//!
//! # Construction
//! Built from the *compiled* [`MjModel`] (body tree, joint types, qpos/qvel addresses,
//! actuator transmissions), so MJCF defaults, includes and `childclass` are already resolved.
//!
//! * **Nodes**: every body, the world (node 0) included; node `i` is body `i`.
//! * **Edges**: one per non-world body `b`, directed parent → child (sender = parent node,
//!   receiver = `b`); edge `b − 1` belongs to body `b`. Its features are the qpos and qvel of
//!   `b`'s joints; a body without joints is *welded* to its parent and its edge carries zeros.
//! * **Components** (what relevance and faults are reported for): every non-world body with its
//!   joints; component `b − 1` is body `b`, named from the MJCF (an unnamed body takes the
//!   name of its single joint, else `body<id>`). The torso component owns the root joints.
//!   A task that observes a list of joints (the Fetch arm) has as components only the bodies
//!   whose joints it observes (body order), since the others would only ever carry zero
//!   relevance; they stay nodes and edges of the graph.
//! * **Goal** (the Fetch arm): the goal's three coordinates are node features of the **world
//!   node**, reported as the last component, `goal`. A node rather than a global input: the
//!   network has no global input, so the blob and the runtime stay as they are, and the goal
//!   is a point fixed in the world frame. In this GN the edge layers see only edge features,
//!   so the goal enters through the world node's node layer and meets the joints' state in
//!   the global layers of both blocks and in the head.
//!
//! # Edge feature layout, padding and masking
//! All edges share one feature width `F = Q + V`, where `Q` is the largest number of qpos
//! coordinates and `V` the largest number of qvel coordinates of any one body's joints
//! (HalfCheetah/Walker2d/Hopper: the torso's rootx/rootz/rooty, so `Q = V = 3`, `F = 6`).
//! Slots `0..Q` hold the body's qpos coordinates and slots `Q..F` its qvel coordinates, each
//! in joint order then coordinate order; unused slots are **padding** (always 0). A qpos
//! coordinate that the observation leaves out (rootx with
//! `exclude_current_positions_from_observation`) keeps its slot but is **masked** (always 0),
//! so a slot means the same coordinate on every step. Welded edges are all padding.
//!
//! Node features are the body's entries of the observation other than joint state: for Ant-v5
//! the six `cfrc_ext` contact-force values of every body but the world; none for the planar
//! robots (node width 0).
//!
//! # Maps
//! [`RobotGraph::obs`] maps every observation index to exactly one component and one graph
//! slot (edge or node feature); [`RobotGraph::actions`] maps every action index to its
//! actuator, the joint it drives and that joint's component.
use crate::error::Error;
use crate::robot::{ActionCenter, ActionLayout, ObsLayout, Robot};
use mujoco_rs::prelude::*;
use serde::Serialize;

/// A body.
#[derive(Clone, Debug, Serialize)]
pub struct Node {
    /// MuJoCo body id (equal to the node index).
    pub body: usize,
    /// Body name (see the module docs for unnamed bodies).
    pub name: String,
    /// Component index of this body; `None` for the world (unless it carries a goal) and for
    /// bodies nothing of which is observed.
    pub component: Option<usize>,
}

/// The kind of a joint, with its qpos/qvel sizes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum JointKind {
    /// 7 qpos (position, quaternion), 6 qvel.
    Free,
    /// 4 qpos (quaternion), 3 qvel.
    Ball,
    /// 1 qpos, 1 qvel.
    Slide,
    /// 1 qpos, 1 qvel.
    Hinge,
}

impl JointKind {
    /// Number of qpos coordinates.
    pub fn nq(self) -> usize {
        match self {
            JointKind::Free => 7,
            JointKind::Ball => 4,
            JointKind::Slide | JointKind::Hinge => 1,
        }
    }
    /// Number of qvel coordinates.
    pub fn nv(self) -> usize {
        match self {
            JointKind::Free => 6,
            JointKind::Ball => 3,
            JointKind::Slide | JointKind::Hinge => 1,
        }
    }
    fn qpos_suffix(self, k: usize) -> &'static str {
        const FREE: [&str; 7] = [":x", ":y", ":z", ":qw", ":qx", ":qy", ":qz"];
        const BALL: [&str; 4] = [":qw", ":qx", ":qy", ":qz"];
        match self {
            JointKind::Free => FREE[k],
            JointKind::Ball => BALL[k],
            JointKind::Slide | JointKind::Hinge => "",
        }
    }
    fn qvel_suffix(self, k: usize) -> &'static str {
        const FREE: [&str; 6] = [":vx", ":vy", ":vz", ":wx", ":wy", ":wz"];
        const BALL: [&str; 3] = [":wx", ":wy", ":wz"];
        match self {
            JointKind::Free => FREE[k],
            JointKind::Ball => BALL[k],
            JointKind::Slide | JointKind::Hinge => "",
        }
    }
}

/// A joint of the model.
#[derive(Clone, Debug, Serialize)]
pub struct Joint {
    /// MuJoCo joint id.
    pub id: usize,
    /// Joint name (`joint<id>` if unnamed).
    pub name: String,
    /// Joint type.
    pub kind: JointKind,
    /// First qpos address.
    pub qpos_adr: usize,
    /// First qvel (dof) address.
    pub qvel_adr: usize,
}

/// A parent → child link.
#[derive(Clone, Debug, Serialize)]
pub struct Edge {
    /// Sender node (the parent body).
    pub sender: usize,
    /// Receiver node (the child body).
    pub receiver: usize,
    /// The child's joints; empty for a welded link.
    pub joints: Vec<Joint>,
}

impl Edge {
    /// Whether the child is welded to its parent (no joints, all-zero features).
    pub fn welded(&self) -> bool {
        self.joints.is_empty()
    }
}

/// What relevance and faults are reported for: a body with its joints.
#[derive(Clone, Debug, Serialize)]
pub struct Component {
    /// Component name.
    pub name: String,
    /// Its node (body id).
    pub node: usize,
    /// Observation indices that belong to this component, ascending.
    pub obs: Vec<usize>,
}

/// Where an observation element comes from in the simulation state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum ObsSource {
    /// `qpos[adr]`.
    Qpos(usize),
    /// `qvel[adr]` (clipped where the environment clips).
    Qvel(usize),
    /// `cfrc_ext[body][k]`.
    CfrcExt {
        /// Body id.
        body: usize,
        /// Index 0..6.
        k: usize,
    },
    /// Coordinate `k` of the task's goal position (x, y, z).
    Goal(usize),
    /// `sensordata[adr]`: element `k` of a named MJCF sensor.
    Sensor {
        /// MuJoCo sensor id.
        sensor: usize,
        /// Index within the sensor's reading.
        k: usize,
    },
}

/// Where an observation element goes in the graph's input features.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
pub enum Slot {
    /// Feature `slot` of edge `edge`.
    Edge {
        /// Edge index.
        edge: usize,
        /// Feature slot.
        slot: usize,
    },
    /// Feature `slot` of node `node`.
    Node {
        /// Node index.
        node: usize,
        /// Feature slot.
        slot: usize,
    },
}

/// One observation element.
#[derive(Clone, Debug, Serialize)]
pub struct ObsFeature {
    /// Human-readable label, e.g. `bthigh` or `torso/rootz`, `torso/rooty(vel)`.
    pub label: String,
    /// The component it belongs to.
    pub component: usize,
    /// Its source in the simulation state.
    pub source: ObsSource,
    /// Its place in the graph.
    pub slot: Slot,
}

/// What kind of actuator an action element drives: what its control means and how it fails
/// (docs/faults.md, "Actuator kinds").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum ActuatorKind {
    /// Force = gain · control (`<motor>`, or `<general>` without a bias): the control is a
    /// torque (or force) in gear units.
    Motor,
    /// A position servo (`<position>`, or `<general>` with bias `[0, −kp, −kv]`): force =
    /// kp · (control − q) − kv · q̇, the control a target angle.
    Position,
    /// A velocity servo (`<velocity>`): force = kv · (control − q̇), the control a target
    /// velocity.
    Velocity,
    /// Any other gain/bias actuator without activation dynamics: force = gain · control + bias,
    /// gain and bias affine in the actuator's length and velocity.
    General,
    /// An actuator with activation dynamics (a filter, an integrator, a muscle): its force is
    /// not a function of the state and control alone, so only `stuck` and `locked` apply.
    Dynamic,
    /// The Fetch arm's joint-space servo, written in Rust ([`crate::env::fetch`]): a target
    /// offset per unit control.
    TaskServo,
}

impl ActuatorKind {
    /// The kind of actuator `u` of `model`.
    pub fn of(model: &MjModel, u: usize) -> Self {
        let (dyn_t, gain_t, bias_t) = (model.actuator_dyntype()[u], model.actuator_gaintype()[u], model.actuator_biastype()[u]);
        let (g, b) = (model.actuator_gainprm()[u], model.actuator_biasprm()[u]);
        if dyn_t != MjtDyn::mjDYN_NONE {
            return ActuatorKind::Dynamic;
        }
        match (gain_t, bias_t) {
            (MjtGain::mjGAIN_FIXED, MjtBias::mjBIAS_NONE) => ActuatorKind::Motor,
            (MjtGain::mjGAIN_FIXED, MjtBias::mjBIAS_AFFINE) if b[0] == 0.0 && b[1] == -g[0] && g[0] != 0.0 => ActuatorKind::Position,
            (MjtGain::mjGAIN_FIXED, MjtBias::mjBIAS_AFFINE) if b[0] == 0.0 && b[1] == 0.0 && b[2] == -g[0] && g[0] != 0.0 => {
                ActuatorKind::Velocity
            }
            (MjtGain::mjGAIN_FIXED | MjtGain::mjGAIN_AFFINE, MjtBias::mjBIAS_NONE | MjtBias::mjBIAS_AFFINE) => ActuatorKind::General,
            _ => ActuatorKind::Dynamic,
        }
    }

    /// Its name as documented (`motor`, `position`, …).
    pub fn name(self) -> &'static str {
        match self {
            ActuatorKind::Motor => "motor",
            ActuatorKind::Position => "position servo",
            ActuatorKind::Velocity => "velocity servo",
            ActuatorKind::General => "general actuator",
            ActuatorKind::Dynamic => "actuator with activation dynamics",
            ActuatorKind::TaskServo => "joint servo",
        }
    }
}

/// What an actuator acts through.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Transmission {
    /// A joint (`joint=`): its force is a joint torque or force.
    Joint,
    /// A tendon (`tendon=`: a gripper's fingers coupled by a fixed tendon); the action element
    /// belongs to the body of the tendon's first joint.
    Tendon,
    /// A site (`site=`); the action element belongs to the site's body.
    Site,
}

/// One action element.
#[derive(Clone, Debug, Serialize)]
pub struct ActionMap {
    /// Actuator name (the driven joint's name if the actuator is unnamed).
    pub actuator: String,
    /// Name of the joint it drives.
    pub joint: String,
    /// Component of that joint.
    pub component: usize,
    /// Control range `[lo, hi]`.
    pub ctrl_range: [f64; 2],
    /// Actuator gear: torque per unit control (a motor), or radians of servo target offset per
    /// unit control (the Fetch arm's joint servo).
    pub gear: f64,
    /// What kind of actuator it is.
    pub kind: ActuatorKind,
    /// The MuJoCo actuator (`None` for the Fetch arm's Rust servo).
    pub index: Option<usize>,
    /// What it acts through.
    pub transmission: Transmission,
    /// The qpos and qvel (dof) address of the joint it drives.
    pub joint_adr: (usize, usize),
}

/// The graph view of a robot (see the module docs).
#[derive(Clone, Debug, Serialize)]
pub struct RobotGraph {
    /// The gymnasium id of the robot.
    pub robot: String,
    /// Nodes, indexed by body id.
    pub nodes: Vec<Node>,
    /// Edges; edge `e` leads to node `e + 1`.
    pub edges: Vec<Edge>,
    /// Components; component `c` is node `c + 1`.
    pub components: Vec<Component>,
    /// Observation index → feature.
    pub obs: Vec<ObsFeature>,
    /// Action index → actuator.
    pub actions: Vec<ActionMap>,
    /// Qpos slots per edge (`Q`).
    pub edge_qpos_slots: usize,
    /// Feature width of every edge (`F = Q + V`).
    pub edge_width: usize,
    /// Feature width of every node.
    pub node_width: usize,
    /// SHA-256 of the robot file, for a robot from a user's file (recorded in its blobs).
    #[serde(skip)]
    pub robot_file: Option<[u8; 32]>,
    /// SHA-256 of the physical content of the compiled model the graph was built on
    /// ([`crate::sim::physics_sha256`], recorded in its blobs as the model they were trained on).
    #[serde(skip)]
    pub model: Option<[u8; 32]>,
    /// The elements of the environment's raw observation (`qpos[skip..]`, `qvel`, contact
    /// forces, sensors, goal) that the observation keeps: `None` when it keeps them all; else one
    /// flag per raw element (a robot file's `observation.exclude`).
    #[serde(skip)]
    pub kept: Option<Vec<bool>>,
}

fn name_or(model: &MjModel, kind: MjtObjBase, id: usize, fallback: impl FnOnce() -> String) -> String {
    match model.id_to_name(kind, id) {
        Some(n) if !n.is_empty() => n.to_owned(),
        _ => fallback(),
    }
}

impl RobotGraph {
    /// Loads the robot's model from the installed assets and builds its graph.
    pub fn for_robot(robot: &Robot) -> Result<Self, Error> {
        Self::of_robot(&*crate::sim::load_robot(robot)?, robot)
    }

    /// The graph of `robot` on its compiled (possibly changed) model.
    pub fn of_robot(model: &MjModel, robot: &Robot) -> Result<Self, Error> {
        let spec = robot.spec();
        let mut g = Self::from_model(model, robot.id(), &spec.obs, &spec.actions, spec.task.as_ref().and_then(|t| t.keyframe.as_deref()))?;
        g.robot_file = robot.file_sha256();
        g.model = Some(crate::sim::physics_sha256(model));
        Ok(g)
    }

    /// Builds the graph of a compiled model whose observation follows `layout` and whose
    /// actions follow `action_layout` (centered on `keyframe`'s controls where it says so): the
    /// body tree, the observation map, the components and the action map.
    pub fn from_model(
        model: &MjModel,
        robot: &str,
        layout: &ObsLayout,
        action_layout: &ActionLayout,
        keyframe: Option<&str>,
    ) -> Result<Self, Error> {
        let m = model.ffi();
        if (m.nbody as usize) < 2 {
            return Err(Error::UnsupportedModel("the model has no body besides the world".into()));
        }
        if layout.qpos_skip > m.nq as usize {
            return Err(Error::UnsupportedModel(format!("qpos_skip {} > nq {}", layout.qpos_skip, m.nq)));
        }
        let (mut nodes, edges) = body_tree(model)?;
        let q_slots = edges.iter().map(|e| e.joints.iter().map(|j| j.kind.nq()).sum::<usize>()).max().unwrap_or(0);
        let v_slots = edges.iter().map(|e| e.joints.iter().map(|j| j.kind.nv()).sum::<usize>()).max().unwrap_or(0);
        let sensors = sensor_bodies(model, &nodes, &layout.sensors)?;
        let cfrc_width = if layout.cfrc_ext { 6 } else { 0 };
        let mut per_body = vec![cfrc_width; nodes.len()];
        for s in &sensors {
            per_body[s.body] += s.dim;
        }
        let node_width = per_body.iter().copied().max().unwrap_or(0).max(cfrc_width).max(if layout.goal { 3 } else { 0 });
        let obs = obs_map(model, layout, &nodes, &edges, q_slots, &sensors)?;
        // Elements left out by label keep their graph slot, masked (always 0), as a leading qpos
        // coordinate left out does.
        let (obs, kept) = if layout.exclude.is_empty() {
            (obs, None)
        } else {
            if let Some(missing) = layout.exclude.iter().find(|e| !obs.iter().any(|(_, f)| f.label == **e)) {
                return Err(Error::UnsupportedModel(format!(
                    "observation.exclude: no observation element is labelled '{missing}' (gnrel graph lists the labels)"
                )));
            }
            let kept: Vec<bool> = obs.iter().map(|(_, f)| !layout.exclude.contains(&f.label)).collect();
            (obs.into_iter().zip(&kept).filter(|(_, k)| **k).map(|(o, _)| o).collect(), Some(kept))
        };
        let (components, obs) = assign_components(layout, &mut nodes, obs);
        let actions =
            if layout.joints.is_empty() { action_map(model, &nodes, action_layout, keyframe)? } else { servo_map(layout, &nodes, &edges) };
        Ok(RobotGraph {
            robot: robot.to_owned(),
            nodes,
            edges,
            components,
            obs,
            actions,
            edge_qpos_slots: q_slots,
            edge_width: q_slots + v_slots,
            node_width,
            robot_file: None,
            model: None,
            kept,
        })
    }

    /// Whether the graph fits the host runtime's capacities ([`gnrel_runtime::host`]); what
    /// does not, named with the capacity, if not.
    pub fn fits_runtime(&self) -> Result<(), String> {
        use gnrel_runtime::host::{MAX_ACTIONS, MAX_EDGES, MAX_FEATURES, MAX_NODES, MAX_OBS};
        let checks = [
            ("bodies (graph nodes, the world included)", self.nodes.len(), MAX_NODES, "MAX_NODES"),
            ("links (graph edges)", self.edges.len(), MAX_EDGES, "MAX_EDGES"),
            ("features per edge (the joints' qpos and qvel of one body)", self.edge_width, MAX_FEATURES, "MAX_FEATURES"),
            ("features per node (contact forces and sensors of one body)", self.node_width, MAX_FEATURES, "MAX_FEATURES"),
            ("actuators (action elements)", self.actions.len(), MAX_ACTIONS, "MAX_ACTIONS"),
            ("components", self.components.len(), MAX_NODES, "MAX_NODES"),
            ("observation elements", self.obs.len(), MAX_OBS, "MAX_OBS"),
        ];
        // Every capacity the graph exceeds, not only the first.
        let over: Vec<String> = checks
            .iter()
            .filter(|(_, n, cap, _)| n > cap)
            .map(|(what, n, cap, name)| format!("{n} {what}: the runtime holds at most {cap} (gnrel_runtime::host::{name})"))
            .collect();
        if over.is_empty() { Ok(()) } else { Err(over.join("; ")) }
    }

    /// Index of a component by name.
    pub fn component(&self, name: &str) -> Result<usize, Error> {
        self.components.iter().position(|c| c.name == name).ok_or_else(|| Error::UnknownComponent {
            robot: self.robot.clone(),
            name: name.to_owned(),
            valid: self.components.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// Index of an action element by actuator (or joint) name.
    pub fn actuator(&self, name: &str) -> Result<usize, Error> {
        self.actions.iter().position(|a| a.actuator == name || a.joint == name).ok_or_else(|| Error::UnknownActuator {
            robot: self.robot.clone(),
            name: name.to_owned(),
            valid: self.actions.iter().map(|a| a.actuator.as_str()).collect::<Vec<_>>().join(", "),
        })
    }

    /// Scatters a flat observation into edge and node feature matrices (row-major,
    /// `edges × edge_width` and `nodes × node_width`), zero in padding and masked slots.
    pub fn scatter(&self, obs: &[f64], edge_feats: &mut Vec<f64>, node_feats: &mut Vec<f64>) {
        edge_feats.clear();
        edge_feats.resize(self.edges.len() * self.edge_width, 0.0);
        node_feats.clear();
        node_feats.resize(self.nodes.len() * self.node_width, 0.0);
        for (f, &x) in self.obs.iter().zip(obs) {
            match f.slot {
                Slot::Edge { edge, slot } => edge_feats[edge * self.edge_width + slot] = x,
                Slot::Node { node, slot } => node_feats[node * self.node_width + slot] = x,
            }
        }
    }

    /// Graphviz DOT text: nodes labelled with their names, edges with their joints, each
    /// component's sensors (its observation features) and every actuator with its kind, attached
    /// to the body they read and drive.
    pub fn to_dot(&self) -> String {
        let mut s = format!("digraph \"{}\" {{\n  rankdir=TB;\n  node [shape=box, style=rounded];\n", self.robot);
        for n in &self.nodes {
            let shape = if n.component.is_none() { ", shape=ellipse" } else { "" };
            s += &format!("  n{} [label=\"{}\"{shape}];\n", n.body, n.name);
        }
        for e in &self.edges {
            let label = if e.welded() {
                "welded".to_owned()
            } else {
                e.joints.iter().map(|j| format!("{} ({:?})", j.name, j.kind).to_lowercase()).collect::<Vec<_>>().join("\\n")
            };
            let style = if e.welded() { ", style=dashed" } else { "" };
            s += &format!("  n{} -> n{} [label=\"{label}\"{style}];\n", e.sender, e.receiver);
        }
        // Each component's sensors (its observation features, blue) and each actuator (orange,
        // with its kind), attached to the body they read and drive.
        const LISTED: usize = 6;
        let body = |c: usize| self.nodes.iter().find(|n| n.component == Some(c)).map_or(0, |n| n.body);
        for (c, comp) in self.components.iter().enumerate() {
            let labels: Vec<&str> = self.obs.iter().filter(|f| f.component == c).map(|f| f.label.as_str()).collect();
            if labels.is_empty() {
                continue;
            }
            let more = labels.len().saturating_sub(LISTED);
            let mut text = format!("{} sensor{}: ", labels.len(), if labels.len() == 1 { "" } else { "s" });
            text += &labels[..labels.len().min(LISTED)].join("\\n");
            if more > 0 {
                text += &format!("\\n… {more} more");
            }
            s += &format!("  s{c} [label=\"{text}\", shape=note, color=\"#3465a4\", fontcolor=\"#204a87\", fontsize=10];\n");
            s += &format!("  s{c} -> n{} [color=\"#3465a4\", style=dotted, arrowhead=dot, tooltip=\"{}\"];\n", body(c), comp.name);
        }
        for (i, a) in self.actions.iter().enumerate() {
            s += &format!(
                "  a{i} [label=\"action {i}: {}\\n{}\", shape=box, style=filled, fillcolor=\"#fcd9a8\", color=\"#ce5c00\", fontsize=10];\n",
                a.actuator,
                a.kind.name()
            );
            s += &format!("  a{i} -> n{} [color=\"#ce5c00\", label=\"{}\", fontsize=9];\n", body(a.component), a.joint);
        }
        s + "}\n"
    }
}

/// Nodes (every body, the world first) and edges (parent → child, with the child's joints).
fn body_tree(model: &MjModel) -> Result<(Vec<Node>, Vec<Edge>), Error> {
    let parent = model.body_parentid();
    let (jnt_adr, jnt_num) = (model.body_jntadr(), model.body_jntnum());
    let (jnt_type, qpos_adr, dof_adr) = (model.jnt_type(), model.jnt_qposadr(), model.jnt_dofadr());

    let joint = |j: usize| -> Joint {
        let kind = match jnt_type[j] {
            MjtJoint::mjJNT_FREE => JointKind::Free,
            MjtJoint::mjJNT_BALL => JointKind::Ball,
            MjtJoint::mjJNT_SLIDE => JointKind::Slide,
            MjtJoint::mjJNT_HINGE => JointKind::Hinge,
        };
        Joint {
            id: j,
            name: name_or(model, MjtObjBase::mjOBJ_JOINT, j, || format!("joint{j}")),
            kind,
            qpos_adr: qpos_adr[j] as usize,
            qvel_adr: dof_adr[j] as usize,
        }
    };

    let nbody = model.ffi().nbody as usize;
    let mut nodes = Vec::with_capacity(nbody);
    let mut edges = Vec::with_capacity(nbody - 1);
    for b in 0..nbody {
        let joints: Vec<Joint> =
            if jnt_num[b] > 0 { (jnt_adr[b] as usize..(jnt_adr[b] + jnt_num[b]) as usize).map(joint).collect() } else { Vec::new() };
        let name = name_or(model, MjtObjBase::mjOBJ_BODY, b, || match joints.as_slice() {
            [only] => only.name.clone(),
            _ => format!("body{b}"),
        });
        nodes.push(Node { body: b, name, component: None });
        if b > 0 {
            let p = parent[b] as usize;
            if p >= b {
                return Err(Error::UnsupportedModel(format!("body {b} has parent {p} >= {b}")));
            }
            edges.push(Edge { sender: p, receiver: b, joints });
        } else if !joints.is_empty() {
            return Err(Error::UnsupportedModel("the world body has joints".into()));
        }
    }
    Ok((nodes, edges))
}

/// Where each observed coordinate of a joint goes in the observation vector: gymnasium v5's
/// `qpos[skip..]` then `qvel`, or, with an explicit joint list, those joints' qpos in list order
/// then their qvel.
struct ObsIndex {
    /// Observation length of the joint state.
    joint_state: usize,
    /// `(joint id, first qpos index, first qvel index)` of every joint of an explicit list.
    listed: Vec<(usize, usize, usize)>,
    qpos_skip: usize,
    n_qpos_obs: usize,
}

impl ObsIndex {
    fn new(model: &MjModel, layout: &ObsLayout, edges: &[Edge]) -> Result<Self, Error> {
        let (nq, nv) = (model.ffi().nq as usize, model.ffi().nv as usize);
        if layout.joints.is_empty() {
            let n_qpos_obs = nq - layout.qpos_skip;
            return Ok(ObsIndex { joint_state: n_qpos_obs + nv, listed: Vec::new(), qpos_skip: layout.qpos_skip, n_qpos_obs });
        }
        let joints: Vec<&Joint> = edges.iter().flat_map(|e| &e.joints).collect();
        let mut found = Vec::with_capacity(layout.joints.len());
        for name in &layout.joints {
            let j = joints
                .iter()
                .find(|j| j.name == *name)
                .ok_or_else(|| Error::UnsupportedModel(format!("the observed joint {name} is not in the model")))?;
            found.push(*j);
        }
        let total_q: usize = found.iter().map(|j| j.kind.nq()).sum();
        let total_v: usize = found.iter().map(|j| j.kind.nv()).sum();
        let (mut q, mut v) = (0, total_q);
        let mut listed = Vec::with_capacity(found.len());
        for j in found {
            listed.push((j.id, q, v));
            q += j.kind.nq();
            v += j.kind.nv();
        }
        Ok(ObsIndex { joint_state: total_q + total_v, listed, qpos_skip: 0, n_qpos_obs: 0 })
    }

    /// Observation index of coordinate `k` of joint `j`'s qpos (`vel` false) or qvel.
    fn of(&self, j: &Joint, vel: bool, k: usize) -> Option<usize> {
        if self.listed.is_empty() {
            if vel { Some(self.n_qpos_obs + j.qvel_adr + k) } else { (j.qpos_adr + k).checked_sub(self.qpos_skip) }
        } else {
            let &(_, q, v) = self.listed.iter().find(|(id, _, _)| *id == j.id)?;
            Some(if vel { v + k } else { q + k })
        }
    }
}

/// Every observation element's body (its node), graph slot and source, in gymnasium's order;
/// `component` is filled in by [`assign_components`].
fn obs_map(
    model: &MjModel,
    layout: &ObsLayout,
    nodes: &[Node],
    edges: &[Edge],
    q_slots: usize,
    sensors: &[SensorAt],
) -> Result<Vec<(usize, ObsFeature)>, Error> {
    let nbody = model.ffi().nbody as usize;
    let index = ObsIndex::new(model, layout, edges)?;
    let cfrc = if layout.cfrc_ext { 6 * (nbody - 1) } else { 0 };
    let n_sensor: usize = sensors.iter().map(|s| s.dim).sum();
    let obs_len = index.joint_state + cfrc + n_sensor + if layout.goal { 3 } else { 0 };
    let mut obs: Vec<Option<(usize, ObsFeature)>> = vec![None; obs_len];
    let mut place = |idx: usize, body: usize, feature: ObsFeature| -> Result<(), Error> {
        match obs.get_mut(idx) {
            Some(slot @ None) => {
                *slot = Some((body, feature));
                Ok(())
            }
            _ => Err(Error::UnsupportedModel(format!("observation index {idx} mapped twice or out of range"))),
        }
    };
    for (e, edge) in edges.iter().enumerate() {
        let body = &nodes[edge.receiver].name;
        let (mut qs, mut vs) = (0, q_slots);
        for j in &edge.joints {
            // Per joint: its qpos coordinates, then its qvel coordinates.
            let coords = (0..j.kind.nq()).map(|k| (false, k)).chain((0..j.kind.nv()).map(|k| (true, k)));
            for (vel, k) in coords {
                // A coordinate left out of the observation keeps its (masked) slot.
                let (label, source, slot) = if vel {
                    vs += 1;
                    (format!("{body}/{}{}(vel)", j.name, j.kind.qvel_suffix(k)), ObsSource::Qvel(j.qvel_adr + k), vs - 1)
                } else {
                    qs += 1;
                    (format!("{body}/{}{}", j.name, j.kind.qpos_suffix(k)), ObsSource::Qpos(j.qpos_adr + k), qs - 1)
                };
                if let Some(i) = index.of(j, vel, k) {
                    place(i, edge.receiver, ObsFeature { label, component: 0, source, slot: Slot::Edge { edge: e, slot } })?;
                }
            }
        }
    }
    if layout.cfrc_ext {
        for b in 1..nbody {
            for k in 0..6 {
                place(
                    index.joint_state + 6 * (b - 1) + k,
                    b,
                    ObsFeature {
                        label: format!("{}/cfrc_ext[{k}]", nodes[b].name),
                        component: 0,
                        source: ObsSource::CfrcExt { body: b, k },
                        slot: Slot::Node { node: b, slot: k },
                    },
                )?;
            }
        }
    }
    // Named sensors: node features of their body, after its contact forces.
    let mut next = vec![if layout.cfrc_ext { 6 } else { 0 }; nbody];
    let mut at = index.joint_state + cfrc;
    for s in sensors {
        for k in 0..s.dim {
            let feature = ObsFeature {
                label: format!("{}/{}[{k}]", nodes[s.body].name, s.name),
                component: 0,
                source: ObsSource::Sensor { sensor: s.id, k },
                slot: Slot::Node { node: s.body, slot: next[s.body] },
            };
            place(at, s.body, feature)?;
            next[s.body] += 1;
            at += 1;
        }
    }
    if layout.goal {
        for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
            place(
                index.joint_state + cfrc + n_sensor + k,
                0,
                ObsFeature {
                    label: format!("goal/{axis}"),
                    component: 0,
                    source: ObsSource::Goal(k),
                    slot: Slot::Node { node: 0, slot: k },
                },
            )?;
        }
    }
    obs.into_iter()
        .enumerate()
        .map(|(i, f)| f.ok_or_else(|| Error::UnsupportedModel(format!("observation index {i} has no source"))))
        .collect()
}

/// The components and each feature's component: every non-world body something of which is
/// observed, in body order (with gymnasium v5's observation that is every body of the
/// built-in robots: component `b − 1` is body `b`, as they have always been numbered), followed
/// by `goal` (the world node's features) when the task has a goal.
fn assign_components(layout: &ObsLayout, nodes: &mut [Node], obs: Vec<(usize, ObsFeature)>) -> (Vec<Component>, Vec<ObsFeature>) {
    // A body nothing of which is observed (a welded mount, a part without sensors) stays a node
    // of the graph but is no component: it would only ever carry zero relevance, and a fault of
    // its sensors would change nothing.
    let bodies: Vec<usize> = (1..nodes.len()).filter(|b| obs.iter().any(|(body, _)| body == b)).collect();
    for n in nodes.iter_mut() {
        n.component = bodies.iter().position(|&b| b == n.body);
    }
    let name_of = |b: usize| {
        let body = nodes[b].name.as_str();
        layout.rename.iter().find(|(from, _)| from == body).map_or(body, |(_, to)| to).to_owned()
    };
    let mut components: Vec<Component> = bodies.iter().map(|&b| Component { name: name_of(b), node: b, obs: Vec::new() }).collect();
    if layout.goal {
        nodes[0].component = Some(components.len());
        components.push(Component { name: "goal".to_owned(), node: 0, obs: Vec::new() });
    }
    let features = obs
        .into_iter()
        .enumerate()
        .map(|(i, (body, mut f))| {
            // Every feature's body is a component by construction (the goal's is the world).
            f.component = nodes[body].component.unwrap_or(0);
            components[f.component].obs.push(i);
            f
        })
        .collect();
    (components, features)
}

/// A named sensor: its id, name, body, reading size.
struct SensorAt<'a> {
    id: usize,
    name: &'a str,
    body: usize,
    dim: usize,
}

/// Each named sensor's body: the body of the site, joint, body, geom or actuator's joint it is
/// attached to; a sensor on the world body or of another kind is refused.
fn sensor_bodies<'a>(model: &MjModel, nodes: &[Node], names: &'a [String]) -> Result<Vec<SensorAt<'a>>, Error> {
    let (objtype, objid, dim) = (model.sensor_objtype(), model.sensor_objid(), model.sensor_dim());
    let mut out = Vec::with_capacity(names.len());
    for name in names {
        let id = model
            .name_to_id(MjtObjBase::mjOBJ_SENSOR, name)
            .ok_or_else(|| Error::UnsupportedModel(format!("the observed sensor '{name}' is not in the model")))?;
        let obj = objid[id].max(0) as usize;
        let body = match objtype[id] {
            MjtObjBase::mjOBJ_SITE => model.site_bodyid()[obj] as usize,
            MjtObjBase::mjOBJ_JOINT => model.jnt_bodyid()[obj] as usize,
            MjtObjBase::mjOBJ_BODY | MjtObjBase::mjOBJ_XBODY => obj,
            MjtObjBase::mjOBJ_GEOM => model.geom_bodyid()[obj] as usize,
            MjtObjBase::mjOBJ_ACTUATOR if model.actuator_trntype()[obj] == MjtTrn::mjTRN_JOINT => {
                model.jnt_bodyid()[model.actuator_trnid()[obj][0] as usize] as usize
            }
            other => {
                return Err(Error::UnsupportedModel(format!(
                    "the sensor '{name}' is attached to a {other:?}: gnrel observes sensors on a site, joint, body, geom or joint actuator"
                )));
            }
        };
        if body == 0 || body >= nodes.len() {
            return Err(Error::UnsupportedModel(format!("the sensor '{name}' is attached to the world body, not to a body of the robot")));
        }
        out.push(SensorAt { id, name, body, dim: dim[id] as usize });
    }
    Ok(out)
}

/// The joint-space servo of every observed joint (the Fetch arm, whose model has no
/// actuators: [`crate::env::fetch`]): one action element per joint, in the observation's joint
/// order, a target offset of [`crate::robot::FETCH_SERVO_STEP`] rad per unit.
fn servo_map(layout: &ObsLayout, nodes: &[Node], edges: &[Edge]) -> Vec<ActionMap> {
    layout
        .joints
        .iter()
        .filter_map(|name| {
            let edge = edges.iter().find(|e| e.joints.iter().any(|j| j.name == *name))?;
            Some(ActionMap {
                actuator: (*name).to_owned(),
                joint: (*name).to_owned(),
                component: nodes[edge.receiver].component?,
                ctrl_range: [-1.0, 1.0],
                gear: crate::robot::FETCH_SERVO_STEP,
                kind: ActuatorKind::TaskServo,
                index: None,
                transmission: Transmission::Joint,
                joint_adr: edge.joints.iter().find(|j| j.name == *name).map_or((0, 0), |j| (j.qpos_adr, j.qvel_adr)),
            })
        })
        .collect()
}

/// The largest control-range bound and gear accepted (a motor's torque of 1e6 N·m is far past any
/// robot's; 1e308 made the random policy's uniform draw overflow).
pub const MAX_CONTROL: f64 = 1e6;

/// Every actuator's joint, component, action range and gear. An action spans the actuator's
/// control range, or with a half-range `center ± half_range` clipped to it (the center: the
/// control range's middle, or the keyframe's control).
fn action_map(model: &MjModel, nodes: &[Node], layout: &ActionLayout, keyframe: Option<&str>) -> Result<Vec<ActionMap>, Error> {
    let nu = model.ffi().nu as usize;
    let (trn_type, trn_id) = (model.actuator_trntype(), model.actuator_trnid());
    let (ctrl_range, gear) = (model.actuator_ctrlrange(), model.actuator_gear());
    let jnt_body = model.jnt_bodyid();
    let key_ctrl = match (layout.center, keyframe) {
        (ActionCenter::Keyframe, Some(key)) => {
            let k = model
                .name_to_id(MjtObjBase::mjOBJ_KEY, key)
                .ok_or_else(|| Error::UnsupportedModel(format!("the model has no keyframe '{key}'")))?;
            model.key_ctrl().get(k * nu..(k + 1) * nu)
        }
        (ActionCenter::Keyframe, None) => {
            return Err(Error::UnsupportedModel("actions centered on a keyframe, but the task has none".into()));
        }
        (ActionCenter::CtrlRange, _) => None,
    };
    let range_of = |u: usize| -> Result<[f64; 2], Error> {
        let [lo, hi] = ctrl_range[u];
        let center = key_ctrl.map_or(0.5 * (lo + hi), |k| k[u]);
        let Some(h) = layout.half_range else { return Ok([lo, hi]) };
        // An unlimited control is not clipped (MuJoCo does not clamp it either).
        let (lo, hi) = if model.actuator_ctrllimited()[u] { (lo, hi) } else { (f64::NEG_INFINITY, f64::INFINITY) };
        let (a, b) = ((center - h).max(lo), (center + h).min(hi));
        if a < b {
            Ok([a, b])
        } else {
            Err(Error::UnsupportedModel(format!(
                "actuator {u}: its action range {center} ± {h} lies outside its control range [{lo}, {hi}]"
            )))
        }
    };
    let mut actions = Vec::with_capacity(nu);
    let mut refused = Vec::new();
    let body_joint = |b: usize| (model.body_jntnum()[b] > 0).then(|| model.body_jntadr()[b] as usize);
    for u in 0..nu {
        let name = name_or(model, MjtObjBase::mjOBJ_ACTUATOR, u, || format!("actuator {u}"));
        if layout.fixed.iter().any(|(f, _)| *f == name) {
            // Held at its fixed control by the environment: no action element.
            continue;
        }
        let id = trn_id[u][0].max(0) as usize;
        // The joint it moves (the tendon's first joint, the site's body's first joint) and what
        // the action element is named after.
        let (transmission, joint, through) = match trn_type[u] {
            MjtTrn::mjTRN_JOINT => (Transmission::Joint, Some(id), None),
            MjtTrn::mjTRN_TENDON => {
                let (adr, num) = (model.tendon_adr()[id] as usize, model.tendon_num()[id] as usize);
                let first =
                    (adr..adr + num).find(|&w| model.wrap_type()[w] == MjtWrap::mjWRAP_JOINT).map(|w| model.wrap_objid()[w] as usize);
                (Transmission::Tendon, first, Some(name_or(model, MjtObjBase::mjOBJ_TENDON, id, || format!("tendon{id}"))))
            }
            MjtTrn::mjTRN_SITE => {
                let body = model.site_bodyid()[id] as usize;
                (Transmission::Site, body_joint(body), Some(name_or(model, MjtObjBase::mjOBJ_SITE, id, || format!("site{id}"))))
            }
            other => {
                refused.push(format!("actuator '{name}' acts through a {other:?}: gnrel takes joint, tendon and site transmissions"));
                continue;
            }
        };
        let Some(j) = joint else {
            refused.push(format!("actuator '{name}' ({transmission:?} transmission) moves no joint gnrel can name (a spatial tendon, a site on a jointless body)"));
            continue;
        };
        let joint_name = name_or(model, MjtObjBase::mjOBJ_JOINT, j, || format!("joint{j}"));
        let Some(component) = nodes[jnt_body[j] as usize].component else {
            refused.push(format!("actuator '{name}' moves a body that is not a component"));
            continue;
        };
        let [lo, hi] = ctrl_range[u];
        let limited = model.actuator_ctrllimited()[u];
        if limited && !(lo.is_finite() && hi.is_finite() && lo < hi && lo.abs() <= MAX_CONTROL && hi.abs() <= MAX_CONTROL) {
            refused.push(format!(
                "actuator '{name}' has the control range [{lo:e}, {hi:e}]: a control range is finite, lo < hi, within ±{MAX_CONTROL:e}"
            ));
            continue;
        }
        if !limited && layout.half_range.is_none() {
            refused.push(format!(
                "actuator '{name}' has no finite control range: give it ctrlrange in the MJCF, or actions.half_range in the robot file"
            ));
            continue;
        }
        let g = gear[u][0];
        if !(g.is_finite() && g != 0.0 && g.abs() <= MAX_CONTROL) {
            refused.push(format!("actuator '{name}' has the gear {g:e}: a gear is finite, non-zero, within ±{MAX_CONTROL:e}"));
            continue;
        }
        let range = match range_of(u) {
            Ok(r) => r,
            Err(e) => {
                refused.push(e.to_string());
                continue;
            }
        };
        actions.push(ActionMap {
            actuator: name_or(model, MjtObjBase::mjOBJ_ACTUATOR, u, || joint_name.clone()),
            joint: through.unwrap_or(joint_name),
            component,
            ctrl_range: range,
            gear: gear[u][0],
            kind: ActuatorKind::of(model, u),
            index: Some(u),
            transmission,
            joint_adr: (model.jnt_qposadr()[j] as usize, model.jnt_dofadr()[j] as usize),
        });
    }
    if !refused.is_empty() {
        return Err(Error::UnsupportedModel(format!("{} actuator(s) refused: {}", refused.len(), refused.join("; "))));
    }
    Ok(actions)
}
