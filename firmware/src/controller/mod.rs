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
//! # Actuator trouble (documented behaviour)
//! * A joint load count that repeats for `controller.toml`'s `stuck_load_s` is a stuck load cell:
//!   that joint is position-servoed by flow from then on ([`Controller::stuck_load_cell`]).
//! * A servo valve whose joint moves off the flow its commands ask for, by more than
//!   `stuck_valve_mismatch` of full opening for `stuck_valve_s` ([`crate::servo::ValveWatch`]),
//!   is stuck: every servo tick from then on centres it and closes its isolation valves
//!   ([`hal::valves::ValveCommand::isolate`]; in safe mode too), and the IK holds the joint at
//!   its measured angle while the other joints balance ([`Controller::stuck_valve`]).
//! * Both are latched for the first joint found; a second stuck cell or valve is not handled.
//!
//! No path writes a non-finite or out-of-range valve command: the servo is integer-only and every
//! float-to-count conversion is checked.
//!
//! # The balance tick, stage by stage
//!
//! `Controller::control` is the paper's Fig. 7 in order, one function per stage (private modules
//! of `firmware/src/controller/`):
//!
//! | stage | function | module |
//! |---|---|---|
//! | 1 estimate: floating base, COP, COM Kalman filter, capture points | `estimate` | `estimate` |
//! | 2 decide the step: state machine, trigger, (re)plans | `decide_step` | `decide` (rules in [`crate::stepping`]) |
//! | plan: PR-MPC one or two footsteps ahead, the COM spline | `plan_step` | `plan` |
//! | 3 references: COM (regulator or spline), feet | `references` | `references` |
//! | 4 IK | `Ik::step` | [`crate::wbc::ik`] |
//! | 5 contact wrenches (DBFC) | `contact_forces` | `whole_body` |
//! | 6 inverse dynamics + PD | `joint_torques` | `whole_body` |
//! | 7 torque loop → servo feed-forward | `torque_loop` | `whole_body` |
//! | 8 telemetry | `record` | `telemetry` |

mod decide;
mod estimate;
mod plan;
mod references;
mod telemetry;
mod whole_body;

pub use whole_body::{LEG_JOINTS, leg_of};

use crate::estimation::{BaseEstimator, ComKalman, KalmanNoise};
use crate::generated as g;
use crate::mpc::planner::N_HORIZON;
use crate::mpc::{PlannerFloat, StepPlanner, StepPlanner2, StepRegion, StepSchedule};
use crate::servo::{JointServo, TorqueLoop, TorqueSettings, ValveWatch, ValveWatchSettings};
use crate::settings::{InvalidSetting, non_negative};
use crate::stepping::{StepMachine, StepPhase, StepTiming, SwingTrajectory};
use crate::wbc::dbfc::{ContactSettings, ContactSolver};
use crate::wbc::ik::{Ik, IkSettings};
use crate::wbc::math3::finite;
use crate::wbc::model::{Model, N_JOINTS, Pose};
use hal::Side;
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::{ValveCommand, ValveSink};
use plan::ActivePlan;

/// Balance-loop period (s), from `hal`'s rate.
pub const BALANCE_DT_S: f32 = 1.0 / hal::BALANCE_HZ as f32;

/// Whole balance ticks in `s` seconds (`controller.toml`'s times), rounded.
const fn balance_ticks(s: f64) -> u32 {
    (s * hal::BALANCE_HZ as f64 + 0.5) as u32
}

/// An instruction or cycle counter read between the balance tick's stages
/// ([`Controller::balance_tick_timed`]); wrapping differences are taken.
pub trait TickClock {
    /// The counter now.
    fn now(&mut self) -> u32;
}

/// No counter (what [`Controller::balance_tick`] uses): every stage reads 0.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoClock;

impl TickClock for NoClock {
    #[inline(always)]
    fn now(&mut self) -> u32 {
        0
    }
}

/// Stages of [`Controller::stage_counts`].
pub const N_STAGES: usize = 9;

/// The balance tick's stages in the order of [`Controller::stage_counts`] (the table above; the
/// PR-MPC stage is the trigger check and every plan of the tick: timing candidates, replans and
/// the COM spline fit).
pub const STAGES: [&str; N_STAGES] = [
    "estimation",
    "step decision",
    "PR-MPC",
    "references",
    "IK",
    "contact QP",
    "inverse dynamics + PD",
    "torque loop",
    "telemetry",
];

/// Slots of [`Tuning::swing_candidates_s`].
pub const SWING_CANDIDATES: usize = 4;

/// Part of the swing during which a replan moves the footstep (`controller.toml`).
const RETARGET_UNTIL: f32 = g::RETARGET_UNTIL as f32;

