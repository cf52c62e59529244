//! [`TrainState`], the checkpoint of a run, and its file: written atomically (temporary file,
//! fsync, rename), read back with its magic, format version, length and CRC-32 checked.
//!
//! Layout: magic `b"GNCK"`, format version `u32` LE, payload length `u64` LE, CRC-32 of the
//! payload `u32` LE, then the payload (the postcard encoding of [`TrainState`]).
use crate::config::TrainConfig;
use crate::error::{TrainError, io};
use crate::replay::Replay;
use crate::sac::Sac;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::io::Read;
use std::path::Path;

/// The losses a curve line averages, in the order of [`LOSS_NAMES`].
pub const LOSSES: usize = 8;
/// The curve names of the averaged losses.
pub const LOSS_NAMES: [&str; LOSSES] = [
    "losses/qf1",
    "losses/qf2",
    "losses/qf1_values",
    "losses/qf2_values",
    "losses/actor",
    "losses/alpha",
    "losses/alpha_loss",
    "losses/log_pi",
];

/// Everything a resumed run needs (see the module docs).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TrainState {
    /// The run's configuration.
    pub config: TrainConfig,
    /// The learner.
    pub sac: Sac,
    /// The replay buffer.
    pub replay: Replay,
    /// Generator of exploration actions.
    pub rng_act: Pcg64,
    /// Generator of minibatches and reparameterisation noise.
    pub rng_update: Pcg64,
    /// Next environment step to take.
    pub step: u64,
    /// Episodes finished.
    pub episode: u64,
    /// Evaluations done.
    pub evals: u64,
    /// Bytes of `curve.jsonl` written up to this state.
    pub curve_bytes: u64,
    /// Best periodic evaluation: (step, mean return, actor parameters).
    pub best: Option<(u64, f64, Vec<f32>)>,
    /// (step, mean, std) of every evaluation.
    pub eval_history: Vec<(u64, f64, f64)>,
    /// (step, return) of every training episode.
    pub episode_history: Vec<(u64, f64)>,
    /// Seconds of training before this state (across resumptions).
    pub seconds: f64,
    /// The first step at which an episode end writes a checkpoint.
    pub next_checkpoint: u64,
    /// Loss sums since the last loss line, and their count (the line averages them).
    pub loss_sum: [f64; LOSSES],
    /// See `loss_sum`.
    pub loss_n: u64,
    /// Diverged simulations so far.
    pub diverged: u64,
}

const MAGIC: &[u8; 4] = b"GNCK";
/// Checkpoint format version (bump on any change of [`TrainState`]).
pub const CHECKPOINT_VERSION: u32 = 2;

/// Writes `state` to `path` atomically (temporary file, fsync, rename): afterwards `path`
/// holds this state or, on an error, the previous one.
pub fn save_checkpoint(path: &Path, state: &TrainState) -> Result<(), TrainError> {
    let payload = postcard::to_stdvec(state).map_err(|e| TrainError::Invalid(format!("checkpoint encoding: {e}")))?;
    let mut head = Vec::with_capacity(20);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    head.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    head.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    let mut f = gnrel_files::Staged::new(path)?;
    f.write_all(&head)?;
    f.write_all(&payload)?;
    Ok(f.commit()?)
}

/// Reads a checkpoint's bytes: a regular file whose length is the one its header states
/// (so a device, a pipe or a file of another kind is refused after at most 20 bytes).
fn read_checkpoint_bytes(path: &Path) -> Result<Vec<u8>, TrainError> {
    let corrupt = |why: String| TrainError::Corrupt { path: path.to_owned(), why };
    let meta = std::fs::metadata(path).map_err(|e| match e.kind() {
        std::io::ErrorKind::NotFound => TrainError::NoCheckpoint { path: path.to_owned(), why: "file not found".into() },
        _ => TrainError::Io { path: path.to_owned(), error: e },
    })?;
    if !meta.is_file() {
        return Err(corrupt("not a regular file".into()));
    }
    let mut f = std::fs::File::open(path).map_err(io(path))?;
    let mut head = [0u8; 20];
    if meta.len() < 20 || f.read_exact(&mut head).is_err() || &head[..4] != MAGIC {
        return Err(corrupt("not a gnrel checkpoint (bad magic or shorter than its header)".into()));
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&head[8..16]);
    let stated = u64::from_le_bytes(len8);
    if meta.len() - 20 != stated {
        return Err(corrupt(format!("payload is {} bytes, header says {stated} (truncated?)", meta.len() - 20)));
    }
    let mut bytes = head.to_vec();
    f.take(stated).read_to_end(&mut bytes).map_err(io(path))?;
    Ok(bytes)
}

/// Reads and verifies a checkpoint.
pub fn load_checkpoint(path: &Path) -> Result<TrainState, TrainError> {
    let bytes = read_checkpoint_bytes(path)?;
    let corrupt = |why: String| TrainError::Corrupt { path: path.to_owned(), why };
    if bytes.len() < 20 || &bytes[..4] != MAGIC {
        return Err(corrupt("not a gnrel checkpoint (bad magic or shorter than its header)".into()));
    }
    let u32_at = |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let version = u32_at(4);
    if version != CHECKPOINT_VERSION {
        return Err(corrupt(format!("format version {version}, this build reads version {CHECKPOINT_VERSION}")));
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&bytes[8..16]);
    let len = u64::from_le_bytes(len8);
    let crc = u32_at(16);
    let payload = &bytes[20..];
    if payload.len() as u64 != len {
        return Err(corrupt(format!("payload is {} bytes, header says {len} (truncated?)", payload.len())));
    }
    let actual = crc32fast::hash(payload);
    if actual != crc {
        return Err(corrupt(format!("CRC-32 {actual:08x}, header says {crc:08x}")));
    }
    let mut state: TrainState = postcard::from_bytes(payload).map_err(|e| corrupt(format!("decoding: {e}")))?;
    state.sac.rebuild();
    Ok(state)
}
