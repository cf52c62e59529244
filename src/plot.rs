//! The CLI's pictures (plotters, bitmap backend): the relevance heatmap of `gnrel demo`.
use gnrel_trainer::plot::font_available;
use plotters::prelude::*;
use std::path::Path;

/// Draws a heatmap of `values[row][col]` in `[0, 1]` (white → dark red), with the row and
/// column labels and each cell's value printed in it.
pub fn heatmap(path: &Path, title: &str, rows: &[&str], cols: &[&str], values: &[Vec<f64>]) -> Result<(), Box<dyn std::error::Error>> {
    let text = font_available();
    let (nr, nc) = (rows.len(), cols.len());
    let cell = 86;
    let (left, top) = (if text { 130 } else { 10 }, if text { 70 } else { 10 });
    let root = BitMapBackend::new(path, ((left + cell * nc + 20) as u32, (top + cell * nr + 20) as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    if text {
        root.draw(&Text::new(title.to_owned(), (10, 10), ("sans-serif", 18).into_font()))?;
    }
    for (r, row) in values.iter().enumerate().take(nr) {
        for (c, &v) in row.iter().enumerate().take(nc) {
            let v = if v.is_finite() { v.clamp(0.0, 1.0) } else { 0.0 };
            let shade = |full: f64| (255.0 - v * (255.0 - full)) as u8;
            let color = RGBColor(shade(150.0), shade(20.0), shade(20.0));
            let (x, y) = ((left + c * cell) as i32, (top + r * cell) as i32);
            root.draw(&Rectangle::new([(x, y), (x + cell as i32 - 2, y + cell as i32 - 2)], color.filled()))?;
            if text {
                let ink = if v > 0.55 { WHITE } else { BLACK };
                root.draw(&Text::new(format!("{v:.2}"), (x + 26, y + 36), ("sans-serif", 16).into_font().color(&ink)))?;
            }
        }
    }
    if text {
        for (c, name) in cols.iter().enumerate() {
            root.draw(&Text::new((*name).to_owned(), ((left + c * cell + 6) as i32, top as i32 - 22), ("sans-serif", 14).into_font()))?;
        }
        for (r, name) in rows.iter().enumerate() {
            root.draw(&Text::new((*name).to_owned(), (10, (top + r * cell + 36) as i32), ("sans-serif", 15).into_font()))?;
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
        .build_cartesian_2d(0.0..x_max * 1.1, (y_lo - 0.05)..(y_hi * 1.1 + 0.05))?;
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
