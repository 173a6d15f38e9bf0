//! Running a scene and its statistics: the run loop with its tracker, stop rules and
//! stability guard ([`run`]), a replica set's statistics apart from running it
//! ([`statistics`]), and replica sets with their reuse, checkpoints and dumps ([`replicas`],
//! above the output modules it writes through). What a run records is in `crate::record`,
//! below the simulation, whose effects record into it.

pub mod replicas;
pub mod run;
pub mod statistics;
