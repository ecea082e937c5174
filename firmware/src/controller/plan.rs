//! The plan stage (paper Sec. III): the PR-MPC request from the Kalman state and the feet, one or
//! two footsteps ahead, and the plan the references track (its COM spline and footstep).

use super::Controller;
use crate::generated as g;
use crate::mpc::planner::N_HORIZON;
use crate::mpc::{
    AxisState, LipmState, Plan, PlanError, PlanRequest, PlannerFloat, Status, StepMode,
    StepSchedule,
};
use crate::stepping::{COM_KNOTS, ComSpline};

/// The plan being executed (f32 copy for the references).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ActivePlan {
    pub spline: ComSpline,
    pub footstep: [f32; 2],
    /// Time since the spline's first knot (s), advanced every balance tick.
    pub age_s: f32,
    /// Planned COP per sample (for plots).
    pub cop: [[f32; N_HORIZON]; 2],
    /// Footsteps looked ahead (1 or 2); replans of this step keep it.
    pub lookahead: u8,
}

/// What the controller takes from a plan of either lookahead: its status, the next footstep
/// and the COM, COM velocity and COP samples.
struct PlanSamples<P> {
    status: Status,
    footstep: [P; 2],
    com_m: [[P; N_HORIZON]; 2],
    com_vel_mps: [[P; N_HORIZON]; 2],
    cop_m: [[P; N_HORIZON]; 2],
}

impl<P, const V: usize> From<Plan<P, V>> for PlanSamples<P> {
    fn from(p: Plan<P, V>) -> Self {
        PlanSamples {
            status: p.status,
            footstep: p.footstep_m,
            com_m: p.com_m,
            com_vel_mps: p.com_vel_mps,
            cop_m: p.cop_m,
        }
    }
}

impl<P: PlannerFloat> Controller<P> {
    /// Uses `s` for the next plans (both lookaheads) and the state machine's clock.
    pub(super) fn set_schedule(&mut self, s: StepSchedule) -> Result<(), PlanError> {
        self.planner.set_schedule(s)?;
        self.planner2.set_schedule(s)?;
        self.machine.timing.liftoff_s = s.liftoff_s as f32;
        self.machine.timing.touchdown_s = s.touchdown_s as f32;
        Ok(())
    }

    /// The objective of the current step's plan (both axes) from scratch, if it solves to
    /// optimality; the plan itself is not kept.
    pub(super) fn plan_cost(&mut self, lookahead: u8) -> Option<f64> {
        let req = self.plan_request(0.0);
        let (status, obj) = if lookahead >= 2 {
            self.planner2
                .plan(&req)
                .map(|p| (p.status, p.objective))
                .ok()?
        } else {
            self.planner
                .plan(&req)
                .map(|p| (p.status, p.objective))
                .ok()?
        };
        (status == Status::Optimal).then(|| obj[0].to_f64() + obj[1].to_f64())
    }

    /// Plans (or replans, warm-started) the current step, looking `lookahead` footsteps ahead.
    pub(super) fn plan_step(&mut self, elapsed: f32, replan: bool, lookahead: u8) -> bool {
        let req = self.plan_request(elapsed);
        let kf = &self.kf.axis;
        let res = match (lookahead >= 2, replan) {
            (false, false) => self.planner.plan(&req).map(PlanSamples::from),
            (false, true) => self.planner.replan(&req).map(PlanSamples::from),
            (true, false) => self.planner2.plan(&req).map(PlanSamples::from),
            (true, true) => self.planner2.replan(&req).map(PlanSamples::from),
        };
        let Ok(PlanSamples {
            status,
            footstep,
            com_m,
            com_vel_mps,
            cop_m,
        }) = res
        else {
            return false;
        };
        if !(footstep.iter().all(|v| v.is_finite())) {
            return false;
        }
        self.telemetry.plans = self.telemetry.plans.saturating_add(1);
        self.telemetry.plan_optimal = status == Status::Optimal;
        let (w2, m) = (g::OMEGA_SQ, g::MASS_KG);
        let mut knots = [[[0.0f32; 3]; COM_KNOTS]; 2];
        for a in 0..2 {
            let s = &kf[a].x;
            let acc0 = w2 * (s[0] - s[2]) as f64 + s[3] as f64 / m;
            knots[a][0] = [s[0], s[1], acc0 as f32];
            for k in 0..N_HORIZON {
                let (c, cp) = (com_m[a][k].to_f64(), cop_m[a][k].to_f64());
                let acc = w2 * (c - cp) + s[3] as f64 / m;
                knots[a][k + 1] = [c as f32, com_vel_mps[a][k].to_f64() as f32, acc as f32];
            }
        }
        let mut cop = [[0.0f32; N_HORIZON]; 2];
        for a in 0..2 {
            for k in 0..N_HORIZON {
                cop[a][k] = cop_m[a][k].to_f64() as f32;
            }
        }
        self.plan = Some(ActivePlan {
            spline: ComSpline::new(&knots, g::TIMESTEP_S as f32),
            footstep: [footstep[0].to_f64() as f32, footstep[1].to_f64() as f32],
            age_s: 0.0,
            cop,
            lookahead,
        });
        true
    }

    /// The PR-MPC request of the current step from the Kalman state and the feet, `elapsed`
    /// seconds into it.
    fn plan_request(&self, elapsed: f32) -> PlanRequest<P> {
        let kf = &self.kf.axis;
        let r = |v: f32| P::from_f64(v as f64);
        let axis = |a: usize| AxisState {
            com_m: r(kf[a].x[0]),
            com_vel_mps: r(kf[a].x[1]),
            cop_m: r(kf[a].x[2]),
            force_n: r(kf[a].x[3]),
        };
        let f = &self.base.foot_world;
        let swing = self.machine.swing;
        let sp = f[swing.index()].pos;
        PlanRequest {
            state: LipmState {
                x: axis(0),
                y: axis(1),
            },
            left_foot_m: [r(f[0].pos[0]), r(f[0].pos[1])],
            right_foot_m: [r(f[1].pos[0]), r(f[1].pos[1])],
            swing,
            step_ref_m: [r(sp[0]), r(sp[1])],
            mode: StepMode::Step,
            elapsed_s: r(elapsed),
        }
    }
}
