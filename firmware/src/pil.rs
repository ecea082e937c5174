//! Processor-in-the-loop: the controller served over the framed serial link of [`crate::link`].
//!
//! The host (`host-sim pil`) owns the plant and the clock; the MCU owns the controller. Every
//! request is one tick's HAL traffic and every reply the controller's answer, so the controller
//! on the MCU sees exactly the reads it would see through the host's HAL:
//!
//! | request (host → MCU)          | reply (MCU → host)                                  |
//! |-------------------------------|-----------------------------------------------------|
//! | [`kind::SENSOR`]: read result + [`SensorFrame`] | [`kind::TELEMETRY`]: instructions, mode, [`Telemetry`] |
//! | [`kind::LOADS`]: read result + [`LoadFrame`]    | [`kind::VALVES`]: instructions, the command written (or none) |
//! | [`kind::PLAN_BENCH`]: a [`PlanRequest`] and its lookahead (timing audit) | [`kind::PLAN_RESULT`]: plan and per-axis QP instructions |
//! | [`kind::STATS`]                | [`kind::STATS_REPLY`]: rejected frames, worst ticks, stack |
//!
//! A request that fails its checksum, its payload check or the sequence order is answered with
//! [`kind::NAK`] (the expected sequence number and the [`LinkError`] code) and changes nothing;
//! the host resends it. A repeat of the last sequence number gets the cached reply again without
//! running the tick twice (the reply was lost). Instruction counts come from a [`Stopwatch`] the
//! image provides (SysTick under QEMU's `-icount`); on the host it may read zero.

use crate::controller::{Controller, Mode, N_STAGES, NoClock, Telemetry, TickClock};
use crate::link::{
    self, Decoder, LinkError, MAX_FRAME, MAX_PAYLOAD, Reader, SeqCheck, SeqVerdict, Wire, Writer,
    wire_struct,
};
use crate::mpc::planner::{Lookahead, N_CON, N_CON2, N_VAR, N_VAR2};
use crate::mpc::qp::DualActiveSet;
use crate::mpc::{
    AxisState, LipmState, PlanRequest, PlannerFloat, StepMode, StepPlanner, StepRegion,
};
use crate::num::Real;
use crate::stepping::StepPhase;
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::{ValveCommand, ValveSink};
use hal::{ErrorKind, ErrorType, Side};

/// Message kinds.
pub mod kind {
    /// Host → MCU: a balance tick's sensor read.
    pub const SENSOR: u8 = 0x01;
    /// Host → MCU: a servo tick's load read.
    pub const LOADS: u8 = 0x02;
    /// Host → MCU: plan this request and time it (audit).
    pub const PLAN_BENCH: u8 = 0x03;
    /// Host → MCU: report the counters.
    pub const STATS: u8 = 0x04;
    /// MCU → host: the balance tick's telemetry.
    pub const TELEMETRY: u8 = 0x81;
    /// MCU → host: the servo tick's valve command.
    pub const VALVES: u8 = 0x82;
    /// MCU → host: the benchmark plan's result.
    pub const PLAN_RESULT: u8 = 0x83;
    /// MCU → host: the counters.
    pub const STATS_REPLY: u8 = 0x84;
    /// MCU → host: a request was rejected.
    pub const NAK: u8 = 0xFF;
}

/// The image's instruction (or cycle) counter: the controller's [`TickClock`] (wrapping at
/// `u32::MAX`), which also knows the painted stack.
pub trait Stopwatch: TickClock {
    /// Stack bytes ever used (painted-stack high-water mark), 0 if unknown.
    fn stack_high_water(&mut self) -> u32 {
        0
    }
}

/// A stopwatch that reads zero (host loopback): the controller's [`NoClock`].
pub use crate::controller::NoClock as NoStopwatch;

impl Stopwatch for NoClock {}

/// The counters of a [`kind::STATS_REPLY`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    /// Requests rejected (checksum, length, payload, kind or order).
    pub rejected: u32,
    /// Repeated requests answered from the cache.
    pub repeats: u32,
    /// Balance ticks run.
    pub balance_ticks: u32,
    /// Servo ticks run.
    pub servo_ticks: u32,
    /// Worst balance tick (instructions).
    pub worst_balance: u32,
    /// Worst servo tick (instructions).
    pub worst_servo: u32,
    /// Stack high-water mark (bytes).
    pub stack_high_water: u32,
}

