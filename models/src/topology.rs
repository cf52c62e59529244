//! A robot graph as the blob's [`Topology`]: the edges, the observation map (each element's
//! graph slot, coded edge slots first), the names and the action table.
use crate::graph::{RobotGraph, Slot};
use gnrel_reference::{ActionRow, Topology};
use gnrel_runtime::blob::{DEFAULT_EPSILON, DEFAULT_THRESHOLDS};

fn u16_of(v: usize) -> u16 {
    // Robot graphs have a few dozen bodies and observations; the blob writer re-checks.
    u16::try_from(v).unwrap_or(u16::MAX)
}

impl RobotGraph {
    /// The graph's [`Topology`], with the default severity thresholds and ε.
    pub fn topology(&self) -> Topology {
        let edges = self.edges.len();
        let obs_slot = self
            .obs
            .iter()
            .map(|f| match f.slot {
                Slot::Edge { edge, slot } => u16_of(edge * self.edge_width + slot),
                Slot::Node { node, slot } => u16_of(edges * self.edge_width + node * self.node_width + slot),
            })
            .collect();
        Topology {
            robot: self.robot.to_owned(),
            nodes: self.nodes.len(),
            edge_in: self.edge_width,
            node_in: self.node_width,
            senders: self.edges.iter().map(|e| u16_of(e.sender)).collect(),
            receivers: self.edges.iter().map(|e| u16_of(e.receiver)).collect(),
            obs_slot,
            obs_component: self.obs.iter().map(|f| u16_of(f.component)).collect(),
            components: self.components.iter().map(|c| c.name.clone()).collect(),
            actions: self
                .actions
                .iter()
                .map(|a| ActionRow {
                    actuator: a.actuator.clone(),
                    joint: a.joint.clone(),
                    component: u16_of(a.component),
                    ctrl: a.ctrl_range.map(|x| x as f32),
                })
                .collect(),
            thresholds: DEFAULT_THRESHOLDS,
            epsilon: DEFAULT_EPSILON,
            fault_table: Vec::new(),
            detector: Vec::new(),
            robot_file: self.robot_file.map_or_else(Vec::new, |d| d.to_vec()),
            model: self.model.map_or_else(Vec::new, |d| d.to_vec()),
        }
    }
}
