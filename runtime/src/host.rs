//! The host's capacities: one named set of the runtime's const parameters that every host
//! command (CLI, trainer, analyses, tests) reads blobs with. Reading a blob needs only this
//! crate — no MuJoCo.
//!
//! A robot fits when its graph has at most [`MAX_NODES`] nodes and [`MAX_EDGES`] edges, at most
//! [`MAX_FEATURES`] features per node or edge, [`MAX_ACTIONS`] actions, and its GN is at most
//! [`MAX_WIDTH`] wide. A microcontroller build picks its own, tighter set (the firmware's).
use crate::{Accumulator, Detector, Dims, Policy, Relevance, RelevanceWorkspace, Workspace};

/// The widest GN the host reads: every command that makes or trains a GN checks its width
/// against it.
pub const MAX_WIDTH: usize = 256;
/// Node (and component) capacity: the Fetch arm has 32 bodies.
pub const MAX_NODES: usize = 32;
/// Edge capacity.
pub const MAX_EDGES: usize = 32;
/// Input features per node and per edge.
pub const MAX_FEATURES: usize = 16;
/// Action elements.
pub const MAX_ACTIONS: usize = 8;
/// Observation features a detector follows: every input slot of a graph at the capacities
/// above ((nodes + edges) × features).
pub const MAX_OBS: usize = (MAX_NODES + MAX_EDGES) * MAX_FEATURES;

/// A policy read with the host's capacities.
pub type HostPolicy<'a> = Policy<'a, MAX_NODES, MAX_EDGES, MAX_WIDTH, MAX_FEATURES, MAX_ACTIONS>;
/// The workspace of a [`HostPolicy`].
pub type HostWorkspace = Workspace<MAX_NODES, MAX_EDGES, MAX_WIDTH, MAX_FEATURES, MAX_ACTIONS>;
/// The relevance scratch of a [`HostPolicy`].
pub type HostRelevanceWorkspace = RelevanceWorkspace<MAX_NODES, MAX_EDGES, MAX_WIDTH, MAX_FEATURES, MAX_ACTIONS>;
/// The relevance result of a [`HostPolicy`].
pub type HostRelevance = Relevance<MAX_NODES, MAX_EDGES, MAX_FEATURES, MAX_ACTIONS>;
/// The online fault detector of a [`HostPolicy`].
pub type HostDetector = Detector<MAX_OBS, MAX_NODES, MAX_ACTIONS>;
/// The relevance accumulator of a [`HostPolicy`].
pub type HostAccumulator = Accumulator<MAX_NODES, MAX_ACTIONS>;

/// The largest blob file the host reads: the weights of a network at every capacity of
/// [`HostPolicy`] plus 1 MiB for the header's tables and names (4,147,264 bytes). A larger file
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
