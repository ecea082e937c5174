//! Fig.-4-style plot of a plan: COM and COP against time for x and y, the footstep marked, and
//! the COP bounds of each phase. PNG and SVG through `plotters`, with a bundled font (DejaVu Sans,
//! see `assets/DejaVuSans-LICENSE.txt`) so nothing from the system is needed.

use crate::error::Error;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the bundled font as plotters' "sans-serif" (idempotent).
pub fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TTF shipped with the crate; failure would only lose text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The chart type of every plot here.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A drawing backend's error, as its message (the backends' error types differ).
#[derive(Debug)]
pub(crate) struct DrawError(pub(crate) String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

/// `map_err` for a drawing of the plot file `path`.
pub(crate) fn plot_error(path: &Path) -> impl FnOnce(DrawError) -> Error + '_ {
    move |e| Error::Plot {
        path: path.to_path_buf(),
        message: e.0,
    }
}

/// Draws the COM path (blue) and the COP path (red, `cop_width` px; non-finite points skipped),
/// with their legend entries.
pub(crate) fn com_cop_series<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    com: impl Iterator<Item = (f64, f64)>,
    cop: impl Iterator<Item = (f64, f64)>,
    cop_width: u32,
) -> Result<(), DrawError> {
    chart
        .draw_series(LineSeries::new(com, BLUE.stroke_width(2)))?
        .label("COM")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .draw_series(LineSeries::new(
            cop.filter(|(a, b)| a.is_finite() && b.is_finite()),
            RED.stroke_width(cop_width),
        ))?
        .label("COP")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    Ok(())
}

/// Plots of a simulation run: `com_cop.{png,svg}` (COM and COP in x and y against time, push
/// force marked) and `topdown.{png,svg}` (COM and COP paths over the feet's final corners), in the
/// style of the paper's Figs. 8-10.
pub fn write_run_plots(dir: &Path, log: &crate::output::log::Log) -> Result<(), Error> {
    register_font();
    for ext in ["png", "svg"] {
        let p1 = dir.join(format!("com_cop.{ext}"));
        let p2 = dir.join(format!("topdown.{ext}"));
        let r1 = if ext == "png" {
            draw_time(
                BitMapBackend::new(&p1, (1000, 1100)).into_drawing_area(),
                log,
            )
        } else {
            draw_time(SVGBackend::new(&p1, (1000, 1100)).into_drawing_area(), log)
        };
        r1.map_err(plot_error(&p1))?;
        let r2 = if ext == "png" {
            draw_top(BitMapBackend::new(&p2, (800, 800)).into_drawing_area(), log)
        } else {
            draw_top(SVGBackend::new(&p2, (800, 800)).into_drawing_area(), log)
        };
        r2.map_err(plot_error(&p2))?;
    }
    Ok(())
}

fn column(log: &crate::output::log::Log, name: &str) -> Vec<f64> {
    log.col(name)
        .map(|c| log.rows.iter().map(|r| r[c]).collect())
        .unwrap_or_default()
}

fn draw_time<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    log: &crate::output::log::Log,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let t = column(log, "time");
    let t_end = t.last().copied().unwrap_or(1.0);
    let panels = root.split_evenly((3, 1));
    draw_push(&panels[2], log, &t, t_end)?;
    for (panel, axis) in panels.iter().zip(["x", "y"]) {
        let com = column(log, &format!("com_{axis}"));
        let cop = column(log, &format!("cop_{axis}"));
        let push = column(log, &format!("push_{axis}"));
        let vals = com.iter().chain(cop.iter()).filter(|v| v.is_finite());
        let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(*v), b.max(*v))
        });
        let pad = 0.1 * (hi - lo).max(0.02);
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!("{axis}: COM and COP (simulated robot)"),
                ("sans-serif", 20),
            )
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..t_end, (lo - pad)..(hi + pad))?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(format!("{axis} [m]"))
            .draw()?;
        com_cop_series(
            &mut chart,
            t.iter().zip(&com).map(|(a, b)| (*a, *b)),
            t.iter()
                .zip(&cop)
                .filter(|(_, v)| v.is_finite())
                .map(|(a, b)| (*a, *b)),
            1,
        )?;
        // The controller's plan, when the log has it: COM reference and desired COP (dashed).
        let plan = [
            (
                format!("com_ref_{axis}"),
                "planned COM",
                RGBColor(0, 0, 200),
            ),
            (
                format!("cop_des_{axis}"),
                "desired COP",
                RGBColor(200, 0, 0),
            ),
        ];
        for (name, label, colour) in plan {
            let v = column(log, &name);
            if v.is_empty() {
                continue;
            }
            chart
                .draw_series(DashedLineSeries::new(
                    t.iter()
                        .zip(&v)
                        .filter(|(_, v)| v.is_finite())
                        .map(|(a, b)| (*a, *b)),
                    6,
                    4,
                    colour.mix(0.7).stroke_width(1),
                ))?
                .label(label)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour));
        }
        // Push intervals as a shaded band at the bottom.
        let band = RGBColor(0, 140, 0).mix(0.3);
        chart.draw_series(
            t.windows(2)
                .zip(push.iter())
                .filter(|(_, f)| f.abs() > 0.0)
                .map(|(w, _)| {
                    Rectangle::new([(w[0], lo - pad), (w[1], lo - pad * 0.5)], band.filled())
                }),
        )?;
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present().map_err(DrawError::from)
}

