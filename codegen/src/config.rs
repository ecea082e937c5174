//! The controller configuration (`robot/controller.toml`): one [`param_table!`] per TOML table,
//! so each key is declared once (type, unit, range, doc, source and the firmware constant it
//! becomes), and the relations between keys.
//!
//! Two values are not keys of the file but read from the robot description, so they are never
//! copied: the total mass (the URDF's link masses) and the sole's size (`plant.toml`'s contact
//! corners).

use crate::param_table;
use crate::params::{Constant, Invalid, ParamInfo, ParamValue, Range};
use serde::Deserialize;

/// Which discretisation of the continuous LIPM (paper eqs. 5-8) the prediction uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Discretisation {
    /// Forward Euler, exactly the paper's eqs. 10-11.
    Euler,
    /// Exact zero-order hold on the COP rate (the COP is piecewise linear in time).
    Zoh,
}

impl Discretisation {
    /// The name used in the TOML file and in the generated constants.
    pub fn name(self) -> &'static str {
        match self {
            Discretisation::Euler => "euler",
            Discretisation::Zoh => "zoh",
        }
    }
}

impl ParamValue for Discretisation {
    fn type_name() -> String {
        "\"euler\" or \"zoh\"".into()
    }
    fn check(&self, _key: &str, _range: Range) -> Result<(), Invalid> {
        Ok(())
    }
    fn rust(&self) -> Option<(String, String)> {
        Some(("&str".into(), format!("{:?}", self.name())))
    }
    fn show(&self) -> String {
        format!("\"{}\"", self.name())
    }
}

/// Whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Physical robot parameters.
    pub robot: Robot,
    /// PR-MPC parameters.
    pub mpc: Mpc,
    /// Solver settings.
    pub qp: Qp,
    /// The stepping controller's trigger and swing.
    pub stepping: Stepping,
    /// The balance loop's contact-force settings.
    pub balance: Balance,
}

param_table! {
    /// `[robot]`.
    pub struct Robot("robot") for cfg: Config {
        /// The robot description this controller is for (URDF file name in `codegen/robot/`).
        urdf: String, "", Range::NonEmpty, Estimate;
        /// COM height z₀ above the soles at the nominal stance.
        com_height_m: f64, "m", Range::Positive, Estimate => COM_HEIGHT_M;
        /// Gravity g.
        gravity_mps2: f64, "m/s²", Range::Positive, Exact => GRAVITY_MPS2;
        /// Nominal stance width (between the foot centres).
        stance_width_m: f64, "m", Range::Positive, Estimate => STANCE_WIDTH_M;
    }
    extra {
        /// Total mass (kg): the sum of the URDF's link masses, filled in by [`Config::from_toml`].
        #[serde(skip)]
        mass_kg: f64,
        /// The sole's length (m): `plant.toml`'s contact corners' extent in x, filled in by
        /// [`Config::from_toml`].
        #[serde(skip)]
        foot_length_m: f64,
        /// The sole's width (m): the corners' extent in y.
        #[serde(skip)]
        foot_width_m: f64,
    }
}

impl Robot {
    /// The robot's weight m·g (N).
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }
}

param_table! {
    /// `[mpc]`.
    pub struct Mpc("mpc") for cfg: Config {
        /// Lookahead timestep T (paper Sec. VI).
        timestep_s: f64, "s", Range::Positive, Paper => TIMESTEP_S;
        /// Horizon length N (paper Sec. VI); the firmware's static QP is sized for 15.
        horizon_steps: usize, "",
            Range::Within(SUPPORTED_HORIZON as f64, SUPPORTED_HORIZON as f64), Paper => N_HORIZON;
        /// Discretisation of the LIPM the tables use.
        discretisation: Discretisation, "", Range::Any, Estimate => DISCRETISATION;
        /// COP constraint half-length Δx (below half the real foot).
        cop_half_length_m: f64, "m", Range::Positive, Estimate => COP_HALF_LENGTH_M;
        /// COP constraint half-width Δy (below half the real foot).
        cop_half_width_m: f64, "m", Range::Positive, Estimate => COP_HALF_WIDTH_M;
        /// Planned initial double support (weight shift) of a step.
        shift_s: f64, "s", Range::AtLeast(0.0), Tuned => SHIFT_S;
        /// Planned single support (swing) of a step.
        swing_s: f64, "s", Range::AtLeast(0.1), Tuned => SWING_S;
        /// Decay time constant of the external force in the plan's model; 0 = constant.
        force_decay_s: f64, "s", Range::AtLeast(0.0), Estimate => FORCE_DECAY_S;
        /// After touchdown, how long the plan's COP region stays on the landed foot.
        landing_hold_s: f64, "s", Range::AtLeast(0.0), Estimate => LANDING_HOLD_S;
        /// Then how long the region takes to reach the feet's midpoint.
        settle_s: f64, "s", Range::AtLeast(0.0), Estimate => SETTLE_S;
    }
    extra {
        /// `[mpc.weights]`.
        weights: Weights,
        /// `[mpc.reach]`.
        reach: Reach,
    }
}

