//! Sensor frames and their sources.

use crate::clock::Instant;
use crate::{ErrorType, N_FEET, N_JOINTS};

/// Hip-mounted IMU sample, in the IMU's own frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImuSample {
    /// Orientation of the IMU in the world frame as a unit quaternion (w, x, y, z).
    pub orientation_wxyz: [f32; 4],
    /// Angular rate (rad/s), IMU frame.
    pub angular_rate_rps: [f32; 3],
    /// Specific force (acceleration minus gravity, as an accelerometer reads it) (m/s²), IMU frame.
    pub accel_mps2: [f32; 3],
}

/// A 6-axis force/torque reading at a foot sensor, in the foot frame (sole centre, z up).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force the ground exerts on the foot (N).
    pub force_n: [f32; 3],
    /// Torque about the sensor origin (N·m).
    pub torque_nm: [f32; 3],
}

/// Everything the 400 Hz balance loop reads in one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorFrame {
    /// Sequence number, incremented by one per new frame (wraps).
    pub seq: u32,
    /// When the frame was sampled, on the controller's clock.
    pub stamp: Instant,
    /// Joint angles from the potentiometers (rad), in [`crate::JOINT_NAMES`] order. There are no
    /// velocity sensors: velocities are the controller's filtered differences.
    pub joint_position_rad: [f32; N_JOINTS],
    /// Joint loads from the piston load cells (N) (linear actuator force).
    pub joint_load_n: [f32; N_JOINTS],
    /// The hip IMU.
    pub imu: ImuSample,
    /// Foot force/torque sensors, indexed by [`crate::Side::index`].
    pub feet: [Wrench; N_FEET],
}

/// Raw joint loads for the 5 kHz servo loop, in load-cell counts (the scale per joint is part of
/// the joint loop's configuration).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LoadFrame {
    /// Sequence number, incremented by one per new frame (wraps).
    pub seq: u32,
    /// Signed load-cell counts per joint.
    pub load_counts: [i32; N_JOINTS],
}

/// A source of full sensor frames.
///
/// Contract: `read` fills `frame` with the newest complete frame and returns `Ok` only if that
/// frame is new since the previous successful `read` (otherwise `Err` of kind
/// [`crate::ErrorKind::Stale`]). Values may be non-finite if a sensor fails; the caller checks.
/// On `Err` the content of `frame` is unspecified but initialised.
pub trait SensorSource: ErrorType {
    /// Reads the newest frame.
    fn read(&mut self, frame: &mut SensorFrame) -> Result<(), Self::Error>;
}

impl<T: SensorSource + ?Sized> SensorSource for &mut T {
    fn read(&mut self, frame: &mut SensorFrame) -> Result<(), Self::Error> {
        T::read(self, frame)
    }
}

/// A source of raw joint loads for the fast servo loop. Same freshness contract as
/// [`SensorSource`].
pub trait LoadSource: ErrorType {
    /// Reads the newest load frame.
    fn read_loads(&mut self, frame: &mut LoadFrame) -> Result<(), Self::Error>;
}

impl<T: LoadSource + ?Sized> LoadSource for &mut T {
    fn read_loads(&mut self, frame: &mut LoadFrame) -> Result<(), Self::Error> {
        T::read_loads(self, frame)
    }
}
