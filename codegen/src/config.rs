//! The controller configuration (`robot/controller.toml`): parsing and validation.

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

/// `v` finite and positive.
fn pos(key: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key,
            why: format!("must be finite and > 0, is {v}"),
        })
    }
}
/// `v` finite and in `[lo, hi]`.
fn within(key: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(ConfigError::Invalid {
            key,
            why: format!("must be in [{lo}, {hi}], is {v}"),
        })
    }
}

/// The keys of a 4-element array setting: `key[0]` to `key[3]`.
macro_rules! keys4 {
    ($key:literal) => {
        [
            concat!($key, "[0]"),
            concat!($key, "[1]"),
            concat!($key, "[2]"),
            concat!($key, "[3]"),
        ]
    };
}

impl Torque {
    fn validate(&self) -> Result<(), ConfigError> {
        // Gains non-negative; K_u at most a full valve per 100 N of load error.
        within("balance.torque.ku", self.ku, 0.0, 1e-2)?;
        within("balance.torque.kv_fraction", self.kv_fraction, 0.0, 2.0)?;
        within("balance.torque.k_tau", self.k_tau, 0.0, 100.0)?;
        within(
            "balance.torque.integrator_limit_nm",
            self.integrator_limit_nm,
            0.0,
            1e3,
        )?;
        pos(
            "balance.torque.load_cell_n_per_count",
            self.load_cell_n_per_count,
        )
    }
}

impl Contact {
    fn validate(&self, robot: &Robot) -> Result<(), ConfigError> {
        within("balance.contact.friction", self.friction, 0.05, 2.0)?;
        within(
            "balance.contact.yaw_coefficient",
            self.yaw_coefficient,
            0.0,
            0.5,
        )?;
        // The shrunk box keeps at least a centimetre of the sole each way.
        within(
            "balance.contact.cop_margin_length_m",
            self.cop_margin_length_m,
            0.0,
            0.5 * robot.foot_length_m - 0.01,
        )?;
        within(
            "balance.contact.cop_margin_width_m",
            self.cop_margin_width_m,
            0.0,
            0.5 * robot.foot_width_m - 0.01,
        )?;
        // A foot must be able to carry the whole robot.
        within(
            "balance.contact.max_normal_weights",
            self.max_normal_weights,
            1.0,
            10.0,
        )?;
        pos("balance.contact.torque_weight", self.torque_weight)?;
        within(
            "balance.contact.regularisation",
            self.regularisation,
            1e-9,
            1.0,
        )
    }
}

impl Ik {
    fn validate(&self) -> Result<(), ConfigError> {
        // At most the balance rate (400/s): a larger gain overshoots in one tick.
        within("balance.ik.feature_gain", self.feature_gain, 0.0, 400.0)?;
        within("balance.ik.damping", self.damping, 1e-9, 1.0)?;
        within("balance.ik.torso_weight", self.torso_weight, 0.0, 100.0)?;
        for (key, w) in keys4!("balance.ik.weights").into_iter().zip(self.weights) {
            pos(key, w)?;
        }
        if !(1..=4).contains(&self.passes) {
            return Err(ConfigError::Invalid {
                key: "balance.ik.passes",
                why: format!("must be in 1..=4 (the firmware's cap), is {}", self.passes),
            });
        }
        within(
            "balance.ik.limit_margin_rad",
            self.limit_margin_rad,
            0.0,
            0.2,
        )
    }
}

impl Kalman {
    fn validate(&self) -> Result<(), ConfigError> {
        const PROCESS: [&str; 4] = keys4!("balance.kalman.process");
        const MEASUREMENT: [&str; 4] = keys4!("balance.kalman.measurement");
        // Variances: process noise may be zero, measurement noise must not (the scalar updates
        // divide by it plus the predicted variance).
        for (key, q) in PROCESS.into_iter().zip(self.process) {
            within(key, q, 0.0, 1e6)?;
        }
        for (key, r) in MEASUREMENT.into_iter().zip(self.measurement) {
            within(key, r, 1e-12, 1e6)?;
        }
        Ok(())
    }
}

/// Whole file.
#[derive(Debug, Clone, Deserialize)]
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

