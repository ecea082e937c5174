//! The paper's Fig. 12 and Fig. 2 measured: `host-sim sweep fig12` maps the step distance over
//! initial forward COM velocity × constant external force, as the planner chooses it and as the
//! closed loop executes it; `host-sim sweep phase-plane` draws the LIPM's analytic no-step region
//! in the (COM offset, COM velocity) plane with closed-loop no-step outcomes on it.
//!
//! Planned: the controller's own decision on the LIPM state (c, ċ, c_p, f) = (0, v₀, 0, f) with the
//! feet side by side — no step while the capture point with the fading force's offset is inside
//! the enlarged support box (the step trigger), else the PR-MPC footstep; the jump between the two
//! is the paper's. Executed: the closed loop given v₀ by a 0.05 s push at the pelvis (impulse
//! m·v₀) and the force f held from the same instant to the end of the run, one step allowed; the
//! distance the stepping foot moved forward (0 without a step).

pub mod plot;

use crate::error::Error;
use crate::harness::closed_loop::{ClosedLoop, PushSpec};
use crate::harness::push::{ControllerArgs, PlantArgs, Push, PushArgs, run_push};
use crate::plant::config::PlantConfig;
use crate::plant::dynamics::PRIMUS_URDF;
use firmware::controller::Tuning;
use firmware::generated as g;
use firmware::mpc::planner::force_offset_m;
use firmware::mpc::{AxisState, LipmState, PlanRequest, StepMode, StepPlanner, StepRegion};
use firmware::stepping::StepPhase;
use hal::Side;

/// The Fig. 12 grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig12Spec {
    /// Initial forward COM velocities (m/s), ascending.
    pub velocities: Vec<f64>,
    /// Constant forward forces (N), ascending.
    pub forces: Vec<f64>,
    /// Worker threads for the closed-loop runs.
    pub threads: usize,
}

impl Default for Fig12Spec {
    fn default() -> Self {
        Fig12Spec {
            velocities: (0..=16).map(|k| 0.05 * k as f64).collect(),
            forces: (0..=6).map(|k| 10.0 * k as f64).collect(),
            threads: std::thread::available_parallelism().map_or(2, |n| n.get()),
        }
    }
}

/// Step distances (m) per (force, velocity): `planned[i][j]` for `forces[i]`, `velocities[j]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Fig12 {
    /// The grid.
    pub spec: Fig12Spec,
    /// The planner's step distance (0 where the trigger keeps standing).
    pub planned: Vec<Vec<f64>>,
    /// The closed loop's step distance (0 without a step).
    pub executed: Vec<Vec<f64>>,
    /// The closed loop recovered (stands at the end under the force).
    pub recovered: Vec<Vec<bool>>,
}

/// Where the stance and swing feet are in the planned map (side by side, the left foot steps).
const FEET: ([f64; 2], [f64; 2]) = (
    [0.0, 0.5 * g::STANCE_WIDTH_M],
    [0.0, -0.5 * g::STANCE_WIDTH_M],
);

/// The controller's step decision on the LIPM state (0, v₀, 0, f) with the feet side by side: 0 if
/// the trigger's capture point c + ċ/ω + b(f) stays inside the support box enlarged by the
/// trigger margin, else the planned footstep's forward distance.
pub fn planned_distance(v0: f64, force: f64) -> f64 {
    let omega = g::OMEGA_SQ.sqrt();
    let xi = v0 / omega + force_offset_m(force);
    let reach = g::COP_HALF_LENGTH_M + g::TRIGGER_MARGIN_X_M;
    if xi.abs() <= reach {
        return 0.0;
    }
    let axis = |v: f64, f: f64| AxisState {
        com_m: 0.0,
        com_vel_mps: v,
        cop_m: 0.0,
        force_n: f,
    };
    let (left, right) = FEET;
    let req = PlanRequest {
        state: LipmState {
            x: axis(v0, force),
            y: axis(0.0, 0.0),
        },
        left_foot_m: left,
        right_foot_m: right,
        swing: Side::Left,
        step_ref_m: left,
        mode: StepMode::Step,
        region: StepRegion::Side,
        elapsed_s: 0.0,
    };
    StepPlanner::<f64>::new()
        .plan(&req)
        .map_or(f64::NAN, |p| p.footstep_m[0] - left[0])
}

/// One closed-loop run of the grid: (step distance, recovered).
pub fn executed_distance(v0: f64, force: f64) -> Result<(f64, bool), Error> {
    let start = 1.0;
    let mut pushes = Vec::new();
    if v0 > 0.0 {
        pushes.push(PushSpec::from(Push {
            impulse_ns: g::MASS_KG * v0,
            start_s: start,
            duration_s: 0.05,
            ..Push::default()
        }));
    }
    let after = 5.0;
    if force > 0.0 {
        pushes.push(PushSpec::from(Push {
            impulse_ns: force * after,
            start_s: start,
            duration_s: after,
            ..Push::default()
        }));
    }
    let cfg = PlantConfig::checked_in()?;
    let tuning = Tuning {
        max_steps: 1,
        ..Tuning::default()
    };
    let scale = PlantArgs::default().mass_scale;
    let mut cl = ClosedLoop::new(PRIMUS_URDF, &cfg, tuning, scale, &pushes)?;
    cl.run(start + after)?;
    let o = cl.outcome();
    let first = cl
        .log
        .first()
        .ok_or_else(|| Error::invalid("fig12 run", "empty log"))?;
    // Where the feet are once the step has landed (the end of its TOUCH phase), not at the end of
    // the run: a robot that falls afterwards drags its feet.
    let landed = cl
        .log
        .iter()
        .skip_while(|s| s.telemetry.phase != StepPhase::Touch)
        .find(|s| s.telemetry.phase != StepPhase::Touch);
    let distance = landed.map_or(0.0, |s| {
        (0..2)
            .map(|f| s.feet[f][0] - first.feet[f][0])
            .fold(0.0f64, |m, d| if d.abs() > m.abs() { d } else { m })
    });
    Ok((distance, o.recovered))
}

