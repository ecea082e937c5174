//! The run log: one [`Sample`] per 400 Hz balance tick of a closed-loop run, and the [`Log`]
//! table every output is written from (run.csv's columns with their units, the footprints and
//! the skeleton for the animation). The MCAP log, the plots and the animation read only these.

use firmware::controller::Telemetry;

/// One 400 Hz sample of a closed-loop run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// True whole-body COM (world).
    pub com: [f64; 3],
    /// True COM velocity (world).
    pub com_vel: [f64; 3],
    /// True COP of the ground forces (x, y), NaN in flight.
    pub cop: [f64; 2],
    /// True pelvis position.
    pub pelvis: [f64; 3],
    /// True pelvis orientation (unit quaternion w, x, y, z; body to world).
    pub pelvis_rot: [f64; 4],
    /// True foot centres (left, right) (x, y, z).
    pub feet: [[f64; 3]; 2],
    /// True foot yaws (left, right) (rad).
    pub feet_yaw: [f64; 2],
    /// Horizontal ground force on each foot (left, right) (x, y) (N): with `foot_fz`, whether
    /// a foot is inside its friction cone.
    pub foot_fxy: [[f64; 2]; 2],
    /// Height of each foot's lowest sole corner (left, right) (m).
    pub feet_lowest_z: [f64; 2],
    /// Pelvis pitch (rad, positive leaning forward) and roll (rad, positive leaning right).
    pub pelvis_tilt: [f64; 2],
    /// Total normal force per foot (N).
    pub foot_fz: [f64; 2],
    /// Push force being applied (world, N).
    pub push_force: [f64; 3],
    /// What the controller reported.
    pub telemetry: Telemetry,
    /// The plan in force: its COP per horizon sample, where the brain tells.
    pub planned_cop: Option<PlannedCop>,
    /// Joint angles (rad), HAL joint order.
    pub joint_pos: [f64; hal::N_JOINTS],
    /// Joint rates (rad/s), HAL joint order.
    pub joint_speed: [f64; hal::N_JOINTS],
    /// Valve spool positions (fraction of full opening, ±1), HAL joint order.
    pub valve_opening: [f64; hal::N_JOINTS],
}

/// A plan's COP per horizon sample (x, y) (m).
pub type PlannedCop = [[f32; firmware::mpc::planner::N_HORIZON]; 2];

/// The log of a run as a table: one row per logged sample (400 Hz in a closed loop,
/// `harness::run::LOG_HZ` in a scenario run).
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

/// One column of the run log: name, unit, and its value in a sample; `off` is the controller
/// frame's origin in the world (the feet's midpoint at the first loaded sample), added to the
/// controller's positions.
type Column = (&'static str, &'static str, fn(&Sample, [f64; 2]) -> f64);

/// Axis `a` of a position in the controller's frame, in the world (`off`: that frame's origin).
fn world(p: &[f32], a: usize, off: [f64; 2]) -> f64 {
    f64::from(p[a]) + off[a]
}