param_table! {
    /// `[mpc.weights]`: eq. 15.
    pub struct Weights("mpc.weights") for cfg: Config {
        /// Weight w₁: COM position to goal.
        w1: f64, "1/m²", Range::Positive, Tuned => W1;
        /// Weight w₂: COM velocity.
        w2: f64, "s²/m²", Range::Positive, Tuned => W2;
        /// Weight w₃: COP increments.
        w3: f64, "1/m²", Range::Positive, Tuned => W3;
        /// Weight w₄: footstep to reference.
        w4: f64, "1/m²", Range::Positive, Tuned => W4;
        /// Weight of a two-step plan's second footstep to its reference.
        w4_second: f64, "1/m²", Range::Positive, Tuned => W4_SECOND;
    }
}

param_table! {
    /// `[mpc.reach]`: step reachability.
    pub struct Reach("mpc.reach") for cfg: Config {
        /// Max forward/backward step |p₂x − p₁x|.
        max_step_length_m: f64, "m", Range::Positive, Estimate => MAX_STEP_LENGTH_M;
        /// Min lateral step on the swing side |p₂y − p₁y|.
        min_step_width_m: f64, "m", Range::Positive, Estimate => MIN_STEP_WIDTH_M;
        /// Max lateral step on the swing side |p₂y − p₁y|.
        max_step_width_m: f64, "m", Range::Positive, Estimate => MAX_STEP_WIDTH_M;
        /// Max lateral reach of a cross-over step past the stance foot, on its side.
        max_cross_width_m: f64, "m", Range::Positive, Tuned => MAX_CROSS_WIDTH_M;
        /// Least fore-aft distance between the feet of a cross-over step.
        cross_clearance_m: f64, "m", Range::Positive, Estimate => CROSS_CLEARANCE_M;
        /// Max travel of the swing foot from where it stands to its footstep, per axis.
        max_swing_travel_m: f64, "m", Range::Positive, Estimate => MAX_SWING_TRAVEL_M;
    }
}

param_table! {
    /// `[qp]`.
    pub struct Qp("qp") for cfg: Config {
        /// Iteration cap of the QP solver (one iteration adds or drops one constraint).
        max_iterations: usize, "", Range::Within(1.0, 1e4), Estimate => QP_MAX_ITERATIONS;
    }
}

