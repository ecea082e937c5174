//! Closed-loop pushes on the simulated robot: one push with its outputs (`host-sim push`,
//! `host-sim demo`) and the max-recoverable-impulse sweep (`host-sim sweep max-impulse`).

use crate::closed_loop::{ClosedLoop, Outcome, PushSpec};
use crate::config::PlantConfig;
use crate::dynamics::PRIMUS_URDF;
use firmware::controller::Tuning;
use std::path::Path;

/// One closed-loop push.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushArgs {
    /// Impulse (N·s), applied as a constant force at the pelvis over `duration_s`.
    pub impulse_ns: f64,
    /// Direction (deg): 0 = from behind (forward), 90 = toward the robot's left, 180 = backward,
    /// −90 = toward its right.
    pub heading_deg: f64,
    /// Push length (s).
    pub duration_s: f64,
    /// Push start (s).
    pub start_s: f64,
    /// Simulated time after the push starts (s).
    pub after_s: f64,
    /// Steps allowed (0 = no-step mode).
    pub max_steps: u32,
    /// Replan every this many balance ticks during the weight shift (0 = only at the push).
    pub replan_every_ticks: u32,
    /// Plant masses relative to the controller's model.
    pub plant_mass_scale: f64,
}

impl Default for PushArgs {
    fn default() -> Self {
        PushArgs {
            impulse_ns: 23.0,
            heading_deg: 0.0,
            duration_s: 0.1,
            start_s: 1.0,
            after_s: 5.0,
            max_steps: u32::MAX,
            replan_every_ticks: Tuning::default().replan_every_ticks,
            plant_mass_scale: 1.03,
        }
    }
}

/// Runs one push; errors name the invalid argument.
pub fn run_push(a: &PushArgs) -> Result<(ClosedLoop, Outcome), String> {
    let (mut cl, seconds) = setup_push(a)?;
    cl.run(seconds)?;
    let o = cl.outcome();
    Ok((cl, o))
}

/// The closed loop of one push, not yet run, and the seconds to run it for.
pub fn setup_push(a: &PushArgs) -> Result<(ClosedLoop, f64), String> {
    for (name, v, ok) in [
        ("impulse", a.impulse_ns, a.impulse_ns >= 0.0),
        ("duration", a.duration_s, a.duration_s > 0.0),
        ("start", a.start_s, a.start_s >= 0.0),
        ("after", a.after_s, a.after_s > 0.0),
        (
            "plant-mass-scale",
            a.plant_mass_scale,
            a.plant_mass_scale > 0.0,
        ),
        ("heading", a.heading_deg, true),
    ] {
        if !v.is_finite() || !ok {
            return Err(format!("--{name} {v} is out of range"));
        }
    }
    let cfg = PlantConfig::checked_in()?;
    let tuning = Tuning {
        max_steps: a.max_steps,
        replan_every_ticks: a.replan_every_ticks,
        ..Tuning::default()
    };
    let pushes = if a.impulse_ns > 0.0 {
        vec![PushSpec::at_pelvis(
            a.impulse_ns,
            a.heading_deg.to_radians(),
            a.start_s,
            a.duration_s,
        )]
    } else {
        Vec::new()
    };
    let cl = ClosedLoop::new(PRIMUS_URDF, &cfg, tuning, a.plant_mass_scale, &pushes)?;
    Ok((cl, a.start_s + a.after_s))
}

/// Writes `run.csv`, `com_cop.{png,svg}`, `topdown.{png,svg}` and `animation.html` into `dir`.
pub fn write_outputs(cl: &ClosedLoop, dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let log = cl.to_log();
    std::fs::write(dir.join("run.csv"), log.csv())
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    crate::plot::write_run_plots(dir, &log)?;
    std::fs::write(dir.join("animation.html"), crate::animation::html(&log))
        .map_err(|e| format!("{}: {e}", dir.display()))?;
    Ok(())
}

