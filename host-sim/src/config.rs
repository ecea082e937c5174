//! The plant configuration, `codegen/robot/plant.toml` (feet, contact corners, sensor sites,
//! contact and hydraulic parameters), next to the URDF it completes.

use crate::contact::ContactParams;
use crate::error::{Error, Result};
use crate::hydraulics::HydraulicParams;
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
    pub sensors: crate::sensors::SensorParams,
    /// HAL timing.
    pub hal: HalTiming,
    /// Nominal standing pose: joint name → angle (rad); unlisted joints are 0.
    pub nominal_pose: std::collections::BTreeMap<String, f64>,
}

/// The checked-in plant configuration text.
pub const PLANT_TOML: &str = include_str!("../../codegen/robot/plant.toml");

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
