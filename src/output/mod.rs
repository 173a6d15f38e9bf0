//! What a run leaves on disk: the run's files and the output folder's claim ([`report`]),
//! charts as PNG ([`plot`]) and checkpoints ([`checkpoint`]). Dumps for other codes are in
//! `interop`.

pub mod checkpoint;
pub mod plot;
pub mod report;
