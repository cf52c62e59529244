//! The host's capacities: one named set of the runtime's const parameters that every host
//! command (CLI, trainer, analyses, tests) reads blobs with. Reading a blob needs only this
//! crate — no MuJoCo.
//!
//! A robot fits when its graph has at most [`MAX_NODES`] nodes and [`MAX_EDGES`] edges, at most
//! [`MAX_FEATURES`] features per node or edge, [`MAX_ACTIONS`] actions, at most [`MAX_OBS`]
//! observation elements, and its GN is at most [`MAX_WIDTH`] wide. A microcontroller build picks its own, tighter set (the firmware's).
use crate::{Accumulator, Detector, Dims, Policy, Relevance, RelevanceWorkspace, Workspace};

/// The widest GN the host reads: every command that makes or trains a GN checks its width
/// against it.
pub const MAX_WIDTH: usize = 256;
/// Node (and component) capacity, the world included: MuJoCo Menagerie's humanoids have 20–31
/// bodies (H1 20, G1 31 with its hands, OP3 21), its quadrupeds 14, its arms 9–12 with a
/// gripper, ALOHA 34; 64 holds every one of them and the Fetch arm's 32 with room to spare.
pub const MAX_NODES: usize = 64;
/// Edge capacity (one link per non-world body).
pub const MAX_EDGES: usize = 64;
/// Input features per node and per edge: a free-jointed trunk's edge carries 13 (7 qpos, 6 qvel);
/// its node its 6 contact forces and its sensors (an IMU's gyro, accelerometer, orientation
/// and velocimeter: 13 more), 19 in all; 32 holds that with a foot-contact and a force sensor.
pub const MAX_FEATURES: usize = 32;
/// Action elements: Menagerie's humanoids have 19 (H1) to 29 (G1) actuators, ALOHA 14, its
/// quadrupeds 12, an arm with its gripper 8.
pub const MAX_ACTIONS: usize = 32;
/// The actions one relevance pass carries side by side (its vector lanes): a robot of at most
/// this many actions explains them in one pass, a larger one in `⌈actions / 8⌉`, so that the
/// small robots pay nothing for the larger action capacity (`Policy::relevance`).
pub const RELEVANCE_LANES: usize = 8;
/// Observation elements a detector follows (its own capacity, not every input slot of a graph
/// at the capacities above: Go1's observation has 115, H1's 51 joint coordinates and their
/// contact forces ≈ 200).
pub const MAX_OBS: usize = 1024;

/// A policy read with the host's capacities.
pub type HostPolicy<'a> = Policy<'a, MAX_NODES, MAX_EDGES, MAX_WIDTH, MAX_FEATURES, MAX_ACTIONS>;
/// The workspace of a [`HostPolicy`].
pub type HostWorkspace = Workspace<MAX_NODES, MAX_EDGES, MAX_WIDTH, MAX_FEATURES, MAX_ACTIONS>;
/// The relevance scratch of a [`HostPolicy`].
pub type HostRelevanceWorkspace = RelevanceWorkspace<MAX_NODES, MAX_EDGES, MAX_WIDTH, MAX_FEATURES, RELEVANCE_LANES>;
/// The relevance result of a [`HostPolicy`].
pub type HostRelevance = Relevance<MAX_NODES, MAX_EDGES, MAX_FEATURES, MAX_ACTIONS>;
/// The online fault detector of a [`HostPolicy`].
pub type HostDetector = Detector<MAX_OBS, MAX_NODES, MAX_ACTIONS>;
/// The relevance accumulator of a [`HostPolicy`].
pub type HostAccumulator = Accumulator<MAX_NODES, MAX_ACTIONS>;

/// The largest blob file the host reads: the weights of a network at every capacity of
/// [`HostPolicy`] plus 1 MiB for the header's tables and names (4,458,752 bytes). A larger file
/// (or a device such as `/dev/zero`) is refused before it is read.
pub fn max_blob_bytes() -> u64 {
    let d = Dims {
        nodes: MAX_NODES,
        edges: MAX_EDGES,
        edge_in: MAX_FEATURES,
        node_in: MAX_FEATURES,
        width: MAX_WIDTH,
        actions: MAX_ACTIONS,
        obs: 0,
        components: MAX_NODES,
    };
    4 * d.parameters() as u64 + (1 << 20)
}