/// Runs the grid: the planned map directly, the executed one on `spec.threads` threads
/// (`progress` after each run with (done, total)).
pub fn run(spec: &Fig12Spec, progress: &(dyn Fn(usize, usize) + Sync)) -> Fig12 {
    let (nf, nv) = (spec.forces.len(), spec.velocities.len());
    let planned = spec
        .forces
        .iter()
        .map(|f| {
            spec.velocities
                .iter()
                .map(|v| planned_distance(*v, *f))
                .collect()
        })
        .collect();
    let cells = crate::harness::sweep::parallel_map(nf * nv, spec.threads, progress, &|job| {
        executed_distance(spec.velocities[job % nv], spec.forces[job / nv])
            .unwrap_or((f64::NAN, false))
    });
    let row = |i: usize| &cells[i * nv..(i + 1) * nv];
    Fig12 {
        spec: spec.clone(),
        planned,
        executed: (0..nf)
            .map(|i| row(i).iter().map(|c| c.0).collect())
            .collect(),
        recovered: (0..nf)
            .map(|i| row(i).iter().map(|c| c.1).collect())
            .collect(),
    }
}

impl Fig12 {
    /// Both maps as CSV: force, velocity, planned, executed, recovered.
    pub fn csv(&self) -> String {
        let spec = &self.spec;
        crate::output::table::csv(spec.forces.iter().enumerate().flat_map(|(i, f)| {
            spec.velocities.iter().enumerate().map(move |(j, v)| {
                vec![
                    ("force_n", f.to_string()),
                    ("velocity_mps", v.to_string()),
                    ("planned_step_m", format!("{:.4}", self.planned[i][j])),
                    ("executed_step_m", format!("{:.4}", self.executed[i][j])),
                    ("executed_recovered", self.recovered[i][j].to_string()),
                ]
            })
        }))
    }

    /// The two maps as markdown tables (rows: force; columns: velocity; cells: step in cm,
    /// executed ones marked ✗ where the robot did not recover).
    pub fn markdown(&self) -> String {
        let head = |title: &str| {
            let mut h = format!("{title}\n\n| force (N) \\ v₀ (m/s) |");
            for v in &self.spec.velocities {
                h.push_str(&format!(" {v:.2} |"));
            }
            h.push_str("\n|---|");
            h.push_str(&"---|".repeat(self.spec.velocities.len()));
            h.push('\n');
            h
        };
        let mut s = head("Planned step distance (cm; 0 = the trigger keeps standing):");
        for (i, f) in self.spec.forces.iter().enumerate() {
            s.push_str(&format!("| {f:.0} |"));
            for d in &self.planned[i] {
                s.push_str(&format!(" {:.0} |", 100.0 * d));
            }
            s.push('\n');
        }
        s.push('\n');
        s.push_str(&head(
            "Executed step distance (cm; one step allowed; ✗ = did not recover):",
        ));
        for (i, f) in self.spec.forces.iter().enumerate() {
            s.push_str(&format!("| {f:.0} |"));
            for (d, ok) in self.executed[i].iter().zip(&self.recovered[i]) {
                s.push_str(&format!(
                    " {:.0}{} |",
                    100.0 * d,
                    if *ok { "" } else { " ✗" }
                ));
            }
            s.push('\n');
        }
        s
    }
}

/// One closed-loop no-step run for the phase plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PhasePoint {
    /// Push impulse (N·s).
    pub impulse_ns: f64,
    /// Push length (s).
    pub duration_s: f64,
    /// COM forward offset from the feet's centre at the end of the push (m).
    pub com_m: f64,
    /// COM forward velocity at the end of the push (m/s).
    pub com_vel_mps: f64,
    /// Recovered without a step.
    pub recovered: bool,
}

/// The phase-plane runs: forward no-step pushes over `impulses` × `durations`; the true COM state
/// when each push ends, and the outcome.
pub fn phase_plane(
    impulses: &[f64],
    durations: &[f64],
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<PhasePoint> {
    let jobs: Vec<(f64, f64)> = durations
        .iter()
        .flat_map(|d| impulses.iter().map(move |i| (*i, *d)))
        .collect();
    crate::harness::sweep::parallel_map(jobs.len(), threads, progress, &|k| {
        let (impulse, duration) = jobs[k];
        let a = PushArgs {
            controller: ControllerArgs {
                max_steps: 0,
                ..ControllerArgs::default()
            },
            ..PushArgs::with_push(Push {
                duration_s: duration,
                ..Push::forward(impulse)
            })
        };
        run_push(&a).ok().and_then(|(cl, o)| {
            let end = a.push().start_s + duration;
            let s = cl.log.iter().find(|s| s.t >= end)?;
            let first = cl.log.first()?;
            let mid = 0.5 * (first.feet[0][0] + first.feet[1][0]);
            Some(PhasePoint {
                impulse_ns: impulse,
                duration_s: duration,
                com_m: s.com[0] - mid,
                com_vel_mps: s.com_vel[0],
                recovered: o.recovered && o.steps == 0,
            })
        })
    })
    .into_iter()
    .flatten()
    .collect()
}

/// The LIPM's no-step region with the COP anywhere on the real foot (half-length r): the capture
/// point c + ċ/ω within ±r, i.e. |ċ + ω c| ≤ ωr. Returns ω and r.
pub fn no_step_region() -> (f64, f64) {
    (g::OMEGA_SQ.sqrt(), 0.5 * g::FOOT_LENGTH_M)
}
