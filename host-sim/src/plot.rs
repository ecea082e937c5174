//! Fig.-4-style plot of a plan: COM and COP against time for x and y, the footstep marked, and
//! the COP bounds of each phase. PNG and SVG through `plotters`, with a bundled font (DejaVu Sans,
//! see `assets/DejaVuSans-LICENSE.txt`) so nothing from the system is needed.

use crate::error::Error;
use firmware::generated as g;
use firmware::mpc::planner::N_HORIZON;
use firmware::mpc::{Phase, Plan, PlanRequest};
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Registers the bundled font as plotters' "sans-serif" (idempotent).
pub fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TTF shipped with the crate; failure would only lose text.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// The chart type of every plot here.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A drawing backend's error, as its message (the backends' error types differ).
#[derive(Debug)]
struct DrawError(String);

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for DrawError {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        DrawError(e.to_string())
    }
}

/// `map_err` for a drawing of the plot file `path`.
fn plot_error(path: &Path) -> impl FnOnce(DrawError) -> Error + '_ {
    move |e| Error::Plot {
        path: path.to_path_buf(),
        message: e.0,
    }
}

/// Draws the COM path (blue) and the COP path (red, `cop_width` px; non-finite points skipped),
/// with their legend entries.
fn com_cop_series<DB: DrawingBackend>(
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

/// One axis' series, with t = 0 included.
struct Series {
    t: Vec<f64>,
    com: Vec<f64>,
    cop: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

fn series(req: &PlanRequest<f64>, plan: &Plan<f64>, regions: &Regions, axis: usize) -> Series {
    let s0 = if axis == 0 { req.state.x } else { req.state.y };
    let n = plan.com_m[axis].len();
    let mut s = Series {
        t: vec![0.0],
        com: vec![s0.com_m],
        cop: vec![s0.cop_m],
        lo: vec![],
        hi: vec![],
    };
    for k in 0..n {
        s.t.push((k + 1) as f64 * g::TIMESTEP_S);
        s.com.push(plan.com_m[axis][k]);
        s.cop.push(plan.cop_m[axis][k]);
        let (lo, hi) = regions[axis][k];
        s.lo.push(lo);
        s.hi.push(hi);
    }
    s
}

fn draw_axis<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &Series,
    footstep: f64,
    touchdown_s: Option<f64>,
    label: &str,
) -> Result<(), DrawError> {
    let all = s
        .com
        .iter()
        .chain(&s.cop)
        .chain(&s.lo)
        .chain(&s.hi)
        .chain(std::iter::once(&footstep));
    let (mut lo, mut hi) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(*v), b.max(*v))
    });
    let pad = 0.1 * (hi - lo).max(0.05);
    lo -= pad;
    hi += pad;
    let t_end = s.t.last().copied().unwrap_or(3.0);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "{label} trajectory (PR-MPC plan, T = {} s, N = {})",
                g::TIMESTEP_S,
                g::N_HORIZON
            ),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(format!("{label} [m]"))
        .draw()?;
    let bound = RGBColor(150, 150, 150);
    // The COP bounds hold at the samples 1..N: drawn as a staircase, each level centred on its
    // sample.
    let half_t = 0.5 * g::TIMESTEP_S;
    let stairs = |vals: &[f64]| -> Vec<(f64, f64)> {
        s.t.iter()
            .skip(1)
            .zip(vals)
            .flat_map(|(t, v)| [(t - half_t, *v), ((t + half_t).min(t_end), *v)])
            .collect()
    };
    chart.draw_series(LineSeries::new(stairs(&s.lo), bound.stroke_width(1)))?;
    chart
        .draw_series(LineSeries::new(stairs(&s.hi), bound.stroke_width(1)))?
        .label("COP bounds")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], bound));
    com_cop_series(
        &mut chart,
        s.t.iter().zip(&s.com).map(|(t, v)| (*t, *v)),
        s.t.iter().zip(&s.cop).map(|(t, v)| (*t, *v)),
        2,
    )?;
    chart.draw_series(
        s.t.iter()
            .zip(&s.cop)
            .map(|(t, v)| Circle::new((*t, *v), 3, RED.filled())),
    )?;
    if let Some(td) = touchdown_s {
        let green = RGBColor(0, 140, 0);
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                (td, footstep),
                8,
                green.filled(),
            )))?
            .label("footstep")
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, green.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    req: &PlanRequest<f64>,
    plan: &Plan<f64>,
    regions: &Regions,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let panels = root.split_evenly((2, 1));
    let touchdown = plan
        .phases
        .iter()
        .position(|p| *p == Phase::FinalDoubleSupport)
        .map(|k| (k + 1) as f64 * g::TIMESTEP_S);
    for (axis, (panel, label)) in panels
        .iter()
        .zip(["x (forward)", "y (lateral)"])
        .enumerate()
    {
        draw_axis(
            panel,
            &series(req, plan, regions, axis),
            plan.footstep_m[axis],
            touchdown,
            label,
        )?;
    }
    root.present().map_err(DrawError::from)
}

/// Per axis and sample, the COP bounds the plan's rows set (`StepPlanner::cop_regions`).
pub type Regions = [[(f64, f64); N_HORIZON]; 2];

