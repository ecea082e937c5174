//! Runs a scenario on the simulated robot and logs every channel.

use crate::error::Error;
use crate::harness::scenario::Scenario;
use crate::plant::config::PlantConfig;
use crate::plant::robot::Robot;
use nalgebra::Vector3;

/// Logged at this rate (Hz).
pub const LOG_HZ: f64 = 400.0;

pub use crate::output::log::Log;

/// What a log row is read from besides the robot: the values computed once per sample.
struct Sample<'a> {
    com: Vector3<f64>,
    cop: [f64; 2],
    fz: [f64; 2],
    push: Vector3<f64>,
    /// The stand PD's joint torques (N·m) and the valve commands, per joint.
    tau: &'a [f64],
    valve: &'a [f64],
}

/// How a column's value is read at a sample.
type Read = Box<dyn Fn(&Robot, &Sample<'_>) -> f64>;

/// One column of the log: its name, its unit and how its value is read.
struct Column {
    name: String,
    unit: &'static str,
    value: Read,
}

fn column(
    name: impl Into<String>,
    unit: &'static str,
    value: impl Fn(&Robot, &Sample<'_>) -> f64 + 'static,
) -> Column {
    Column {
        name: name.into(),
        unit,
        value: Box::new(value),
    }
}

/// The log's columns, in order: COM, COP, base position, normal forces, push, then per joint
/// angle, torque, valve, load and chamber pressures, then the base's orientation and velocity.
fn columns(robot: &Robot) -> Vec<Column> {
    let mut c = vec![
        column("time", "s", |r, _| r.plant.time_s),
        column("com_x", "m", |_, s| s.com.x),
        column("com_y", "m", |_, s| s.com.y),
        column("com_z", "m", |_, s| s.com.z),
        column("cop_x", "m", |_, s| s.cop[0]),
        column("cop_y", "m", |_, s| s.cop[1]),
        column("base_x", "m", |r, _| r.plant.state.base_pos.x),
        column("base_y", "m", |r, _| r.plant.state.base_pos.y),
        column("base_z", "m", |r, _| r.plant.state.base_pos.z),
        column("fz_left", "N", |_, s| s.fz[0]),
        column("fz_right", "N", |_, s| s.fz[1]),
        column("push_x", "N", |_, s| s.push.x),
        column("push_y", "N", |_, s| s.push.y),
        column("push_z", "N", |_, s| s.push.z),
    ];
    let names: Vec<String> = robot
        .plant
        .model
        .joint_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    for (j, nm) in names.iter().enumerate() {
        c.push(column(format!("q_{nm}"), "rad", move |r, _| {
            r.plant.state.q[j]
        }));
    }
    for (j, nm) in names.iter().enumerate() {
        c.push(column(format!("tau_{nm}"), "N·m", move |_, s| s.tau[j]));
    }
    for (j, nm) in names.iter().enumerate() {
        c.push(column(format!("valve_{nm}"), "1", move |_, s| s.valve[j]));
    }
    for (j, nm) in names.iter().enumerate() {
        c.push(column(format!("load_{nm}"), "N", move |r, _| {
            r.actuators[j].force_n
        }));
        c.push(column(format!("pa_{nm}"), "Pa", move |r, _| {
            r.actuators[j].p_a
        }));
        c.push(column(format!("pb_{nm}"), "Pa", move |r, _| {
            r.actuators[j].p_b
        }));
    }
    c.extend([
        column("base_qw", "1", |r, _| r.plant.state.base_rot.w),
        column("base_qx", "1", |r, _| r.plant.state.base_rot.i),
        column("base_qy", "1", |r, _| r.plant.state.base_rot.j),
        column("base_qz", "1", |r, _| r.plant.state.base_rot.k),
    ]);
    let twist = [
        "base_wx", "base_wy", "base_wz", "base_vx", "base_vy", "base_vz",
    ];
    for (k, nm) in twist.into_iter().enumerate() {
        let unit = if k < 3 { "rad/s" } else { "m/s" };
        c.push(column(nm, unit, move |r, _| r.plant.state.v[k]));
    }
    c
}

/// Simulates `scenario`; `progress(t)` is called at every log row.
pub fn run(
    urdf: &str,
    cfg: &PlantConfig,
    scenario: &Scenario,
    mut progress: impl FnMut(f64),
) -> Result<Log, Error> {
    let mut robot = Robot::new(urdf, cfg)?;
    for p in &scenario.pushes {
        robot.add_push(p)?;
    }
    let q0 = robot.nominal(cfg);
    let n = q0.len();
    let columns = columns(&robot);
    let header = columns
        .iter()
        .map(|c| format!("{} ({})", c.name, c.unit))
        .collect();
    let dt = 1.0 / scenario.physics_hz;
    let every = (scenario.physics_hz / LOG_HZ).round().max(1.0) as usize;
    let steps = (scenario.duration_s / dt).round() as usize;
    let mut valve = vec![0.0; n];
    let mut tau_log = vec![0.0; n];
    let mut rows = Vec::with_capacity(steps / every + 1);
    let mut skeleton = Vec::new();
    for k in 0..=steps {
        robot.pd_stand(&q0, &mut valve);
        let (kp, kd) = (
            robot.stand_gains.kp_nm_per_rad,
            robot.stand_gains.kd_nms_per_rad,
        );
        for (j, t) in tau_log.iter_mut().enumerate() {
            *t = kp * (q0[j] - robot.plant.state.q[j]) - kd * robot.plant.state.v[6 + j];
        }
        if k % every == 0 {
            let t = robot.plant.time_s;
            let (cop, fz) = robot.ground_cop();
            let now = Sample {
                com: robot.com(),
                cop,
                fz,
                push: robot.active_push_force(),
                tau: &tau_log,
                valve: &valve,
            };
            let row: Vec<f64> = columns.iter().map(|c| (c.value)(&robot, &now)).collect();
            rows.push(row);
            progress(t);
            if k % (every * 8) == 0 {
                skeleton.push((t, robot.body_origins()));
            }
        }
        if k < steps && !robot.step(dt, &valve) {
            return Err(Error::Singular {
                t_s: robot.plant.time_s,
            });
        }
    }
    let footprints = robot
        .plant
        .contacts
        .position
        .iter()
        .map(|p| [p.x, p.y])
        .collect();
    let i = robot.applied_impulse_ns;
    let parents = robot
        .plant
        .model
        .bodies
        .iter()
        .map(|b| b.parent.unwrap_or(usize::MAX))
        .collect();
    Ok(Log {
        header,
        rows,
        impulse_ns: [i.x, i.y, i.z],
        footprints,
        skeleton,
        parents,
    })
}
