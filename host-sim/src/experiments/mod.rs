//! What the closed loop is run for: the paper's Fig. 12 and Fig. 2 ([`fig12`]) and Fig. 14
//! ([`fig14`]), Monte Carlo push campaigns ([`campaign`]), one PR-MPC plan ([`plan`]) and its QP
//! as JSON ([`qp_dump`]), and the robot model's summary ([`model_info`]).

pub mod campaign;
pub mod fig12;
pub mod fig14;
pub mod model_info;
pub mod plan;
pub mod qp_dump;