/// The run log's columns before the joint angles (`q_<joint>`, rad, HAL order).
const COLUMNS: [Column; 61] = [
    ("time", "s", |s, _| s.t),
    ("com_x", "m", |s, _| s.com[0]),
    ("com_y", "m", |s, _| s.com[1]),
    ("com_z", "m", |s, _| s.com[2]),
    ("cop_x", "m", |s, _| s.cop[0]),
    ("cop_y", "m", |s, _| s.cop[1]),
    ("com_vx", "m/s", |s, _| s.com_vel[0]),
    ("com_vy", "m/s", |s, _| s.com_vel[1]),
    ("pelvis_x", "m", |s, _| s.pelvis[0]),
    ("pelvis_y", "m", |s, _| s.pelvis[1]),
    ("pelvis_z", "m", |s, _| s.pelvis[2]),
    ("fz_left", "N", |s, _| s.foot_fz[0]),
    ("fz_right", "N", |s, _| s.foot_fz[1]),
    ("push_x", "N", |s, _| s.push_force[0]),
    ("push_y", "N", |s, _| s.push_force[1]),
    ("push_z", "N", |s, _| s.push_force[2]),
    ("phase", "0-4", |s, _| f64::from(s.telemetry.phase.number())),
    ("com_ref_x", "m", |s, off| {
        world(&s.telemetry.com_ref, 0, off)
    }),
    ("com_ref_y", "m", |s, off| {
        world(&s.telemetry.com_ref, 1, off)
    }),
    ("cop_des_x", "m", |s, off| {
        world(&s.telemetry.cop_desired, 0, off)
    }),
    ("cop_des_y", "m", |s, off| {
        world(&s.telemetry.cop_desired, 1, off)
    }),
    ("com_est_x", "m", |s, off| {
        f64::from(s.telemetry.kalman[0][0]) + off[0]
    }),
    ("com_est_y", "m", |s, off| {
        f64::from(s.telemetry.kalman[1][0]) + off[1]
    }),
    ("comvel_est_x", "m/s", |s, _| {
        f64::from(s.telemetry.kalman[0][1])
    }),
    ("comvel_est_y", "m/s", |s, _| {
        f64::from(s.telemetry.kalman[1][1])
    }),
    ("force_est_x", "N", |s, _| {
        f64::from(s.telemetry.kalman[0][3])
    }),
    ("force_est_y", "N", |s, _| {
        f64::from(s.telemetry.kalman[1][3])
    }),
    ("cop_meas_x", "m", |s, off| {
        world(&s.telemetry.cop_measured, 0, off)
    }),
    ("cop_meas_y", "m", |s, off| {
        world(&s.telemetry.cop_measured, 1, off)
    }),
    ("capture_x", "m", |s, off| {
        world(&s.telemetry.capture_point, 0, off)
    }),
    ("capture_y", "m", |s, off| {
        world(&s.telemetry.capture_point, 1, off)
    }),
    ("footstep_x", "m", |s, off| {
        world(&s.telemetry.footstep, 0, off)
    }),
    ("footstep_y", "m", |s, off| {
        world(&s.telemetry.footstep, 1, off)
    }),
    ("trigger_capture_x", "m", |s, off| {
        world(&s.telemetry.trigger_capture, 0, off)
    }),
    ("trigger_capture_y", "m", |s, off| {
        world(&s.telemetry.trigger_capture, 1, off)
    }),
    ("swing_foot", "0 left 1 right", |s, _| {
        f64::from(u8::from(s.telemetry.swing == hal::Side::Right))
    }),
    (
        "step_region",
        "0 side 1 cross front 2 cross behind",
        |s, _| {
            f64::from(match s.telemetry.region {
                firmware::mpc::StepRegion::Side => 0u8,
                firmware::mpc::StepRegion::CrossFront => 1,
                firmware::mpc::StepRegion::CrossBehind => 2,
            })
        },
    ),
    ("left_x", "m", |s, off| world(&s.telemetry.feet[0], 0, off)),
    ("left_y", "m", |s, off| world(&s.telemetry.feet[0], 1, off)),
    ("right_x", "m", |s, off| world(&s.telemetry.feet[1], 0, off)),
    ("right_y", "m", |s, off| world(&s.telemetry.feet[1], 1, off)),
    ("plans", "1", |s, _| f64::from(s.telemetry.plans)),
    ("safe", "1", |s, _| f64::from(u8::from(s.telemetry.safe))),
    ("foot_left_x", "m", |s, _| s.feet[0][0]),
    ("foot_left_y", "m", |s, _| s.feet[0][1]),
    ("foot_left_z", "m", |s, _| s.feet[0][2]),
    ("foot_right_x", "m", |s, _| s.feet[1][0]),
    ("foot_right_y", "m", |s, _| s.feet[1][1]),
    ("foot_right_z", "m", |s, _| s.feet[1][2]),
    ("foot_left_yaw", "rad", |s, _| s.feet_yaw[0]),
    ("foot_right_yaw", "rad", |s, _| s.feet_yaw[1]),
    ("left_yaw", "rad", |s, _| f64::from(s.telemetry.feet_yaw[0])),
    ("right_yaw", "rad", |s, _| {
        f64::from(s.telemetry.feet_yaw[1])
    }),
    ("fx_left", "N", |s, _| s.foot_fxy[0][0]),
    ("fy_left", "N", |s, _| s.foot_fxy[0][1]),
    ("fx_right", "N", |s, _| s.foot_fxy[1][0]),
    ("fy_right", "N", |s, _| s.foot_fxy[1][1]),
    ("sole_low_left_z", "m", |s, _| s.feet_lowest_z[0]),
    ("sole_low_right_z", "m", |s, _| s.feet_lowest_z[1]),
    ("pelvis_pitch", "rad", |s, _| s.pelvis_tilt[0]),
    ("pelvis_roll", "rad", |s, _| s.pelvis_tilt[1]),
];

/// The run log's table (run.csv): its header (name and unit of each column, then the 15 joint
/// angles `q_<joint>`, rad) and a row per sample. The controller's estimates and references live
/// in its own frame (origin between the feet at start-up); they are shifted by that origin's
/// world position so they overlay the plant's columns.
pub fn run_log_table(samples: &[Sample]) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut header: Vec<String> = COLUMNS
        .iter()
        .map(|(name, unit, _)| format!("{name} ({unit})"))
        .collect();
    header.extend(hal::JOINT_NAMES.map(|n| format!("q_{n} (rad)")));
    // The controller's frame: origin at the feet's midpoint at the first sample.
    let off = samples
        .iter()
        .find(|s| s.foot_fz[0] + s.foot_fz[1] > 100.0)
        .map_or([0.0; 2], |s| {
            [
                0.5 * (s.feet[0][0] + s.feet[1][0]),
                0.5 * (s.feet[0][1] + s.feet[1][1]),
            ]
        });
    let rows = samples
        .iter()
        .map(|s| {
            COLUMNS
                .iter()
                .map(|(_, _, value)| value(s, off))
                .chain(s.joint_pos)
                .collect()
        })
        .collect();
    (header, rows)
}
