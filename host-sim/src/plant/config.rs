//! The plant configuration, `codegen/robot/plant.toml` (feet, contact corners, sensor sites,
//! contact and hydraulic parameters), next to the URDF it completes: one parameter table per TOML
//! table, all here (the models that use them, `contact` and `hydraulics`, add their methods).

use crate::error::{Error, Result};
use codegen::params::{Invalid, ParamInfo, ParamValue, Range};
use serde::Deserialize;

codegen::param_table! {
    /// `[feet]`.
    pub struct Feet("feet") for cfg: PlantConfig {
        /// Link carrying the left sole.
        left: String, "", Range::NonEmpty, Measured;
        /// Link carrying the right sole.
        right: String, "", Range::NonEmpty, Measured;
        /// Force/torque sensor origin in the foot link frame.
        ft_sensor_origin: [f64; 3], "m", Range::Within(-1.0, 1.0), Estimate;
    }
    extra {
        /// Named contact corners in the foot link frame (m), e.g. `front_left`; the sole's size
        /// (codegen's `FOOT_LENGTH_M` × `FOOT_WIDTH_M`) is their extent.
        corners: std::collections::BTreeMap<String, [f64; 3]>,
    }
}

codegen::param_table! {
    /// `[imu]`.
    pub struct Imu("imu") for cfg: PlantConfig {
        /// Link carrying the IMU (paper Sec. IV-B: on the hip).
        link: String, "", Range::NonEmpty, Paper;
    }
}

codegen::param_table! {
    /// `[hal]`.
    #[derive(Copy)]
    pub struct HalTiming("hal") for cfg: PlantConfig {
        /// Valve command transport delay from the controller to the valves.
        command_delay_s: f64, "s", Range::Within(0.0, 0.1), Estimate;
    }
}

codegen::param_table! {
    /// `[pd_stand]`: the plant-validation controller's gains ([`crate::robot::Robot::pd_stand`]).
    #[derive(Copy)]
    pub struct StandGains("pd_stand") for cfg: PlantConfig {
        /// Joint stiffness of the validation stand.
        kp_nm_per_rad: f64, "N·m/rad", Range::AtLeast(0.0), Estimate;
        /// Joint damping of the validation stand.
        kd_nms_per_rad: f64, "N·m·s/rad", Range::AtLeast(0.0), Estimate;
        /// Load-loop gain: valve opening per N of piston force error.
        ku_per_n: f64, "1/N", Range::Within(0.0, 1e-2), Estimate;
    }
}

codegen::param_table! {
    /// Contact parameters (`[contact]` of `plant.toml`); the contact model is
    /// [`crate::plant::contact`].
    #[derive(Copy)]
    pub struct ContactParams("contact") for cfg: PlantConfig {
        /// Normal stiffness of a corner's spring.
        normal_stiffness_npm: f64, "N/m", Range::Positive, Literature;
        /// Normal damping.
        normal_damping_nspm: f64, "N·s/m", Range::AtLeast(0.0), Estimate;
        /// Tangential stiffness of the stick spring.
        tangential_stiffness_npm: f64, "N/m", Range::Positive, Literature;
        /// Tangential damping.
        tangential_damping_nspm: f64, "N·s/m", Range::AtLeast(0.0), Estimate;
        /// Coulomb friction coefficient of the floor.
        friction: f64, "", Range::Within(0.0, 5.0), Literature;
    }
}

codegen::param_table! {
    /// MuJoCo's contact (`[mujoco]` of `plant.toml`), used by `--engine mujoco` only: the soft
    /// constraint's `solref` on the soles and the floor ([`crate::plant::mjcf`]). Its stiffness
    /// goes as 1/time constant², so a campaign's `contact_stiffness_scale` divides the time
    /// constant by its square root.
    #[derive(Copy)]
    pub struct MujocoContact("mujoco") for cfg: PlantConfig {
        /// Time constant of the contact's soft constraint (MuJoCo's default is 0.02, soft for
        /// this robot; at least two physics steps).
        contact_timeconst_s: f64, "s", Range::Within(1e-4, 0.1), Estimate;
        /// Damping ratio of the contact's soft constraint (1: critical).
        contact_dampratio: f64, "", Range::Within(0.1, 10.0), Estimate;
        /// Ratio of the friction's constraint impedance to the normal's (MuJoCo's `impratio`;
        /// above 1 the soft friction creeps less under a tangential load).
        impratio: f64, "", Range::Within(1.0, 1000.0), Estimate;
        /// Iterations of MuJoCo's no-slip solver after the main one (0: off), which removes the
        /// soft friction's creep.
        noslip_iterations: u64, "", Range::Within(0.0, 1000.0), Estimate;
    }
}