/// Writes `stem.png` and `stem.svg`.
pub fn write_plan_plots(
    stem: &Path,
    req: &PlanRequest<f64>,
    plan: &Plan<f64>,
    regions: &Regions,
) -> Result<(), Error> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(
        BitMapBackend::new(&png, (1000, 800)).into_drawing_area(),
        req,
        plan,
        regions,
    )
    .map_err(plot_error(&png))?;
    draw(
        SVGBackend::new(&svg, (1000, 800)).into_drawing_area(),
        req,
        plan,
        regions,
    )
    .map_err(plot_error(&svg))?;
    Ok(())
}

/// Plots of a simulation run: `com_cop.{png,svg}` (COM and COP in x and y against time, push
/// force marked) and `topdown.{png,svg}` (COM and COP paths over the feet's final corners), in the
/// style of the paper's Figs. 8-10.
pub fn write_run_plots(dir: &Path, log: &crate::run::Log) -> Result<(), Error> {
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

fn column(log: &crate::run::Log, name: &str) -> Vec<f64> {
    log.col(name)
        .map(|c| log.rows.iter().map(|r| r[c]).collect())
        .unwrap_or_default()
}

fn draw_time<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    log: &crate::run::Log,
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
    log: &crate::run::Log,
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
    log: &crate::run::Log,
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
fn rate_chart<'a, DB: DrawingBackend>(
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

/// Writes `fig14.png` and `fig14.svg` into `dir`: success rate against impulse, one line per
/// mode, one panel per direction (the paper's Fig. 14 as rates over trials).
pub fn write_fig14_plots(dir: &Path, f: &crate::fig14::Fig14) -> Result<(), Error> {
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
fn fig14_grid(f: &crate::fig14::Fig14) -> (usize, usize) {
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

fn draw_fig14<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    f: &crate::fig14::Fig14,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let colors = [
        RGBColor(90, 90, 90),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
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
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
    }
    root.present().map_err(DrawError::from)
}

/// A colour for a step distance on a 0..`max` scale (white = no step, then yellow to dark red).
fn heat(d: f64, max: f64) -> RGBColor {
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

/// Writes `fig12.png` and `fig12.svg` into `dir`: the planned and the executed step distance as
/// heat maps over initial velocity × constant force (the paper's Fig. 12), numbers in the cells.
pub fn write_fig12_plots(dir: &Path, f: &crate::fig12::Fig12) -> Result<(), Error> {
    register_font();
    let png = dir.join("fig12.png");
    draw_fig12(BitMapBackend::new(&png, (1100, 480)).into_drawing_area(), f)
        .map_err(plot_error(&png))?;
    let svg = dir.join("fig12.svg");
    draw_fig12(SVGBackend::new(&svg, (1100, 480)).into_drawing_area(), f).map_err(plot_error(&svg))
}

fn draw_fig12<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    f: &crate::fig12::Fig12,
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
    points: &[crate::fig12::PhasePoint],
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
    points: &[crate::fig12::PhasePoint],
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let (omega, r) = crate::fig12::no_step_region();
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

/// Writes `success_vs_impulse.{png,svg}` (success rate per impulse bin with its Wilson 95 %
/// interval) and `polar.{png,svg}` (success over push heading × impulse, as push-test maps are
/// drawn: the push comes from the direction of its sector, radius = impulse) into `dir`.
pub fn write_campaign_plots(
    dir: &Path,
    spec: &crate::campaign::Spec,
    summary: &crate::campaign::Summary,
    records: &[crate::campaign::Record],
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
    s: &crate::campaign::Summary,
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
            let (l, h) = crate::campaign::wilson95(b.recovered, b.runs);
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
    s: &crate::campaign::Summary,
) -> Result<(), DrawError> {
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(440);
    let steps: Vec<&crate::campaign::Group> = s
        .by_steps
        .iter()
        .chain(&s.stepped)
        .chain(&s.two_or_more_steps)
        .collect();
    let blue = RGBColor(31, 119, 180);
    let orange = RGBColor(255, 127, 14);
    class_panel(&left, "by steps taken", &[(&steps, blue, 0.0)])?;
    let all: Vec<&crate::campaign::Group> = s.by_heading.iter().collect();
    let stepped: Vec<&crate::campaign::Group> = s.stepped_by_heading.iter().collect();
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
    series: &[(&Vec<&crate::campaign::Group>, RGBColor, f64)],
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
        let pts: Vec<(f64, &crate::campaign::Group)> = groups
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
    spec: &crate::campaign::Spec,
    records: &[crate::campaign::Record],
) -> Result<(), DrawError> {
    const SECTORS: usize = 12;
    const RINGS: usize = 8;
    root.fill(&WHITE)?;
    let r_max = spec.push.impulse_ns[1].max(1.0);
    let mut cells = [[(0usize, 0usize); RINGS]; SECTORS];
    for r in records {
        let h = r.params.heading_deg.rem_euclid(360.0);
        let s = ((h / 360.0 * SECTORS as f64 + 0.5).floor() as usize) % SECTORS;
        let k = ((r.params.impulse_ns / r_max * RINGS as f64) as usize).min(RINGS - 1);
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
