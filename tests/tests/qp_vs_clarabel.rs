//! The firmware's dual active-set solver against clarabel (an interior-point solver, an
//! independent method and implementation).
//!
//! (a) 1000 random PR-MPC instances, each planned with one and with two footsteps of lookahead
//!     (M = 1, M = 2): primal solutions agree to 1e-8, objectives to 1e-10 relative; (b) 1000 random strictly convex QPs of the same sizes, including degenerate and
//!     infeasible ones: same statuses, same solutions, and firmware KKT residuals ≤ 2e-11;
//! (c) the f32 build's accuracy on the PR-MPC set is measured and printed.

use clarabel::solver::SolverStatus;
use firmware::mpc::planner::{Lookahead, N_CON, N_CON2, N_VAR, N_VAR2};
use firmware::mpc::qp::{DualActiveSet, Problem, Settings, Status, inverse_cholesky};
use firmware::mpc::{Formulation, PlanRequest, StepPlanner};
use rand::RngExt;
use verification::*;

const PRMPC_INSTANCES: usize = 1000;

/// Clarabel solved it (to full or reduced accuracy: the comparisons below decide).
fn solved(s: SolverStatus) -> bool {
    matches!(s, SolverStatus::Solved | SolverStatus::AlmostSolved)
}

fn prmpc_set() -> Vec<PlanRequest<f64>> {
    let mut r = rng(2010);
    (0..PRMPC_INSTANCES)
        .map(|_| random_request(&mut r))
        .collect()
}

/// [`prmpc_set`] for `steps` footsteps of lookahead: two-step plans are stepping plans only
/// (NoStep and Landed are the one-step planner's), so for M = 2 the generator runs until it has
/// [`PRMPC_INSTANCES`] of them.
fn prmpc_set_for(steps: usize) -> Vec<PlanRequest<f64>> {
    if steps == 1 {
        return prmpc_set();
    }
    let mut r = rng(2010);
    std::iter::repeat_with(|| random_request(&mut r))
        .filter(|q| q.mode == firmware::mpc::StepMode::Step)
        .take(PRMPC_INSTANCES)
        .collect()
}

fn prmpc_instances_match_clarabel<const V: usize, const C: usize>(formulation: Formulation)
where
    f64: Lookahead<V>,
{
    let mut planner = StepPlanner::<f64, V, C>::with_formulation(formulation);
    let m = V - firmware::mpc::planner::N_HORIZON;
    let h = to_vecs(planner.hessian());
    let (mut worst_x, mut worst_obj, mut worst_kkt) = (0.0f64, 0.0f64, 0.0f64);
    let mut iters_max = 0;
    for (n, req) in prmpc_set_for(m).iter().enumerate() {
        let plan = planner.plan(req).expect("generated requests are valid");
        for axis in 0..2 {
            let ours = planner.last_solution(axis).unwrap().clone();
            let qp = planner.paper_qp(axis).unwrap();
            let (f, a, b) = (&qp.f, &qp.a, &qp.b);
            assert_eq!(ours.status, Status::Optimal, "instance {n} axis {axis}");
            let reference = clarabel_solve(&h, f, &to_vecs(a), b);
            assert!(
                solved(reference.status),
                "clarabel on instance {n} axis {axis}: {:?}",
                reference.status
            );
            // Compared in the paper's variables, whatever the formulation solved in.
            let z = &plan.decision[axis];
            let dx = z
                .iter()
                .zip(&reference.x)
                .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
            let dobj =
                (ours.objective - reference.objective).abs() / reference.objective.abs().max(1.0);
            let k = kkt(&h, f, &to_vecs(a), b, z, &ours.multipliers);
            // The figures of docs/qp.md: 8.8e-9 and 9e-11 the worst (M = 1 and 2, both forms).
            assert!(
                dx <= 1e-8,
                "{formulation:?} M = {m} instance {n} axis {axis}: |x − x_ref|∞ = {dx:e}, ours {k:?}"
            );
            assert!(
                dobj <= 1e-10,
                "{formulation:?} M = {m} instance {n} axis {axis}: objective rel. diff {dobj:e}"
            );
            worst_x = worst_x.max(dx);
            worst_obj = worst_obj.max(dobj);
            worst_kkt = worst_kkt.max(k.primal.max(k.dual).max(k.complementarity));
            iters_max = iters_max.max(ours.iterations);
        }
    }
    println!(
        "PR-MPC ({formulation:?} form, M = {m}) vs clarabel over {PRMPC_INSTANCES} instances × 2 axes: max |Δz|∞ = {worst_x:.2e}, max rel Δobj = {worst_obj:.2e}, max primal/dual/compl. residual = {worst_kkt:.2e}, max iterations = {iters_max}"
    );
}

