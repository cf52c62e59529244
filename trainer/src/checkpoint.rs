//! [`TrainState`], the checkpoint of a run, and its file: written atomically (temporary file,
//! fsync, rename), read back with its magic, format version, length and CRC-32 checked.
//!
//! Layout: magic `b"GNCK"`, format version `u32` LE, payload length `u64` LE, CRC-32 of the
//! payload `u32` LE, then the payload (the postcard encoding of [`TrainState`]).
use crate::config::TrainConfig;
use crate::error::{TrainError, io};
use crate::replay::Replay;
use crate::sac::Sac;
use gnrel_models::robot::Robot;
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};
use std::io::{Read, Seek};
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

impl TrainState {
    /// The state of a run that has not taken a step: `sac` the learner it starts from, an
    /// empty buffer of the configuration's size for `env`'s observations and actions, the
    /// generators seeded from the run's seed.
    pub fn initial(cfg: &TrainConfig, sac: Sac, env: &gnrel_models::env::Env) -> Self {
        use crate::config::{mix, stream};
        use rand::SeedableRng;
        TrainState {
            config: cfg.clone(),
            sac,
            replay: Replay::new(cfg.buffer_size, env.obs_dim(), env.action_dim()),
            rng_act: Pcg64::seed_from_u64(mix(cfg.seed, stream::INIT, 1)),
            rng_update: Pcg64::seed_from_u64(mix(cfg.seed, stream::INIT, 2)),
            step: 0,
            episode: 0,
            evals: 0,
            curve_bytes: 0,
            best: None,
            eval_history: vec![],
            episode_history: vec![],
            seconds: 0.0,
            next_checkpoint: cfg.checkpoint_every,
            loss_sum: [0.0; LOSSES],
            loss_n: 0,
            diverged: 0,
        }
    }
}

const MAGIC: &[u8; 4] = b"GNCK";
/// Checkpoint format version (bump on any change of [`TrainState`]). Version 1 (before the
/// configuration gained `threads`, `fault`, `fault_spread`, `init_from` and `critic_warmup`) is
/// still read, with those at their defaults: no fault, no start file, one thread.
pub const CHECKPOINT_VERSION: u32 = 2;

/// Format version 1: the same state with the shorter configuration.
mod v1 {
    use super::{LOSSES, TrainState};
    use crate::config::{Arch, TrainConfig};
    use crate::replay::Replay;
    use crate::sac::{Sac, SacConfig};
    use gnrel_runtime::Aggregation;
    use rand_pcg::Pcg64;
    use serde::Deserialize;

    #[derive(Deserialize)]
    pub(super) struct Config {
        env: String,
        arch: Arch,
        critic: Arch,
        steps: u64,
        seed: u64,
        width: usize,
        aggregation: Aggregation,
        actor_hidden: Vec<usize>,
        critic_hidden: Vec<usize>,
        buffer_size: usize,
        learning_starts: u64,
        updates_per_step: u32,
        sac: SacConfig,
        eval_every: u64,
        eval_episodes: usize,
        final_eval_episodes: usize,
        checkpoint_every: u64,
        log_every: u64,
    }

    #[derive(Deserialize)]
    pub(super) struct State {
        config: Config,
        sac: Sac,
        replay: Replay,
        rng_act: Pcg64,
        rng_update: Pcg64,
        step: u64,
        episode: u64,
        evals: u64,
        curve_bytes: u64,
        best: Option<(u64, f64, Vec<f32>)>,
        eval_history: Vec<(u64, f64, f64)>,
        episode_history: Vec<(u64, f64)>,
        seconds: f64,
        next_checkpoint: u64,
        loss_sum: [f64; LOSSES],
        loss_n: u64,
        diverged: u64,
    }

    impl From<State> for TrainState {
        fn from(s: State) -> Self {
            let c = s.config;
            let config = TrainConfig {
                env: c.env,
                arch: c.arch,
                critic: c.critic,
                steps: c.steps,
                seed: c.seed,
                width: c.width,
                aggregation: c.aggregation,
                actor_hidden: c.actor_hidden,
                critic_hidden: c.critic_hidden,
                buffer_size: c.buffer_size,
                learning_starts: c.learning_starts,
                updates_per_step: c.updates_per_step,
                sac: c.sac,
                eval_every: c.eval_every,
                eval_episodes: c.eval_episodes,
                final_eval_episodes: c.final_eval_episodes,
                checkpoint_every: c.checkpoint_every,
                log_every: c.log_every,
                threads: 1,
                fault: None,
                fault_spread: Vec::new(),
                init_from: None,
                critic_warmup: 0,
            };
            TrainState {
                config,
                sac: s.sac,
                replay: s.replay,
                rng_act: s.rng_act,
                rng_update: s.rng_update,
                step: s.step,
                episode: s.episode,
                evals: s.evals,
                curve_bytes: s.curve_bytes,
                best: s.best,
                eval_history: s.eval_history,
                episode_history: s.episode_history,
                seconds: s.seconds,
                next_checkpoint: s.next_checkpoint,
                loss_sum: s.loss_sum,
                loss_n: s.loss_n,
                diverged: s.diverged,
            }
        }
    }
}

