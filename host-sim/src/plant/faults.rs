//! Faults and departures from the model injected on the plant's side of the HAL: what a valve,
//! a load cell, the IMU, a foot's F/T sensor or the floor does that the controller's model does
//! not expect. `sim_hal::SimHal::faults` holds them; each is off by default, and a run
//! without any is bit for bit the run without this module.
//!
//! Times are simulated seconds from the start of the run. Sensor faults act where the sensor is
//! read, so both the 5 kHz load loop and the (delayed) 400 Hz frames see them.

use hal::sensors::SensorFrame;
use hal::{N_JOINTS, Side};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// A valve whose spool stops following its commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StuckValve {
    /// HAL joint.
    pub joint: usize,
    /// The opening it holds (fraction of full opening, ±1).
    pub opening: f64,
    /// From (s).
    pub from_s: f64,
}

/// A load cell that keeps reporting the value it had.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StuckLoadCell {
    /// HAL joint.
    pub joint: usize,
    /// From (s): it reports its reading of this moment from then on.
    pub from_s: f64,
}

/// An IMU whose rate and orientation go wrong from a moment on: a bias step, and a drift that
/// grows the orientation error at a constant rate (the gyro bias that would cause it is added to
/// the rate too).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuFault {
    /// From (s).
    pub from_s: f64,
    /// Rate bias step, base frame (rad/s).
    pub rate_bias_rps: [f64; 3],
    /// Orientation error step about the base's x (roll) and y (pitch) axes (rad).
    pub tilt_rad: [f64; 2],
    /// Orientation error growth about x and y (rad/s).
    pub tilt_drift_rps: [f64; 2],
}

/// A foot F/T sensor that reads zero (no load) over an interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FtDropout {
    /// The foot.
    pub side: Side,
    /// From (s).
    pub from_s: f64,
    /// Until (s).
    pub until_s: f64,
}

/// The floor under a foot at another height from where it next lands: under each foot, the first
/// time after `from_s` that it is off the floor (and, for a higher floor, above the new height).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorStep {
    /// New floor height (m; positive: the foot lands early, negative: late).
    pub height_m: f64,
    /// Armed from (s).
    pub from_s: f64,
}

/// Every fault of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Valve null bias per HAL joint (fraction of full opening), added to every command.
    pub valve_bias: [f64; N_JOINTS],
    /// A stuck valve.
    pub stuck_valve: Option<StuckValve>,
    /// A stuck load cell.
    pub stuck_load_cell: Option<StuckLoadCell>,
    /// An IMU fault.
    pub imu: Option<ImuFault>,
    /// An F/T dropout.
    pub ft_dropout: Option<FtDropout>,
    /// A floor step under the landing foot.
    pub floor_step: Option<FloorStep>,
}

/// What the faults have done so far.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FaultState {
    /// The stuck load cell's frozen reading (N), once it has stuck.
    pub stuck_load_n: Option<f32>,
    /// Whether the floor under each foot (left, right) has moved.
    pub floor_moved: [bool; 2],
}

impl Faults {
    /// Whether any sensor fault is set (the frame needs no change otherwise).
    pub fn touches_sensors(&self) -> bool {
        self.stuck_load_cell.is_some() || self.imu.is_some() || self.ft_dropout.is_some()
    }

    /// Applies the sensor faults active at `t` (s) to a frame just sampled.
    pub fn corrupt_frame(&self, state: &mut FaultState, t: f64, f: &mut SensorFrame) {
        if let Some(s) = self.stuck_load_cell.filter(|s| t >= s.from_s) {
            let j = s.joint.min(N_JOINTS - 1);
            let v = *state.stuck_load_n.get_or_insert(f.joint_load_n[j]);
            f.joint_load_n[j] = v;
        }
        if let Some(imu) = self.imu.filter(|i| t >= i.from_s) {
            let dt = t - imu.from_s;
            let roll = imu.tilt_rad[0] + imu.tilt_drift_rps[0] * dt;
            let pitch = imu.tilt_rad[1] + imu.tilt_drift_rps[1] * dt;
            let [w, x, y, z] = f.imu.orientation_wxyz.map(f64::from);
            let q = UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z))
                * UnitQuaternion::from_scaled_axis(Vector3::new(roll, pitch, 0.0));
            f.imu.orientation_wxyz = [q.w as f32, q.i as f32, q.j as f32, q.k as f32];
            let bias = [
                imu.rate_bias_rps[0] + imu.tilt_drift_rps[0],
                imu.rate_bias_rps[1] + imu.tilt_drift_rps[1],
                imu.rate_bias_rps[2],
            ];
            for (r, b) in f.imu.angular_rate_rps.iter_mut().zip(bias) {
                *r += b as f32;
            }
        }
        if let Some(d) = self.ft_dropout.filter(|d| t >= d.from_s && t < d.until_s) {
            let w = &mut f.feet[d.side.index()];
            w.force_n = [0.0; 3];
            w.torque_nm = [0.0; 3];
        }
    }
}