param_table! {
    /// `[stepping]`: when a step starts and how the swing foot moves.
    pub struct Stepping("stepping") for cfg: Config {
        /// Step trigger: how far beyond the support box the capture point may go in x.
        trigger_margin_x_m: f64, "m", Range::Within(0.0, 0.5), Tuned => TRIGGER_MARGIN_X_M;
        /// Step trigger: how far beyond the support box the capture point may go in y.
        trigger_margin_y_m: f64, "m", Range::Within(0.0, 0.5), Tuned => TRIGGER_MARGIN_Y_M;
        /// Step trigger while settling after a step: the margin in x.
        settling_margin_x_m: f64, "m",
            Range::Within(0.0, cfg.stepping.trigger_margin_x_m), Tuned => SETTLING_MARGIN_X_M;
        /// Step trigger while settling after a step: the margin in y.
        settling_margin_y_m: f64, "m",
            Range::Within(0.0, cfg.stepping.trigger_margin_y_m), Tuned => SETTLING_MARGIN_Y_M;
        /// How long the trigger's capture point must stay outside the hull of the feet's COP
        /// ranges (inside their box) before a step starts.
        hull_dwell_s: f64, "s", Range::Within(0.0, 1.0), Tuned => HULL_DWELL_S;
        /// Swing foot clearance.
        swing_height_m: f64, "m", Range::Within(0.01, 0.3), Estimate => SWING_HEIGHT_M;
        /// Part of the swing the foot only rises before it travels in x and y.
        swing_xy_delay: f64, "", Range::Within(0.0, 0.5), Estimate => SWING_XY_DELAY;
        /// Part of the swing during which a replan moves the footstep.
        retarget_until: f64, "", Range::Within(0.0, 1.0), Estimate => RETARGET_UNTIL;
        /// Longest wait for contact past the planned touchdown.
        max_late_touchdown_s: f64, "s", Range::Within(0.0, 0.5), Estimate
            => MAX_LATE_TOUCHDOWN_S;
        /// Replan period during a step (0 = only at the trigger).
        replan_every_s: f64, "s", Range::Within(0.0, 1.0), Estimate => REPLAN_EVERY_S;
        /// The swing foot counts as unloaded below this normal force.
        unload_n: f64, "N", Range::Within(0.0, 1000.0), Estimate => UNLOAD_N;
        /// The swing foot counts as touching down above this normal force.
        contact_n: f64, "N", Range::Within(0.0, 1000.0), Estimate => CONTACT_N;
        /// Touchdown by contact is accepted only after this part of the swing.
        min_swing_fraction: f64, "", Range::Within(0.0, 1.0), Estimate => MIN_SWING_FRACTION;
        /// Length of the LIFT and TOUCH twilight phases (at least one balance tick).
        twilight_s: f64, "s", Range::Within(0.0025, 0.4), Estimate => TWILIGHT_S;
        /// How long SHIFT may run past the planned lift-off while the swing foot is loaded.
        max_extra_shift_s: f64, "s", Range::Within(0.0, 0.4), Estimate => MAX_EXTRA_SHIFT_S;
        /// Speed at which a late swing foot reaches below its target.
        reach_down_mps: f64, "m/s", Range::Within(0.0, 2.0), Estimate => REACH_DOWN_MPS;
        /// How far below its target a late swing foot may reach.
        reach_down_max_m: f64, "m", Range::Within(0.0, 0.1), Estimate => REACH_DOWN_MAX_M;
        /// A standing foot without load this far above the floor has lifted off.
        lifted_height_m: f64, "m", Range::Within(0.002, 0.1), Estimate => LIFTED_HEIGHT_M;
        /// How long it must stay up to count as lifted off.
        lifted_s: f64, "s", Range::Within(0.0, 0.5), Estimate => LIFTED_S;
        /// A swing foot already off the floor in the weight shift starts its swing at once when
        /// its footstep is farther than this from it.
        early_swing_travel_m: f64, "m", Range::Within(0.0, 1.0), Estimate => EARLY_SWING_TRAVEL_M;
        /// How long after a touchdown a lifted foot takes the closing step.
        closing_step_window_s: f64, "s", Range::Within(0.0, 5.0), Estimate
            => CLOSING_STEP_WINDOW_S;
        /// How long after its first contact a landed foot is recorded again every tick.
        landing_settle_s: f64, "s", Range::Within(0.0, 0.5), Estimate => LANDING_SETTLE_S;
        /// Time constant of the IK orientation's return to the estimated pelvis after a swing
        /// (at least one balance tick: the blend is a fraction ≤ 1 per tick).
        ik_rot_blend_s: f64, "s", Range::Within(0.0025, 1.0), Estimate => IK_ROT_BLEND_S;
    }
}

/// Stiffness-per-mass and damping-per-mass gain bounds: a tenth of the 400 Hz tick squared, and
/// the tick rate.
const MASS_GAINS: &[(f64, f64)] = &[(0.0, 1.6e4), (0.0, 400.0)];
/// Joint-space gain bounds: 10 kN·m/rad and 1 kN·m·s/rad.
const JOINT_GAINS: &[(f64, f64)] = &[(0.0, 1e4), (0.0, 1e3)];

