//! Starting a run from a trained policy or run (`gnrel train --init-from FILE`): fine-tuning
//! instead of learning from scratch.
//!
//! * A **blob** (`.gnrl`) sets the GN actor's weights; its robot, graph, width and aggregation
//!   must be the run's. The critics, having no blob form, start from the run's seed.
//! * A **checkpoint** (`checkpoint.bin` of a run) sets the actor, both critics, their targets and
//!   the temperature; its robot's graph and action scaling and its networks must be the run's.
//!   Its task may differ (another reward, reset or world: fine-tuning to a new task), so the
//!   checkpoint's own robot file is read, checked by its recorded digest, and compared by graph.
//!   The optimisers' moments and the replay buffer start afresh (they belong to the old run's
//!   data).
//!
//! Either way the run's warm-up steps (`--learning-starts`) act with the loaded actor rather than
//! uniformly at random, so that the buffer fills with the behaviour being fine-tuned.
//! [`InitFrom::read`] records the file with its CRC-32; [`apply`] checks the bytes again, so a
//! run and its `--resume` start from the same file.
use crate::checkpoint::load_checkpoint_of_its_robot;
use crate::config::{Arch, InitFrom, InitKind, TrainConfig};
use crate::error::TrainError;
use crate::sac::{Net, Sac};
use gnrel_models::RobotGraph;
use gnrel_reference::PolicyWeights;
use gnrel_runtime::host::{HostPolicy, max_blob_bytes};
use std::path::Path;

/// Upper bound on a checkpoint read for its CRC (a full replay buffer of a large robot).
const MAX_CHECKPOINT_BYTES: u64 = 16 << 30;

impl InitFrom {
    /// The record of `path`: its kind (by magic) and CRC-32.
    pub fn read(path: &Path) -> Result<InitFrom, TrainError> {
        let bad = |why: String| TrainError::Init { path: path.to_owned(), why };
        let bytes = gnrel_files::read_bounded(path, MAX_CHECKPOINT_BYTES, "policy blob or checkpoint").map_err(|e| bad(e.to_string()))?;
        let kind = match bytes.get(..4) {
            Some(m) if m == gnrel_runtime::blob::MAGIC => InitKind::Blob,
            Some(b"GNCK") => InitKind::Checkpoint,
            _ => return Err(bad("neither a gnrel policy blob (.gnrl) nor a run's checkpoint.bin".into())),
        };
        Ok(InitFrom { path: path.display().to_string(), kind, crc32: gnrel_runtime::crc32(&bytes) })
    }
}

/// Sets `sac`'s networks from `cfg.init_from` (nothing when it is `None`).
pub fn apply(sac: &mut Sac, cfg: &TrainConfig, robot: &gnrel_models::robot::Robot, graph: &RobotGraph) -> Result<(), TrainError> {
    let Some(init) = &cfg.init_from else { return Ok(()) };
    let path = Path::new(&init.path);
    let bad = |why: String| TrainError::Init { path: path.to_owned(), why };
    let now = InitFrom::read(path)?;
    if now.crc32 != init.crc32 || now.kind != init.kind {
        return Err(bad(format!("the file changed since the run started from it (CRC-32 {:08x}, recorded {:08x})", now.crc32, init.crc32)));
    }
    match init.kind {
        InitKind::Blob => from_blob(sac, cfg, graph, path),
        InitKind::Checkpoint => from_checkpoint(sac, cfg, robot, graph, path),
    }
}

fn from_blob(sac: &mut Sac, cfg: &TrainConfig, graph: &RobotGraph, path: &Path) -> Result<(), TrainError> {
    let bad = |why: String| TrainError::Init { path: path.to_owned(), why };
    let Net::Gn(gn) = &sac.actor else {
        return Err(bad("a blob holds a GN actor, and this run's actor is an MLP (--arch mlp)".into()));
    };
    let bytes = gnrel_files::read_bounded(path, max_blob_bytes(), "policy blob").map_err(|e| bad(e.to_string()))?;
    let policy = HostPolicy::parse(&bytes).map_err(|e| bad(format!("not a valid policy blob: {e}")))?;
    let w = PolicyWeights::from_policy(&policy);
    let mut want = graph.topology();
    // Read-out parameters, the fault table, the detector and the physics' digest are not the
    // graph.
    want.thresholds = w.topology.thresholds;
    want.fault_table.clone_from(&w.topology.fault_table);
    want.detector.clone_from(&w.topology.detector);
    want.model.clone_from(&w.topology.model);
    if w.topology != want {
        return Err(bad(format!("the blob is for another robot or graph ({}; this run: {})", w.topology.robot, want.robot)));
    }
    if w.width != cfg.width || w.aggregation != cfg.aggregation {
        return Err(bad(format!(
            "the blob's actor has width {} and {} aggregation; this run has --width {} and --aggregation {}",
            w.width,
            w.aggregation.name(),
            cfg.width,
            cfg.aggregation.name()
        )));
    }
    for (layer, values) in gn.layers.iter().zip(&w.layers) {
        if layer.len() != values.len() {
            return Err(bad(format!("a layer has {} values, this run's actor {}", values.len(), layer.len())));
        }
    }
    let layers = gn.layers.clone();
    for (layer, values) in layers.iter().zip(&w.layers) {
        sac.actor_p[layer.offset..layer.offset + layer.len()].copy_from_slice(values);
    }
    Ok(())
}