/// A parsed request.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// Sensor read result for a balance tick.
    Sensor(Result<SensorFrame, ErrorKind>),
    /// Load read result for a servo tick.
    Loads(Result<LoadFrame, ErrorKind>),
    /// A plan to time; `warm` replans from the previous bench plan's active sets.
    PlanBench {
        /// The request.
        req: PlanRequest<f64>,
        /// Warm-start from the previous benchmark plan (of the same lookahead).
        warm: bool,
        /// Footsteps of lookahead: 1, or 2 for the two-step planner.
        lookahead: u8,
    },
    /// Report the counters.
    Stats,
}

/// What the MCU reports for one balance tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickReport {
    /// Instructions the tick took.
    pub instructions: u32,
    /// A plan was made in this tick.
    pub planned: bool,
    /// Controller mode code (0 starting, 1 balancing, 2 holding, 3 safe).
    pub mode: u8,
    /// The controller's telemetry after the tick.
    pub telemetry: Telemetry,
    /// Instructions per stage of the tick (`controller::STAGES`; the clock reads between them
    /// are in `instructions`, not here).
    pub stages: [u32; N_STAGES],
}

/// What the MCU reports for one benchmark plan.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlanReport {
    /// The whole plan call (both axes: gradients, bounds, two solves, rollout).
    pub plan_instructions: u32,
    /// Each axis' QP solve alone, re-solved cold (or warm) on the plan's problem.
    pub qp_instructions: [u32; 2],
    /// Solver iterations per axis.
    pub iterations: [u32; 2],
    /// The plan's status is optimal (false also for a refused request).
    pub optimal: bool,
    /// Footstep (x, y).
    pub footstep_m: [f64; 2],
    /// A two-step plan's second footstep (x, y); zero for one step.
    pub second_footstep_m: [f64; 2],
    /// Objective per axis.
    pub objective: [f64; 2],
}

// Each message's layout, declared once: both the encoder and the decoder come from these.
wire_struct!(Stats {
    rejected,
    repeats,
    balance_ticks,
    servo_ticks,
    worst_balance,
    worst_servo,
    stack_high_water
});
wire_struct!(PlanReport {
    plan_instructions,
    qp_instructions,
    iterations,
    optimal,
    footstep_m,
    second_footstep_m,
    objective
});
wire_struct!(Telemetry {
    phase,
    com,
    com_vel,
    kalman,
    cop_measured,
    cop_desired,
    capture_point,
    trigger_capture,
    swing,
    region,
    com_ref,
    footstep,
    feet,
    feet_yaw,
    plans,
    plan_optimal,
    steps,
    bad_ticks,
    safe,
    contact_ok,
    ik_ok,
    isolated
});
wire_struct!(TickReport {
    instructions,
    planned,
    mode,
    telemetry,
    stages
});
wire_struct!(AxisState<f64> {
    com_m,
    com_vel_mps,
    cop_m,
    force_n
});
wire_struct!(LipmState<f64> { x, y });
wire_struct!(PlanRequest<f64> {
    state,
    left_foot_m,
    right_foot_m,
    swing,
    step_ref_m,
    mode,
    region,
    elapsed_s
});

/// [`StepPhase::number`]; an unknown number is [`LinkError::Payload`].
impl Wire for StepPhase {
    fn put(&self, w: &mut Writer<'_>) {
        w.u8(self.number());
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        Ok(match r.u8()? {
            0 => StepPhase::Stand,
            1 => StepPhase::Shift,
            2 => StepPhase::Lift,
            3 => StepPhase::Swing,
            4 => StepPhase::Touch,
            _ => return Err(LinkError::Payload),
        })
    }
}

/// 0 left, 1 (or any other byte) right.
impl Wire for Side {
    fn put(&self, w: &mut Writer<'_>) {
        w.u8(matches!(self, Side::Right) as u8);
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        Ok(if r.u8()? != 0 {
            Side::Right
        } else {
            Side::Left
        })
    }
}

