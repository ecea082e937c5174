//! MuJoCo as the plant's engine, against the native engine and against physics: the coupling
//! (the joint inertia the actuators' implicit friction uses, the feet carrying the weight, a
//! 2 cm drop, a free spin's momentum, ten seconds of standing) and the closed loop (a push
//! recovered, the same output channels).
//!
//! Needs host-sim's `mujoco` feature (and `.ci/install-mujoco` run once):
//! `cargo test -p host-sim --features mujoco --test mujoco_engine -- --nocapture`; CI runs it.
//! The figures are docs/plant.md's ("MuJoCo as a second engine").
#![cfg(feature = "mujoco")]

use host_sim::config::PlantConfig;
use host_sim::dynamics::{PRIMUS_URDF, algorithms};
use host_sim::engine::EngineKind;
use host_sim::push::{PlantArgs, Push, PushArgs, run_push, write_outputs};
use host_sim::robot::Robot;
use nalgebra::Vector3;

const DT: f64 = 5e-5;

fn robot_on(engine: EngineKind, cfg: &PlantConfig) -> Robot {
    let mut r = Robot::new(PRIMUS_URDF, cfg).unwrap();
    r.plant.use_engine(engine, cfg, DT).unwrap();
    r
}

const ENGINES: [EngineKind; 2] = [EngineKind::Native, EngineKind::Mujoco];

#[test]
fn mujocos_joint_inertia_is_the_native_abas_articulated_inertia() {
    // The actuators' semi-implicit seal friction (10 kHz) divides by the inertia a joint's torque
    // drives with the subtree free: the native ABA's D_j, MuJoCo's 1/diag(D) of its L'DL factor.
    let cfg = PlantConfig::checked_in().unwrap();
    let [mut native, mut mujoco] = ENGINES.map(|e| robot_on(e, &cfg));
    for r in [&mut native, &mut mujoco] {
        r.plant.state.base_pos.z += 0.5; // in the air: the same state for both after a step
        for (j, q) in r.plant.state.q.iter_mut().enumerate() {
            *q += 0.05 * (j as f64).sin();
        }
        let n = r.plant.model.n_joints();
        assert!(r.plant.step(DT, &vec![0.0; n]));
    }
    let mut worst: f64 = 0.0;
    for j in 0..native.plant.model.n_joints() {
        let (a, b) = (native.plant.joint_inertia(j), mujoco.plant.joint_inertia(j));
        assert!(a > 0.0, "joint {j}: native D {a}");
        worst = worst.max((a - b).abs() / a);
    }
    println!("joint inertias: largest relative difference {worst:.2e}");
    assert!(worst < 1e-9, "{worst}");
}

/// The PD stand (`Robot::pd_stand`, no balance controller) from `lift_m` above the floor for
/// `seconds`: (pelvis height, total normal force, largest total normal force) at the end.
fn pd_stand(engine: EngineKind, lift_m: f64, seconds: f64) -> (Robot, f64, f64) {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut r = robot_on(engine, &cfg);
    r.plant.state.base_pos.z += lift_m;
    let q0 = r.nominal(&cfg);
    let mut valve = vec![0.0; q0.len()];
    let mut peak: f64 = 0.0;
    for k in 0..(seconds / DT) as usize {
        r.pd_stand(&q0, &mut valve);
        assert!(r.step(DT, &valve), "{} step {k}", engine.name());
        peak = peak.max(r.foot_forces().iter().map(|f| f.z).sum());
    }
    let fz = r.foot_forces().iter().map(|f| f.z).sum();
    (r, fz, peak)
}

#[test]
fn the_feet_carry_the_weight_after_a_2_cm_drop_on_both_engines() {
    let mut heights = Vec::new();
    for engine in ENGINES {
        let (r, fz, peak) = pd_stand(engine, 0.02, 1.0);
        let weight = r.plant.model.total_mass() * 9.81;
        let z = r.plant.state.base_pos.z;
        println!(
            "{:>6}: 2 cm drop, after 1 s the feet carry {fz:.1} N of m·g = {weight:.1} N ({:+.2} %), peak {peak:.0} N ({:.2} m·g), pelvis at {z:.4} m",
            engine.name(),
            100.0 * (fz / weight - 1.0),
            peak / weight
        );
        assert!(
            (fz / weight - 1.0).abs() < 0.01,
            "{}: {fz} N",
            engine.name()
        );
        // A 2 cm fall lands at 0.63 m/s; a rigid floor would give an impulse spike, a spring
        // floor a bounded one: both engines stop it within a few m·g.
        assert!(peak > 1.2 * weight && peak < 10.0 * weight, "peak {peak}");
        heights.push(z);
    }
    // Both soles flat on the floor: the pelvis at the same height to the penetrations' difference.
    let dz = (heights[0] - heights[1]).abs();
    println!("pelvis heights differ by {:.3} mm", dz * 1e3);
    assert!(dz < 1e-3, "{dz} m");
}