fn from_checkpoint(
    sac: &mut Sac,
    cfg: &TrainConfig,
    robot: &gnrel_models::robot::Robot,
    graph: &RobotGraph,
    path: &Path,
) -> Result<(), TrainError> {
    let bad = |why: String| TrainError::Init { path: path.to_owned(), why };
    // The checkpoint's own robot: this run's when its configuration names the same one, else the
    // file it recorded (refused if its digest changed).
    let (old, trained) = load_checkpoint_of_its_robot(path, Some(robot)).map_err(|e| bad(e.to_string()))?;
    let o = &old.config;
    let mut old_graph = RobotGraph::for_robot(&trained).map_err(|e| bad(e.to_string()))?.topology();
    let want = graph.topology();
    // The robot's name, its file's digest and its physics' digest are not its graph (a task of
    // its own renames it).
    old_graph.robot.clone_from(&want.robot);
    old_graph.robot_file.clone_from(&want.robot_file);
    old_graph.model.clone_from(&want.model);
    if trained != *robot {
        let differs = if old_graph != want {
            Some("graph")
        } else if old.sac.centre != sac.centre || old.sac.half != sac.half {
            Some("action ranges")
        } else {
            None
        };
        if let Some(what) = differs {
            return Err(bad(format!("it is a run of {}, whose {what} differ from this run's ({})", o.env, cfg.env)));
        }
    }
    let shape = |c: &TrainConfig| {
        let gn = c.arch == Arch::Gn || c.critic == Arch::Gn;
        let mlp_actor = c.arch == Arch::Mlp;
        (
            c.arch,
            c.critic,
            gn.then_some((c.width, c.aggregation)),
            mlp_actor.then(|| c.actor_hidden.clone()),
            (c.critic == Arch::Mlp).then(|| c.critic_hidden.clone()),
        )
    };
    if shape(o) != shape(cfg) || old.sac.actor != sac.actor || old.sac.critic != sac.critic {
        return Err(bad(format!(
            "its networks differ from this run's (it has --arch {} --critic {} --width {}, actor {} and critic {} parameters)",
            o.arch.name(),
            o.critic.name(),
            o.width,
            old.sac.actor_p.len(),
            old.sac.q_p[0].len()
        )));
    }
    sac.actor_p = old.sac.actor_p;
    sac.q_p = old.sac.q_p;
    sac.q_target = old.sac.q_target;
    sac.log_alpha = old.sac.log_alpha;
    Ok(())
}

/// Episodes of the reference policy that measure the nominal spread of a noisy or biased fault.
const SPREAD_EPISODES: usize = 5;

/// The nominal spread a noisy or biased sensor fault (`fault`, as `--fault` writes it) needs,
/// measured on [`SPREAD_EPISODES`] fault-free episodes of the policy blob at `source` (a policy
/// of `robot`; `given`: the robot file the caller loaded); empty for other faults, or without a
/// source (the run then refuses the fault, naming `--spread-from`).
pub fn fault_spread(
    fault: Option<&str>,
    source: Option<&Path>,
    seed: u64,
    robot: &gnrel_models::robot::Robot,
    given: Option<&gnrel_models::robot::Robot>,
) -> Result<Vec<f64>, TrainError> {
    let (Some(spec), Some(source)) = (fault, source) else { return Ok(Vec::new()) };
    let graph = RobotGraph::for_robot(robot)?;
    let Ok(injection) = gnrel_models::fault::parse(spec, &graph) else { return Ok(Vec::new()) };
    if !injection.needs_spread() {
        return Ok(Vec::new());
    }
    let name = source.display().to_string();
    let bad = |why: String| TrainError::Invalid(format!("{name}: {why}"));
    let bytes = gnrel_files::read_bounded(source, max_blob_bytes(), "policy blob").map_err(|e| TrainError::Invalid(e.to_string()))?;
    let policy = HostPolicy::parse(&bytes).map_err(|e| bad(e.to_string()))?;
    if gnrel_models::robot::Robot::of_blob(&policy, &name, given)? != *robot {
        return Err(bad(format!("a policy for {}; this run is of {}", policy.robot(), robot.id())));
    }
    Ok(gnrel_models::episodes::nominal_spread(&policy, robot, SPREAD_EPISODES, seed)?)
}