/// 0 no step, 1 step, 2 (or any other byte) landed.
impl Wire for StepMode {
    fn put(&self, w: &mut Writer<'_>) {
        w.u8(match self {
            StepMode::NoStep => 0,
            StepMode::Step => 1,
            StepMode::Landed => 2,
        });
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        Ok(match r.u8()? {
            0 => StepMode::NoStep,
            1 => StepMode::Step,
            _ => StepMode::Landed,
        })
    }
}

/// 0 (or any other byte) a side step, 1 a cross-over step in front, 2 behind.
impl Wire for StepRegion {
    fn put(&self, w: &mut Writer<'_>) {
        w.u8(match self {
            StepRegion::Side => 0,
            StepRegion::CrossFront => 1,
            StepRegion::CrossBehind => 2,
        });
    }
    fn take(r: &mut Reader<'_>) -> Result<Self, LinkError> {
        Ok(match r.u8()? {
            1 => StepRegion::CrossFront,
            2 => StepRegion::CrossBehind,
            _ => StepRegion::Side,
        })
    }
}

/// Encodes a request payload; returns its length.
pub fn encode_request(r: &Request, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    match r {
        Request::Sensor(s) => link::encode_payload(s, buf),
        Request::Loads(l) => link::encode_payload(l, buf),
        Request::PlanBench {
            req,
            warm,
            lookahead,
        } => link::encode_payload(&(*warm, *lookahead, *req), buf),
        Request::Stats => Some(0),
    }
}

/// The kind byte of a request.
pub fn request_kind(r: &Request) -> u8 {
    match r {
        Request::Sensor(_) => kind::SENSOR,
        Request::Loads(_) => kind::LOADS,
        Request::PlanBench { .. } => kind::PLAN_BENCH,
        Request::Stats => kind::STATS,
    }
}

/// Parses a request payload of `kind`.
pub fn decode_request(kind: u8, payload: &[u8]) -> Result<Request, LinkError> {
    Ok(match kind {
        kind::SENSOR => Request::Sensor(link::decode_payload(payload)?),
        kind::LOADS => Request::Loads(link::decode_payload(payload)?),
        kind::PLAN_BENCH => {
            let (warm, lookahead, req) = link::decode_payload(payload)?;
            Request::PlanBench {
                req,
                warm,
                lookahead,
            }
        }
        kind::STATS => {
            link::decode_payload::<()>(payload)?;
            Request::Stats
        }
        _ => return Err(LinkError::Kind),
    })
}

fn mode_code(m: Mode) -> u8 {
    match m {
        Mode::Starting => 0,
        Mode::Balancing => 1,
        Mode::Holding(_) => 2,
        Mode::Safe(_) => 3,
    }
}

/// Encodes a balance tick's reply.
pub fn encode_tick_report(t: &TickReport, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    link::encode_payload(t, buf)
}

/// Parses a balance tick's reply.
pub fn decode_tick_report(payload: &[u8]) -> Result<TickReport, LinkError> {
    link::decode_payload(payload)
}

/// Encodes a servo tick's reply: the tick's instructions and the command it wrote, if any.
pub fn encode_valves(
    instructions: u32,
    cmd: Option<&ValveCommand>,
    buf: &mut [u8; MAX_PAYLOAD],
) -> Option<usize> {
    link::encode_payload(&(instructions, cmd.copied()), buf)
}

/// Parses a servo tick's reply: (instructions, command written).
pub fn decode_valves(payload: &[u8]) -> Result<(u32, Option<ValveCommand>), LinkError> {
    link::decode_payload(payload)
}

/// Encodes a benchmark plan's reply.
pub fn encode_plan_report(p: &PlanReport, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    link::encode_payload(p, buf)
}

/// Parses a benchmark plan's reply.
pub fn decode_plan_report(payload: &[u8]) -> Result<PlanReport, LinkError> {
    link::decode_payload(payload)
}

/// Encodes the counters.
pub fn encode_stats(s: &Stats, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    link::encode_payload(s, buf)
}

/// Parses the counters.
pub fn decode_stats(payload: &[u8]) -> Result<Stats, LinkError> {
    link::decode_payload(payload)
}

/// Why a request was rejected, from a NAK's payload (the frame's sequence number is the one the
/// MCU expects next).
pub fn decode_nak(payload: &[u8]) -> Result<LinkError, LinkError> {
    let mut r = Reader::new(payload);
    let c = r.u8()?;
    r.end()?;
    Ok(LinkError::from_code(c))
}

