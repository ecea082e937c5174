//! The balance controller behind the HAL (paper Sec. IV, Fig. 7): every 400 Hz balance tick reads
//! a sensor frame, estimates the floating base and the COM state, decides whether to step, runs
//! the stepping state machine and PR-MPC, builds the COM and swing-foot references, solves the
//! IK, distributes contact forces (DBFC), computes feed-forward torques by inverse dynamics, adds
//! the low-gain PD and hands the hydraulic loop its feed-forward valve commands; every 5 kHz
//! servo tick closes the fixed-point load loop.
//!
//! # Sensor trouble (documented safe behaviour)
//! * A HAL read error, a stale frame or a frame with a non-finite value is a *bad tick*: the
//!   servo keeps its last feed-forward for up to [`Tuning::hold_ticks`] bad ticks in a row.
//! * After that the controller enters [`Mode::Safe`]: the servo centres every valve, which on a
//!   valve-controlled hydraulic robot traps the oil and holds the joints where they are (a damped,
//!   stiff stand); nothing is computed from sensor data.
//! * After [`Tuning::recover_ticks`] good frames in a row it re-initialises the estimator, the
//!   IK and the state machine from the measurements and balances again.
//! * The servo tick: a failed load read holds the last valve command for up to
//!   [`Tuning::servo_hold_ticks`] servo ticks, then centres the valves.
//!
//! No path writes a non-finite or out-of-range valve command: the servo is integer-only and every
//! float-to-count conversion is checked.

use crate::estimation::{
    AxisMeasurement, BaseEstimator, BaseState, ComKalman, ImuInput, KalmanNoise, combined_cop,
    foot_cop,
};
use crate::generated as g;
use crate::mpc::planner::force_offset_m;
use crate::mpc::{
    AxisState, LipmState, Plan, PlanRequest, PlannerFloat, Status, StepMode, StepPlanner,
    StepPlanner2, StepSchedule, planner::N_HORIZON,
};
use crate::servo::{JointServo, TorqueLoop, TorqueSettings};
use crate::stepping::{
    COM_KNOTS, ComSpline, Event, StepMachine, StepPhase, StepTiming, SwingTrajectory, capture_point,
};
use crate::wbc::dbfc::{ContactSettings, ContactSolver};
use crate::wbc::ik::{Ik, IkSettings, IkTarget};
use crate::wbc::math3::*;
use crate::wbc::model::{Model, NJ, NV, Pose};
use hal::Side;
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::{ValveCommand, ValveSink};

/// Balance-loop period (s).
pub const BALANCE_DT_S: f32 = 1.0 / 400.0;

/// Part of the swing during which a replan moves the footstep (`controller.toml`).
const RETARGET_UNTIL: f32 = g::RETARGET_UNTIL as f32;

/// Speed at which a swing foot that is late for touchdown reaches below its target (m/s).
const REACH_DOWN_MPS: f32 = g::REACH_DOWN_MPS as f32;
/// How far below its target a late swing foot may reach (m).
const REACH_DOWN_MAX_M: f32 = g::REACH_DOWN_MAX_M as f32;

/// The controller's tuning (defaults documented per field; none comes from the paper unless
/// it says so).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tuning {
    /// COM tracking gains of eq. 32 while stepping: K_p (1/s²), K_d (1/s).
    pub com_gains: [f32; 2],
    /// Capture-point regulator gain while standing (1/s): ξ̇ = −k(ξ − goal).
    pub capture_gain: f32,
    /// Vertical COM gains: K_p (1/s²), K_d (1/s).
    pub height_gains: [f32; 2],
    /// Pelvis orientation → angular momentum rate gains: (N·m/rad, N·m·s/rad).
    pub posture_gains: [f32; 2],
    /// Low-gain joint PD of eq. 38 for stance/standing legs and torso: K_p (N·m/rad), K_d.
    pub joint_pd: [f32; 2],
    /// Joint PD for the swing leg.
    pub swing_pd: [f32; 2],
    /// Margin (x, y) inside the support's COP range for the step trigger (m): a step starts when
    /// the capture point leaves the support box (over both feet, Δ beyond them) shrunk by this
    /// much; negative values enlarge it. Negative by default: the contact solve's hip strategy
    /// holds pushes whose LIPM capture point is beyond the box, so the trigger waits for the
    /// capture point the standing controller measurably cannot hold (`sweep fig14`, no-step row).
    pub step_margin_m: [f32; 2],
    /// Steps allowed after a start-up (0 = the no-step mode; `u32::MAX` = unlimited).
    pub max_steps: u32,
    /// Footsteps the PR-MPC looks ahead (1 or 2; other values plan one step). A step plans with
    /// two only while at least two steps remain of `max_steps`: the last step allowed is planned
    /// to stop.
    pub lookahead: u8,
    /// Swing height (m).
    pub swing_height_m: f32,
    /// Extra time the weight shift may take past the planned lift-off (s).
    pub max_extra_shift_s: f32,
    /// Twilight phases' length (s).
    pub twilight_s: f32,
    /// Replan every this many ticks during a step (0 = only at the push and touchdown, as the
    /// paper's experiments).
    pub replan_every_ticks: u32,
    /// The step's phase schedule (planned lift-off and touchdown): the state machine's clock and
    /// the plan's phases (invalid schedules fall back to the configured one).
    pub schedule: StepSchedule,
    /// Joint velocity filter cut-off (Hz).
    pub velocity_cutoff_hz: f32,
    /// Bad balance ticks the last command is held (then the safe mode).
    pub hold_ticks: u32,
    /// Good frames needed to leave the safe mode.
    pub recover_ticks: u32,
    /// Failed load reads the servo holds its last command for.
    pub servo_hold_ticks: u32,
    /// Torque loop.
    pub torque: TorqueSettings,
    /// Contact limits.
    pub contact: ContactSettings,
    /// IK.
    pub ik: IkSettings,
    /// Kalman noise.
    pub kalman: KalmanNoise,
}

