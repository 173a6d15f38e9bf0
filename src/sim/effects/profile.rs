//! `crater_profile`: the crater's radial profile, depth against radius. On request (at the
//! end of a run, and every `every_us` if given) `crater_profile` bins all material by ring
//! around the impact axis (width `ring_width_a`, out to `max_radius_diameters`) and by the
//! depth probe's z bins; for each ring the host finds the floor as the probe does for the
//! axial column (the highest window filled to `fill_fraction` of the intact density with two
//! filled windows under it), measured from the same surface. Depths are signed: negative
//! where material stands above the surface (the rim).

use bytemuck::{Pod, Zeroable};

use crate::scene::{schema, EffectParams, ParamTable};
use crate::sim::depth::{count_between, BELOW, WINDOW};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Op, Stage};
use crate::sim::setup::{ProbeConfig, System};
use crate::SceneError;

/// The name of the on-demand sequence.
pub const DEMAND: &str = "crater_profile";
/// How far above the surface the floor search starts, a (above any rim).
const SEARCH_ABOVE: f64 = 8.0;

/// The uniforms of shaders/crater_profile.wgsl (`ProfileParams`; tests/bindings.rs checks the layout).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct ProfileParams {
    pub inv_ring: f32,
    pub n_rings: u32,
    pub _pad: [u32; 2],
}

pub fn params(sys: &System) -> ProfileParams {
    let c = &sys.effect_config;
    let radius = c.profile_radius.min(c.plate_half_width).max(c.ring_width);
    ProfileParams {
        inv_ring: (1.0 / c.ring_width) as f32,
        n_rings: (radius / c.ring_width).ceil() as u32,
        _pad: [0; 2],
    }
}

pub fn register(b: &mut Builder<'_>) {
    let Some(probe) = b.sys.probe else { return };
    let p = params(b.sys);
    b.buffer("profile_params", 16, BufferKind::Uniform, None);
    b.buffer("profile_hist", 4 * p.n_rings as u64 * probe.n_hist as u64, BufferKind::Storage, None);
    let pass = b.pass(
        "crater_profile",
        "crater_profile",
        &["params", "profile_params", "pos", "profile_hist"],
        Dispatch::Particles,
    );
    b.at(Stage::OnDemand(DEMAND), Op::Clear("profile_hist"));
    b.at(Stage::OnDemand(DEMAND), pass);
    b.read_on_demand(DEMAND, "profile_hist");
}

pub fn init(buffer: &str, sys: &System) -> Option<Vec<u8>> {
    (buffer == "profile_params").then(|| bytemuck::bytes_of(&params(sys)).to_vec())
}

/// One ring of the profile, a.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfilePoint {
    /// Ring centre radius, a.
    pub radius: f64,
    /// Floor depth below the surface, a (negative above it; NaN where the ring holds no
    /// filled material at all).
    pub depth: f64,
}

/// The floor height of one ring's histogram, a: as `depth::floor_depth`, for a ring of
/// `area` a^2, searching down from `SEARCH_ABOVE` over the surface at `surface_z`. Above
/// the surface a floor (the rim) must stand on filled windows all the way down to the
/// surface, so the incoming ball above a gap is not taken for the rim.
pub fn ring_floor(cfg: &ProbeConfig, hist: &[u32], area: f64, surface_z: f64) -> Option<f64> {
    let need = cfg.fill_fraction * cfg.lattice_density * area * WINDOW;
    let count = |centre: f64| count_between(cfg, hist, centre - 0.5 * WINDOW, centre + 0.5 * WINDOW);
    let bottom = cfg.hist_z0 + 0.5 * WINDOW * (1 + 2 * BELOW) as f64;
    let mut centre = surface_z + SEARCH_ABOVE;
    let mut above: Option<f64> = None;
    while centre >= bottom {
        let n = count(centre);
        let attached = || {
            let steps = ((centre - surface_z) / cfg.hist_dz).ceil().max(0.0) as usize;
            (1..=steps).all(|k| count(centre - k as f64 * cfg.hist_dz) >= need)
        };
        if n >= need && (1..=BELOW).all(|k| count(centre - k as f64 * WINDOW) >= need) && attached() {
            return Some(match above {
                Some(n_up) if n_up < need && n > n_up => centre + cfg.hist_dz * (n - need) / (n - n_up),
                _ => centre,
            });
        }
        above = Some(n);
        centre -= cfg.hist_dz;
    }
    None
}

/// The profile measured from the intact plate's: each ring's depth minus its depth in
/// `baseline` (the profile at set-up). The floor rule places an intact surface up to half a
/// window (0.75 a) above the top layer, by an amount that depends on how the ring cuts the
/// lattice; subtracting the ring's own intact value removes that bias.
pub fn relative(points: &[ProfilePoint], baseline: &[ProfilePoint]) -> Vec<ProfilePoint> {
    points
        .iter()
        .zip(baseline)
        .map(|(p, b)| ProfilePoint {
            radius: p.radius,
            depth: p.depth - if b.depth.is_finite() { b.depth } else { 0.0 },
        })
        .collect()
}

/// Decodes `profile_hist` into the profile, with the surface at `surface_z` (a).
pub fn read(sys: &System, hist: &[u32], surface_z: f64) -> Vec<ProfilePoint> {
    let (Some(cfg), p) = (sys.probe, params(sys)) else { return Vec::new() };
    let n_hist = cfg.n_hist as usize;
    let w = 1.0 / p.inv_ring as f64;
    (0..p.n_rings as usize)
        .filter_map(|k| {
            let ring = hist.get(k * n_hist..(k + 1) * n_hist)?;
            let area = std::f64::consts::PI * w * w * ((k + 1).pow(2) - k.pow(2)) as f64;
            let depth = ring_floor(&cfg, ring, area, surface_z).map(|z| surface_z - z).unwrap_or(f64::NAN);
            Some(ProfilePoint { radius: (k as f64 + 0.5) * w, depth })
        })
        .collect()
}

/// The `crater_profile` effect's [`super::Descriptor`]: the crater's depth against radius.
pub struct CraterProfile;

impl super::Descriptor for CraterProfile {
    fn name(&self) -> &'static str {
        "crater_profile"
    }
    fn param_keys(&self) -> &'static [&'static str] {
        &["ring_width_a", "max_radius_diameters", "every_us"]
    }

    fn read_params(&self, t: &ParamTable<'_>, p: &mut EffectParams) -> Result<(), SceneError> {
        if let Some(x) = t.num("ring_width_a", &schema::RING_WIDTH_A)? {
            p.profile_ring_width_a = x;
        }
        if let Some(x) = t.num("max_radius_diameters", &schema::PROFILE_RADIUS)? {
            p.profile_max_radius_diameters = x;
        }
        p.profile_every_us = t.num("every_us", &schema::EVERY_US)?;
        Ok(())
    }

    fn register(&self, b: &mut Builder<'_>, _partials: u64) {
        register(b)
    }

    fn init(&self, buffer: &str, sys: &System) -> Option<Vec<u8>> {
        init(buffer, sys)
    }
}
