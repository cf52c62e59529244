//! [`TrainConfig`]: everything that defines a run, its defaults (the one source the CLI's
//! flags read; reasons in `docs/train.md`) and its validation.
use crate::error::TrainError;
use crate::sac::SacConfig;
use gnrel_models::robot::Robot;
use gnrel_runtime::Aggregation;
use gnrel_runtime::host::MAX_WIDTH;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::path::Path;

pub use gnrel_exporter::manifest::Arch;

/// Hidden layer widths, written `256,256` (`gnrel train --actor-hidden`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Layers(pub Vec<usize>);

impl std::fmt::Display for Layers {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self.0.iter().map(usize::to_string).collect();
        f.write_str(&parts.join(","))
    }
}

impl std::str::FromStr for Layers {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        s.split(',')
            .map(|p| p.trim().parse::<usize>().map_err(|e| format!("{p:?} in {s:?}: {e} (expected e.g. 256,256)")))
            .collect::<Result<_, _>>()
            .map(Layers)
    }
}

/// Everything that defines a run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    /// Gymnasium id of the environment.
    pub env: String,
    /// Actor architecture.
    pub arch: Arch,
    /// Critic architecture.
    pub critic: Arch,
    /// Total environment steps.
    pub steps: u64,
    /// Seed of everything.
    pub seed: u64,
    /// GN hidden width (actor, and GN critics).
    pub width: usize,
    /// GN aggregation.
    pub aggregation: Aggregation,
    /// MLP actor hidden layers.
    pub actor_hidden: Vec<usize>,
    /// MLP critic hidden layers.
    pub critic_hidden: Vec<usize>,
    /// Replay capacity.
    pub buffer_size: usize,
    /// Steps of uniformly random actions before learning starts.
    pub learning_starts: u64,
    /// Gradient updates per environment step once learning.
    pub updates_per_step: u32,
    /// SAC hyper-parameters.
    pub sac: SacConfig,
    /// Deterministic evaluation every this many steps (0: only at the end).
    pub eval_every: u64,
    /// Episodes per periodic evaluation.
    pub eval_episodes: usize,
    /// Episodes of the final evaluation.
    pub final_eval_episodes: usize,
    /// Checkpoint at the first episode boundary after every this many steps.
    pub checkpoint_every: u64,
    /// Losses and SPS are logged every this many steps.
    pub log_every: u64,
    /// Threads of each SAC update (1 or 2: the twin critics run side by side). The run's
    /// results are bit-identical for either; `--resume` may change it.
    #[serde(default = "one_thread")]
    pub threads: usize,
    /// The fault the robot trains (and is evaluated) under, written as `gnrel eval --fault`
    /// takes it (`sensor:NAME[:MODE]`, `actuator:NAME[:MODE]`); none by default.
    #[serde(default)]
    pub fault: Option<String>,
    /// For noisy and biased sensor faults: every observation feature's nominal spread (its
    /// standard deviation over fault-free episodes of a reference policy, as `gnrel faults`
    /// measures it); empty otherwise.
    #[serde(default)]
    pub fault_spread: Vec<f64>,
    /// The policy or run the learner starts from instead of its seeded initialisation.
    #[serde(default)]
    pub init_from: Option<InitFrom>,
    /// The first this many updates train the critics only (the actor and the temperature
    /// stay): fine-tuning from a blob, whose critics start untrained, would otherwise follow
    /// their arbitrary gradients away from the policy it started from.
    #[serde(default)]
    pub critic_warmup: u64,
}

/// What a run starts from (`gnrel train --init-from`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InitFrom {
    /// The file, as given.
    pub path: String,
    /// What it holds.
    pub kind: InitKind,
    /// CRC-32 of the whole file: a run (and its `--resume`) starts from exactly these bytes.
    pub crc32: u32,
}

/// The kinds of file a run can start from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InitKind {
    /// A `.gnrl` policy blob: the GN actor's weights (the critics start from the seed).
    Blob,
    /// A run's `checkpoint.bin`: the actor, both critics, their targets and the temperature
    /// (the optimisers and the replay buffer start afresh).
    Checkpoint,
}

fn one_thread() -> usize {
    1
}

