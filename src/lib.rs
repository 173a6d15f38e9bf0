//! crater: a GPU discrete-element simulator of a metal ball penetrating a massive metal plate.
//!
//! Data flows Scene (TOML, physical units) -> `sim::setup` (lattice, grid, reduced units via
//! `units`) -> `sim::Simulation` (GPU passes on one wgpu device, scheduled by `sim::plan`)
//! -> depth samples -> `run` (settling, summary) -> `report` (files).

#[cfg(feature = "gui")]
pub mod app;
pub mod absorber;
pub mod bench;
pub mod campaign;
pub mod error;
pub mod gpu;
pub mod plot;
pub mod render;
pub mod replicas;
pub mod report;
pub mod run;
pub mod scene;
pub mod sim;
pub mod study;
pub mod units;

pub use error::{Error, Result, SceneError};
