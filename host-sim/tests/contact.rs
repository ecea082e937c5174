//! Ground contact: quiet stance carries m·g, friction holds below μN and lets go above it.

use host_sim::config::PlantConfig;
use host_sim::contact::{ContactParams, ContactPoint, Contacts};
use host_sim::dynamics::algorithms::State;
use host_sim::dynamics::spatial::SVec;
use host_sim::dynamics::{Model, PRIMUS_URDF};
use host_sim::sim::Plant;
use nalgebra::Vector3;

const DT: f64 = 5e-5; // 20 kHz

/// A 20 kg box 0.4 × 0.3 × 0.1 m standing on its four bottom corners.
fn box_plant(params: ContactParams) -> (Plant, f64) {
    let urdf = r#"<robot name="box"><link name="box"><inertial><origin xyz="0 0 0"/><mass value="20"/>
        <inertia ixx="0.1667" ixy="0" ixz="0" iyy="0.2833" iyz="0" izz="0.4167"/></inertial></link></robot>"#;
    let model = Model::from_urdf_str(urdf).unwrap();
    let corners = [(0.2, 0.15), (0.2, -0.15), (-0.2, 0.15), (-0.2, -0.15)]
        .map(|(x, y)| ContactPoint {
            body: 0,
            point: Vector3::new(x, y, -0.05),
        })
        .to_vec();
    let state = State::zero(&model, Vector3::new(0.0, 0.0, 0.05));
    (
        Plant::new(model, state, Contacts::new(corners, params)),
        20.0,
    )
}

/// The checked-in contact parameters.
fn configured() -> ContactParams {
    PlantConfig::checked_in().unwrap().contact
}

fn g() -> f64 {
    9.80665
}

#[test]
fn a_resting_box_carries_its_weight() {
    let (mut p, m) = box_plant(configured());
    let mut sum = 0.0;
    let steps = (1.0 / DT) as usize;
    for k in 0..steps {
        assert!(p.step(DT, &[]));
        if k > steps - 2000 {
            sum += p.contacts.total_normal_force();
        }
    }
    let mean = sum / 1999.0;
    println!(
        "box: mean normal force {mean:.3} N vs m·g = {:.3} N",
        m * g()
    );
    // The figure of docs/plant.md: m·g to 0.01 %.
    assert!((mean - m * g()).abs() < 1e-4 * m * g());
}

#[test]
fn friction_holds_below_mu_n_and_slides_above_it() {
    let params = ContactParams {
        friction: 0.6,
        ..configured()
    };
    let mu_n = 0.6 * 20.0 * g();
    // Below: F = 0.5 μN, the box creeps less than 1 mm/s after settling.
    let (mut p, _) = box_plant(params);
    for _ in 0..(0.5 / DT) as usize {
        p.step(DT, &[]);
    }
    p.external[0] = SVec::new(0.0, 0.0, 0.0, 0.5 * mu_n, 0.0, 0.0);
    for _ in 0..(0.5 / DT) as usize {
        p.step(DT, &[]);
    }
    let x0 = p.state.base_pos.x;
    for _ in 0..(1.0 / DT) as usize {
        p.step(DT, &[]);
    }
    let creep = (p.state.base_pos.x - x0).abs();
    println!("F = 0.5 μN: creep {:.4} mm/s", creep * 1e3);
    // docs/plant.md's "0 mm/s": below 1 μm/s.
    assert!(creep < 1e-6, "creeps {creep} m/s");
    // Above: F = 1.5 μN, it accelerates at (F − μN)/m.
    let (mut p, m) = box_plant(params);
    for _ in 0..(0.5 / DT) as usize {
        p.step(DT, &[]);
    }
    let f = 1.5 * mu_n;
    p.external[0] = SVec::new(0.0, 0.0, 0.0, f, 0.0, 0.0);
    for _ in 0..(0.2 / DT) as usize {
        p.step(DT, &[]);
    }
    let v0 = p.state.v[3];
    let t = 0.5;
    for _ in 0..(t / DT) as usize {
        p.step(DT, &[]);
    }
    let a = (p.state.v[3] - v0) / t;
    let want = (f - mu_n) / m;
    println!("F = 1.5 μN: acceleration {a:.4} m/s² vs (F − μN)/m = {want:.4} m/s²");
    // The figure of docs/plant.md: (F − μN)/m to 0.01 %.
    assert!((a - want).abs() < 1e-4 * want, "{a} vs {want}");
}

#[test]
fn the_robot_in_quiet_stance_carries_its_weight_on_its_foot_corners() {
    // Joints held by a stiff PD (the hydraulic actuators are not built yet), soles on the ground.
    let model = Model::from_urdf_str(PRIMUS_URDF).unwrap();
    let mass = model.total_mass();
    let mut corners = Vec::new();
    for foot in ["l_foot", "r_foot"] {
        let body = model.body_of(foot).unwrap();
        for (x, y) in [
            (0.135, 0.06),
            (0.135, -0.06),
            (-0.095, 0.06),
            (-0.095, -0.06),
        ] {
            corners.push(ContactPoint {
                body,
                point: Vector3::new(x, y, -0.08),
            });
        }
    }
    let state = State::zero(&model, Vector3::new(0.0, 0.0, 1.0));
    let mut p = Plant::new(model, state, Contacts::new(corners, configured()));
    let n = p.model.n_joints();
    let mut tau = vec![0.0; n];
    let steps = (2.0 / DT) as usize;
    let mut sum = 0.0;
    for k in 0..steps {
        for j in 0..n {
            tau[j] = -3000.0 * p.state.q[j] - 60.0 * p.state.v[6 + j];
        }
        assert!(p.step(DT, &tau), "step {k}");
        if k >= steps - 4000 {
            sum += p.contacts.total_normal_force();
        }
    }
    let mean = sum / 4000.0;
    println!(
        "robot: mean normal force {mean:.2} N vs m·g = {:.2} N; pelvis at {:.4} m",
        mass * g(),
        p.state.base_pos.z
    );
    // The figure of docs/plant.md: m·g to 0.01 %.
    assert!((mean - mass * g()).abs() < 1e-4 * mass * g());
    assert!(
        p.contacts.sliding.iter().all(|s| !s),
        "no corner slides in quiet stance"
    );
}