codegen::param_table! {
    /// The joints' end stops (`[joint_stops]` of `plant.toml`), native engine only (MuJoCo
    /// enforces the URDF's ranges with its own limit constraint): past either end of a joint's
    /// URDF range a spring pushes it back, τ = −k·p − d·q̇ with p the depth past the end, kept
    /// only while it pushes out of the stop, d = 2ζ√(k·D) with D the joint's articulated
    /// inertia of the last step.
    #[derive(Copy)]
    pub struct JointStops("joint_stops") for cfg: PlantConfig {
        /// Stiffness k of a stop (0: no stops).
        stiffness_nm_per_rad: f64, "N·m/rad", Range::Within(0.0, 1e6), Estimate;
        /// Damping ratio ζ of a stop against the joint's articulated inertia.
        damping_ratio: f64, "", Range::Within(0.0, 10.0), Estimate;
    }
}

codegen::param_table! {
    /// Actuator parameters (`[hydraulics]` of `plant.toml`), the same for every joint; the
    /// actuator model is [`crate::plant::hydraulics`].
    #[derive(Copy)]
    pub struct HydraulicParams("hydraulics") for cfg: PlantConfig {
        /// Supply pressure.
        supply_pa: f64, "Pa", Range::Positive, Literature;
        /// Return pressure (below the supply).
        return_pa: f64, "Pa", Range::Within(0.0, cfg.hydraulics.supply_pa), Estimate;
        /// Effective bulk modulus of the oil with hoses and entrained air.
        bulk_modulus_pa: f64, "Pa", Range::Positive, Literature;
        /// Spool natural frequency.
        valve_hz: f64, "Hz", Range::Positive, Estimate;
        /// Spool damping ratio.
        valve_damping: f64, "", Range::Positive, Estimate;
        /// Flow at full opening and the rated drop.
        valve_rated_flow_m3ps: f64, "m³/s", Range::Positive, Estimate;
        /// Rated pressure drop per land.
        valve_rated_drop_pa: f64, "Pa", Range::Positive, Estimate;
        /// Regularisation of √Δp below this drop.
        sqrt_regularisation_pa: f64, "Pa", Range::Positive, Estimate;
        /// Cross-piston leakage coefficient.
        leakage_m3pspa: f64, "m³/s/Pa", Range::AtLeast(0.0), Estimate;
        /// Cap-side area.
        area_cap_m2: f64, "m²", Range::Positive, Estimate;
        /// Rod-side area.
        area_rod_m2: f64, "m²", Range::Positive, Estimate;
        /// Stroke.
        stroke_m: f64, "m", Range::Positive, Estimate;
        /// Dead volume per chamber.
        dead_volume_m3: f64, "m³", Range::Positive, Estimate;
        /// Seal's Coulomb friction.
        coulomb_friction_n: f64, "N", Range::AtLeast(0.0), Estimate;
        /// Seal's viscous friction.
        viscous_friction_nspm: f64, "N·s/m", Range::AtLeast(0.0), Estimate;
        /// Mounting arm on the parent.
        mount_parent_m: f64, "m", Range::Positive, Estimate;
        /// Mounting arm on the child.
        mount_child_m: f64, "m", Range::Positive, Estimate;
        /// Angle between the arms at q = 0 of a joint without limits.
        mount_angle_rad: f64, "rad",
            Range::Within(-std::f64::consts::PI, std::f64::consts::PI), Estimate;
    }
}

/// The whole file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantConfig {
    /// Feet and their contact corners.
    pub feet: Feet,
    /// IMU site.
    pub imu: Imu,
    /// Ground contact.
    pub contact: ContactParams,
    /// MuJoCo's contact (the second engine only).
    pub mujoco: MujocoContact,
    /// The joints' end stops (the native engine).
    pub joint_stops: JointStops,
    /// Hydraulic actuators (the same for every joint).
    pub hydraulics: HydraulicParams,
    /// Sensor models.
    pub sensors: SensorParams,
    /// HAL timing.
    pub hal: HalTiming,
    /// The plant-validation controller's gains.
    pub pd_stand: StandGains,
    /// Nominal standing pose: joint name → angle (rad); unlisted joints are 0.
    pub nominal_pose: std::collections::BTreeMap<String, f64>,
}

