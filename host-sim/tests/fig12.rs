//! `sweep fig12`'s maps: the planner's step distance jumps from zero where the trigger first
//! fires (the paper's Fig. 12 discontinuity) and grows with the initial velocity and the force;
//! the closed loop stands where the plan stands and steps forward where it steps.

use firmware::generated as g;
use firmware::mpc::planner::force_offset_m;
use host_sim::fig12::{executed_distance, planned_distance};

#[test]
fn the_planned_step_jumps_where_the_trigger_fires_and_grows_with_velocity_and_force() {
    let omega = g::OMEGA_SQ.sqrt();
    let reach = g::COP_HALF_LENGTH_M + g::TRIGGER_MARGIN_X_M;
    for force in [0.0, 20.0, 40.0] {
        // The velocity at which the trigger's capture point reaches the enlarged support edge.
        let v_edge = (reach - force_offset_m(force)) * omega;
        let below = planned_distance((v_edge - 0.01).max(0.0), force);
        let above = planned_distance(v_edge + 0.01, force);
        assert_eq!(below, 0.0, "force {force}: no step just inside");
        assert!(
            above > 0.1,
            "force {force}: the first step is already {above} m long (a jump, not a ramp)"
        );
        let mut last = 0.0;
        for k in 0..=16 {
            let d = planned_distance(0.05 * k as f64, force);
            assert!(
                d + 1e-9 >= last,
                "force {force}, v {}: {d} < {last}",
                0.05 * k as f64
            );
            last = d;
        }
    }
    // Growth with the force where the step is inside its reach: just beyond the no-force trigger
    // edge (0.418 m/s) the step lengthens with every 5 N. From 0.44 m/s on, with or without the
    // force, the plan takes the longest step the reach allows (the comparison there was decided by
    // the last bits of the plan, and changed with codegen's factorisations).
    let v = 0.42;
    let steps = [0.0, 5.0, 10.0].map(|f| planned_distance(v, f));
    assert!(
        steps[0] > 0.0 && steps[0] < steps[1] && steps[1] < steps[2],
        "v {v}: {steps:?}"
    );
    assert!(steps[2] < g::MAX_STEP_LENGTH_M - 1e-3, "{steps:?}");
    for v in [0.5, 0.6] {
        for f in [0.0, 40.0] {
            let d = planned_distance(v, f);
            assert!(
                (d - g::MAX_STEP_LENGTH_M).abs() < 1e-9,
                "v {v}, force {f}: {d}"
            );
        }
    }
}

#[test]
fn the_closed_loop_stands_inside_and_steps_forward_outside() {
    let (d, ok) = executed_distance(0.2, 0.0).unwrap();
    assert!(d == 0.0 && ok, "0.2 m/s: stands ({d} m, recovered {ok})");
    // 0.5 m/s (a 47.5 N·s push over 0.05 s): one forward step within reach, and recovered. It
    // is shorter than the LIPM plan's (0.55 m, at the reach limit): the executed plan starts from
    // the estimated state at the trigger, after the hip strategy has already slowed the COM.
    let (d, ok) = executed_distance(0.5, 0.0).unwrap();
    let plan = planned_distance(0.5, 0.0);
    assert!(ok, "0.5 m/s: recovered");
    assert!(
        d > 0.2 && d <= g::MAX_STEP_LENGTH_M + 0.03,
        "0.5 m/s: stepped {d} m (plan {plan} m)"
    );
}