/// Writes `state` to `path` atomically (temporary file, fsync, rename): afterwards `path`
/// holds this state or, on an error, the previous one.
pub fn save_checkpoint(path: &Path, state: &TrainState) -> Result<(), TrainError> {
    let payload = postcard::to_stdvec(state).map_err(|e| TrainError::Invalid(format!("checkpoint encoding: {e}")))?;
    let mut head = Vec::with_capacity(20);
    head.extend_from_slice(MAGIC);
    head.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    head.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    head.extend_from_slice(&gnrel_runtime::crc32(&payload).to_le_bytes());
    let mut f = gnrel_files::Staged::new(path)?;
    f.write_all(&head)?;
    f.write_all(&payload)?;
    Ok(f.commit()?)
}

/// The largest checkpoint payload read (4 GiB: a one-million-transition buffer of the largest
/// supported robot is a few hundred MB).
pub const MAX_CHECKPOINT_BYTES: u64 = 4 << 30;

/// Reads a checkpoint's format version and verified payload: a regular file whose header
/// (magic, a version this build reads, the payload's length, at most
/// [`MAX_CHECKPOINT_BYTES`]) fits the file, so a device, a pipe or a file of another kind is
/// refused after at most 20 bytes; the CRC-32 is streamed before the payload is read into
/// memory, so a large file that is not a checkpoint costs none.
fn read_payload(path: &Path) -> Result<(u32, Vec<u8>), TrainError> {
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
    let u32_at = |i: usize| u32::from_le_bytes([head[i], head[i + 1], head[i + 2], head[i + 3]]);
    let version = u32_at(4);
    if version != CHECKPOINT_VERSION && version != 1 {
        return Err(corrupt(format!("format version {version}, this build reads versions 1 and {CHECKPOINT_VERSION}")));
    }
    let mut len8 = [0u8; 8];
    len8.copy_from_slice(&head[8..16]);
    let stated = u64::from_le_bytes(len8);
    if meta.len() - 20 != stated {
        return Err(corrupt(format!("payload is {} bytes, header says {stated} (truncated?)", meta.len() - 20)));
    }
    if stated > MAX_CHECKPOINT_BYTES {
        return Err(corrupt(format!("{stated} bytes of payload, more than the {MAX_CHECKPOINT_BYTES} a checkpoint of this build can be")));
    }
    let crc = u32_at(16);
    let mut sum = gnrel_runtime::Crc32::new();
    let mut chunk = vec![0u8; 1 << 20];
    let mut left = stated;
    while left > 0 {
        let n = chunk.len().min(usize::try_from(left).unwrap_or(usize::MAX));
        f.read_exact(&mut chunk[..n]).map_err(io(path))?;
        sum.update(&chunk[..n]);
        left -= n as u64;
    }
    if sum.finish() != crc {
        return Err(corrupt(format!("CRC-32 {:08x}, header says {crc:08x}", sum.finish())));
    }
    // The same open file (a checkpoint is replaced by rename, never rewritten in place).
    f.seek(std::io::SeekFrom::Start(20)).map_err(io(path))?;
    let mut payload = Vec::new();
    f.take(stated).read_to_end(&mut payload).map_err(io(path))?;
    Ok((version, payload))
}

/// Reads and verifies a checkpoint; the state and its run's robot ([`TrainConfig::robot`]:
/// `given`, the robot file the caller loaded, where the run is of it).
pub fn load_checkpoint(path: &Path, given: Option<&Robot>) -> Result<(TrainState, Robot), TrainError> {
    let state = decode(path)?;
    let robot = state.config.robot(given)?;
    checked(path, state, robot)
}

/// [`load_checkpoint`] of a checkpoint that may be of another robot file than `given` (a run of
/// another task, `train --init-from`): its run's robot is `given` where the run is of it, else
/// the file its configuration records (checked against the digest recorded). Read once.
pub fn load_checkpoint_of_its_robot(path: &Path, given: Option<&Robot>) -> Result<(TrainState, Robot), TrainError> {
    let state = decode(path)?;
    let robot = state.config.robot(given).or_else(|_| state.config.robot(None))?;
    checked(path, state, robot)
}

fn decode(path: &Path) -> Result<TrainState, TrainError> {
    let (version, payload) = read_payload(path)?;
    let decoded =
        if version == 1 { postcard::from_bytes::<v1::State>(&payload).map(TrainState::from) } else { postcard::from_bytes(&payload) };
    let mut state: TrainState = decoded.map_err(|e| TrainError::Corrupt { path: path.to_owned(), why: format!("decoding: {e}") })?;
    state.sac.rebuild();
    Ok(state)
}

fn checked(path: &Path, state: TrainState, robot: Robot) -> Result<(TrainState, Robot), TrainError> {
    check_structure(&state, &robot).map_err(|why| TrainError::Corrupt { path: path.to_owned(), why })?;
    Ok((state, robot))
}

