//! The blob's companions: `FILE.manifest.json` ([`Manifest`]: what the blob is and where it
//! came from) and the open JSON dump of topology and weights ([`PolicyJson`], schema:
//! `docs/policy-json.md`).
use crate::PolicyWeights;
use gnrel_reference::Engine;
use gnrel_runtime::blob::LAYER_NAMES;
use gnrel_runtime::{Aggregation, Family, Kind, WeightType};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::Value;
use sha2::{Digest, Sha256};

/// Version of the JSON dump's schema.
pub const JSON_SCHEMA_VERSION: u32 = 4;
/// The largest manifest read.
pub const MAX_MANIFEST_BYTES: u64 = 16 << 20;

/// `FILE.manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// `gnrl`.
    pub format: String,
    /// The blob's format version.
    pub format_version: u16,
    /// The robot's gymnasium id.
    pub environment: String,
    /// `sum`, `mean` or `max`.
    #[serde(with = "aggregation_name")]
    pub aggregation: Aggregation,
    /// Hidden width.
    pub width: usize,
    /// The graph and its maps.
    pub graph: Graph,
    /// Every layer's shape.
    pub layers: Vec<LayerShape>,
    /// Parameters.
    pub parameters: usize,
    /// Bytes of the blob.
    pub bytes: usize,
    /// `bytes − 4 · parameters`: the header, tables and names.
    pub bytes_over_4x_parameters: i64,
    /// The blob's CRC-32 (its last four bytes), lower-case hex.
    pub crc32: Option<String>,
    /// SHA-256 of the blob, lower-case hex.
    pub sha256: String,
    /// What the weight matrices are stored as: `f32` (absent from the manifests of f32 blobs,
    /// as before format 5), `f16` or `int8` (per-output-column scales; `gnrel_runtime::quant`).
    #[serde(default, skip_serializing_if = "is_f32")]
    pub weights: WeightType,
    /// Where the weights came from.
    pub provenance: Provenance,
}

fn is_f32(w: &WeightType) -> bool {
    *w == WeightType::F32
}

/// An aggregation by its lower-case name (`sum`), as the manifest and the dump write it.
mod aggregation_name {
    use gnrel_runtime::Aggregation;
    pub(super) fn serialize<S: serde::Serializer>(a: &Aggregation, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(a.name())
    }
    pub(super) fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Aggregation, D::Error> {
        let text: String = serde::Deserialize::deserialize(d)?;
        Aggregation::from_name(&text).ok_or_else(|| serde::de::Error::custom(format!("no aggregation {text:?} (sum, mean, max)")))
    }
}

/// `graph`: the topology and maps, as in the JSON dump.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Graph {
    /// Nodes.
    pub nodes: usize,
    /// Edges.
    pub edges: usize,
    /// Each edge's sender node.
    pub senders: Vec<u16>,
    /// Each edge's receiver node.
    pub receivers: Vec<u16>,
    /// Features per edge.
    pub edge_in: usize,
    /// Features per node.
    pub node_in: usize,
    /// Component names.
    pub components: Vec<String>,
    /// Each observation element's input slot.
    pub obs_slot: Vec<u16>,
    /// Each observation element's component.
    pub obs_component: Vec<u16>,
    /// The action table.
    pub actions: Vec<Action>,
}

/// One action element.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Action {
    /// The actuator.
    pub actuator: String,
    /// The joint it drives.
    pub joint: String,
    /// The component it belongs to.
    pub component: u16,
    /// Control range.
    pub ctrl: [f64; 2],
}

/// One layer's shape.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayerShape {
    /// Its name.
    pub name: String,
    /// Input rows.
    pub rows: usize,
    /// Output columns.
    pub cols: usize,
    /// Bias rows.
    pub bias_rows: usize,
}

/// A field a manifest may lack (written by an older gnrel) or hold as `null`: kept as found.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Recorded<T> {
    /// Not in the manifest.
    #[default]
    Absent,
    /// In it (possibly `null`).
    Present(T),
}

impl<T> Recorded<T> {
    /// True when absent (not written).
    pub fn is_absent(&self) -> bool {
        matches!(self, Recorded::Absent)
    }
}

