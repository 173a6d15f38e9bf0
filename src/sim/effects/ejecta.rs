//! `ejecta`: on sample steps, the particles more than `height_a` above the plate's surface
//! (the depth probe's surface-reference band, so it follows the recoiling plate) and moving
//! away from it, escaped ones included; their count and summed momentum (per-workgroup
//! partials, added in a fixed order). Mass and momentum follow with the particle mass.

use bytemuck::{Pod, Zeroable};

use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::System;

/// Keep in sync with shaders/ejecta.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct EjectaParams {
    pub height: f32,
    pub _pad: [f32; 3],
}
const _: () = assert!(std::mem::size_of::<EjectaParams>() == 16);

pub fn register(b: &mut Builder<'_>, partials: u64) {
    if !b.has_buffer("surface_total") {
        return; // measured against the probe's surface: needs a scene set-up
    }
    b.buffer("ejecta_params", 16, BufferKind::Uniform, None);
    b.buffer("ejecta_partials", 16 * partials, BufferKind::Storage, None);
    b.buffer("ejecta_total", 16, BufferKind::Storage, None);
    let pass = b.pass(
        "ejecta",
        "ejecta",
        &["params", "ejecta_params", "pos", "vel", "surface_total", "ejecta_partials"],
        Dispatch::Particles,
    );
    let sum = b.pass("sum_partials4 (ejecta)", "sum_partials4", &["ejecta_partials", "ejecta_total"], Dispatch::Single);
    b.at(Stage::Sample, pass);
    b.at(Stage::Sample, sum);
    b.read_on_sample("ejecta_total");
}

pub fn init(buffer: &str, sys: &System) -> Option<Vec<u8>> {
    let p = EjectaParams { height: sys.effect_config.ejecta_height as f32, _pad: [0.0; 3] };
    (buffer == "ejecta_params").then(|| bytemuck::bytes_of(&p).to_vec())
}

/// One sample's ejecta, reduced units (m = 1: momentum in a/tau per particle mass).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct EjectaReading {
    pub count: u32,
    pub momentum: [f64; 3],
}

pub fn read(total: &[f32]) -> EjectaReading {
    match total {
        [c, px, py, pz, ..] => EjectaReading { count: *c as u32, momentum: [*px as f64, *py as f64, *pz as f64] },
        _ => EjectaReading::default(),
    }
}
