//! Valve commands and their sink.

use crate::{ErrorType, N_JOINTS};

/// Full-scale valve command: ±`VALVE_FULL_SCALE` counts is the fully open spool in either
/// direction.
pub const VALVE_FULL_SCALE: i16 = 32_000;

/// One command for every joint's servo valve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ValveCommand {
    /// Sequence number, incremented by one per command (wraps).
    pub seq: u32,
    /// Valve command per joint in counts, within ±[`VALVE_FULL_SCALE`].
    pub valve_counts: [i16; N_JOINTS],
}

impl ValveCommand {
    /// True if every command lies within ±[`VALVE_FULL_SCALE`].
    pub fn in_range(&self) -> bool {
        self.valve_counts
            .iter()
            .all(|v| (-VALVE_FULL_SCALE..=VALVE_FULL_SCALE).contains(v))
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
}