/// A one-line description of an outcome.
pub fn describe(a: &PushArgs, o: &Outcome) -> String {
    format!(
        "{:.1} N·s at {:.0}° over {:.2} s: {} — {} step(s), {} plan(s), lowest pelvis {:.0} % of start, final COM speed {:.3} m/s, COM moved {:.3} m",
        a.impulse_ns,
        a.heading_deg,
        a.duration_s,
        if o.recovered {
            "RECOVERED"
        } else {
            "FELL / NOT AT REST"
        },
        o.steps,
        o.plans,
        100.0 * o.min_pelvis_fraction,
        o.end_com_speed,
        o.com_travel
    )
}

/// One row of the max-impulse table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepRow {
    /// Direction name.
    pub direction: &'static str,
    /// Heading (deg).
    pub heading_deg: f64,
    /// Steps allowed (0 or 1).
    pub max_steps: u32,
    /// Largest impulse recovered (N·s).
    pub max_recovered_ns: f64,
    /// Smallest impulse not recovered (N·s).
    pub min_failed_ns: f64,
}

fn recovered(a: &PushArgs) -> bool {
    match run_push(a) {
        Ok((_, o)) => o.recovered && o.steps <= a.max_steps,
        Err(_) => false,
    }
}

/// One sweep case: direction name, heading (deg), steps allowed.
type Case = (&'static str, f64, u32);

/// Bisects the 0.1 s push impulse for no-step and one-step modes in four directions, on two
/// threads. Assumes recovery is monotone in the impulse between `lo` (recovered) and `hi`.
pub fn sweep_max_impulse(iterations: usize) -> Vec<SweepRow> {
    let cases: Vec<Case> = [
        ("forward", 0.0),
        ("backward", 180.0),
        ("sideways (right)", -90.0),
    ]
    .iter()
    .flat_map(|&(n, h)| [(n, h, 0u32), (n, h, 1u32)])
    .collect();
    let bisect = |heading: f64, steps: u32| {
        let base = PushArgs {
            heading_deg: heading,
            max_steps: steps,
            ..PushArgs::default()
        };
        let (mut lo, mut hi) = (0.0f64, 80.0f64);
        for _ in 0..iterations {
            let mid = 0.5 * (lo + hi);
            if recovered(&PushArgs {
                impulse_ns: mid,
                ..base
            }) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        (lo, hi)
    };
    let mut rows = vec![None; cases.len()];
    std::thread::scope(|s| {
        let chunks: Vec<Vec<(usize, Case)>> = [0, 1]
            .map(|k| {
                cases
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(i, _)| i % 2 == k)
                    .collect()
            })
            .to_vec();
        let handles: Vec<_> = chunks
            .into_iter()
            .map(|chunk| {
                s.spawn(move || {
                    chunk
                        .into_iter()
                        .map(|(i, (n, h, st))| {
                            let (lo, hi) = bisect(h, st);
                            (
                                i,
                                SweepRow {
                                    direction: n,
                                    heading_deg: h,
                                    max_steps: st,
                                    max_recovered_ns: lo,
                                    min_failed_ns: hi,
                                },
                            )
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            if let Ok(v) = h.join() {
                for (i, r) in v {
                    rows[i] = Some(r);
                }
            }
        }
    });
    rows.into_iter().flatten().collect()
}

/// The sweep as a Markdown table beside the paper's figures.
pub fn sweep_markdown(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "| direction | mode | max recovered (N·s) | first failure (N·s) | paper, simulation | paper, robot |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let (mode, sim, robot) = if r.max_steps == 0 {
            ("no step", "18", "22")
        } else {
            ("1 step", "21", "23")
        };
        let (sim, robot) = if r.direction == "forward" {
            (sim, robot)
        } else {
            ("—", "—")
        };
        s.push_str(&format!(
            "| {} | {} | {:.1} | {:.1} | {} | {} |\n",
            r.direction, mode, r.max_recovered_ns, r.min_failed_ns, sim, robot
        ));
    }
    s.push_str(
        "\n0.1 s constant-force pushes at the pelvis; plant 3 % heavier than the controller's model, default sensor noise and delays; \"recovered\": pelvis above 80 % of its start height and COM slower than 5 cm/s 5 s after the push, with at most the mode's steps. The paper's numbers are for forward pushes from behind.\n",
    );
    s
}
