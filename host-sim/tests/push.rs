//! Pushes: the reported impulse is what the push applied, and it is what the robot's momentum
//! gains when nothing else acts on it.

use host_sim::config::PlantConfig;
use host_sim::dynamics::{PRIMUS_URDF, algorithms};
use host_sim::error::Error;
use host_sim::robot::{AppliedForce, Robot};
use nalgebra::Vector3;

#[test]
fn a_push_changes_the_momentum_of_a_free_robot_by_its_reported_impulse() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut robot = Robot::new(PRIMUS_URDF, &cfg).unwrap();
    robot.plant.model.gravity = Vector3::zeros();
    robot.plant.state.base_pos.z += 1.0; // off the ground: no contact force
    let pelvis = robot.plant.model.body_of("pelvis").unwrap();
    robot.pushes.push(AppliedForce {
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

#[test]
fn a_torso_push_lands_on_the_torso_com_0_43_m_above_the_pelvis() {
    // `push --at torso`, `sweep fig14 --at torso` and the campaigns' torso_fraction: the push is
    // on the torso at its COM (the URDF's torso <inertial> origin, 0.28 m up its frame, which
    // sits 0.15 m above the pelvis), with the force of a pelvis push of the same impulse.
    use host_sim::push::{PushArgs, setup_push};
    use host_sim::scenario::PushPoint;
    let mut torso = PushArgs::default();
    torso.pushes[0].point = PushPoint::Torso;
    let (mut cl, _) = setup_push(&torso).unwrap();
    let (pelvis_cl, _) = setup_push(&PushArgs::default()).unwrap();
    cl.run(0.01).unwrap();
    let robot = &cl.hal.robot;
    let (push, pelvis_push) = (&robot.pushes[0], &pelvis_cl.hal.robot.pushes[0]);
    assert_eq!(push.body, robot.plant.model.body_of("torso").unwrap());
    assert_eq!(push.force_n, pelvis_push.force_n);
    let x = &robot.plant.ws.x_world;
    let at = x[push.body].r + x[push.body].e.transpose() * push.point;
    let pelvis = x[robot.plant.model.body_of("pelvis").unwrap()].r;
    let above = at - pelvis;
    println!("torso push point relative to the pelvis origin: {above:.4?} m");
    assert!((above.z - 0.43).abs() < 0.01, "{above:?}");
    assert!(above.xy().norm() < 0.02, "{above:?}");
}

#[test]
fn a_torso_push_follows_the_torso_com_of_the_urdf_it_is_given() {
    // With `--urdf` the torso push lands where that description puts the torso's COM, not where
    // primus.urdf does: the torso's <inertial> origin moved from 0.28 m to 0.33 m up its frame
    // moves the push point by those 5 cm.
    use host_sim::push::{PushArgs, setup_push};
    use host_sim::scenario::PushPoint;
    let moved = PRIMUS_URDF.replacen(
        r#"<origin xyz="0.0000 0.0000 0.2800" rpy="0 0 0"/>"#,
        r#"<origin xyz="0.0000 0.0000 0.3300" rpy="0 0 0"/>"#,
        1,
    );
    assert_ne!(
        moved, PRIMUS_URDF,
        "the torso's inertial origin is where this test expects"
    );
    let dir = std::env::temp_dir().join(format!("torso-com-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("moved.urdf");
    std::fs::write(&path, &moved).unwrap();
    let point = |urdf: Option<std::path::PathBuf>| {
        let mut a = PushArgs::default();
        a.pushes[0].point = PushPoint::Torso;
        a.plant.files.urdf = urdf;
        let (cl, _) = setup_push(&a).unwrap();
        cl.hal.robot.pushes[0].point
    };
    let (primus, other) = (point(None), point(Some(path)));
    println!("torso push point, link frame: primus {primus:?}, moved {other:?}");
    assert_eq!(primus, Vector3::new(0.0, 0.0, 0.28));
    assert!(
        (other - Vector3::new(0.0, 0.0, 0.33)).norm() < 1e-12,
        "{other:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A short push run's trajectory (COM and pelvis of every logged sample).
fn trajectory(a: &host_sim::push::PushArgs) -> Vec<[f64; 6]> {
    let (cl, _) = host_sim::push::run_push(a).unwrap();
    cl.log
        .iter()
        .map(|s| {
            [
                s.com[0],
                s.com[1],
                s.com[2],
                s.pelvis[0],
                s.pelvis[1],
                s.pelvis[2],
            ]
        })
        .collect()
}

#[test]
fn the_plant_files_given_at_run_time_replace_the_compiled_in_ones() {
    use host_sim::closed_loop::scale_urdf_masses;
    use host_sim::push::{PlantArgs, PlantFiles, PushArgs};
    let dir = std::env::temp_dir().join(format!("host-sim-plant-files-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut short = PushArgs {
        after_s: 0.3,
        ..PushArgs::default()
    };
    short.pushes[0].start_s = 0.1;
    let reference = trajectory(&short);
    assert!(reference.len() > 100);
    // A URDF with the masses 3 % up, at plant mass scale 1: the default run (scale 1.03 of the
    // checked-in URDF) bit for bit, so the file is what the plant was built from.
    let urdf = dir.join("heavier.urdf");
    std::fs::write(
        &urdf,
        scale_urdf_masses(PRIMUS_URDF, short.plant.mass_scale).unwrap(),
    )
    .unwrap();
    let with_plant = |plant: PlantArgs| PushArgs {
        plant,
        ..short.clone()
    };
    let from_urdf = trajectory(&with_plant(PlantArgs {
        mass_scale: 1.0,
        files: PlantFiles {
            urdf: Some(urdf.clone()),
            plant: None,
        },
        ..short.plant.clone()
    }));
    assert_eq!(from_urdf, reference);
    // A plant.toml with another sensor seed: the run of `--seed` with that seed, not the
    // default's.
    let toml = host_sim::config::PLANT_TOML.replace("seed = 2010", "seed = 77");
    assert_ne!(toml, host_sim::config::PLANT_TOML);
    let plant = dir.join("plant.toml");
    std::fs::write(&plant, toml).unwrap();
    let with_files = |urdf: Option<std::path::PathBuf>, plant: Option<std::path::PathBuf>| {
        with_plant(PlantArgs {
            files: PlantFiles { urdf, plant },
            ..short.plant.clone()
        })
    };
    let from_toml = trajectory(&with_files(None, Some(plant.clone())));
    let seeded = trajectory(&with_plant(PlantArgs {
        seed: Some(77),
        ..short.plant.clone()
    }));
    assert_eq!(from_toml, seeded);
    assert_ne!(from_toml, reference);
    // Bad files: the error names the file and the problem.
    let missing = dir.join("missing.toml");
    let err = host_sim::push::run_push(&with_files(None, Some(missing.clone()))).unwrap_err();
    assert!(
        matches!(&err, Error::Io { path, .. } if path == &missing),
        "{err:?}"
    );
    assert!(err.to_string().contains("missing.toml"), "{err}");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[feet]\nleft = 3\n").unwrap();
    let err = host_sim::push::run_push(&with_files(None, Some(bad)))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad.toml") && err.contains("plant config"),
        "{err}"
    );
    let bad_urdf = dir.join("bad.urdf");
    std::fs::write(&bad_urdf, "<robot name='x'>").unwrap();
    let err = host_sim::push::run_push(&with_files(Some(bad_urdf), None))
        .unwrap_err()
        .to_string();
    assert!(err.contains("bad.urdf"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
