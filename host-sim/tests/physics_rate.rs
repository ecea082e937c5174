//! The plant at 10 kHz, the step `--physics-hz 10000` runs, against the 20 kHz reference: the
//! same model at twice the step, with the seal friction and the contact dampers implicit
//! (`Integrator::SemiImplicit`). Checks that fail if the step is too large for the stiff parts:
//! * the semi-implicit step converges at first order (halving the step shrinks its error toward
//!   its own 40 kHz run 3 : 1), so 10 kHz is inside its asymptotic range, and at 10 kHz it stays
//!   near the explicit reference run at 40 kHz;
//! * 10 s of quiet stance stands as still as the 20 kHz reference: no corner of a sole leaves
//!   the ground or slides, and the contact forces do not ring at the step's Nyquist rate, as the
//!   explicit step does at 10 kHz (asserted too, so the check is seen to bite).
//!
//! The closed-loop comparison (the demo push at both rates, with the run-to-run spread over sensor
//! seeds for scale) is `tests/closed_loop.rs`'s and `host-sim push --compare-reference`'s.

use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::robot::{Integrator, Robot};
use host_sim::scenario::{Push, PushSpec};
use nalgebra::Vector3;

/// The joint PD stand of the plant-validation test at `hz` with `integrator`, with a 12 N·s push from behind at
/// 0.5 s over 0.1 s; the pelvis position and the total normal force every millisecond to 1.5 s.
fn pushed_stand(integrator: Integrator, hz: u32) -> Vec<(Vector3<f64>, f64)> {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    robot.set_integrator(integrator);
    robot
        .add_push(&PushSpec::from(Push {
            impulse_ns: 12.0,
            start_s: 0.5,
            ..Push::default()
        }))
        .unwrap();
    let q0 = robot.nominal(&cfg);
    let mut valve = vec![0.0; q0.len()];
    let dt = 1.0 / f64::from(hz);
    let per_ms = (hz / 1000) as usize;
    let mut out = Vec::new();
    for k in 0..(1.5 * f64::from(hz)) as usize {
        robot.pd_stand(&q0, &mut valve);
        assert!(robot.step(dt, &valve), "{hz} Hz: step {k}");
        if (k + 1) % per_ms == 0 {
            out.push((
                robot.plant.state.base_pos,
                robot.plant.contacts.total_normal_force(),
            ));
        }
    }
    out
}

#[test]
fn the_10_khz_step_converges_at_first_order_and_stays_near_the_reference() {
    use Integrator::{Explicit, SemiImplicit};
    let r40 = pushed_stand(Explicit, 40_000);
    let (r10, r20) = (
        pushed_stand(SemiImplicit, 10_000),
        pushed_stand(Explicit, 20_000),
    );
    let (s20, s40) = (
        pushed_stand(SemiImplicit, 20_000),
        pushed_stand(SemiImplicit, 40_000),
    );
    let err = |a: &[(Vector3<f64>, f64)]| {
        a.iter().zip(&r40).fold((0.0f64, 0.0f64), |(p, f), (x, y)| {
            (p.max((x.0 - y.0).norm()), f.max((x.1 - y.1).abs()))
        })
    };
    let ((p10, f10), (p20, f20)) = (err(&r10), err(&r20));
    let e = |a: &[(Vector3<f64>, f64)]| {
        a.iter().zip(&s40).fold((0.0f64, 0.0f64), |(p, f), (x, y)| {
            (p.max((x.0 - y.0).norm()), f.max((x.1 - y.1).abs()))
        })
    };
    let ((q10, g10), (q20, g20)) = (e(&r10), e(&s20));
    println!(
        "semi-implicit's own convergence (vs 40 kHz semi-implicit): pelvis 10 kHz {:.4} mm, 20 kHz {:.4} mm (ratio {:.2}); normal force {g10:.2} N, {g20:.2} N (ratio {:.2})",
        q10 * 1e3,
        q20 * 1e3,
        q10 / q20,
        g10 / g20
    );
    let weight = {
        let r = Robot::new(PRIMUS_URDF, &PlantConfig::checked_in().unwrap()).unwrap();
        r.plant.model.total_mass() * 9.81
    };
    let moved = r40
        .iter()
        .map(|(p, _)| (p - r40[0].0).norm())
        .fold(0.0, f64::max);
    println!(
        "vs the 40 kHz explicit run: pelvis 10 kHz semi-implicit {:.4} mm, 20 kHz explicit {:.4} mm; normal force {f10:.2} N ({:.2} % of the weight), {f20:.2} N; the push moved the pelvis {:.2} mm",
        p10 * 1e3,
        p20 * 1e3,
        100.0 * f10 / weight,
        moved * 1e3
    );
    // The push moves the robot (so the errors are of a motion, not of rest).
    assert!(moved > 2e-3, "pelvis moved {moved} m");
    // The semi-implicit step converges at first order: the error toward its 40 kHz run scales
    // as dt − dt₄₀, 3 : 1 between 10 and 20 kHz.
    assert!(
        (2.0..4.5).contains(&(q10 / q20)),
        "pelvis ratio {}",
        q10 / q20
    );
    assert!(
        (2.0..4.5).contains(&(g10 / g20)),
        "force ratio {}",
        g10 / g20
    );
    // At 10 kHz it stays near the explicit reference (at 40 kHz, the closest to the exact
    // solution): the pelvis within 1 % of its motion, the ground force within 3 % of the weight.
    assert!(p10 < 0.01 * moved, "pelvis error {p10} m of {moved} m");
    assert!(f10 < 0.03 * weight, "force error {f10} N of {weight} N");
}