/// The HAL error a link request carried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LinkHalError(pub ErrorKind);

impl hal::Error for LinkHalError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

/// The HAL as one request delivered it: the read result it carried, and the command written.
#[derive(Debug, Clone, Copy)]
struct TickHal {
    sensor: Result<SensorFrame, ErrorKind>,
    loads: Result<LoadFrame, ErrorKind>,
    written: Option<ValveCommand>,
}

impl ErrorType for TickHal {
    type Error = LinkHalError;
}

impl SensorSource for TickHal {
    fn read(&mut self, frame: &mut SensorFrame) -> Result<(), LinkHalError> {
        let f = self.sensor.map_err(LinkHalError)?;
        *frame = f;
        Ok(())
    }
}

impl LoadSource for TickHal {
    fn read_loads(&mut self, frame: &mut LoadFrame) -> Result<(), LinkHalError> {
        let f = self.loads.map_err(LinkHalError)?;
        *frame = f;
        Ok(())
    }
}

impl ValveSink for TickHal {
    fn write(&mut self, cmd: &ValveCommand) -> Result<(), LinkHalError> {
        if !cmd.in_range() {
            return Err(LinkHalError(ErrorKind::OutOfRange));
        }
        self.written = Some(*cmd);
        Ok(())
    }
}

/// The timing-audit planners and QP workspaces (one and two footsteps of lookahead) in the
/// controller's planner precision `P` (separate from the controller's, so a benchmark never
/// disturbs the balance loop's warm starts).
#[derive(Debug, Clone, Default)]
pub struct Bench<P: PlannerFloat = f64> {
    one: BenchPlanner<P, N_VAR, N_CON>,
    two: BenchPlanner<P, N_VAR2, N_CON2>,
}

/// A benchmark planner of one lookahead and its QP workspace.
#[derive(Debug, Clone)]
struct BenchPlanner<P: Real, const V: usize, const C: usize> {
    planner: StepPlanner<P, V, C>,
    qp: DualActiveSet<P, V, C>,
}

impl<P: PlannerFloat + Lookahead<V>, const V: usize, const C: usize> Default
    for BenchPlanner<P, V, C>
{
    fn default() -> Self {
        BenchPlanner {
            planner: StepPlanner::new(),
            qp: DualActiveSet::new(),
        }
    }
}

/// The MCU side of the link: decodes requests byte by byte, runs the controller and answers.
#[derive(Debug, Clone)]
pub struct Server {
    decoder: Decoder,
    seq: SeqCheck,
    /// The last good reply, kept for a repeated request.
    reply: [u8; MAX_FRAME],
    reply_len: usize,
    /// A NAK being sent.
    nak: [u8; MAX_FRAME],
    stats: Stats,
}

impl Default for Server {
    fn default() -> Self {
        Self::new()
    }
}

