//! The f32 path: on every instance of the checked-in benchmark set (recoverable and saturated
//! pushes, no-step plans) the f32 planner (capture-point form) gives the f64 plan's footstep and
//! COP trajectory to within 1 mm, with the same active set. The f64 plan is itself checked
//! against clarabel in `qp_vs_clarabel.rs`.

use firmware::mpc::{Formulation, StepPlanner};
use verification::bench_set;

fn sorted(s: &[u16]) -> Vec<u16> {
    let mut v = s.to_vec();
    v.sort_unstable();
    v
}

/// The active rows whose multiplier exceeds `rel` of the largest. A row active with a multiplier
/// near zero is nearly degenerate: whether a solver at f32 precision lists it is not a property
/// of the solution (its slack is within the primal tolerance either way).
fn strongly_active(multipliers: &[f64], active: &[u16], rel: f64) -> Vec<u16> {
    let max = multipliers.iter().fold(0.0f64, |m, v| m.max(*v));
    sorted(
        &active
            .iter()
            .copied()
            .filter(|&i| multipliers[i as usize] > rel * max)
            .collect::<Vec<_>>(),
    )
}

#[test]
fn f32_capture_form_matches_f64_within_a_millimetre_on_the_benchmark_set() {
    let set = bench_set::load();
    let mut p64 = StepPlanner::<f64>::with_formulation(Formulation::Capture);
    let mut p32 = StepPlanner::<f32>::with_formulation(Formulation::Capture);
    let (mut worst_step, mut worst_cop) = (0.0f64, 0.0f64);
    let mut by_kind = std::collections::BTreeMap::new();
    for inst in &set {
        let req = inst.request();
        let a = p64.plan(&req).unwrap();
        let b = p32.plan(&verification::to_f32(&req)).unwrap();
        let mut step_err: f64 = 0.0;
        let mut cop_err: f64 = 0.0;
        for axis in 0..2 {
            step_err = step_err.max((b.footstep_m[axis] as f64 - a.footstep_m[axis]).abs());
            for k in 0..a.cop_m[axis].len() {
                cop_err = cop_err.max((b.cop_m[axis][k] as f64 - a.cop_m[axis][k]).abs());
            }
            let s64 = sorted(p64.last_solution(axis).unwrap().active.as_slice());
            let s32 = sorted(p32.last_solution(axis).unwrap().active.as_slice());
            assert_eq!(
                s64, s32,
                "instance {} ({}) axis {axis}: active sets differ",
                inst.id, inst.kind
            );
        }
        assert!(
            step_err <= 1e-3,
            "instance {} ({}): footstep off by {:.3} mm",
            inst.id,
            inst.kind,
            step_err * 1e3
        );
        assert!(
            cop_err <= 1e-3,
            "instance {} ({}): COP off by {:.3} mm",
            inst.id,
            inst.kind,
            cop_err * 1e3
        );
        let e = by_kind.entry(inst.kind.clone()).or_insert((0.0f64, 0.0f64));
        e.0 = e.0.max(step_err);
        e.1 = e.1.max(cop_err);
        worst_step = worst_step.max(step_err);
        worst_cop = worst_cop.max(cop_err);
    }
    for (kind, (s, c)) in &by_kind {
        println!(
            "f32 vs f64, {kind}: max footstep error {:.4} mm, max COP error {:.4} mm",
            s * 1e3,
            c * 1e3
        );
    }
    println!(
        "f32 vs f64 over {} instances: footstep {:.4} mm, COP {:.4} mm, same active sets",
        set.len(),
        worst_step * 1e3,
        worst_cop * 1e3
    );
}

#[test]
fn f32_warm_started_replans_match_f64_too() {
    // As the controller runs it: replan each tick warm-started from the previous tick's plan.
    let set = bench_set::load();
    let mut p64 = StepPlanner::<f64>::with_formulation(Formulation::Capture);
    let mut p32 = StepPlanner::<f32>::with_formulation(Formulation::Capture);
    let (mut worst_step, mut worst_cop) = (0.0f64, 0.0f64);
    let mut differing = 0;
    for inst in &set {
        let req = inst.request();
        let a = p64.plan(&req).unwrap();
        p32.plan(&verification::to_f32(&verification::previous_tick(
            &req, 0.0025,
        )))
        .unwrap();
        let b = p32.replan(&verification::to_f32(&req)).unwrap();
        for axis in 0..2 {
            worst_step = worst_step.max((b.footstep_m[axis] as f64 - a.footstep_m[axis]).abs());
            for k in 0..a.cop_m[axis].len() {
                worst_cop = worst_cop.max((b.cop_m[axis][k] as f64 - a.cop_m[axis][k]).abs());
            }
            let (s64, s32) = (
                p64.last_solution(axis).unwrap(),
                p32.last_solution(axis).unwrap(),
            );
            if sorted(s64.active.as_slice()) != sorted(s32.active.as_slice()) {
                differing += 1;
                // Only nearly degenerate rows may differ: the strongly active sets agree.
                assert_eq!(
                    strongly_active(&s64.multipliers, s64.active.as_slice(), 1e-3),
                    strongly_active(
                        &s32.multipliers.map(|v| v as f64),
                        s32.active.as_slice(),
                        1e-3
                    ),
                    "instance {} axis {axis}",
                    inst.id
                );
                println!(
                    "instance {} axis {axis}: f64 {:?} λ {:?}; f32 {:?} λ {:?}",
                    inst.id,
                    sorted(s64.active.as_slice()),
                    s64.active
                        .iter()
                        .map(|&i| s64.multipliers[i as usize])
                        .collect::<Vec<_>>(),
                    sorted(s32.active.as_slice()),
                    s32.active
                        .iter()
                        .map(|&i| s32.multipliers[i as usize])
                        .collect::<Vec<_>>()
                );
            }
        }
    }
    println!(
        "f32 warm replans vs f64 cold: footstep {:.4} mm, COP {:.4} mm, {differing} axis solves with another active set",
        worst_step * 1e3,
        worst_cop * 1e3
    );
    assert!(worst_step <= 1e-3 && worst_cop <= 1e-3);
    assert!(
        differing <= set.len() / 100,
        "{differing} differing active sets"
    );
}