impl Default for TrainConfig {
    /// The defaults of every hyper-parameter (no environment, no steps, seed 1).
    fn default() -> Self {
        TrainConfig {
            env: String::new(),
            arch: Arch::Gn,
            critic: Arch::Mlp,
            steps: 0,
            seed: 1,
            width: 64,
            aggregation: Aggregation::Sum,
            actor_hidden: vec![256, 256],
            critic_hidden: vec![256, 256],
            buffer_size: 1_000_000,
            learning_starts: 5_000,
            updates_per_step: 1,
            sac: SacConfig::default(),
            eval_every: 10_000,
            eval_episodes: 5,
            final_eval_episodes: 10,
            checkpoint_every: 5_000,
            log_every: 1_000,
            threads: default_threads(),
            fault: None,
            fault_spread: Vec::new(),
            init_from: None,
            critic_warmup: 0,
        }
    }
}

impl TrainConfig {
    /// The defaults for a run of `arch` on `env`.
    pub fn new(env: &str, arch: Arch, steps: u64, seed: u64) -> Self {
        TrainConfig { env: env.to_owned(), arch, steps, seed, ..TrainConfig::default() }
    }

    /// A small, fast run that still exercises every part of the loop (random steps, updates,
    /// periodic and final evaluation, checkpoints, logging): for tests and CI, not for results.
    pub fn smoke(env: &str, steps: u64, seed: u64) -> Self {
        TrainConfig {
            width: 8,
            critic_hidden: vec![32, 32],
            buffer_size: 5_000,
            learning_starts: 200,
            sac: SacConfig { batch: 32, ..SacConfig::default() },
            eval_every: 500,
            eval_episodes: 1,
            final_eval_episodes: 1,
            checkpoint_every: 300,
            log_every: 100,
            ..TrainConfig::new(env, Arch::Gn, steps, seed)
        }
    }

    /// The robot the configuration's `env` names ([`Robot::resolve`]): `given` (the robot file
    /// the caller loaded) where the run is of it, else a built-in, or the robot file the run
    /// records, read and checked against its digest.
    pub fn robot(&self, given: Option<&Robot>) -> Result<Robot, TrainError> {
        Ok(Robot::resolve(&self.env, given)?)
    }

    /// Checks every setting against the run's robot (which must be the one `env` names).
    pub fn validate(&self, robot: &Robot) -> Result<(), TrainError> {
        if self.robot(Some(robot))? != *robot {
            return Err(TrainError::Invalid(format!("the run is of {}, the robot given is {}", self.env, robot.config_name())));
        }
        let bad = |m: String| Err(TrainError::Invalid(m));
        if self.steps == 0 {
            return bad("--steps must be at least 1".into());
        }
        if self.sac.batch == 0 || self.width == 0 || self.buffer_size == 0 || self.eval_episodes == 0 || self.log_every == 0 {
            return bad("--batch-size, --width, --buffer-size, --eval-episodes and --log-every must be at least 1".into());
        }
        if !(0.0..=1.0).contains(&self.sac.tau) || !(0.0..=1.0).contains(&self.sac.gamma) {
            return bad(format!("--tau {} and --gamma {} must lie in [0, 1]", self.sac.tau, self.sac.gamma));
        }
        if self.sac.alpha <= 0.0 || !self.sac.alpha.is_finite() {
            return bad(format!("--alpha {} must be positive", self.sac.alpha));
        }
        for (name, lr) in [("--actor-lr", self.sac.actor_lr), ("--critic-lr", self.sac.critic_lr), ("--alpha-lr", self.sac.alpha_lr)] {
            if lr <= 0.0 || !lr.is_finite() {
                return bad(format!("{name} {lr} must be positive"));
            }
        }
        let hidden = [&self.actor_hidden, &self.critic_hidden];
        if hidden.iter().any(|h| h.is_empty() || h.contains(&0)) {
            return bad("hidden layer lists need at least one layer, each at least 1 wide".into());
        }
        if let Some(spec) = &self.fault {
            let graph = gnrel_models::RobotGraph::for_robot(robot)?;
            let injection = gnrel_models::fault::parse(spec, &graph)?;
            let n = graph.obs.len();
            if injection.needs_spread() && (self.fault_spread.len() != n || self.fault_spread.iter().any(|s| !s.is_finite() || *s < 0.0)) {
                return bad(format!(
                    "--fault {spec} is relative to each feature's nominal spread, and none was given ({} of {n} values); \
                     pass --spread-from POLICY.gnrl (or --init-from a blob) to measure it",
                    self.fault_spread.len()
                ));
            }
        } else if !self.fault_spread.is_empty() {
            return bad("a nominal spread was given without a --fault".into());
        }
        if !(1..=2).contains(&self.threads) {
            return bad(format!("--threads {} must be 1 or 2 (an update splits its work over at most two threads)", self.threads));
        }
        if self.final_eval_episodes == 0 || self.updates_per_step == 0 {
            return bad("--final-eval-episodes and --updates-per-step must be at least 1".into());
        }
        if self.buffer_size < self.sac.batch {
            return bad(format!(
                "--buffer-size {} is smaller than --batch-size {}: a minibatch could not be drawn",
                self.buffer_size, self.sac.batch
            ));
        }
        if let Some(t) = self.sac.target_entropy
            && !t.is_finite()
        {
            return bad(format!("--target-entropy {t} must be a finite number"));
        }
        let gn = self.arch == Arch::Gn || self.critic == Arch::Gn;
        if gn && self.width > MAX_WIDTH {
            return bad(format!("--width {} is wider than the runtime reads ({MAX_WIDTH}); a run that trains must export", self.width));
        }
        self.check_memory(robot)?;
        Ok(())
    }