impl<T: Serialize> Serialize for Recorded<T> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Recorded::Present(v) => v.serialize(s),
            Recorded::Absent => s.serialize_none(),
        }
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for Recorded<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        T::deserialize(d).map(Recorded::Present)
    }
}

/// Actor or critic architecture (the trainer's `--arch` and `--critic`; a run's configuration and
/// a manifest's provenance write it `Gn` or `Mlp`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Arch {
    /// The thesis's graph network.
    Gn,
    /// A multi-layer perceptron on the flat observation.
    Mlp,
}

impl Arch {
    /// The CLI name (`gn`, `mlp`).
    pub fn name(self) -> &'static str {
        match self {
            Arch::Gn => "gn",
            Arch::Mlp => "mlp",
        }
    }
    /// The architecture named `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        [Arch::Gn, Arch::Mlp].into_iter().find(|a| a.name() == name)
    }
}

/// `provenance`: where the weights came from (`gnrel export`), and what was done to them since
/// (`gnrel calibrate`). Records the trainer owns (its configuration, the `--init-from` record,
/// its final evaluation) are kept as the trainer serialised them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The checkpoint exported.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub checkpoint: Option<String>,
    /// Which actor of it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub exported: Option<Exported>,
    /// Actor architecture.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arch: Option<Arch>,
    /// Critic architecture.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub critic: Option<Arch>,
    /// Environment steps of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps: Option<u64>,
    /// Gradient updates of the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub updates: Option<u64>,
    /// The run's seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// The fault the run trained under (`null`: none).
    #[serde(default, skip_serializing_if = "Recorded::is_absent")]
    pub fault: Recorded<Option<String>>,
    /// The run's `--init-from` record (`null`: none).
    #[serde(default, skip_serializing_if = "Recorded::is_absent")]
    pub init_from: Recorded<Value>,
    /// The run's configuration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub config: Option<Value>,
    /// The written blob's evaluation on the runtime.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation: Option<BlobEvaluation>,
    /// The same on the f64 reference model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation_host: Option<BlobEvaluation>,
    /// The run's final evaluation (`null` without a summary).
    #[serde(default, skip_serializing_if = "Recorded::is_absent")]
    pub training_final_eval: Recorded<Value>,
    /// The thresholds' calibration.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<Calibration>,
    /// The measured fault table's sweep (`gnrel calibrate --table`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault_table: Option<TableSource>,
    /// The detector profile's fit (`gnrel calibrate --detector`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub detector: Option<DetectorSource>,
    /// The blob this one re-encodes in another weight type (`gnrel export BLOB --weights`);
    /// `evaluation` and `evaluation_host` are then this blob's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub quantised: Option<Quantised>,
}

/// `quantised`: where a re-encoded blob's weights came from and how they were stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quantised {
    /// The source blob.
    pub from: String,
    /// Its SHA-256.
    pub from_sha256: String,
    /// Its weight type.
    pub from_weights: WeightType,
    /// This blob's weight type.
    pub weights: WeightType,
    /// How: `f16` round to nearest even; `int8` symmetric per output column.
    pub method: String,
    /// The source's evaluation on the runtime (same seeds), when its manifest had one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from_evaluation: Option<BlobEvaluation>,
}

/// `detector`: how a blob's detector profile was fitted (docs/detect.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorSource {
    /// First seed of the fitting episodes (perturbed, then unperturbed).
    pub seed: u64,
    /// Episodes of the two stages.
    pub episodes: [usize; 2],
    /// Steps of the two stages.
    pub steps: [usize; 2],
    /// Perturbation of the commands (share of the half-range) while fitting the predictor.
    pub explore: f64,
    /// Threshold margin over the largest nominal CUSUM.
    pub margin: f64,
    /// The predictor's smallest R² over the features on the unperturbed episodes.
    pub r2_min: f64,
    /// Bytes of the section.
    pub bytes: usize,
}

/// `fault_table`: the sweep a blob's fault table was written from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableSource {
    /// The `faults.json`, as given.
    pub faults: String,
    /// SHA-256 of its bytes.
    pub sha256: String,
    /// Records written.
    pub records: usize,
    /// Bytes of the table section.
    pub bytes: usize,
    /// Seed of the sweep's first episode.
    pub seed: u64,
    /// Episodes per condition.
    pub episodes: usize,
}

