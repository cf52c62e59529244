//! The learning curve: `curve.jsonl` (one JSON object per line, `{"step": N, metric: value,
//! …}`; names in `docs/train.md`) and its picture `curve.png`.
use crate::config::{Arch, TrainConfig};
use crate::error::{TrainError, io};
use gnrel_models::robot::Robot;
use serde_json::{Map, Value, json};
use std::io::{Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// `curve.jsonl`, open for appending, with the number of bytes a checkpoint records.
pub struct Curve {
    file: std::fs::File,
    path: PathBuf,
    bytes: u64,
}

impl Curve {
    /// Opens (or creates) `path` and cuts it to `bytes`, the length recorded with the state
    /// the run continues from.
    pub fn open(path: &Path, bytes: u64) -> Result<Self, TrainError> {
        let mut file = std::fs::OpenOptions::new().create(true).write(true).truncate(false).open(path).map_err(io(path))?;
        file.set_len(bytes).map_err(io(path))?;
        file.seek(SeekFrom::End(0)).map_err(io(path))?;
        Ok(Curve { file, path: path.to_owned(), bytes })
    }

    /// Appends one line (non-finite values are written as `null`).
    pub fn log(&mut self, step: u64, metrics: &[(&str, f64)]) -> Result<(), TrainError> {
        let mut m = Map::new();
        m.insert("step".into(), json!(step));
        for (k, v) in metrics {
            m.insert((*k).into(), if v.is_finite() { json!(v) } else { Value::Null });
        }
        let line = format!("{}\n", Value::Object(m));
        self.file.write_all(line.as_bytes()).map_err(io(&self.path))?;
        self.bytes += line.len() as u64;
        Ok(())
    }

    /// Makes the lines written so far durable; returns the curve's length in bytes.
    pub fn sync(&mut self) -> Result<u64, TrainError> {
        self.file.sync_data().map_err(io(&self.path))?;
        Ok(self.bytes)
    }
}

/// Writes `curve.png` (training episodes and evaluations); a plotting failure is not fatal.
pub fn plot(out: &Path, cfg: &TrainConfig, episodes: &[(u64, f64)], evals: &[(u64, f64, f64)]) {
    let env = Robot::from_name(&cfg.env).map_or(cfg.env.as_str(), |r| r.id());
    let arch = match cfg.arch {
        Arch::Gn => format!("GN actor (width {})", cfg.width),
        Arch::Mlp => format!("MLP actor {:?}", cfg.actor_hidden),
    };
    let title = format!("{env}, SAC, {arch}, seed {}", cfg.seed);
    let _ = crate::plot::learning_curve(&out.join("curve.png"), &title, episodes, evals, cfg.steps);
}
