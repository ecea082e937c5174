//! The plant's fast kernel (`sim::Kernel::Fast`: the block-structured ABA, musl's sincos and the
//! one-`exp` tanh) against the reference kernel every closed-loop figure was measured with: the
//! same model, so one step from the same state agrees to rounding, and the demo push recovers
//! the same way with trajectories closer to the reference's than another sensor-noise seed puts
//! them.

use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::robot::Robot;
use host_sim::sim::Kernel;

/// Steps of the PD stand, with a push from 0.5 s, on both kernels from the same state (restarted
/// from the reference's state every step, so the difference is one step's): the accelerations
/// agree within 2e-9 g (1.1e-9 g measured). Nearly all of that is the sines: musl's `sincos`
/// and libm's differ by an ulp, which moves a sole corner by ~1e-16 m, and the contact springs
/// turn that into ~5e-9 m/s² at an ankle; with libm's `sin_cos` in both the ABAs alone differ by
/// ~1e-13 m/s².
#[test]
fn one_step_of_the_fast_kernel_is_the_reference_s_to_rounding() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut reference = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    reference
        .add_push(&host_sim::scenario::PushSpec::from(
            host_sim::scenario::Push {
                impulse_ns: 12.0,
                start_s: 0.5,
                ..host_sim::scenario::Push::default()
            },
        ))
        .unwrap();
    let q0 = reference.nominal(&cfg);
    let mut valve = vec![0.0; q0.len()];
    let dt = 5e-5;
    let mut worst: f64 = 0.0;
    for k in 0..20_000 {
        reference.pd_stand(&q0, &mut valve);
        let mut fast = reference.clone();
        fast.plant.kernel = Kernel::Fast;
        assert!(
            reference.step(dt, &valve) && fast.step(dt, &valve),
            "step {k}"
        );
        let (r, f) = (&reference.plant.state, &fast.plant.state);
        // The step's accelerations (Δv/dt) against g, the scale of the forces that cancel in
        // them (stance: weight against contact).
        let da = (&r.v - &f.v).amax() / dt;
        worst = worst.max(da / 9.81);
        assert!(
            (&r.q - &f.q).amax() <= dt * da + 1e-15,
            "step {k}: joint angles"
        );
    }
    println!("one step, fast kernel against the reference: accelerations within {worst:.1e} g");
    assert!(worst < 2e-9, "{worst:e} g");
}

/// The demo push on the fast kernel: the same outcome as on the reference, with trajectories
/// within half of what the next sensor-noise seed moves them. Measured: COM 11.2 mm against
/// 28.8 mm, foot-force RMS 29.6 N against 87.9 N. The gap is the stance foot's yaw slip in the
/// swing, a stick-slip event that the kernels' rounding tips differently (the left foot turns
/// 0.015 rad on the reference, 0.026 rad on the fast kernel, by the plant's own sole corners),
/// and which the controller's gyro yaw follows; while the controller took the yaw
/// from the fixed foot's record and ignored that slip, the two runs stayed within 0.01 mm
/// (a tenth of the seed spread was this test's bound then; with the yaw from the record alone,
/// `foot_yaw_tau_s = 0`, they still are: 0.02 mm).
#[test]
fn the_demo_push_on_the_fast_kernel_recovers_as_on_the_reference_within_half_the_seed_spread() {
    use host_sim::push::{PushArgs, compare_with_reference, run_push};
    let mut a = PushArgs::default();
    a.plant.kernel = Kernel::Fast;
    let (fast, o) = run_push(&a).unwrap();
    let c = compare_with_reference(&a, &fast.log).unwrap();
    println!(
        "demo push, fast kernel vs the reference ((quantity, difference, seed {} vs the reference); m, rad, N, s): {:?}",
        c.next_seed_value,
        c.differences()
    );
    assert!(c.reference.recovered && o.recovered);
    assert_eq!(o.steps, c.reference.steps);
    for (name, x, y) in c.differences() {
        assert!(x <= 0.5 * y, "{name}: {x} against the seed spread {y}");
    }
}
