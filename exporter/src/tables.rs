//! From a robot graph to the blob's tables.
use gnrel_models::RobotGraph;
use gnrel_models::graph::Slot;
use gnrel_runtime::blob::{DEFAULT_EPSILON, DEFAULT_THRESHOLDS};

/// Owned copies of everything a blob needs besides the weights.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphTables {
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
    /// Slot code of each observation element.
    pub obs_slot: Vec<u16>,
    /// Component of each observation element.
    pub obs_component: Vec<u16>,
    /// Component names.
    pub components: Vec<String>,
    /// (actuator, joint, component, ctrl_lo, ctrl_hi) per action element.
    pub actions: Vec<(String, String, u16, f32, f32)>,
    /// Severity thresholds.
    pub thresholds: [f32; 3],
    /// Default LRP ε.
    pub epsilon: f32,
}

fn u16_of(v: usize) -> u16 {
    // Robot graphs have a few dozen bodies and observations; the blob writer re-checks.
    u16::try_from(v).unwrap_or(u16::MAX)
}

impl GraphTables {
    /// The tables of `graph`, with the default thresholds and ε.
    pub fn from_graph(g: &RobotGraph) -> Self {
        let edges = g.edges.len();
        let obs_slot = g
            .obs
            .iter()
            .map(|f| match f.slot {
                Slot::Edge { edge, slot } => u16_of(edge * g.edge_width + slot),
                Slot::Node { node, slot } => u16_of(edges * g.edge_width + node * g.node_width + slot),
            })
            .collect();
        GraphTables {
            robot: g.robot.to_owned(),
            nodes: g.nodes.len(),
            edge_in: g.edge_width,
            node_in: g.node_width,
            senders: g.edges.iter().map(|e| u16_of(e.sender)).collect(),
            receivers: g.edges.iter().map(|e| u16_of(e.receiver)).collect(),
            obs_slot,
            obs_component: g.obs.iter().map(|f| u16_of(f.component)).collect(),
            components: g.components.iter().map(|c| c.name.clone()).collect(),
            actions: g
                .actions
                .iter()
                .map(|a| (a.actuator.clone(), a.joint.clone(), u16_of(a.component), a.ctrl_range[0] as f32, a.ctrl_range[1] as f32))
                .collect(),
            thresholds: DEFAULT_THRESHOLDS,
            epsilon: DEFAULT_EPSILON,
        }
    }

    /// Number of edges.
    pub fn edges(&self) -> usize {
        self.senders.len()
    }
}