#[test]
fn quiet_stance_at_10_khz_stands_as_still_as_the_reference_without_ringing() {
    let reference = quiet_stance(Integrator::Explicit, 20_000);
    let fast = quiet_stance(Integrator::SemiImplicit, 10_000);
    let explicit = quiet_stance(Integrator::Explicit, 10_000);
    for (name, s) in [
        ("20 kHz explicit (reference)", &reference),
        ("10 kHz semi-implicit", &fast),
        ("10 kHz explicit", &explicit),
    ] {
        println!(
            "{name}: 10 s quiet stance, COM drift {:.3} mm, foot slip {:.4} mm, corner-steps off the ground {}, sliding {}, ringing {:.2} % of corner-steps",
            s.drift_m * 1e3,
            s.slip_m * 1e3,
            s.lifted,
            s.slid,
            100.0 * s.ringing
        );
    }
    // The explicit 10 kHz step rings (what the semi-implicit one is for): the check can fail.
    assert!(
        explicit.ringing > 0.5,
        "explicit 10 kHz rings: {}",
        explicit.ringing
    );
    for s in [&reference, &fast] {
        assert_eq!(s.lifted, 0, "corner-steps with no normal force");
        assert_eq!(s.slid, 0, "corner-steps sliding");
        assert!(s.drift_m < 0.01, "COM drift {} m", s.drift_m);
        assert!(s.slip_m < 1e-4, "foot slip {} m", s.slip_m);
        assert!(s.ringing < 0.01, "ringing {}", s.ringing);
    }
}

/// How still 10 s of the joint PD stand is, after 2 s of settling.
struct Stance {
    drift_m: f64,
    slip_m: f64,
    /// Corner-steps with no normal force.
    lifted: usize,
    /// Corner-steps sliding.
    slid: usize,
    /// Fraction of corner-steps at which the normal force's change flips sign: a force that
    /// rings at the step's Nyquist rate flips at every step, a smooth one rarely.
    ringing: f64,
}

fn quiet_stance(integrator: Integrator, hz: u32) -> Stance {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    robot.set_integrator(integrator);
    let q0 = robot.nominal(&cfg);
    let mut valve = vec![0.0; q0.len()];
    let dt = 1.0 / f64::from(hz);
    let settle = (2.0 / dt) as usize;
    let steps = settle + (10.0 / dt) as usize;
    let (mut com0, mut feet0) = (Default::default(), [Default::default(); 2]);
    let (mut lifted, mut slid, mut flips) = (0usize, 0usize, 0usize);
    let n = robot.plant.contacts.points.len();
    let (mut last, mut change) = (vec![0.0; n], vec![0.0; n]);
    for k in 0..steps {
        robot.pd_stand(&q0, &mut valve);
        assert!(robot.step(dt, &valve), "step {k}");
        if k == settle {
            com0 = robot.com();
            feet0 = robot.feet();
        }
        let c = &robot.plant.contacts;
        for i in 0..n {
            let d = c.force[i].z - last[i];
            if k > settle {
                flips += usize::from(d * change[i] < 0.0);
                lifted += usize::from(c.force[i].z <= 0.0);
                slid += usize::from(c.sliding[i]);
            }
            (last[i], change[i]) = (c.force[i].z, d);
        }
    }
    let com = robot.com();
    let feet = robot.feet();
    Stance {
        drift_m: (com - com0).xy().norm(),
        slip_m: (0..2)
            .map(|i| (feet[i] - feet0[i]).xy().norm())
            .fold(0.0, f64::max),
        lifted,
        slid,
        ringing: flips as f64 / (n * (steps - settle - 1)) as f64,
    }
}

#[test]
fn the_demo_push_at_10_khz_recovers_as_at_the_reference_within_the_seed_spread() {
    use host_sim::push::{PushArgs, compare_with_reference, run_push};
    let mut a = PushArgs::default();
    a.plant.physics_hz = 10_000;
    let (fast, o) = run_push(&a).unwrap();
    let c = compare_with_reference(&a, &fast.log).unwrap();
    let (r, s) = (&c.rate, &c.seed);
    println!(
        "demo push, 10 kHz vs the 20 kHz reference (and seed {} vs the reference): COM {:.1} mm ({:.1}), pelvis {:.1} mm ({:.1}), tilt {:.1} mrad ({:.1}), foot force RMS {:.1} N ({:.1}), touchdowns {:.1} ms ({:.1}); outcomes {} / {} steps here, {} / {} steps at the reference",
        c.next_seed_value,
        r.com_m * 1e3,
        s.com_m * 1e3,
        r.pelvis_m * 1e3,
        s.pelvis_m * 1e3,
        r.tilt_rad * 1e3,
        s.tilt_rad * 1e3,
        r.foot_fz_rms_n,
        s.foot_fz_rms_n,
        r.touchdown_s * 1e3,
        s.touchdown_s * 1e3,
        o.recovered,
        o.steps,
        c.reference.recovered,
        c.reference.steps
    );
    // The outcome is the reference's: recovered with the same number of steps.
    assert!(c.reference.recovered && o.recovered);
    assert_eq!(o.steps, c.reference.steps);
    // The trajectories differ from the reference's by no more than twice what a different
    // sensor-noise seed moves them (the closed loop's own spread at this push).
    for (name, x, y) in c.differences() {
        assert!(x <= 2.0 * y, "{name}: {x} against the seed spread {y}");
    }
}
