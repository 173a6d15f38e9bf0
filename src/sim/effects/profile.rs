//! `crater_profile`: the crater's radial profile, depth against radius. On request (at the
//! end of a run, and every `every_us` if given) `crater_profile` bins all material by ring
//! around the impact axis (width `ring_width_a`, out to `max_radius_diameters`) and by the
//! depth probe's z bins; for each ring the host finds the floor as the probe does for the
//! axial column (the highest window filled to `fill_fraction` of the intact density with two
//! filled windows under it), measured from the same surface. Depths are signed: negative
//! where material stands above the surface (the rim).

use bytemuck::{Pod, Zeroable};

use super::{carry, Observed, Recorder, State, States};
use crate::error::Result;
use crate::record::{DepthSample, RunOutcome, Summary};
use crate::scene::{schema, EffectParams, ParamTable, Scene};
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::depth::{count_between, BELOW, WINDOW};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Op, Stage};
use crate::sim::setup::{ProbeConfig, Setup, System};
use crate::sim::Simulation;
use crate::units::Units;
use crate::SceneError;

/// Its buffers.
pub const PROFILE_HIST: Buf = Buf::named("profile_hist");
pub const PROFILE_PARAMS: Buf = Buf::named("profile_params");

/// Its WGSL stage (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[("crater_profile", include_str!("../../../shaders/crater_profile.wgsl"))];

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
    b.buffer(PROFILE_PARAMS, 16, BufferKind::Uniform, None);
    b.buffer(PROFILE_HIST, 4 * p.n_rings as u64 * probe.n_hist as u64, BufferKind::Storage, None);
    let pass = b.pass(
        "crater_profile",
        "crater_profile",
        &[buf::PARAMS, PROFILE_PARAMS, buf::POS, PROFILE_HIST],
        Dispatch::Particles,
    );
    b.at(Stage::OnDemand(DEMAND), Op::Clear(PROFILE_HIST));
    b.at(Stage::OnDemand(DEMAND), pass);
    b.read_on_demand(DEMAND, PROFILE_HIST);
}

pub fn init(buffer: Buf, sys: &System) -> Option<Vec<u8>> {
    (buffer == PROFILE_PARAMS).then(|| bytemuck::bytes_of(&params(sys)).to_vec())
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
    let Some(cfg) = sys.probe else { return Vec::new() };
    decode(&cfg, &params(sys), hist, surface_z)
}

