//! The contract between the balance controller and the robot.
//!
//! Small capability traits in the embedded-hal style: a monotonic [`clock::Clock`], a
//! [`sensors::SensorSource`] of full sensor frames for the 400 Hz balance loop, a
//! [`sensors::LoadSource`] of raw joint loads for the 5 kHz servo, and a [`valves::ValveSink`]
//! for per-joint valve commands. Every fallible trait has an associated error type that reports an
//! [`ErrorKind`]; a missing, stale or corrupt frame is an error the controller handles, never a
//! panic. Frame types are fixed size, sized by the consts below; nothing here allocates.
//!
//! Implementations: `host-sim` (the simulated plant) implements these traits on the host; an MCU
//! image implements them over its peripherals or a serial link.
#![cfg_attr(not(test), no_std)]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )
)]

pub mod clock;
pub mod link;
pub mod sensors;
pub mod valves;

/// Actuated joints: per leg hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll (6 × 2),
/// then torso pitch, roll, yaw (3). The arms are not actuated by this controller.
pub const N_JOINTS: usize = 15;

/// Feet carrying a 6-axis force/torque sensor.
pub const N_FEET: usize = 2;

/// Joint names in frame order.
pub const JOINT_NAMES: [&str; N_JOINTS] = [
    "l_hip_yaw",
    "l_hip_roll",
    "l_hip_pitch",
    "l_knee",
    "l_ankle_pitch",
    "l_ankle_roll",
    "r_hip_yaw",
    "r_hip_roll",
    "r_hip_pitch",
    "r_knee",
    "r_ankle_pitch",
    "r_ankle_roll",
    "torso_pitch",
    "torso_roll",
    "torso_yaw",
];

/// A foot / side of the robot. Index into per-foot arrays with [`Side::index`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The left foot (+y in the robot frame).
    Left,
    /// The right foot (−y in the robot frame).
    Right,
}

impl Side {
    /// Both feet, in index order (left, right).
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    /// Position in per-foot arrays: left 0, right 1.
    pub const fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }

    /// The other foot.
    pub const fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

/// What went wrong, independent of the implementation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// No data arrived within the deadline.
    Timeout,
    /// The newest frame is older than the caller's tolerance or repeats the last sequence number.
    Stale,
    /// A frame failed its integrity check (checksum, framing, sequence order).
    Corrupt,
    /// A value is outside the range the hardware can report or accept.
    OutOfRange,
    /// The device or link is not there.
    Disconnected,
    /// Anything else.
    Other,
}

/// An error that reports its [`ErrorKind`].
pub trait Error: core::fmt::Debug {
    /// The kind of this error.
    fn kind(&self) -> ErrorKind;
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

/// The error type of a capability.
pub trait ErrorType {
    /// The error returned by this capability's fallible methods.
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sides_index_and_swap() {
        assert_eq!(Side::Left.index(), 0);
        assert_eq!(Side::Right.index(), 1);
        assert_eq!(Side::Left.other(), Side::Right);
        assert_eq!(JOINT_NAMES.len(), N_JOINTS);
    }
}
