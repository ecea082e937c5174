//! PR-MPC QP benchmark: every solver on the same checked-in instances, in one run.
//!
//! `cargo bench -p verification --bench qp --features osqp` — times, per instance (both axes' QPs):
//! the firmware solver in f64 and f32 (paper form and the bound form it runs in the planner),
//! clarabel and OSQP, and — through `tests/scripts/bench_external.py`, fed the same QPs as JSON —
//! DAQP and quadprog. Prints a ratio table (median and p99 per solver, iterations, max deviation
//! from a tight reference) and writes it to `target/bench/qp.md`.
//!
//! Times are the best of `REPEATS` runs of each instance (a per-instance figure free of
//! scheduler noise), then median and p99 over the instances.

use clarabel::solver::SolverStatus;
use firmware::mpc::planner::{Lookahead, N_CON, N_CON2, N_VAR, N_VAR2};
use firmware::mpc::qp::{DualActiveSet, Status};
use firmware::mpc::{Formulation, StepPlanner};
use std::collections::BTreeMap;
use std::hint::black_box;
use std::path::Path;
use std::process::Command;
use std::time::Instant;
use verification::bench_set::{self, AxisQp};

const REPEATS: usize = 50;

/// One solver's results per instance.
#[derive(Default)]
struct Row {
    /// Seconds per instance (both axes).
    times: Vec<f64>,
    /// Iterations per axis solve.
    iterations: Vec<usize>,
    /// Max |z − z_ref|∞ per instance.
    deviation: Vec<f64>,
    failures: usize,
    note: String,
}

fn quantile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    if s.is_empty() {
        return f64::NAN;
    }
    let i = ((s.len() - 1) as f64 * q).round() as usize;
    s[i]
}

fn best_of<F: FnMut()>(f: F) -> f64 {
    best_of_n(REPEATS, f)
}

fn best_of_n<F: FnMut()>(repeats: usize, mut f: F) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

/// One clarabel solve of a paper-form QP, as a user would run it: (x, iterations).
fn clarabel_once(h: &[Vec<f64>], q: &AxisQp) -> (Vec<f64>, usize) {
    let (x, _, _, iterations) = verification::clarabel_raw(h, &q.f, &q.a, &q.b, 1e-10);
    (x, iterations as usize)
}

fn dev(x: &[f64], r: &[f64]) -> f64 {
    x.iter()
        .zip(r)
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()))
}

struct Case {
    axes: [AxisQp; 2],
    reference: [Vec<f64>; 2],
}

fn main() {
    let mut out = String::new();
    for (set, file, label) in [
        (
            bench_set::load(),
            "prmpc_bench_set.json",
            "one footstep ahead (M = 1)",
        ),
        (
            bench_set::load_two_step(),
            "prmpc_bench_set_m2.json",
            "two footsteps ahead (M = 2)",
        ),
    ] {
        out += &run_set(&set, file, label);
    }
    println!("{out}");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench/qp.md");
    let _ = std::fs::write(path, out);
}

/// Every solver on one benchmark set; returns its table.
fn run_set(set: &[bench_set::Instance], file: &str, label: &str) -> String {
    let lookahead = set.first().map_or(1, |i| i.lookahead);
    let (h, _) = bench_set::paper_qp(&set[0]);
    let cases: Vec<Case> = set
        .iter()
        .map(|inst| {
            let (_, axes) = bench_set::paper_qp(inst);
            let reference = [0, 1].map(|i| {
                let r = verification::clarabel_solve(&h, &axes[i].f, &axes[i].a, &axes[i].b);
                assert!(matches!(
                    r.status,
                    SolverStatus::Solved | SolverStatus::AlmostSolved
                ));
                r.x
            });
            Case { axes, reference }
        })
        .collect();
    let mut rows: BTreeMap<String, Row> = BTreeMap::new();

    // Firmware solver on the planner's own per-axis QPs, for each formulation and float type.
    for (formulation, fname) in [
        (Formulation::Capture, "capture"),
        (Formulation::Paper, "paper"),
    ] {
        if lookahead >= 2 {
            firmware_rows::<N_VAR2, N_CON2>(&mut rows, set, &cases, formulation, fname);
        } else {
            firmware_rows::<N_VAR, N_CON>(&mut rows, set, &cases, formulation, fname);
        }
    }

    rows.insert("clarabel 0.11 (Rust)".into(), clarabel_row(&h, &cases));
    #[cfg(feature = "osqp")]
    rows.insert("OSQP 0.6 (C)".into(), osqp_row(&h, &cases));
    let external_ok = external_rows(&h, &cases, lookahead, &mut rows);

    #[cfg(not(feature = "osqp"))]
    eprintln!(
        "note: the OSQP row needs `--features osqp` (which builds OSQP's C sources with cmake)"
    );
    table(&rows, external_ok, cases.len(), file, label)
}

