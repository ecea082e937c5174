//! Host side of the project: the `host-sim` tool's library, in layers whose dependencies point
//! one way (each uses only the layers above it in this list, and [`error`]):
//!
//! - [`plant`]: the simulated Sarcos-class robot: rigid-body dynamics from the URDF
//!   ([`plant::dynamics`]), ground contact, hydraulic actuators, sensors, injected faults, the
//!   integrator and the plant's configuration;
//! - [`sim_hal`]: the firmware's HAL over the plant, with its 20 kHz / 5 kHz / 400 Hz scheduler;
//! - [`output`]: what a run writes (the run log and its CSV columns, MCAP, the animation, plot
//!   primitives), from the log alone;
//! - [`harness`]: the closed loop with the firmware controller through the HAL, pushes and
//!   scenarios, the recovery criterion, and the parallel runner the sweeps share;
//! - [`pil`]: the closed loop across a serial link to the MCU image on QEMU;
//! - [`experiments`]: the paper's figures (Fig. 12 and Fig. 2, Fig. 14), push campaigns, one
//!   PR-MPC plan and its QP as JSON, the model's summary.
//!
//! The `host-sim` binary (`main.rs`) parses the command line and dispatches to these. The modules
//! are also re-exported at the crate root under their own names (`host_sim::campaign`, …).
//! Errors are [`error::Error`].

pub mod error;
pub mod experiments;
pub mod harness;
pub mod output;
pub mod pil;
pub mod plant;
pub mod sim_hal;

pub use experiments::{campaign, fig12, fig14, model_info, plan, qp_dump};
pub use harness::{closed_loop, push, run, scenario, sweep};
pub use output::{animation, mcap_log, plot, table};
pub use plant::{
    config, contact, dynamics, engine, faults, hydraulics, mjcf, normals, robot, sensors, sim,
};
