//! The Fig. 12 heat maps (planned and executed step distance) and the Fig. 2 phase plane.

use crate::error::Error;
use crate::output::plot::heat;
use crate::output::plot::{DrawError, plot_error, register_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Writes `fig12.png` and `fig12.svg` into `dir`: the planned and the executed step distance as
/// heat maps over initial velocity × constant force (the paper's Fig. 12), numbers in the cells.
pub fn write_fig12_plots(dir: &Path, f: &crate::experiments::fig12::Fig12) -> Result<(), Error> {
    register_font();
    let png = dir.join("fig12.png");
    draw_fig12(BitMapBackend::new(&png, (1100, 480)).into_drawing_area(), f)
        .map_err(plot_error(&png))?;
    let svg = dir.join("fig12.svg");
    draw_fig12(SVGBackend::new(&svg, (1100, 480)).into_drawing_area(), f).map_err(plot_error(&svg))
}

fn draw_fig12<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    f: &crate::experiments::fig12::Fig12,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let (v, fo) = (&f.spec.velocities, &f.spec.forces);
    let step = |a: &[f64]| if a.len() > 1 { a[1] - a[0] } else { 1.0 };
    let (dv, df) = (step(v), step(fo));
    let max = f
        .planned
        .iter()
        .chain(&f.executed)
        .flatten()
        .filter(|d| d.is_finite())
        .fold(0.0f64, |m, d| m.max(d.abs()));
    let panels = root.split_evenly((1, 2));
    for (k, panel) in panels.iter().enumerate() {
        let (map, title) = if k == 0 {
            (&f.planned, "planned step distance [cm]")
        } else {
            (&f.executed, "executed step distance [cm] (× = fell)")
        };
        let x0 = v.first().copied().unwrap_or(0.0) - 0.5 * dv;
        let x1 = v.last().copied().unwrap_or(1.0) + 0.5 * dv;
        let y0 = fo.first().copied().unwrap_or(0.0) - 0.5 * df;
        let y1 = fo.last().copied().unwrap_or(1.0) + 0.5 * df;
        let mut chart = ChartBuilder::on(panel)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(x0..x1, y0..y1)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("initial forward COM velocity [m/s]")
            .y_desc("constant forward force [N]")
            .draw()?;
        for (i, fy) in fo.iter().enumerate() {
            for (j, vx) in v.iter().enumerate() {
                let d = map[i][j];
                let cell = [
                    (vx - 0.5 * dv, fy - 0.5 * df),
                    (vx + 0.5 * dv, fy + 0.5 * df),
                ];
                chart.draw_series(std::iter::once(Rectangle::new(cell, heat(d, max).filled())))?;
                let fell = k == 1 && !f.recovered[i][j];
                let label = if d.is_finite() {
                    format!("{:.0}{}", 100.0 * d, if fell { " ×" } else { "" })
                } else {
                    "–".into()
                };
                chart.draw_series(std::iter::once(Text::new(
                    label,
                    (vx - 0.3 * dv, *fy),
                    ("sans-serif", 13),
                )))?;
            }
        }
    }
    root.present().map_err(DrawError::from)
}

/// Writes `phase_plane.png` and `.svg` into `dir`: the LIPM's no-step region in the (COM offset,
/// COM velocity) plane (the paper's Fig. 2) with the closed-loop no-step outcomes on it.
pub fn write_phase_plane_plots(
    dir: &Path,
    points: &[crate::experiments::fig12::PhasePoint],
) -> Result<(), Error> {
    register_font();
    let png = dir.join("phase_plane.png");
    draw_phase_plane(
        BitMapBackend::new(&png, (900, 650)).into_drawing_area(),
        points,
    )
    .map_err(plot_error(&png))?;
    let svg = dir.join("phase_plane.svg");
    draw_phase_plane(
        SVGBackend::new(&svg, (900, 650)).into_drawing_area(),
        points,
    )
    .map_err(plot_error(&svg))
}

fn draw_phase_plane<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    points: &[crate::experiments::fig12::PhasePoint],
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let (omega, r) = crate::experiments::fig12::no_step_region();
    let vmax = points
        .iter()
        .map(|p| p.com_vel_mps.abs())
        .fold(1.2 * omega * r, f64::max)
        * 1.1;
    let (xmin, xmax) = (-0.1, 0.2);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "No-step region (LIPM, COP on the foot) and closed-loop no-step pushes",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(xmin..xmax, -0.2 * vmax..vmax)?;
    chart
        .configure_mesh()
        .x_desc("COM forward offset from the feet's centre [m]")
        .y_desc("COM forward velocity [m/s]")
        .draw()?;
    // |ċ + ωc| ≤ ωr: the band between two lines of slope −ω.
    let band: Vec<(f64, f64)> = vec![
        (xmin, omega * (r - xmin)),
        (xmax, omega * (r - xmax)),
        (xmax, omega * (-r - xmax)),
        (xmin, omega * (-r - xmin)),
    ];
    chart
        .draw_series(std::iter::once(Polygon::new(
            band,
            RGBColor(31, 119, 180).mix(0.18).filled(),
        )))?
        .label("LIPM no-step region: |c + ċ/ω| ≤ r (r = half the foot)")
        .legend(|(x, y)| {
            Rectangle::new(
                [(x, y - 5), (x + 20, y + 5)],
                RGBColor(31, 119, 180).mix(0.4).filled(),
            )
        });
    let ok: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.recovered)
        .map(|p| (p.com_m, p.com_vel_mps))
        .collect();
    let bad: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| !p.recovered)
        .map(|p| (p.com_m, p.com_vel_mps))
        .collect();
    chart
        .draw_series(ok.into_iter().map(|p| Circle::new(p, 5, GREEN.filled())))?
        .label("recovered without a step (state when the push ends)")
        .legend(|(x, y)| Circle::new((x + 10, y), 5, GREEN.filled()));
    chart
        .draw_series(
            bad.into_iter()
                .map(|p| Cross::new(p, 6, RED.stroke_width(2))),
        )?
        .label("fell / not at rest")
        .legend(|(x, y)| Cross::new((x + 10, y), 6, RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    root.present().map_err(DrawError::from)
}