/// `exported`: which actor of the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Exported {
    /// `latest` or `best periodic evaluation`.
    pub actor: Actor,
    /// Its step.
    pub step: u64,
    /// The periodic evaluation that made it the best.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub eval_return_mean: Option<f64>,
}

/// Which of a checkpoint's actors a blob holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Actor {
    /// The actor at the checkpoint's last step.
    #[serde(rename = "latest")]
    Latest,
    /// The actor of the best periodic evaluation.
    #[serde(rename = "best periodic evaluation")]
    BestPeriodic,
}

/// A deterministic evaluation of the written blob.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BlobEvaluation {
    /// `runtime` or `host`.
    pub engine: Engine,
    /// Episodes.
    pub episodes: usize,
    /// First seed (episode k: seed + k).
    pub seed: u64,
    /// Mean return.
    pub return_mean: f64,
    /// Its (population) standard deviation.
    pub return_std: f64,
    /// Every episode's return.
    pub returns: Vec<f64>,
    /// Goal-conditioned tasks: share of episodes at the goal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_rate: Option<f64>,
}

/// `calibration`: the thresholds fitted to measured sweeps (`gnrel calibrate`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Calibration {
    /// How.
    pub method: String,
    /// What the levels mean.
    pub bands: CalibrationBands,
    /// The sweeps fitted.
    pub sweeps: Vec<Sweep>,
    /// The blob's thresholds before.
    pub thresholds_before: [f64; 3],
    /// The fitted thresholds (the blob's now).
    pub thresholds: [f64; 3],
    /// Fitted faults in their band before.
    pub matching_before: usize,
    /// And after.
    pub matching: usize,
    /// Fitted faults.
    pub of: usize,
    /// Sweeps checked but not fitted.
    pub held_out: Vec<HeldOut>,
    /// The blob calibrated.
    pub input_blob: String,
    /// Its SHA-256.
    pub input_sha256: String,
}

/// The bands, as a calibration records them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationBands {
    /// `< 10 %`.
    pub negligible: String,
    /// `10–30 %`.
    pub minor: String,
    /// `30–60 %`.
    pub major: String,
    /// `> 60 % of the nominal return`.
    pub critical: String,
}

/// A fitted sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// Its `faults.json`.
    pub faults: String,
    /// Its faults.
    pub points: usize,
}

/// A held-out sweep's agreement before and after.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeldOut {
    /// Its `faults.json`.
    pub faults: String,
    /// Faults in their band before.
    pub matching_before: usize,
    /// And after.
    pub matching: usize,
    /// Faults.
    pub of: usize,
}

impl Graph {
    fn of(p: &PolicyWeights) -> Self {
        let t = &p.topology;
        Graph {
            nodes: t.nodes,
            edges: t.edges(),
            senders: t.senders.clone(),
            receivers: t.receivers.clone(),
            edge_in: t.edge_in,
            node_in: t.node_in,
            components: t.components.clone(),
            obs_slot: t.obs_slot.clone(),
            obs_component: t.obs_component.clone(),
            actions: t
                .actions
                .iter()
                .map(|a| Action {
                    actuator: a.actuator.clone(),
                    joint: a.joint.clone(),
                    component: a.component,
                    ctrl: a.ctrl.map(f64::from),
                })
                .collect(),
        }
    }
}

/// SHA-256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    format!("{:x}", Sha256::digest(bytes))
}