impl Server {
    /// A server waiting for its first request.
    pub const fn new() -> Server {
        Server {
            decoder: Decoder::new(),
            seq: SeqCheck::new(),
            reply: [0; MAX_FRAME],
            reply_len: 0,
            nak: [0; MAX_FRAME],
            stats: Stats {
                rejected: 0,
                repeats: 0,
                balance_ticks: 0,
                servo_ticks: 0,
                worst_balance: 0,
                worst_servo: 0,
                stack_high_water: 0,
            },
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> Stats {
        self.stats
    }

    /// Feeds one received byte; returns the reply to transmit when a request completes. Kept out
    /// of line so the stack audit can bound one request's call tree on its own.
    #[inline(never)]
    pub fn on_byte<P: PlannerFloat, S: Stopwatch>(
        &mut self,
        byte: u8,
        ctrl: &mut Controller<P>,
        bench: &mut Bench<P>,
        sw: &mut S,
    ) -> Option<&[u8]> {
        let parsed = match self.decoder.push(byte)? {
            Ok(f) => decode_request(f.kind, f.payload()).map(|r| (f.seq, r)),
            Err(e) => Err(e),
        };
        let (seq, req) = match parsed {
            Ok(v) => v,
            Err(e) => return self.nak(e),
        };
        match self.seq.check(seq) {
            Ok(SeqVerdict::Next) => {}
            Ok(SeqVerdict::Repeat) => {
                self.stats.repeats = self.stats.repeats.saturating_add(1);
                return self.reply.get(..self.reply_len);
            }
            Err(e) => return self.nak(e),
        }
        let mut payload = [0u8; MAX_PAYLOAD];
        let (kind, n) = self.serve(&req, ctrl, bench, sw, &mut payload);
        let n = n?;
        self.reply_len = link::encode(kind, seq, payload.get(..n)?, &mut self.reply)?;
        self.reply.get(..self.reply_len)
    }

    fn nak(&mut self, e: LinkError) -> Option<&[u8]> {
        self.stats.rejected = self.stats.rejected.saturating_add(1);
        // NAKs are not cached: a repeat of the last good request still gets its own reply.
        let n = link::encode(kind::NAK, self.seq.expected(), &[e.code()], &mut self.nak)?;
        self.nak.get(..n)
    }

    fn serve<P: PlannerFloat, S: Stopwatch>(
        &mut self,
        req: &Request,
        ctrl: &mut Controller<P>,
        bench: &mut Bench<P>,
        sw: &mut S,
        payload: &mut [u8; MAX_PAYLOAD],
    ) -> (u8, Option<usize>) {
        match req {
            Request::Sensor(s) => {
                let mut h = TickHal {
                    sensor: *s,
                    loads: Err(ErrorKind::Other),
                    written: None,
                };
                let plans = ctrl.telemetry.plans;
                let t0 = sw.now();
                ctrl.balance_tick_timed(&mut h, sw);
                let instructions = sw.now().wrapping_sub(t0);
                self.stats.balance_ticks = self.stats.balance_ticks.wrapping_add(1);
                self.stats.worst_balance = self.stats.worst_balance.max(instructions);
                let r = TickReport {
                    instructions,
                    planned: ctrl.telemetry.plans != plans,
                    mode: mode_code(ctrl.mode()),
                    telemetry: ctrl.telemetry,
                    stages: ctrl.stage_counts,
                };
                (kind::TELEMETRY, encode_tick_report(&r, payload))
            }
            Request::Loads(l) => {
                let mut h = TickHal {
                    sensor: Err(ErrorKind::Other),
                    loads: *l,
                    written: None,
                };
                let t0 = sw.now();
                ctrl.servo_tick(&mut h);
                let instructions = sw.now().wrapping_sub(t0);
                self.stats.servo_ticks = self.stats.servo_ticks.wrapping_add(1);
                self.stats.worst_servo = self.stats.worst_servo.max(instructions);
                (
                    kind::VALVES,
                    encode_valves(instructions, h.written.as_ref(), payload),
                )
            }
            Request::PlanBench {
                req,
                warm,
                lookahead,
            } => {
                let r = bench.run(req, *warm, *lookahead, sw);
                (kind::PLAN_RESULT, encode_plan_report(&r, payload))
            }
            Request::Stats => {
                self.stats.stack_high_water = sw.stack_high_water();
                (kind::STATS_REPLY, encode_stats(&self.stats, payload))
            }
        }
    }
}

/// `r` in precision `P`.
pub fn cast_request<P: Real>(r: &PlanRequest<f64>) -> PlanRequest<P> {
    let c = P::from_f64;
    let ax = |a: &AxisState<f64>| AxisState {
        com_m: c(a.com_m),
        com_vel_mps: c(a.com_vel_mps),
        cop_m: c(a.cop_m),
        force_n: c(a.force_n),
    };
    PlanRequest {
        state: LipmState {
            x: ax(&r.state.x),
            y: ax(&r.state.y),
        },
        left_foot_m: r.left_foot_m.map(c),
        right_foot_m: r.right_foot_m.map(c),
        swing: r.swing,
        step_ref_m: r.step_ref_m.map(c),
        mode: r.mode,
        region: r.region,
        elapsed_s: c(r.elapsed_s),
    }
}

impl<P: PlannerFloat> Bench<P> {
    /// Plans `req` with `lookahead` footsteps (2, else 1) in `P` (warm: from the previous
    /// benchmark plan's active sets), then re-solves each axis' QP alone on the same workspace
    /// with the same start, timing both.
    pub fn run<S: Stopwatch>(
        &mut self,
        req: &PlanRequest<f64>,
        warm: bool,
        lookahead: u8,
        sw: &mut S,
    ) -> PlanReport {
        if lookahead >= 2 {
            self.two.run(req, warm, sw)
        } else {
            self.one.run(req, warm, sw)
        }
    }
}

impl<P: PlannerFloat + Lookahead<V>, const V: usize, const C: usize> BenchPlanner<P, V, C> {
    fn run<S: Stopwatch>(&mut self, req: &PlanRequest<f64>, warm: bool, sw: &mut S) -> PlanReport {
        let req = &cast_request::<P>(req);
        let starts = [0, 1].map(|a| {
            if warm {
                self.planner
                    .last_solution(a)
                    .map(|s| s.active.clone())
                    .unwrap_or_default()
            } else {
                Default::default()
            }
        });
        let t0 = sw.now();
        let plan = if warm {
            self.planner.replan(req)
        } else {
            self.planner.plan(req)
        };
        let plan_instructions = sw.now().wrapping_sub(t0);
        let Ok(plan) = plan else {
            return PlanReport {
                plan_instructions,
                ..PlanReport::default()
            };
        };
        let settings = *self.planner.settings();
        let mut qp_instructions = [0u32; 2];
        for ((p, start), out) in self
            .planner
            .problems()
            .iter()
            .zip(starts.iter())
            .zip(qp_instructions.iter_mut())
        {
            let t0 = sw.now();
            let _ = self.qp.solve_warm(p, &settings, start.as_slice());
            *out = sw.now().wrapping_sub(t0);
        }
        PlanReport {
            plan_instructions,
            qp_instructions,
            iterations: plan.iterations.map(|i| i as u32),
            optimal: plan.status == crate::mpc::Status::Optimal,
            footstep_m: plan.footstep_m.map(P::to_f64),
            second_footstep_m: plan
                .second_footstep_m
                .map_or([0.0; 2], |f| f.map(P::to_f64)),
            objective: plan.objective.map(P::to_f64),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Encodes `v`, decodes it back, and re-encodes: the same bytes both times (so NaNs and
    /// -0.0 compare too); a byte short or a byte over is rejected.
    fn round_trip<T: Wire + core::fmt::Debug>(v: &T) -> T {
        let mut a = [0u8; MAX_PAYLOAD];
        let n = link::encode_payload(v, &mut a).expect("fits");
        let back: T = link::decode_payload(&a[..n]).expect("decodes");
        let mut b = [0u8; MAX_PAYLOAD];
        let m = link::encode_payload(&back, &mut b).expect("fits");
        assert_eq!(a[..n], b[..m], "{v:?} -> {back:?}");
        if n > 0 {
            assert_eq!(
                link::decode_payload::<T>(&a[..n - 1]).unwrap_err(),
                LinkError::Payload
            );
        }
        assert_eq!(
            link::decode_payload::<T>(&a[..n + 1]).unwrap_err(),
            LinkError::Payload
        );
        back
    }

    #[test]
    fn every_message_round_trips_field_for_field() {
        let stats = Stats {
            rejected: 1,
            repeats: 2,
            balance_ticks: 3,
            servo_ticks: 4,
            worst_balance: 5,
            worst_servo: 6,
            stack_high_water: 7,
        };
        assert_eq!(round_trip(&stats), stats);
        let plan = PlanReport {
            plan_instructions: 9,
            qp_instructions: [10, 11],
            iterations: [12, 13],
            optimal: true,
            footstep_m: [0.5, -0.25],
            second_footstep_m: [1.5, f64::MIN_POSITIVE],
            objective: [-0.0, 1e300],
        };
        assert_eq!(round_trip(&plan), plan);
        // Each flag alone, so two swapped fields of one type would show.
        for k in 0..5 {
            let tm = Telemetry {
                phase: StepPhase::Swing,
                com: [0.1, 0.2, 0.9],
                com_vel: [f32::NAN, -0.0, 3.0],
                kalman: [[1.0, 2.0, 3.0, 4.0], [5.0, 6.0, 7.0, 8.0]],
                cop_measured: [0.01, 0.02],
                cop_desired: [0.03, 0.04],
                capture_point: [0.05, 0.06],
                trigger_capture: [0.055, 0.065],
                swing: if k == 0 { Side::Left } else { Side::Right },
                region: [
                    StepRegion::Side,
                    StepRegion::CrossFront,
                    StepRegion::CrossBehind,
                ][k % 3],
                com_ref: [0.07, 0.08, 0.95],
                footstep: [f32::NAN, f32::INFINITY],
                feet: [[0.0, 0.1], [0.0, -0.1]],
                feet_yaw: [0.25, -0.5],
                plans: 17,
                plan_optimal: k == 0,
                steps: 2,
                bad_ticks: 40_000,
                safe: k == 1,
                contact_ok: k == 2,
                ik_ok: k == 3,
                isolated: 1 << 9,
            };
            let t = TickReport {
                instructions: 216_880,
                planned: k == 4,
                mode: 3,
                telemetry: tm,
                stages: core::array::from_fn(|i| 1000 * i as u32 + 1),
            };
            let back = round_trip(&t);
            assert_eq!(back.planned, t.planned);
            assert_eq!(back.mode, 3);
            assert_eq!(back.stages, t.stages);
            let (b, o) = (&back.telemetry, &t.telemetry);
            assert_eq!(b.phase, o.phase);
            assert_eq!((b.swing, b.region), (o.swing, o.region));
            assert_eq!(
                (b.trigger_capture, b.feet_yaw),
                (o.trigger_capture, o.feet_yaw)
            );
            assert_eq!(
                [b.plan_optimal, b.safe, b.contact_ok, b.ik_ok],
                [o.plan_optimal, o.safe, o.contact_ok, o.ik_ok]
            );
            assert_eq!((b.plans, b.steps, b.bad_ticks), (17, 2, 40_000));
            assert_eq!(b.isolated, 1 << 9);
        }
        let mut cmd = ValveCommand::default();
        cmd.valve_counts[3] = -7;
        cmd.isolate = 1 << 3;
        cmd.seq = 99;
        let (i, c) = round_trip(&(1234u32, Some(cmd)));
        assert_eq!(i, 1234);
        // The command's counts cross the link; its sequence number is each writer's own.
        assert_eq!(c.map(|c| c.valve_counts), Some(cmd.valve_counts));
        assert_eq!(c.map(|c| c.seq), Some(0));
        assert_eq!(round_trip(&(5u32, None::<ValveCommand>)), (5, None));
    }

    #[test]
    fn requests_round_trip_through_their_kind() {
        let mut frame = SensorFrame {
            seq: 8,
            ..SensorFrame::default()
        };
        frame.joint_position_rad[14] = -1.25;
        let req = PlanRequest {
            state: LipmState {
                x: AxisState {
                    com_m: 0.1,
                    com_vel_mps: 0.2,
                    cop_m: 0.3,
                    force_n: 4.0,
                },
                y: AxisState {
                    com_m: -0.1,
                    com_vel_mps: -0.2,
                    cop_m: -0.3,
                    force_n: -4.0,
                },
            },
            left_foot_m: [0.0, 0.1],
            right_foot_m: [0.0, -0.1],
            swing: Side::Right,
            step_ref_m: [0.0, -0.1],
            mode: StepMode::Landed,
            region: StepRegion::Side,
            elapsed_s: 0.125,
        };
        for r in [
            Request::Sensor(Ok(frame)),
            Request::Sensor(Err(ErrorKind::Stale)),
            Request::Loads(Err(ErrorKind::Timeout)),
            Request::PlanBench {
                req,
                warm: true,
                lookahead: 2,
            },
            Request::Stats,
        ] {
            let mut buf = [0u8; MAX_PAYLOAD];
            let n = encode_request(&r, &mut buf).expect("fits");
            assert_eq!(decode_request(request_kind(&r), &buf[..n]), Ok(r));
        }
        // An unknown phase number is refused, not mapped.
        let mut buf = [0u8; MAX_PAYLOAD];
        let n = encode_tick_report(&TickReport::default(), &mut buf).expect("fits");
        // instructions (4), planned (1), mode (1), then the phase byte.
        buf[6] = 5;
        assert_eq!(
            decode_tick_report(&buf[..n]).unwrap_err(),
            LinkError::Payload
        );
    }
}
