//! Deterministic instruction counts of the firmware QP solver (callgrind), per solve.
//!
//! `cargo run --release -p verification --bin qp-icount -- FORM [cold|warm]` solves both axes of
//! every instance of the benchmark set, cold or warm-started from the previous balance tick's
//! active set, each solve through the non-inlined [`solve_one`]. Under callgrind with
//! `--toggle-collect=qp_icount::solve_one --dump-after=qp_icount::solve_one` (what
//! `tests/scripts/qp_icount.sh` does) that gives one instruction count per solve; it also prints
//! the iteration counts.

use firmware::mpc::PlannerFloat;
use firmware::mpc::planner::{AxisRows, N_CON, N_VAR};
use firmware::mpc::qp::{DualActiveSet, Problem, Settings, Solution};
use firmware::mpc::{Formulation, StepPlanner};
use std::hint::black_box;

/// One solve, kept out of line so callgrind can count it alone.
#[inline(never)]
pub fn solve_one<T: PlannerFloat>(
    ws: &mut DualActiveSet<T, N_VAR, N_CON>,
    p: &Problem<'_, T, N_VAR, AxisRows<'_, T>>,
    s: &Settings<T>,
    warm: &[u16],
) -> Solution<T, N_VAR, N_CON> {
    ws.solve_warm(black_box(p), s, warm)
}

fn run<T: PlannerFloat>(
    to_t: impl Fn(&firmware::mpc::PlanRequest<f64>) -> firmware::mpc::PlanRequest<T>,
    form: Formulation,
    warm: bool,
) {
    let set = verification::bench_set::load();
    let mut planner = StepPlanner::<T>::with_formulation(form);
    let mut ws = DualActiveSet::<T, N_VAR, N_CON>::new();
    let settings = *planner.settings();
    let mut iters = Vec::new();
    for inst in &set {
        let req = inst.request();
        // Warm: the active sets of the same push one balance tick (2.5 ms) earlier.
        let starts = if warm {
            planner
                .plan(&to_t(&verification::previous_tick(&req, 0.0025)))
                .expect("valid");
            [0, 1].map(|a| {
                planner
                    .last_solution(a)
                    .map(|s| s.active.clone())
                    .unwrap_or_default()
            })
        } else {
            Default::default()
        };
        planner.plan(&to_t(&req)).expect("valid");
        for (p, start) in planner.problems().iter().zip(starts.iter()) {
            let sol = solve_one(&mut ws, p, &settings, start.as_slice());
            iters.push(sol.iterations);
        }
    }
    iters.sort_unstable();
    println!(
        "{} solves ({}): iterations median {}, max {} (cap {})",
        iters.len(),
        if warm {
            "warm from the previous tick"
        } else {
            "cold"
        },
        iters[iters.len() / 2],
        iters[iters.len() - 1],
        settings.max_iterations
    );
}

fn main() {
    let arg = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "capture-f64".into());
    let warm = std::env::args().nth(2).as_deref() == Some("warm");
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