fn draw_push<DB: DrawingBackend>(
    panel: &DrawingArea<DB, Shift>,
    log: &crate::output::log::Log,
    t: &[f64],
    t_end: f64,
) -> Result<(), DrawError> {
    let (fx, fy) = (column(log, "push_x"), column(log, "push_y"));
    let mag: Vec<f64> = fx.iter().zip(&fy).map(|(a, b)| a.hypot(*b)).collect();
    let hi = mag.iter().copied().fold(1.0, f64::max) * 1.15;
    let mut chart = ChartBuilder::on(panel)
        .caption(
            format!(
                "push force (impulse {:.1} N·s)",
                log.impulse_ns[0].hypot(log.impulse_ns[1])
            ),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, 0.0..hi)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("|F| [N]")
        .draw()?;
    chart.draw_series(LineSeries::new(
        t.iter().zip(&mag).map(|(a, b)| (*a, *b)),
        RGBColor(0, 140, 0).stroke_width(2),
    ))?;
    Ok(())
}

fn draw_top<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    log: &crate::output::log::Log,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let (cx, cy) = (column(log, "com_x"), column(log, "com_y"));
    let (px, py) = (column(log, "cop_x"), column(log, "cop_y"));
    let xs = cx
        .iter()
        .chain(&px)
        .copied()
        .chain(log.footprints.iter().map(|p| p[0]))
        .filter(|v| v.is_finite());
    let (xlo, xhi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let ys = cy
        .iter()
        .chain(&py)
        .copied()
        .chain(log.footprints.iter().map(|p| p[1]))
        .filter(|v| v.is_finite());
    let (ylo, yhi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let span = (xhi - xlo).max(yhi - ylo) * 0.6 + 0.05;
    let (mx, my) = (0.5 * (xlo + xhi), 0.5 * (ylo + yhi));
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "top-down: COM, COP and final foot corners",
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d((mx - span)..(mx + span), (my - span)..(my + span))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .draw()?;
    for foot in log.footprints.chunks(4) {
        let mut pts: Vec<(f64, f64)> = foot.iter().map(|p| (p[0], p[1])).collect();
        // Corners come in name order (back_left, back_right, front_left, front_right): outline.
        if pts.len() == 4 {
            pts = vec![pts[0], pts[1], pts[3], pts[2], pts[0]];
        }
        chart.draw_series(std::iter::once(PathElement::new(
            pts,
            BLACK.stroke_width(2),
        )))?;
    }
    com_cop_series(
        &mut chart,
        cx.iter().zip(&cy).map(|(a, b)| (*a, *b)),
        px.iter()
            .zip(&py)
            .filter(|(a, _)| a.is_finite())
            .map(|(a, b)| (*a, *b)),
        1,
    )?;
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present().map_err(DrawError::from)
}

/// A success-rate chart (0 to 1.05) over impulses `x` on `area`, with its caption and its mesh
/// drawn: the Fig. 14 panels and the campaign's success plot.
/// The series legend of a [`rate_chart`] in its lower left corner, on a light backdrop.
pub(crate) fn lower_left_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
) -> Result<(), DrawError> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

pub(crate) fn rate_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: std::ops::Range<f64>,
    x_desc: &str,
    y_desc: &str,
) -> Result<Chart<'a, DB>, DrawError> {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(50)
        .build_cartesian_2d(x, 0.0..1.05)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()?;
    Ok(chart)
}

/// A colour for a step distance on a 0..`max` scale (white = no step, then yellow to dark red).
pub(crate) fn heat(d: f64, max: f64) -> RGBColor {
    if !d.is_finite() {
        return RGBColor(160, 160, 160);
    }
    let t = (d.abs() / max.max(1e-6)).clamp(0.0, 1.0);
    if d.abs() < 1e-3 {
        return RGBColor(250, 250, 250);
    }
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(255.0, 128.0), lerp(230.0, 0.0), lerp(120.0, 20.0))
}
