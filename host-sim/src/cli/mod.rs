//! The `host-sim` command line: one module per command, and what they share (bad-input errors

//! and exit status, the push's options, the number parsers, progress and output lines).

use clap::ValueEnum;
use host_sim::error::Error;
use host_sim::scenario::PushPoint;
use std::process::ExitCode;

pub(crate) mod campaign;
pub(crate) mod model;
pub(crate) mod pil;
pub(crate) mod plan;
pub(crate) mod push;
pub(crate) mod sweep;

/// Bad input: the command line, or a file or value it names (exit status 2; a failure while
/// running is 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub(crate) struct Usage(String);

/// `e` as bad input (exit status 2).
pub(crate) fn usage(e: impl std::fmt::Display) -> anyhow::Error {
    Usage(e.to_string()).into()
}

/// A command's exit status (a run that falls is a failure, not an error), or its error.
pub(crate) type Status = anyhow::Result<ExitCode>;

/// [`ExitCode::SUCCESS`] if `ok`, else [`ExitCode::FAILURE`].
pub(crate) fn status(ok: bool) -> ExitCode {
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub(crate) enum OnOff {
    Off,
    On,
}

/// The push itself, shared by `push` and `pil`.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct PushShape {
    /// Impulse [N·s] of the push (a constant force at the pelvis over --duration).
    #[arg(long, default_value_t = host_sim::push::DEMO_IMPULSE_NS, allow_negative_numbers = true, value_parser = at_least_zero)]
    pub(crate) impulse: f64,
    /// Direction [deg]: 0 from behind (forward), 90 toward the left, 180 backward, -90 right.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = finite)]
    pub(crate) heading: f64,
    /// Push duration [s].
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true, value_parser = positive)]
    pub(crate) duration: f64,
    /// Where the push lands: the pelvis origin, or the torso's COM (0.43 m higher).
    #[arg(long, value_enum, default_value_t = PushPoint::Pelvis)]
    pub(crate) at: PushPoint,
}

impl PushShape {
    /// The push these options describe, 1 s into the run.
    pub(crate) fn push(&self) -> host_sim::push::Push {
        host_sim::push::Push {
            impulse_ns: self.impulse,
            heading_deg: self.heading,
            duration_s: self.duration,
            point: self.at,
            ..host_sim::push::Push::default()
        }
    }
}

/// Why a number on the command line is refused (clap prints it after the option's name).
#[derive(Debug, thiserror::Error)]
pub(crate) enum NumberArg {
    #[error(transparent)]
    Float(#[from] std::num::ParseFloatError),
    #[error(transparent)]
    Int(#[from] std::num::ParseIntError),
    #[error("must be finite")]
    NotFinite,
    #[error("must be at least 0")]
    Negative,
    #[error("must be positive")]
    NotPositive,
    #[error("must be at most {0} s")]
    TooLong(f64),
    #[error(transparent)]
    Rate(#[from] Error),
}

/// A count of at least 1 (threads, runs).
pub(crate) fn at_least_one() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..)
}

/// A finite number.
pub(crate) fn finite(s: &str) -> Result<f64, NumberArg> {
    let v: f64 = s.parse()?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(NumberArg::NotFinite)
    }
}

/// A finite number ≥ 0.
pub(crate) fn at_least_zero(s: &str) -> Result<f64, NumberArg> {
    let v = finite(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(NumberArg::Negative)
    }
}

/// A run length after the push: > 0 and at most [`host_sim::push::MAX_AFTER_S`].
pub(crate) fn run_length(s: &str) -> Result<f64, NumberArg> {
    let v = positive(s)?;
    if v <= host_sim::push::MAX_AFTER_S {
        Ok(v)
    } else {
        Err(NumberArg::TooLong(host_sim::push::MAX_AFTER_S))
    }
}

/// A finite number > 0.
pub(crate) fn positive(s: &str) -> Result<f64, NumberArg> {
    let v = finite(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(NumberArg::NotPositive)
    }
}

/// A `--physics-hz` value: one of the scheduler's rates.
pub(crate) fn physics_rate(s: &str) -> Result<u64, NumberArg> {
    Ok(host_sim::sim_hal::check_physics_hz(s.parse()?)?)
}

/// FIRST, LAST, STEP as a grid (None if not 0 ≤ FIRST ≤ LAST with STEP > 0, all finite).
pub(crate) fn grid(v: &[f64], min: f64) -> Option<Vec<f64>> {
    let [first, last, step] = [*v.first()?, *v.get(1)?, *v.get(2)?];
    if !(first.is_finite() && last.is_finite() && last >= first && step > 0.0 && first >= min) {
        return None;
    }
    let n = ((last - first) / step + 1e-9).floor() as usize + 1;
    Some((0..n).map(|k| first + step * k as f64).collect())
}

/// A progress line with ETA on stderr.
pub(crate) fn progress_line(start: std::time::Instant) -> impl Fn(usize, usize) + Sync {
    move |done: usize, total: usize| {
        if done.is_multiple_of(10) || done == total {
            let el = start.elapsed().as_secs_f64();
            let eta = el / done as f64 * (total - done) as f64;
            eprint!("\r  {done}/{total} runs, {el:.0} s elapsed, ETA {eta:.0} s   ");
        }
    }
}

pub(crate) fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{line}");
}
