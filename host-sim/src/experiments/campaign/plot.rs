//! A campaign's figures: success against impulse with Wilson intervals, success by steps taken
//! and heading sector, and success over heading × impulse.

use crate::error::Error;
use crate::output::plot::rate_chart;
use crate::output::plot::{DrawError, plot_error, register_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// Writes `success_vs_impulse.{png,svg}` (success rate per impulse bin with its Wilson 95 %
/// interval) and `polar.{png,svg}` (success over push heading × impulse, as push-test maps are
/// drawn: the push comes from the direction of its sector, radius = impulse) into `dir`.
pub fn write_campaign_plots(
    dir: &Path,
    spec: &crate::experiments::campaign::Spec,
    summary: &crate::experiments::campaign::Summary,
    records: &[crate::experiments::campaign::Record],
) -> Result<(), Error> {
    register_font();
    let p = dir.join("success_vs_impulse.png");
    draw_success(
        BitMapBackend::new(&p, (900, 500)).into_drawing_area(),
        summary,
    )
    .map_err(plot_error(&p))?;
    let p = dir.join("success_vs_impulse.svg");
    draw_success(SVGBackend::new(&p, (900, 500)).into_drawing_area(), summary)
        .map_err(plot_error(&p))?;
    let p = dir.join("success_by_class.png");
    draw_classes(
        BitMapBackend::new(&p, (1200, 500)).into_drawing_area(),
        summary,
    )
    .map_err(plot_error(&p))?;
    let p = dir.join("success_by_class.svg");
    draw_classes(
        SVGBackend::new(&p, (1200, 500)).into_drawing_area(),
        summary,
    )
    .map_err(plot_error(&p))?;
    let p = dir.join("polar.png");
    draw_polar(
        BitMapBackend::new(&p, (700, 700)).into_drawing_area(),
        spec,
        records,
    )
    .map_err(plot_error(&p))?;
    let p = dir.join("polar.svg");
    draw_polar(
        SVGBackend::new(&p, (700, 700)).into_drawing_area(),
        spec,
        records,
    )
    .map_err(plot_error(&p))
}

fn draw_success<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: &crate::experiments::campaign::Summary,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let lo = s.by_impulse.first().map_or(0.0, |b| b.impulse_lo_ns);
    let hi = s
        .by_impulse
        .last()
        .map_or(1.0, |b| b.impulse_hi_ns)
        .max(lo + 1.0);
    let mut chart = rate_chart(
        &root,
        &format!(
            "{} runs: {:.1} % recovered (Wilson 95 % {:.1}-{:.1} %)",
            s.runs,
            100.0 * s.success_rate,
            100.0 * s.wilson95_low,
            100.0 * s.wilson95_high
        ),
        lo..hi,
        "impulse [N·s]",
        "recovered fraction (bars: Wilson 95 %)",
    )?;
    let blue = RGBColor(31, 119, 180);
    let pts: Vec<(f64, f64, f64, f64)> = s
        .by_impulse
        .iter()
        .filter(|b| b.runs > 0)
        .map(|b| {
            let (l, h) = crate::experiments::campaign::wilson95(b.recovered, b.runs);
            let x = 0.5 * (b.impulse_lo_ns + b.impulse_hi_ns);
            (x, b.recovered as f64 / b.runs as f64, l, h)
        })
        .collect();
    chart.draw_series(LineSeries::new(
        pts.iter().map(|p| (p.0, p.1)),
        blue.stroke_width(2),
    ))?;
    chart.draw_series(
        pts.iter()
            .map(|p| PathElement::new(vec![(p.0, p.2), (p.0, p.3)], blue.stroke_width(1))),
    )?;
    chart.draw_series(
        pts.iter()
            .map(|p| Circle::new((p.0, p.1), 3, blue.filled())),
    )?;
    root.present().map_err(DrawError::from)
}

/// Success by class with Wilson 95 % bars: by steps taken (left) and by heading sector (right,
/// every run and the runs that stepped).
fn draw_classes<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: &crate::experiments::campaign::Summary,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(440);
    let steps: Vec<&crate::experiments::campaign::Group> = s
        .by_steps
        .iter()
        .chain(&s.stepped)
        .chain(&s.two_or_more_steps)
        .collect();
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    class_panel(&left, "by steps taken", &[(&steps, blue, 0.0)])?;
    let all: Vec<&crate::experiments::campaign::Group> = s.by_heading.iter().collect();
    let stepped: Vec<&crate::experiments::campaign::Group> = s.stepped_by_heading.iter().collect();
    class_panel(
        &right,
        "by heading sector (blue: every run, orange: the runs that stepped)",
        &[(&all, blue, -0.12), (&stepped, orange, 0.12)],
    )?;
    root.present().map_err(DrawError::from)
}

