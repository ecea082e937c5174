//! A monotonic clock.
//!
//! Contract: [`Clock::now`] never fails and never goes backwards; it counts ticks of
//! [`Clock::TICKS_PER_SECOND`] in a `u64`, so at 1 MHz it overflows after ~584 000 years, which
//! callers may treat as never. Conversions between ticks and seconds are checked or saturating,
//! as each one states.

/// A point in time, in ticks of the clock that produced it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Instant {
    /// Ticks since the clock's epoch (its start).
    pub ticks: u64,
}

impl Instant {
    /// Ticks from `earlier` to `self`, or `None` if `earlier` is later (a misuse, not a panic).
    pub const fn checked_ticks_since(self, earlier: Instant) -> Option<u64> {
        self.ticks.checked_sub(earlier.ticks)
    }

    /// Seconds from `earlier` to `self` for a clock of `ticks_per_second`; 0 if `earlier` is later
    /// or the rate is 0 (saturates).
    pub fn seconds_since(self, earlier: Instant, ticks_per_second: u64) -> f32 {
        match self.checked_ticks_since(earlier) {
            Some(d) if ticks_per_second > 0 => (d as f64 / ticks_per_second as f64) as f32,
            _ => 0.0,
        }
    }
}

/// A monotonic tick source.
pub trait Clock {
    /// The tick rate, fixed for the implementation.
    const TICKS_PER_SECOND: u64;

    /// The current time. Never fails; successive calls never decrease.
    fn now(&mut self) -> Instant;

    /// Ticks in `micros` microseconds, or `None` on overflow.
    fn ticks_from_micros(micros: u64) -> Option<u64> {
        micros
            .checked_mul(Self::TICKS_PER_SECOND)
            .map(|t| t / 1_000_000)
    }
}

impl<T: Clock + ?Sized> Clock for &mut T {
    const TICKS_PER_SECOND: u64 = T::TICKS_PER_SECOND;
    fn now(&mut self) -> Instant {
        T::now(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Fake(u64);
    impl Clock for Fake {
        const TICKS_PER_SECOND: u64 = 1_000_000;
        fn now(&mut self) -> Instant {
            self.0 += 2500;
            Instant { ticks: self.0 }
        }
    }

    #[test]
    fn conversions_are_checked() {
        let mut c = Fake(0);
        let a = c.now();
        let b = c.now();
        assert_eq!(b.checked_ticks_since(a), Some(2500));
        assert_eq!(a.checked_ticks_since(b), None);
        assert!((b.seconds_since(a, Fake::TICKS_PER_SECOND) - 0.0025).abs() < 1e-9);
        assert_eq!(a.seconds_since(b, Fake::TICKS_PER_SECOND), 0.0);
        assert_eq!(Fake::ticks_from_micros(2500), Some(2500));
        assert_eq!(Fake::ticks_from_micros(u64::MAX), None);
        let r = &mut c;
        assert!(Clock::now(&mut *r) > b);
    }
}
