//! The QP of a plan as JSON (format in docs/architecture.md): minimise ½zᵀHz + fᵀz s.t. Az ≤ b.
//!
//! The two axes are stacked into one problem, z = (z_x, z_y) with 2(N+1) variables and 2·N_CON
//! rows (H and A block diagonal), so a solver that does not know the structure sees the whole QP.

use firmware::mpc::planner::{N_CON, N_VAR, PaperQp};
use firmware::mpc::{Plan, PlanRequest, StepPlanner};
use serde_json::{Value, json};

/// The stacked QP and the firmware's solution as JSON.
pub fn to_json(req: &PlanRequest<f64>, plan: &Plan<f64>, planner: &StepPlanner<f64>) -> Value {
    let n = 2 * N_VAR;
    let m = 2 * N_CON;
    let mut h = vec![vec![0.0; n]; n];
    let mut a = vec![vec![0.0; n]; m];
    let mut f = vec![0.0; n];
    let mut b = vec![0.0; m];
    let mut z = vec![0.0; n];
    let mut active = Vec::new();
    let mut iterations = 0;
    let hess = *planner.hessian();
    for axis in 0..2 {
        let qp = planner.paper_qp(axis).unwrap_or(PaperQp {
            f: [0.0; N_VAR],
            a: [[0.0; N_VAR]; N_CON],
            b: [0.0; N_CON],
        });
        let (fa, aa, ba) = (&qp.f, &qp.a, &qp.b);
        for i in 0..N_VAR {
            for j in 0..N_VAR {
                h[axis * N_VAR + i][axis * N_VAR + j] = hess[i][j];
            }
            f[axis * N_VAR + i] = fa[i];
        }
        for r in 0..N_CON {
            for j in 0..N_VAR {
                a[axis * N_CON + r][axis * N_VAR + j] = aa[r][j];
            }
            b[axis * N_CON + r] = ba[r];
        }
        for j in 0..N_VAR {
            z[axis * N_VAR + j] = plan.decision[axis][j];
        }
        if let Some(sol) = planner.last_solution(axis) {
            active.extend(
                sol.active
                    .as_slice()
                    .iter()
                    .map(|&i| axis * N_CON + i as usize),
            );
            iterations += sol.iterations;
        }
    }
    active.sort_unstable();
    let s = &req.state;
    json!({
        "n": n,
        "m": m,
        "H": h,
        "f": f,
        "A": a,
        "b": b,
        "meta": {
            "form": "stacked: z = (u_x[0..N], p2_x, u_y[0..N], p2_y); rows = (x: 2N COP bounds, 2 reach; y: same)",
            "horizon": firmware::generated::N_HORIZON,
            "timestep_s": firmware::generated::TIMESTEP_S,
            "discretisation": firmware::generated::DISCRETISATION,
            "state_x": [s.x.com_m, s.x.com_vel_mps, s.x.cop_m, s.x.force_n],
            "state_y": [s.y.com_m, s.y.com_vel_mps, s.y.cop_m, s.y.force_n],
            "left_foot_m": req.left_foot_m,
            "right_foot_m": req.right_foot_m,
            "swing": format!("{:?}", req.swing),
            "step_ref_m": req.step_ref_m,
            "mode": format!("{:?}", req.mode),
            "elapsed_s": req.elapsed_s,
        },
        "solution": {
            "z": z,
            "status": format!("{:?}", plan.status),
            "iterations": iterations,
            "active_set": active,
            "footstep_m": plan.footstep_m,
        }
    })
}
