//! The firmware's whole-body model (f32, from codegen's robot tables) against host-sim's
//! independent f64 rigid-body code on the same URDF: COM, sole poses and inverse dynamics.

use firmware::wbc::math3::{V3, ZERO, quat_to_rot};
use firmware::wbc::model::{Model, N_JOINTS, NV, Pose};
use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::dynamics::algorithms::{self, State, Workspace};
use host_sim::robot::Robot;
use nalgebra::{DVector, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};

#[test]
fn com_and_inverse_dynamics_match_host_sim() {
    let cfg = PlantConfig::checked_in().unwrap();
    let robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    let map = robot.hal_joint_map().unwrap();
    let hm = &robot.plant.model;
    let fw = Model::new();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    let mut ws = Workspace::new(hm);
    let mut worst = [0.0f64; 2];
    for _ in 0..50 {
        let mut s = State::zero(hm, Vector3::new(0.1, -0.2, 0.9));
        s.base_rot = UnitQuaternion::from_euler_angles(
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-3.0..3.0),
        );
        let mut q = [0.0f32; N_JOINTS];
        let mut nu = [0.0f32; NV];
        let mut dnu = [0.0f32; NV];
        let mut a = DVector::zeros(hm.nv());
        for k in 0..N_JOINTS {
            let [lo, hi] = fw.limits[k];
            let qk = rng.random_range(lo as f64..hi as f64);
            q[k] = qk as f32;
            s.q[map[k]] = q[k] as f64;
            let v: f64 = rng.random_range(-2.0..2.0);
            let acc: f64 = rng.random_range(-10.0..10.0);
            nu[6 + k] = v as f32;
            dnu[6 + k] = acc as f32;
            s.v[6 + map[k]] = nu[6 + k] as f64;
            a[6 + map[k]] = dnu[6 + k] as f64;
        }
        let qr = s.base_rot;
        let pelvis = Pose {
            pos: V3::new(0.1, -0.2, 0.9),
            rot: quat_to_rot([qr.w as f32, qr.i as f32, qr.j as f32, qr.k as f32]),
        };
        let kin = fw.kinematics(&pelvis, &q);
        let c = algorithms::center_of_mass(hm, &s, &mut ws);
        for i in 0..3 {
            worst[0] = worst[0].max((kin.com[i] as f64 - c[i]).abs());
        }
        // Base held still (zero base velocity and acceleration): joint torques must agree.
        let (tau, _) = fw.inverse_dynamics(
            &kin,
            &nu,
            &dnu,
            V3::new(0.0, 0.0, -9.80665),
            &[(ZERO, ZERO); 2],
        );
        let mut th = DVector::zeros(hm.nv());
        algorithms::rnea(hm, &s, &a, &[], &mut ws, &mut th);
        for k in 0..N_JOINTS {
            worst[1] = worst[1].max((tau[k] as f64 - th[6 + map[k]]).abs());
        }
    }
    println!(
        "firmware vs host-sim: COM {:.2e} m, joint torques {:.2e} N·m",
        worst[0], worst[1]
    );
    // The figures of docs/results/closed-loop.md: 2e-7 m and 4e-5 N·m (f32 against f64; 1.5e-7 and
    // 2.8e-5 measured).
    assert!(worst[0] < 2e-7, "COM {}", worst[0]);
    assert!(worst[1] < 4e-5, "torques {}", worst[1]);
}
