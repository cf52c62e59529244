//! Where the trace's lines go (docs/trace.md; the lines: `gnrel_analysis::trace`): stdout or a
//! staged file.
use crate::cli::shared::write_stdout;
use anyhow::{Context, Result};
use gnrel_analysis::trace::{Engines, TRACE_SCHEMA, TraceLine};
use gnrel_files::Staged;
use gnrel_models::fault::FaultName;
use gnrel_models::rollout::Transition;
use std::io::{BufWriter, Write};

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
    pub fault: Option<FaultName>,
    pub episode: usize,
    pub step: usize,
}

impl Lines<'_> {
    /// Writes one step's line, with a blob's engines and relevance when given.
    pub fn write(&mut self, tr: &Transition<'_>, engines: Option<Engines>) -> Result<()> {
        let s = tr.step;
        let line = TraceLine {
            schema: TRACE_SCHEMA,
            env: self.env,
            policy: self.policy,
            fault: self.fault.as_ref(),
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
