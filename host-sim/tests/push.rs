//! Pushes: the reported impulse is what the push applied, and it is what the robot's momentum
//! gains when nothing else acts on it.

use host_sim::config::PlantConfig;
use host_sim::dynamics::{PRIMUS_URDF, algorithms};
use host_sim::robot::{Push, Robot};
use nalgebra::Vector3;

#[test]
fn a_push_changes_the_momentum_of_a_free_robot_by_its_reported_impulse() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    robot.plant.model.gravity = Vector3::zeros();
    robot.plant.state.base_pos.z += 1.0; // off the ground: no contact force
    let pelvis = robot.plant.model.body_of("pelvis").unwrap();
    robot.pushes.push(Push {
        body: pelvis,
        point: Vector3::new(-0.11, 0.0, 0.05),
        force_n: Vector3::new(230.0, 40.0, 0.0),
        start_s: 0.05,
        duration_s: 0.1,
    });
    let n = robot.plant.model.n_joints();
    let h0 = algorithms::momentum(&robot.plant.model, &robot.plant.state, &mut robot.plant.ws);
    let dt = 5e-5;
    for _ in 0..(0.3 / dt) as usize {
        assert!(robot.step(dt, &vec![0.0; n]));
    }
    let h1 = algorithms::momentum(&robot.plant.model, &robot.plant.state, &mut robot.plant.ws);
    let dp = Vector3::new(h1[3] - h0[3], h1[4] - h0[4], h1[5] - h0[5]);
    let imp = robot.applied_impulse_ns;
    println!("reported impulse {imp:.4?} N·s, momentum change {dp:.4?} N·s");
    assert!(
        (imp - Vector3::new(23.0, 4.0, 0.0)).norm() < 1e-9,
        "0.1 s × (230, 40, 0) N"
    );
    // To the plant integrator's accuracy: semi-implicit Euler is first order, and the spinning
    // robot's gyroscopic terms make the momentum update exact only as dt → 0 (measured 2e-5).
    assert!((dp - imp).norm() < 1e-4 * imp.norm());
}
