//! gnrel's pictures: every PNG chart the trainer, the analyses and the CLI draw (plotters'
//! bitmap backend, one font set-up).
//!
//! * [`learning_curve`]: a training run's returns and evaluations (`curve.png`).
//! * [`heatmap`], [`bars`], [`scatter`], [`matrix`], [`curves`]: relevance heatmaps (`demo`,
//!   `explain`), importance bars (`explain`), a fault sweep's scatter (`faults`), a study's
//!   p-value matrix and learning curves (`study-report`).
//! * [`font_available`], [`tick_label`]: what every chart shares. Without a system font the
//!   charts are drawn without text rather than not at all.
#![deny(missing_docs)]

mod charts;
mod learning;
mod text;

pub use charts::{Curve, bars, curves, heatmap, matrix, scatter, short_labels};
pub use learning::learning_curve;
pub use text::{axis_range, font_available, tick_label};

/// A picture's file name as a flag gives it (`gnrel demo --heatmap`): a path ending in `.png`
/// (any case), refused before any work otherwise — the pictures are PNG, and a name without the
/// extension would fail only after the episode.
pub fn png_name(text: &str) -> Result<std::path::PathBuf, String> {
    let path = std::path::PathBuf::from(text);
    match path.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("png") => Ok(path),
        _ => Err(format!("'{text}' is not a PNG file name: the picture is a PNG; give a name ending in .png")),
    }
}