#[test]
fn prmpc_instances_match_clarabel_paper_form() {
    prmpc_instances_match_clarabel::<N_VAR, N_CON>(Formulation::Paper);
}

#[test]
fn prmpc_instances_match_clarabel_capture_form() {
    prmpc_instances_match_clarabel::<N_VAR, N_CON>(Formulation::Capture);
}

#[test]
fn two_step_prmpc_instances_match_clarabel_paper_form() {
    prmpc_instances_match_clarabel::<N_VAR2, N_CON2>(Formulation::Paper);
}

#[test]
fn two_step_prmpc_instances_match_clarabel_capture_form() {
    prmpc_instances_match_clarabel::<N_VAR2, N_CON2>(Formulation::Capture);
}

/// Kinds of random QP in (b).
#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Feasible,
    /// Duplicated rows, scaled copies, and many rows through the optimum.
    Degenerate,
    /// A contradictory pair of rows.
    Infeasible,
}

struct RandomQp {
    kind: Kind,
    h: Vec<Vec<f64>>,
    f: Vec<f64>,
    a: Vec<Vec<f64>>,
    b: Vec<f64>,
}

fn random_qp<const N: usize, const M: usize>(
    r: &mut rand_chacha::ChaCha8Rng,
    kind: Kind,
) -> RandomQp {
    // H = QᵀDQ + εI with a spread of eigenvalues (condition up to ~1e4).
    let mut g = vec![vec![0.0; N]; N];
    for row in g.iter_mut() {
        for v in row.iter_mut() {
            *v = r.random_range(-1.0..1.0);
        }
    }
    let mut h = vec![vec![0.0; N]; N];
    for i in 0..N {
        let scale = 10f64.powf(r.random_range(-2.0..2.0));
        for j in 0..N {
            for k in 0..N {
                h[j][k] += scale * g[i][j] * g[i][k];
            }
        }
    }
    for (i, row) in h.iter_mut().enumerate() {
        row[i] += 1e-2;
    }
    let f: Vec<f64> = (0..N).map(|_| r.random_range(-5.0..5.0)).collect();
    let x_feas: Vec<f64> = (0..N).map(|_| r.random_range(-0.5..0.5)).collect();
    let mut a = Vec::with_capacity(M);
    let mut b = Vec::with_capacity(M);
    let dotp = |row: &Vec<f64>, x: &Vec<f64>| row.iter().zip(x).map(|(p, q)| p * q).sum::<f64>();
    while a.len() < M {
        let row: Vec<f64> = (0..N).map(|_| r.random_range(-1.0..1.0)).collect();
        let slack = r.random_range(0.0..1.0);
        b.push(dotp(&row, &x_feas) + slack);
        a.push(row);
    }
    match kind {
        Kind::Feasible => {}
        Kind::Degenerate => {
            // Solve once to find the optimum, then make extra rows pass through it: weakly active
            // and dependent constraints.
            let ref0 = clarabel_solve(&h, &f, &a, &b);
            let xs = ref0.x;
            for i in 0..M / 4 {
                let src = r.random_range(0..M);
                let (row, rhs) = match i % 3 {
                    0 => (a[src].clone(), b[src]),
                    1 => {
                        let s = r.random_range(0.5..3.0);
                        (a[src].iter().map(|v| v * s).collect(), b[src] * s)
                    }
                    _ => {
                        let row: Vec<f64> = (0..N).map(|_| r.random_range(-1.0..1.0)).collect();
                        let rhs = dotp(&row, &xs);
                        (row, rhs)
                    }
                };
                let dst = r.random_range(0..M);
                a[dst] = row;
                b[dst] = rhs;
            }
        }
        Kind::Infeasible => {
            let i = r.random_range(0..M - 1);
            let row = a[i].clone();
            let gap = r.random_range(0.01..1.0);
            a[i + 1] = row.iter().map(|v| -v).collect();
            b[i + 1] = -(b[i] + gap);
        }
    }
    RandomQp { kind, h, f, a, b }
}

