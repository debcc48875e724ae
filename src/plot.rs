//! `orrery bench --plot`: time per frame against nodes, log–log, one panel
//! per hierarchy shape and one line per stage, drawn with plotters into
//! memory and written atomically as PNG.

use std::path::Path;

use plotters::prelude::*;

use crate::bench::{BenchReport, Shape};

/// A colour per stage of [`crate::bench::STAGES`] and then
/// [`crate::bench::SAMPLE_STAGES`], in their order (a colour-blind-safe
/// palette, then three darker tones).
const COLORS: [RGBColor; 10] = [
    RGBColor(230, 159, 0),
    RGBColor(0, 114, 178),
    RGBColor(86, 180, 233),
    RGBColor(204, 121, 167),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(120, 120, 120),
    RGBColor(140, 90, 0),
    RGBColor(0, 70, 110),
    RGBColor(0, 0, 0),
];

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("nothing to plot: the report has no results")]
    Empty,
    #[error("cannot draw the plot: {0}")]
    Draw(String),
    #[error(transparent)]
    Write(#[from] crate::headless::RenderError),
}

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Draws `report` to `path` (PNG, written atomically).
pub fn plot(report: &BenchReport, path: &Path) -> Result<(), PlotError> {
    crate::headless::register_font();
    let mut shapes: Vec<Shape> = report.results.iter().map(|m| m.shape).collect();
    shapes.dedup();
    if shapes.is_empty() {
        return Err(PlotError::Empty);
    }
    let (panel_w, panel_h) = (900u32, 420u32);
    let (w, h) = (panel_w, panel_h * shapes.len() as u32 + 40);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let (title, body) = root.split_vertically(40);
        title
            .titled(
                &format!(
                    "orrery bench · {} · {}, {} threads",
                    report
                        .device
                        .split(" (CPU")
                        .next()
                        .unwrap_or(&report.device),
                    report.cpu,
                    report.threads
                ),
                ("sans-serif", 15),
            )
            .map_err(draw_err)?;
        for (shape, area) in shapes.iter().zip(body.split_evenly((shapes.len(), 1))) {
            panel(report, *shape, &area)?;
        }
        root.present().map_err(draw_err)?;
    }
    let rgba: Vec<u8> = rgb
        .chunks_exact(3)
        .flat_map(|p| [p[0], p[1], p[2], 255])
        .collect();
    crate::headless::write_png_atomically(path, w, h, &rgba)?;
    Ok(())
}

fn panel<DB: DrawingBackend>(
    report: &BenchReport,
    shape: Shape,
    area: &DrawingArea<DB, plotters::coord::Shift>,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let rows: Vec<_> = report
        .results
        .iter()
        .filter(|m| m.shape == shape && m.ms_per_frame > 0.0)
        .collect();
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for m in &rows {
        x0 = x0.min(m.nodes as f64);
        x1 = x1.max(m.nodes as f64);
        y0 = y0.min(m.ms_per_frame);
        y1 = y1.max(m.ms_per_frame);
    }
    if rows.is_empty() {
        return Ok(());
    }
    let (plot_area, legend) = area.split_horizontally(area.dim_in_pixel().0 * 3 / 4);
    let mut chart = ChartBuilder::on(&plot_area)
        .caption(
            format!("{} (ms per frame)", format!("{shape:?}").to_lowercase()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (x0 / 1.5..x1 * 1.5).log_scale(),
            (y0 / 2.0..y1 * 2.0).log_scale(),
        )
        .map_err(draw_err)?;
    chart
        .configure_mesh()
        .x_desc("nodes")
        .y_desc("ms per frame")
        .x_label_formatter(&|v| count(*v))
        .y_label_formatter(&|v| format!("{v}"))
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(draw_err)?;
    let mut shown = 0;
    let stages = crate::bench::STAGES
        .into_iter()
        .chain(crate::bench::SAMPLE_STAGES);
    for (stage, color) in stages.zip(COLORS) {
        let mut points: Vec<(f64, f64)> = rows
            .iter()
            .filter(|m| m.stage == stage)
            .map(|m| (m.nodes as f64, m.ms_per_frame))
            .collect();
        if points.is_empty() {
            continue;
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        let style = ShapeStyle::from(&color).stroke_width(2);
        chart
            .draw_series(LineSeries::new(points.clone(), style))
            .map_err(draw_err)?;
        chart
            .draw_series(
                points
                    .into_iter()
                    .map(|p| Circle::new(p, 3, color.filled())),
            )
            .map_err(draw_err)?;
        // The legend, beside the chart so that it hides no line.
        let y = 60 + 22 * shown;
        legend
            .draw(&PathElement::new(vec![(8, y), (34, y)], style))
            .map_err(draw_err)?;
        legend
            .draw(&Text::new(stage, (42, y - 7), ("sans-serif", 14)))
            .map_err(draw_err)?;
        shown += 1;
    }
    Ok(())
}

/// 1000 → "1k", 2500000 → "2.5M".
fn count(v: f64) -> String {
    let (x, unit) = if v >= 1e6 {
        (v / 1e6, "M")
    } else if v >= 1e3 {
        (v / 1e3, "k")
    } else {
        (v, "")
    };
    let digits = if (x - x.round()).abs() < 1e-9 { 0 } else { 1 };
    format!("{x:.digits$}{unit}")
}
