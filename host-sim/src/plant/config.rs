//! The plant configuration, `codegen/robot/plant.toml` (feet, contact corners, sensor sites,
//! contact and hydraulic parameters), next to the URDF it completes.

use crate::error::{Error, Result};
use crate::plant::contact::ContactParams;
use crate::plant::hydraulics::HydraulicParams;
use serde::Deserialize;

/// `[feet]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feet {
    /// Left foot link.
    pub left: String,
    /// Right foot link.
    pub right: String,
    /// Named contact corners in the foot link frame (m), e.g. `front_left`.
    pub corners: std::collections::BTreeMap<String, [f64; 3]>,
    /// Force/torque sensor origin in the foot link frame (m).
    pub ft_sensor_origin: [f64; 3],
}

/// `[imu]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Imu {
    /// Link carrying the IMU.
    pub link: String,
}

/// `[hal]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HalTiming {
    /// Valve command transport delay (s).
    pub command_delay_s: f64,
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
    /// Hydraulic actuators (the same for every joint).
    pub hydraulics: HydraulicParams,
    /// Sensor models.
    pub sensors: SensorParams,
    /// HAL timing.
    pub hal: HalTiming,
    /// Nominal standing pose: joint name → angle (rad); unlisted joints are 0.
    pub nominal_pose: std::collections::BTreeMap<String, f64>,
}

/// The checked-in plant configuration text.
pub const PLANT_TOML: &str = include_str!("../../../codegen/robot/plant.toml");

impl PlantConfig {
    /// Parses TOML; the error names the line and the problem (`toml`'s report).
    pub fn from_toml(text: &str) -> Result<PlantConfig> {
        toml::from_str(text).map_err(Error::parse("plant config"))
    }

    /// The checked-in configuration.
    pub fn checked_in() -> Result<PlantConfig> {
        PlantConfig::from_toml(PLANT_TOML)
    }
}

/// `[sensors]` of `plant.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorParams {
    /// RNG seed.
    pub seed: u64,
    /// Delay (s).
    pub delay_s: f64,
    /// Potentiometer quantisation (rad).
    pub pot_resolution_rad: f64,
    /// Potentiometer noise σ (rad).
    pub pot_noise_rad: f64,
    /// Potentiometer bias bound (rad).
    pub pot_bias_rad: f64,
    /// Load-cell quantisation (N).
    pub load_resolution_n: f64,
    /// Load-cell noise σ (N).
    pub load_noise_n: f64,
    /// Load-cell bias bound (N).
    pub load_bias_n: f64,
    /// IMU orientation noise σ (rad).
    pub imu_orientation_noise_rad: f64,
    /// Gyro noise σ (rad/s).
    pub gyro_noise_rps: f64,
    /// Gyro bias bound (rad/s).
    pub gyro_bias_rps: f64,
    /// Accelerometer noise σ (m/s²).
    pub accel_noise_mps2: f64,
    /// Accelerometer bias bound (m/s²).
    pub accel_bias_mps2: f64,
    /// F/T force noise σ (N).
    pub ft_force_noise_n: f64,
    /// F/T torque noise σ (N·m).
    pub ft_torque_noise_nm: f64,
}