impl Default for Tuning {
    fn default() -> Self {
        Tuning {
            com_gains: [30.0, 10.0],
            capture_gain: 2.0,
            height_gains: [100.0, 20.0],
            posture_gains: [800.0, 80.0],
            joint_pd: [300.0, 10.0],
            swing_pd: [1200.0, 30.0],
            step_margin_m: [-g::TRIGGER_MARGIN_X_M as f32, -g::TRIGGER_MARGIN_Y_M as f32],
            max_steps: u32::MAX,
            lookahead: 1,
            swing_height_m: g::SWING_HEIGHT_M as f32,
            max_extra_shift_s: 0.05,
            twilight_s: 0.03,
            replan_every_ticks: 8,
            schedule: StepSchedule::CONFIGURED,
            velocity_cutoff_hz: 30.0,
            hold_ticks: 10,
            recover_ticks: 40,
            servo_hold_ticks: 25,
            torque: TorqueSettings {
                ku: 2e-4,
                kv: 0.8 * TorqueSettings::nominal_kv(),
                k_tau: 2.0,
                integrator_limit_nm: 40.0,
                n_per_count: 1.0,
            },
            contact: ContactSettings {
                friction: 0.6,
                yaw_coefficient: 0.02,
                // Sole: 0.23 × 0.12 m centred on the sensor origin; keep 2 cm inside.
                cop_box: [
                    0.5 * g::FOOT_LENGTH_M as f32 - 0.02,
                    0.5 * g::FOOT_LENGTH_M as f32 - 0.02,
                    0.5 * g::FOOT_WIDTH_M as f32 - 0.015,
                ],
                max_normal_n: 2.0 * g::MASS_KG as f32 * g::GRAVITY_MPS2 as f32,
                torque_weight: 1.0,
                regularisation: 1e-5,
            },
            ik: IkSettings::default(),
            kalman: KalmanNoise::default(),
        }
    }
}

/// The controller's operating mode.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// No good frame yet.
    Starting,
    /// Balancing (standing or stepping).
    Balancing,
    /// Bad ticks in a row (≤ hold_ticks): last command held.
    Holding(u32),
    /// Valves centred; counting good frames.
    Safe(u32),
}

/// What the controller did in the last balance tick, for logs and plots.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Telemetry {
    /// Stepping phase.
    pub phase: StepPhase,
    /// Estimated COM (x, y, z).
    pub com: V3,
    /// Estimated COM velocity (x, y, z).
    pub com_vel: V3,
    /// Kalman COM (x, y), velocity, COP, force per axis: (c, ċ, c_p, f).
    pub kalman: [[f32; 4]; 2],
    /// Measured COP (x, y); NaN in flight.
    pub cop_measured: [f32; 2],
    /// Desired COP of the contact solve (x, y).
    pub cop_desired: [f32; 2],
    /// Capture point (x, y) with the force estimate.
    pub capture_point: [f32; 2],
    /// COM reference (x, y, z).
    pub com_ref: V3,
    /// The active plan's footstep (x, y), NaN without a plan.
    pub footstep: [f32; 2],
    /// Feet (left, right) as the estimator holds them (x, y).
    pub feet: [[f32; 2]; 2],
    /// Plans made so far.
    pub plans: u32,
    /// Last plan's solver status is optimal.
    pub plan_optimal: bool,
    /// Steps taken since the last stand.
    pub steps: u32,
    /// Bad ticks seen so far.
    pub bad_ticks: u32,
    /// In safe mode.
    pub safe: bool,
    /// Contact solve succeeded.
    pub contact_ok: bool,
    /// IK solve succeeded.
    pub ik_ok: bool,
}

