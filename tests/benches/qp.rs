//! PR-MPC QP benchmark: every solver on the same checked-in instances, in one run.
//!
//! `cargo bench -p verification --bench qp` — times, per instance (both axes' QPs):
//! the firmware solver in f64 and f32 (paper form and the bound form it runs in the planner),
//! clarabel and OSQP, and — through `tests/scripts/bench_external.py`, fed the same QPs as JSON —
//! DAQP and quadprog. Prints a ratio table (median and p99 per solver, iterations, max deviation
//! from a tight reference) and writes it to `target/bench/qp.md`.
//!
//! Times are the best of `REPEATS` runs of each instance (a per-instance figure free of
//! scheduler noise), then median and p99 over the instances.

use clarabel::solver::SolverStatus;
use firmware::mpc::planner::{N_CON, N_VAR};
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

fn best_of<F: FnMut()>(mut f: F) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..REPEATS {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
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
    let set = bench_set::load();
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
        firmware_rows(&mut rows, &set, &cases, formulation, fname);
    }

    // External solvers through the Python script.
    let export = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench/qps.json");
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

    print_table(&rows, external_ok, cases.len());
}

/// Times the firmware solver (both axes, cold start) on the QPs the planner builds, in f64 and f32.
fn firmware_rows(
    rows: &mut BTreeMap<String, Row>,
    set: &[bench_set::Instance],
    cases: &[Case],
    formulation: Formulation,
    fname: &str,
) {
    fn one<T: firmware::num::Real>(
        rows: &mut BTreeMap<String, Row>,
        set: &[bench_set::Instance],
        cases: &[Case],
        formulation: Formulation,
        name: String,
        to_t: impl Fn(&firmware::mpc::PlanRequest<f64>) -> firmware::mpc::PlanRequest<T>,
    ) {
        let mut planner = StepPlanner::<T>::with_formulation(formulation);
        let mut row = Row {
            note: format!("{formulation:?} form, per-axis 16 × 32, cold start; solve only"),
            ..Row::default()
        };
        let mut plan_row = Row {
            note: "whole planner tick: build f, A, b + solve + rollout".into(),
            ..Row::default()
        };
        let mut ws = DualActiveSet::<T, N_VAR, N_CON>::new();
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
        }
        rows.insert(name.clone(), row);
        rows.insert(format!("{name}, planner tick"), plan_row);
    }
    one::<f64>(
        rows,
        set,
        cases,
        formulation,
        format!("firmware f64 ({fname})"),
        |r| *r,
    );
    one::<f32>(
        rows,
        set,
        cases,
        formulation,
        format!("firmware f32 ({fname})"),
        verification::to_f32,
    );
}

fn print_table(rows: &BTreeMap<String, Row>, external: bool, n: usize) {
    let daqp = rows
        .get("DAQP (PyPI, C)")
        .map(|r| (quantile(&r.times, 0.5), quantile(&r.times, 0.99)));
    let mut out = String::new();
    out += &format!(
        "PR-MPC QP benchmark: {n} instances (tests/data/prmpc_bench_set.json), time per instance = both axes' QPs, best of {REPEATS} runs\n\n"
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
    println!("{out}");
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../target/bench/qp.md");
    let _ = std::fs::write(path, out);
}
