//! Host side of the project: the `host-sim` tool's library.
//!
//! Today: one PR-MPC plan from a given LIPM state ([`plan`]), its Fig.-4-style plot ([`plot`])
//! and a JSON dump of the QP ([`qp_dump`]) so any solver can be compared on it. The simulated
//! Sarcos-class plant behind the HAL is a later issue.

pub mod plan;
pub mod plot;
pub mod qp_dump;