fn to_array<const R: usize, const C: usize>(v: &[Vec<f64>]) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for (o, r) in out.iter_mut().zip(v) {
        o.copy_from_slice(r);
    }
    out
}

fn run_random<const N: usize, const M: usize>(
    count: usize,
    seed: u64,
) -> (usize, usize, usize, f64) {
    let mut r = rng(seed);
    let mut ws = DualActiveSet::<f64, N, M>::new();
    let settings = Settings::<f64> {
        max_iterations: 1000,
        ..Settings::default()
    };
    let (mut n_opt, mut n_inf, mut n_deg) = (0, 0, 0);
    let mut worst_kkt = 0.0f64;
    for n in 0..count {
        let kind = match n % 5 {
            0 | 1 => Kind::Feasible,
            2 | 3 => Kind::Degenerate,
            _ => Kind::Infeasible,
        };
        let qp = random_qp::<N, M>(&mut r, kind);
        let h: [[f64; N]; N] = to_array(&qp.h);
        let a: [[f64; N]; M] = to_array(&qp.a);
        let mut f = [0.0; N];
        f.copy_from_slice(&qp.f);
        let mut b = [0.0; M];
        b.copy_from_slice(&qp.b);
        let j0 = inverse_cholesky(&h).expect("H is positive definite");
        let p = Problem::dense(&h, &j0, &f, &a, &b);
        let ours = ws.solve(&p, &settings);
        let reference = clarabel_solve(&qp.h, &qp.f, &qp.a, &qp.b);
        match reference.status {
            s if solved(s) => {
                assert_eq!(
                    ours.status,
                    Status::Optimal,
                    "QP {n} ({:?}, {N}×{M})",
                    qp.kind
                );
                let dx = ours
                    .x
                    .iter()
                    .zip(&reference.x)
                    .fold(0.0f64, |m, (p, q)| m.max((p - q).abs()));
                assert!(dx <= 1e-6, "QP {n} ({:?}): |x − x_ref|∞ = {dx:e}", qp.kind);
                let k = kkt(&qp.h, &qp.f, &qp.a, &qp.b, &ours.x, &ours.multipliers);
                // The figure of docs/qp.md: worst KKT residual 1.8e-11.
                assert!(k.max() <= 2e-11, "QP {n} ({:?}): KKT {k:?}", qp.kind);
                worst_kkt = worst_kkt.max(k.max());
                if qp.kind == Kind::Degenerate {
                    n_deg += 1;
                }
                n_opt += 1;
            }
            SolverStatus::PrimalInfeasible => {
                assert_eq!(
                    ours.status,
                    Status::Infeasible,
                    "QP {n} ({:?}): clarabel says infeasible",
                    qp.kind
                );
                assert!(ours.x.iter().all(|v| v.is_finite()));
                n_inf += 1;
            }
            other => panic!("clarabel returned {other:?} on QP {n}"),
        }
        assert_eq!(
            qp.kind == Kind::Infeasible,
            ours.status == Status::Infeasible,
            "QP {n}"
        );
    }
    (n_opt, n_deg, n_inf, worst_kkt)
}

#[test]
fn random_qps_match_clarabel_per_axis_size() {
    let (opt, deg, inf, kkt) = run_random::<N_VAR, N_CON>(500, 1);
    println!(
        "{N_VAR}×{N_CON}: {opt} optimal ({deg} degenerate), {inf} infeasible, worst KKT {kkt:.2e}"
    );
    assert!(inf >= 90 && deg >= 150);
}

#[test]
fn random_qps_match_clarabel_stacked_size() {
    let (opt, deg, inf, kkt) = run_random::<{ 2 * N_VAR }, { 2 * N_CON }>(500, 2);
    println!(
        "{}×{}: {opt} optimal ({deg} degenerate), {inf} infeasible, worst KKT {kkt:.2e}",
        2 * N_VAR,
        2 * N_CON
    );
    assert!(inf >= 90 && deg >= 150);
}

