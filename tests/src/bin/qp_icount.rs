//! Deterministic instruction counts of the firmware QP solver (callgrind), per solve.
//!
//! `cargo run --release -p verification --bin qp-icount -- FORM` solves both axes of every
//! instance of the benchmark set, cold and warm-started, each solve through the non-inlined
//! [`solve_one`]. Run it under
//! `valgrind --tool=callgrind --dump-after='*solve_one*' --collect-atstart=no --toggle-collect='*solve_one*'`
//! (what `tests/scripts/qp_icount.sh` does) to get one instruction count per solve; run plainly
//! it prints the iteration counts it will be compared with.

use firmware::mpc::planner::{AxisRows, N_CON, N_VAR};
use firmware::mpc::qp::{DualActiveSet, Problem, Settings, Solution};
use firmware::mpc::{Formulation, StepPlanner};
use firmware::num::Real;
use std::hint::black_box;

/// One solve, kept out of line so callgrind can count it alone.
#[inline(never)]
pub fn solve_one<T: Real>(
    ws: &mut DualActiveSet<T, N_VAR, N_CON>,
    p: &Problem<'_, T, N_VAR, AxisRows<'_, T>>,
    s: &Settings<T>,
    warm: &[u16],
) -> Solution<T, N_VAR, N_CON> {
    ws.solve_warm(black_box(p), s, warm)
}

fn run<T: Real>(
    to_t: impl Fn(&firmware::mpc::PlanRequest<f64>) -> firmware::mpc::PlanRequest<T>,
    form: Formulation,
    warm_too: bool,
) {
    let set = verification::bench_set::load();
    let mut planner = StepPlanner::<T>::with_formulation(form);
    let mut ws = DualActiveSet::<T, N_VAR, N_CON>::new();
    let settings = *planner.settings();
    let mut iters = Vec::new();
    for inst in &set {
        planner.plan(&to_t(&inst.request())).expect("valid");
        for p in planner.problems() {
            let cold = solve_one(&mut ws, &p, &settings, &[]);
            let warm = if warm_too {
                solve_one(&mut ws, &p, &settings, cold.active.as_slice()).iterations
            } else {
                0
            };
            iters.push((cold.iterations, warm));
        }
    }
    let cold_max = iters.iter().map(|i| i.0).max().unwrap_or(0);
    let warm_max = iters.iter().map(|i| i.1).max().unwrap_or(0);
    println!(
        "{} solves: max iterations cold {cold_max}, warm (from its own optimal set) {warm_max}",
        iters.len()
    );
}

fn main() {
    let arg = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "capture-f64".into());
    let warm = std::env::args().nth(2).as_deref() != Some("cold");
    match arg.as_str() {
        "capture-f64" => run::<f64>(|r| *r, Formulation::Capture, warm),
        "capture-f32" => run::<f32>(verification::to_f32, Formulation::Capture, warm),
        "paper-f64" => run::<f64>(|r| *r, Formulation::Paper, warm),
        other => {
            eprintln!("unknown form {other}: capture-f64 | capture-f32 | paper-f64 [cold]");
            std::process::exit(2);
        }
    }
}
