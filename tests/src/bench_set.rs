//! The fixed PR-MPC benchmark set: physical instances (pushes, forces, feet, timing), checked in
//! as `tests/data/prmpc_bench_set.json`, and their per-axis QPs in the paper's condensed form.
//!
//! The set is defined by the requests, not by QP matrices, so it stays meaningful if the firmware's
//! internal formulation changes; every solver is given the same per-axis QP of the paper's form
//! (min ½zᵀHz + fᵀz s.t. Az ≤ b, z = (u₀…u₁₄, p₂), 16 variables, 32 rows), built by
//! [`paper_qp`]. A second set, `tests/data/prmpc_bench_set_m2.json`, holds two-step plans
//! (M = 2: z = (u₀…u₁₄, p₂, p₃), 17 variables, 34 rows), [`load_two_step`].

use firmware::mpc::planner::{Lookahead, N_CON, N_CON2, N_VAR, N_VAR2};
use firmware::mpc::{
    AxisState, LipmState, PlanRequest, StepMode, StepPlanner, StepPlanner2, StepRegion,
};
use hal::Side;
use rand::RngExt;
use serde::{Deserialize, Serialize};

/// Where the checked-in set lives.
pub const SET_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/prmpc_bench_set.json");
/// Where the checked-in two-step set lives.
pub const SET2_PATH: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/prmpc_bench_set_m2.json");

/// One benchmark instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Instance {
    /// Position in the set.
    pub id: usize,
    /// "recoverable", "saturated" or "no-step".
    pub kind: String,
    /// (c, ċ, c_p, f) forward.
    pub state_x: [f64; 4],
    /// (c, ċ, c_p, f) lateral.
    pub state_y: [f64; 4],
    /// Left foot (x, y).
    pub left_foot: [f64; 2],
    /// Right foot (x, y).
    pub right_foot: [f64; 2],
    /// "left" or "right".
    pub swing: String,
    /// Reference footstep (x, y).
    pub step_ref: [f64; 2],
    /// Stepping (false = no-step plan).
    pub step: bool,
    /// Time elapsed in the step.
    pub elapsed_s: f64,
    /// Footsteps of lookahead the instance is planned with (1 when absent).
    #[serde(default = "one_step")]
    pub lookahead: u8,
}

fn one_step() -> u8 {
    1
}

impl Instance {
    /// The firmware request.
    pub fn request(&self) -> PlanRequest<f64> {
        let ax = |s: [f64; 4]| AxisState {
            com_m: s[0],
            com_vel_mps: s[1],
            cop_m: s[2],
            force_n: s[3],
        };
        PlanRequest {
            state: LipmState {
                x: ax(self.state_x),
                y: ax(self.state_y),
            },
            left_foot_m: self.left_foot,
            right_foot_m: self.right_foot,
            swing: if self.swing == "left" {
                Side::Left
            } else {
                Side::Right
            },
            step_ref_m: self.step_ref,
            mode: if self.step {
                StepMode::Step
            } else {
                StepMode::NoStep
            },
            region: StepRegion::Side,
            elapsed_s: self.elapsed_s,
        }
    }
}

/// Generates the set (deterministic): 100 recoverable and 100 saturated step plans and 40 no-step
/// plans. Candidates are drawn with pushes of 0–1.2 m/s in any direction, constant forces up to
/// 60 N, either swing foot, feet offsets and elapsed times across the step; a step candidate is
/// *recoverable* if its f64 plan brings the COM to rest (final speed < 1 cm/s) and *saturated*
/// otherwise (the COP rides its bounds and the COM still moves at the horizon's end).
pub fn generate() -> Vec<Instance> {
    generate_with(&mut StepPlanner::<f64>::new(), 20101, 1, 40)
}

/// Generates the two-step set (deterministic, its own seed): 100 recoverable and 100 saturated
/// step plans with two footsteps of lookahead, drawn as [`generate`] draws (a two-step planner
/// makes stepping plans only, so no no-step ones).
pub fn generate_two_step() -> Vec<Instance> {
    generate_with(&mut StepPlanner2::<f64>::new(), 20102, 2, 0)
}

