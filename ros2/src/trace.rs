//! Reading a `gnrel trace` file (JSON lines, schema 3: docs/trace.md) for a blob: a regular file
//! of at most [`MAX_TRACE_BYTES`], each line parsed into the fields the replay uses and checked
//! against the blob (its robot, observation and action lengths) and against its neighbours
//! (consecutive steps, episodes that start at `t` = 0).
use crate::diagnose::At;
use crate::error::Error;
use gnrel_runtime::Verdict;
use gnrel_runtime::host::HostPolicy;
use serde::Deserialize;
use std::path::Path;

/// The largest trace read: 256 MiB (a HalfCheetah line with a blob is about 3 KB, so some
/// 80,000 steps; a larger file is refused before it is read).
pub const MAX_TRACE_BYTES: u64 = 256 << 20;
/// The trace schema read (docs/trace.md).
pub const TRACE_SCHEMA: u32 = 3;

/// The trace's `detector` field: the runtime detector's state after the step, as `gnrel trace`
/// wrote it.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct TraceDetector {
    /// `nominal`, `fault` or `conditions_changed`.
    pub verdict: Verdict,
    /// The step of the episode's first alarm.
    pub alarm_step: Option<u32>,
    /// The suspect (`sensor:NAME`, `actuator:NAME`).
    pub suspect: Option<String>,
    /// Its mode as written (`blocked`, `weak=0.42…`).
    pub suspect_mode: Option<String>,
    /// Its onset estimate.
    pub onset: Option<u32>,
}

/// The fields of a trace line the replay reads (others are ignored).
#[derive(Deserialize)]
struct Raw {
    schema: u32,
    env: String,
    episode: u64,
    t: u64,
    step: u64,
    obs: Vec<f64>,
    action: Vec<f64>,
    #[serde(default)]
    detector: Option<TraceDetector>,
}

/// One step of a trace.
#[derive(Clone, Debug)]
pub struct Line {
    /// Where it is.
    pub at: At,
    /// The observation the policy acted on, as the runtime sees it (f32).
    pub obs: Vec<f32>,
    /// The action it commanded (f32: the runtime's).
    pub action: Vec<f32>,
    /// The detector's state the trace recorded, if any.
    pub detector: Option<TraceDetector>,
}

/// `v` as f32 (the runtime's type), refused when a finite value overflows it.
fn to_f32(v: &[f64], what: &str) -> Result<Vec<f32>, String> {
    v.iter()
        .enumerate()
        .map(|(i, &x)| {
            let y = x as f32;
            if y.is_finite() { Ok(y) } else { Err(format!("{what}[{i}] = {x} is outside the runtime's f32 range")) }
        })
        .collect()
}

/// Reads the trace at `path` for `policy`.
pub fn read(path: &Path, policy: &HostPolicy<'_>) -> Result<Vec<Line>, Error> {
    let bytes = gnrel_files::read_bounded(path, MAX_TRACE_BYTES, "a gnrel trace")?;
    let bad = |line: usize, what: String| Error::Trace { path: path.to_owned(), line, what };
    let text = std::str::from_utf8(&bytes)
        .map_err(|e| bad(1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count(), "not UTF-8 text".into()))?;
    let (robot, dims) = (policy.robot(), policy.dims());
    let mut out: Vec<Line> = Vec::new();
    for (i, text) in text.lines().enumerate() {
        let n = i + 1;
        let raw: Raw = serde_json::from_str(text).map_err(|e| bad(n, format!("not a trace line (docs/trace.md): {e}")))?;
        if raw.schema != TRACE_SCHEMA {
            return Err(bad(n, format!("trace schema {}; this bridge reads schema {TRACE_SCHEMA} (docs/trace.md)", raw.schema)));
        }
        if raw.env != robot {
            return Err(bad(n, format!("a {} trace; the blob is a {robot} policy", raw.env)));
        }
        if raw.obs.len() != dims.obs {
            return Err(bad(n, format!("{} observation elements; the blob's policy takes {}", raw.obs.len(), dims.obs)));
        }
        if raw.action.len() != dims.actions {
            return Err(bad(n, format!("{} action elements; the blob's policy has {}", raw.action.len(), dims.actions)));
        }
        if let Some(prev) = out.last() {
            let p = prev.at;
            let next_episode = raw.episode == p.episode.saturating_add(1) && raw.t == 0;
            let same_episode = raw.episode == p.episode && raw.t == p.t.saturating_add(1);
            if raw.step != p.step.saturating_add(1) || !(next_episode || same_episode) {
                return Err(bad(
                    n,
                    format!(
                        "step {} of episode {} at t {} does not follow step {} of episode {} at t {} (a trace is consecutive steps)",
                        raw.step, raw.episode, raw.t, p.step, p.episode, p.t
                    ),
                ));
            }
        }
        let obs = to_f32(&raw.obs, "obs").map_err(|w| bad(n, w))?;
        let action = to_f32(&raw.action, "action").map_err(|w| bad(n, w))?;
        out.push(Line { at: At { step: raw.step, episode: raw.episode, t: raw.t }, obs, action, detector: raw.detector });
    }
    if out.is_empty() {
        return Err(bad(1, "no trace lines".into()));
    }
    Ok(out)
}
