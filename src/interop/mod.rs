//! Interoperability with the tools people already use: LAMMPS (a scene exported as a data file
//! and an input deck, and LAMMPS dumps analyzed with crater's depth probe).

pub mod analyze;
pub mod dump;
pub mod lammps;
