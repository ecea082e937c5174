//! What a run writes: the run log and its CSV columns ([`log`]), MCAP for Foxglove
//! ([`mcap_log`]), the HTML animation ([`animation`]), the plots ([`plot`]) and the experiments'
//! small CSV tables ([`table`]).

pub mod animation;
pub mod log;
pub mod mcap_log;
pub mod plot;
pub mod table;