#[test]
fn a_free_spin_keeps_its_momentum_to_the_integrators_order() {
    // No gravity, off the floor, no torques: linear and angular momentum are constant. MuJoCo's
    // Euler integrator is semi-implicit Euler, first order: halving the step halves the drift.
    let cfg = PlantConfig::checked_in().unwrap();
    let drift = |dt: f64| {
        let mut r = Robot::new(PRIMUS_URDF, &cfg).unwrap();
        r.plant.model.gravity = Vector3::zeros();
        r.plant.use_engine(EngineKind::Mujoco, &cfg, dt).unwrap();
        r.plant.state.base_pos.z += 1.0;
        r.plant.state.v[0] = 0.5;
        r.plant.state.v[1] = 1.0;
        r.plant.state.v[2] = 2.0;
        for (j, v) in r.plant.state.v.iter_mut().skip(6).enumerate() {
            *v = 0.3 * ((j as f64) * 0.7).cos();
        }
        let n = r.plant.model.n_joints();
        let h0 = algorithms::momentum(&r.plant.model, &r.plant.state, &mut r.plant.ws);
        for _ in 0..(0.5 / dt).round() as usize {
            assert!(r.plant.step(dt, &vec![0.0; n]));
        }
        let h1 = algorithms::momentum(&r.plant.model, &r.plant.state, &mut r.plant.ws);
        let ang =
            (h1.fixed_rows::<3>(0) - h0.fixed_rows::<3>(0)).norm() / h0.fixed_rows::<3>(0).norm();
        let lin = (h1.fixed_rows::<3>(3) - h0.fixed_rows::<3>(3)).norm();
        (ang, lin)
    };
    let (a1, l1) = drift(1e-4);
    let (a2, l2) = drift(5e-5);
    println!(
        "free spin, 0.5 s: angular momentum drift {a1:.2e} at 10 kHz, {a2:.2e} at 20 kHz (ratio {:.2}); linear {l1:.1e}, {l2:.1e} kg·m/s",
        a1 / a2
    );
    assert!(a2 < 1e-2, "{a2}");
    assert!((1.6..2.4).contains(&(a1 / a2)), "first order: {}", a1 / a2);
    // Linear momentum too: semi-implicit Euler in the free joint's coordinates keeps it only to
    // first order while the spinning base turns its velocity.
    assert!(l2 < 1e-2 && (1.6..2.4).contains(&(l1 / l2)), "{l1} {l2}");
}

fn standing(engine: EngineKind, seconds: f64) -> host_sim::closed_loop::ClosedLoop {
    let a = PushArgs {
        pushes: vec![],
        after_s: seconds,
        plant: PlantArgs {
            engine,
            ..PlantArgs::default()
        },
        ..PushArgs::default()
    };
    let (cl, o) = run_push(&a).unwrap();
    assert!(o.recovered, "{} standing", engine.name());
    cl
}

#[test]
fn the_firmware_stands_ten_seconds_alike_on_both_engines() {
    let mut com = Vec::new();
    for engine in ENGINES {
        let cl = standing(engine, 10.0);
        let log = &cl.log;
        let first = log.iter().find(|s| s.t >= 1.0).unwrap();
        let last = log.last().unwrap();
        let drift =
            ((last.com[0] - first.com[0]).powi(2) + (last.com[1] - first.com[1]).powi(2)).sqrt();
        let weight = cl.hal.robot.plant.model.total_mass() * 9.81;
        let tail: Vec<_> = log.iter().filter(|s| s.t >= last.t - 1.0).collect();
        let fz = tail
            .iter()
            .map(|s| s.foot_fz[0] + s.foot_fz[1])
            .sum::<f64>()
            / tail.len() as f64;
        println!(
            "{:>6}: 10 s standing, COM drift {:.2} mm from 1 s on, COM height {:.4} m, feet carry {:+.2} % of m·g over the last second",
            engine.name(),
            drift * 1e3,
            last.com[2],
            100.0 * (fz / weight - 1.0)
        );
        assert!(drift < 5e-3, "{}: COM drift {drift} m", engine.name());
        assert!(
            (fz / weight - 1.0).abs() < 0.01,
            "{}: {fz} N",
            engine.name()
        );
        com.push(last.com);
    }
    let d: f64 = (0..3)
        .map(|i| (com[0][i] - com[1][i]).powi(2))
        .sum::<f64>()
        .sqrt();
    println!("engines' final COMs {:.2} mm apart", d * 1e3);
    assert!(d < 5e-3, "{d} m");
}

#[test]
fn the_demo_push_and_a_backward_push_are_recovered_on_mujoco() {
    for heading in [0.0, 180.0] {
        let a = PushArgs {
            plant: PlantArgs {
                engine: EngineKind::Mujoco,
                physics_hz: 10_000,
                ..PlantArgs::default()
            },
            ..PushArgs::with_push(Push {
                heading_deg: heading,
                ..PushArgs::default().push()
            })
        };
        let (cl, o) = run_push(&a).unwrap();
        println!("mujoco, 10 kHz: {}", host_sim::push::describe(&a, &o));
        assert!(o.recovered && o.steps >= 1, "heading {heading}: {o:?}");
        assert_eq!(cl.hal.rejected_commands(), 0);
        assert!(
            cl.log
                .iter()
                .all(|s| s.valve_opening.iter().all(|v| v.is_finite()))
        );
    }
}

