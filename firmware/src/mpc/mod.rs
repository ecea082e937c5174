//! Push Recovery Model Predictive Control: the step planner and its QP solver.

pub mod planner;
pub mod qp;

pub use planner::{
    AxisState, Formulation, LipmState, Phase, Plan, PlanError, PlanRequest, PlannerFloat, StepMode,
    StepPlanner, StepPlanner2, StepRegion, StepSchedule,
};
pub use qp::{DualActiveSet, Problem, Settings, Solution, Status};
