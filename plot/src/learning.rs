//! The learning curve of a training run.
use crate::text::{axis_range, font_available, tick_label};
use plotters::element::ErrorBar;
use plotters::prelude::*;
use std::path::Path;

/// Draws training-episode returns (thin, with a 10-episode running mean) and deterministic
/// evaluation means (points, ± std bars) against environment steps.
pub fn learning_curve(
    path: &Path,
    title: &str,
    episodes: &[(u64, f64)],
    evals: &[(u64, f64, f64)],
    total: u64,
) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let root = BitMapBackend::new(path, (900, 540)).into_drawing_area();
    root.fill(&WHITE)?;
    let ys = episodes.iter().map(|e| e.1).chain(evals.iter().flat_map(|e| [e.1 - e.2, e.1 + e.2]));
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
    let (lo, hi) = axis_range(lo, hi, (-1.0, 1.0));
    let pad = 0.05 * (hi - lo);
    let mut b = ChartBuilder::on(&root);
    b.margin(12).x_label_area_size(if text { 40 } else { 5 }).y_label_area_size(if text { 70 } else { 5 });
    if text {
        b.caption(title, ("sans-serif", 22));
    }
    let mut chart = b.build_cartesian_2d(0f64..total.max(1) as f64, (lo - pad)..(hi + pad))?;
    let y_label = tick_label(hi - lo);
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("environment steps").y_desc("return").x_label_formatter(&|x| format!("{:.0}k", x / 1000.0)).y_label_formatter(&y_label);
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw()?;
    let train = RGBColor(120, 160, 220);
    let s1 = chart.draw_series(LineSeries::new(episodes.iter().map(|&(s, r)| (s as f64, r)), train.stroke_width(1)))?;
    if text {
        s1.label("training episode").legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], train));
    }
    let running: Vec<(f64, f64)> = episodes
        .iter()
        .enumerate()
        .map(|(i, &(s, _))| {
            let w = &episodes[i.saturating_sub(9)..=i];
            (s as f64, w.iter().map(|e| e.1).sum::<f64>() / w.len() as f64)
        })
        .collect();
    let s2 = chart.draw_series(LineSeries::new(running, BLUE.stroke_width(2)))?;
    if text {
        s2.label("training, mean of 10").legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    }
    chart.draw_series(evals.iter().map(|&(s, m, sd)| ErrorBar::new_vertical(s as f64, m - sd, m, m + sd, RED.filled(), 6)))?;
    let s3 = chart.draw_series(evals.iter().map(|&(s, m, _)| Circle::new((s as f64, m), 4, RED.filled())))?;
    if text {
        s3.label("deterministic evaluation").legend(|(x, y)| Circle::new((x + 10, y), 4, RED.filled()));
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperLeft)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
