//! The learning curve: `curve.jsonl` (one JSON object per line, `{"step": N, metric: value,
//! …}`; names in `docs/train.md`) and its picture `curve.png`.
use crate::config::{Arch, TrainConfig};
use crate::error::{TrainError, io};
use serde::ser::{SerializeMap, Serializer};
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
        let line = format!("{}\n", serde_json::to_string(&Line { step, metrics }).unwrap_or_default());
        if let Err(e) = self.file.write_all(line.as_bytes()) {
            // A torn line must not stay behind to be read as data: cut back to the last whole one.
            let _ = self.file.set_len(self.bytes);
            return Err(io(&self.path)(e));
        }
        self.bytes += line.len() as u64;
        Ok(())
    }

    /// Makes the lines written so far durable; returns the curve's length in bytes.
    pub fn sync(&mut self) -> Result<u64, TrainError> {
        self.file.sync_data().map_err(io(&self.path))?;
        Ok(self.bytes)
    }
}

/// One line of `curve.jsonl`: the step, then each metric by its name (docs/train.md).
struct Line<'a> {
    step: u64,
    metrics: &'a [(&'a str, f64)],
}

impl serde::Serialize for Line<'_> {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(1 + self.metrics.len()))?;
        m.serialize_entry("step", &self.step)?;
        for (k, v) in self.metrics {
            m.serialize_entry(k, &v.is_finite().then_some(*v))?;
        }
        m.end()
    }
}

/// What a resumed run reads of a curve line.
#[derive(serde::Deserialize)]
struct Step {
    step: Option<u64>,
}

/// Reads and checks the first `bytes` of a curve a checkpoint continues: they must exist and
/// be whole JSON lines of steps no later than `step`.
pub fn check(path: &Path, bytes: u64, step: u64) -> Result<(), TrainError> {
    let bad = |why: String| TrainError::Products { path: path.to_owned(), why };
    let len = std::fs::metadata(path).map_err(|_| bad("the learning curve is missing".into()))?.len();
    if len < bytes {
        return Err(bad(format!("the learning curve has {len} bytes, the checkpoint continues it at {bytes}")));
    }
    let mut head = Vec::new();
    std::fs::File::open(path).and_then(|f| std::io::Read::read_to_end(&mut std::io::Read::take(f, bytes), &mut head)).map_err(io(path))?;
    if !head.is_empty() && head.last() != Some(&b'\n') {
        return Err(bad(format!("byte {bytes}, where the checkpoint continues, is not the end of a line")));
    }
    for (k, line) in head.split(|&b| b == b'\n').filter(|l| !l.is_empty()).enumerate() {
        let v: Step = serde_json::from_slice(line).map_err(|e| bad(format!("line {}: {e}", k + 1)))?;
        match v.step {
            Some(s) if s <= step => {}
            _ => return Err(bad(format!("line {} has no step, or one after the checkpoint's {step}", k + 1))),
        }
    }
    Ok(())
}

/// Writes `curve.png` (training episodes and evaluations) atomically; a plotting failure is not
/// fatal and leaves the previous picture.
pub fn plot(out: &Path, cfg: &TrainConfig, env: &str, episodes: &[(u64, f64)], evals: &[(u64, f64, f64)]) {
    let arch = match cfg.arch {
        Arch::Gn => format!("GN actor (width {})", cfg.width),
        Arch::Mlp => format!("MLP actor {:?}", cfg.actor_hidden),
    };
    let title = format!("{env}, SAC, {arch}, seed {}", cfg.seed);
    let Ok(png) = gnrel_files::Staged::new(&out.join("curve.png")) else { return };
    if gnrel_plot::learning_curve(png.tmp_path(), &title, episodes, evals, cfg.steps).is_ok() {
        let _ = png.commit();
    }
}