param_table! {
    /// `[balance]`: the whole-body balance loop: gains, thresholds and the fault watches.
    pub struct Balance("balance") for cfg: Config {
        /// Least normal force of each foot in double support (at most a quarter of the weight).
        min_normal_force_n: f64, "N", Range::Within(0.0, 0.25 * cfg.robot.weight_n()), Tuned
            => MIN_NORMAL_FORCE_N;
        /// A foot F/T reading all zero or frozen this long has dropped out.
        ft_dropout_s: f64, "s", Range::Within(0.0025, 1.0), Estimate => FT_DROPOUT_S;
        /// A foot with a dropped-out F/T within this of the floor is taken as loaded.
        touch_height_m: f64, "m", Range::Within(0.0, 0.05), Estimate => TOUCH_HEIGHT_M;
        /// A joint load count unchanged this long is a stuck load cell.
        stuck_load_s: f64, "s", Range::Within(0.0002, 1.0), Estimate => STUCK_LOAD_S;
        /// Bad balance ticks in a row the last command is held before the safe mode.
        hold_s: f64, "s", Range::Within(0.0, 1.0), Estimate => HOLD_S;
        /// Good frames in a row needed to leave the safe mode.
        recover_s: f64, "s", Range::Within(0.0025, 10.0), Estimate => RECOVER_S;
        /// Failed load reads the servo holds its last command for.
        servo_hold_s: f64, "s", Range::Within(0.0, 1.0), Estimate => SERVO_HOLD_S;
        /// Cut-off of the joint-velocity filter (below the 400 Hz tick's Nyquist frequency).
        velocity_cutoff_hz: f64, "Hz", Range::Within(0.1, 199.0), Estimate => VELOCITY_CUTOFF_HZ;
        /// Time constant pulling the gyro's pelvis yaw toward the fixed foot's.
        foot_yaw_tau_s: f64, "s", Range::Within(0.0, 60.0), Estimate => FOOT_YAW_TAU_S;
        /// Position-servo bandwidth of a joint whose load cell is stuck.
        stuck_joint_bandwidth_rps: f64, "rad/s", Range::Within(0.0, 200.0), Tuned
            => STUCK_JOINT_BANDWIDTH_RPS;
        /// Time constant of the stuck-valve watch's filter on the flow mismatch.
        stuck_valve_filter_s: f64, "s", Range::Within(0.0025, 1.0), Tuned => STUCK_VALVE_FILTER_S;
        /// Filtered flow mismatch (fraction of full opening) beyond which a valve is suspect.
        stuck_valve_mismatch: f64, "", Range::Within(1e-3, 1.0), Tuned => STUCK_VALVE_MISMATCH;
        /// A valve suspect this long is stuck: isolated, its joint held.
        stuck_valve_s: f64, "s", Range::Within(0.0025, 10.0), Tuned => STUCK_VALVE_S;
        /// COM tracking gains of eq. 32 while stepping: K_p, K_d.
        com_gains: [f64; 2], "1/s², 1/s", Range::Elementwise(MASS_GAINS), Estimate => COM_GAINS;
        /// Capture-point regulator gain while standing.
        capture_gain: f64, "1/s", Range::Within(0.0, 400.0), Estimate => CAPTURE_GAIN;
        /// Vertical COM gains: K_p, K_d.
        height_gains: [f64; 2], "1/s², 1/s", Range::Elementwise(MASS_GAINS), Estimate
            => HEIGHT_GAINS;
        /// Pelvis orientation gains.
        posture_gains: [f64; 2], "N·m/rad, N·m·s/rad", Range::Elementwise(JOINT_GAINS), Estimate
            => POSTURE_GAINS;
        /// Stance and torso joint PD of eq. 38.
        joint_pd: [f64; 2], "N·m/rad, N·m·s/rad", Range::Elementwise(JOINT_GAINS), Estimate
            => JOINT_PD;
        /// Swing-leg joint PD.
        swing_pd: [f64; 2], "N·m/rad, N·m·s/rad", Range::Elementwise(JOINT_GAINS), Estimate
            => SWING_PD;
        /// Load margin of the other foot over the fixed foot that moves the anchor to it.
        fixed_foot_hysteresis_n: f64, "N", Range::Within(0.0, cfg.robot.weight_n()), Estimate
            => FIXED_FOOT_HYSTERESIS_N;
        /// Least normal force for a foot's measured COP.
        cop_min_normal_n: f64, "N", Range::Within(1e-3, cfg.robot.weight_n()), Estimate
            => COP_MIN_NORMAL_N;
        /// Least normal force for the COP of a wrench of the contact solve.
        desired_cop_min_normal_n: f64, "N", Range::Within(1e-9, cfg.robot.weight_n()), Estimate
            => DESIRED_COP_MIN_NORMAL_N;
        /// Largest COP increment of the Kalman filter's input per balance tick.
        kalman_cop_step_m: f64, "m", Range::Within(1e-4, 0.2), Estimate => KALMAN_COP_STEP_M;
        /// Clamp of the swing leg's feed-forward joint acceleration.
        swing_accel_limit_rps2: f64, "rad/s²", Range::Within(0.0, 1e4), Estimate
            => SWING_ACCEL_LIMIT_RPS2;
    }
    extra {
        /// `[balance.torque]`.
        torque: Torque,
        /// `[balance.contact]`.
        contact: Contact,
        /// `[balance.ik]`.
        ik: Ik,
        /// `[balance.kalman]`.
        kalman: Kalman,
    }
}