/// One panel of [`draw_classes`]: each series' rates at the classes' places (shifted by its
/// offset), the labels of the first series under them; a class without runs is left out.
fn class_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    caption: &str,
    series: &[(&Vec<&crate::experiments::campaign::Group>, RGBColor, f64)],
) -> Result<(), DrawError> {
    let labels: Vec<String> = series
        .first()
        .map_or_else(Vec::new, |s| s.0.iter().map(|g| g.label.clone()).collect());
    let n = labels.len().max(1) as f64;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 15))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(50)
        .build_cartesian_2d(-0.5..n - 0.5, 0.0..1.05)?;
    chart
        .configure_mesh()
        .x_labels(labels.len().max(1))
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 {
                labels.get(i as usize).cloned().unwrap_or_default()
            } else {
                String::new()
            }
        })
        .y_desc("recovered fraction (bars: Wilson 95 %)")
        .draw()?;
    for (groups, color, dx) in series {
        let pts: Vec<(f64, &crate::experiments::campaign::Group)> = groups
            .iter()
            .enumerate()
            .filter(|(_, g)| g.runs > 0)
            .map(|(i, g)| (i as f64 + dx, *g))
            .collect();
        chart.draw_series(pts.iter().map(|(x, g)| {
            PathElement::new(
                vec![(*x, g.wilson95_low), (*x, g.wilson95_high)],
                color.stroke_width(2),
            )
        }))?;
        chart.draw_series(
            pts.iter()
                .map(|(x, g)| Circle::new((*x, g.success_rate), 4, color.filled())),
        )?;
        chart.draw_series(pts.iter().map(|(x, g)| {
            Text::new(
                format!("{}", g.runs),
                (*x + 0.05, (g.wilson95_low - 0.04).max(0.01)),
                ("sans-serif", 11),
            )
        }))?;
    }
    Ok(())
}

/// A recovered fraction's colour: red up to 50 %, to yellow at 80 %, to green at 100 % (the
/// range that matters for a controller is the top one).
fn success_color(f: f64) -> RGBColor {
    let mix = |a: (f64, f64, f64), b: (f64, f64, f64), t: f64| {
        let t = t.clamp(0.0, 1.0);
        RGBColor(
            (a.0 + (b.0 - a.0) * t) as u8,
            (a.1 + (b.1 - a.1) * t) as u8,
            (a.2 + (b.2 - a.2) * t) as u8,
        )
    };
    let (red, yellow, green) = (
        (215.0, 48.0, 39.0),
        (254.0, 224.0, 139.0),
        (26.0, 152.0, 80.0),
    );
    if f < 0.8 {
        mix(red, yellow, (f - 0.5) / 0.3)
    } else {
        mix(yellow, green, (f - 0.8) / 0.2)
    }
}

fn draw_polar<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    spec: &crate::experiments::campaign::Spec,
    records: &[crate::experiments::campaign::Record],
) -> Result<(), DrawError> {
    const SECTORS: usize = 12;
    const RINGS: usize = 8;
    root.fill(&WHITE)?;
    let r_max = spec.push.impulse_ns[1].max(1.0);
    let mut cells = [[(0usize, 0usize); RINGS]; SECTORS];
    for r in records {
        let h = r.params.push.heading_deg.rem_euclid(360.0);
        let s = ((h / 360.0 * SECTORS as f64 + 0.5).floor() as usize) % SECTORS;
        let k = ((r.params.push.impulse_ns / r_max * RINGS as f64) as usize).min(RINGS - 1);
        cells[s][k].0 += 1;
        cells[s][k].1 += usize::from(r.outcome.recovered);
    }
    let lim = r_max * 1.2;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "{} runs: recovered by heading (0° from behind) × impulse [N·s]; red ≤ 50 %, yellow 80 %, green 100 %",
                records.len()
            ),
            ("sans-serif", 13),
        )
        .margin(10)
        .build_cartesian_2d(-lim..lim, -lim..lim)?;
    // The robot faces +x (up in the plot); a push at heading h moves it toward h.
    let at = |deg: f64, r: f64| {
        let a = deg.to_radians();
        (-r * a.sin(), r * a.cos())
    };
    let width = 360.0 / SECTORS as f64;
    for (s, ring) in cells.iter().enumerate() {
        for (k, &(n, ok)) in ring.iter().enumerate() {
            let (r0, r1) = (
                r_max * k as f64 / RINGS as f64,
                r_max * (k + 1) as f64 / RINGS as f64,
            );
            let c = s as f64 * width;
            let mut poly: Vec<(f64, f64)> = (0..=6)
                .map(|i| at(c - width / 2.0 + width * i as f64 / 6.0, r1))
                .collect();
            poly.extend(
                (0..=6)
                    .rev()
                    .map(|i| at(c - width / 2.0 + width * i as f64 / 6.0, r0)),
            );
            let color = if n == 0 {
                RGBColor(235, 235, 235)
            } else {
                success_color(ok as f64 / n as f64)
            };
            chart.draw_series(std::iter::once(Polygon::new(poly.clone(), color.filled())))?;
            chart.draw_series(std::iter::once(PathElement::new(
                poly,
                WHITE.stroke_width(1),
            )))?;
        }
    }
    for k in 1..=RINGS {
        let r = r_max * k as f64 / RINGS as f64;
        if k % 2 == 0 {
            let (x, y) = at(0.0, r);
            chart.draw_series(std::iter::once(Text::new(
                format!("{r:.0}"),
                (x, y),
                ("sans-serif", 13),
            )))?;
        }
    }
    for (label, deg) in [
        ("forward", 0.0),
        ("left", 90.0),
        ("backward", 180.0),
        ("right", 270.0),
    ] {
        let (x, y) = at(deg, r_max * 1.1);
        let style = TextStyle::from(("sans-serif", 14).into_font()).pos(
            plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            ),
        );
        chart.draw_series(std::iter::once(Text::new(label, (x, y), style)))?;
    }
    root.present().map_err(DrawError::from)
}
