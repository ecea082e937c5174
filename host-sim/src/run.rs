//! Runs a scenario on the simulated robot and logs every channel.

use crate::config::PlantConfig;
use crate::error::Error;
use crate::robot::Robot;
use crate::scenario::Scenario;
use nalgebra::Vector3;

/// Logged at this rate (Hz).
pub const LOG_HZ: f64 = 400.0;

/// The log of a run: one row per 1/LOG_HZ.
#[derive(Debug, Clone, Default)]
pub struct Log {
    /// Column names with units.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<f64>>,
    /// Impulse applied by the pushes (N·s, world).
    pub impulse_ns: [f64; 3],
    /// Foot corner positions at the end (for footprints), world.
    pub footprints: Vec<[f64; 2]>,
    /// Body origins (world, m) at 50 Hz for the animation, with each body's parent index.
    pub skeleton: Vec<(f64, Vec<[f64; 3]>)>,
    /// Parent body of each body (`usize::MAX` for the base).
    pub parents: Vec<usize>,
}

impl Log {
    /// Column index by name prefix (before the unit).
    pub fn col(&self, name: &str) -> Option<usize> {
        self.header
            .iter()
            .position(|h| h.split(' ').next() == Some(name))
    }

    /// CSV text (each value as `{}` prints it: the shortest text that reads back to the bit).
    pub fn csv(&self) -> String {
        use std::fmt::Write;
        let mut s = self.header.join(",");
        s.push('\n');
        // Formatted in place: a String per value and a Vec per row were half its instructions
        // (callgrind, `push --after 2`: 137 M, now 69 M; the same bytes).
        s.reserve(self.rows.len() * self.header.len() * 12);
        for r in &self.rows {
            for (k, v) in r.iter().enumerate() {
                if k > 0 {
                    s.push(',');
                }
                // Writing into a String cannot fail.
                let _ = write!(s, "{v}");
            }
            s.push('\n');
        }
        s
    }
}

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
        let (kp, kd, _) = crate::robot::PD_STAND_GAINS;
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
