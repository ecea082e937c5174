//! Processor in the loop: the plant here, the firmware image on QEMU, one request per tick over an
//! emulated serial link (`firmware::pil` on the MCU, [`LinkClient`] here).
//!
//! [`QemuImage`] boots `firmware-image` on QEMU with UART0 attached to a Unix socket; [`PilBrain`]
//! is a [`Brain`](crate::harness::closed_loop::Brain) whose ticks are link exchanges, so [`ClosedLoop::run_with`] closes the same
//! loop as the in-process controller. [`Loopback`] runs the MCU side's `Server` in this process
//! (tests of the protocol without QEMU). Every exchange waits at most [`LinkClient::timeout`], so a
//! hung image fails the run instead of stalling it.
//!
//! By role, one file each: `client` (the host end of the link and the brain over it), `loopback`
//! (the MCU side in process), `qemu` (the image, QEMU and the transports), `compare` (the PIL run
//! against the in-process one); this file runs a push both ways.

mod client;
mod compare;
mod loopback;
mod qemu;

pub use client::{BalanceCount, Injection, LinkClient, LinkCounters, PilBrain, Reply, TickCounts};
pub use compare::{TrajectoryDiff, compare, percentiles, same_bits};
pub use loopback::Loopback;
pub use qemu::{
    Board, FifoLink, Link, QemuImage, Transport, build_image, build_image_with, qemu_binary,
    repo_root,
};

use crate::error::Error;
use crate::harness::closed_loop::ClosedLoop;
use firmware::controller::Controller;
use firmware::link::LinkError;
use firmware::pil::Stats;
use std::io::{Read, Write};
use std::path::PathBuf;
use std::time::Instant;

