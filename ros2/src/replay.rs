//! `gnrel-ros2 replay`: a trace's observations through the runtime, its diagnostics on DDS.
//!
//! Everything is computed and checked before any DDS work — the blob, the trace, and every step:
//! the runtime's action must be the trace's `action` (the trace was driven by this blob) and its
//! detector's state the trace's `detector` field where there is one (the trace was made by this
//! runtime) — so that a refused input never reaches the network. Then each step's array is
//! published at the replay rate, and after the last line every component STALE.
use crate::dds::{DiagnosticsWriter, FLUSH, Network, participant};
use crate::diagnose::{At, array, fault_name, stale, statuses};
use crate::error::Error;
use crate::monitor::{Monitor, parse_blob, read_blob};
use crate::msg::{DiagnosticArray, Level, Time};
use crate::trace::{self, TraceDetector};
use gnrel_runtime::host::HostPolicy;
use gnrel_runtime::{RunError, Status};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What to replay, and where.
#[derive(Clone, Debug)]
pub struct Replay {
    /// The blob.
    pub policy: PathBuf,
    /// The trace (`gnrel trace --policy` of that blob).
    pub trace: PathBuf,
    /// Steps published per second (`None`: 1 / `dt`, real time).
    pub rate: Option<f64>,
    /// The control period, s: step `k` is stamped `k · dt`.
    pub dt: f64,
    /// Domain and interface.
    pub network: Network,
    /// The ROS 2 topic.
    pub topic: String,
    /// Subscriptions to wait for before the first step.
    pub wait_subscribers: u32,
    /// How long to wait for them.
    pub wait_timeout: Duration,
    /// Steps per drift window.
    pub drift_window: u32,
    /// Print every array published to stdout, as JSON lines.
    pub print: bool,
}

/// What a replay published.
#[derive(Clone, Debug)]
pub struct Summary {
    /// Steps published (before the STALE array).
    pub steps: usize,
    /// The DDS topic.
    pub topic: String,
    /// The first step with an ERROR, and that status's name and message.
    pub first_error: Option<(u64, String, String)>,
    /// Whether every matched subscriber acknowledged everything.
    pub acknowledged: bool,
}

/// The detector's state as the trace writes it: verdict, alarm step, suspect, its mode, onset.
fn written(policy: &HostPolicy<'_>, s: &Status) -> TraceDetector {
    TraceDetector {
        verdict: s.verdict,
        alarm_step: s.alarm_step,
        suspect: s.suspect.map(|x| fault_name(policy, x.fault)),
        suspect_mode: s.suspect.and_then(|x| x.mode.map(|m| m.written(x.fault).to_string())),
        onset: s.suspect.map(|x| x.onset),
    }
}

fn show(d: &TraceDetector) -> String {
    format!(
        "{} (alarm step {}, suspect {} {}, onset {})",
        d.verdict.name(),
        d.alarm_step.map_or_else(|| "none".to_owned(), |a| a.to_string()),
        d.suspect.as_deref().unwrap_or("none"),
        d.suspect_mode.as_deref().unwrap_or("(no mode)"),
        d.onset.map_or_else(|| "none".to_owned(), |a| a.to_string()),
    )
}

