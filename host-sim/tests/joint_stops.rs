//! The joints' end stops (`[joint_stops]` of `plant.toml`, native engine) against closed forms: a
//! constant torque holds a joint past its stop by τ/k, the stop never pulls a joint into it, and
//! without stops the same torque drives the joint far out of its range.

use host_sim::config::PlantConfig;
use host_sim::contact::Contacts;
use host_sim::dynamics::algorithms::State;
use host_sim::dynamics::{Model, PRIMUS_URDF};
use host_sim::sim::Plant;
use nalgebra::Vector3;

const DT: f64 = 5e-5;

/// The robot floating free (no contacts; uniform gravity acts on it as a whole and leaves its
/// joints alone), its joint `j` driven by `tau` (N·m) for `seconds`: the joint's final angle.
fn drive(j: usize, tau: f64, seconds: f64, stops: bool) -> (f64, (f64, f64)) {
    let cfg = PlantConfig::checked_in().unwrap();
    let model = Model::from_urdf_str(PRIMUS_URDF).unwrap();
    let limits = model.bodies[j + 1].limits;
    let state = State::zero(&model, Vector3::new(0.0, 0.0, 1.0));
    let mut plant = Plant::new(model, state, Contacts::new(Vec::new(), cfg.contact));
    if stops {
        plant.joint_stops = Some(cfg.joint_stops);
    }
    let mut torques = vec![0.0; plant.model.n_joints()];
    torques[j] = tau;
    for _ in 0..(seconds / DT) as usize {
        assert!(plant.step(DT, &torques));
    }
    (plant.state.q[j], limits)
}

fn joint(name: &str) -> usize {
    let model = Model::from_urdf_str(PRIMUS_URDF).unwrap();
    model.joint_names().iter().position(|n| *n == name).unwrap()
}

#[test]
fn a_constant_torque_holds_a_joint_past_its_stop_by_torque_over_stiffness() {
    let k = PlantConfig::checked_in()
        .unwrap()
        .joint_stops
        .stiffness_nm_per_rad;
    // The knee straightened past 0 (the rear leg of a long step), a hip pitched back past its
    // 0.5 rad extension, an ankle past its −0.8 rad: each settles τ/k past the end.
    for (name, tau, lower) in [
        ("l_knee", -200.0, true),
        ("r_hip_pitch", 250.0, false),
        ("l_ankle_pitch", -100.0, true),
    ] {
        let j = joint(name);
        let (q, (lo, hi)) = drive(j, tau, 1.0, true);
        let past = if lower { lo - q } else { q - hi };
        let want = tau.abs() / k;
        println!("{name}: {tau:+} N·m holds it {past:.5} rad past its stop; τ/k = {want:.5} rad");
        // 2 %: after 1 s the critically damped stop has settled to well within that.
        assert!(
            (past - want).abs() < 0.02 * want,
            "{name}: {past} vs {want}"
        );
        let (q_free, _) = drive(j, tau, 1.0, false);
        let past_free = if lower { lo - q_free } else { q_free - hi };
        println!("{name}: without stops {past_free:.2} rad past the end");
        assert!(past_free > 0.5, "{name}: {past_free}");
    }
}

#[test]
fn a_stop_pushes_out_of_the_range_end_and_never_pulls() {
    let s = PlantConfig::checked_in().unwrap().joint_stops;
    let k = s.stiffness_nm_per_rad;
    let lim = (0.0, 2.3);
    // Inside the range, or with an infinite end: nothing.
    assert_eq!(s.torque(lim, 1.0, 5.0, 0.3), 0.0);
    assert_eq!(
        s.torque((f64::NEG_INFINITY, f64::INFINITY), 9.0, 0.0, 0.3),
        0.0
    );
    // 0.01 rad past the lower end at rest: k·p back into the range.
    assert!((s.torque(lim, -0.01, 0.0, 0.3) - 0.01 * k).abs() < 1e-9);
    // Moving further in: the damper adds 2ζ√(kD)·|q̇|.
    let d = 2.0 * s.damping_ratio * (k * 0.3f64).sqrt();
    assert!((s.torque(lim, -0.01, -1.0, 0.3) - (0.01 * k + d)).abs() < 1e-9);
    // Leaving the stop fast: the damper would pull it back in; the stop gives nothing instead.
    assert_eq!(s.torque(lim, -0.001, 100.0, 0.3), 0.0);
    assert_eq!(s.torque(lim, 2.301, -100.0, 0.3), 0.0);
    // Past the upper end: pushes down; a non-finite inertia leaves the spring alone.
    assert!((s.torque(lim, 2.31, 0.0, f64::NAN) + 0.01 * k).abs() < 1e-6);
    assert_eq!(s.torque(lim, f64::NAN, 0.0, 0.3), 0.0);
}
