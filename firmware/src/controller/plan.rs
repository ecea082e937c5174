//! The plan stage (paper Sec. III): the PR-MPC request from the Kalman state and the feet, one or
//! two footsteps ahead, and the plan the references track (its COM spline and footstep).

use super::Controller;
use crate::generated as g;
use crate::mpc::planner::N_HORIZON;
use crate::mpc::{
    AxisState, LipmState, Plan, PlanError, PlanRequest, PlannerFloat, Status, StepMode, StepRegion,
    StepSchedule,
};
use crate::stepping::{COM_KNOTS, ComSpline};
use crate::wbc::math3::V3;
use hal::Side;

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

/// A plan made for the current step, and what it costs: the active plan if the controller
/// commits it ([`Controller::commit_plan`]).
#[derive(Debug, Clone, Copy)]
pub(super) struct Candidate {
    pub plan: ActivePlan,
    /// The QP solved both axes to optimality.
    pub optimal: bool,
    /// Eq. 15's value over both axes, constant terms included ([`Plan::cost`]; +∞ if NaN).
    pub cost: f64,
}

/// What the controller takes from a plan of either lookahead: its status, the next footstep,
/// the COM, COM velocity and COP samples, and its cost per axis.
struct PlanSamples<P> {
    status: Status,
    footstep: [P; 2],
    com_m: [[P; N_HORIZON]; 2],
    com_vel_mps: [[P; N_HORIZON]; 2],
    cop_m: [[P; N_HORIZON]; 2],
    cost: [P; 2],
}

impl<P, const V: usize> From<Plan<P, V>> for PlanSamples<P> {
    fn from(p: Plan<P, V>) -> Self {
        PlanSamples {
            status: p.status,
            footstep: p.footstep_m,
            com_m: p.com_m,
            com_vel_mps: p.com_vel_mps,
            cop_m: p.cop_m,
            cost: p.cost,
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

    /// The cost of the current step's plan (both axes, [`Plan::cost`]) from scratch, if it
    /// solves to optimality; the plan itself is not kept.
    pub(super) fn plan_cost(&mut self, lookahead: u8) -> Option<f64> {
        let req = self.plan_request(0.0, self.machine.swing, self.region);
        let (status, cost) = if lookahead >= 2 {
            self.planner2.plan(&req).map(|p| (p.status, p.cost)).ok()?
        } else {
            self.planner.plan(&req).map(|p| (p.status, p.cost)).ok()?
        };
        (status == Status::Optimal).then(|| cost[0].to_f64() + cost[1].to_f64())
    }

    /// Plans (or replans) the current step, looking `lookahead` footsteps ahead, and makes it
    /// the active plan.
    pub(super) fn plan_step(&mut self, elapsed: f32, lookahead: u8) -> bool {
        let (swing, region) = (self.machine.swing, self.region);
        match self.plan_candidate(elapsed, lookahead, swing, region) {
            Some(c) => {
                self.commit_plan(c);
                true
            }
            None => false,
        }
    }

    /// Makes `c` the active plan.
    pub(super) fn commit_plan(&mut self, c: Candidate) {
        self.telemetry.plans = self.telemetry.plans.saturating_add(1);
        self.telemetry.plan_optimal = c.optimal;
        self.plan = Some(c.plan);
        self.plan_cost = c.cost;
    }

    /// A plan of the current step with `swing` stepping into `region`, `elapsed` seconds into
    /// the step, with its cost; not made the active plan. `None` if the planner refuses the
    /// request or the footstep is not finite.
    ///
    /// Every plan is solved cold, replans included. A warm start from the last plan's active set
    /// ([`crate::mpc::StepPlanner::replan`]) never needs fewer iterations than the optimal set has
    /// rows (each row it re-adds is an iteration, as in a cold solve), and many more when the set
    /// changed: after a discarded cross-over candidate (16 active rows) the next replan took 32
    /// iterations where a cold solve takes 2. The audit's solver benchmark reads the same: warm
    /// worst 169 640 instructions against cold 68 440 (M = 2, M7), medians 23 760 and 25 400.
    pub(super) fn plan_candidate(
        &mut self,
        elapsed: f32,
        lookahead: u8,
        swing: Side,
        region: StepRegion,
    ) -> Option<Candidate> {
        let req = self.plan_request(elapsed, swing, region);
        let kf = &self.kf.axis;
        let res = if lookahead >= 2 {
            self.planner2.plan(&req).map(PlanSamples::from)
        } else {
            self.planner.plan(&req).map(PlanSamples::from)
        };
        let PlanSamples {
            status,
            footstep,
            com_m,
            com_vel_mps,
            cop_m,
            cost,
        } = res.ok()?;
        if !(footstep.iter().all(|v| v.is_finite())) {
            return None;
        }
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
        let total = cost[0].to_f64() + cost[1].to_f64();
        Some(Candidate {
            plan: ActivePlan {
                spline: ComSpline::new(&knots, g::TIMESTEP_S as f32),
                footstep: [footstep[0].to_f64() as f32, footstep[1].to_f64() as f32],
                age_s: 0.0,
                cop,
                lookahead,
            },
            optimal: status == Status::Optimal,
            cost: if total.is_nan() { f64::INFINITY } else { total },
        })
    }

    /// The PR-MPC request of the current step from the Kalman state and the feet, `elapsed`
    /// seconds into it, with `swing` stepping into `region`.
    fn plan_request(&self, elapsed: f32, swing: Side, region: StepRegion) -> PlanRequest<P> {
        let kf = &self.kf.axis;
        let r = |v: f32| P::from_f64(v as f64);
        let axis = |a: usize| AxisState {
            com_m: r(kf[a].x[0]),
            com_vel_mps: r(kf[a].x[1]),
            cop_m: r(kf[a].x[2]),
            force_n: r(kf[a].x[3]),
        };
        let f = &self.base.foot_world;
        // The footstep's reference (eq. 15's p_ref) is the nominal stance beside the stance
        // foot, in its frame: a first step from a nominal stance has it where the swing foot
        // stands, and a closing step is drawn back to a stance of the nominal width.
        let stance = f[swing.other().index()];
        let side = match swing {
            Side::Left => 1.0,
            Side::Right => -1.0,
        };
        let sp = stance.pos + stance.rot * V3::new(0.0, side * g::STANCE_WIDTH_M as f32, 0.0);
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
            region,
            elapsed_s: r(elapsed),
        }
    }
}
