//! The plan's figure (the paper's Fig. 4): COM and COP against time per axis, with the COP
//! regions and the footstep.

use crate::error::Error;
use crate::output::plot::com_cop_series;
use crate::output::plot::{DrawError, plot_error, register_font};
use firmware::generated as g;
use firmware::mpc::planner::N_HORIZON;
use firmware::mpc::{Phase, Plan, PlanRequest};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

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
