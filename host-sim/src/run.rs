//! Runs a scenario on the simulated robot and logs every channel.

use crate::config::PlantConfig;
use crate::robot::Robot;
use crate::scenario::Scenario;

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

    /// CSV text.
    pub fn csv(&self) -> String {
        let mut s = self.header.join(",");
        s.push('\n');
        for r in &self.rows {
            s.push_str(
                &r.iter()
                    .map(|v| format!("{v}"))
                    .collect::<Vec<_>>()
                    .join(","),
            );
            s.push('\n');
        }
        s
    }
}

/// Simulates `scenario`; `progress(t)` is called at every log row.
pub fn run(
    urdf: &str,
    cfg: &PlantConfig,
    scenario: &Scenario,
    mut progress: impl FnMut(f64),
) -> Result<Log, String> {
    let mut robot = Robot::new(urdf, cfg).map_err(|e| e.to_string())?;
    for p in &scenario.pushes {
        robot.add_push(p)?;
    }
    let q0 = robot.nominal(cfg);
    let n = q0.len();
    let names: Vec<String> = robot
        .plant
        .model
        .joint_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let mut header: Vec<String> = [
        "time (s)",
        "com_x (m)",
        "com_y (m)",
        "com_z (m)",
        "cop_x (m)",
        "cop_y (m)",
        "base_x (m)",
        "base_y (m)",
        "base_z (m)",
    ]
    .map(String::from)
    .to_vec();
    header.extend(
        [
            "fz_left (N)",
            "fz_right (N)",
            "push_x (N)",
            "push_y (N)",
            "push_z (N)",
        ]
        .map(String::from),
    );
    for nm in &names {
        header.push(format!("q_{nm} (rad)"));
    }
    for nm in &names {
        header.push(format!("tau_{nm} (N·m)"));
    }
    for nm in &names {
        header.push(format!("valve_{nm} (1)"));
    }
    for nm in &names {
        header.push(format!("load_{nm} (N)"));
        header.push(format!("pa_{nm} (Pa)"));
        header.push(format!("pb_{nm} (Pa)"));
    }
    header.extend(["base_qw (1)", "base_qx (1)", "base_qy (1)", "base_qz (1)"].map(String::from));
    header.extend(
        [
            "base_wx (rad/s)",
            "base_wy (rad/s)",
            "base_wz (rad/s)",
            "base_vx (m/s)",
            "base_vy (m/s)",
            "base_vz (m/s)",
        ]
        .map(String::from),
    );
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
            let com = robot.com();
            let ([cx, cy], [fz_left, fz_right]) = robot.ground_cop();
            let t = robot.plant.time_s;
            let push = robot.active_push_force();
            let b = robot.plant.state.base_pos;
            let mut row = vec![
                t, com.x, com.y, com.z, cx, cy, b.x, b.y, b.z, fz_left, fz_right, push.x, push.y,
                push.z,
            ];
            row.extend(robot.plant.state.q.iter());
            row.extend(&tau_log);
            row.extend(&valve);
            for a in &robot.actuators {
                row.extend([a.force_n, a.p_a, a.p_b]);
            }
            let qr = robot.plant.state.base_rot;
            row.extend([qr.w, qr.i, qr.j, qr.k]);
            row.extend(robot.plant.state.v.iter().take(6));
            rows.push(row);
            progress(t);
            if k % (every * 8) == 0 {
                skeleton.push((t, robot.body_origins()));
            }
        }
        if k < steps && !robot.step(dt, &valve) {
            return Err(format!(
                "the simulation became singular at t = {:.4} s",
                robot.plant.time_s
            ));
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