param_table! {
    /// `[balance.torque]`: the 400 Hz torque-to-valve loop and the servo's gain.
    pub struct Torque("balance.torque") for cfg: Config {
        /// Torque loop K_u: normalised valve opening per N of load error (at most a full valve
        /// per 100 N).
        ku: f64, "1/N", Range::Within(0.0, 1e-2), Tuned => TORQUE_KU;
        /// Torque loop K_v as a fraction of the nominal velocity compensation.
        kv_fraction: f64, "", Range::Within(0.0, 2.0), Estimate => TORQUE_KV_FRACTION;
        /// Torque loop bias-integrator gain K_τ.
        k_tau: f64, "1/s", Range::Within(0.0, 100.0), Estimate => TORQUE_K_TAU;
        /// Torque loop bias-integrator clamp.
        integrator_limit_nm: f64, "N·m", Range::Within(0.0, 1e3), Estimate
            => TORQUE_INTEGRATOR_LIMIT_NM;
        /// Load-cell scale.
        load_cell_n_per_count: f64, "N/count", Range::Positive, Measured => LOAD_CELL_N_PER_COUNT;
    }
}

param_table! {
    /// `[balance.contact]`: the contact-force solve's limits and weights.
    pub struct Contact("balance.contact") for cfg: Config {
        /// Friction coefficient of the contact solve.
        friction: f64, "", Range::Within(0.05, 2.0), Tuned => CONTACT_FRICTION;
        /// Yaw-torque coefficient of the contact solve: |τz| ≤ this · fz.
        yaw_coefficient: f64, "m", Range::Within(0.0, 0.5), Estimate => CONTACT_YAW_COEFFICIENT;
        /// Margin of the contact solve's COP box inside the sole, heel and toe (the box keeps at
        /// least a centimetre of the sole each way).
        cop_margin_length_m: f64, "m", Range::Within(0.0, 0.5 * cfg.robot.foot_length_m - 0.01),
            Estimate => CONTACT_COP_MARGIN_LENGTH_M;
        /// Margin of the contact solve's COP box inside the sole, each side.
        cop_margin_width_m: f64, "m", Range::Within(0.0, 0.5 * cfg.robot.foot_width_m - 0.01),
            Estimate => CONTACT_COP_MARGIN_WIDTH_M;
        /// Largest normal force of one foot (a foot must be able to carry the whole robot).
        max_normal_weights: f64, "weights", Range::Within(1.0, 10.0), Estimate
            => CONTACT_MAX_NORMAL_WEIGHTS;
        /// Weight of the contact solve's torque rows against its force rows.
        torque_weight: f64, "1/m²", Range::Positive, Estimate => CONTACT_TORQUE_WEIGHT;
        /// Regularisation of the contact solve's wrench variables.
        regularisation: f64, "", Range::Within(1e-9, 1.0), Estimate => CONTACT_REGULARISATION;
    }
}

param_table! {
    /// `[balance.ik]`: the inverse kinematics.
    pub struct Ik("balance.ik") for cfg: Config {
        /// IK drift-correction gain K_pf of eq. 30 (at most the balance rate: a larger gain
        /// overshoots in one tick).
        feature_gain: f64, "1/s", Range::Within(0.0, 400.0), Estimate => IK_FEATURE_GAIN;
        /// IK damping λ.
        damping: f64, "", Range::Within(1e-9, 1.0), Estimate => IK_DAMPING;
        /// IK weight of the torso joints' pull to zero.
        torso_weight: f64, "", Range::Within(0.0, 100.0), Estimate => IK_TORSO_WEIGHT;
        /// IK feature weights: sole position, sole orientation, COM, pelvis orientation.
        weights: [f64; 4], "", Range::Positive, Estimate => IK_WEIGHTS;
        /// IK Gauss-Newton passes per tick (the firmware's cap is 4).
        passes: usize, "", Range::Within(1.0, 4.0), Estimate => IK_PASSES;
        /// IK margin from the joint limits.
        limit_margin_rad: f64, "rad", Range::Within(0.0, 0.2), Estimate => IK_LIMIT_MARGIN_RAD;
    }
}

param_table! {
    /// `[balance.kalman]`: the COM Kalman filter's noise variances.
    pub struct Kalman("balance.kalman") for cfg: Config {
        /// COM Kalman process noise variances per tick of (c, ċ, c_p, f), each in its SI unit
        /// squared.
        process: [f64; 4], "", Range::Within(0.0, 1e6), Tuned => KALMAN_PROCESS;
        /// COM Kalman measurement noise variances of (c, c_p, c̈, ċ), each in its SI unit squared
        /// (not zero: the scalar updates divide by them plus the predicted variance).
        measurement: [f64; 4], "", Range::Within(1e-12, 1e6), Estimate => KALMAN_MEASUREMENT;
    }
}

