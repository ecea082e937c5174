//! Building a PR-MPC request from command-line style inputs, and checking them.

pub mod plot;

use firmware::generated as g;
use firmware::mpc::{
    AxisState, LipmState, Plan, PlanError, PlanRequest, StepMode, StepPlanner, StepRegion,
};
use hal::Side;
use std::fmt;

/// What a user gives `host-sim plan`.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanArgs {
    /// Initial COM velocity (x, y) (m/s).
    pub vel_mps: [f64; 2],
    /// Constant external force (x, y) (N).
    pub force_n: [f64; 2],
    /// Initial COM offset from the midpoint of the feet (x, y) (m).
    pub com_m: [f64; 2],
    /// Initial COP (x, y) (m); `None` = under the COM.
    pub cop_m: Option<[f64; 2]>,
    /// Swing foot; `None` = chosen from the lateral push direction (left if none).
    pub swing: Option<Side>,
    /// Lateral distance between the feet (m).
    pub stance_width_m: f64,
    /// Time already elapsed in the step (s).
    pub elapsed_s: f64,
    /// Plan without a step.
    pub no_step: bool,
}

impl Default for PlanArgs {
    fn default() -> Self {
        PlanArgs {
            vel_mps: [0.0, 0.0],
            force_n: [0.0, 0.0],
            com_m: [0.0, 0.0],
            cop_m: None,
            swing: None,
            stance_width_m: g::STANCE_WIDTH_M,
            elapsed_s: 0.0,
            no_step: false,
        }
    }
}

/// An argument that cannot be planned on, naming it.
#[derive(Debug, Clone, PartialEq)]
pub struct ArgError {
    /// The command-line flag.
    pub arg: &'static str,
    /// What is wrong.
    pub why: String,
}

impl fmt::Display for ArgError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "invalid value for {}: {}", self.arg, self.why)
    }
}

impl std::error::Error for ArgError {}

fn finite(arg: &'static str, v: f64) -> Result<(), ArgError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ArgError {
            arg,
            why: format!("must be a finite number, got {v}"),
        })
    }
}

impl PlanArgs {
    /// Validates the arguments and builds the firmware request.
    pub fn request(&self) -> Result<PlanRequest<f64>, ArgError> {
        finite("--vx", self.vel_mps[0])?;
        finite("--vy", self.vel_mps[1])?;
        finite("--fx", self.force_n[0])?;
        finite("--fy", self.force_n[1])?;
        finite("--com-x", self.com_m[0])?;
        finite("--com-y", self.com_m[1])?;
        if let Some(c) = self.cop_m {
            finite("--cop-x", c[0])?;
            finite("--cop-y", c[1])?;
        }
        finite("--elapsed", self.elapsed_s)?;
        finite("--stance-width", self.stance_width_m)?;
        if self.vel_mps.iter().any(|v| v.abs() > 5.0) {
            return Err(ArgError {
                arg: "--vx/--vy",
                why: "COM speeds above 5 m/s are outside the LIPM's use".into(),
            });
        }
        if self.force_n.iter().any(|v| v.abs() > 2000.0) {
            return Err(ArgError {
                arg: "--fx/--fy",
                why: "forces above 2000 N are outside the LIPM's use".into(),
            });
        }
        if !(self.stance_width_m > 0.0 && self.stance_width_m <= g::MAX_STEP_WIDTH_M) {
            return Err(ArgError {
                arg: "--stance-width",
                why: format!(
                    "must be in (0, {}] m, got {}",
                    g::MAX_STEP_WIDTH_M,
                    self.stance_width_m
                ),
            });
        }
        let touch = firmware::mpc::planner::StepSchedule::CONFIGURED.touchdown_s;
        if !(0.0..=touch).contains(&self.elapsed_s) {
            return Err(ArgError {
                arg: "--elapsed",
                why: format!(
                    "must be in [0, {touch}] s (touchdown), got {}",
                    self.elapsed_s
                ),
            });
        }
        let half = 0.5 * self.stance_width_m;
        let left = [0.0, half];
        let right = [0.0, -half];
        let swing = self
            .swing
            .unwrap_or(if self.vel_mps[1] + self.force_n[1] / 100.0 < 0.0 {
                Side::Right
            } else {
                Side::Left
            });
        let swing_pos = match swing {
            Side::Left => left,
            Side::Right => right,
        };
        let cop = self.cop_m.unwrap_or(self.com_m);
        let axis = |i: usize| AxisState {
            com_m: self.com_m[i],
            com_vel_mps: self.vel_mps[i],
            cop_m: cop[i],
            force_n: self.force_n[i],
        };
        Ok(PlanRequest {
            state: LipmState {
                x: axis(0),
                y: axis(1),
            },
            left_foot_m: left,
            right_foot_m: right,
            swing,
            step_ref_m: swing_pos,
            mode: if self.no_step {
                StepMode::NoStep
            } else {
                StepMode::Step
            },
            region: StepRegion::Side,
            elapsed_s: self.elapsed_s,
        })
    }
}

/// Plans with a fresh f64 planner.
pub fn run(req: &PlanRequest<f64>) -> Result<(Plan<f64>, StepPlanner<f64>), PlanError> {
    let mut planner = StepPlanner::<f64>::new();
    let plan = planner.plan(req)?;
    Ok((plan, planner))
}

/// A human-readable summary of a plan.
pub fn summary(req: &PlanRequest<f64>, plan: &Plan<f64>) -> String {
    let n = plan.com_m[0].len();
    let stance = match req.swing {
        Side::Left => req.right_foot_m,
        Side::Right => req.left_foot_m,
    };
    format!(
        "status: {:?} (x: {:?}, y: {:?})\niterations: x {} y {}\nswing foot: {:?}\nnext footstep: ({:.4}, {:.4}) m  (step {:+.4} m forward, {:.4} m from stance laterally)\nfinal COM: ({:.4}, {:.4}) m, final COM velocity: ({:+.5}, {:+.5}) m/s",
        plan.status,
        plan.axis_status[0],
        plan.axis_status[1],
        plan.iterations[0],
        plan.iterations[1],
        req.swing,
        plan.footstep_m[0],
        plan.footstep_m[1],
        plan.footstep_m[0] - stance[0],
        (plan.footstep_m[1] - stance[1]).abs(),
        plan.com_m[0][n - 1],
        plan.com_m[1][n - 1],
        plan.com_vel_mps[0][n - 1],
        plan.com_vel_mps[1][n - 1],
    )
}