    /// Refuses a run whose learner and replay buffer would not fit in this machine's memory
    /// (a rough lower bound: parameters with Adam moments and gradients, and the buffer).
    fn check_memory(&self, robot: &Robot) -> Result<(), TrainError> {
        let g = gnrel_models::RobotGraph::for_robot(robot)?;
        let (od, ad) = (g.obs.len(), g.actions.len());
        let mlp = |input: usize, hidden: &[usize], out: usize| -> f64 {
            let sizes: Vec<usize> = std::iter::once(input).chain(hidden.iter().copied()).chain(std::iter::once(out)).collect();
            sizes.windows(2).map(|w| (w[0] as f64 + 1.0) * w[1] as f64).sum()
        };
        let gn = g.topology().dims(self.width.min(MAX_WIDTH)).parameters() as f64;
        let actor = match self.arch {
            Arch::Gn => gn,
            Arch::Mlp => mlp(od, &self.actor_hidden, 2 * ad),
        };
        let critic = match self.critic {
            Arch::Gn => gn,
            Arch::Mlp => mlp(od + ad, &self.critic_hidden, 1),
        };
        // Actor and its Adam state; two critics, two targets, their Adam state: 4 floats each.
        let learner = 4.0 * 4.0 * (actor + 4.0 * critic);
        let replay = 4.0 * self.buffer_size as f64 * (2 * od + ad + 2) as f64;
        let need = learner + replay;
        let have = memory_bytes();
        if need > 0.8 * have {
            let gb = |b: f64| b / 1e9;
            return Err(TrainError::Invalid(format!(
                "the learner ({:.1} GB) and replay buffer ({:.1} GB) need more than 80 % of this machine's {:.1} GB of memory; \
                 reduce --critic-hidden, --actor-hidden, --width or --buffer-size",
                gb(learner),
                gb(replay),
                gb(have)
            )));
        }
        Ok(())
    }

    /// The settings in which `other` differs from `self`, besides `steps` and
    /// `checkpoint_every` (which a resumed run may change: neither changes what is learned),
    /// as `name: checkpoint X, given Y`.
    pub fn differences(&self, other: &TrainConfig) -> Vec<String> {
        let (Value::Object(a), Value::Object(b)) = (self.to_json(), other.to_json()) else { return vec![] };
        a.iter()
            .filter(|(k, v)| !RESUMABLE.contains(&k.as_str()) && b.get(k.as_str()) != Some(v))
            .map(|(k, v)| format!("{k}: checkpoint {v}, given {}", b.get(k.as_str()).unwrap_or(&Value::Null)))
            .collect()
    }