impl Manifest {
    /// The manifest of `blob` (the bytes `p.to_blob()` wrote); `provenance` is the caller's
    /// record of where the weights came from.
    pub fn new(p: &PolicyWeights, blob: &[u8], provenance: Provenance) -> Self {
        let d = p.dims();
        let shapes = d.layer_shapes();
        let params: usize = shapes.iter().map(|[r, c, b]| (r + b) * c).sum();
        let crc = blob.len().checked_sub(4).map(|i| u32::from_le_bytes([blob[i], blob[i + 1], blob[i + 2], blob[i + 3]]));
        Manifest {
            format: "gnrl".into(),
            format_version: u16::from_le_bytes([blob.get(4).copied().unwrap_or(0), blob.get(5).copied().unwrap_or(0)]),
            environment: p.topology.robot.clone(),
            aggregation: p.aggregation,
            width: p.width,
            graph: Graph::of(p),
            layers: LAYER_NAMES
                .iter()
                .zip(shapes)
                .map(|(n, [r, c, b])| LayerShape { name: (*n).into(), rows: r, cols: c, bias_rows: b })
                .collect(),
            parameters: params,
            bytes: blob.len(),
            bytes_over_4x_parameters: blob.len() as i64 - 4 * params as i64,
            crc32: crc.map(|c| format!("{c:08x}")),
            sha256: sha256_hex(blob),
            weights: p.weights,
            provenance,
        }
    }

    /// Reads a manifest (a regular file of at most [`MAX_MANIFEST_BYTES`]); `None` when there is
    /// none or it is not a manifest.
    pub fn read(path: &std::path::Path) -> Option<Self> {
        let bytes = gnrel_files::read_bounded(path, MAX_MANIFEST_BYTES, "manifest").ok()?;
        serde_json::from_slice(&bytes).ok()
    }

    /// The manifest as written: pretty JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}

/// The open dump: topology, maps, names and every layer as nested arrays,
/// `weight[i][j]` from input `i` to output `j` (`numpy.array(layer["weight"])` is `rows × cols`;
/// `y = x @ W + bias[item]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PolicyJson {
    /// `gnrel-policy-json`.
    pub schema: String,
    /// [`JSON_SCHEMA_VERSION`].
    pub schema_version: u32,
    /// The blob's format version.
    pub blob_format_version: u16,
    /// The robot's gymnasium id.
    pub environment: String,
    /// `sum`, `mean` or `max`.
    #[serde(with = "aggregation_name")]
    pub aggregation: Aggregation,
    /// Hidden width.
    pub width: usize,
    /// The graph and its maps.
    pub graph: Graph,
    /// Severity thresholds.
    pub thresholds: [f64; 3],
    /// The ε-rule's ε.
    pub epsilon: f64,
    /// How an action is made from the head's mean.
    pub action: String,
    /// What the log-std head is.
    pub log_std: String,
    /// What the blob stores the weights as (`f32` is not written: the dumps of f32 blobs are
    /// as before format 5); `layers` holds the values the network computes with either way.
    #[serde(default, skip_serializing_if = "is_f32")]
    pub weights: WeightType,
    /// Every layer.
    pub layers: Vec<LayerJson>,
    /// (version 2) The blob's measured fault table, when it carries one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault_table: Option<FaultTableJson>,
    /// The blob's detector profile (`gnrel_runtime::detect`), `null` without one.
    #[serde(default)]
    pub detector: Option<DetectorJson>,
}

/// `detector`: the blob's nominal profile for online fault detection, open.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorJson {
    /// Detector section version.
    pub detector_version: u8,
    /// Nominal episodes behind it and their first seed.
    pub episodes: u16,
    /// See `episodes`.
    pub seed: u32,
    /// Its parameters: κ, κᵢ, cap, confirm, bias ratio, changed share, memory, adaptation.
    #[serde(flatten)]
    pub params: gnrel_runtime::DetectorParams,
    /// Per feature: nominal level, spread, residual scale σ, flags.
    pub features: Vec<DetectorFeature>,
    /// Alarm thresholds: one per component (sensor), then one per action (actuator).
    pub thresholds: Vec<f64>,
    /// Predictor: row k is input k (features, actions, constant 1), column i predicted feature i.
    pub model: Vec<Vec<f64>>,
}

/// One feature of `detector.features`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectorFeature {
    /// Nominal level (mean).
    pub level: f64,
    /// Nominal spread (standard deviation).
    pub spread: f64,
    /// One-step residual scale.
    pub sigma: f64,
    /// Read exactly 0 on nominal episodes.
    pub may_zero: bool,
    /// Repeated exactly on nominal episodes.
    pub may_repeat: bool,
}