/// What a processor-in-the-loop run can fail with: the image's build, QEMU, the link and the
/// MCU's replies.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PilError {
    /// An operating-system call on the link or the emulator's files failed.
    #[error("{what}: {source}")]
    Io {
        /// The call and its file or socket.
        what: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Building the firmware image failed.
    #[error("building the {board} image with features {features:?} failed ({status})")]
    Build {
        /// The board's short name.
        board: &'static str,
        /// The cargo features.
        features: Vec<String>,
        /// cargo's exit status.
        status: std::process::ExitStatus,
    },
    /// QEMU exited or did not connect.
    #[error("QEMU {0}")]
    Qemu(String),
    /// A request does not fit in a frame.
    #[error("a request does not fit in a frame")]
    TooLong,
    /// No reply within the client's timeout.
    #[error("no reply from the MCU within {timeout_s:.0} s (request {seq})")]
    NoReply {
        /// The timeout (s).
        timeout_s: f64,
        /// The request's sequence number.
        seq: u16,
    },
    /// The MCU closed the link.
    #[error("the MCU closed the link")]
    Closed,
    /// A request was not answered after every retransmission.
    #[error("request {seq} (kind {kind:#04x}) failed {attempts} times")]
    Failed {
        /// Its sequence number.
        seq: u16,
        /// Its kind byte.
        kind: u8,
        /// Attempts made.
        attempts: u32,
    },
    /// A reply of another kind than the request's.
    #[error("expected a reply of kind {want:#04x}, got {got:#04x}")]
    WrongKind {
        /// The kind the request is answered with.
        want: u8,
        /// The reply's kind.
        got: u8,
    },
    /// A reply whose payload does not decode.
    #[error("{what} reply: {error:?}")]
    BadReply {
        /// Which reply.
        what: &'static str,
        /// The decoder's error.
        error: LinkError,
    },
    /// An injected bad frame was accepted, or rejected for another reason than the fault's.
    #[error("injected {injected:?} frame answered with {answer}")]
    Injection {
        /// The fault injected.
        injected: LinkError,
        /// What the MCU answered.
        answer: String,
    },
    /// The options ask for something the image does not run.
    #[error("{0}")]
    Unsupported(&'static str),
}

impl From<PilError> for Error {
    fn from(e: PilError) -> Error {
        Error::Brain(Box::new(e))
    }
}

impl PilError {
    /// `map_err` for an I/O error of `what`.
    pub fn io(what: impl std::fmt::Display) -> impl FnOnce(std::io::Error) -> PilError {
        let what = what.to_string();
        move |source| PilError::Io { what, source }
    }
}

/// A closed-loop run with the controller across a link; returns the brain (counts, link
/// counters) after `seconds`.
pub fn run_over<T: Read + Write>(
    cl: &mut ClosedLoop,
    client: LinkClient<T>,
    seconds: f64,
) -> Result<PilBrain<T>, Error> {
    let mut brain = PilBrain::new(client);
    cl.run_with(&mut brain, seconds)?;
    Ok(brain)
}

/// Options of a PIL run.
#[derive(Debug, Clone, PartialEq)]
pub struct PilOptions {
    /// The emulated board.
    pub board: Board,
    /// A prebuilt image (default: build it, with the `lookahead2` feature for a push planned two
    /// footsteps ahead; a prebuilt one must match the push's lookahead).
    pub image: Option<PathBuf>,
    /// Link faults to inject.
    pub inject: Injection,
    /// The byte transport to QEMU.
    pub transport: Transport,
}

/// A push run twice, in process and processor-in-the-loop, and how they compare.
#[derive(Debug)]
pub struct PilRun {
    /// The in-process run.
    pub host: ClosedLoop,
    /// Its outcome.
    pub host_outcome: crate::harness::closed_loop::Outcome,
    /// The run with the controller on the emulated MCU.
    pub pil: ClosedLoop,
    /// Its outcome.
    pub pil_outcome: crate::harness::closed_loop::Outcome,
    /// Sample-by-sample difference.
    pub diff: TrajectoryDiff,
    /// Balance ticks whose telemetry differs bit for bit between the two runs.
    pub telemetry_mismatches: usize,
    /// Per-tick instruction counts from the MCU.
    pub counts: TickCounts,
    /// Link counters (host side).
    pub link: LinkCounters,
    /// The MCU's counters at the end.
    pub stats: Stats,
    /// The image's boot banner.
    pub banner: String,
    /// Wall-clock seconds of the PIL run.
    pub wall_s: f64,
    /// Simulated seconds.
    pub sim_s: f64,
}

/// Runs the push of `a` in process and on the emulated MCU, and compares.
pub fn run_pil(a: &crate::harness::push::PushArgs, o: &PilOptions) -> Result<PilRun, Error> {
    let (c, d) = (
        &a.controller,
        crate::harness::push::ControllerArgs::default(),
    );
    if c.max_steps != d.max_steps
        || c.replan_every_ticks != d.replan_every_ticks
        || c.swing_candidates_s != d.swing_candidates_s
        || !matches!(c.lookahead, 1 | 2)
    {
        return Err(PilError::Unsupported(
            "the image runs the default tuning (one or two footsteps ahead): --no-step, \
             --max-steps, --replan and --swing-candidates are in-process options (host-sim push)",
        )
        .into());
    }
    let elf = match &o.image {
        Some(p) => p.clone(),
        None if c.lookahead == 2 => build_image(o.board, &["lookahead2"])?,
        None => build_image(o.board, &[])?,
    };
    // The in-process reference runs the same controller build as the image: planner in f64 on
    // the M7, in f32 on the M4F.
    let (mut host, seconds) = crate::harness::push::setup_push(a)?;
    if o.board.plans_in_f32() {
        let mut c = Box::new(Controller::<f32>::new(host.ctrl.tuning));
        host.run_with(&mut *c, seconds)?;
    } else {
        host.run(seconds)?;
    }
    let host_outcome = host.outcome();

    let (mut pil, _) = crate::harness::push::setup_push(a)?;
    let (img, stream) = QemuImage::boot(&elf, o.board, o.transport)?;
    let t0 = Instant::now();
    let client = LinkClient::new(stream, o.inject);
    let mut brain = run_over(&mut pil, client, seconds)?;
    let stats = brain.client.stats()?;
    let wall_s = t0.elapsed().as_secs_f64();
    let pil_outcome = pil.outcome();
    let diff = compare(&host.log, &pil.log);
    let telemetry_mismatches = host
        .log
        .iter()
        .zip(pil.log.iter())
        .filter(|(h, p)| !same_bits(&h.telemetry, &p.telemetry))
        .count();
    Ok(PilRun {
        diff,
        telemetry_mismatches,
        counts: std::mem::take(&mut brain.counts),
        link: brain.client.counters,
        stats,
        banner: img.console().trim().to_string(),
        wall_s,
        sim_s: seconds,
        host,
        host_outcome,
        pil,
        pil_outcome,
    })
}