    /// This configuration with every setting `given` says the user did not give (by its
    /// `config.json` key; `sac` for the SAC settings) taken from `recorded`, the run's own:
    /// a resumed run continues with its settings, and only a setting given anew can differ
    /// (refused by the resume unless it is one of [`RESUMABLE`]).
    pub fn resumed_from(&self, recorded: &TrainConfig, given: impl Fn(&str) -> bool) -> Result<TrainConfig, TrainError> {
        let (Value::Object(mut mine), Value::Object(old)) = (self.to_json(), recorded.to_json()) else {
            return Ok(self.clone());
        };
        for (k, v) in old {
            if !given(&k) {
                mine.insert(k, v);
            }
        }
        serde_json::from_value(Value::Object(mine)).map_err(|e| TrainError::Invalid(format!("the recorded configuration: {e}")))
    }

    /// The configuration as JSON with its f32 fields in their shortest form (0.99, not
    /// 0.9900000095367432).
    pub fn to_json(&self) -> Value {
        serde_json::to_string(self).ok().and_then(|s| serde_json::from_str(&s).ok()).unwrap_or(Value::Null)
    }
}

/// The settings `--resume` may change.
const RESUMABLE: [&str; 3] = ["steps", "checkpoint_every", "threads"];

/// The machine's memory in bytes (`MemTotal` of `/proc/meminfo`; 16 GiB where unknown).
fn memory_bytes() -> f64 {
    let kb = std::fs::read_to_string("/proc/meminfo").ok().and_then(|m| {
        m.lines().find_map(|l| l.strip_prefix("MemTotal:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
    });
    kb.map_or(16.0 * (1u64 << 30) as f64, |k| k * 1024.0)
}

/// SplitMix64 finaliser: independent-looking seeds from `(seed, stream, index)`.
pub fn mix(seed: u64, stream: u64, index: u64) -> u64 {
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ index.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The run's random streams, each seeded by [`mix`] from the run's seed: stream 0 seeds the
/// learner's initialisation (index 0), the exploration generator (1) and the update generator
/// (2); episode `k`'s reset noise is `(seed, TRAIN, k)`; evaluation `i`'s episode `k` is
/// `(seed, EVAL + (i << 8), k)`.
pub mod stream {
    /// Learner initialisation and the two generators.
    pub const INIT: u64 = 0;
    /// Training episodes' reset noise.
    pub const TRAIN: u64 = 1;
    /// Evaluation episodes' reset noise.
    pub const EVAL: u64 = 2;
}

/// Threads of an update unless told: two where the machine has them, else one (the result is
/// bit-identical either way).
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().min(2))
}

/// What a resumed run reads of `config.json`.
#[derive(serde::Deserialize)]
pub(crate) struct ConfigRecord {
    pub(crate) config: TrainConfig,
    /// Absent in the records of runs started before gnrel recorded it.
    #[serde(default)]
    pub(crate) model_sha256: Option<String>,
}

/// `config.json` of the run in `out`, read and parsed.
fn record(out: &Path) -> Result<(ConfigRecord, std::path::PathBuf), TrainError> {
    let path = out.join("config.json");
    let bad = |why: String| TrainError::Products { path: path.clone(), why };
    let bytes = gnrel_files::read_bounded(&path, 1 << 20, "run configuration").map_err(|e| bad(e.to_string()))?;
    let record = serde_json::from_slice::<ConfigRecord>(&bytes).map_err(|e| bad(format!("no run configuration in it: {e}")))?;
    Ok((record, path))
}

/// The physics digest of the model the run in `out` was started on, as its `config.json`
/// records it; `None` for a run started before gnrel recorded it.
pub fn recorded_model(out: &Path) -> Result<Option<[u8; 32]>, TrainError> {
    let (record, path) = record(out)?;
    match record.model_sha256.filter(|h| !h.is_empty()) {
        None => Ok(None),
        Some(h) => gnrel_models::robot::sha256_of_hex(&h)
            .map(Some)
            .ok_or_else(|| TrainError::Products { path, why: format!("model_sha256 '{h}' is not a SHA-256") }),
    }
}

/// The configuration `config.json` of the run in `out` records (what `--resume` continues).
pub fn recorded_config(out: &Path) -> Result<TrainConfig, TrainError> {
    Ok(record(out)?.0.config)
}