impl DetectorJson {
    /// The open form of a detector section (`None` when it does not parse for these dimensions).
    /// `obs_component` is the policy's observation → component map.
    pub fn of(bytes: &[u8], actions: usize, components: usize, obs_component: &[u16]) -> Option<Self> {
        use gnrel_runtime::detect::{FLAG_MAY_REPEAT, FLAG_MAY_ZERO, Profile};
        let map: Vec<u8> = obs_component.iter().flat_map(|c| c.to_le_bytes()).collect();
        let obs = obs_component.len();
        let p = Profile::parse(bytes, obs, actions, components, gnrel_runtime::blob::U16Table::new(&map)).ok()?;
        let features = (0..obs)
            .map(|i| DetectorFeature {
                level: f64::from(p.level(i)),
                spread: f64::from(p.spread(i)),
                sigma: f64::from(p.sigma(i)),
                may_zero: p.flags(i) & FLAG_MAY_ZERO != 0,
                may_repeat: p.flags(i) & FLAG_MAY_REPEAT != 0,
            })
            .collect();
        let faults = (0..components).map(gnrel_runtime::Fault::Sensor).chain((0..actions).map(gnrel_runtime::Fault::Actuator));
        Some(DetectorJson {
            detector_version: bytes[0],
            episodes: p.episodes(),
            seed: p.seed(),
            params: p.params(),
            features,
            thresholds: faults.map(|f| f64::from(p.threshold(f))).collect(),
            model: (0..obs + actions + 1).map(|k| (0..obs).map(|i| f64::from(p.weight(k, i))).collect()).collect(),
        })
    }
}

/// `fault_table`: the blob's measured fault table (`gnrel_runtime::table`), open.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultTableJson {
    /// Table section version.
    pub table_version: u8,
    /// Nominal episodes behind it.
    pub episodes: u16,
    /// Seed of its first episode.
    pub seed: u32,
    /// Shift kind it was measured under (0: none) and its strength.
    pub shift: u16,
    /// See `shift`.
    pub shift_strength: f64,
    /// Mean nominal return (the loss scale's 0).
    pub nominal_return: f64,
    /// Mean random-policy return (the loss scale's 1).
    pub random_return: f64,
    /// Drift threshold.
    pub drift_threshold: f64,
    /// Recorded relevance profile: each component's share.
    pub sensor_profile: Vec<f64>,
    /// Each action's share.
    pub actuator_profile: Vec<f64>,
    /// Every measured fault.
    pub records: Vec<FaultTableRecord>,
}

/// One measured fault of `fault_table.records`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RecordText")]
pub struct FaultTableRecord {
    /// `sensor` or `actuator`.
    pub kind: Kind,
    /// Component (sensor) or action (actuator) index.
    pub index: usize,
    /// The mode's family: `occluded`, `blocked`, `stuck`, `noisy`, `bias`, `weak`, `locked` or
    /// `limp` (dumps of schema 3 wrote the runtime's variant names, `zero` and `biased`: read
    /// as occluded or blocked, and bias).
    pub mode: Family,
    /// σ, b or k (0 for zero and stuck).
    pub strength: f64,
    /// Loss (0 nominal, 1 random policy).
    pub loss: f64,
    /// Its 95 % interval.
    pub interval: [f64; 2],
    /// Episodes behind it.
    pub episodes: u16,
    /// Goal tasks: the success rate lost.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success_lost: Option<f64>,
}

/// A record as read, before its mode is checked against its kind.
#[derive(Deserialize)]
struct RecordText {
    kind: Kind,
    index: usize,
    mode: String,
    strength: f64,
    loss: f64,
    interval: [f64; 2],
    episodes: u16,
    #[serde(default)]
    success_lost: Option<f64>,
}

impl TryFrom<RecordText> for FaultTableRecord {
    type Error = String;
    fn try_from(r: RecordText) -> Result<Self, String> {
        let mode = match (r.kind, r.mode.as_str()) {
            (Kind::Sensor, "zero") => Family::Occluded,
            (Kind::Actuator, "zero") => Family::Blocked,
            (_, "biased") => Family::Bias,
            (_, m) => Family::parse(m).ok_or_else(|| format!("no mode {m:?}"))?,
        };
        if !mode.fits(r.kind) {
            return Err(format!("a {} has no mode {mode}", r.kind));
        }
        let RecordText { kind, index, strength, loss, interval, episodes, success_lost, .. } = r;
        Ok(FaultTableRecord { kind, index, mode, strength, loss, interval, episodes, success_lost })
    }
}

