//! `damage`: broken nearest-neighbour bonds. At set-up each particle records its initial
//! nearest neighbours in its own body (up to 12, FCC; `damage_bonds`, 48 B/particle). Every
//! step `damage_bonds` marks, in a per-particle bit mask (`damage_mask`, 4 B/particle; the
//! renderer can read it), the bonds now longer than `stretch` x their initial length; a
//! broken bond stays broken. On sample steps `damage_zone` counts damaged particles and
//! broken bonds and bins the damaged plate particles by depth near the axis and by radius
//! near the surface, from which the host takes the damaged zone's depth and radius.

use bytemuck::{Pod, Zeroable};
use glam::DVec3;

use super::{Observed, Recorder};
use crate::error::Result;
use crate::record::{DamageSample, DepthSample, RunOutcome, Summary};
use crate::scene::{schema, EffectParams, ParamTable, Scene};
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::params::flags;
use crate::sim::plan::{BufferKind, Builder, Dispatch, Drawn, Op, Stage};
use crate::sim::setup::{Setup, System};
use crate::units::Units;
use crate::SceneError;

/// Its buffers.
pub const DAMAGE_PARAMS: Buf = Buf::named("damage_params");
pub const DAMAGE_BONDS: Buf = Buf::named("damage_bonds");
pub const DAMAGE_MASK: Buf = Buf::named("damage_mask");
pub const DAMAGE_HIST: Buf = Buf::named("damage_hist");

/// Its WGSL stages (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[
    ("damage_bonds", include_str!("../../../shaders/damage_bonds.wgsl")),
    ("damage_zone", include_str!("../../../shaders/damage_zone.wgsl")),
];

/// Bond slots per particle (the FCC coordination number).
pub const BONDS: usize = 12;
/// Bin width of the damaged-zone histograms, a.
pub const ZONE_BIN: f64 = 0.5;
/// Empty bins allowed inside the damaged zone before it is taken to end (1 a).
pub const ZONE_GAP: usize = 2;

/// The uniforms of shaders/damage_bonds.wgsl and shaders/damage_zone.wgsl (`DamageParams`; tests/bindings.rs checks the layout).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct DamageParams {
    pub max_len2: f32,
    pub n_depth: u32,
    pub n_radial: u32,
    pub inv_bin: f32,
    /// Damaged plate particles within this squared radius of the axis are binned by depth.
    pub axis_r2: f32,
    /// Damaged plate particles shallower than this (a) are binned by radius.
    pub zone_depth: f32,
    pub _pad: [u32; 2],
}

pub fn params(sys: &System) -> DamageParams {
    let c = &sys.effect_config;
    let len = c.damage_stretch * c.nn;
    let (z0, z1) = sys.grid.z_range();
    let radial = (c.plate_half_width.max(1.0) * std::f64::consts::SQRT_2 / ZONE_BIN).ceil() as u32 + 1;
    DamageParams {
        max_len2: (len * len) as f32,
        n_depth: ((z1 - z0) / ZONE_BIN).ceil() as u32 + 1,
        n_radial: radial,
        inv_bin: (1.0 / ZONE_BIN) as f32,
        axis_r2: (0.25 * c.ball_diameter).max(1.0).powi(2) as f32,
        zone_depth: (0.5 * c.ball_diameter).max(2.0) as f32,
        _pad: [0; 2],
    }
}

