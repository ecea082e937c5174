//! Fig.-4-style plot of a plan: COM and COP against time for x and y, the footstep marked, and
//! the COP bounds of each phase. PNG and SVG through `plotters`, with a bundled font (DejaVu Sans,
//! see `assets/DejaVuSans-LICENSE.txt`) so nothing from the system is needed.

use firmware::generated as g;
use firmware::mpc::{Phase, Plan, PlanRequest};
use hal::Side;
use plotters::coord::Shift;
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

/// One axis' series, with t = 0 included.
struct Series {
    t: Vec<f64>,
    com: Vec<f64>,
    cop: Vec<f64>,
    lo: Vec<f64>,
    hi: Vec<f64>,
}

fn series(req: &PlanRequest<f64>, plan: &Plan<f64>, axis: usize) -> Series {
    let s0 = if axis == 0 { req.state.x } else { req.state.y };
    let (swing, stance) = match req.swing {
        Side::Left => (req.left_foot_m[axis], req.right_foot_m[axis]),
        Side::Right => (req.right_foot_m[axis], req.left_foot_m[axis]),
    };
    let half = if axis == 0 {
        g::COP_HALF_LENGTH_M
    } else {
        g::COP_HALF_WIDTH_M
    };
    let p2 = plan.footstep_m[axis];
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
        let (lo, hi) = match plan.phases[k] {
            Phase::DoubleSupport => (swing.min(stance) - half, swing.max(stance) + half),
            Phase::SingleSupport => (stance - half, stance + half),
            Phase::FinalDoubleSupport => (0.5 * (stance + p2) - half, 0.5 * (stance + p2) + half),
        };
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
) -> Result<(), String> {
    let e = |x: DrawingAreaErrorKind<DB::ErrorType>| x.to_string();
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
        .build_cartesian_2d(0.0..t_end, lo..hi)
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc(format!("{label} [m]"))
        .draw()
        .map_err(e)?;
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
    chart
        .draw_series(LineSeries::new(stairs(&s.lo), bound.stroke_width(1)))
        .map_err(e)?;
    chart
        .draw_series(LineSeries::new(stairs(&s.hi), bound.stroke_width(1)))
        .map_err(e)?
        .label("COP bounds")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], bound));
    chart
        .draw_series(LineSeries::new(
            s.t.iter().zip(&s.com).map(|(t, v)| (*t, *v)),
            BLUE.stroke_width(2),
        ))
        .map_err(e)?
        .label("COM")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .draw_series(LineSeries::new(
            s.t.iter().zip(&s.cop).map(|(t, v)| (*t, *v)),
            RED.stroke_width(2),
        ))
        .map_err(e)?
        .label("COP")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
    chart
        .draw_series(
            s.t.iter()
                .zip(&s.cop)
                .map(|(t, v)| Circle::new((*t, *v), 3, RED.filled())),
        )
        .map_err(e)?;
    if let Some(td) = touchdown_s {
        let green = RGBColor(0, 140, 0);
        chart
            .draw_series(std::iter::once(TriangleMarker::new(
                (td, footstep),
                8,
                green.filled(),
            )))
            .map_err(e)?
            .label("footstep")
            .legend(move |(x, y)| TriangleMarker::new((x + 10, y), 6, green.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    req: &PlanRequest<f64>,
    plan: &Plan<f64>,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|x| x.to_string())?;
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
            &series(req, plan, axis),
            plan.footstep_m[axis],
            touchdown,
            label,
        )?;
    }
    root.present().map_err(|x| x.to_string())
}

/// Writes `stem.png` and `stem.svg`.
pub fn write_plan_plots(
    stem: &Path,
    req: &PlanRequest<f64>,
    plan: &Plan<f64>,
) -> Result<(), String> {
    register_font();
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    draw(
        BitMapBackend::new(&png, (1000, 800)).into_drawing_area(),
        req,
        plan,
    )
    .map_err(|e| format!("{}: {e}", png.display()))?;
    draw(
        SVGBackend::new(&svg, (1000, 800)).into_drawing_area(),
        req,
        plan,
    )
    .map_err(|e| format!("{}: {e}", svg.display()))?;
    Ok(())
}