/// A decoded state is refused unless its learner and buffer have exactly the shapes its own
/// configuration builds for its robot (a checkpoint with a valid CRC can still be made
/// inconsistent on purpose; nothing downstream may index by shapes it did not check).
fn check_structure(s: &TrainState, robot: &Robot) -> Result<(), String> {
    s.config.validate(robot).map_err(|e| format!("its configuration: {e}"))?;
    let env = gnrel_models::env::Env::new(robot, 0).map_err(|e| e.to_string())?;
    let fresh = crate::learner::initial_learner(&s.config, &env);
    let (a, b) = (&s.sac, &fresh);
    let same = a.actor == b.actor
        && a.critic == b.critic
        && a.actor_p.len() == b.actor_p.len()
        && a.q_p.iter().chain(&a.q_target).all(|p| p.len() == b.q_p[0].len())
        && a.centre.len() == b.centre.len()
        && a.half.len() == b.half.len()
        && s.best.as_ref().is_none_or(|(_, _, p)| p.len() == b.actor_p.len())
        && a.optimisers_fit();
    if !same {
        return Err("its networks do not have the shapes its configuration builds (a corrupt or altered checkpoint)".into());
    }
    if !s.replay.is_consistent(env.obs_dim(), env.action_dim()) {
        return Err("its replay buffer does not have the shapes of its robot".into());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A small valid state of a Hopper run.
    fn state() -> TrainState {
        let env = gnrel_models::env::Env::new(&gnrel_models::robot::BuiltIn::Hopper.robot(), 0).expect("env");
        let cfg = TrainConfig::smoke("hopper", 100, 5);
        TrainState::initial(&cfg, crate::learner::initial_learner(&cfg, &env), &env)
    }

    #[test]
    fn a_checkpoint_whose_shapes_do_not_fit_its_configuration_is_corrupt() {
        let dir = std::env::temp_dir().join(format!("gnrel-ckpt-shapes-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("checkpoint.bin");
        save_checkpoint(&path, &state()).expect("save");
        load_checkpoint(&path, None).expect("a consistent checkpoint loads");
        type Alteration = (&'static str, fn(&mut TrainState));
        let alter: [Alteration; 4] = [
            ("a critic's parameters", |s| {
                s.sac.q_p[1].pop();
            }),
            ("the actor's parameters", |s| s.sac.actor_p.push(0.0)),
            ("the critic's layers", |s| s.sac.critic = s.sac.actor.clone()),
            ("the best actor", |s| s.best = Some((1, 0.0, vec![0.0; 3]))),
        ];
        for (what, f) in alter {
            let mut s = state();
            f(&mut s);
            save_checkpoint(&path, &s).expect("save");
            let e = load_checkpoint(&path, None).err().unwrap_or_else(|| panic!("{what}: accepted"));
            assert!(e.to_string().contains("shapes"), "{what}: {e}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_version_1_checkpoint_is_read_with_the_new_settings_at_their_defaults() {
        let env = gnrel_models::env::Env::new(&gnrel_models::robot::BuiltIn::Hopper.robot(), 0).expect("env");
        let cfg = TrainConfig { threads: 2, ..TrainConfig::smoke("hopper", 100, 5) };
        let sac = crate::learner::initial_learner(&cfg, &env);
        let state = TrainState {
            replay: Replay::new(10, env.obs_dim(), env.action_dim()),
            rng_act: rand::SeedableRng::seed_from_u64(1),
            rng_update: rand::SeedableRng::seed_from_u64(2),
            step: 42,
            episode: 1,
            curve_bytes: 7,
            episode_history: vec![(40, 1.5)],
            seconds: 3.0,
            next_checkpoint: 300,
            ..TrainState::initial(&cfg, sac, &env)
        };
        // Postcard writes fields in order, and the new settings are the configuration's last
        // fields: a version-1 payload is this state's with their bytes cut out.
        let full = postcard::to_stdvec(&state).expect("encode");
        let c = &state.config;
        let config_len = postcard::to_stdvec(c).expect("encode").len();
        let tail_len = postcard::to_stdvec(&(c.threads, &c.fault, &c.fault_spread, &c.init_from, c.critic_warmup)).expect("encode").len();
        let payload = [&full[..config_len - tail_len], &full[config_len..]].concat();
        let dir = std::env::temp_dir().join(format!("gnrel-ckpt-v1-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("checkpoint.bin");
        let mut bytes = MAGIC.to_vec();
        bytes.extend_from_slice(&1u32.to_le_bytes());
        bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        bytes.extend_from_slice(&gnrel_runtime::crc32(&payload).to_le_bytes());
        bytes.extend_from_slice(&payload);
        std::fs::write(&path, &bytes).expect("write");
        let read = load_checkpoint(&path, None).expect("a version-1 checkpoint loads").0;
        assert_eq!(read.config, TrainConfig { threads: 1, ..cfg });
        assert_eq!(read.sac.actor_p, state.sac.actor_p);
        assert_eq!((read.step, read.curve_bytes, read.episode_history), (42, 7, vec![(40, 1.5)]));
        // Another version is refused with both readable ones named.
        bytes[4] = 9;
        std::fs::write(&path, &bytes).expect("write");
        let e = load_checkpoint(&path, None).expect_err("version 9");
        assert!(e.to_string().contains("reads versions 1 and 2"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
