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
    self, Decoder, LinkError, MAX_FRAME, MAX_PAYLOAD, Reader, SeqCheck, SeqVerdict, Writer,
};
use crate::mpc::planner::{Lookahead, N_CON, N_CON2, N_VAR, N_VAR2};
use crate::mpc::qp::DualActiveSet;
use crate::mpc::{AxisState, LipmState, PlanRequest, PlannerFloat, StepMode, StepPlanner};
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

fn put_status<T>(w: &mut Writer<'_>, r: &Result<T, ErrorKind>) {
    w.u8(link::status_code(r.as_ref().map(|_| ()).map_err(|e| *e)));
}

/// Encodes a request payload; returns its length.
pub fn encode_request(r: &Request, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    let mut w = Writer::new(buf);
    match r {
        Request::Sensor(s) => {
            put_status(&mut w, s);
            link::put_sensor_frame(&mut w, s.as_ref().unwrap_or(&SensorFrame::default()));
        }
        Request::Loads(l) => {
            put_status(&mut w, l);
            link::put_load_frame(&mut w, l.as_ref().unwrap_or(&LoadFrame::default()));
        }
        Request::PlanBench {
            req,
            warm,
            lookahead,
        } => {
            w.u8(*warm as u8).u8(*lookahead);
            for a in [&req.state.x, &req.state.y] {
                w.f64s(&[a.com_m, a.com_vel_mps, a.cop_m, a.force_n]);
            }
            w.f64s(&req.left_foot_m).f64s(&req.right_foot_m);
            w.u8(matches!(req.swing, Side::Right) as u8);
            w.f64s(&req.step_ref_m);
            w.u8(match req.mode {
                StepMode::NoStep => 0,
                StepMode::Step => 1,
                StepMode::Landed => 2,
            });
            w.f64(req.elapsed_s);
        }
        Request::Stats => {}
    }
    w.finish()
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

fn take_status(r: &mut Reader<'_>) -> Result<Result<(), ErrorKind>, LinkError> {
    Ok(link::status_from_code(r.u8()?))
}

/// Parses a request payload of `kind`.
pub fn decode_request(kind: u8, payload: &[u8]) -> Result<Request, LinkError> {
    let mut r = Reader::new(payload);
    let req = match kind {
        kind::SENSOR => {
            let st = take_status(&mut r)?;
            let f = link::take_sensor_frame(&mut r)?;
            Request::Sensor(st.map(|()| f))
        }
        kind::LOADS => {
            let st = take_status(&mut r)?;
            let f = link::take_load_frame(&mut r)?;
            Request::Loads(st.map(|()| f))
        }
        kind::PLAN_BENCH => {
            let warm = r.u8()? != 0;
            let lookahead = r.u8()?;
            let mut ax = [[0.0; 4]; 2];
            for a in ax.iter_mut() {
                r.f64s(a)?;
            }
            let axis = |a: [f64; 4]| AxisState {
                com_m: a[0],
                com_vel_mps: a[1],
                cop_m: a[2],
                force_n: a[3],
            };
            let mut left = [0.0; 2];
            let mut right = [0.0; 2];
            r.f64s(&mut left)?;
            r.f64s(&mut right)?;
            let swing = if r.u8()? != 0 {
                Side::Right
            } else {
                Side::Left
            };
            let mut step_ref = [0.0; 2];
            r.f64s(&mut step_ref)?;
            let mode = match r.u8()? {
                0 => StepMode::NoStep,
                1 => StepMode::Step,
                _ => StepMode::Landed,
            };
            let elapsed_s = r.f64()?;
            Request::PlanBench {
                req: PlanRequest {
                    state: LipmState {
                        x: axis(ax[0]),
                        y: axis(ax[1]),
                    },
                    left_foot_m: left,
                    right_foot_m: right,
                    swing,
                    step_ref_m: step_ref,
                    mode,
                    elapsed_s,
                },
                warm,
                lookahead,
            }
        }
        kind::STATS => Request::Stats,
        _ => return Err(LinkError::Kind),
    };
    r.end()?;
    Ok(req)
}

fn phase_from(c: u8) -> Result<StepPhase, LinkError> {
    Ok(match c {
        0 => StepPhase::Stand,
        1 => StepPhase::Shift,
        2 => StepPhase::Lift,
        3 => StepPhase::Swing,
        4 => StepPhase::Touch,
        _ => return Err(LinkError::Payload),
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
    let mut w = Writer::new(buf);
    let tm = &t.telemetry;
    w.u32(t.instructions).u8(t.planned as u8).u8(t.mode);
    w.u8(tm.phase.number()).f32s(&tm.com).f32s(&tm.com_vel);
    for k in &tm.kalman {
        w.f32s(k);
    }
    w.f32s(&tm.cop_measured)
        .f32s(&tm.cop_desired)
        .f32s(&tm.capture_point)
        .f32s(&tm.com_ref)
        .f32s(&tm.footstep);
    for f in &tm.feet {
        w.f32s(f);
    }
    w.u32(tm.plans)
        .u8(tm.plan_optimal as u8)
        .u32(tm.steps)
        .u32(tm.bad_ticks);
    w.u8(tm.safe as u8 | (tm.contact_ok as u8) << 1 | (tm.ik_ok as u8) << 2);
    for s in &t.stages {
        w.u32(*s);
    }
    w.finish()
}

/// Parses a balance tick's reply.
pub fn decode_tick_report(payload: &[u8]) -> Result<TickReport, LinkError> {
    let mut r = Reader::new(payload);
    let instructions = r.u32()?;
    let planned = r.u8()? != 0;
    let mode = r.u8()?;
    let mut tm = Telemetry {
        phase: phase_from(r.u8()?)?,
        ..Telemetry::default()
    };
    r.f32s(&mut tm.com)?;
    r.f32s(&mut tm.com_vel)?;
    for k in tm.kalman.iter_mut() {
        r.f32s(k)?;
    }
    r.f32s(&mut tm.cop_measured)?;
    r.f32s(&mut tm.cop_desired)?;
    r.f32s(&mut tm.capture_point)?;
    r.f32s(&mut tm.com_ref)?;
    r.f32s(&mut tm.footstep)?;
    for f in tm.feet.iter_mut() {
        r.f32s(f)?;
    }
    tm.plans = r.u32()?;
    tm.plan_optimal = r.u8()? != 0;
    tm.steps = r.u32()?;
    tm.bad_ticks = r.u32()?;
    let flags = r.u8()?;
    tm.safe = flags & 1 != 0;
    tm.contact_ok = flags & 2 != 0;
    tm.ik_ok = flags & 4 != 0;
    let mut stages = [0u32; N_STAGES];
    for s in &mut stages {
        *s = r.u32()?;
    }
    r.end()?;
    Ok(TickReport {
        instructions,
        planned,
        mode,
        telemetry: tm,
        stages,
    })
}

/// Encodes a servo tick's reply.
pub fn encode_valves(
    instructions: u32,
    cmd: Option<&ValveCommand>,
    buf: &mut [u8; MAX_PAYLOAD],
) -> Option<usize> {
    let mut w = Writer::new(buf);
    w.u32(instructions).u8(cmd.is_some() as u8);
    link::put_valve_command(&mut w, cmd.unwrap_or(&ValveCommand::default()));
    w.finish()
}

/// Parses a servo tick's reply: (instructions, command written).
pub fn decode_valves(payload: &[u8]) -> Result<(u32, Option<ValveCommand>), LinkError> {
    let mut r = Reader::new(payload);
    let instr = r.u32()?;
    let written = r.u8()? != 0;
    let cmd = link::take_valve_command(&mut r)?;
    r.end()?;
    Ok((instr, written.then_some(cmd)))
}

/// Encodes a benchmark plan's reply.
pub fn encode_plan_report(p: &PlanReport, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    let mut w = Writer::new(buf);
    w.u32(p.plan_instructions)
        .u32(p.qp_instructions[0])
        .u32(p.qp_instructions[1])
        .u32(p.iterations[0])
        .u32(p.iterations[1])
        .u8(p.optimal as u8)
        .f64s(&p.footstep_m)
        .f64s(&p.second_footstep_m)
        .f64s(&p.objective);
    w.finish()
}

/// Parses a benchmark plan's reply.
pub fn decode_plan_report(payload: &[u8]) -> Result<PlanReport, LinkError> {
    let mut r = Reader::new(payload);
    let mut p = PlanReport {
        plan_instructions: r.u32()?,
        qp_instructions: [r.u32()?, r.u32()?],
        iterations: [r.u32()?, r.u32()?],
        optimal: r.u8()? != 0,
        ..PlanReport::default()
    };
    r.f64s(&mut p.footstep_m)?;
    r.f64s(&mut p.second_footstep_m)?;
    r.f64s(&mut p.objective)?;
    r.end()?;
    Ok(p)
}

/// Encodes the counters.
pub fn encode_stats(s: &Stats, buf: &mut [u8; MAX_PAYLOAD]) -> Option<usize> {
    let mut w = Writer::new(buf);
    w.u32(s.rejected)
        .u32(s.repeats)
        .u32(s.balance_ticks)
        .u32(s.servo_ticks)
        .u32(s.worst_balance)
        .u32(s.worst_servo)
        .u32(s.stack_high_water);
    w.finish()
}

/// Parses the counters.
pub fn decode_stats(payload: &[u8]) -> Result<Stats, LinkError> {
    let mut r = Reader::new(payload);
    let s = Stats {
        rejected: r.u32()?,
        repeats: r.u32()?,
        balance_ticks: r.u32()?,
        servo_ticks: r.u32()?,
        worst_balance: r.u32()?,
        worst_servo: r.u32()?,
        stack_high_water: r.u32()?,
    };
    r.end()?;
    Ok(s)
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