/// The checked-in plant configuration text.
pub const PLANT_TOML: &str = include_str!("../../../codegen/robot/plant.toml");

impl PlantConfig {
    /// Parses TOML (the error names the line and the problem: `toml`'s report) and checks
    /// every key's range ([`PlantConfig::validate`]).
    pub fn from_toml(text: &str) -> Result<PlantConfig> {
        let cfg: PlantConfig = toml::from_str(text).map_err(Error::parse("plant config"))?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Checks every key against the range its table line declares, and that the feet have
    /// corners and the nominal pose's angles are finite.
    pub fn validate(&self) -> Result<()> {
        let invalid = |e: Invalid| Error::Invalid {
            what: format!("plant config key `{}`", e.key),
            why: e.why,
        };
        self.feet.check(self).map_err(invalid)?;
        self.imu.check(self).map_err(invalid)?;
        self.contact.check(self).map_err(invalid)?;
        self.mujoco.check(self).map_err(invalid)?;
        self.joint_stops.check(self).map_err(invalid)?;
        self.hydraulics.check(self).map_err(invalid)?;
        self.sensors.check(self).map_err(invalid)?;
        self.hal.check(self).map_err(invalid)?;
        self.pd_stand.check(self).map_err(invalid)?;
        if self.feet.corners.len() < 3 {
            return Err(invalid(Invalid {
                key: "feet.corners".into(),
                why: "a sole needs at least three corners".into(),
            }));
        }
        for (name, p) in &self.feet.corners {
            p.check(&format!("feet.corners.{name}"), Range::Within(-1.0, 1.0))
                .map_err(invalid)?;
        }
        for (joint, q) in &self.nominal_pose {
            q.check(&format!("nominal_pose.{joint}"), Range::Within(-7.0, 7.0))
                .map_err(invalid)?;
        }
        Ok(())
    }

    /// Every key of the file with its value, range, unit and doc, table by table.
    pub fn params(&self) -> Vec<ParamInfo> {
        [
            self.feet.params(self),
            self.imu.params(self),
            self.contact.params(self),
            self.mujoco.params(self),
            self.joint_stops.params(self),
            self.hydraulics.params(self),
            self.sensors.params(self),
            self.hal.params(self),
            self.pd_stand.params(self),
        ]
        .concat()
    }

    /// The checked-in configuration.
    pub fn checked_in() -> Result<PlantConfig> {
        PlantConfig::from_toml(PLANT_TOML)
    }
}

codegen::param_table! {
    /// `[sensors]` of `plant.toml`.
    #[derive(Copy)]
    pub struct SensorParams("sensors") for cfg: PlantConfig {
        /// RNG seed: all the sensors' randomness comes from it.
        seed: u64, "", Range::Any, Estimate;
        /// Measurement delay.
        delay_s: f64, "s", Range::Within(0.0, 1.0), Estimate;
        /// Potentiometer quantisation (0 = none).
        pot_resolution_rad: f64, "rad", Range::AtLeast(0.0), Estimate;
        /// Potentiometer noise σ.
        pot_noise_rad: f64, "rad", Range::AtLeast(0.0), Estimate;
        /// Potentiometer bias bound.
        pot_bias_rad: f64, "rad", Range::AtLeast(0.0), Estimate;
        /// Load-cell quantisation (0 = none).
        load_resolution_n: f64, "N", Range::AtLeast(0.0), Estimate;
        /// Load-cell noise σ.
        load_noise_n: f64, "N", Range::AtLeast(0.0), Estimate;
        /// Load-cell bias bound.
        load_bias_n: f64, "N", Range::AtLeast(0.0), Estimate;
        /// IMU orientation noise σ.
        imu_orientation_noise_rad: f64, "rad", Range::AtLeast(0.0), Estimate;
        /// Gyro noise σ.
        gyro_noise_rps: f64, "rad/s", Range::AtLeast(0.0), Estimate;
        /// Gyro bias bound.
        gyro_bias_rps: f64, "rad/s", Range::AtLeast(0.0), Estimate;
        /// Accelerometer noise σ.
        accel_noise_mps2: f64, "m/s²", Range::AtLeast(0.0), Estimate;
        /// Accelerometer bias bound.
        accel_bias_mps2: f64, "m/s²", Range::AtLeast(0.0), Estimate;
        /// F/T force noise σ.
        ft_force_noise_n: f64, "N", Range::AtLeast(0.0), Estimate;
        /// F/T torque noise σ.
        ft_torque_noise_nm: f64, "N·m", Range::AtLeast(0.0), Estimate;
    }
}
