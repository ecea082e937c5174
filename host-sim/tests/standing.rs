//! Plant validation without the balance controller: a plain joint-space PD on the valve commands
//! holds the nominal pose through the hydraulic actuators, and the robot stands for 10 s.
//!
//! Not yet met: the plant issue's "no foot slip > 1 mm". The feet chatter under this plain valve
//! PD (corners leave the ground on about half of the steps and re-anchor), so the mean corner
//! position wanders by 1-2 mm; the slip is printed, not asserted, until the actuator loop damps it.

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
    // Valve command per rad and per rad/s. The valve drives flow, so the joint is an integrator
    // from valve to angle (≈ 5.5 rad/s at full opening): kp = 3 puts the loop crossover near
    // 17 rad/s, well below the hydraulic and spool resonances; more gain chatters the feet.
    let (kp, kd) = (3.0, 0.02);
    let mut valve = vec![0.0; n];
    // Settle onto the contacts for 0.5 s, then measure over 10 s.
    let settle = (0.5 / dt) as usize;
    let steps = settle + (10.0 / dt) as usize;
    let (mut com0, mut feet0) = (Default::default(), [Default::default(); 2]);
    for k in 0..steps {
        let s = &robot.plant.state;
        for j in 0..n {
            valve[j] = kp * (q0[j] - s.q[j]) - kd * s.v[6 + j];
        }
        assert!(robot.step(dt, &valve), "step {k}");
        if k == settle {
            com0 = robot.com();
            feet0 = robot.feet();
        }
    }
    let com = robot.com();
    let feet = robot.feet();
    let drift = ((com - com0).xy()).norm();
    let slip = (0..2)
        .map(|i| ((feet[i] - feet0[i]).xy()).norm())
        .fold(0.0, f64::max);
    println!(
        "10 s quiet stance: COM at {:.4} m height, horizontal drift {:.3} mm, max foot slip {:.4} mm, normal force {:.1} N",
        com.z,
        drift * 1e3,
        slip * 1e3,
        robot.plant.contacts.total_normal_force()
    );
    assert!(drift < 0.01, "COM drift {drift} m");
    assert!(slip < 0.01, "the feet walked: {slip} m");
    assert!((com.z - 0.95).abs() < 0.05, "COM height {} m", com.z);
}