/// A standing foot without load this far above the floor has lifted off (m, `controller.toml`).
const LIFTED_M: f32 = g::LIFTED_HEIGHT_M as f32;
/// Balance ticks a standing foot must stay up to count as lifted off (not a landing's bounce).
const LIFTED_TICKS: u32 = balance_ticks(g::LIFTED_S);
/// Balance ticks after a touchdown during which a lifted foot takes the closing step.
const CLOSING_STEP_TICKS: u32 = balance_ticks(g::CLOSING_STEP_WINDOW_S);
/// Ticks after its first contact that a landed foot is recorded again (it may still slide).
const LANDING_SETTLE_TICKS: u32 = balance_ticks(g::LANDING_SETTLE_S);
/// Fraction of the IK's orientation error to the estimated pelvis removed per balance tick
/// outside the swing (time constant `ik_rot_blend_s`): after a swing, in which the IK kept its own
/// orientation, it comes back without a jump in the stance legs' joint targets.
const IK_ROT_BLEND: f32 = (BALANCE_DT_S as f64 / g::IK_ROT_BLEND_S) as f32;

/// Speed at which a swing foot that is late for touchdown reaches below its target (m/s).
const REACH_DOWN_MPS: f32 = g::REACH_DOWN_MPS as f32;
/// How far below its target a late swing foot may reach (m).
const REACH_DOWN_MAX_M: f32 = g::REACH_DOWN_MAX_M as f32;

/// Balance ticks of all-zero or frozen F/T readings that make a dropout (`controller.toml`).
const FT_DROPOUT_TICKS: u32 = balance_ticks(g::FT_DROPOUT_S);
/// A foot whose F/T has dropped out is taken as on the floor within this height of it (m).
const TOUCH_HEIGHT_M: f32 = g::TOUCH_HEIGHT_M as f32;
pub use crate::servo::SERVO_HZ;
/// Servo ticks of one unchanged load count that make a stuck load cell (`controller.toml`).
const STUCK_LOAD_TICKS: u16 = servo_ticks(g::STUCK_LOAD_S) as u16;

/// The stuck-valve watch's settings (`controller.toml`).
const VALVE_WATCH: ValveWatchSettings = ValveWatchSettings {
    filter_s: g::STUCK_VALVE_FILTER_S as f32,
    threshold: g::STUCK_VALVE_MISMATCH as f32,
    ticks: balance_ticks(g::STUCK_VALVE_S) as u16,
};

/// Whole servo ticks in `s` seconds (`controller.toml`'s times), rounded.
const fn servo_ticks(s: f64) -> u32 {
    (s * SERVO_HZ as f64 + 0.5) as u32
}

