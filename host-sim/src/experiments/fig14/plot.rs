//! The Fig. 14 figure: success rate against impulse, one line per mode, one panel per direction.

use crate::error::Error;
use crate::output::plot::{DrawError, plot_error, register_font};
use crate::output::plot::{lower_left_legend, rate_chart};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Writes `fig14.png` and `fig14.svg` into `dir`: success rate against impulse, one line per
/// mode, one panel per direction (the paper's Fig. 14 as rates over trials).
pub fn write_fig14_plots(dir: &Path, f: &crate::experiments::fig14::Fig14) -> Result<(), Error> {
    register_font();
    let (rows, cols) = fig14_grid(f);
    let size = (700 * cols as u32, 340 * rows as u32);
    let png = dir.join("fig14.png");
    draw_fig14(BitMapBackend::new(&png, size).into_drawing_area(), f).map_err(plot_error(&png))?;
    let svg = dir.join("fig14.svg");
    draw_fig14(SVGBackend::new(&svg, size).into_drawing_area(), f).map_err(plot_error(&svg))
}

/// The Fig. 14 panels' grid (rows, columns): one row per direction and one column per push
/// duration, or with one duration the directions in two columns.
fn fig14_grid(f: &crate::experiments::fig14::Fig14) -> (usize, usize) {
    let (nd, nu) = (
        f.spec.directions.len().max(1),
        f.spec.durations.len().max(1),
    );
    if nu == 1 {
        (nd.div_ceil(2), nd.min(2))
    } else {
        (nd, nu)
    }
}

/// One colour per Fig. 14 mode, in [`crate::experiments::fig14::MODES`]' order (also the
/// comparison plot's, [`crate::experiments::fig14::compare`]).
pub const MODE_COLORS: [RGBColor; 7] = [
    RGBColor(90, 90, 90),
    RGBColor(31, 119, 180),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

fn draw_fig14<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    f: &crate::experiments::fig14::Fig14,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let colors = MODE_COLORS;
    let lo = f.spec.impulses.first().copied().unwrap_or(0.0);
    let hi = f.spec.impulses.last().copied().unwrap_or(1.0).max(lo + 1.0);
    let panels = root.split_evenly(fig14_grid(f));
    let cells = f
        .spec
        .directions
        .iter()
        .flat_map(|(dir, _)| f.spec.durations.iter().map(move |d| (*dir, *d)));
    for ((dir, duration), panel) in cells.zip(panels.iter()) {
        let mut chart = rate_chart(
            panel,
            &format!("{dir} pushes over {duration:.2} s: recovered fraction of trials"),
            lo..hi,
            &format!("impulse [N·s] (at the {})", f.spec.point.name()),
            "success rate",
        )?;
        for (k, mode) in f.spec.modes.iter().enumerate() {
            let Some(c) = f.curve_at(mode.name, dir, duration) else {
                continue;
            };
            let color = colors[k % colors.len()];
            let pts: Vec<(f64, f64)> = f.spec.impulses.iter().copied().zip(c.rates()).collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(mode.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
        }
        lower_left_legend(&mut chart)?;
    }
    root.present().map_err(DrawError::from)
}