#[test]
fn both_engines_write_the_same_channels() {
    let dir = std::env::temp_dir().join(format!("mujoco-channels-{}", std::process::id()));
    let mut headers = Vec::new();
    let mut topics = Vec::new();
    for engine in ENGINES {
        let a = PushArgs {
            after_s: 0.5,
            plant: PlantArgs {
                engine,
                ..PlantArgs::default()
            },
            ..PushArgs::default()
        };
        let (cl, _) = run_push(&a).unwrap();
        let out = dir.join(engine.name());
        write_outputs(&cl, &out).unwrap();
        let csv = std::fs::read_to_string(out.join("run.csv")).unwrap();
        headers.push(csv.lines().next().unwrap().to_string());
        let bytes = std::fs::read(out.join("run.mcap")).unwrap();
        let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
        let mut t: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
        t.sort();
        topics.push(t);
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(headers[0], headers[1]);
    assert_eq!(topics[0], topics[1]);
    println!(
        "{} CSV columns, MCAP topics {:?}",
        headers[0].split(',').count(),
        topics[0]
    );
    assert!(headers[0].split(',').count() > 70 && topics[0].len() >= 5);
}

#[test]
fn a_floor_step_raises_the_landing_foots_floor_on_both_engines() {
    // The demo push with the floor 2 cm higher wherever a foot next lands: the stepping foot
    // ends on the raised floor, the stance foot on the old one, on either engine.
    for engine in ENGINES {
        let a = PushArgs {
            plant: PlantArgs {
                engine,
                ..PlantArgs::default()
            },
            ..PushArgs::default()
        };
        let (mut cl, seconds) = host_sim::push::setup_push(&a).unwrap();
        cl.hal.faults.floor_step = Some(host_sim::faults::FloorStep {
            height_m: 0.02,
            from_s: 1.0,
        });
        cl.run(seconds).unwrap();
        let o = cl.outcome();
        let z = cl.hal.robot.feet_lowest_z();
        println!(
            "{:>6}: 2 cm floor step, {} with {} step(s); feet's lowest corners at {:.4} and {:.4} m",
            engine.name(),
            if o.recovered { "recovered" } else { "fell" },
            o.steps,
            z[0],
            z[1]
        );
        assert!(o.recovered && o.steps >= 1, "{}", engine.name());
        let mut z = z;
        z.sort_by(f64::total_cmp);
        assert!(z[0].abs() < 1e-3 && (z[1] - 0.02).abs() < 1e-3, "{z:?}");
    }
}

#[test]
fn a_push_off_the_com_changes_the_momentum_alike_on_both_engines() {
    // No gravity, off the floor: a push's impulse is the linear momentum's change, and its moment
    // about the world origin the angular momentum's, on either engine (MuJoCo takes the push as a
    // force and torque about the body's COM, `xfrc_applied`).
    let cfg = PlantConfig::checked_in().unwrap();
    let mut change = Vec::new();
    for engine in ENGINES {
        let mut r = Robot::new(PRIMUS_URDF, &cfg).unwrap();
        r.plant.model.gravity = Vector3::zeros();
        r.plant.use_engine(engine, &cfg, DT).unwrap();
        r.plant.state.base_pos.z += 1.0;
        let pelvis = r.plant.model.body_of("pelvis").unwrap();
        r.pushes.push(host_sim::robot::AppliedForce {
            body: pelvis,
            point: Vector3::new(-0.11, 0.03, 0.05),
            force_n: Vector3::new(230.0, 40.0, -30.0),
            start_s: 0.0,
            duration_s: 0.1,
        });
        let n = r.plant.model.n_joints();
        let h0 = algorithms::momentum(&r.plant.model, &r.plant.state, &mut r.plant.ws);
        for _ in 0..(0.1 / DT).round() as usize {
            assert!(r.step(DT, &vec![0.0; n]));
        }
        let h1 = algorithms::momentum(&r.plant.model, &r.plant.state, &mut r.plant.ws);
        let dh = h1 - h0;
        println!(
            "{:>6}: momentum change [angular; linear] {:.4?}, reported impulse {:.4?}",
            engine.name(),
            dh.as_slice(),
            r.applied_impulse_ns.as_slice()
        );
        let dp = Vector3::new(dh[3], dh[4], dh[5]);
        assert!((dp - r.applied_impulse_ns).norm() < 1e-3 * r.applied_impulse_ns.norm());
        change.push(dh);
    }
    let rel = (change[0] - change[1]).norm() / change[0].norm();
    println!("engines' momentum changes differ by {rel:.2e} of their size");
    assert!(rel < 1e-3, "{rel}");
}
