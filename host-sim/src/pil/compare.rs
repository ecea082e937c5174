//! Comparing a processor-in-the-loop run with the in-process one: trajectories sample by
//! sample, telemetry bit for bit, and the instruction counts' percentiles.

use crate::harness::closed_loop::Sample;
use firmware::controller::Telemetry;
use firmware::link::MAX_PAYLOAD;
use firmware::pil::{self, TickReport};

/// How far two runs of the same scenario are apart.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrajectoryDiff {
    /// Samples compared.
    pub samples: usize,
    /// Largest COM distance (m).
    pub com_m: f64,
    /// Largest pelvis distance (m).
    pub pelvis_m: f64,
    /// Largest foot-position distance (m).
    pub feet_m: f64,
    /// Largest difference of the controller's estimated COM (m).
    pub com_estimate_m: f64,
    /// Samples whose stepping phase differs.
    pub phase_mismatches: usize,
}

/// Compares two 400 Hz logs sample by sample.
pub fn compare(a: &[Sample], b: &[Sample]) -> TrajectoryDiff {
    let d3 = crate::harness::push::dist::<3>;
    let mut d = TrajectoryDiff {
        samples: a.len().min(b.len()),
        ..TrajectoryDiff::default()
    };
    for (s, t) in a.iter().zip(b.iter()) {
        d.com_m = d.com_m.max(d3(&s.com, &t.com));
        d.pelvis_m = d.pelvis_m.max(d3(&s.pelvis, &t.pelvis));
        d.feet_m = d
            .feet_m
            .max(d3(&s.feet[0], &t.feet[0]))
            .max(d3(&s.feet[1], &t.feet[1]));
        let e = |x: &[f32; 3]| [x[0] as f64, x[1] as f64, x[2] as f64];
        d.com_estimate_m = d
            .com_estimate_m
            .max(d3(&e(&s.telemetry.com), &e(&t.telemetry.com)));
        if s.telemetry.phase != t.telemetry.phase {
            d.phase_mismatches += 1;
        }
    }
    d
}

/// Telemetry equal bit for bit (NaN fields included), compared through its link encoding.
pub fn same_bits(a: &Telemetry, b: &Telemetry) -> bool {
    let enc = |t: &Telemetry| {
        let mut buf = [0u8; MAX_PAYLOAD];
        let r = TickReport {
            telemetry: *t,
            ..TickReport::default()
        };
        let n = pil::encode_tick_report(&r, &mut buf).unwrap_or(0);
        buf[..n].to_vec()
    };
    enc(a) == enc(b)
}

/// Median, 99th percentile and maximum of `v` (zeros for none).
pub fn percentiles(v: &[u32]) -> (u32, u32, u32) {
    let mut s = v.to_vec();
    s.sort_unstable();
    if s.is_empty() {
        return (0, 0, 0);
    }
    let p99 = s[((s.len() - 1) as f64 * 0.99).round() as usize];
    (s[s.len() / 2], p99, s[s.len() - 1])
}
