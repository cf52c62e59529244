//! `gnrel-ros2 live`: the runtime beside a robot. Each `std_msgs/msg/Float64MultiArray` received
//! on the observation topic is one control step (its `data` from `layout.data_offset` is the
//! observation, in the blob's order: `gnrel graph`); each step's diagnostics are published at
//! once, stamped with the system clock. When no observation has arrived for `stale_after`
//! seconds every component is STALE (published then and once a second while it lasts); the next
//! observation starts a new episode of the detector.
use crate::dds::{DiagnosticsWriter, FLUSH, Network, ObservationReader, participant};
use crate::diagnose::{At, array, stale, statuses};
use crate::error::Error;
use crate::monitor::{Monitor, parse_blob, read_blob};
use crate::msg::{Float64MultiArray, Time};
use gnrel_runtime::RunError;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How often STALE is published again while the inputs stay away.
pub const STALE_REPEAT: Duration = Duration::from_secs(1);
/// How long the loop sleeps when no observation is waiting.
const POLL: Duration = Duration::from_millis(1);

/// What to run, and where.
#[derive(Clone, Debug)]
pub struct Live {
    /// The blob.
    pub policy: PathBuf,
    /// The ROS 2 topic of the observations.
    pub observation_topic: String,
    /// The ROS 2 topic of the diagnostics.
    pub topic: String,
    /// Domain and interface.
    pub network: Network,
    /// Seconds without an observation after which every component is STALE.
    pub stale_after: f64,
    /// Stop after this many observations (`None`: run until killed).
    pub steps: Option<u64>,
    /// Steps per drift window.
    pub drift_window: u32,
    /// Print every array published to stdout, as JSON lines.
    pub print: bool,
}

/// The observation in `m`, as the runtime sees it, or why it is dropped.
fn observation(m: &Float64MultiArray, obs: usize) -> Result<Vec<f32>, String> {
    let off = usize::try_from(m.layout.data_offset).unwrap_or(usize::MAX);
    let data = m.data.get(off..).ok_or_else(|| format!("data_offset {off} is past its {} values", m.data.len()))?;
    if data.len() != obs {
        return Err(format!("{} observation elements; the blob's policy takes {obs}", data.len()));
    }
    data.iter()
        .enumerate()
        .map(|(i, &x)| {
            let y = x as f32;
            if y.is_finite() { Ok(y) } else { Err(format!("element {i} = {x} is not a finite f32")) }
        })
        .collect()
}

/// Runs the bridge (module docs) until `steps` observations, or for ever.
pub fn run(l: &Live) -> Result<(), Error> {
    if !(l.stale_after.is_finite() && l.stale_after > 0.0 && l.stale_after <= 3600.0) {
        return Err(Error::Flag(format!("--stale-after {}: seconds in (0, 3600]", l.stale_after)));
    }
    if l.drift_window == 0 {
        return Err(Error::Flag("--drift-window 0: at least one step".into()));
    }
    crate::msg::dds_topic(&l.topic)?;
    crate::msg::dds_topic(&l.observation_topic)?;
    let bytes = read_blob(&l.policy)?;
    let policy = parse_blob(&bytes, &l.policy)?;
    let mut m = Monitor::new(policy.clone(), l.drift_window).map_err(|error| Error::Detector { path: l.policy.clone(), error })?;
    let obs_len = policy.dims().obs;

    let dp = participant(l.network)?;
    let w = DiagnosticsWriter::new(&dp, &l.topic)?;
    let mut reader = ObservationReader::new(&dp, &l.observation_topic)?;
    let stale_after = Duration::from_secs_f64(l.stale_after);
    let mut out = std::io::stdout().lock();
    let mut publish = |a: crate::msg::DiagnosticArray| -> Result<(), Error> {
        if l.print {
            use std::io::Write;
            let _ = serde_json::to_writer(&mut out, &a).map_err(std::io::Error::from).and_then(|()| writeln!(out));
        }
        w.write(a)
    };
    let (mut last_input, mut last_stale) = (Instant::now(), None::<Instant>);
    let (mut at, mut seen, mut dropped) = (None::<At>, 0u64, 0u64);
    loop {
        if l.steps.is_some_and(|n| seen >= n) {
            publish(array(Time::now(), stale(&policy, &format!("stopped after {seen} observations"), at)))?;
            w.flush(FLUSH)?;
            return Ok(());
        }
        let msg = match reader.take() {
            Ok(Some(msg)) => msg,
            Ok(None) => {
                let now = Instant::now();
                if now.duration_since(last_input) >= stale_after && last_stale.is_none_or(|t| now.duration_since(t) >= STALE_REPEAT) {
                    let why = format!("no observation on {} for {} s", l.observation_topic, l.stale_after);
                    publish(array(Time::now(), stale(&policy, &why, at)))?;
                    last_stale = Some(now);
                }
                std::thread::sleep(POLL);
                continue;
            }
            Err(e) => {
                dropped += 1;
                eprintln!("gnrel-ros2: dropped an observation that does not decode ({dropped} so far): {e}");
                continue;
            }
        };
        let obs = match observation(&msg, obs_len) {
            Ok(o) => o,
            Err(e) => {
                dropped += 1;
                if dropped == 1 || dropped.is_multiple_of(100) {
                    eprintln!("gnrel-ros2: dropped an observation ({dropped} so far): {e}");
                }
                continue;
            }
        };
        // After a stale spell the robot starts again: a new episode.
        let next = match (at, last_stale.take()) {
            (None, _) => At { step: 0, episode: 0, t: 0 },
            (Some(p), Some(_)) => {
                m.reset();
                At { step: p.step + 1, episode: p.episode + 1, t: 0 }
            }
            (Some(p), None) => At { step: p.step + 1, episode: p.episode, t: p.t + 1 },
        };
        let o = match m.step(&obs) {
            Ok(o) => o,
            Err(RunError::Obs(e)) => {
                dropped += 1;
                eprintln!("gnrel-ros2: the runtime refuses an observation ({dropped} dropped so far): {e}");
                continue;
            }
            Err(error) => return Err(Error::Runtime { step: next.step, error }),
        };
        at = Some(next);
        seen += 1;
        last_input = Instant::now();
        publish(array(Time::now(), statuses(&policy, &o, next)))?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::MultiArrayLayout;

    #[test]
    fn observations_are_read_from_the_offset_and_checked() {
        let m = Float64MultiArray { layout: MultiArrayLayout { dim: vec![], data_offset: 1 }, data: vec![9.0, 1.0, 2.0] };
        assert_eq!(observation(&m, 2), Ok(vec![1.0, 2.0]));
        assert!(observation(&m, 3).expect_err("short").contains("2 observation elements"));
        let far = Float64MultiArray { layout: MultiArrayLayout { dim: vec![], data_offset: 7 }, ..m.clone() };
        assert!(observation(&far, 2).is_err());
        let big = Float64MultiArray { data: vec![0.0, 1e300, 0.0], ..m };
        assert!(observation(&big, 2).expect_err("overflows").contains("not a finite f32"));
    }
}
