//! Two `sweep fig14` results side by side (`host-sim sweep fig14-compare A B`), e.g. the native
//! and the MuJoCo engine on the same trials: each (direction, push duration, mode)'s 90 % and
//! 50 % levels from both and their difference, and one plot with both sets of curves.

use super::{Curve, DIRECTIONS, MODES};
use crate::error::{Error, Result};
use crate::output::plot::{DrawError, lower_left_legend, plot_error, rate_chart, register_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::Path;

/// One sweep as its `fig14.csv` gives it back.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    /// What the tables and the plot call it (e.g. "native").
    pub label: String,
    /// The impulse grid (N·s), ascending.
    pub impulses: Vec<f64>,
    /// One curve per (mode, direction, duration) in file order.
    pub curves: Vec<Curve>,
}

/// The fields of one CSV line: the first may be quoted (a mode name holds commas).
fn fields(line: &str) -> Vec<String> {
    let (first, rest) = match line.strip_prefix('"') {
        Some(s) => match s.split_once("\",") {
            Some((q, rest)) => (q.to_string(), rest),
            None => (s.trim_end_matches('"').to_string(), ""),
        },
        None => match line.split_once(',') {
            Some((a, rest)) => (a.to_string(), rest),
            None => (line.to_string(), ""),
        },
    };
    std::iter::once(first)
        .chain(rest.split(',').map(str::to_string))
        .collect()
}

impl Sweep {
    /// From the text of a `fig14.csv` ([`super::Fig14::csv`]).
    pub fn from_csv(label: &str, text: &str) -> Result<Sweep> {
        let bad = |why: String| Error::invalid("fig14.csv", why);
        let mut lines = text.lines();
        let header = lines.next().ok_or_else(|| bad("empty".into()))?;
        let want = [
            "mode",
            "direction",
            "duration_s",
            "impulse_ns",
            "recovered",
            "trials",
            "success_rate",
        ];
        if fields(header) != want {
            return Err(bad(format!(
                "header `{header}`, expected {}",
                want.join(",")
            )));
        }
        let mut impulses: Vec<f64> = Vec::new();
        let mut curves: Vec<Curve> = Vec::new();
        for (k, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
            let f = fields(line);
            let row = |why: &str| bad(format!("line {}: {why}: `{line}`", k + 2));
            if f.len() != want.len() {
                return Err(row("7 fields expected"));
            }
            let mode = MODES
                .iter()
                .find(|m| m.name == f[0])
                .ok_or_else(|| row("unknown mode"))?;
            let direction = DIRECTIONS
                .iter()
                .find(|d| d.0 == f[1])
                .ok_or_else(|| row("unknown direction"))?
                .0;
            let num = |s: &str| s.parse::<f64>().map_err(|_| row("not a number"));
            let count = |s: &str| s.parse::<usize>().map_err(|_| row("not a count"));
            let (duration_s, impulse) = (num(&f[2])?, num(&f[3])?);
            let (recovered, trials) = (count(&f[4])?, count(&f[5])?);
            let i = match impulses.iter().position(|v| *v == impulse) {
                Some(i) => i,
                None => {
                    impulses.push(impulse);
                    impulses.len() - 1
                }
            };
            let at = curves.iter().position(|c| {
                c.mode.name == mode.name && c.direction == direction && c.duration_s == duration_s
            });
            let c = match at {
                Some(c) => &mut curves[c],
                None => {
                    curves.push(Curve {
                        mode: *mode,
                        direction,
                        duration_s,
                        recovered: Vec::new(),
                        trials,
                    });
                    curves.last_mut().expect("just pushed")
                }
            };
            if c.recovered.len() != i || c.trials != trials {
                return Err(row("impulses out of grid order or trials changing"));
            }
            c.recovered.push(recovered);
        }
        if impulses.windows(2).any(|w| w[1] <= w[0]) {
            return Err(bad("impulses not ascending".into()));
        }
        if curves.iter().any(|c| c.recovered.len() != impulses.len()) {
            return Err(bad("a curve misses impulses of the grid".into()));
        }
        Ok(Sweep {
            label: label.to_string(),
            impulses,
            curves,
        })
    }

    /// The curve of (mode, direction, duration).
    pub fn curve(&self, mode: &str, direction: &str, duration_s: f64) -> Option<&Curve> {
        self.curves
            .iter()
            .find(|c| c.mode.name == mode && c.direction == direction && c.duration_s == duration_s)
    }

    /// (90 %, 50 %) levels of a curve, N·s (None: below the grid's first impulse).
    pub fn levels(&self, c: &Curve) -> (Option<f64>, Option<f64>) {
        (
            c.threshold(&self.impulses, 0.9),
            c.threshold(&self.impulses, 0.5),
        )
    }
}

/// One row of the comparison: the levels of the same (direction, duration, mode) in both.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Direction name.
    pub direction: &'static str,
    /// Push duration (s).
    pub duration_s: f64,
    /// Mode name.
    pub mode: &'static str,
    /// (90 %, 50 %) levels in the first sweep.
    pub a: (Option<f64>, Option<f64>),
    /// (90 %, 50 %) levels in the second.
    pub b: (Option<f64>, Option<f64>),
}

