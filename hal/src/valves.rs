//! Valve commands and their sink.

use crate::{ErrorType, N_JOINTS};

/// Full-scale valve command: ±`VALVE_FULL_SCALE` counts is the fully open spool in either
/// direction.
pub const VALVE_FULL_SCALE: i16 = 32_000;

/// One command for every joint's servo valve, and for its isolation valves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ValveCommand {
    /// Sequence number, incremented by one per command (wraps).
    pub seq: u32,
    /// Valve command per joint in counts, within ±[`VALVE_FULL_SCALE`].
    pub valve_counts: [i16; N_JOINTS],
    /// Isolation (load-holding) valves, bit `j` for joint `j`: a set bit closes the valves
    /// between joint `j`'s servo valve and its cylinder, sealing both chambers, so the joint holds
    /// its angle (up to the oil's compliance and the cross-piston leakage) whatever its servo
    /// valve's spool does. A clear bit (the default) leaves the servo valve in charge. Bits at
    /// and above [`N_JOINTS`] must be clear.
    pub isolate: u16,
}

impl ValveCommand {
    /// True if every command lies within ±[`VALVE_FULL_SCALE`] and no isolation bit names a
    /// joint beyond [`N_JOINTS`].
    pub fn in_range(&self) -> bool {
        let counts = self
            .valve_counts
            .iter()
            .all(|v| (-VALVE_FULL_SCALE..=VALVE_FULL_SCALE).contains(v));
        counts && self.isolate >> N_JOINTS == 0
    }

    /// Whether joint `j`'s isolation valves are commanded closed.
    pub fn isolated(&self, j: usize) -> bool {
        j < N_JOINTS && self.isolate >> j & 1 == 1
    }
}

/// A sink for valve commands.
///
/// Contract: `write` sends the command to every joint at once, or none (`Err`); a command out of
/// range is rejected with [`crate::ErrorKind::OutOfRange`] and the previous one stays in force.
pub trait ValveSink: ErrorType {
    /// Sends a command.
    fn write(&mut self, cmd: &ValveCommand) -> Result<(), Self::Error>;
}

impl<T: ValveSink + ?Sized> ValveSink for &mut T {
    fn write(&mut self, cmd: &ValveCommand) -> Result<(), Self::Error> {
        T::write(self, cmd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_check() {
        let mut c = ValveCommand::default();
        assert!(c.in_range());
        c.valve_counts[3] = VALVE_FULL_SCALE;
        assert!(c.in_range());
        c.valve_counts[3] = -VALVE_FULL_SCALE - 1;
        assert!(!c.in_range());
    }

    #[test]
    fn isolation_bits_name_joints() {
        let mut c = ValveCommand {
            isolate: 1 << 3 | 1 << (N_JOINTS - 1),
            ..ValveCommand::default()
        };
        assert!(c.in_range());
        let set: Vec<usize> = (0..N_JOINTS + 2).filter(|j| c.isolated(*j)).collect();
        assert_eq!(set, [3, N_JOINTS - 1]);
        c.isolate |= 1 << N_JOINTS;
        assert!(!c.in_range(), "a bit beyond the last joint");
        assert!(!c.isolated(N_JOINTS));
    }
}