/// Each step's array, computed and checked (module docs).
fn compute(r: &Replay, policy: &HostPolicy<'_>) -> Result<(Vec<DiagnosticArray>, At), Error> {
    let lines = trace::read(&r.trace, policy)?;
    let mut m = Monitor::new(policy.clone(), r.drift_window).map_err(|error| Error::Detector { path: r.policy.clone(), error })?;
    let refuse = |i: usize, what: String| Error::Trace { path: r.trace.clone(), line: i + 1, what };
    let mut out = Vec::with_capacity(lines.len());
    let mut episode = lines.first().map_or(0, |l| l.at.episode);
    for (i, l) in lines.iter().enumerate() {
        if l.at.episode != episode {
            m.reset();
            episode = l.at.episode;
        }
        let o = match m.step(&l.obs) {
            Ok(o) => o,
            Err(RunError::Obs(e)) => return Err(refuse(i, format!("the runtime refuses this observation: {e}"))),
            Err(error) => return Err(Error::Runtime { step: l.at.step, error }),
        };
        if let Some(k) = (0..o.action.len()).find(|&k| o.action[k] != l.action[k]) {
            return Err(refuse(
                i,
                format!(
                    "the blob commands action[{k}] = {}, the trace's `action` is {}: the trace was not driven by this blob",
                    o.action[k], l.action[k]
                ),
            ));
        }
        if let Some(theirs) = &l.detector {
            let ours = written(policy, &o.status);
            if &ours != theirs {
                return Err(refuse(
                    i,
                    format!(
                        "the trace's detector says {}, this runtime {}: the trace was not made by this blob's runtime",
                        show(theirs),
                        show(&ours)
                    ),
                ));
            }
        }
        out.push(array(Time::from_secs(l.at.step as f64 * r.dt), statuses(policy, &o, l.at)));
    }
    let last = lines.last().map_or(At { step: 0, episode: 0, t: 0 }, |l| l.at);
    Ok((out, last))
}

fn check_flags(r: &Replay) -> Result<(), Error> {
    if !(r.dt.is_finite() && r.dt > 0.0 && r.dt <= 3600.0) {
        return Err(Error::Flag(format!("--dt {}: the control period is a number of seconds in (0, 3600]", r.dt)));
    }
    if let Some(rate) = r.rate
        && !(rate.is_finite() && rate > 0.0 && rate <= 1e6)
    {
        return Err(Error::Flag(format!("--rate {rate}: steps per second in (0, 1e6]")));
    }
    if r.drift_window == 0 {
        return Err(Error::Flag("--drift-window 0: at least one step".into()));
    }
    crate::msg::dds_topic(&r.topic)?;
    Ok(())
}

/// Runs the replay (module docs).
pub fn run(r: &Replay) -> Result<Summary, Error> {
    check_flags(r)?;
    let bytes = read_blob(&r.policy)?;
    let policy = parse_blob(&bytes, &r.policy)?;
    let (arrays, last) = compute(r, &policy)?;
    let first_error = arrays.iter().find_map(|a| {
        let s = a.status.iter().find(|s| s.level == Level::Error.byte())?;
        let step = s.values.iter().find(|kv| kv.key == "step").and_then(|kv| kv.value.parse().ok())?;
        Some((step, s.name.clone(), s.message.clone()))
    });
    let end = array(Time::from_secs(last.step.saturating_add(1) as f64 * r.dt), stale(&policy, "the trace ended", Some(last)));

    let dp = participant(r.network)?;
    let mut w = DiagnosticsWriter::new(&dp, &r.topic)?;
    w.wait_for(r.wait_subscribers, r.wait_timeout)?;
    let period = Duration::from_secs_f64(1.0 / r.rate.unwrap_or(1.0 / r.dt));
    let start = Instant::now();
    let steps = arrays.len();
    let mut print = std::io::stdout().lock();
    for (i, a) in arrays.into_iter().chain(std::iter::once(end)).enumerate() {
        let due = start.checked_add(period.saturating_mul(u32::try_from(i).unwrap_or(u32::MAX)));
        if let Some(wait) = due.and_then(|d| d.checked_duration_since(Instant::now())) {
            std::thread::sleep(wait);
        }
        if r.print {
            use std::io::Write;
            // A closed stdout (a pipe's reader gone) stops the printing, not the publishing.
            let _ = serde_json::to_writer(&mut print, &a).map_err(std::io::Error::from).and_then(|()| writeln!(print));
        }
        w.write(a)?;
    }
    let acknowledged = w.flush(FLUSH)?;
    Ok(Summary { steps, topic: w.topic().to_owned(), first_error, acknowledged })
}
