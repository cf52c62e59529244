//! The trace's lines (docs/trace.md): one typed JSON object per step, to stdout or a staged
//! file; with a blob, the runtime's and the reference model's view of every step.
use crate::cli::shared::write_stdout;
use anyhow::{Context, Result};
use gnrel_files::Staged;
use gnrel_models::controllers::ExplainedRuntime;
use gnrel_models::env::RewardTerms;
use gnrel_models::rollout::Transition;
use gnrel_reference::GnPolicy;
use serde::Serialize;
use std::io::{BufWriter, Write};

/// Version of the trace line schema (docs/trace.md).
pub const TRACE_SCHEMA: u32 = 3;

/// Where the lines go: stdout (a closed pipe ends the trace quietly) or a staged file.
pub enum Sink {
    Stdout(BufWriter<std::io::StdoutLock<'static>>),
    File(BufWriter<Staged>),
}

/// Where lines go, and the fields every line of this trace shares.
pub struct Lines<'a> {
    pub out: Sink,
    /// The reader of stdout went away (`gnrel trace | head`).
    pub closed: bool,
    pub env: &'a str,
    pub policy: &'a str,
    pub fault: Option<String>,
    pub episode: usize,
    pub step: usize,
}

/// One line of a trace (docs/trace.md).
#[derive(Serialize)]
struct TraceLine<'a> {
    schema: u32,
    env: &'a str,
    policy: &'a str,
    fault: Option<&'a str>,
    episode: usize,
    t: usize,
    step: usize,
    qpos: &'a [f64],
    qvel: &'a [f64],
    obs: &'a [f64],
    action: &'a [f64],
    applied_action: &'a [f64],
    reward: f64,
    reward_terms: &'a RewardTerms,
    terminated: bool,
    truncated: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    success: Option<bool>,
    #[serde(flatten, skip_serializing_if = "Option::is_none")]
    engines: Option<Engines>,
}

/// With a blob: the runtime's and the reference model's view of the step the runtime acted on.
#[derive(Serialize)]
pub struct Engines {
    pub(super) runtime_action: Vec<f64>,
    host_action: Vec<f64>,
    mu: Vec<f64>,
    host_mu: Vec<f64>,
    relevance: Vec<Vec<f64>>,
    relevance_absorbed: Vec<f64>,
    epsilon: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub(super) detector: Option<DetectorState>,
}

/// The runtime detector's state after the step (a blob with a detector profile).
#[derive(Serialize)]
pub struct DetectorState {
    verdict: &'static str,
    alarm_step: Option<u32>,
    suspect: Option<String>,
    suspect_mode: Option<String>,
    runner_up: Option<String>,
    confidence: f64,
    onset: Option<u32>,
    score: Option<f64>,
    explained: f64,
}

impl DetectorState {
    /// The state of `status` in `graph`'s names.
    pub fn of(status: &gnrel_runtime::Status, graph: &gnrel_models::RobotGraph) -> Self {
        use gnrel_models::fault::{Injection, describe};
        let name = |f| describe(Injection::zero(f), graph);
        let mode = status.suspect.and_then(|s| s.mode.map(|m| Injection { fault: s.fault, mode: m, onset: 0 }.mode_name()));
        DetectorState {
            verdict: status.verdict.name(),
            alarm_step: status.alarm_step,
            suspect: status.suspect.map(|s| name(s.fault)),
            suspect_mode: mode,
            runner_up: status.runner_up.map(|s| name(s.fault)),
            confidence: f64::from(status.confidence),
            onset: status.suspect.map(|s| s.onset),
            score: status.suspect.map(|s| f64::from(s.score)),
            explained: f64::from(status.explained),
        }
    }
}

impl Lines<'_> {
    /// Writes one step's line, with a blob's engines and relevance when given.
    pub fn write(&mut self, tr: &Transition<'_>, engines: Option<Engines>) -> Result<()> {
        let s = tr.step;
        let line = TraceLine {
            schema: TRACE_SCHEMA,
            env: self.env,
            policy: self.policy,
            fault: self.fault.as_deref(),
            episode: self.episode,
            t: tr.t,
            step: self.step,
            qpos: tr.qpos,
            qvel: tr.qvel,
            obs: tr.obs,
            action: tr.action,
            applied_action: tr.applied,
            reward: s.reward,
            reward_terms: &s.terms,
            terminated: s.terminated,
            truncated: s.truncated,
            success: s.success,
            engines,
        };
        let mut text = serde_json::to_vec(&line)?;
        text.push(b'\n');
        match &mut self.out {
            Sink::Stdout(w) => {
                if write_stdout(w, &text)? {
                    self.closed = true;
                    anyhow::bail!("stdout closed");
                }
            }
            Sink::File(w) => w.write_all(&text).with_context(|| format!("writing {}", w.get_ref().dest().display()))?,
        }
        self.step += 1;
        Ok(())
    }

    /// Flushes stdout, or commits the file (renames it into place).
    pub fn finish(self) -> Result<()> {
        match self.out {
            Sink::Stdout(mut w) => {
                write_stdout(&mut w, b"")?;
                if let Err(e) = w.flush()
                    && e.kind() != std::io::ErrorKind::BrokenPipe
                {
                    return Err(e.into());
                }
                Ok(())
            }
            Sink::File(w) => {
                let dest = w.get_ref().dest().to_owned();
                let staged = w.into_inner().map_err(|e| anyhow::anyhow!("writing {}: {}", dest.display(), e.error()))?;
                Ok(staged.commit()?)
            }
        }
    }
}

/// The runtime's and the reference model's view of the step the runtime just acted on (its
/// relevance computed by the controller as it acted).
pub fn engines(ctl: &ExplainedRuntime<'_>, host: &GnPolicy, rule: gnrel_runtime::Rule) -> Engines {
    let (rt, rel) = (ctl.runtime(), ctl.relevance());
    let (p, ws) = (rt.policy(), rt.workspace());
    let na = p.dims().actions;
    // The reference model sees exactly the f32 values the runtime saw.
    let hf = host.forward(&rt.obs_f32().iter().map(|&x| f64::from(x)).collect::<Vec<_>>());
    let widen = |v: &[f32]| v.iter().map(|&x| f64::from(x)).collect::<Vec<f64>>();
    Engines {
        runtime_action: widen(&ws.action()[..na]),
        host_action: hf.action,
        mu: widen(&ws.mu()[..na]),
        host_mu: hf.mu,
        relevance: (0..na).map(|i| widen(rel.row(i))).collect(),
        relevance_absorbed: (0..na).map(|i| f64::from(rel.absorbed_bias(i) + rel.absorbed_stabilizer(i))).collect(),
        detector: None,
        epsilon: rule.epsilon_in_force(p.epsilon()).map(f64::from),
    }
}