/// `[balance]`: the whole-body balance loop (contact forces).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Balance {
    pub min_normal_force_n: f64,
    pub ft_dropout_s: f64,
    pub touch_height_m: f64,
    pub stuck_load_s: f64,
    pub hold_s: f64,
    pub recover_s: f64,
    pub servo_hold_s: f64,
    pub velocity_cutoff_hz: f64,
    pub foot_yaw_tau_s: f64,
    pub stuck_joint_bandwidth_rps: f64,
    pub stuck_valve_filter_s: f64,
    pub stuck_valve_mismatch: f64,
    pub stuck_valve_s: f64,
    pub com_gains: [f64; 2],
    pub capture_gain: f64,
    pub height_gains: [f64; 2],
    pub posture_gains: [f64; 2],
    pub joint_pd: [f64; 2],
    pub swing_pd: [f64; 2],
    pub fixed_foot_hysteresis_n: f64,
    pub cop_min_normal_n: f64,
    pub desired_cop_min_normal_n: f64,
    pub kalman_cop_step_m: f64,
    pub swing_accel_limit_rps2: f64,
    /// `[balance.torque]`.
    pub torque: Torque,
    /// `[balance.contact]`.
    pub contact: Contact,
    /// `[balance.ik]`.
    pub ik: Ik,
    /// `[balance.kalman]`.
    pub kalman: Kalman,
}

/// `[balance.torque]`: the 400 Hz torque-to-valve loop and the servo's gain.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Torque {
    pub ku: f64,
    pub kv_fraction: f64,
    pub k_tau: f64,
    pub integrator_limit_nm: f64,
    pub load_cell_n_per_count: f64,
}

/// `[balance.contact]`: the contact-force solve's limits and weights.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Contact {
    pub friction: f64,
    pub yaw_coefficient: f64,
    pub cop_margin_length_m: f64,
    pub cop_margin_width_m: f64,
    pub max_normal_weights: f64,
    pub torque_weight: f64,
    pub regularisation: f64,
}

/// `[balance.ik]`: the inverse kinematics.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ik {
    pub feature_gain: f64,
    pub damping: f64,
    pub torso_weight: f64,
    pub weights: [f64; 4],
    pub passes: usize,
    pub limit_margin_rad: f64,
}

/// `[balance.kalman]`: the COM Kalman filter's noise variances.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Kalman {
    pub process: [f64; 4],
    pub measurement: [f64; 4],
}

/// `[stepping]`: when a step starts and how the swing foot moves.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stepping {
    pub trigger_margin_x_m: f64,
    pub trigger_margin_y_m: f64,
    pub settling_margin_x_m: f64,
    pub settling_margin_y_m: f64,
    pub swing_height_m: f64,
    pub swing_xy_delay: f64,
    pub retarget_until: f64,
    pub max_late_touchdown_s: f64,
    pub replan_every_s: f64,
    pub unload_n: f64,
    pub contact_n: f64,
    pub min_swing_fraction: f64,
    pub twilight_s: f64,
    pub max_extra_shift_s: f64,
    pub reach_down_mps: f64,
    pub reach_down_max_m: f64,
    pub lifted_height_m: f64,
    pub lifted_s: f64,
    pub closing_step_window_s: f64,
    pub landing_settle_s: f64,
    pub ik_rot_blend_s: f64,
}

/// `[robot]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// URDF file name, relative to `codegen/robot/`.
    pub urdf: String,
    /// Total mass (kg): the sum of the URDF's link masses, filled in by [`Config::from_toml`].
    #[serde(skip)]
    pub mass_kg: f64,
    pub com_height_m: f64,
    pub gravity_mps2: f64,
    pub stance_width_m: f64,
    pub foot_length_m: f64,
    pub foot_width_m: f64,
}

/// `[mpc]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mpc {
    pub timestep_s: f64,
    pub horizon_steps: usize,
    pub discretisation: Discretisation,
    pub cop_half_length_m: f64,
    pub cop_half_width_m: f64,
    /// Planned initial double support (weight shift) of a step (s).
    pub shift_s: f64,
    /// Planned single support (swing) of a step (s).
    pub swing_s: f64,
    /// Time constant of the external force's decay in the plan's model (s); 0 keeps the force
    /// constant over the horizon (the paper's model).
    pub force_decay_s: f64,
    /// After touchdown, how long the plan's COP region stays centred on the landed foot (s).
    pub landing_hold_s: f64,
    /// Then how long the region takes to move to the feet's midpoint (s).
    pub settle_s: f64,
    pub weights: Weights,
    pub reach: Reach,
}

/// `[mpc.weights]`: eq. 15.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    pub w1: f64,
    pub w2: f64,
    pub w3: f64,
    pub w4: f64,
    pub w4_second: f64,
}