/// The rows of every curve both sweeps have, by direction, duration and mode. An error if they share
/// none or their impulse grids differ.
pub fn rows(a: &Sweep, b: &Sweep) -> Result<Vec<Row>> {
    if a.impulses != b.impulses {
        return Err(Error::invalid(
            "fig14-compare",
            format!(
                "the impulse grids differ: {:?} and {:?}",
                a.impulses, b.impulses
            ),
        ));
    }
    let rows: Vec<Row> = a
        .curves
        .iter()
        .filter_map(|ca| {
            let cb = b.curve(ca.mode.name, ca.direction, ca.duration_s)?;
            Some(Row {
                direction: ca.direction,
                duration_s: ca.duration_s,
                mode: ca.mode.name,
                a: a.levels(ca),
                b: b.levels(cb),
            })
        })
        .collect();
    if rows.is_empty() {
        return Err(Error::invalid("fig14-compare", "the sweeps share no curve"));
    }
    // Grouped by direction (in the sweep's order of directions), then duration, then mode.
    let mut rows = rows;
    let rank = |r: &Row| {
        (
            DIRECTIONS.iter().position(|d| d.0 == r.direction),
            MODES.iter().position(|m| m.name == r.mode),
        )
    };
    rows.sort_by(|x, y| {
        (rank(x).0, x.duration_s, rank(x).1)
            .partial_cmp(&(rank(y).0, y.duration_s, rank(y).1))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    Ok(rows)
}

/// The comparison table (markdown), grouped by direction.
pub fn markdown(a: &Sweep, b: &Sweep, rows: &[Row]) -> String {
    let lo = a.impulses.first().copied().unwrap_or(0.0);
    let fmt = |v: Option<f64>| v.map_or(format!("< {lo:.0}"), |x| format!("{x:.0}"));
    let diff = |x: Option<f64>, y: Option<f64>| match (x, y) {
        (Some(x), Some(y)) => format!("{:+.0}", y - x),
        _ => "—".into(),
    };
    let (la, lb) = (&a.label, &b.label);
    let mut s = format!(
        "| direction | push (s) | mode | {la} ≥ 90 % | {la} ≥ 50 % | {lb} ≥ 90 % | {lb} ≥ 50 % | 50 %: {lb} − {la} |\n|---|---|---|---|---|---|---|---|\n"
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {:.2} | {} | {} | {} | {} | {} | {} |\n",
            r.direction,
            r.duration_s,
            r.mode,
            fmt(r.a.0),
            fmt(r.a.1),
            fmt(r.b.0),
            fmt(r.b.1),
            diff(r.a.1, r.b.1)
        ));
    }
    s.push_str(&format!(
        "\nLevels in N·s: the last impulse before the first whose success rate falls below the level; \"{}\" ends the grid.\n",
        a.impulses.last().copied().unwrap_or(0.0)
    ));
    s
}

/// Writes `fig14_compare.png` and `.svg` into `dir`: per (direction, duration) panel the first
/// sweep's curves solid, the second's dashed, one colour per mode.
pub fn write_plots(dir: &Path, a: &Sweep, b: &Sweep, rows: &[Row]) -> Result<()> {
    register_font();
    let mut cells: Vec<(&'static str, f64)> = Vec::new();
    for r in rows {
        if !cells.contains(&(r.direction, r.duration_s)) {
            cells.push((r.direction, r.duration_s));
        }
    }
    let grid = (cells.len().div_ceil(2), cells.len().min(2));
    let size = (700 * grid.1 as u32, 360 * grid.0 as u32);
    let png = dir.join("fig14_compare.png");
    draw(
        BitMapBackend::new(&png, size).into_drawing_area(),
        a,
        b,
        rows,
        &cells,
        grid,
    )
    .map_err(plot_error(&png))?;
    let svg = dir.join("fig14_compare.svg");
    draw(
        SVGBackend::new(&svg, size).into_drawing_area(),
        a,
        b,
        rows,
        &cells,
        grid,
    )
    .map_err(plot_error(&svg))
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    a: &Sweep,
    b: &Sweep,
    rows: &[Row],
    cells: &[(&'static str, f64)],
    grid: (usize, usize),
) -> std::result::Result<(), DrawError> {
    root.fill(&WHITE)?;
    let colors = super::plot::MODE_COLORS;
    let lo = a.impulses.first().copied().unwrap_or(0.0);
    let hi = a.impulses.last().copied().unwrap_or(1.0).max(lo + 1.0);
    let panels = root.split_evenly(grid);
    for (&(dir, duration), panel) in cells.iter().zip(panels.iter()) {
        let mut chart = rate_chart(
            panel,
            &format!(
                "{dir}, {duration:.2} s: {} solid, {} dashed",
                a.label, b.label
            ),
            lo..hi,
            "impulse [N·s]",
            "success rate",
        )?;
        let modes = rows
            .iter()
            .filter(|r| r.direction == dir && r.duration_s == duration);
        for r in modes {
            // A mode's colour is its index in MODES, as in `sweep fig14`'s own plot.
            let k = MODES.iter().position(|m| m.name == r.mode).unwrap_or(0);
            let color = colors[k % colors.len()];
            for (sweep, dashed) in [(a, false), (b, true)] {
                let Some(c) = sweep.curve(r.mode, dir, duration) else {
                    continue;
                };
                let pts: Vec<(f64, f64)> = sweep.impulses.iter().copied().zip(c.rates()).collect();
                if dashed {
                    chart.draw_series(DashedLineSeries::new(
                        pts.clone(),
                        6,
                        4,
                        color.stroke_width(2),
                    ))?;
                    chart.draw_series(
                        pts.into_iter()
                            .map(|p| TriangleMarker::new(p, 4, color.filled())),
                    )?;
                } else {
                    chart
                        .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                        .label(r.mode)
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                        });
                    chart
                        .draw_series(pts.into_iter().map(|p| Circle::new(p, 3, color.filled())))?;
                }
            }
        }
        lower_left_legend(&mut chart)?;
    }
    root.present().map_err(DrawError::from)
}