/// Initial nearest-neighbour bonds (within 1.1 nn, same body), `BONDS` slots per particle,
/// lowest index first, padded with u32::MAX.
pub fn bonds(sys: &System) -> Vec<u32> {
    let nn = sys.effect_config.nn;
    let reach = 1.1 * nn;
    let cell = reach;
    let n = sys.n();
    let key = |p: DVec3| ((p / cell).floor().as_ivec3()).to_array();
    let mut grid: std::collections::HashMap<[i32; 3], Vec<u32>> = std::collections::HashMap::new();
    let pts: Vec<DVec3> = sys.pos.iter().map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).collect();
    for (i, p) in pts.iter().enumerate() {
        grid.entry(key(*p)).or_default().push(i as u32);
    }
    let ball = |i: usize| (sys.pos[i][3] as u32 & flags::BALL) != 0;
    let mut out = vec![u32::MAX; BONDS * n];
    for i in 0..n {
        let k = key(pts[i]);
        let mut found: Vec<u32> = Vec::with_capacity(BONDS);
        for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = grid.get(&[k[0] + dx, k[1] + dy, k[2] + dz]) {
                        for &j in list {
                            let j_us = j as usize;
                            if j_us != i && ball(j_us) == ball(i) && (pts[j_us] - pts[i]).length() < reach {
                                found.push(j);
                            }
                        }
                    }
                }
            }
        }
        found.sort_unstable();
        for (s, j) in found.into_iter().take(BONDS).enumerate() {
            out[BONDS * i + s] = j;
        }
    }
    out
}

pub fn register(b: &mut Builder<'_>) {
    let n = b.sys.n() as u64;
    let p = params(b.sys);
    b.buffer(DAMAGE_PARAMS, 32, BufferKind::Uniform, None);
    b.buffer(DAMAGE_BONDS, 4 * BONDS as u64 * n, BufferKind::Storage, Some(4 * BONDS as u64));
    b.buffer(DAMAGE_MASK, 4 * n, BufferKind::Storage, Some(4));
    b.render_input(DAMAGE_MASK, Drawn::DamageMask);
    let has_probe = b.has_buffer(buf::SURFACE_TOTAL);
    let bonds = b.pass(
        "damage_bonds",
        "damage_bonds",
        &[buf::PARAMS, DAMAGE_PARAMS, buf::POS, DAMAGE_BONDS, DAMAGE_MASK],
        Dispatch::Particles,
    );
    b.at(Stage::AfterKick, bonds);
    if has_probe {
        b.buffer(DAMAGE_HIST, 4 * (2 + p.n_depth + p.n_radial) as u64, BufferKind::Storage, None);
        let zone = b.pass(
            "damage_zone",
            "damage_zone",
            &[buf::PARAMS, DAMAGE_PARAMS, buf::POS, DAMAGE_MASK, buf::SURFACE_TOTAL, DAMAGE_HIST],
            Dispatch::Particles,
        );
        b.at(Stage::Sample, Op::Clear(DAMAGE_HIST));
        b.at(Stage::Sample, zone);
        b.read_on_sample(DAMAGE_HIST);
    }
}

pub fn init(buffer: Buf, sys: &System) -> Option<Vec<u8>> {
    match buffer {
        DAMAGE_PARAMS => Some(bytemuck::bytes_of(&params(sys)).to_vec()),
        DAMAGE_BONDS => Some(bytemuck::cast_slice(&bonds(sys)).to_vec()),
        _ => None,
    }
}

/// One sample's damage, reduced units.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct DamageReading {
    /// Particles with at least one broken bond.
    pub damaged: u32,
    /// Broken bonds (each counted once).
    pub broken_bonds: u32,
    /// The damaged zone's depth below the surface near the axis, and its radius near the
    /// surface, a (0 without damage).
    pub zone_depth: f64,
    pub zone_radius: f64,
}

/// The far end of the run of non-empty bins that starts at the first non-empty one (gaps of
/// up to `ZONE_GAP` bins allowed), a.
fn zone_extent(bins: &[u32]) -> f64 {
    let Some(first) = bins.iter().position(|&c| c > 0) else { return 0.0 };
    let mut last = first;
    let mut gap = 0;
    for (k, &c) in bins.iter().enumerate().skip(first + 1) {
        if c > 0 {
            last = k;
            gap = 0;
        } else {
            gap += 1;
            if gap > ZONE_GAP {
                break;
            }
        }
    }
    (last + 1) as f64 * ZONE_BIN
}

/// Decodes `damage_hist` (see shaders/damage_zone.wgsl).
pub fn read(sys: &System, hist: &[u32]) -> DamageReading {
    decode(&params(sys), hist)
}

