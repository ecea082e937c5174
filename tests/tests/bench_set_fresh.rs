//! The checked-in benchmark set is exactly what its generator produces (so it is reproducible),
//! and it covers what it claims: recoverable and saturated pushes, no-step plans, both swing
//! feet, elapsed times across the step.

use verification::bench_set;

const REGENERATE: &str = "regenerate with `cargo run -p verification --bin bench-set -- generate`";

/// The larger axis' COM speed at the end of a plan's horizon (m/s).
fn final_speed(com_vel: &[[f64; firmware::generated::N_HORIZON]; 2]) -> f64 {
    com_vel
        .iter()
        .map(|a| a[a.len() - 1].abs())
        .fold(0.0, f64::max)
}

#[test]
fn checked_in_set_matches_its_generator_and_covers_the_cases() {
    let set = bench_set::load();
    assert_eq!(set, bench_set::generate(), "{REGENERATE}");
    assert!(set.len() >= 200);
    let count = |k: &str| set.iter().filter(|i| i.kind == k).count();
    assert_eq!(
        (count("recoverable"), count("saturated"), count("no-step")),
        (100, 100, 40)
    );
    assert!(set.iter().any(|i| i.swing == "left") && set.iter().any(|i| i.swing == "right"));
    assert!(set.iter().filter(|i| i.elapsed_s > 0.0).count() > 50);
    // The labels hold: recoverable plans end at rest, saturated ones do not, and the saturated
    // plans really press the COP against its bounds (many active rows).
    let mut planner = firmware::mpc::StepPlanner::<f64>::new();
    for inst in &set {
        let p = planner.plan(&inst.request()).unwrap();
        let v = final_speed(&p.com_vel_mps);
        match inst.kind.as_str() {
            "recoverable" => assert!(v < 0.01, "instance {}: {v} m/s", inst.id),
            "saturated" => {
                assert!(v >= 0.01, "instance {}: {v} m/s", inst.id);
                let active = (0..2)
                    .map(|a| planner.last_solution(a).unwrap().active.len())
                    .max()
                    .unwrap();
                assert!(
                    active >= 5,
                    "instance {}: only {active} active rows",
                    inst.id
                );
            }
            _ => {}
        }
    }
}

#[test]
fn checked_in_two_step_set_matches_its_generator_and_covers_the_cases() {
    let set = bench_set::load_two_step();
    assert_eq!(set, bench_set::generate_two_step(), "{REGENERATE}");
    let count = |k: &str| set.iter().filter(|i| i.kind == k).count();
    assert_eq!((count("recoverable"), count("saturated")), (100, 100));
    assert!(set.iter().all(|i| i.lookahead == 2 && i.step));
    assert!(set.iter().any(|i| i.swing == "left") && set.iter().any(|i| i.swing == "right"));
    assert!(set.iter().filter(|i| i.elapsed_s > 0.0).count() > 50);
    // The labels hold for the two-step plan: recoverable ones end at rest, saturated ones not.
    let mut planner = firmware::mpc::StepPlanner2::<f64>::new();
    for inst in &set {
        let p = planner.plan(&inst.request()).unwrap();
        let v = final_speed(&p.com_vel_mps);
        assert_eq!(
            v < 0.01,
            inst.kind == "recoverable",
            "instance {}: {v} m/s",
            inst.id
        );
    }
}