/// The plan being executed (f32 copy for the references).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ActivePlan {
    spline: ComSpline,
    footstep: [f32; 2],
    /// Time since the spline's first knot (s), advanced every balance tick.
    age_s: f32,
    /// Planned COP per sample (for plots).
    cop: [[f32; N_HORIZON]; 2],
    /// Footsteps looked ahead (1 or 2); replans of this step keep it.
    lookahead: u8,
}

/// What the controller takes from a plan of either lookahead: its status, the next footstep
/// and the COM, COM velocity and COP samples.
struct PlanSamples<P> {
    status: Status,
    footstep: [P; 2],
    com_m: [[P; N_HORIZON]; 2],
    com_vel_mps: [[P; N_HORIZON]; 2],
    cop_m: [[P; N_HORIZON]; 2],
}

impl<P, const V: usize> From<Plan<P, V>> for PlanSamples<P> {
    fn from(p: Plan<P, V>) -> Self {
        PlanSamples {
            status: p.status,
            footstep: p.footstep_m,
            com_m: p.com_m,
            com_vel_mps: p.com_vel_mps,
            cop_m: p.cop_m,
        }
    }
}

/// Bytes of the controller's parts on the target it is compiled for (the memory audit reads the
/// image's copy of these sizes; the names are in the same order). The last entry is the rest:
/// buffers, scalars and padding.
pub const MEMORY_MAP: [(&str, usize); 12] = memory_map::<f64>();

