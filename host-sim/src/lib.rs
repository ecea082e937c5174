//! Host side of the project: the `host-sim` tool's library.
//!
//! The simulated Sarcos-class plant (rigid-body dynamics from the URDF in [`dynamics`], ground
//! contact in [`contact`], hydraulics in [`hydraulics`], sensors in [`sensors`], the integrator in
//! [`sim`]) behind the firmware's HAL ([`sim_hal`]); the closed loop with the firmware controller
//! ([`closed_loop`], [`push`]) and across a serial link to the MCU image on QEMU ([`pil`]); push
//! campaigns ([`campaign`]), the paper's figures ([`fig12`], [`fig14`]), one PR-MPC plan
//! ([`plan`]) and its QP as JSON ([`qp_dump`]); logs and plots ([`run`], [`mcap_log`], [`plot`],
//! [`animation`]). Errors are [`error::Error`].

pub mod animation;
pub mod campaign;
pub mod closed_loop;
pub mod config;
pub mod contact;
pub mod dynamics;
pub mod error;
pub mod faults;
pub mod fig12;
pub mod fig14;
pub mod hydraulics;
pub mod mcap_log;
pub mod model_info;
pub mod normals;
pub mod pil;
pub mod plan;
pub mod plot;
pub mod push;
pub mod qp_dump;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod sensors;
pub mod sim;
pub mod sim_hal;
pub mod sweep;
