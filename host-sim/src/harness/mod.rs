//! Runs the firmware controller against the plant through the HAL: the closed loop and its
//! recovery criterion ([`closed_loop`]), one push and its outputs ([`push`]), scenarios and
//! pushes ([`scenario`]), the PD-held scenario runner ([`run`]) and the parallel runner the
//! sweeps and campaigns share ([`sweep`]).

pub mod closed_loop;
pub mod push;
pub mod run;
pub mod scenario;
pub mod sweep;
