//! [`Topology`]: everything a blob holds besides the weights, as owned tables.
//!
//! It is the one description of a policy's graph on the host: the exporter writes it
//! (`gnrel_models::RobotGraph::topology` builds it from a robot), the trainer derives its
//! networks' input layout from it, the reference model and the runtime's tests read it.
use gnrel_runtime::Dims;
use gnrel_runtime::blob::{DEFAULT_EPSILON, DEFAULT_THRESHOLDS};

/// One action element: the actuator, the joint it drives, that joint's component and the
/// control range.
#[derive(Clone, Debug, PartialEq)]
pub struct ActionRow {
    /// Actuator name.
    pub actuator: String,
    /// Joint the actuator drives.
    pub joint: String,
    /// Component of that joint.
    pub component: u16,
    /// Control range `[lo, hi]`.
    pub ctrl: [f32; 2],
}

/// A policy's graph, observation map, names, action table, severity thresholds and default ε.
#[derive(Clone, Debug, PartialEq)]
pub struct Topology {
    /// Gymnasium id.
    pub robot: String,
    /// Nodes.
    pub nodes: usize,
    /// Input features per edge.
    pub edge_in: usize,
    /// Input features per node.
    pub node_in: usize,
    /// Sender of each edge.
    pub senders: Vec<u16>,
    /// Receiver of each edge.
    pub receivers: Vec<u16>,
    /// Slot code of each observation element (edge slots first, then node slots; see
    /// `gnrel_runtime::blob`).
    pub obs_slot: Vec<u16>,
    /// Component of each observation element.
    pub obs_component: Vec<u16>,
    /// Component names.
    pub components: Vec<String>,
    /// The action elements.
    pub actions: Vec<ActionRow>,
    /// Severity thresholds.
    pub thresholds: [f32; 3],
    /// Default LRP ε ([`DEFAULT_EPSILON`] unless set).
    pub epsilon: f32,
    /// The measured fault table section (`gnrel_runtime::table`), empty for none.
    pub fault_table: Vec<u8>,
    /// The detector profile section (`gnrel_runtime::detect`), empty for none.
    pub detector: Vec<u8>,
    /// SHA-256 of the robot file of a robot from a user's file; empty for a built-in robot.
    pub robot_file: Vec<u8>,
    /// SHA-256 of the physical content of the model the policy was trained on; empty for none.
    pub model: Vec<u8>,
}

impl Topology {
    /// Number of edges.
    pub fn edges(&self) -> usize {
        self.senders.len()
    }

    /// Sender and receiver of every edge, as indices.
    pub fn edge_pairs(&self) -> Vec<(usize, usize)> {
        self.senders.iter().zip(&self.receivers).map(|(&s, &r)| (usize::from(s), usize::from(r))).collect()
    }

    /// The network's dimensions at hidden width `width`.
    pub fn dims(&self, width: usize) -> Dims {
        Dims {
            nodes: self.nodes,
            edges: self.edges(),
            edge_in: self.edge_in,
            node_in: self.node_in,
            width,
            actions: self.actions.len(),
            obs: self.obs_slot.len(),
            components: self.components.len(),
        }
    }

    /// The edge whose receiver is component `c`'s body (component `c` is body `c + 1`, and a
    /// body's joints sit on the link from its parent); `None` for a component without one.
    pub fn edge_of_component(&self, c: usize) -> Option<usize> {
        self.receivers.iter().position(|&r| usize::from(r) == c + 1)
    }

    /// A small example: a chain world → a → b with two features per edge (the first of edge 0
    /// masked, like a root position) and one per node, two actions.
    pub fn example() -> Self {
        Topology {
            robot: "Example-v0".into(),
            nodes: 3,
            edge_in: 2,
            node_in: 1,
            senders: vec![0, 1],
            receivers: vec![1, 2],
            obs_slot: vec![1, 2, 3, 5, 6],
            obs_component: vec![0, 1, 1, 0, 1],
            components: vec!["a".into(), "b".into()],
            actions: vec![
                ActionRow { actuator: "motor_a".into(), joint: "joint_a".into(), component: 0, ctrl: [-1.0, 1.0] },
                ActionRow { actuator: "motor_b".into(), joint: "joint_b".into(), component: 1, ctrl: [-1.0, 1.0] },
            ],
            thresholds: DEFAULT_THRESHOLDS,
            epsilon: DEFAULT_EPSILON,
            fault_table: Vec::new(),
            detector: Vec::new(),
            robot_file: Vec::new(),
            model: Vec::new(),
        }
    }
}
