//! The CLI's pictures (plotters, bitmap backend): relevance heatmaps (`demo`, `explain`),
//! importance bars (`explain`), the fault scatter (`faults`), and a study's learning curves and
//! p-value matrix (`study-report`).
use crate::text::{axis_range, font_available, tick_label};
use plotters::prelude::*;
use std::path::Path;

/// Draws a heatmap of `values[row][col]` in `[0, 1]` (white → dark red): each cell's value
/// printed in it, the row labels (actions) left, the column labels (components) on top, the
/// axes titled, a colour bar on the right, the title above (the picture is as wide as it needs)
/// and `note` (e.g. the unexplained share) below.
pub fn heatmap(
    path: &Path,
    title: &str,
    rows: &[&str],
    cols: &[&str],
    values: &[Vec<f64>],
    note: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    matrix(path, title, ("components (sensors) →", "actions ↓"), rows, cols, values, note)
}

/// Labels short enough for a picture: a `prefix:` every name shares (the Fetch arm's `robot0:`)
/// and a trailing `_link` / `_joint` are dropped; names that would collide stay whole.
pub fn short_labels<S: AsRef<str>>(names: &[S]) -> Vec<String> {
    let prefix = names.first().and_then(|n| n.as_ref().split_once(':')).map(|(p, _)| format!("{p}:"));
    let shared = prefix.filter(|p| names.iter().filter(|n| n.as_ref() != "goal").all(|n| n.as_ref().starts_with(p.as_str())));
    let short: Vec<String> = names
        .iter()
        .map(|n| {
            let n = n.as_ref();
            let n = shared.as_deref().and_then(|p| n.strip_prefix(p)).unwrap_or(n);
            n.strip_suffix("_link").or_else(|| n.strip_suffix("_joint")).unwrap_or(n).to_owned()
        })
        .collect();
    let unique = short.iter().enumerate().all(|(i, a)| short.iter().skip(i + 1).all(|b| a != b));
    if unique { short } else { names.iter().map(|n| n.as_ref().to_owned()).collect() }
}