/// [`MEMORY_MAP`] of a controller whose planner runs in `P`.
pub const fn memory_map<P: PlannerFloat>() -> [(&'static str, usize); 12] {
    use core::mem::size_of;
    let parts = [
        (
            "wbc::model (kinematic/inertial tables, FK state)",
            size_of::<Model>(),
        ),
        (
            "estimation::BaseEstimator (floating base, filters)",
            size_of::<BaseEstimator>(),
        ),
        ("estimation::ComKalman", size_of::<ComKalman>()),
        (
            "mpc::StepPlanner (PR-MPC, M = 1 and M = 2, QP workspaces)",
            size_of::<StepPlanner<P>>() + size_of::<StepPlanner2<P>>(),
        ),
        ("stepping::StepMachine", size_of::<StepMachine>()),
        ("active plan (COM spline)", size_of::<Option<ActivePlan>>()),
        ("stepping::SwingTrajectory", size_of::<SwingTrajectory>()),
        ("wbc::ik::Ik", size_of::<Ik>()),
        (
            "wbc::dbfc::ContactSolver (contact QP)",
            size_of::<ContactSolver>(),
        ),
        ("servo::TorqueLoop (400 Hz)", size_of::<TorqueLoop>()),
        (
            "servo::JointServo (5 kHz, fixed point)",
            size_of::<JointServo>(),
        ),
    ];
    let mut out = [("rest (frame, telemetry, scalars, padding)", 0); 12];
    let mut sum = 0;
    let mut i = 0;
    while i < parts.len() {
        out[i] = parts[i];
        sum += parts[i].1;
        i += 1;
    }
    out[11].1 = size_of::<Controller<P>>() - sum;
    out
}

/// The balance controller. Large (the planner's QP workspaces): keep it in a `static` or a box.
#[derive(Debug, Clone)]
pub struct Controller<P: PlannerFloat = f64> {
    /// Tuning in force.
    pub tuning: Tuning,
    model: Model,
    base: BaseEstimator,
    kf: ComKalman,
    planner: StepPlanner<P>,
    planner2: StepPlanner2<P>,
    machine: StepMachine,
    plan: Option<ActivePlan>,
    swing: SwingTrajectory,
    ik: Ik,
    contact: ContactSolver,
    torque: TorqueLoop,
    /// The 5 kHz servo's state (its feed-forward is written by the balance tick).
    pub servo: JointServo,
    frame: SensorFrame,
    mode: Mode,
    fixed_foot: usize,
    goal: [f32; 2],
    com_height: f32,
    last_cop_des: [f32; 2],
    ticks: u32,
    servo_bad: u32,
    last_valve: [i16; NJ],
    last_ik_qd: [f32; NJ],
    steps_begun: u32,
    /// A foot that reached TOUCH without measured contact: not yet known where it is.
    landing_unconfirmed: Option<Side>,
    /// What happened in the last balance tick.
    pub telemetry: Telemetry,
}

fn frame_finite(f: &SensorFrame) -> bool {
    let a = f.joint_position_rad.iter().chain(f.joint_load_n.iter());
    let imu = f
        .imu
        .orientation_wxyz
        .iter()
        .chain(f.imu.angular_rate_rps.iter())
        .chain(f.imu.accel_mps2.iter());
    let feet = f
        .feet
        .iter()
        .flat_map(|w| w.force_n.iter().chain(w.torque_nm.iter()));
    a.chain(imu).chain(feet).all(|v| v.is_finite())
}

impl<P: PlannerFloat> Default for Controller<P> {
    fn default() -> Self {
        Self::new(Tuning::default())
    }
}

impl<P: PlannerFloat> Controller<P> {
    /// A controller with `tuning`, waiting for its first frame. Always inlined, so a caller
    /// constructing it in a static can have most of it written in place rather than through a
    /// stack copy (the MCU image's start-up stack is audited).
    #[inline(always)]
    pub fn new(tuning: Tuning) -> Self {
        let model = Model::new();
        let omega_sq = g::OMEGA_SQ as f32;
        let mut planner = StepPlanner::new();
        let mut planner2 = StepPlanner2::new();
        let schedule = match planner.set_schedule(tuning.schedule) {
            Ok(()) => tuning.schedule,
            Err(_) => StepSchedule::CONFIGURED,
        };
        // The same (validated) schedule for both lookaheads.
        let _ = planner2.set_schedule(schedule);
        let timing = StepTiming {
            liftoff_s: schedule.liftoff_s as f32,
            touchdown_s: schedule.touchdown_s as f32,
            twilight_s: tuning.twilight_s,
            max_extra_shift_s: tuning.max_extra_shift_s,
            unload_n: 40.0,
            contact_n: 100.0,
            min_swing_fraction: 0.6,
            max_late_touchdown_s: g::MAX_LATE_TOUCHDOWN_S as f32,
        };
        Controller {
            tuning,
            kf: ComKalman::new(
                omega_sq,
                model.total_mass,
                BALANCE_DT_S,
                tuning.kalman,
                [0.0; 2],
            ),
            base: BaseEstimator::new(tuning.velocity_cutoff_hz, BALANCE_DT_S),
            ik: Ik::new(Pose::default(), [0.0; NJ], tuning.ik),
            model,
            planner,
            planner2,
            machine: StepMachine::new(timing),
            plan: None,
            swing: SwingTrajectory::default(),
            contact: ContactSolver::new(tuning.contact),
            torque: TorqueLoop::new(tuning.torque),
            servo: JointServo::new(tuning.torque.ku_q16()),
            frame: SensorFrame::default(),
            mode: Mode::Starting,
            fixed_foot: 0,
            goal: [0.0; 2],
            com_height: g::COM_HEIGHT_M as f32,
            last_cop_des: [0.0; 2],
            ticks: 0,
            servo_bad: 0,
            last_valve: [0; NJ],
            last_ik_qd: [0.0; NJ],
            steps_begun: 0,
            landing_unconfirmed: None,
            telemetry: Telemetry::default(),
        }
    }

    /// The controller's robot model (e.g. to perturb its masses in a model-error test).
    pub fn model_mut(&mut self) -> &mut Model {
        &mut self.model
    }

    /// The operating mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// The 5 kHz servo tick: load counts in, valve counts out (fixed point only).
    pub fn servo_tick<H: LoadSource + ValveSink>(&mut self, hal: &mut H) {
        let mut loads = LoadFrame::default();
        let mut cmd = ValveCommand::default();
        match hal.read_loads(&mut loads) {
            Ok(()) => {
                self.servo_bad = 0;
                self.servo.tick(&loads.load_counts, &mut cmd.valve_counts);
            }
            Err(_) => {
                self.servo_bad = self.servo_bad.saturating_add(1);
                if self.servo_bad <= self.tuning.servo_hold_ticks {
                    cmd.valve_counts = self.last_valve;
                }
            }
        }
        self.last_valve = cmd.valve_counts;
        let _ = hal.write(&cmd);
    }

    /// The 400 Hz balance tick.
    pub fn balance_tick<H: SensorSource>(&mut self, hal: &mut H) {
        let mut frame = self.frame;
        let good = hal.read(&mut frame).is_ok() && frame_finite(&frame);
        self.ticks = self.ticks.wrapping_add(1);
        if !good {
            self.telemetry.bad_ticks = self.telemetry.bad_ticks.saturating_add(1);
            self.mode = match self.mode {
                Mode::Starting => Mode::Starting,
                Mode::Balancing => Mode::Holding(1),
                Mode::Holding(n) if n < self.tuning.hold_ticks => Mode::Holding(n + 1),
                Mode::Holding(_) | Mode::Safe(_) => Mode::Safe(0),
            };
            if matches!(self.mode, Mode::Safe(_) | Mode::Starting) {
                self.servo.enabled = false;
            }
            self.telemetry.safe = matches!(self.mode, Mode::Safe(_));
            return;
        }
        self.frame = frame;
        match self.mode {
            Mode::Safe(n) if n + 1 < self.tuning.recover_ticks => {
                self.mode = Mode::Safe(n + 1);
                return;
            }
            Mode::Safe(_) | Mode::Starting => {
                self.restart();
            }
            _ => {}
        }
        self.mode = Mode::Balancing;
        self.telemetry.safe = false;
        self.control();
    }

    /// Re-initialises estimation, IK and the state machine from the current frame.
    fn restart(&mut self) {
        let t = self.tuning;
        self.base = BaseEstimator::new(t.velocity_cutoff_hz, BALANCE_DT_S);
        self.machine.stand();
        self.plan = None;
        self.fixed_foot = 0;
        let est = self.estimate();
        let com = est.kin.com;
        self.kf.reset([com[0], com[1]]);
        self.com_height = com[2];
        self.goal = self.feet_mid();
        self.ik = Ik::new(est.kin.pelvis, est.q, t.ik);
        self.last_ik_qd = [0.0; NJ];
        self.steps_begun = 0;
        self.landing_unconfirmed = None;
        self.torque.integral = [0.0; NJ];
        self.last_cop_des = [com[0], com[1]];
        self.servo.enabled = true;
    }

    fn feet_mid(&self) -> [f32; 2] {
        let f = &self.base.foot_world;
        [
            0.5 * (f[0].pos[0] + f[1].pos[0]),
            0.5 * (f[0].pos[1] + f[1].pos[1]),
        ]
    }

    fn estimate(&mut self) -> BaseState {
        let f = &self.frame;
        let q = f.joint_position_rad;
        let rot = quat_to_mat(f.imu.orientation_wxyz);
        let imu = ImuInput {
            rot,
            gyro: f.imu.angular_rate_rps,
            specific_force: f.imu.accel_mps2,
        };
        self.base.update(
            &self.model,
            &q,
            &imu,
            self.fixed_foot,
            g::GRAVITY_MPS2 as f32,
        )
    }

    fn swing_index(&self) -> usize {
        self.machine.swing.index()
    }

    /// The COP range of the current support (x, y) for the no-step test: the box over both feet
    /// shrunk to the MPC's Δ.
    fn support_box(&self) -> [[f32; 2]; 2] {
        let f = &self.base.foot_world;
        let dx = g::COP_HALF_LENGTH_M as f32 - self.tuning.step_margin_m[0];
        let dy = g::COP_HALF_WIDTH_M as f32 - self.tuning.step_margin_m[1];
        [
            [
                f[0].pos[0].min(f[1].pos[0]) - dx,
                f[0].pos[0].max(f[1].pos[0]) + dx,
            ],
            [
                f[0].pos[1].min(f[1].pos[1]) - dy,
                f[0].pos[1].max(f[1].pos[1]) + dy,
            ],
        ]
    }

    /// Plans (or replans, warm-started) the current step, looking `lookahead` footsteps ahead.
    fn plan_step(&mut self, elapsed: f32, replan: bool, lookahead: u8) -> bool {
        let kf = &self.kf.axis;
        let r = |v: f32| P::from_f64(v as f64);
        let axis = |a: usize| AxisState {
            com_m: r(kf[a].x[0]),
            com_vel_mps: r(kf[a].x[1]),
            cop_m: r(kf[a].x[2]),
            force_n: r(kf[a].x[3]),
        };
        let f = &self.base.foot_world;
        let swing = self.machine.swing;
        let sp = f[swing.index()].pos;
        let req = PlanRequest {
            state: LipmState {
                x: axis(0),
                y: axis(1),
            },
            left_foot_m: [r(f[0].pos[0]), r(f[0].pos[1])],
            right_foot_m: [r(f[1].pos[0]), r(f[1].pos[1])],
            swing,
            step_ref_m: [r(sp[0]), r(sp[1])],
            mode: StepMode::Step,
            elapsed_s: r(elapsed),
        };
        let res = match (lookahead >= 2, replan) {
            (false, false) => self.planner.plan(&req).map(PlanSamples::from),
            (false, true) => self.planner.replan(&req).map(PlanSamples::from),
            (true, false) => self.planner2.plan(&req).map(PlanSamples::from),
            (true, true) => self.planner2.replan(&req).map(PlanSamples::from),
        };
        let Ok(PlanSamples {
            status,
            footstep,
            com_m,
            com_vel_mps,
            cop_m,
        }) = res
        else {
            return false;
        };
        if !(footstep.iter().all(|v| v.is_finite())) {
            return false;
        }
        self.telemetry.plans = self.telemetry.plans.saturating_add(1);
        self.telemetry.plan_optimal = status == Status::Optimal;
        let (w2, m) = (g::OMEGA_SQ, g::MASS_KG);
        let mut knots = [[[0.0f32; 3]; COM_KNOTS]; 2];
        for a in 0..2 {
            let s = &kf[a].x;
            let acc0 = w2 * (s[0] - s[2]) as f64 + s[3] as f64 / m;
            knots[a][0] = [s[0], s[1], acc0 as f32];
            for k in 0..N_HORIZON {
                let (c, cp) = (com_m[a][k].to_f64(), cop_m[a][k].to_f64());
                let acc = w2 * (c - cp) + s[3] as f64 / m;
                knots[a][k + 1] = [c as f32, com_vel_mps[a][k].to_f64() as f32, acc as f32];
            }
        }
        let mut cop = [[0.0f32; N_HORIZON]; 2];
        for a in 0..2 {
            for k in 0..N_HORIZON {
                cop[a][k] = cop_m[a][k].to_f64() as f32;
            }
        }
        self.plan = Some(ActivePlan {
            spline: ComSpline::new(&knots, g::TIMESTEP_S as f32),
            footstep: [footstep[0].to_f64() as f32, footstep[1].to_f64() as f32],
            age_s: 0.0,
            cop,
            lookahead,
        });
        true
    }

    fn control(&mut self) {
        let t = self.tuning;
        let frame = self.frame;
        // --- Estimation (Sec. IV-B steps 1-7).
        let est = self.estimate();
        let feet_cop = [
            foot_cop(frame.feet[0].force_n, frame.feet[0].torque_nm, 20.0),
            foot_cop(frame.feet[1].force_n, frame.feet[1].torque_nm, 20.0),
        ];
        let cop = combined_cop(&feet_cop, &est.soles);
        let com = est.kin.com;
        let jc = self.model.com_jacobian(&est.kin);
        let mut com_vel = [0.0f32; 3];
        for a in 0..3 {
            com_vel[a] = (0..NV).map(|c| jc[a][c] * est.nu[c]).sum();
        }
        let meas = [0, 1].map(|a| AxisMeasurement {
            com_m: Some(com[a]),
            cop_m: cop.map(|c| c[a]),
            accel_mps2: Some(est.accel_w[a]),
        });
        let u = [
            self.last_cop_des[0] - self.kf.axis[0].x[2],
            self.last_cop_des[1] - self.kf.axis[1].x[2],
        ];
        // The COP input is a per-tick increment toward the commanded COP, limited to what the
        // feet can do in a tick.
        let u = u.map(|v| v.clamp(-0.02, 0.02));
        self.kf.step(u, &meas);
        let kf = self.kf.axis;
        let (w2, mass) = (g::OMEGA_SQ as f32, self.model.total_mass);
        let omega = libm::sqrtf(w2);
        let xi = [
            capture_point(kf[0].x[0], kf[0].x[1], kf[0].x[3], omega, mass),
            capture_point(kf[1].x[0], kf[1].x[1], kf[1].x[3], omega, mass),
        ];
        // The step trigger's capture point sees the force estimate as the plan does: a push in
        // progress that fades, not a force that lasts.
        let xi_step = [0, 1].map(|a| {
            capture_point(kf[a].x[0], kf[a].x[1], 0.0, omega, mass)
                + force_offset_m(kf[a].x[3] as f64) as f32
        });

        // --- Stepping state machine (Fig. 6).
        let sw = self.swing_index();
        let swing_fz = frame.feet[sw].force_n[2];
        let ev = self.machine.tick(BALANCE_DT_S, swing_fz);
        match ev {
            Event::Entered(StepPhase::Swing) => {
                let target = self
                    .plan
                    .map_or([est.soles[sw].pos[0], est.soles[sw].pos[1]], |p| p.footstep);
                let start = self.ik_sole(sw).pos;
                self.swing = SwingTrajectory::new(
                    start,
                    [target[0], target[1], 0.0],
                    t.swing_height_m,
                    self.machine.swing_duration(),
                );
            }
            Event::Entered(StepPhase::Touch) => {
                // The foot is down where it is (only with contact evidence): it becomes a known,
                // fixed foot. Without contact it stays unknown until contact is measured.
                self.landing_unconfirmed = Some(self.machine.swing);
            }
            Event::Entered(StepPhase::Stand) => {
                self.plan = None;
                self.goal = self.feet_mid();
            }
            _ => {}
        }
        if let Some(side) = self.landing_unconfirmed {
            let i = side.index();
            if frame.feet[i].force_n[2] > self.machine.timing.contact_n {
                self.base.set_foot(i, &est.soles[i]);
                self.landing_unconfirmed = None;
            }
        }
        if self.machine.phase == StepPhase::Stand {
            // In double support the fixed foot is the more loaded one (with 100 N hysteresis);
            // both feet's poses are known, so switching keeps the estimate continuous.
            let fixed = self.fixed_foot.min(1);
            let other = 1 - fixed;
            if frame.feet[other].force_n[2] > frame.feet[fixed].force_n[2] + 100.0
                && self.landing_unconfirmed.is_none()
            {
                self.fixed_foot = other;
            }
            let b = self.support_box();
            let inside = (0..2).all(|a| xi_step[a] >= b[a][0] && xi_step[a] <= b[a][1]);
            if !inside && self.steps_begun < t.max_steps {
                // Step with the foot on the side the capture point left toward (laterally), or
                // the less loaded foot for a push along the feet.
                let mid = self.feet_mid();
                let lateral = xi_step[1] - mid[1];
                let swing = if lateral.abs() > 0.02 {
                    if lateral > 0.0 {
                        Side::Left
                    } else {
                        Side::Right
                    }
                } else if frame.feet[0].force_n[2] < frame.feet[1].force_n[2] {
                    Side::Left
                } else {
                    Side::Right
                };
                self.machine.begin_step(swing);
                self.fixed_foot = swing.other().index();
                // Two footsteps ahead only while two steps remain: the last one must stop.
                let remaining = t.max_steps - self.steps_begun;
                let lookahead = if t.lookahead >= 2 && remaining >= 2 {
                    2
                } else {
                    1
                };
                self.steps_begun = self.steps_begun.saturating_add(1);
                if !self.plan_step(0.0, false, lookahead) {
                    self.machine.stand();
                }
            }
        } else if t.replan_every_ticks > 0
            && self.ticks.is_multiple_of(t.replan_every_ticks)
            && matches!(
                self.machine.phase,
                StepPhase::Shift | StepPhase::Lift | StepPhase::Swing
            )
        {
            let e = self.machine.t_step;
            let lookahead = self.plan.map_or(1, |p| p.lookahead);
            if self.plan_step(e, true, lookahead) && self.machine.phase == StepPhase::Swing {
                // The footstep follows the replan until the foot starts its descent; later the
                // leg could not reach a moved target anyway.
                let ts = e - self.machine.swing_start_s;
                if let Some(p) = self.plan
                    && ts < RETARGET_UNTIL * self.swing.duration()
                {
                    self.swing.retarget(ts, p.footstep);
                }
            }
        }

        // --- References.
        let phase = self.machine.phase;
        let sw = self.swing_index();
        let (com_ref, com_vel_ref, mut com_acc) = match self.plan {
            None => {
                // Capture-point regulator to the goal (eq. 32 with K_p = kω, K_d = ω + k).
                let k = t.capture_gain;
                let mut acc = [0.0f32; 2];
                for a in 0..2 {
                    let cp_des = xi[a] + k * (xi[a] - self.goal[a]) / omega;
                    acc[a] = w2 * (kf[a].x[0] - cp_des) + kf[a].x[3] / mass;
                }
                (
                    [self.goal[0], self.goal[1], self.com_height],
                    [0.0; 3],
                    [acc[0], acc[1], 0.0],
                )
            }
            Some(p) => {
                let r = p.spline.eval(p.age_s);
                let mut acc = [0.0f32; 2];
                for a in 0..2 {
                    acc[a] = r[a][2]
                        + t.com_gains[0] * (r[a][0] - kf[a].x[0])
                        + t.com_gains[1] * (r[a][1] - kf[a].x[1]);
                }
                (
                    [r[0][0], r[1][0], self.com_height],
                    [r[0][1], r[1][1], 0.0],
                    [acc[0], acc[1], 0.0],
                )
            }
        };
        if let Some(p) = &mut self.plan {
            p.age_s += BALANCE_DT_S;
        }
        com_acc[2] =
            t.height_gains[0] * (self.com_height - com[2]) - t.height_gains[1] * com_vel[2];
        let mut soles = self.base.foot_world;
        let mut sole_vel = [ZERO; 2];
        match phase {
            StepPhase::Swing => {
                let ts = self.machine.t_step - self.machine.swing_start_s;
                let r = self.swing.eval(ts);
                soles[sw].pos = [r[0][0], r[1][0], r[2][0]];
                sole_vel[sw] = [r[0][1], r[1][1], r[2][1]];
                // Past the planned touchdown without contact: reach down for the ground.
                let late = ts - self.swing.duration();
                if late > 0.0 {
                    soles[sw].pos[2] -= (REACH_DOWN_MPS * late).min(REACH_DOWN_MAX_M);
                    sole_vel[sw][2] = -REACH_DOWN_MPS;
                }
            }
            // Landed with contact: the foot is held where it landed (`foot_world`); until contact
            // is measured it keeps reaching for the planned footstep.
            StepPhase::Touch if self.landing_unconfirmed.is_some() => {
                let r = self.swing.eval(self.swing.duration());
                soles[sw].pos = [r[0][0], r[1][0], r[2][0]];
            }
            _ => {}
        }
        let yaw = 0.5 * (yaw_of(&soles[0].rot) + yaw_of(&soles[1].rot));
        let target = IkTarget {
            soles,
            sole_vel,
            com: com_ref,
            com_vel: com_vel_ref,
            pelvis_rot: rot_z(yaw),
        };
        let ik_ok = self.ik.step(&self.model, &target, BALANCE_DT_S);

        // --- DBFC: contact wrenches for the COM acceleration (eq. 1), then inverse dynamics.
        let fext = [kf[0].x[3], kf[1].x[3], 0.0];
        let gz = g::GRAVITY_MPS2 as f32;
        let force = sub(scale(mass, add(com_acc, [0.0, 0.0, gz])), fext);
        let rot_err = rotation_error(&mm(&target.pelvis_rot, &transpose(&est.kin.pelvis.rot)));
        let omega_p = [est.nu[3], est.nu[4], est.nu[5]];
        let torque = sub(
            scale(t.posture_gains[0], rot_err),
            scale(t.posture_gains[1], omega_p),
        );
        let load = self.machine.load_fraction();
        let w = self.contact.solve(com, force, torque, &est.soles, load);
        let contact_ok = w.status == Status::Optimal || w.status == Status::IterationLimit;
        // Desired COP for the Kalman filter's input and the plots: eqs. 24-25 on the wrenches
        // the contact solve chose, each taken back into its sole frame.
        let local = |i: usize| {
            let (f, tq) = w.world[i];
            let r = &est.soles[i].rot;
            foot_cop(mtv(r, f), mtv(r, tq), 1e-3)
        };
        if let Some(c) = combined_cop(&[local(0), local(1)], &est.soles) {
            self.last_cop_des = c;
        }
        // Eq. 33's accelerations: the COM's for the base, and the IK's joint accelerations (the
        // swing foot's P̈ through the IK), by differencing its joint velocities.
        let mut dnu = [0.0f32; NV];
        dnu[0..3].copy_from_slice(&com_acc);
        // The swing leg's stiff gains and feed-forward only while the foot is in the air: from
        // touchdown the leg is a stance leg again (stiff gains there would press a foot that
        // landed on its heel or toe flat with a jolt that bounces the robot off the ground).
        let swing_leg =
            |j: usize| matches!(phase, StepPhase::Lift | StepPhase::Swing) && j / 6 == sw && j < 12;
        for j in 0..NJ {
            let a = (self.ik.qd[j] - self.last_ik_qd[j]) / BALANCE_DT_S;
            if swing_leg(j) && a.is_finite() {
                dnu[6 + j] = a.clamp(-100.0, 100.0);
            }
        }
        self.last_ik_qd = self.ik.qd;
        let (tau_id, _residual) =
            self.model
                .inverse_dynamics(&est.kin, &est.nu, &dnu, [0.0, 0.0, -gz], &w.world);

        // --- Eq. 38: feed-forward plus low-gain PD, then the torque loop (eqs. 36-37).
        let mut tau = [0.0f32; NJ];
        for j in 0..NJ {
            let [kp, kd] = if swing_leg(j) { t.swing_pd } else { t.joint_pd };
            let qd = est.nu[6 + j];
            tau[j] = tau_id[j] + kp * (self.ik.q[j] - est.q[j]) + kd * (self.ik.qd[j] - qd);
        }
        let mut qd = [0.0f32; NJ];
        qd.copy_from_slice(&est.nu[6..]);
        let v_ff = self
            .torque
            .update(&tau, &est.q, &qd, &frame.joint_load_n, BALANCE_DT_S);
        self.servo.v_ff = v_ff;
        self.servo.enabled = true;

        // --- Telemetry.
        let tm = &mut self.telemetry;
        tm.phase = phase;
        tm.com = com;
        tm.com_vel = com_vel;
        tm.kalman = [kf[0].x, kf[1].x];
        tm.cop_measured = cop.unwrap_or([f32::NAN; 2]);
        tm.cop_desired = self.last_cop_des;
        tm.capture_point = xi;
        tm.com_ref = com_ref;
        tm.footstep = self.plan.map_or([f32::NAN; 2], |p| p.footstep);
        tm.feet = [
            [
                self.base.foot_world[0].pos[0],
                self.base.foot_world[0].pos[1],
            ],
            [
                self.base.foot_world[1].pos[0],
                self.base.foot_world[1].pos[1],
            ],
        ];
        tm.steps = self.machine.steps;
        tm.contact_ok = contact_ok;
        tm.ik_ok = ik_ok;
    }

    fn ik_sole(&self, side: usize) -> Pose {
        let k = self.model.kinematics(&self.ik.pelvis, &self.ik.q);
        self.model.sole(&k, side)
    }

    /// The planned COP of the active plan per sample (x, y), for plots.
    pub fn planned_cop(&self) -> Option<[[f32; N_HORIZON]; 2]> {
        self.plan.map(|p| p.cop)
    }
}