/// A configuration that cannot be used, with the offending key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML did not parse or has missing/unknown keys.
    #[error("controller config does not parse: {0}")]
    Parse(String),
    /// A key has a value outside its valid range.
    #[error("controller config key `{key}`: {why}")]
    Invalid {
        /// The dotted key (an array's element with its index).
        key: String,
        /// What is wrong.
        why: String,
    },
}

impl From<Invalid> for ConfigError {
    fn from(e: Invalid) -> Self {
        ConfigError::Invalid {
            key: e.key,
            why: e.why,
        }
    }
}

/// `Err` for `key` with `why` unless `ok`.
fn relation(ok: bool, key: &str, why: &str) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key: key.into(),
            why: why.into(),
        })
    }
}

/// Sum of the link masses of a URDF (kg).
pub fn urdf_total_mass(text: &str) -> Result<f64, urdf_rs::UrdfError> {
    let robot = urdf_rs::read_from_string(text)?;
    Ok(robot.links.iter().map(|l| l.inertial.mass.value).sum())
}

/// The sole's length and width (m): the extent in x and y of `plant.toml`'s `[feet.corners]`.
pub fn sole_size(plant_toml: &str) -> Result<(f64, f64), String> {
    let plant: toml::Table = toml::from_str(plant_toml).map_err(|e| e.to_string())?;
    let corners = plant
        .get("feet")
        .and_then(|f| f.get("corners"))
        .and_then(|c| c.as_table())
        .ok_or("no [feet.corners]")?;
    let mut points = Vec::new();
    for (name, v) in corners {
        let xyz: Option<Vec<f64>> = v
            .as_array()
            .map(|a| a.iter().filter_map(|x| x.as_float()).collect());
        match xyz {
            Some(p) if p.len() == 3 => points.push((p[0], p[1])),
            _ => return Err(format!("corner `{name}` is not three numbers")),
        }
    }
    let extent = |f: fn(&(f64, f64)) -> f64| {
        let lo = points.iter().map(f).fold(f64::INFINITY, f64::min);
        let hi = points.iter().map(f).fold(f64::NEG_INFINITY, f64::max);
        hi - lo
    };
    let (length, width) = (extent(|p| p.0), extent(|p| p.1));
    if points.len() < 3 || !(length > 0.0 && width > 0.0) {
        return Err("the corners span no area".into());
    }
    Ok((length, width))
}

/// The horizon length the firmware is built for (the QP workspaces are sized by it).
pub const SUPPORTED_HORIZON: usize = 15;