/// (c) f32: measured and printed, not hidden. The assertions are the safety contract only
/// (finite output); the paper form is expected to be poor in f32, the capture form is the fix
/// (its accuracy goal is asserted in `tests/f32_accuracy.rs`).
#[test]
fn f32_accuracy_on_prmpc_set_is_measured() {
    f32_accuracy_measured::<N_VAR, N_CON>();
}

/// (c) for two footsteps of lookahead. Here the capture form's f32 plans are also held to the
/// accuracy goal of one step's (`tests/f32_accuracy.rs`): every instance Optimal, both footsteps
/// and the COP trajectory within 1 mm of f64.
#[test]
fn two_step_f32_accuracy_on_prmpc_set() {
    let (statuses, step, cop) = f32_accuracy_measured::<N_VAR2, N_CON2>();
    assert_eq!(statuses.len(), 1, "{statuses:?}");
    assert_eq!(statuses.get("Optimal"), Some(&PRMPC_INSTANCES));
    assert!(step <= 1e-3, "footstep error {:.3} mm", step * 1e3);
    assert!(cop <= 1e-3, "COP error {:.3} mm", cop * 1e3);
}

/// Prints the f32 accuracy per formulation; returns the capture form's statuses and worst
/// footstep and COP errors (m).
fn f32_accuracy_measured<const V: usize, const C: usize>()
-> (std::collections::BTreeMap<String, usize>, f64, f64)
where
    f64: Lookahead<V>,
    f32: Lookahead<V>,
{
    let m = V - firmware::mpc::planner::N_HORIZON;
    let mut out = Default::default();
    for formulation in [Formulation::Paper, Formulation::Capture] {
        let mut p64 = StepPlanner::<f64, V, C>::with_formulation(formulation);
        let mut p32 = StepPlanner::<f32, V, C>::with_formulation(formulation);
        let (mut worst_step, mut worst_cop) = (0.0f64, 0.0f64);
        let mut same_active = 0;
        let mut statuses = std::collections::BTreeMap::new();
        let set = prmpc_set_for(m);
        for req in &set {
            let plan64 = p64.plan(req).unwrap();
            let plan32 = p32.plan(&verification::to_f32(req)).unwrap();
            *statuses.entry(format!("{:?}", plan32.status)).or_insert(0) += 1;
            for axis in 0..2 {
                assert!(plan32.footstep_m[axis].is_finite());
                assert!(plan32.cop_m[axis].iter().all(|v| v.is_finite()));
                worst_step = worst_step
                    .max((plan32.footstep_m[axis] as f64 - plan64.footstep_m[axis]).abs());
                if let (Some(a), Some(b)) = (plan32.second_footstep_m, plan64.second_footstep_m) {
                    worst_step = worst_step.max((a[axis] as f64 - b[axis]).abs());
                }
                for k in 0..plan64.cop_m[axis].len() {
                    worst_cop =
                        worst_cop.max((plan32.cop_m[axis][k] as f64 - plan64.cop_m[axis][k]).abs());
                }
            }
            let sorted = |s: &firmware::mpc::qp::ActiveSet<V>| {
                let mut v = s.as_slice().to_vec();
                v.sort_unstable();
                v
            };
            if (0..2).all(|i| {
                sorted(&p64.last_solution(i).unwrap().active)
                    == sorted(&p32.last_solution(i).unwrap().active)
            }) {
                same_active += 1;
            }
        }
        println!(
            "f32 PR-MPC, {formulation:?} form, M = {m}, {} instances:",
            set.len()
        );
        println!("  statuses: {statuses:?}");
        println!("  max footstep error vs f64: {:.4} mm", worst_step * 1e3);
        println!(
            "  max COP trajectory error vs f64: {:.4} mm",
            worst_cop * 1e3
        );
        println!("  same active set as f64: {same_active}/{}", set.len());
        if formulation == Formulation::Capture {
            out = (statuses, worst_step, worst_cop);
        }
    }
    out
}
