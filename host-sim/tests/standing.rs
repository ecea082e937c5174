//! Plant validation without the balance controller: a plain joint-space PD holds the nominal
//! pose through the hydraulic actuators, and the robot stands for 10 s with its COM still and its
//! feet planted.
//!
//! The PD torque is realised by the actuators' load loop (`Robot::pd_stand`): valve =
//! K_u (τ_PD / r(q) − F_load). A PD
//! on the valve command itself (a position servo: the valve sets the piston *velocity*) is the
//! wrong tool with both feet down: the closed chain cannot meet every joint's set point, the
//! integrating servos wind up internal forces, and the feet slip (measured: 5 mm in 10 s).

use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::robot::Robot;

#[test]
fn joint_pd_through_the_actuators_stands_for_ten_seconds() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    let q0 = robot.nominal(&cfg);
    let n = q0.len();
    let dt = 5e-5; // 20 kHz
    let mut valve = vec![0.0; n];
    // Settle onto the contacts for 2 s, then measure over 10 s.
    let settle = (2.0 / dt) as usize;
    let steps = settle + (10.0 / dt) as usize;
    let (mut com0, mut feet0) = (Default::default(), [Default::default(); 2]);
    let mut slid = 0usize;
    for k in 0..steps {
        robot.pd_stand(&q0, &mut valve);
        assert!(robot.step(dt, &valve), "step {k}");
        if k == settle {
            com0 = robot.com();
            feet0 = robot.feet();
        }
        if k > settle {
            slid += robot.plant.contacts.sliding.iter().filter(|s| **s).count();
        }
    }
    let com = robot.com();
    let feet = robot.feet();
    let drift = ((com - com0).xy()).norm();
    let slip = (0..2)
        .map(|i| ((feet[i] - feet0[i]).xy()).norm())
        .fold(0.0, f64::max);
    println!(
        "10 s quiet stance: COM at {:.4} m height, horizontal drift {:.3} mm, max foot slip {:.4} mm ({slid} corner-steps sliding), normal force {:.1} N",
        com.z,
        drift * 1e3,
        slip * 1e3,
        robot.plant.contacts.total_normal_force()
    );
    // The figures of docs/plant.md: 1.9 mm of drift (asserted ≤ 2.5 mm), 0.0002 mm of slip (≤ 0.001
    // mm).
    assert!(drift < 2.5e-3, "COM drift {drift} m");
    assert!(slip < 1e-6, "foot slip {slip} m");
    assert!((com.z - 0.95).abs() < 0.05, "COM height {} m", com.z);
}