impl Config {
    /// Parses TOML text, reads the total mass from the URDF it names and the sole's size from
    /// `plant.toml` (both in `codegen/robot/`), and validates the result.
    pub fn from_toml(text: &str) -> Result<Config, ConfigError> {
        let mut cfg: Config =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robot");
        let read = |file: &str, key: &str| {
            let path = dir.join(file);
            std::fs::read_to_string(&path).map_err(|e| ConfigError::Invalid {
                key: key.into(),
                why: format!("{}: {e}", path.display()),
            })
        };
        let urdf = read(&cfg.robot.urdf, "robot.urdf")?;
        cfg.robot.mass_kg = urdf_total_mass(&urdf).map_err(|e| ConfigError::Invalid {
            key: "robot.urdf".into(),
            why: format!("URDF does not parse: {e}"),
        })?;
        let plant = read("plant.toml", "robot.urdf (plant.toml beside it)")?;
        (cfg.robot.foot_length_m, cfg.robot.foot_width_m) =
            sole_size(&plant).map_err(|why| ConfigError::Invalid {
                key: "plant.toml [feet.corners]".into(),
                why,
            })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration checked into the repository.
    pub fn checked_in() -> Result<Config, ConfigError> {
        Config::from_toml(include_str!("../robot/controller.toml"))
    }

    /// Decay rate 1/τ of the external force in the plan's model (1/s); 0 = constant force.
    pub fn force_decay_rate(&self) -> f64 {
        if self.mpc.force_decay_s > 0.0 {
            1.0 / self.mpc.force_decay_s
        } else {
            0.0
        }
    }

    /// ω² = g / z₀.
    pub fn omega_sq(&self) -> f64 {
        self.robot.gravity_mps2 / self.robot.com_height_m
    }

    /// Every key of the file, table by table in the file's order, with its value and range.
    pub fn params(&self) -> Vec<ParamInfo> {
        let (m, b) = (&self.mpc, &self.balance);
        [
            self.robot.params(self),
            m.params(self),
            m.weights.params(self),
            m.reach.params(self),
            self.qp.params(self),
            self.stepping.params(self),
            b.params(self),
            b.torque.params(self),
            b.contact.params(self),
            b.ik.params(self),
            b.kalman.params(self),
        ]
        .concat()
    }

    /// The firmware constants of every key that has one, in the same order.
    pub fn constants(&self) -> Vec<Constant> {
        let (m, b) = (&self.mpc, &self.balance);
        [
            self.robot.constants(),
            m.constants(),
            m.weights.constants(),
            m.reach.constants(),
            self.qp.constants(),
            self.stepping.constants(),
            b.constants(),
            b.torque.constants(),
            b.contact.constants(),
            b.ik.constants(),
            b.kalman.constants(),
        ]
        .concat()
    }

    /// Checks every range the generator and the firmware rely on: each key's own (its table
    /// line) and the relations between keys.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let (r, m, st, b) = (&self.robot, &self.mpc, &self.stepping, &self.balance);
        relation(
            r.mass_kg.is_finite() && r.mass_kg > 0.0,
            "robot.urdf (total mass)",
            "the link masses must sum to a finite, positive mass",
        )?;
        r.check(self)?;
        m.check(self)?;
        m.weights.check(self)?;
        m.reach.check(self)?;
        self.qp.check(self)?;
        st.check(self)?;
        b.check(self)?;
        b.torque.check(self)?;
        b.contact.check(self)?;
        b.ik.check(self)?;
        b.kalman.check(self)?;
        relation(
            m.cop_half_length_m < 0.5 * r.foot_length_m,
            "mpc.cop_half_length_m",
            "must be smaller than half the real foot length",
        )?;
        relation(
            m.cop_half_width_m < 0.5 * r.foot_width_m,
            "mpc.cop_half_width_m",
            "must be smaller than half the real foot width",
        )?;
        relation(
            m.shift_s + m.swing_s < m.horizon_steps as f64 * m.timestep_s,
            "mpc.swing_s",
            "the step (shift + swing) must end inside the horizon",
        )?;
        relation(
            m.reach.min_step_width_m < m.reach.max_step_width_m,
            "mpc.reach.min_step_width_m",
            "must be below mpc.reach.max_step_width_m",
        )?;
        relation(
            m.reach.cross_clearance_m >= r.foot_length_m
                && m.reach.cross_clearance_m < m.reach.max_step_length_m,
            "mpc.reach.cross_clearance_m",
            "must be at least the foot length (the soles never overlap) and below \
             mpc.reach.max_step_length_m",
        )?;
        relation(
            st.unload_n < st.contact_n,
            "stepping.unload_n",
            "must be below stepping.contact_n (unloaded and in contact would overlap)",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checked_in_config_is_valid() {
        let c = Config::checked_in().unwrap();
        assert_eq!(c.mpc.horizon_steps, 15);
        assert!((c.robot.mass_kg - 95.0).abs() < 1e-12);
        // The 0.23 × 0.12 m sole of plant.toml's corners (0.135 ahead of the ankle, 0.095
        // behind it, 0.06 each side).
        assert_eq!((c.robot.foot_length_m, c.robot.foot_width_m), (0.23, 0.12));
    }

    #[test]
    fn sole_size_is_the_corners_extent() {
        let plant = include_str!("../robot/plant.toml");
        assert_eq!(sole_size(plant), Ok((0.23, 0.12)));
        let longer = plant.replace("front_left = [0.135,", "front_left = [0.235,");
        let (length, width) = sole_size(&longer).unwrap();
        assert!((length - 0.33).abs() < 1e-12 && width == 0.12);
        assert!(sole_size("[feet]\nleft = \"l\"\n").is_err());
    }

    #[test]
    fn every_key_of_the_file_is_one_table_row() {
        let c = Config::checked_in().unwrap();
        let rows = c.params();
        let file: toml::Table = toml::from_str(include_str!("../robot/controller.toml")).unwrap();
        let keys = crate::params::leaf_keys(&file, &[]);
        let mut rows_keys: Vec<String> = rows.iter().map(|r| r.key.to_string()).collect();
        rows_keys.sort();
        assert_eq!(keys, rows_keys);
        // Every constant is emitted once.
        let consts = c.constants();
        let mut names: Vec<&str> = consts.iter().map(|k| k.name).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), consts.len());
        assert_eq!(
            consts.len(),
            rows.iter().filter(|r| r.constant.is_some()).count()
        );
    }