/// The controller's tuning (defaults documented per field; none comes from the paper unless
/// it says so). The gains' defaults come from `controller.toml [balance]` through codegen.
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
    /// The IK's floating base starts each tick at the estimated pelvis (position always,
    /// orientation outside the swing; see `Controller::anchor_ik`). Off: the IK integrates its own
    /// base, as before (kept to compare).
    pub ik_anchored: bool,
    /// Joint PD for the swing leg.
    pub swing_pd: [f32; 2],
    /// Margin (x, y) inside the support's COP range for the step trigger (m): a step starts when
    /// the capture point leaves the support box (over both feet, Δ beyond them) shrunk by this
    /// much; negative values enlarge it. Negative by default: the contact solve's hip strategy
    /// holds pushes whose LIPM capture point is beyond the box, so the trigger waits for the
    /// capture point the standing controller measurably cannot hold (`sweep fig14`, no-step row).
    pub step_margin_m: [f32; 2],
    /// The trigger's margin (x, y) settling after a step, as `step_margin_m` (m; default
    /// `controller.toml`'s `settling_margin_x_m`/`_y_m`, negated).
    pub settling_margin_m: [f32; 2],
    /// Steps allowed after a start-up (0 = the no-step mode; `u32::MAX` = unlimited).
    pub max_steps: u32,
    /// Cross-over steps: a step that starts with a side step also plans the other foot
    /// crossing over in front of and behind the stance foot ([`crate::mpc::StepRegion`]), one
    /// plan per balance tick of the weight shift, and takes whichever of the three costs least
    /// (eq. 15). Off: side steps only (the paper's).
    pub cross_over: bool,
    /// A swing foot that the body's motion has already lifted off the floor in the weight shift
    /// starts its swing at once (`StepMachine::airborne`). Off: it is held at its record until
    /// the planned lift-off, as the paper's clock-driven state machine does.
    pub early_swing: bool,
    /// The step trigger also tests the convex hull of both feet's COP ranges
    /// (`stepping::TriggerRegion::hull_contains`), not only their per-axis box, which in a
    /// diagonal stance holds two corners no COP reaches: a capture point outside the hull for more
    /// than `hull_dwell_ticks` starts a step even inside the box. Off: the box alone (as before
    /// the stepping work's fix 9, docs/results/stepping.md).
    pub hull_trigger: bool,
    /// Balance ticks the capture point must stay outside the hull (inside the box) before it
    /// starts a step (`controller.toml`'s `hull_dwell_s`): at the first touchdown of a long
    /// forward step the capture point is briefly there, ahead of the rear foot and inward of the
    /// front one, where both feet brake it; a closing step begun at once falls (fix 9).
    pub hull_dwell_ticks: u32,
    /// Footsteps the PR-MPC looks ahead (1 or 2; other values plan one step). A step plans with
    /// two only while at least two steps remain of `max_steps`: the last step allowed is planned
    /// to stop.
    pub lookahead: u8,
    /// Swing height (m).
    pub swing_height_m: f32,
    /// Extra time the weight shift may take past the planned lift-off (s; `controller.toml`).
    /// With a value the state machine cannot run (`StepTiming::validate`) the controller takes
    /// the configured one.
    pub max_extra_shift_s: f32,
    /// Twilight phases' length (s; `controller.toml`; as `max_extra_shift_s` if invalid).
    pub twilight_s: f32,
    /// Replan every this many ticks during a step (0 = only at the push and touchdown, as the
    /// paper's experiments; default `controller.toml`'s `replan_every_s`).
    pub replan_every_ticks: u32,
    /// The step's phase schedule (planned lift-off and touchdown): the state machine's clock and
    /// the plan's phases (invalid schedules fall back to the configured one).
    pub schedule: StepSchedule,
    /// Swing durations to choose from per step (s; 0 = unused slot): at the trigger the PR-MPC is
    /// solved for each (same weight shift) and the step takes the cheapest optimal plan's. All
    /// zero: always the configured schedule.
    pub swing_candidates_s: [f32; SWING_CANDIDATES],
    /// Joint velocity filter cut-off (Hz; `controller.toml`).
    pub velocity_cutoff_hz: f32,
    /// Time constant pulling the estimator's gyro yaw toward the fixed foot's (s;
    /// `controller.toml`'s `foot_yaw_tau_s`; 0: the yaw from the fixed foot's record alone).
    pub foot_yaw_tau_s: f32,
    /// Bad balance ticks the last command is held (then the safe mode; `controller.toml`'s
    /// `hold_s`).
    pub hold_ticks: u32,
    /// Good frames needed to leave the safe mode (`recover_s`).
    pub recover_ticks: u32,
    /// Failed load reads the servo holds its last command for (`servo_hold_s`).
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
            com_gains: g::COM_GAINS.map(|v| v as f32),
            capture_gain: g::CAPTURE_GAIN as f32,
            height_gains: g::HEIGHT_GAINS.map(|v| v as f32),
            posture_gains: g::POSTURE_GAINS.map(|v| v as f32),
            joint_pd: g::JOINT_PD.map(|v| v as f32),
            ik_anchored: true,
            swing_pd: g::SWING_PD.map(|v| v as f32),
            step_margin_m: [-g::TRIGGER_MARGIN_X_M as f32, -g::TRIGGER_MARGIN_Y_M as f32],
            settling_margin_m: [
                -g::SETTLING_MARGIN_X_M as f32,
                -g::SETTLING_MARGIN_Y_M as f32,
            ],
            max_steps: u32::MAX,
            cross_over: true,
            early_swing: true,
            hull_trigger: true,
            hull_dwell_ticks: balance_ticks(g::HULL_DWELL_S),
            lookahead: 1,
            swing_height_m: g::SWING_HEIGHT_M as f32,
            max_extra_shift_s: g::MAX_EXTRA_SHIFT_S as f32,
            twilight_s: g::TWILIGHT_S as f32,
            replan_every_ticks: balance_ticks(g::REPLAN_EVERY_S),
            schedule: StepSchedule::CONFIGURED,
            swing_candidates_s: [0.0; SWING_CANDIDATES],
            velocity_cutoff_hz: g::VELOCITY_CUTOFF_HZ as f32,
            foot_yaw_tau_s: g::FOOT_YAW_TAU_S as f32,
            hold_ticks: balance_ticks(g::HOLD_S),
            recover_ticks: balance_ticks(g::RECOVER_S),
            servo_hold_ticks: servo_ticks(g::SERVO_HOLD_S),
            torque: TorqueSettings::default(),
            contact: ContactSettings::default(),
            ik: IkSettings::default(),
            kalman: KalmanNoise::default(),
        }
    }
}