/// Clarabel (interior point, Rust): a fresh solver per QP, as it has no per-tick update of a
/// factorisation for changing bounds. Tight tolerances so its deviation is comparable.
fn clarabel_row(h: &[Vec<f64>], cases: &[Case]) -> Row {
    let mut row = Row {
        note: "interior point, new solver per QP, tol 1e-10, unscaled paper form".into(),
        ..Row::default()
    };
    for c in cases {
        let mut iters = [0usize; 2];
        let mut xs: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        let t = best_of_n(5, || {
            for (axis, q) in c.axes.iter().enumerate() {
                let (x, it) = clarabel_once(h, q);
                xs[axis] = x;
                iters[axis] = it;
            }
        });
        row.times.push(t);
        row.iterations.extend(iters);
        row.deviation.push(
            (0..2)
                .map(|a| dev(&xs[a], &c.reference[a]))
                .fold(0.0, f64::max),
        );
    }
    row
}

/// OSQP (ADMM, C via the `osqp` crate): set up once per QP (factorisation excluded, as for
/// DAQP), then timed solves from a cold start with polishing.
#[cfg(feature = "osqp")]
fn osqp_row(h: &[Vec<f64>], cases: &[Case]) -> Row {
    let mut row = Row {
        note: "ADMM + polish, eps 1e-7; setup (factorisation) excluded".into(),
        ..Row::default()
    };
    for c in cases {
        let mut total = 0.0;
        let mut d: f64 = 0.0;
        for (axis, q) in c.axes.iter().enumerate() {
            let n = q.f.len();
            let p_mat = osqp::CscMatrix::from_row_iter_dense(n, n, h.iter().flatten().copied())
                .into_upper_tri();
            let a_mat =
                osqp::CscMatrix::from_row_iter_dense(q.b.len(), n, q.a.iter().flatten().copied());
            let lower = vec![-1e30; q.b.len()];
            let settings = osqp::Settings::default()
                .verbose(false)
                .eps_abs(1e-7)
                .eps_rel(1e-7)
                .max_iter(10_000)
                .polish(true)
                .warm_start(false);
            let Ok(mut prob) = osqp::Problem::new(p_mat, &q.f, a_mat, &lower, &q.b, &settings)
            else {
                row.failures += 1;
                continue;
            };
            let mut best = f64::INFINITY;
            let mut x = Vec::new();
            let mut it = 0;
            for _ in 0..3 {
                let status = prob.solve();
                best = best.min(status.solve_time().as_secs_f64());
                it = status.iter() as usize;
                match status.x() {
                    Some(sol) => x = sol.to_vec(),
                    None => row.failures += 1,
                }
            }
            total += best;
            row.iterations.push(it);
            if !x.is_empty() {
                d = d.max(dev(&x, &c.reference[axis]));
            }
        }
        row.times.push(total);
        row.deviation.push(d);
    }
    row
}

