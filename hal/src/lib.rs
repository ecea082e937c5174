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
//! image implements them over its peripherals or a serial link (whose framing and payload
//! encoding are `firmware::link`, not part of this contract).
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
pub mod sensors;
pub mod valves;

/// The joint servos' rate (Hz): each servo tick reads a [`sensors::LoadFrame`] and writes a
/// [`valves::ValveCommand`] (the paper's 5 kHz load loop, eqs. 34-35).
pub const SERVO_HZ: u32 = 5_000;
/// The balance loop's rate (Hz): each balance tick reads a [`sensors::SensorFrame`] (the paper's
/// 400 Hz controller). 12.5 servo ticks per balance tick: the two loops are scheduled on a
/// common clock (in host-sim its physics steps, a multiple of both rates).
pub const BALANCE_HZ: u32 = 400;

/// Actuated joints: per leg hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll (6 × 2),
/// then torso pitch, roll, yaw (3). The arms are not actuated by this controller.
pub const N_JOINTS: usize = 15;

/// Joints per leg, in frame order: hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll.
pub const LEG_JOINTS: usize = 6;

/// The torso's joints (pitch, roll, yaw), after both legs.
pub const TORSO_JOINTS: core::ops::Range<usize> = 2 * LEG_JOINTS..N_JOINTS;

/// The frame indices of a leg's joints (the left leg's first).
pub const fn leg_joints(side: Side) -> core::ops::Range<usize> {
    let first = side.index() * LEG_JOINTS;
    first..first + LEG_JOINTS
}

/// The leg a joint belongs to (`None` for the torso's joints).
pub const fn leg_of(joint: usize) -> Option<Side> {
    match joint / LEG_JOINTS {
        0 => Some(Side::Left),
        1 => Some(Side::Right),
        _ => None,
    }
}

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

/// A foot / side of the robot. Index into per-foot arrays with [`Side::index`]. (The default,
/// left, only fills zeroed records.)
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Side {
    /// The left foot (+y in the robot frame).
    #[default]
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

    /// The layout's names agree with the joint names: each leg's range holds exactly its side's
    /// joints, the torso's range the torso's, and `leg_of` inverts `leg_joints`.
    #[test]
    fn joint_layout_matches_the_joint_names() {
        for (side, prefix) in [(Side::Left, "l_"), (Side::Right, "r_")] {
            let leg: [usize; LEG_JOINTS] = core::array::from_fn(|k| leg_joints(side).start + k);
            for j in 0..N_JOINTS {
                let in_leg = leg.contains(&j);
                assert_eq!(in_leg, JOINT_NAMES[j].starts_with(prefix), "joint {j}");
                assert_eq!(leg_of(j) == Some(side), in_leg, "joint {j}");
            }
        }
        for j in 0..N_JOINTS {
            let torso = TORSO_JOINTS.contains(&j);
            assert_eq!(torso, JOINT_NAMES[j].starts_with("torso_"), "joint {j}");
            assert_eq!(leg_of(j).is_none(), torso, "joint {j}");
        }
    }
}
