//! Host side of the project: the `host-sim` tool's library.
//!
//! Today: one PR-MPC plan from a given LIPM state ([`plan`]), its Fig.-4-style plot ([`plot`])
//! and a JSON dump of the QP ([`qp_dump`]) so any solver can be compared on it; and the start of
//! the simulated Sarcos-class plant: its rigid-body dynamics from the URDF ([`dynamics`]), ground
//! contact ([`contact`]) and the integrator ([`sim`]). Hydraulics, sensors and the HAL
//! implementation are not built yet.

pub mod animation;
pub mod campaign;
pub mod closed_loop;
pub mod config;
pub mod contact;
pub mod dynamics;
pub mod faults;
pub mod fig12;
pub mod fig14;
pub mod hydraulics;
pub mod mcap_log;
pub mod model_info;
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