/// `[mpc.reach]`: step reachability.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Reach {
    pub max_step_length_m: f64,
    pub min_step_width_m: f64,
    pub max_step_width_m: f64,
    pub max_cross_width_m: f64,
    pub cross_clearance_m: f64,
    pub max_swing_travel_m: f64,
}

/// `[qp]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Qp {
    pub max_iterations: usize,
}

/// A configuration that cannot be used, with the offending key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML did not parse or has missing/unknown keys.
    #[error("controller config does not parse: {0}")]
    Parse(String),
    /// A key has a value outside its valid range.
    #[error("controller config key `{key}`: {why}")]
    Invalid { key: &'static str, why: String },
}

/// Sum of the link masses of a URDF (kg).
pub fn urdf_total_mass(text: &str) -> Result<f64, urdf_rs::UrdfError> {
    let robot = urdf_rs::read_from_string(text)?;
    Ok(robot.links.iter().map(|l| l.inertial.mass.value).sum())
}

/// The horizon length the firmware is built for (the QP workspaces are sized by it).
pub const SUPPORTED_HORIZON: usize = 15;

impl Config {
    /// Parses TOML text, reads the total mass from the URDF it names (in `codegen/robot/`) and
    /// validates the result.
    pub fn from_toml(text: &str) -> Result<Config, ConfigError> {
        let mut cfg: Config =
            toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))?;
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("robot")
            .join(&cfg.robot.urdf);
        let urdf = std::fs::read_to_string(&path).map_err(|e| ConfigError::Invalid {
            key: "robot.urdf",
            why: format!("{}: {e}", path.display()),
        })?;
        cfg.robot.mass_kg = urdf_total_mass(&urdf).map_err(|e| ConfigError::Invalid {
            key: "robot.urdf",
            why: format!("URDF does not parse: {e}"),
        })?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// The configuration checked into the repository.
    pub fn checked_in() -> Result<Config, ConfigError> {
        Config::from_toml(include_str!("../robot/controller.toml"))
    }

    /// ω² = g / z₀.
    /// Decay rate 1/τ of the external force in the plan's model (1/s); 0 = constant force.
    pub fn force_decay_rate(&self) -> f64 {
        if self.mpc.force_decay_s > 0.0 {
            1.0 / self.mpc.force_decay_s
        } else {
            0.0
        }
    }

    pub fn omega_sq(&self) -> f64 {
        self.robot.gravity_mps2 / self.robot.com_height_m
    }

    /// Checks every range the generator and the firmware rely on.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.robot;
        pos("robot.urdf (total mass)", r.mass_kg)?;
        pos("robot.com_height_m", r.com_height_m)?;
        pos("robot.gravity_mps2", r.gravity_mps2)?;
        pos("robot.stance_width_m", r.stance_width_m)?;
        pos("robot.foot_length_m", r.foot_length_m)?;
        pos("robot.foot_width_m", r.foot_width_m)?;
        let m = &self.mpc;
        pos("mpc.timestep_s", m.timestep_s)?;
        pos("mpc.cop_half_length_m", m.cop_half_length_m)?;
        pos("mpc.cop_half_width_m", m.cop_half_width_m)?;
        pos("mpc.weights.w1", m.weights.w1)?;
        pos("mpc.weights.w2", m.weights.w2)?;
        pos("mpc.weights.w3", m.weights.w3)?;
        pos("mpc.weights.w4", m.weights.w4)?;
        pos("mpc.weights.w4_second", m.weights.w4_second)?;
        pos("mpc.reach.max_step_length_m", m.reach.max_step_length_m)?;
        pos("mpc.reach.min_step_width_m", m.reach.min_step_width_m)?;
        pos("mpc.reach.max_step_width_m", m.reach.max_step_width_m)?;
        pos("mpc.reach.max_cross_width_m", m.reach.max_cross_width_m)?;
        pos("mpc.reach.cross_clearance_m", m.reach.cross_clearance_m)?;
        pos("mpc.reach.max_swing_travel_m", m.reach.max_swing_travel_m)?;
        if m.horizon_steps != SUPPORTED_HORIZON {
            return Err(ConfigError::Invalid {
                key: "mpc.horizon_steps",
                why: format!(
                    "the firmware's static QP is sized for N = {SUPPORTED_HORIZON}, got {}",
                    m.horizon_steps
                ),
            });
        }
        if m.cop_half_length_m >= 0.5 * r.foot_length_m {
            return Err(ConfigError::Invalid {
                key: "mpc.cop_half_length_m",
                why: "must be smaller than half the real foot length".into(),
            });
        }
        if m.cop_half_width_m >= 0.5 * r.foot_width_m {
            return Err(ConfigError::Invalid {
                key: "mpc.cop_half_width_m",
                why: "must be smaller than half the real foot width".into(),
            });
        }
        within("mpc.shift_s", m.shift_s, 0.0, f64::MAX)?;
        within("mpc.swing_s", m.swing_s, 0.1, f64::MAX)?;
        if m.shift_s + m.swing_s >= m.horizon_steps as f64 * m.timestep_s {
            return Err(ConfigError::Invalid {
                key: "mpc.swing_s",
                why: "the step (shift + swing) must end inside the horizon".into(),
            });
        }
        within("mpc.landing_hold_s", m.landing_hold_s, 0.0, f64::MAX)?;
        within("mpc.settle_s", m.settle_s, 0.0, f64::MAX)?;
        within("mpc.force_decay_s", m.force_decay_s, 0.0, f64::MAX)?;
        if m.reach.min_step_width_m >= m.reach.max_step_width_m {
            return Err(ConfigError::Invalid {
                key: "mpc.reach.min_step_width_m",
                why: "must be below mpc.reach.max_step_width_m".into(),
            });
        }
        if m.reach.cross_clearance_m < r.foot_length_m
            || m.reach.cross_clearance_m >= m.reach.max_step_length_m
        {
            return Err(ConfigError::Invalid {
                key: "mpc.reach.cross_clearance_m",
                why: "must be at least the foot length (the soles never overlap) and below \
                      mpc.reach.max_step_length_m"
                    .into(),
            });
        }
        let st = &self.stepping;
        within(
            "stepping.trigger_margin_x_m",
            st.trigger_margin_x_m,
            0.0,
            0.5,
        )?;
        within(
            "stepping.trigger_margin_y_m",
            st.trigger_margin_y_m,
            0.0,
            0.5,
        )?;
        within(
            "stepping.settling_margin_x_m",
            st.settling_margin_x_m,
            0.0,
            st.trigger_margin_x_m,
        )?;
        within(
            "stepping.settling_margin_y_m",
            st.settling_margin_y_m,
            0.0,
            st.trigger_margin_y_m,
        )?;
        within("stepping.swing_height_m", st.swing_height_m, 0.01, 0.3)?;
        within("stepping.swing_xy_delay", st.swing_xy_delay, 0.0, 0.5)?;
        within("stepping.retarget_until", st.retarget_until, 0.0, 1.0)?;
        within("stepping.replan_every_s", st.replan_every_s, 0.0, 1.0)?;
        within("balance.hold_s", self.balance.hold_s, 0.0, 1.0)?;
        within("balance.recover_s", self.balance.recover_s, 0.0025, 10.0)?;
        within("balance.servo_hold_s", self.balance.servo_hold_s, 0.0, 1.0)?;
        // Below the 400 Hz tick's Nyquist frequency.
        within(
            "balance.velocity_cutoff_hz",
            self.balance.velocity_cutoff_hz,
            0.1,
            199.0,
        )?;
        within(
            "balance.foot_yaw_tau_s",
            self.balance.foot_yaw_tau_s,
            0.0,
            60.0,
        )?;
        within("stepping.unload_n", st.unload_n, 0.0, 1000.0)?;
        within("stepping.contact_n", st.contact_n, 0.0, 1000.0)?;
        if st.unload_n >= st.contact_n {
            return Err(ConfigError::Invalid {
                key: "stepping.unload_n",
                why: "must be below stepping.contact_n (unloaded and in contact would overlap)"
                    .into(),
            });
        }
        within(
            "stepping.min_swing_fraction",
            st.min_swing_fraction,
            0.0,
            1.0,
        )?;
        // At least one balance tick (2.5 ms), at most a swing.
        within("stepping.twilight_s", st.twilight_s, 0.0025, 0.4)?;
        within("stepping.max_extra_shift_s", st.max_extra_shift_s, 0.0, 0.4)?;
        within(
            "stepping.max_late_touchdown_s",
            st.max_late_touchdown_s,
            0.0,
            0.5,
        )?;
        within("stepping.reach_down_mps", st.reach_down_mps, 0.0, 2.0)?;
        within("stepping.reach_down_max_m", st.reach_down_max_m, 0.0, 0.1)?;
        within("stepping.lifted_height_m", st.lifted_height_m, 0.002, 0.1)?;
        within("stepping.lifted_s", st.lifted_s, 0.0, 0.5)?;
        within("stepping.landing_settle_s", st.landing_settle_s, 0.0, 0.5)?;
        within(
            "balance.min_normal_force_n",
            self.balance.min_normal_force_n,
            0.0,
            0.25 * self.robot.mass_kg * self.robot.gravity_mps2,
        )?;
        // At least one balance tick (2.5 ms) / one servo tick (0.2 ms), at most a second.
        within(
            "balance.ft_dropout_s",
            self.balance.ft_dropout_s,
            0.0025,
            1.0,
        )?;
        within(
            "balance.touch_height_m",
            self.balance.touch_height_m,
            0.0,
            0.05,
        )?;
        within(
            "balance.stuck_load_s",
            self.balance.stuck_load_s,
            0.0002,
            1.0,
        )?;
        within(
            "balance.stuck_joint_bandwidth_rps",
            self.balance.stuck_joint_bandwidth_rps,
            0.0,
            200.0,
        )?;
        // The stuck-valve watch: a filter of one balance tick to a second, a mismatch of a
        // fraction of full opening above nothing and at most full scale, and at least one tick.
        within(
            "balance.stuck_valve_filter_s",
            self.balance.stuck_valve_filter_s,
            0.0025,
            1.0,
        )?;
        within(
            "balance.stuck_valve_mismatch",
            self.balance.stuck_valve_mismatch,
            1e-3,
            1.0,
        )?;
        within(
            "balance.stuck_valve_s",
            self.balance.stuck_valve_s,
            0.0025,
            10.0,
        )?;
        // Gains: non-negative and below what a 400 Hz loop could use (a tenth of the tick rate
        // squared for a stiffness per unit mass, 10 kN·m/rad for a joint).
        let b = &self.balance;
        for (names, [kp, kd], kp_max, kd_max) in [
            (
                ["balance.com_gains[0]", "balance.com_gains[1]"],
                b.com_gains,
                1.6e4,
                400.0,
            ),
            (
                ["balance.height_gains[0]", "balance.height_gains[1]"],
                b.height_gains,
                1.6e4,
                400.0,
            ),
            (
                ["balance.posture_gains[0]", "balance.posture_gains[1]"],
                b.posture_gains,
                1e4,
                1e3,
            ),
            (
                ["balance.joint_pd[0]", "balance.joint_pd[1]"],
                b.joint_pd,
                1e4,
                1e3,
            ),
            (
                ["balance.swing_pd[0]", "balance.swing_pd[1]"],
                b.swing_pd,
                1e4,
                1e3,
            ),
        ] {
            within(names[0], kp, 0.0, kp_max)?;
            within(names[1], kd, 0.0, kd_max)?;
        }
        within("balance.capture_gain", b.capture_gain, 0.0, 400.0)?;
        let weight = self.robot.mass_kg * self.robot.gravity_mps2;
        within(
            "balance.fixed_foot_hysteresis_n",
            b.fixed_foot_hysteresis_n,
            0.0,
            weight,
        )?;
        within("balance.cop_min_normal_n", b.cop_min_normal_n, 1e-3, weight)?;
        within(
            "balance.desired_cop_min_normal_n",
            b.desired_cop_min_normal_n,
            1e-9,
            weight,
        )?;
        within("balance.kalman_cop_step_m", b.kalman_cop_step_m, 1e-4, 0.2)?;
        within(
            "balance.swing_accel_limit_rps2",
            b.swing_accel_limit_rps2,
            0.0,
            1e4,
        )?;
        b.torque.validate()?;
        b.contact.validate(&self.robot)?;
        b.ik.validate()?;
        b.kalman.validate()?;
        // At least one balance tick (2.5 ms): the blend is a fraction ≤ 1 per tick.
        within("stepping.ik_rot_blend_s", st.ik_rot_blend_s, 0.0025, 1.0)?;
        within(
            "stepping.closing_step_window_s",
            st.closing_step_window_s,
            0.0,
            5.0,
        )?;
        if self.qp.max_iterations == 0 || self.qp.max_iterations > 10_000 {
            return Err(ConfigError::Invalid {
                key: "qp.max_iterations",
                why: "must be in 1..=10000".into(),
            });
        }
        Ok(())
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
            Err(ConfigError::Invalid {
                key: "robot.urdf",
                ..
            })
        ));
    }

    /// The key the checked-in configuration with `from` replaced by `to` is rejected for.
    fn rejected_key(from: &str, to: &str) -> &'static str {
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