/// DAQP and quadprog through `scripts/bench_external.py` (PyPI); false, with a note, when python3
/// lacks them.
fn external_rows(
    h: &[Vec<f64>],
    cases: &[Case],
    lookahead: u8,
    rows: &mut BTreeMap<String, Row>,
) -> bool {
    let export = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join(format!("../target/bench/qps_m{lookahead}.json"));
    let results = export.with_file_name("external.json");
    std::fs::create_dir_all(export.parent().unwrap()).unwrap();
    let mut doc_qps = Vec::new();
    for (id, c) in cases.iter().enumerate() {
        for (axis, q) in c.axes.iter().enumerate() {
            doc_qps.push(serde_json::json!({"instance": id, "axis": axis, "f": q.f, "A": q.a, "b": q.b, "reference": c.reference[axis]}));
        }
    }
    std::fs::write(
        &export,
        serde_json::to_string(&serde_json::json!({"H": h, "qps": doc_qps})).unwrap(),
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/bench_external.py");
    let status = Command::new("python3")
        .arg(&script)
        .arg(&export)
        .arg(&results)
        .arg("20")
        .status();
    let mut external_ok = false;
    if matches!(status, Ok(s) if s.success()) {
        let ext: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&results).unwrap()).unwrap();
        for (key, name, note) in [
            (
                "daqp",
                "DAQP (PyPI, C)",
                "its reported solve_time; H factorised in setup, excluded",
            ),
            (
                "quadprog",
                "quadprog (PyPI, C/Fortran)",
                "wall time of the call, refactorises H",
            ),
        ] {
            let mut row = Row {
                note: note.into(),
                times: vec![0.0; cases.len()],
                deviation: vec![0.0; cases.len()],
                ..Row::default()
            };
            for r in ext[key].as_array().unwrap() {
                let i = r["instance"].as_u64().unwrap() as usize;
                row.times[i] += r["time_s"].as_f64().unwrap();
                row.iterations
                    .push(r["iterations"].as_u64().unwrap() as usize);
                row.deviation[i] = row.deviation[i].max(r["deviation"].as_f64().unwrap());
                if !r["ok"].as_bool().unwrap() {
                    row.failures += 1;
                }
            }
            rows.insert(name.to_string(), row);
        }
        external_ok = true;
    } else {
        eprintln!(
            "note: python3 with daqp and quadprog is not available (pip install daqp quadprog); DAQP/quadprog rows skipped"
        );
    }

    external_ok
}