/// [`read`] with the system's [`params`] taken once.
fn decode(p: &DamageParams, hist: &[u32]) -> DamageReading {
    let (nd, nr) = (p.n_depth as usize, p.n_radial as usize);
    if hist.len() < 2 + nd + nr {
        return DamageReading::default();
    }
    DamageReading {
        damaged: hist[0],
        broken_bonds: hist[1] / 2,
        zone_depth: zone_extent(&hist[2..2 + nd]),
        zone_radius: zone_extent(&hist[2 + nd..2 + nd + nr]),
    }
}

/// The `damage` effect's [`super::Descriptor`]: broken nearest-neighbour bonds.
pub struct Damage;

impl super::Descriptor for Damage {
    fn name(&self) -> &'static str {
        "damage"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn param_keys(&self) -> &'static [&'static str] {
        &["stretch"]
    }

    fn read_params(&self, t: &ParamTable<'_>, p: &mut EffectParams) -> Result<(), SceneError> {
        if let Some(x) = t.num("stretch", &schema::DAMAGE_STRETCH)? {
            p.damage_stretch = x;
        }
        Ok(())
    }

    fn register(&self, b: &mut Builder<'_>, _partials: u64) {
        register(b)
    }

    fn init(&self, buffer: Buf, sys: &System) -> Option<Vec<u8>> {
        init(buffer, sys)
    }

    fn dump_columns(&self) -> Option<super::DumpColumns> {
        Some(super::DumpColumns {
            buffer: DAMAGE_MASK,
            stride: 4,
            lammps: " broken_bonds",
            xyz: ":broken_bonds:I:1",
            chars: 3.0,
            write: dump_broken_bonds,
        })
    }

    fn summary_rows(&self, s: &Summary) -> Vec<(&'static str, String)> {
        let Some(d) = &s.damage else { return Vec::new() };
        vec![(
            "damage",
            format!(
                "{} particles, {} broken bonds; zone {:.3} mm deep, {:.3} mm radius",
                d.damaged_particles, d.broken_bonds, d.zone_depth_mm, d.zone_radius_mm
            ),
        )]
    }

    fn recorder(&self, _scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        Some(Box::new(DamageRecorder { units: setup.units, params: params(&setup.system) }))
    }
}

/// Decodes each sample's `damage_hist` into physical units; writes `damage.csv`.
struct DamageRecorder {
    units: Units,
    params: DamageParams,
}

impl Recorder for DamageRecorder {
    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> Result<()> {
        let s = at.sample;
        let units = &self.units;
        ds.damage = s.effect_read(DAMAGE_HIST).map(|b| {
            let r = decode(&self.params, &bytemuck::pod_collect_to_vec::<u8, u32>(b));
            DamageSample {
                damaged_particles: r.damaged,
                broken_bonds: r.broken_bonds,
                zone_depth_mm: units.length_mm(r.zone_depth),
                zone_radius_mm: units.length_mm(r.zone_radius),
            }
        });
        Ok(())
    }

    fn summarise(&self, last: &DepthSample, summary: &mut Summary) {
        summary.damage = last.damage;
    }

    fn files(&self, out: &RunOutcome) -> Vec<(&'static str, String)> {
        csv(out).map(|t| ("damage.csv", t)).into_iter().collect()
    }
}

/// `damage.csv`: one row per sample.
fn csv(out: &RunOutcome) -> Option<String> {
    out.samples.first()?.damage?;
    let mut s = String::from("time_us,damaged_particles,broken_bonds,zone_depth_mm,zone_radius_mm\n");
    for d in &out.samples {
        let g = d.damage.unwrap_or_default();
        s += &format!(
            "{:.6},{},{},{:.6},{:.6}\n",
            d.time_us, g.damaged_particles, g.broken_bonds, g.zone_depth_mm, g.zone_radius_mm
        );
    }
    Some(s)
}

/// A particle's count of broken bonds in a dump frame: the bits set in its mask.
fn dump_broken_bonds(_pos: &[f32; 4], bytes: &[u8], _length: f64, out: &mut String) {
    use std::fmt::Write as _;
    let mask: u32 = bytemuck::pod_read_unaligned(&bytes[..4]);
    let _ = write!(out, " {}", mask.count_ones());
}