fn generate_with<const V: usize, const C: usize>(
    planner: &mut StepPlanner<f64, V, C>,
    seed: u64,
    lookahead: u8,
    no_steps: usize,
) -> Vec<Instance>
where
    f64: Lookahead<V>,
{
    use firmware::generated as g;
    let mut r = crate::rng(seed);
    let touch = firmware::mpc::planner::StepSchedule::CONFIGURED.touchdown_s;
    let mut out: Vec<Instance> = Vec::new();
    let (mut recoverable, mut saturated, mut no_step) = (0, 0, 0);
    while recoverable < 100 || saturated < 100 || no_step < no_steps {
        let step = no_step >= no_steps || r.random_bool(0.8);
        let v: f64 = if step {
            r.random_range(0.0..1.2)
        } else {
            r.random_range(0.0..0.2)
        };
        let dir = r.random_range(0.0..std::f64::consts::TAU);
        let force = r.random_range(0.0..60.0);
        let fdir = r.random_range(0.0..std::f64::consts::TAU);
        let half = 0.5 * g::STANCE_WIDTH_M + r.random_range(-0.02..0.03);
        let dx = r.random_range(-0.08..0.08);
        let swing = if r.random_bool(0.5) { "left" } else { "right" };
        let elapsed = if step && r.random_bool(0.6) {
            r.random_range(0.0..touch)
        } else {
            0.0
        };
        let com = [r.random_range(-0.02..0.02), r.random_range(-0.02..0.02)];
        let cop = [
            com[0] + r.random_range(-0.02..0.02),
            com[1] + r.random_range(-0.02..0.02),
        ];
        let round = |x: f64| (x * 1e9).round() / 1e9;
        let (left, right) = ([0.5 * dx, half].map(round), [-0.5 * dx, -half].map(round));
        let mut inst = Instance {
            id: out.len(),
            kind: String::new(),
            state_x: [com[0], v * dir.cos(), cop[0], force * fdir.cos()].map(round),
            state_y: [com[1], v * dir.sin(), cop[1], force * fdir.sin()].map(round),
            left_foot: left,
            right_foot: right,
            swing: swing.into(),
            step_ref: if swing == "left" { left } else { right },
            step,
            elapsed_s: round(elapsed),
            lookahead,
        };
        let Ok(plan) = planner.plan(&inst.request()) else {
            continue;
        };
        let end_speed = plan
            .com_vel_mps
            .map(|a| a[a.len() - 1].abs())
            .into_iter()
            .fold(0.0, f64::max);
        let kind = match (step, end_speed < 0.01) {
            (false, _) if no_step < no_steps => "no-step",
            (true, true) if recoverable < 100 => "recoverable",
            (true, false) if saturated < 100 => "saturated",
            _ => continue,
        };
        match kind {
            "no-step" => no_step += 1,
            "recoverable" => recoverable += 1,
            _ => saturated += 1,
        }
        inst.kind = kind.into();
        out.push(inst);
    }
    out
}

/// Loads the checked-in set.
pub fn load() -> Vec<Instance> {
    load_from(SET_PATH)
}

/// Loads the checked-in two-step set.
pub fn load_two_step() -> Vec<Instance> {
    load_from(SET2_PATH)
}

fn load_from(path: &str) -> Vec<Instance> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// One per-axis QP of the paper's form.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AxisQp {
    /// Linear term.
    pub f: Vec<f64>,
    /// Rows of A.
    pub a: Vec<Vec<f64>>,
    /// Right-hand side.
    pub b: Vec<f64>,
}

/// H (shared by every QP of the instance's lookahead) and the two per-axis QPs of an instance, as
/// the f64 planner of its lookahead builds them.
pub fn paper_qp(inst: &Instance) -> (Vec<Vec<f64>>, [AxisQp; 2]) {
    if inst.lookahead >= 2 {
        paper_qp_with(&mut StepPlanner::<f64, N_VAR2, N_CON2>::new(), inst)
    } else {
        paper_qp_with(&mut StepPlanner::<f64, N_VAR, N_CON>::new(), inst)
    }
}

fn paper_qp_with<const V: usize, const C: usize>(
    p: &mut StepPlanner<f64, V, C>,
    inst: &Instance,
) -> (Vec<Vec<f64>>, [AxisQp; 2])
where
    f64: Lookahead<V>,
{
    p.plan(&inst.request())
        .unwrap_or_else(|e| panic!("instance {}: {e:?}", inst.id));
    let h = crate::to_vecs(p.hessian());
    let axis = |i: usize| {
        let q = p.paper_qp(i).expect("axis exists");
        AxisQp {
            f: q.f.to_vec(),
            a: crate::to_vecs::<C, V>(&q.a),
            b: q.b.to_vec(),
        }
    };
    let axes = [axis(0), axis(1)];
    (h, axes)
}