/// Times the firmware solver (both axes, cold start) on the QPs the planner builds, in f64 and f32.
fn firmware_rows<const V: usize, const C: usize>(
    rows: &mut BTreeMap<String, Row>,
    set: &[bench_set::Instance],
    cases: &[Case],
    formulation: Formulation,
    fname: &str,
) where
    f64: Lookahead<V>,
    f32: Lookahead<V>,
{
    fn one<T: firmware::mpc::PlannerFloat + Lookahead<V>, const V: usize, const C: usize>(
        rows: &mut BTreeMap<String, Row>,
        set: &[bench_set::Instance],
        cases: &[Case],
        formulation: Formulation,
        name: String,
        to_t: impl Fn(&firmware::mpc::PlanRequest<f64>) -> firmware::mpc::PlanRequest<T>,
    ) {
        let mut planner = StepPlanner::<T, V, C>::with_formulation(formulation);
        let mut row = Row {
            note: format!("{formulation:?} form, per-axis {V} × {C}, cold start; solve only"),
            ..Row::default()
        };
        let mut plan_row = Row {
            note: "whole planner tick: build f, A, b + solve + rollout".into(),
            ..Row::default()
        };
        let mut warm_row = Row {
            note: "warm start from the active set of the tick 2.5 ms earlier; deviation relative to the cold solve".into(),
            ..Row::default()
        };
        let mut ws = DualActiveSet::<T, V, C>::new();
        let settings = *planner.settings();
        for (inst, c) in set.iter().zip(cases) {
            let req = to_t(&inst.request());
            let plan = planner.plan(&req).expect("valid");
            let problems = planner.problems();
            let t = best_of(|| {
                for p in &problems {
                    black_box(ws.solve(black_box(p), &settings));
                }
            });
            row.times.push(t);
            let mut d: f64 = 0.0;
            for axis in 0..2 {
                let sol = planner.last_solution(axis).unwrap();
                if sol.status != Status::Optimal {
                    row.failures += 1;
                }
                row.iterations.push(sol.iterations);
                let z: Vec<f64> = plan.decision[axis].iter().map(|v| v.to_f64()).collect();
                d = d.max(dev(&z, &c.reference[axis]));
            }
            row.deviation.push(d);
            plan_row.times.push(best_of(|| {
                black_box(planner.plan(black_box(&req)).ok());
            }));
            plan_row.iterations.extend(plan.iterations);
            plan_row.deviation.push(d);
            // The previous balance tick: the same push 2.5 ms earlier (state rolled back along the
            // LIPM with the COP held), its active set as the warm start for this tick.
            let prev = to_t(&verification::previous_tick(&inst.request(), 0.0025));
            planner.plan(&prev).expect("valid");
            let starts = [0, 1].map(|a| {
                planner
                    .last_solution(a)
                    .map(|s| s.active.clone())
                    .unwrap_or_default()
            });
            planner.plan(&req).expect("valid");
            let problems = planner.problems();
            let mut wd: f64 = 0.0;
            warm_row.times.push(best_of(|| {
                for (p, st) in problems.iter().zip(starts.iter()) {
                    black_box(ws.solve_warm(black_box(p), &settings, st.as_slice()));
                }
            }));
            for (axis, (p, st)) in problems.iter().zip(starts.iter()).enumerate() {
                let sol = ws.solve_warm(p, &settings, st.as_slice());
                warm_row.iterations.push(sol.iterations);
                if sol.status != Status::Optimal {
                    warm_row.failures += 1;
                }
                // Deviation from the cold solve, relative (the capture form's ξ̃_N reaches ~1e3 m
                // on saturated pushes).
                let cold = planner.last_solution(axis).unwrap();
                for (a, b) in sol.x.iter().zip(cold.x.iter()) {
                    let (a, b) = (a.to_f64(), b.to_f64());
                    wd = wd.max((a - b).abs() / (1.0 + b.abs()));
                }
            }
            warm_row.deviation.push(wd);
        }
        rows.insert(format!("{name}, warm"), warm_row);
        rows.insert(name.clone(), row);
        rows.insert(format!("{name}, planner tick"), plan_row);
    }
    one::<f64, V, C>(
        rows,
        set,
        cases,
        formulation,
        format!("firmware f64 ({fname})"),
        |r| *r,
    );
    one::<f32, V, C>(
        rows,
        set,
        cases,
        formulation,
        format!("firmware f32 ({fname})"),
        verification::to_f32,
    );
}

fn table(
    rows: &BTreeMap<String, Row>,
    external: bool,
    n: usize,
    file: &str,
    label: &str,
) -> String {
    let daqp = rows
        .get("DAQP (PyPI, C)")
        .map(|r| (quantile(&r.times, 0.5), quantile(&r.times, 0.99)));
    let mut out = String::new();
    out += &format!(
        "PR-MPC QP benchmark, {label}: {n} instances (tests/data/{file}), time per instance = both axes' QPs, best of {REPEATS} runs\n\n"
    );
    out += "| solver | median µs | p99 µs | median / DAQP | p99 / DAQP | iterations median (max) | max deviation | failures | note |\n|---|---|---|---|---|---|---|---|---|\n";
    for (name, r) in rows {
        let (m, p) = (
            quantile(&r.times, 0.5) * 1e6,
            quantile(&r.times, 0.99) * 1e6,
        );
        let (rm, rp) = match daqp {
            Some((dm, dp)) if external => (
                format!("{:.2}", m / (dm * 1e6)),
                format!("{:.2}", p / (dp * 1e6)),
            ),
            _ => ("–".into(), "–".into()),
        };
        let its: Vec<f64> = r.iterations.iter().map(|v| *v as f64).collect();
        out += &format!(
            "| {name} | {m:.2} | {p:.2} | {rm} | {rp} | {:.0} ({:.0}) | {:.1e} | {} | {} |\n",
            quantile(&its, 0.5),
            its.iter().fold(0.0f64, |a, b| a.max(*b)),
            r.deviation.iter().fold(0.0f64, |a, b| a.max(*b)),
            r.failures,
            r.note
        );
    }
    out + "\n"
}