/// [`heatmap`] with the axes' titles `(columns, rows)` given.
pub fn matrix(
    path: &Path,
    title: &str,
    (col_title, row_title): (&str, &str),
    rows: &[&str],
    cols: &[&str],
    values: &[Vec<f64>],
    note: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let (rows, cols) = (short_labels(rows), short_labels(cols));
    let (nr, nc) = (rows.len(), cols.len());
    let cell = 86;
    let (left, top, bar) = if text { (150, 110, 110) } else { (10, 10, 40) };
    let grid_w = left + cell * nc + bar;
    let width = grid_w.max(if text { 20 + 9 * title.chars().count().max(note.chars().count()) } else { 0 });
    let height = top + cell * nr + if text { 60 } else { 10 };
    let root = BitMapBackend::new(path, (width as u32, height as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let shade = |v: f64| {
        let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
        let s = |full: f64| (255.0 - v * (255.0 - full)) as u8;
        RGBColor(s(150.0), s(20.0), s(20.0))
    };
    for (r, row) in values.iter().enumerate().take(nr) {
        for (c, &v) in row.iter().enumerate().take(nc) {
            let (x, y) = ((left + c * cell) as i32, (top + r * cell) as i32);
            root.draw(&Rectangle::new([(x, y), (x + cell as i32 - 2, y + cell as i32 - 2)], shade(v).filled()))?;
            if text {
                let ink = if v > 0.55 { WHITE } else { BLACK };
                root.draw(&Text::new(format!("{v:.2}"), (x + 26, y + 36), ("sans-serif", 16).into_font().color(&ink)))?;
            }
        }
    }
    // Colour bar: 0 at the bottom, 1 at the top.
    let (bx, by, bh) = ((left + cell * nc + 30) as i32, top as i32, (cell * nr) as i32);
    for k in 0..bh {
        let v = 1.0 - f64::from(k) / f64::from(bh.max(1));
        root.draw(&Rectangle::new([(bx, by + k), (bx + 18, by + k + 1)], shade(v).filled()))?;
    }
    if text {
        root.draw(&Text::new(title.to_owned(), (10, 10), ("sans-serif", 18).into_font()))?;
        root.draw(&Text::new(col_title.to_owned(), (left as i32, 44), ("sans-serif", 14).into_font()))?;
        root.draw(&Text::new(row_title.to_owned(), (10, top as i32 - 24), ("sans-serif", 14).into_font()))?;
        // Long column names alternate between two lines so that neighbours do not overlap.
        let stagger = cols.iter().any(|n| n.chars().count() > 10);
        for (c, name) in cols.iter().enumerate() {
            let y = top as i32 - if stagger && c % 2 == 1 { 40 } else { 22 };
            root.draw(&Text::new(name.clone(), ((left + c * cell + 6) as i32, y), ("sans-serif", 14).into_font()))?;
        }
        for (r, name) in rows.iter().enumerate() {
            root.draw(&Text::new(name.clone(), (10, (top + r * cell + 36) as i32), ("sans-serif", 15).into_font()))?;
        }
        for (v, y) in [(1.0, by), (0.5, by + bh / 2), (0.0, by + bh - 12)] {
            root.draw(&Text::new(format!("{v:.1}"), (bx + 24, y), ("sans-serif", 13).into_font()))?;
        }
        root.draw(&Text::new(note.to_owned(), (10, (top + cell * nr + 20) as i32), ("sans-serif", 14).into_font()))?;
    }
    root.present()?;
    Ok(())
}

/// Bar charts of `groups` (title, labels, and per series name, means and error half-widths),
/// one chart per group stacked vertically: the thesis read-out beside the severity, with ±1
/// standard deviation over episodes as error bars, `y_label` on the value axis. The value axis
/// leaves the top third free for the legend (upper right), so that it covers no bar or error
/// marker.
#[allow(clippy::type_complexity)]
pub fn bars(
    path: &Path,
    title: &str,
    y_label: &str,
    groups: &[(&str, Vec<String>, Vec<(&str, Vec<f64>, Vec<f64>)>)],
) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let root = BitMapBackend::new(path, (1000, 420 * groups.len() as u32 + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let (head, body) = root.split_vertically(40);
    if text {
        head.draw(&Text::new(title.to_owned(), (10, 10), ("sans-serif", 18).into_font()))?;
    }
    let colors = [RGBColor(40, 90, 200), RGBColor(200, 50, 40)];
    for (area, (gtitle, labels, series)) in body.split_evenly((groups.len(), 1)).iter().zip(groups) {
        let labels = short_labels(labels);
        let n = labels.len();
        let top = series.iter().flat_map(|(_, m, e)| m.iter().zip(e).map(|(a, b)| a + b)).fold(1e-9f64, f64::max);
        let mut chart = ChartBuilder::on(area)
            .caption(if text { *gtitle } else { "" }, ("sans-serif", 16))
            .margin(15)
            .x_label_area_size(if text { 40 } else { 5 })
            .y_label_area_size(if text { 70 } else { 5 })
            .build_cartesian_2d(0.0..n as f64, 0.0..axis_range(0.0, top * 1.5, (0.0, 1.0)).1)?;
        // One label per bar group, at its centre.
        let label = |x: &f64| {
            let i = x.floor() as usize;
            if (*x - i as f64 - 0.5).abs() < 0.26 { labels.get(i).cloned().unwrap_or_default() } else { String::new() }
        };
        let mut mesh = chart.configure_mesh();
        mesh.disable_x_mesh().x_labels(2 * n.max(1) + 1).x_label_formatter(&label).y_desc(y_label);
        if !text {
            mesh.disable_x_axis().disable_y_axis();
        }
        mesh.draw()?;
        let w = 0.8 / series.len().max(1) as f64;
        for (s, (name, means, errs)) in series.iter().enumerate() {
            let color = colors[s % colors.len()];
            let x0 = |i: usize| i as f64 + 0.1 + w * s as f64;
            chart
                .draw_series(means.iter().enumerate().map(|(i, &m)| Rectangle::new([(x0(i), 0.0), (x0(i) + w * 0.9, m)], color.filled())))?
                .label(*name)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled()));
            chart.draw_series(means.iter().zip(errs).enumerate().map(|(i, (&m, &e))| {
                let xc = x0(i) + w * 0.45;
                plotters::element::ErrorBar::new_vertical(xc, (m - e).max(0.0), m, m + e, BLACK.filled(), 6)
            }))?;
        }
        if text {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()?;
        }
    }
    root.present()?;
    Ok(())
}

/// A scatter of `(x, y, label, is_sensor)` points: predicted severity against measured return
/// loss, sensors as circles and actuators as squares, each labelled.
pub fn scatter(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    points: &[(f64, f64, String, bool)],
) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let root = BitMapBackend::new(path, (1000, 760)).into_drawing_area();
    root.fill(&WHITE)?;
    let (x_max, y_lo, y_hi) = points.iter().fold((1e-9f64, 0.0f64, 1e-9f64), |(a, b, c), (x, y, _, _)| (a.max(*x), b.min(*y), c.max(*y)));
    let mut chart = ChartBuilder::on(&root)
        .caption(if text { title } else { "" }, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(if text { 50 } else { 10 })
        .y_label_area_size(if text { 70 } else { 10 })
        .build_cartesian_2d(0.0..axis_range(0.0, x_max * 1.1, (0.0, 1.0)).1, {
            let (lo, hi) = axis_range(y_lo - 0.05, y_hi * 1.1 + 0.05, (0.0, 1.0));
            lo..hi
        })?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc(x_label).y_desc(y_label);
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw()?;
    let blue = RGBColor(40, 90, 200);
    let red = RGBColor(200, 50, 40);
    for (x, y, label, sensor) in points {
        if *sensor {
            chart.draw_series(std::iter::once(Circle::new((*x, *y), 5, blue.filled())))?;
        } else {
            chart.draw_series(std::iter::once(Rectangle::new([(*x, *y), (*x, *y)], red.filled())))?;
            chart.draw_series(std::iter::once(Circle::new((*x, *y), 5, red.stroke_width(2))))?;
        }
        if text {
            chart.draw_series(std::iter::once(Text::new(label.clone(), (*x, *y), ("sans-serif", 12).into_font())))?;
        }
    }
    root.present()?;
    Ok(())
}

/// One learning curve: its name and `(step, mean, standard error)` points.
pub type Curve = (String, Vec<(f64, f64, f64)>);

/// Learning curves with a band of ±1 standard error each (the thesis's figures 5.3–5.6): the
/// first series (the nominal condition) black, the others in turn from a palette.
pub fn curves(path: &Path, title: &str, y_label: &str, series: &[Curve]) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let root = BitMapBackend::new(path, (1100, 700)).into_drawing_area();
    root.fill(&WHITE)?;
    let pts = || series.iter().flat_map(|(_, p)| p.iter());
    let x_max = pts().map(|p| p.0).fold(1.0f64, f64::max);
    let (lo, hi) = pts().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.1 - p.2), b.max(p.1 + p.2)));
    let (lo, hi) = axis_range(lo, hi, (0.0, 1.0));
    let x_max = axis_range(0.0, x_max, (0.0, 1.0)).1;
    let pad = 0.05 * (hi - lo);
    let mut chart = ChartBuilder::on(&root)
        .caption(if text { title } else { "" }, ("sans-serif", 20))
        .margin(20)
        .x_label_area_size(if text { 50 } else { 10 })
        .y_label_area_size(if text { 80 } else { 10 })
        .build_cartesian_2d(0.0..x_max, (lo - pad)..(hi + pad))?;
    let mut mesh = chart.configure_mesh();
    let whole = |v: &f64| format!("{v:.0}");
    let y_tick = tick_label(hi - lo);
    mesh.x_label_formatter(&whole).y_label_formatter(&y_tick);
    if text {
        mesh.x_desc("environment steps").y_desc(y_label);
    } else {
        mesh.disable_x_axis().disable_y_axis();
    }
    mesh.draw()?;
    let palette = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
    ];
    for (i, (name, p)) in series.iter().enumerate() {
        let color = if i == 0 { BLACK } else { palette[(i - 1) % palette.len()] };
        let band: Vec<(f64, f64)> = p.iter().map(|q| (q.0, q.1 + q.2)).chain(p.iter().rev().map(|q| (q.0, q.1 - q.2))).collect();
        chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.15).filled())))?;
        chart
            .draw_series(LineSeries::new(p.iter().map(|q| (q.0, q.1)), color.stroke_width(2)))?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
    }
    if text {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod label_tests {
    use super::short_labels;

    #[test]
    fn shared_prefixes_and_link_suffixes_are_dropped_unless_names_collide() {
        assert_eq!(short_labels(&["robot0:shoulder_pan_link", "robot0:wrist_roll_link", "goal"]), ["shoulder_pan", "wrist_roll", "goal"]);
        assert_eq!(short_labels(&["robot0:elbow_flex_joint"]), ["elbow_flex"]);
        assert_eq!(short_labels(&["torso", "bthigh"]), ["torso", "bthigh"]);
        // Dropping would make two labels equal: both stay whole.
        assert_eq!(short_labels(&["a:x_link", "a:x_joint"]), ["a:x_link", "a:x_joint"]);
    }
}
