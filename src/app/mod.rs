//! The interactive explorer, `crater view`: a winit window with an egui control panel that
//! drives a live simulation, or plays a recorded one back, and draws it with the renderer, all on one device. Wraps the
//! renderer (it never depends on this module) and adds no particle drawing of its own.
//!
//! - `state.rs`: the run and its controls, view settings, captures; no window (tests use it)
//! - `panel.rs`: the egui panel (controls, readout, plots)
//! - `params.rs`: the panel's scene values and the rebuild through scene validation
//! - `camera.rs`: the orbit camera
//! - `replay.rs`: the explorer on a recording (`crate::replay`): timeline, depth curve, marks
//! - the stand-in reference curve h/d(B) for the depth plot comes from `crate::campaign::reference`
//! - `window.rs`: winit, the surface, egui-winit input, presenting, screenshots

pub mod camera;
pub mod panel;
pub mod params;
pub mod replay;
pub mod state;
pub mod window;

pub use state::{Action, Explorer, StepsMode};
pub use window::{run, ViewArgs};
