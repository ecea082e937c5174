//! The physics engine under the plant: what integrates the rigid bodies and the foot contacts.
//!
//! Everything else of the plant — the hydraulic actuators, the sensors with their noise, delays
//! and quantisation, the faults, the pushes and the HAL's scheduler — is the same code on either
//! engine, so the firmware sees the same HAL and cannot tell them apart.
//!
//! * [`EngineKind::Native`]: our articulated-body dynamics and foot-corner spring contacts
//!   ([`crate::plant::sim::Plant`], [`crate::plant::contact`]), the engine every figure in docs/
//!   was measured on unless it says otherwise.
//! * [`EngineKind::Mujoco`]: MuJoCo 3.17 (through crates.io `mujoco-rs`, host-sim's `mujoco`
//!   feature) on the MJCF [`crate::plant::mjcf`] writes from the same model and `plant.toml`:
//!   its own contact model (soft constraints on the sole boxes, an elliptic friction cone) and
//!   its own integrator, stepped at the HAL's physics rate ([`crate::plant::mujoco`]).

use crate::error::Error;
use serde::{Deserialize, Serialize};

/// Which engine integrates the rigid bodies and contacts (`--engine`, a campaign's `engine`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EngineKind {
    /// Our rigid-body dynamics and foot-corner contacts.
    #[default]
    Native,
    /// MuJoCo 3.17 (host-sim built with `--features mujoco`; set up by `.ci/install-mujoco`).
    Mujoco,
}

impl EngineKind {
    /// Its name in what the commands print and write.
    pub fn name(self) -> &'static str {
        match self {
            EngineKind::Native => "native",
            EngineKind::Mujoco => "mujoco",
        }
    }

    /// `Ok(self)` if this build can run it (MuJoCo needs host-sim's `mujoco` feature), else an
    /// error that says how to get it.
    pub fn check_available(self) -> Result<EngineKind, Error> {
        if self == EngineKind::Native || cfg!(feature = "mujoco") {
            Ok(self)
        } else {
            Err(Error::invalid(
                "engine",
                "`mujoco` needs host-sim built with its `mujoco` feature: run \
                 `.ci/install-mujoco` once, then add `--features mujoco` to the cargo command \
                 (README, \"MuJoCo\")",
            ))
        }
    }
}

/// The engine state a [`crate::plant::sim::Plant`] steps with.
#[derive(Debug, Clone, Default)]
pub enum Engine {
    /// [`EngineKind::Native`]: the plant's own state and workspace are the engine.
    #[default]
    Native,
    /// [`EngineKind::Mujoco`]: MuJoCo's model and data, the plant's state mirrored from them
    /// after every step.
    #[cfg(feature = "mujoco")]
    Mujoco(Box<crate::plant::mujoco::MujocoEngine>),
}