impl Tuning {
    /// Checks the tuning: the balance gains finite and ≥ 0, the joint-velocity filter's cut-off
    /// in (0, 200) Hz, and each part's own `validate` (torque loop, contact, IK, Kalman noise).
    /// The step timing is checked apart, by the schedule's and `StepTiming`'s checks.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        self.validate_gains()?;
        self.validate_cutoff()?;
        self.torque.validate()?;
        self.contact.validate()?;
        self.ik.validate()?;
        self.kalman.validate()
    }

    fn validate_gains(&self) -> Result<(), InvalidSetting> {
        let pairs = [
            self.com_gains,
            self.height_gains,
            self.posture_gains,
            self.joint_pd,
            self.swing_pd,
        ];
        non_negative(pairs.as_flattened(), InvalidSetting::BalanceGain)?;
        non_negative(&[self.capture_gain], InvalidSetting::BalanceGain)
    }

    fn validate_cutoff(&self) -> Result<(), InvalidSetting> {
        let f = self.velocity_cutoff_hz;
        if f > 0.0 && f < 0.5 / BALANCE_DT_S {
            Ok(())
        } else {
            Err(InvalidSetting::VelocityCutoff)
        }
    }

    /// This tuning with each group that fails its check (the balance gains, the cut-off, the
    /// torque loop, contact, IK or Kalman settings) replaced by the configured one (the
    /// default's, from `controller.toml`): what [`Controller::new`] runs with, so a bad setting
    /// costs its group's tuning, never a NaN or a stalled solver.
    pub fn or_configured(self) -> Self {
        let c = Tuning::default();
        let mut t = self;
        if self.validate_gains().is_err() {
            t.com_gains = c.com_gains;
            t.capture_gain = c.capture_gain;
            t.height_gains = c.height_gains;
            t.posture_gains = c.posture_gains;
            t.joint_pd = c.joint_pd;
            t.swing_pd = c.swing_pd;
        }
        if self.validate_cutoff().is_err() {
            t.velocity_cutoff_hz = c.velocity_cutoff_hz;
        }
        if self.torque.validate().is_err() {
            t.torque = c.torque;
        }
        if self.contact.validate().is_err() {
            t.contact = c.contact;
        }
        if self.ik.validate().is_err() {
            t.ik = c.ik;
        }
        if self.kalman.validate().is_err() {
            t.kalman = c.kalman;
        }
        t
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
    pub com: [f32; 3],
    /// Estimated COM velocity (x, y, z).
    pub com_vel: [f32; 3],
    /// Kalman COM (x, y), velocity, COP, force per axis: (c, ċ, c_p, f).
    pub kalman: [[f32; 4]; 2],
    /// Measured COP (x, y); NaN in flight.
    pub cop_measured: [f32; 2],
    /// Desired COP of the contact solve (x, y).
    pub cop_desired: [f32; 2],
    /// Capture point (x, y) with the force estimate.
    pub capture_point: [f32; 2],
    /// The step trigger's capture point (x, y): the force estimate as a push in progress that
    /// fades, as the plan models it.
    pub trigger_capture: [f32; 2],
    /// The foot of the current (or last) step.
    pub swing: Side,
    /// Where the current (or last) step's footstep may land.
    pub region: StepRegion,
    /// COM reference (x, y, z).
    pub com_ref: [f32; 3],
    /// The active plan's footstep (x, y), NaN without a plan.
    pub footstep: [f32; 2],
    /// Feet (left, right) as the estimator holds them (x, y).
    pub feet: [[f32; 2]; 2],
    /// The feet's yaws (left, right) as the estimator holds them (rad).
    pub feet_yaw: [f32; 2],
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
    /// Joints whose isolation valves the controller has closed (bit per HAL joint): a valve
    /// found stuck.
    pub isolated: u16,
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
    /// The active plan's cost ([`crate::mpc::Plan::cost`], both axes).
    plan_cost: f64,
    /// Where the current step's footstep may land.
    region: StepRegion,
    /// The other (swing foot, footstep region)s still to be planned for the step that just
    /// began, one per balance tick ([`Tuning::cross_over`]).
    alternatives: [Option<(Side, StepRegion)>; 2],
    swing: SwingTrajectory,
    ik: Ik,
    contact: ContactSolver,
    torque: TorqueLoop,
    /// The 5 kHz servo's state (its feed-forward is written by the balance tick).
    pub servo: JointServo,
    frame: SensorFrame,
    mode: Mode,
    /// The foot the floating-base estimate is anchored to.
    fixed_foot: Side,
    com_height: f32,
    last_cop_des: [f32; 2],
    ticks: u32,
    servo_bad: u32,
    last_valve: [i16; N_JOINTS],
    last_ik_qd: [f32; N_JOINTS],
    steps_begun: u32,
    /// A foot that reached TOUCH without measured contact: not yet known where it is.
    landing_unconfirmed: Option<Side>,
    /// A foot that landed and may still be sliding, and the ticks it is recorded again for.
    landing_settle: Option<(Side, u32)>,
    /// Balance ticks the standing, non-fixed foot has been unloaded and off the floor.
    lifted_ticks: u32,
    /// Balance ticks since the last step ended (saturating).
    stand_ticks: u32,
    /// Balance ticks the trigger's capture point has been outside the hull, standing.
    outside_hull_ticks: u32,
    /// What happened in the last balance tick.
    pub telemetry: Telemetry,
    /// The last balance tick's counts per stage ([`STAGES`]; all 0 without a clock or when the
    /// tick ran no control).
    pub stage_counts: [u32; N_STAGES],
    /// Per foot: the last raw F/T reading, and the ticks in a row it has read all zero or the
    /// same as the tick before (≥ [`FT_DROPOUT_TICKS`]: dropped out).
    ft_last: [hal::sensors::Wrench; 2],
    ft_dead_ticks: [u32; 2],
    /// Per joint: the last load count and the servo ticks in a row it has repeated.
    load_last: [i32; N_JOINTS],
    load_same: [u16; N_JOINTS],
    /// The first joint whose load cell was found stuck: position-servoed from then on.
    stuck_load: Option<u8>,
    /// The servo's valve counts summed since the last balance tick, and the servo ticks summed.
    valve_sum: [i32; N_JOINTS],
    valve_sum_ticks: u32,
    /// Each valve's commands against its joint's motion (public for its settings, e.g. a test
    /// that turns it off with an infinite threshold).
    pub valve_watch: ValveWatch,
    /// The first joint whose valve was found stuck: isolated and held from then on.
    stuck_valve: Option<u8>,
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
    /// A controller with `tuning`, waiting for its first frame; a group of settings that fails
    /// [`Tuning::validate`] runs with the configured one instead ([`Tuning::or_configured`]).
    /// Always inlined, so a caller constructing it in a static can have most of it written in
    /// place rather than through a stack copy (the MCU image's start-up stack is audited).
    #[inline(always)]
    pub fn new(tuning: Tuning) -> Self {
        let tuning = tuning.or_configured();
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
        let configured = StepTiming {
            liftoff_s: schedule.liftoff_s as f32,
            touchdown_s: schedule.touchdown_s as f32,
            twilight_s: g::TWILIGHT_S as f32,
            max_extra_shift_s: g::MAX_EXTRA_SHIFT_S as f32,
            unload_n: g::UNLOAD_N as f32,
            contact_n: g::CONTACT_N as f32,
            min_swing_fraction: g::MIN_SWING_FRACTION as f32,
            max_late_touchdown_s: g::MAX_LATE_TOUCHDOWN_S as f32,
        };
        // The tuning's twilight and extra shift, unless they make a timing the state machine
        // cannot run (`StepTiming::validate`): then the configured ones (`controller.toml`).
        let tuned = StepTiming {
            twilight_s: tuning.twilight_s,
            max_extra_shift_s: tuning.max_extra_shift_s,
            ..configured
        };
        let timing = if tuned.validate().is_ok() {
            tuned
        } else {
            configured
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
            base: BaseEstimator::new(
                tuning.velocity_cutoff_hz,
                BALANCE_DT_S,
                tuning.foot_yaw_tau_s,
            ),
            ik: Ik::new(Pose::default(), [0.0; N_JOINTS], tuning.ik),
            model,
            planner,
            planner2,
            machine: StepMachine::new(timing),
            plan: None,
            plan_cost: f64::INFINITY,
            region: StepRegion::Side,
            alternatives: [None; 2],
            swing: SwingTrajectory::default(),
            contact: ContactSolver::new(tuning.contact),
            torque: TorqueLoop::new(tuning.torque),
            servo: JointServo::new(tuning.torque.ku_q16()),
            frame: SensorFrame::default(),
            mode: Mode::Starting,
            fixed_foot: Side::Left,
            com_height: g::COM_HEIGHT_M as f32,
            last_cop_des: [0.0; 2],
            ticks: 0,
            servo_bad: 0,
            last_valve: [0; N_JOINTS],
            last_ik_qd: [0.0; N_JOINTS],
            steps_begun: 0,
            landing_unconfirmed: None,
            landing_settle: None,
            lifted_ticks: 0,
            stand_ticks: u32::MAX,
            outside_hull_ticks: 0,
            telemetry: Telemetry::default(),
            stage_counts: [0; N_STAGES],
            ft_last: [hal::sensors::Wrench::default(); 2],
            ft_dead_ticks: [0; 2],
            load_last: [0; N_JOINTS],
            load_same: [0; N_JOINTS],
            stuck_load: None,
            valve_sum: [0; N_JOINTS],
            valve_sum_ticks: 0,
            valve_watch: ValveWatch::new(VALVE_WATCH),
            stuck_valve: None,
        }
    }

    /// The HAL joint whose servo valve the watch found stuck (latched: that joint's isolation
    /// valves are closed and the IK holds it at its measured angle from then on, until the
    /// controller is made anew).
    pub fn stuck_valve(&self) -> Option<usize> {
        self.stuck_valve.map(usize::from)
    }

    /// The HAL joint whose load cell the servo found stuck (latched: that joint is
    /// position-servoed from then on, until the controller is made anew).
    pub fn stuck_load_cell(&self) -> Option<usize> {
        self.stuck_load.map(usize::from)
    }

    /// Whether each foot's F/T sensor (left, right) has dropped out (its load then comes from
    /// the kinematics).
    pub fn ft_dropped(&self) -> [bool; 2] {
        self.ft_dead_ticks.map(|n| n >= FT_DROPOUT_TICKS)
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
                self.watch_load_cells(&loads.load_counts);
                match self.stuck_load {
                    None => self.servo.tick(&loads.load_counts, &mut cmd.valve_counts),
                    Some(j) => {
                        // No load feedback on the stuck cell's joint: it takes v_ff alone (a
                        // position servo, `torque_loop`).
                        let mut s = self.servo;
                        if let Some(k) = s.ku_q16.get_mut(usize::from(j)) {
                            *k = 0;
                        }
                        s.tick(&loads.load_counts, &mut cmd.valve_counts);
                    }
                }
            }
            Err(_) => {
                self.servo_bad = self.servo_bad.saturating_add(1);
                if self.servo_bad <= self.tuning.servo_hold_ticks {
                    cmd.valve_counts = self.last_valve;
                }
            }
        }
        if let Some(j) = self.stuck_valve.map(usize::from).filter(|j| *j < N_JOINTS) {
            // Its spool does not follow: centred and cut off from the cylinder.
            cmd.valve_counts[j] = 0;
            cmd.isolate = 1 << j;
        }
        self.last_valve = cmd.valve_counts;
        for (s, c) in self.valve_sum.iter_mut().zip(cmd.valve_counts) {
            *s = s.saturating_add(i32::from(c));
        }
        self.valve_sum_ticks = self.valve_sum_ticks.saturating_add(1);
        let _ = hal.write(&cmd);
    }

    /// The stuck-valve watch on this tick's frame and the servo's commands since the last tick
    /// ([`ValveWatch`]); the first valve found stuck is latched. Not inlined: kept out of the
    /// balance tick's frame and its inlining (the audit's stack bounds).
    #[inline(never)]
    fn watch_valves(&mut self) {
        let sums = core::mem::take(&mut self.valve_sum);
        let ticks = core::mem::take(&mut self.valve_sum_ticks);
        let f = &self.frame;
        let found = self.valve_watch.update(
            &sums,
            ticks,
            &f.joint_position_rad,
            &f.joint_load_n,
            self.stuck_load.map(usize::from),
            BALANCE_DT_S,
        );
        if self.stuck_valve.is_none() {
            self.stuck_valve = found.map(|j| j as u8);
        }
    }

    /// A load count that repeats for [`STUCK_LOAD_TICKS`] servo ticks is a stuck cell: the load
    /// loop of its joint is open, so the joint is position-servoed from then on (latched).
    fn watch_load_cells(&mut self, counts: &[i32; N_JOINTS]) {
        for j in 0..N_JOINTS {
            let same = counts[j] == self.load_last[j];
            self.load_same[j] = if same {
                self.load_same[j].saturating_add(1)
            } else {
                0
            };
            if self.load_same[j] >= STUCK_LOAD_TICKS && self.stuck_load.is_none() {
                self.stuck_load = Some(j as u8);
            }
        }
        self.load_last = *counts;
    }

    /// The 400 Hz balance tick.
    pub fn balance_tick<H: SensorSource>(&mut self, hal: &mut H) {
        self.balance_tick_timed(hal, &mut NoClock);
    }

    /// [`Controller::balance_tick`], reading `clock` between the stages into
    /// [`Controller::stage_counts`].
    pub fn balance_tick_timed<H: SensorSource, C: TickClock>(
        &mut self,
        hal: &mut H,
        clock: &mut C,
    ) {
        self.stage_counts = [0; N_STAGES];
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
        self.control(clock);
    }

    /// Re-initialises estimation, IK and the state machine from the current frame.
    fn restart(&mut self) {
        let t = self.tuning;
        self.base = BaseEstimator::new(t.velocity_cutoff_hz, BALANCE_DT_S, t.foot_yaw_tau_s);
        self.machine.stand();
        self.plan = None;
        self.region = StepRegion::Side;
        self.alternatives = [None; 2];
        self.fixed_foot = Side::Left;
        let est = self.estimate_base();
        let com = est.kin.com;
        self.kf.reset([com[0], com[1]]);
        self.com_height = com[2];
        self.ik = Ik::new(est.kin.pelvis, est.q, t.ik);
        self.last_ik_qd = [0.0; N_JOINTS];
        self.steps_begun = 0;
        self.landing_unconfirmed = None;
        self.landing_settle = None;
        self.lifted_ticks = 0;
        self.stand_ticks = u32::MAX;
        self.outside_hull_ticks = 0;
        self.torque.integral = [0.0; N_JOINTS];
        self.valve_watch = ValveWatch::new(self.valve_watch.settings);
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

    /// One balance tick on a good frame: the paper's control structure (Fig. 7), stage by stage.
    /// `clock` is read between the stages ([`STAGES`]).
    fn control<C: TickClock>(&mut self, clock: &mut C) {
        let mut t = clock.now();
        let mut mark = |c: &mut Self, clock: &mut C, stage: usize| {
            let now = clock.now();
            c.stage_counts[stage] = now.wrapping_sub(t);
            t = now;
        };
        let e = self.estimate();
        self.watch_valves();
        mark(self, clock, 0);
        // The PR-MPC stage's counts are taken inside (its calls); the rest is the decision.
        self.decide_step(&e, clock);
        mark(self, clock, 1);
        self.stage_counts[1] = self.stage_counts[1].wrapping_sub(self.stage_counts[2]);
        self.anchor_ik(&e);
        let r = self.references(&e);
        mark(self, clock, 3);
        let held = self.stuck_valve.map(usize::from);
        self.ik.held = held.and_then(|j| Some((j, *e.est.q.get(j)?)));
        let ik_ok = self.ik.step(&self.model, &r.target, BALANCE_DT_S);
        mark(self, clock, 4);
        let w = self.contact_forces(&e, &r);
        mark(self, clock, 5);
        let tau = self.joint_torques(&e, &r, &w);
        mark(self, clock, 6);
        self.torque_loop(&e, &tau);
        mark(self, clock, 7);
        self.record(&e, &r, ik_ok, w.ok);
        mark(self, clock, 8);
    }

    /// The IK's floating base starts every tick at the estimated pelvis: its position always, its
    /// orientation outside LIFT and SWING (afterwards it returns with the time constant
    /// `ik_rot_blend_s`, not in a jump). The joints are servoed to the IK's angles, so stance-leg
    /// angles computed from a pelvis the robot is not at push the robot toward it (after a
    /// backward step the front foot rolled, lifted and the robot fell); from the estimated pelvis
    /// they keep the feet where they are, and the contact solve's forces move the COM. In the
    /// swing the IK keeps its own orientation, and the swing target is moved into its frame
    /// (`references::in_ik_frame`); following the estimate there too, forward steps landed 11 cm
    /// short.
    fn anchor_ik(&mut self, e: &estimate::Estimate) {
        let p = &e.est.kin.pelvis;
        if !(self.tuning.ik_anchored
            && finite(&p.pos)
            && p.rot.matrix().iter().all(|r| r.is_finite()))
        {
            return;
        }
        let swinging = matches!(self.machine.phase, StepPhase::Lift | StepPhase::Swing);
        self.ik.anchor(p, if swinging { 0.0 } else { IK_ROT_BLEND });
    }

    fn ik_sole(&self, side: Side) -> Pose {
        let k = self.model.kinematics(&self.ik.pelvis, &self.ik.q);
        self.model.sole(&k, side)
    }

    /// The planned COP of the active plan per sample (x, y), for plots.
    pub fn planned_cop(&self) -> Option<[[f32; N_HORIZON]; 2]> {
        self.plan.map(|p| p.cop)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configured_times_are_whole_ticks() {
        // controller.toml's seconds, at 400 Hz (balance) and 5 kHz (servo).
        let t = Tuning::default();
        assert_eq!(
            (
                t.hold_ticks,
                t.recover_ticks,
                t.replan_every_ticks,
                t.servo_hold_ticks
            ),
            (
                (g::HOLD_S * hal::BALANCE_HZ as f64).round() as u32,
                (g::RECOVER_S * hal::BALANCE_HZ as f64).round() as u32,
                (g::REPLAN_EVERY_S * hal::BALANCE_HZ as f64).round() as u32,
                (g::SERVO_HOLD_S * hal::SERVO_HZ as f64).round() as u32,
            )
        );
        assert_eq!(
            (t.hold_ticks, t.recover_ticks, t.replan_every_ticks),
            (10, 40, 8)
        );
        assert_eq!(t.servo_hold_ticks, 25);
        assert_eq!(balance_ticks(0.0), 0);
        assert_eq!(balance_ticks(0.0049), 2);
    }

    #[test]
    fn a_timing_the_state_machine_cannot_run_falls_back_to_the_configured_one() {
        let with = |twilight_s: f32, max_extra_shift_s: f32| {
            let c = Box::new(Controller::<f64>::new(Tuning {
                twilight_s,
                max_extra_shift_s,
                ..Tuning::default()
            }));
            (
                c.machine.timing.twilight_s,
                c.machine.timing.max_extra_shift_s,
            )
        };
        let configured = (g::TWILIGHT_S as f32, g::MAX_EXTRA_SHIFT_S as f32);
        assert_eq!(with(0.05, 0.02), (0.05, 0.02));
        assert_eq!(with(f32::NAN, 0.02), configured);
        assert_eq!(with(0.0, 0.02), configured);
        assert_eq!(with(0.05, -1.0), configured);
        assert_eq!(Tuning::default().twilight_s, configured.0);
    }

    #[test]
    fn a_bad_setting_names_its_group_and_costs_only_that_group() {
        let configured = Tuning::default();
        assert_eq!(configured.validate(), Ok(()));
        // A valid change in another group, to see that it is kept.
        let base = Tuning {
            ik: IkSettings {
                passes: 3,
                ..configured.ik
            },
            ..configured
        };
        type Spoil = fn(&mut Tuning);
        let cases: [(Spoil, InvalidSetting); 10] = [
            (|t| t.torque.ku = -1e-4, InvalidSetting::TorqueGain),
            (
                |t| t.torque.n_per_count = 0.0,
                InvalidSetting::LoadCellScale,
            ),
            (
                |t| t.contact.friction = f32::NAN,
                InvalidSetting::ContactFriction,
            ),
            (|t| t.contact.cop_box[2] = 0.0, InvalidSetting::CopBox),
            // More than a quarter of the largest normal force (2 weights: 466 N).
            (
                |t| t.contact.min_normal_n = 500.0,
                InvalidSetting::NormalForce,
            ),
            (
                |t| t.contact.regularisation = 0.0,
                InvalidSetting::ContactWeight,
            ),
            (|t| t.kalman.r[1] = 0.0, InvalidSetting::KalmanNoise),
            (|t| t.swing_pd[1] = -1.0, InvalidSetting::BalanceGain),
            (
                |t| t.capture_gain = f32::INFINITY,
                InvalidSetting::BalanceGain,
            ),
            (
                |t| t.velocity_cutoff_hz = 200.0,
                InvalidSetting::VelocityCutoff,
            ),
        ];
        for (spoil, err) in cases {
            let mut bad = base;
            spoil(&mut bad);
            assert_eq!(bad.validate(), Err(err));
            let fixed = bad.or_configured();
            assert_eq!(fixed.validate(), Ok(()), "{err:?}");
            assert_eq!(fixed.ik.passes, 3, "{err:?}: the IK's change was lost");
            // Only the failing group went back to the configured values.
            let expect = match err {
                InvalidSetting::TorqueGain | InvalidSetting::LoadCellScale => Tuning {
                    torque: configured.torque,
                    ..bad
                },
                InvalidSetting::BalanceGain => Tuning {
                    swing_pd: configured.swing_pd,
                    capture_gain: configured.capture_gain,
                    ..bad
                },
                InvalidSetting::VelocityCutoff => Tuning {
                    velocity_cutoff_hz: configured.velocity_cutoff_hz,
                    ..bad
                },
                InvalidSetting::KalmanNoise => Tuning {
                    kalman: configured.kalman,
                    ..bad
                },
                _ => Tuning {
                    contact: configured.contact,
                    ..bad
                },
            };
            assert_eq!(fixed, expect, "{err:?}");
        }
        let mut bad = base;
        bad.ik.passes = 0;
        assert_eq!(bad.validate(), Err(InvalidSetting::IkPasses));
        bad.ik.damping = -1.0;
        assert_eq!(bad.validate(), Err(InvalidSetting::IkWeight));
        assert_eq!(bad.or_configured().ik, configured.ik);
        // The controller runs with the checked tuning.
        let c = Box::new(Controller::<f64>::new(bad));
        assert_eq!(c.tuning, bad.or_configured());
        assert_eq!(c.ik.settings, configured.ik);
    }
}
