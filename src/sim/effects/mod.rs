//! Effects on demand: optional physics and diagnostics, each a self-contained unit (its WGSL
//! stages, its buffers, the stage it runs at and how often) that adds itself to the plan only
//! when the scene names it. An effect nobody named allocates nothing and dispatches nothing.
//!
//! Each unit has a `register` (buffers, passes, stages, read-backs, through
//! [`plan::Builder`]) and, where its buffers start with data, an `init`. Results read back
//! on sample steps are decoded by the unit itself (`ejecta::read`, `damage::read`, ...).
//! This module owns no core buffer; it may read `pos`, `vel` and the probe's `surface_total`
//! and write only what its passes are documented to correct (`fixed_base`: `pos` and `vel` of
//! the held layers; `absorbing_boundary`: `vel` in the layer).

pub mod absorbing;
pub mod adaptive;
pub mod damage;
pub mod displacement;
pub mod ejecta;
pub mod energy;
pub mod fixed_base;
pub mod phases;
pub mod profile;
pub mod temperature;

use crate::scene::Effect;
use crate::sim::plan::Builder;
use crate::sim::setup::System;

/// Effect parameters in reduced units (a, tau), resolved at set-up from the scene's
/// `[effect_params]` and the plate's geometry.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Config {
    /// Bottom layers of the plate held by `fixed_base`.
    pub fixed_layers: u32,
    /// The plate as carved: half width, bottom and top heights, a.
    pub plate_half_width: f64,
    pub plate_bottom: f64,
    pub plate_top: f64,
    /// Nearest-neighbour distance, a.
    pub nn: f64,
    /// Ball diameter, a.
    pub ball_diameter: f64,
    /// Absorbing layer: thickness, a, and the damping rate at the plate's faces, 1/tau.
    pub absorb_thickness: f64,
    pub absorb_rate: f64,
    /// Absorbing layer: the power of its profile (rate s^power).
    pub absorb_power: f64,
    /// A bond is broken beyond `damage_stretch` x its initial length.
    pub damage_stretch: f64,
    /// Crater profile: ring width and outer radius, a.
    pub ring_width: f64,
    pub profile_radius: f64,
    /// Ejecta: height above the surface, a.
    pub ejecta_height: f64,
}

impl Default for Config {
    /// For bare systems: the scene defaults with no plate geometry.
    fn default() -> Self {
        let p = crate::scene::EffectParams::default();
        Self {
            fixed_layers: p.fixed_base_layers,
            plate_half_width: 0.0,
            plate_bottom: 0.0,
            plate_top: 0.0,
            nn: crate::scene::schema::DEFAULT_GAMMA,
            ball_diameter: 0.0,
            absorb_thickness: 0.0,
            absorb_rate: 0.0,
            absorb_power: p.absorbing_power,
            damage_stretch: p.damage_stretch,
            ring_width: p.profile_ring_width_a,
            profile_radius: 0.0,
            ejecta_height: p.ejecta_height_a,
        }
    }
}

/// Adds effect `e` to the plan. `partials` is the number of per-workgroup partial sums of a
/// per-particle reduction.
pub fn register(e: Effect, b: &mut Builder<'_>, partials: u64) {
    match e {
        Effect::AdaptiveStep => adaptive::register(b),
        Effect::Energy => energy::register(b, partials),
        Effect::FixedBase => fixed_base::register(b),
        Effect::AbsorbingBoundary => absorbing::register(b),
        Effect::Displacement => displacement::register(b),
        Effect::Damage => damage::register(b),
        Effect::CraterProfile => profile::register(b),
        Effect::Ejecta => ejecta::register(b, partials),
        Effect::Phases => phases::register(b, partials),
        Effect::Temperature => temperature::register(b, partials),
    }
}

/// The initial contents of an effect's buffer, or `None` to start zeroed.
pub fn initial_data(buffer: &str, sys: &System) -> Option<Vec<u8>> {
    fixed_base::init(buffer, sys)
        .or_else(|| absorbing::init(buffer, sys))
        .or_else(|| displacement::init(buffer, sys))
        .or_else(|| damage::init(buffer, sys))
        .or_else(|| profile::init(buffer, sys))
        .or_else(|| ejecta::init(buffer, sys))
}
