//! `absorbing_boundary`: a damping layer `thickness` deep at the plate's four sides and its
//! bottom. A plate particle at depth s (0 at the layer's inner edge, 1 at the plate's face)
//! feels a drag -rate s^power m v with rate = `max_rate` / T0 at the faces; the gradual ramp
//! keeps the layer's own reflection small (`crater absorber` measures it), and outgoing waves are absorbed instead of coming
//! back from the free faces, so a small plate behaves more like a massive one. Runs every
//! step after the second kick; ball particles and anything above the plate's top are never
//! damped.

use bytemuck::{Pod, Zeroable};

use crate::scene::{schema, AbsorbThickness, EffectParams, ParamTable};
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::System;
use crate::SceneError;

/// Its buffer.
pub const ABSORBING_PARAMS: Buf = Buf::named("absorbing_params");

/// Its WGSL stages (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[
    ("absorbing_boundary", include_str!("../../../shaders/absorbing_boundary.wgsl")),
    ("absorbing_boundary_f64", include_str!("../../../shaders/absorbing_boundary_f64.wgsl")),
];

/// The uniforms of shaders/common/absorb.wgsl (`AbsorbParams`; tests/bindings.rs checks the layout).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct AbsorbParams {
    pub inner_half_width: f32,
    pub inner_bottom: f32,
    pub inv_thickness: f32,
    pub max_rate: f32,
    pub top_z: f32,
    pub power: f32,
    pub _pad: [f32; 2],
}

pub fn params(sys: &System) -> AbsorbParams {
    let c = &sys.effect_config;
    let t = c.absorb_thickness.max(1e-6);
    AbsorbParams {
        inner_half_width: (c.plate_half_width - t) as f32,
        inner_bottom: (c.plate_bottom + t) as f32,
        inv_thickness: (1.0 / t) as f32,
        max_rate: c.absorb_rate as f32,
        top_z: (c.plate_top + 0.5 * c.nn) as f32,
        power: c.absorb_power as f32,
        _pad: [0.0; 2],
    }
}

/// Whether a position (a) lies in the damping layer, and the damping rate there (1/tau).
pub fn rate_at(p: &AbsorbParams, x: f64, y: f64, z: f64) -> f64 {
    if z > p.top_z as f64 {
        return 0.0;
    }
    let side = x.abs().max(y.abs()) - p.inner_half_width as f64;
    let bottom = p.inner_bottom as f64 - z;
    let s = (side.max(bottom) * p.inv_thickness as f64).clamp(0.0, 1.0);
    p.max_rate as f64 * s.powf(p.power as f64)
}

pub fn register(b: &mut Builder<'_>) {
    b.buffer(ABSORBING_PARAMS, 32, BufferKind::Uniform, None);
    // With the integrator state in f64 the damping acts on that state (and its f32 copy), so
    // the next Verlet half does not undo it.
    if b.has_buffer(buf::STATE64) {
        let pass = b.pass(
            "absorbing_boundary",
            "absorbing_boundary_f64",
            &[buf::PARAMS, ABSORBING_PARAMS, buf::STEP, buf::POS, buf::VEL, buf::STATE64],
            Dispatch::Particles,
        );
        b.at(Stage::AfterKick, pass);
    } else {
        // The second kick runs it when it follows directly (shaders/verlet_kick.wgsl).
        let pass = b.pass(
            "absorbing_boundary",
            "absorbing_boundary",
            &[buf::PARAMS, ABSORBING_PARAMS, buf::STEP, buf::POS, buf::VEL],
            Dispatch::Particles,
        );
        b.after_kick_fusible(pass, &[ABSORBING_PARAMS]);
    }
}

pub fn init(buffer: Buf, sys: &System) -> Option<Vec<u8>> {
    (buffer == ABSORBING_PARAMS).then(|| bytemuck::bytes_of(&params(sys)).to_vec())
}

/// The `absorbing_boundary` effect's [`super::Descriptor`]: a damping layer at the plate's sides and bottom.
pub struct AbsorbingBoundary;

impl super::Descriptor for AbsorbingBoundary {
    fn name(&self) -> &'static str {
        "absorbing_boundary"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn param_keys(&self) -> &'static [&'static str] {
        &["thickness_a", "thickness_diameters", "max_rate", "power"]
    }

    fn read_params(&self, t: &ParamTable<'_>, p: &mut EffectParams) -> Result<(), SceneError> {
        if let Some(x) = t.num("thickness_diameters", &schema::ABSORB_THICKNESS)? {
            t.forbid(
                "thickness_a",
                "give the layer's thickness once: `thickness_a` (lattice spacings) or `thickness_diameters` (ball diameters), not both",
            )?;
            p.absorbing_thickness = AbsorbThickness::Diameters(x);
        }
        if let Some(x) = t.num("thickness_a", &schema::ABSORB_THICKNESS_A)? {
            p.absorbing_thickness = AbsorbThickness::Lattice(x);
        }
        if let Some(x) = t.num("max_rate", &schema::ABSORB_RATE)? {
            p.absorbing_max_rate = x;
        }
        if let Some(x) = t.num("power", &schema::ABSORB_POWER)? {
            p.absorbing_power = x;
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
