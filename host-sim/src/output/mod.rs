//! What a run writes: the run log and its CSV columns ([`log`]), MCAP for Foxglove ([`mcap_log`]), the HTML animation ([`animation`]) and
//! the plots ([`plot`]).

pub mod animation;
pub mod log;
pub mod mcap_log;
pub mod plot;