impl FaultTableJson {
    /// The open form of a table section (`None` when it does not parse for these dimensions).
    pub fn of(bytes: &[u8], components: usize, actions: usize) -> Option<Self> {
        let t = gnrel_runtime::FaultTable::parse(bytes, components, actions).ok()?;
        let records = t
            .records()
            .map(|r| {
                let strength = r.mode.strength().unwrap_or(0.0);
                FaultTableRecord {
                    kind: r.fault.kind(),
                    index: r.fault.index(),
                    mode: r.mode.family(r.fault),
                    strength,
                    loss: f64::from(r.loss),
                    interval: r.interval.map(f64::from),
                    episodes: r.episodes,
                    success_lost: r.success_lost.map(f64::from),
                }
            })
            .collect();
        Some(FaultTableJson {
            table_version: gnrel_runtime::table::TABLE_VERSION,
            episodes: t.episodes(),
            seed: t.seed(),
            shift: t.conditions().shift,
            shift_strength: f64::from(t.conditions().strength),
            nominal_return: f64::from(t.nominal_return()),
            random_return: f64::from(t.random_return()),
            drift_threshold: f64::from(t.drift_threshold()),
            sensor_profile: (0..components).map(|c| f64::from(t.sensor_profile(c))).collect(),
            actuator_profile: (0..actions).map(|a| f64::from(t.actuator_profile(a))).collect(),
            records,
        })
    }
}

/// One layer of the dump.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LayerJson {
    /// Its name.
    pub name: String,
    /// Input rows.
    pub rows: usize,
    /// Output columns.
    pub cols: usize,
    /// Bias rows.
    pub bias_rows: usize,
    /// `weight[i][j]`.
    pub weight: Vec<Vec<f64>>,
    /// `bias[item][j]`.
    pub bias: Vec<Vec<f64>>,
}

impl PolicyJson {
    /// The dump of `p`.
    pub fn of(p: &PolicyWeights) -> Self {
        let d = p.dims();
        let layers = LAYER_NAMES
            .iter()
            .zip(d.layer_shapes())
            .zip(&p.layers)
            .map(|((name, [r, c, b]), v)| {
                let rows = |from: usize, n: usize| {
                    (0..n).map(|i| v[(from + i) * c..(from + i + 1) * c].iter().map(|&x| f64::from(x)).collect()).collect()
                };
                LayerJson { name: (*name).into(), rows: r, cols: c, bias_rows: b, weight: rows(0, r), bias: rows(r, b) }
            })
            .collect();
        PolicyJson {
            schema: "gnrel-policy-json".into(),
            schema_version: JSON_SCHEMA_VERSION,
            blob_format_version: gnrel_runtime::blob::version_for(
                !p.topology.fault_table.is_empty(),
                !p.topology.detector.is_empty(),
                !p.topology.robot_file.is_empty(),
                p.weights != gnrel_runtime::WeightType::F32,
                !p.topology.model.is_empty(),
            ),
            weights: p.weights,
            environment: p.topology.robot.clone(),
            aggregation: p.aggregation,
            width: p.width,
            graph: Graph::of(p),
            thresholds: p.topology.thresholds.map(f64::from),
            epsilon: f64::from(p.topology.epsilon),
            action: "centre + half * tanh(mean), centre = (lo + hi) / 2, half = (hi - lo) / 2".into(),
            log_std: "raw head output; the trainer's log sigma is -5 + 3.5 * (tanh(raw) + 1)".into(),
            layers,
            fault_table: FaultTableJson::of(&p.topology.fault_table, d.components, d.actions),
            detector: DetectorJson::of(&p.topology.detector, d.actions, d.components, &p.topology.obs_component),
        }
    }

    /// The dump as written: compact JSON with a final newline.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default() + "\n"
    }
}
