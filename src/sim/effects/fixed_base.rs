//! `fixed_base`: the plate's bottom `layers` lattice layers are held at their initial sites.
//! After the drift their positions are reset (so binning and forces see them in place) and
//! after the second kick their velocities are zeroed (so energies and the adaptive step see
//! them at rest). Runs over the held particles only (`fixed_ids`, `fixed_sites`).

use bytemuck::{Pod, Zeroable};

use crate::scene::{schema, EffectParams, ParamTable};
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::params::flags;
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::System;
use crate::SceneError;

/// Its buffers.
pub const FIXED_BASE_PARAMS: Buf = Buf::named("fixed_base_params");
pub const FIXED_IDS: Buf = Buf::named("fixed_ids");
pub const FIXED_SITES: Buf = Buf::named("fixed_sites");

/// Its WGSL stage (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[("fixed_base", include_str!("../../../shaders/fixed_base.wgsl"))];

/// The uniforms of shaders/fixed_base.wgsl (`FixedParams`; tests/bindings.rs checks the layout).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct FixedParams {
    pub count: u32,
    pub _pad: [u32; 3],
}

/// Indices of the held particles: plate particles in the lowest `layers` distinct heights.
pub fn held(sys: &System) -> Vec<u32> {
    let plate = |p: &[f32; 4]| (p[3] as u32 & flags::BALL) == 0;
    let mut zs: Vec<f32> = sys.pos.iter().filter(|p| plate(p)).map(|p| p[2]).collect();
    zs.sort_by(|a, b| a.total_cmp(b));
    zs.dedup_by(|a, b| (*a - *b).abs() < 0.05);
    let Some(&z_max) = zs.get(sys.effect_config.fixed_layers.max(1) as usize - 1).or(zs.last()) else {
        return Vec::new();
    };
    (0..sys.n() as u32).filter(|&i| plate(&sys.pos[i as usize]) && sys.pos[i as usize][2] <= z_max + 0.025).collect()
}

pub fn register(b: &mut Builder<'_>) {
    let count = held(b.sys).len() as u64;
    b.buffer(FIXED_BASE_PARAMS, 16, BufferKind::Uniform, None);
    b.buffer(FIXED_IDS, 4 * count, BufferKind::Storage, None);
    b.buffer(FIXED_SITES, 16 * count, BufferKind::Storage, None);
    let bindings = [FIXED_BASE_PARAMS, FIXED_IDS, FIXED_SITES, buf::POS, buf::VEL];
    let drift = b.pass("fixed_base (drift)", "fixed_base", &bindings, Dispatch::Items(count));
    let kick = b.pass("fixed_base (kick)", "fixed_base", &bindings, Dispatch::Items(count));
    b.at(Stage::AfterDrift, drift);
    b.at(Stage::AfterKick, kick);
}

pub fn init(buffer: Buf, sys: &System) -> Option<Vec<u8>> {
    match buffer {
        FIXED_BASE_PARAMS => {
            let p = FixedParams { count: held(sys).len() as u32, _pad: [0; 3] };
            Some(bytemuck::bytes_of(&p).to_vec())
        }
        FIXED_IDS => Some(bytemuck::cast_slice(&held(sys)).to_vec()),
        FIXED_SITES => {
            let sites: Vec<[f32; 4]> = held(sys).iter().map(|&i| sys.pos[i as usize]).collect();
            Some(bytemuck::cast_slice(&sites).to_vec())
        }
        _ => None,
    }
}

/// The `fixed_base` effect's [`super::Descriptor`]: the plate's bottom layers held at their sites.
pub struct FixedBase;

impl super::Descriptor for FixedBase {
    fn name(&self) -> &'static str {
        "fixed_base"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn param_keys(&self) -> &'static [&'static str] {
        &["layers"]
    }

    fn read_params(&self, t: &ParamTable<'_>, p: &mut EffectParams) -> Result<(), SceneError> {
        if let Some(l) = t.int("layers", &schema::FIXED_LAYERS)? {
            p.fixed_base_layers = l as u32;
        }
        Ok(())
    }

    fn register(&self, b: &mut Builder<'_>, _partials: u64) {
        register(b)
    }

    fn init(&self, buffer: Buf, sys: &System) -> Option<Vec<u8>> {
        init(buffer, sys)
    }
}