/// [`read`] with the probe and the [`params`] taken once.
fn decode(cfg: &ProbeConfig, p: &ProfileParams, hist: &[u32], surface_z: f64) -> Vec<ProfilePoint> {
    let n_hist = cfg.n_hist as usize;
    let w = 1.0 / p.inv_ring as f64;
    (0..p.n_rings as usize)
        .filter_map(|k| {
            let ring = hist.get(k * n_hist..(k + 1) * n_hist)?;
            let area = std::f64::consts::PI * w * w * ((k + 1).pow(2) - k.pow(2)) as f64;
            let depth = ring_floor(cfg, ring, area, surface_z).map(|z| surface_z - z).unwrap_or(f64::NAN);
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

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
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

    fn init(&self, buffer: Buf, sys: &System) -> Option<Vec<u8>> {
        init(buffer, sys)
    }

    fn recorder(&self, scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        let units = setup.units;
        let every = scene.effect_params.profile_every_us.map(|us| units.from_us(us));
        Some(Box::new(ProfileRecorder {
            units,
            probe: setup.system.probe?,
            params: params(&setup.system),
            every,
            next: every.unwrap_or(f64::INFINITY),
            base: Vec::new(),
            profiles: Vec::new(),
        }))
    }

    fn idle_state(&self) -> State {
        state(&[], &[], None).unwrap_or_default()
    }

    fn summary_rows(&self, s: &Summary) -> Vec<(&'static str, String)> {
        vec![("crater radius", s.crater_radius_mm.map(|r| format!("{r:.3} mm")).unwrap_or_else(|| "not found".into()))]
    }
}

/// One crater profile: depth against radius at one time.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ProfileSnapshot {
    pub time_us: f64,
    /// (ring centre radius, depth below the surface), mm; depth negative above the surface,
    /// NaN where the ring holds no filled material.
    pub points: Vec<(f64, f64)>,
}

impl ProfileSnapshot {
    /// The crater's radius: where the profile first comes up to the surface (depth 0),
    /// interpolated between rings, mm; `None` if it never does within the profile.
    pub fn crater_radius_mm(&self) -> Option<f64> {
        let p = &self.points;
        let first = p.iter().position(|q| q.1.is_finite())?;
        if p[first].1 <= 0.0 {
            return None; // no crater at the axis
        }
        for w in p[first..].windows(2) {
            let ((r0, h0), (r1, h1)) = (w[0], w[1]);
            if h0.is_finite() && h1.is_finite() && h0 > 0.0 && h1 <= 0.0 {
                return Some(r0 + (r1 - r0) * h0 / (h0 - h1));
            }
        }
        None
    }
}

/// The recorder's host state: the profiles so far, the intact plate's, and the next
/// profile's time (tau; `None`: no more).
fn state(profiles: &[ProfileSnapshot], base: &[ProfilePoint], next: Option<f64>) -> Option<State> {
    Some(vec![
        carry::<Vec<ProfileSnapshot>>("profiles", profiles)?,
        carry::<Vec<ProfilePoint>>("profile_base", base)?,
        carry::<Option<f64>>("next_profile", &next)?,
    ])
}

/// Takes the intact plate's profile at the first sample, a profile every `every` (tau) and
/// one at the end; writes `crater_profile.csv` and the summary's `crater_radius_mm`.
struct ProfileRecorder {
    units: Units,
    probe: ProbeConfig,
    params: ProfileParams,
    every: Option<f64>,
    /// The next profile's time, tau (infinite: no more).
    next: f64,
    /// The intact plate's profile, the zero of every later one.
    base: Vec<ProfilePoint>,
    profiles: Vec<ProfileSnapshot>,
}

impl ProfileRecorder {
    /// The profile of the simulation's state as measured (not yet relative to the intact
    /// plate's), with the surface at `surface_z` (a); `None` without the on-demand sequence.
    fn raw(&self, sim: &mut Simulation, surface_z: f64) -> Result<Option<Vec<ProfilePoint>>> {
        let Some(reads) = sim.on_demand(DEMAND)? else { return Ok(None) };
        let hist: Vec<u32> = reads.first().map(|(_, b)| bytemuck::pod_collect_to_vec(b)).unwrap_or_default();
        Ok(Some(decode(&self.probe, &self.params, &hist, surface_z)))
    }

    /// The profile of the simulation's state, relative to the intact plate's, physical units.
    fn take(&self, sim: &mut Simulation, surface_z: f64) -> Result<Option<ProfileSnapshot>> {
        let Some(raw) = self.raw(sim, surface_z)? else { return Ok(None) };
        let units = &self.units;
        let points =
            relative(&raw, &self.base).iter().map(|q| (units.length_mm(q.radius), units.length_mm(q.depth))).collect();
        Ok(Some(ProfileSnapshot { time_us: units.time_us(sim.time()), points }))
    }

    /// `crater_profile.csv`: one row per ring and profile time, depth positive below the
    /// surface; `h_over_d` and `r_over_d` over the ball diameter `d` (mm).
    fn csv(&self, d: f64) -> Option<String> {
        if self.profiles.is_empty() {
            return None;
        }
        let mut s = String::from("time_us,radius_mm,depth_mm,r_over_d,h_over_d\n");
        for p in &self.profiles {
            for &(r, h) in &p.points {
                s += &format!("{:.6},{:.6},{:.6},{:.6},{:.6}\n", p.time_us, r, h, r / d, h / d);
            }
        }
        Some(s)
    }
}

impl Recorder for ProfileRecorder {
    fn observe(&mut self, at: &mut Observed<'_>, _ds: &mut DepthSample) -> Result<()> {
        let surface_z = at.depths.surface_z;
        if at.first {
            self.base = self.raw(at.sim, surface_z)?.unwrap_or_default();
        }
        if at.sample.time >= self.next {
            if let Some(p) = self.take(at.sim, surface_z)? {
                self.profiles.push(p);
            }
            self.next += self.every.unwrap_or(f64::INFINITY);
        }
        Ok(())
    }

    /// The final profile, at the last sample's state (unless one was just taken there).
    fn finish(&mut self, sim: &mut Simulation, last: &DepthSample) -> Result<()> {
        if self.profiles.last().is_none_or(|p| (p.time_us - last.time_us).abs() > 1e-9) {
            if let Some(p) = self.take(sim, self.units.from_mm(last.surface_z_mm))? {
                self.profiles.push(p);
            }
        }
        Ok(())
    }

    fn state(&self) -> Option<State> {
        state(&self.profiles, &self.base, self.next.is_finite().then_some(self.next))
    }

    fn set_state(&mut self, states: &States) -> Result<()> {
        self.profiles = states.get("profiles")?;
        self.base = states.get("profile_base")?;
        self.next = states.get::<Option<f64>>("next_profile")?.unwrap_or(f64::INFINITY);
        Ok(())
    }

    fn summarise(&self, _last: &DepthSample, summary: &mut Summary) {
        summary.crater_radius_mm = self.profiles.last().and_then(|p| p.crater_radius_mm());
    }

    fn files(&self, out: &RunOutcome) -> Vec<(&'static str, String)> {
        self.csv(out.summary.ball_diameter_mm).map(|t| ("crater_profile.csv", t)).into_iter().collect()
    }
}