    #[test]
    fn mass_comes_from_the_urdf() {
        let urdf = include_str!("../robot/primus.urdf");
        assert!((urdf_total_mass(urdf).unwrap() - 95.0).abs() < 1e-9);
        let heavier = urdf.replace("<mass value=\"16.0\"/>", "<mass value=\"20.0\"/>");
        assert!((urdf_total_mass(&heavier).unwrap() - 99.0).abs() < 1e-9);
        let text = include_str!("../robot/controller.toml").replace("primus.urdf", "missing.urdf");
        assert!(matches!(
            Config::from_toml(&text),
            Err(ConfigError::Invalid { key, .. }) if key == "robot.urdf"
        ));
    }

    /// The key the checked-in configuration with `from` replaced by `to` is rejected for.
    fn rejected_key(from: &str, to: &str) -> String {
        let text = include_str!("../robot/controller.toml").replace(from, to);
        match Config::from_toml(&text) {
            Err(ConfigError::Invalid { key, .. }) => key,
            other => panic!("{from} → {to}: {other:?}"),
        }
    }

    #[test]
    fn bad_values_name_their_key() {
        assert_eq!(
            rejected_key("com_height_m = 0.95", "com_height_m = -1.0"),
            "robot.com_height_m"
        );
        assert_eq!(
            rejected_key("horizon_steps = 15", "horizon_steps = 12"),
            "mpc.horizon_steps"
        );
        assert_eq!(
            rejected_key("w4_second = 3.0", "w4_second = 0.0"),
            "mpc.weights.w4_second"
        );
        // The normal-force floor: at most a quarter of the weight (95 kg: 233 N).
        for bad in ["-1.0", "300.0"] {
            assert_eq!(
                rejected_key(
                    "min_normal_force_n = 30.0",
                    &format!("min_normal_force_n = {bad}")
                ),
                "balance.min_normal_force_n",
                "{bad}"
            );
        }
        // The balance gains, each of a pair by its index.
        assert_eq!(
            rejected_key("joint_pd = [300.0, 10.0]", "joint_pd = [300.0, -10.0]"),
            "balance.joint_pd[1]"
        );
        assert_eq!(
            rejected_key("com_gains = [30.0, 10.0]", "com_gains = [2e4, 10.0]"),
            "balance.com_gains[0]"
        );
        assert_eq!(
            rejected_key("capture_gain = 2.0", "capture_gain = -2.0"),
            "balance.capture_gain"
        );
        // [balance]'s thresholds and its torque, contact, IK and Kalman parts.
        for (from, to, key) in [
            (
                "fixed_foot_hysteresis_n = 100.0",
                "fixed_foot_hysteresis_n = -1.0",
                "balance.fixed_foot_hysteresis_n",
            ),
            (
                "kalman_cop_step_m = 0.02",
                "kalman_cop_step_m = 0.0",
                "balance.kalman_cop_step_m",
            ),
            ("ku = 2e-4", "ku = -2e-4", "balance.torque.ku"),
            (
                "load_cell_n_per_count = 1.0",
                "load_cell_n_per_count = 0.0",
                "balance.torque.load_cell_n_per_count",
            ),
            (
                "friction = 0.3",
                "friction = 0.0",
                "balance.contact.friction",
            ),
            // The 12 cm wide sole keeps at least 1 cm each side of its centre: margin ≤ 5 cm.
            (
                "cop_margin_width_m = 0.015",
                "cop_margin_width_m = 0.051",
                "balance.contact.cop_margin_width_m",
            ),
            ("passes = 2", "passes = 5", "balance.ik.passes"),
            (
                "stuck_valve_mismatch = 0.25",
                "stuck_valve_mismatch = 0.0",
                "balance.stuck_valve_mismatch",
            ),
            (
                "stuck_valve_s = 0.1",
                "stuck_valve_s = 0.001",
                "balance.stuck_valve_s",
            ),
            (
                "weights = [10.0, 1.0, 10.0, 1.0]",
                "weights = [10.0, 1.0, 0.0, 1.0]",
                "balance.ik.weights[2]",
            ),
            (
                "measurement = [1e-5, 1e-4, 1.0, 3e-2]",
                "measurement = [1e-5, 0.0, 1.0, 3e-2]",
                "balance.kalman.measurement[1]",
            ),
        ] {
            assert_eq!(rejected_key(from, to), key, "{from} → {to}");
        }
        let e = Config::from_toml("[robot]\nmass_kg = 1.0\n").unwrap_err();
        assert!(matches!(e, ConfigError::Parse(_)));
    }
}
