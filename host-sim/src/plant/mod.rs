//! The simulated robot: rigid-body dynamics from the URDF, foot-corner contact, hydraulic
//! actuators, sensors, injected faults, the integrator, and the plant's configuration
//! (`codegen/robot/plant.toml`). Nothing here knows the controller or the HAL.

pub mod config;
pub mod contact;
pub mod dynamics;
pub mod engine;
pub mod faults;
pub mod hydraulics;
pub mod mjcf;
#[cfg(feature = "mujoco")]
pub mod mujoco;
pub mod normals;
pub mod robot;
pub mod sensors;
pub mod sim;
