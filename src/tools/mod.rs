//! Tools built on runs: `crater bench` ([`bench`]), the absorbing layer's pulse-reflection
//! test ([`absorber`]) and the accuracy–cost study ([`study`]).

pub mod absorber;
pub mod bench;
pub mod study;
