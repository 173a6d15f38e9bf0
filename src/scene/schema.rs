//! The scene file's schema in one place: the keys each table allows, every default and every
//! allowed range. `validate/` reads these; the docs on the public types in `mod.rs` repeat
//! them for readers.

use std::fmt;

/// Default binding parameter kappa = E / (H V_s / N): the bond energy in units of the target's
/// hardness times the volume per particle. Calibrated by `crater calibrate scenes/quick.toml
/// --metal copper --at-b 15 --tolerance 0.05 --kappa-start 0.03 --set run.replicas=8` (file:
/// `assets/calibration/quick.json`: h/d 0.836 ± 0.016 over 8 replicas, all settled, against the
/// stand-in 0.8385) at the quick scene's resolution (300 requested ball particles) with its
/// absorbing layer: it belongs to that resolution.
pub const DEFAULT_KAPPA: f64 = 0.03;

/// The resolution (requested ball particles) [`DEFAULT_KAPPA`] was calibrated at.
pub const DEFAULT_KAPPA_PARTICLES: u32 = 300;

/// How far a scene's requested ball particles may lie from [`DEFAULT_KAPPA_PARTICLES`] (as a
/// ratio either way) before loading it with the default κ warns that κ belongs to another
/// resolution: h/d at a fixed κ grows with the resolution (docs/campaign.md).
pub const DEFAULT_KAPPA_RESOLUTION_RATIO: f64 = 1.25;

/// The default start gap beyond the cutoff, a: the ball starts just out of range of the plate.
pub const DEFAULT_GAP_BEYOND_CUTOFF: f64 = 0.1;

/// Fewest ball particles: a centre particle and its 12 FCC neighbours (one full shell).
pub const MIN_PARTICLES: u64 = 13;

// ---- defaults ---------------------------------------------------------------------------------

pub const DEFAULT_DIAMETER_MM: f64 = 9.4;
pub const DEFAULT_WIDTH_DIAMETERS: f64 = 4.0;
pub const DEFAULT_THICKNESS_DIAMETERS: f64 = 2.0;
pub const DEFAULT_CUTOFF: f64 = 2.1;
pub const DEFAULT_GAMMA: f64 = 0.98;
pub const DEFAULT_BETA: f64 = 1.0;
pub const DEFAULT_STEP_FRACTION: f64 = 0.02;
pub const DEFAULT_MAX_DISPLACEMENT: f64 = 0.02;
pub const DEFAULT_MAX_STEP_FRACTION: f64 = 0.05;
/// Neighbour-list skin, a (LAMMPS's `neighbor 0.3 bin` in lattice units).
pub const DEFAULT_SKIN: f64 = 0.3;
pub const DEFAULT_SETTLE_TOLERANCE: f64 = 0.02;
pub const DEFAULT_MAX_STEPS: u64 = 200_000;
pub const DEFAULT_REPLICAS: u32 = 1;
/// The seed of the replicas' impact points when `run.replicas > 1` and no `run.seed` is given.
pub const DEFAULT_SEED: u64 = 1;
pub const DEFAULT_SAMPLE_EVERY: u64 = 50;
pub const DEFAULT_COLUMN_RADIUS: f64 = 3.0;
pub const DEFAULT_FILL_FRACTION: f64 = 0.5;
pub const DEFAULT_FRONT_QUANTILE: f64 = 0.01;
/// Default `measure.map_edge_a`, a: deeper than the floor rule's flicker on an intact surface.
pub const DEFAULT_MAP_EDGE_A: f64 = 1.0;

// ---- allowed keys per table -------------------------------------------------------------------

pub(crate) const ROOT_KEYS: &[&str] = &[
    "name",
    "description",
    "effects",
    "effect_params",
    "projectile",
    "target",
    "model",
    "integrator",
    "run",
    "measure",
    "output",
    "render",
    "metals",
];
pub(crate) const PROJECTILE_KEYS: &[&str] =
    &["metal", "diameter_mm", "particles", "speed_m_s", "gap_a", "shape", "length_diameters", "angle_deg"];
/// `projectile.shape`.
pub(crate) const SHAPES: &[&str] = &["sphere", "cylinder"];
pub(crate) const TARGET_KEYS: &[&str] =
    &["metal", "width_mm", "width_diameters", "thickness_mm", "thickness_diameters"];
pub(crate) const MODEL_KEYS: &[&str] = &["cutoff", "gamma", "beta", "kappa", "energy_j", "potential", "mixing"];
pub(crate) const INTEGRATOR_KEYS: &[&str] =
    &["kind", "step_fraction", "max_displacement", "max_step_fraction", "precision", "skin"];
pub(crate) const RUN_KEYS: &[&str] =
    &["stop", "end_us", "settle_tolerance", "settle_window_us", "max_steps", "replicas", "seed"];
pub(crate) const MEASURE_KEYS: &[&str] =
    &["sample_every", "column_radius", "fill_fraction", "front_quantile", "depth_probe", "map_edge_a"];
/// `measure.depth_probe`.
pub(crate) const DEPTH_PROBES: &[&str] = &["axis", "map"];
pub(crate) const OUTPUT_KEYS: &[&str] = &["dir"];
pub(crate) const RENDER_KEYS: &[&str] = &[
    "camera",
    "color",
    "range",
    "every_us",
    "size",
    "samples",
    "cut",
    "cut_normal",
    "cut_offset_mm",
    "camera_eye_mm",
    "camera_target_mm",
    "fov_deg",
];
pub(crate) const METAL_KEYS: &[&str] = &["density_kg_m3", "hardness_kgf_mm2", "hardness_pa"];

// ---- enumerated values ------------------------------------------------------------------------

pub(crate) const INTEGRATOR_KINDS: &[&str] = &["fixed", "adaptive"];
pub(crate) const STOP_RULES: &[&str] = &["settled", "end_time"];
pub(crate) const POTENTIALS: &[&str] = &["truncated", "shifted"];
/// `model.mixing`: the cross interaction of two metals (docs/model.md, "Two metals").
pub(crate) const MIXINGS: &[&str] = &["geometric", "arithmetic", "harmonic"];
pub(crate) const PRECISIONS: &[&str] = &["f32", "f64"];
pub(crate) const CAMERAS: &[&str] = &["section", "oblique", "top"];
pub(crate) const COLOR_MODES: &[&str] = &["body", "speed", "kinetic", "displacement", "damage"];

// ---- ranges -----------------------------------------------------------------------------------

/// One end of an allowed interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// The end value itself is excluded.
    Open(f64),
    /// The end value itself is allowed.
    Closed(f64),
    /// No limit on this side.
    None,
}

/// An allowed interval of numbers, with its unit for messages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: Bound,
    pub hi: Bound,
    pub unit: &'static str,
}

impl Range {
    /// The interval from `lo` to `hi`, its values in `unit` (for messages).
    pub const fn new(lo: Bound, hi: Bound, unit: &'static str) -> Range {
        Range { lo, hi, unit }
    }

    /// Whether `x` lies in the interval (NaN never does).
    pub fn contains(&self, x: f64) -> bool {
        let lo_ok = match self.lo {
            Bound::Open(l) => x > l,
            Bound::Closed(l) => x >= l,
            Bound::None => !x.is_nan(),
        };
        let hi_ok = match self.hi {
            Bound::Open(h) => x < h,
            Bound::Closed(h) => x <= h,
            Bound::None => !x.is_nan(),
        };
        lo_ok && hi_ok
    }

    /// "in (0, 20000] m/s" for intervals, "> 0 J" for half-lines: reads after "a number".
    pub fn phrase(&self) -> String {
        match (self.lo, self.hi) {
            (Bound::None, _) | (_, Bound::None) => self.to_string(),
            _ => format!("in {self}"),
        }
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.lo, self.hi) {
            (Bound::None, Bound::None) => write!(f, "any finite number")?,
            (lo, Bound::None) => match lo {
                Bound::Open(l) => write!(f, "> {}", fmt_num(l))?,
                Bound::Closed(l) => write!(f, ">= {}", fmt_num(l))?,
                Bound::None => {}
            },
            (Bound::None, hi) => match hi {
                Bound::Open(h) => write!(f, "< {}", fmt_num(h))?,
                Bound::Closed(h) => write!(f, "<= {}", fmt_num(h))?,
                Bound::None => {}
            },
            (lo, hi) => {
                match lo {
                    Bound::Open(l) => write!(f, "({}, ", fmt_num(l))?,
                    Bound::Closed(l) => write!(f, "[{}, ", fmt_num(l))?,
                    Bound::None => {}
                }
                match hi {
                    Bound::Open(h) => write!(f, "{})", fmt_num(h))?,
                    Bound::Closed(h) => write!(f, "{}]", fmt_num(h))?,
                    Bound::None => {}
                }
            }
        }
        if !self.unit.is_empty() {
            write!(f, " {}", self.unit)?;
        }
        Ok(())
    }
}

/// A number as a person would write it: `1046`, `0.02`, `1e9`, `2.5e-5`.
pub(crate) fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        return "nan".to_string();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf".to_string() } else { "-inf".to_string() };
    }
    // Round to 12 significant digits so that 1.5 * 9.4 prints as 14.1, not 14.100000000000001.
    let x: f64 = format!("{x:.11e}").parse().unwrap_or(x);
    let a = x.abs();
    if x.fract() == 0.0 && a < 1e6 {
        format!("{}", x as i64)
    } else if a >= 1e6 || (a != 0.0 && a < 1e-4) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

use Bound::{Closed, Open};

pub(crate) const DIAMETER_MM: Range = Range::new(Open(0.0), Closed(1000.0), "mm");
pub(crate) const PARTICLES: Range = Range::new(Closed(13.0), Closed(50_000_000.0), "particles");
pub(crate) const GAP_A: Range = Range::new(Closed(-50.0), Closed(50.0), "a (lattice spacings)");
/// A cylinder's length over its diameter (`projectile.length_diameters`): from a disc to a
/// long rod.
pub(crate) const LENGTH_DIAMETERS: Range = Range::new(Closed(0.5), Closed(10.0), "ball diameters");
/// The angle of incidence from the plate's normal (`projectile.angle_deg`): normal to grazing
/// short of the point where the path runs along the surface.
pub(crate) const ANGLE_DEG: Range = Range::new(Closed(0.0), Closed(80.0), "degrees from the normal");
/// The depth below which a floor-map column counts as inside the crater
/// (`measure.map_edge_a`).
pub(crate) const MAP_EDGE_A: Range = Range::new(Closed(0.2), Closed(10.0), "a (lattice spacings)");
pub(crate) const SPEED_M_S: Range = Range::new(Open(0.0), Closed(20_000.0), "m/s");
pub(crate) const PLATE_MM: Range = Range::new(Open(0.0), Closed(1e6), "mm");
pub(crate) const PLATE_DIAMETERS: Range = Range::new(Open(0.0), Closed(1000.0), "ball diameters");
pub(crate) const CUTOFF: Range = Range::new(Closed(1.2), Closed(4.0), "a (lattice spacings)");
pub(crate) const GAMMA: Range = Range::new(Open(0.8), Closed(1.0), "");
pub(crate) const BETA: Range = Range::new(Open(0.5), Closed(1.5), "");
pub(crate) const KAPPA: Range = Range::new(Open(0.0), Closed(100.0), "");
pub(crate) const ENERGY_J: Range = Range::new(Open(0.0), Bound::None, "J");
pub(crate) const STEP_FRACTION: Range = Range::new(Open(0.0), Closed(0.5), "of the period T0");
pub(crate) const MAX_DISPLACEMENT: Range = Range::new(Open(0.0), Closed(0.5), "a (lattice spacings)");
pub(crate) const MAX_STEP_FRACTION: Range = Range::new(Open(0.0), Closed(0.5), "of the period T0");
pub(crate) const SKIN: Range = Range::new(Closed(0.0), Closed(1.0), "a (lattice spacings; 0 = no neighbour list)");
pub(crate) const END_US: Range = Range::new(Open(0.0), Closed(1e6), "µs");
pub(crate) const SETTLE_TOLERANCE: Range = Range::new(Open(0.0), Closed(0.5), "(relative)");
pub(crate) const SETTLE_WINDOW_US: Range = Range::new(Open(0.0), Closed(1e6), "µs");
pub(crate) const MAX_STEPS: Range = Range::new(Closed(1.0), Closed(1e9), "steps");
pub(crate) const REPLICAS: Range = Range::new(Closed(1.0), Closed(1000.0), "replicas");
/// Seeds are whole numbers an f64 holds exactly (2^53 - 1).
pub(crate) const SEED: Range = Range::new(Closed(0.0), Closed(9007199254740991.0), "");
pub(crate) const EVERY_US: Range = Range::new(Open(0.0), Closed(1e6), "µs");
pub(crate) const FRAME_SIDE: Range = Range::new(Closed(16.0), Closed(8192.0), "pixels");
pub(crate) const FOV_DEG: Range = Range::new(Closed(1.0), Closed(120.0), "degrees");
pub(crate) const CUT_OFFSET_MM: Range = Range::new(Closed(-1e6), Closed(1e6), "mm");
pub(crate) const ANY_MM: Range = Range::new(Closed(-1e6), Closed(1e6), "mm");
pub(crate) const ANY: Range = Range::new(Closed(-1e12), Closed(1e12), "");
pub const DEFAULT_FRAME_SIZE: [u32; 2] = [1280, 720];
/// Samples per pixel of `crater render`'s frames (`render.samples`): 4 (4x MSAA) or 1.
pub(crate) const SAMPLES: Range = Range::new(Closed(1.0), Closed(4.0), "samples per pixel");
pub const DEFAULT_SAMPLES: u32 = 4;

/// A sample count for `render.samples` or `crater render --samples`: 1 or 4.
pub fn samples(k: u64) -> Result<u32, String> {
    match k {
        1 | 4 => Ok(k as u32),
        _ => Err(format!("{k}: expected 1 (no multisampling) or 4 (4x MSAA)")),
    }
}
pub const DEFAULT_FOV_DEG: f64 = 30.0;
pub(crate) const FIXED_LAYERS: Range = Range::new(Closed(1.0), Closed(100.0), "layers");
pub(crate) const ABSORB_THICKNESS: Range = Range::new(Open(0.0), Closed(2.0), "ball diameters");
pub(crate) const ABSORB_RATE: Range = Range::new(Open(0.0), Closed(50.0), "per bond period T0");
pub(crate) const ABSORB_THICKNESS_A: Range = Range::new(Open(0.0), Closed(100.0), "a");
pub(crate) const ABSORB_POWER: Range = Range::new(Closed(1.0), Closed(6.0), "");
pub(crate) const DAMAGE_STRETCH: Range = Range::new(Open(1.0), Closed(3.0), "of the initial bond length");
pub(crate) const RING_WIDTH_A: Range = Range::new(Closed(0.25), Closed(10.0), "a (lattice spacings)");
pub(crate) const PROFILE_RADIUS: Range = Range::new(Open(0.0), Closed(10.0), "ball diameters");
pub(crate) const EJECTA_HEIGHT_A: Range = Range::new(Closed(0.0), Closed(100.0), "a (lattice spacings)");
pub(crate) const SAMPLE_EVERY: Range = Range::new(Closed(1.0), Closed(100_000.0), "steps");
pub(crate) const COLUMN_RADIUS: Range = Range::new(Closed(0.5), Closed(20.0), "a (lattice spacings)");
pub(crate) const FILL_FRACTION: Range = Range::new(Open(0.0), Closed(1.0), "");
pub(crate) const FRONT_QUANTILE: Range = Range::new(Closed(0.0), Closed(0.2), "");
pub(crate) const DENSITY_KG_M3: Range = Range::new(Open(0.0), Closed(30_000.0), "kg/m³");
pub(crate) const HARDNESS_KGF_MM2: Range = Range::new(Open(0.0), Bound::None, "kgf/mm²");
pub(crate) const HARDNESS_PA: Range = Range::new(Open(0.0), Bound::None, "Pa");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_display_like_intervals() {
        assert_eq!(SPEED_M_S.to_string(), "(0, 20000] m/s");
        assert_eq!(MAX_STEPS.to_string(), "[1, 1e9] steps");
        assert_eq!(GAMMA.to_string(), "(0.8, 1]");
        assert_eq!(ENERGY_J.to_string(), "> 0 J");
        assert_eq!(PARTICLES.to_string(), "[13, 5e7] particles");
        assert_eq!(SPEED_M_S.phrase(), "in (0, 20000] m/s");
        assert_eq!(ENERGY_J.phrase(), "> 0 J");
    }

    #[test]
    fn ranges_contain() {
        assert!(SPEED_M_S.contains(20_000.0));
        assert!(!SPEED_M_S.contains(0.0));
        assert!(!SPEED_M_S.contains(f64::NAN));
        assert!(!ENERGY_J.contains(f64::NAN));
        assert!(ENERGY_J.contains(1e-30));
        assert!(FRONT_QUANTILE.contains(0.0));
    }

    #[test]
    fn numbers_print_plainly() {
        assert_eq!(fmt_num(1046.0), "1046");
        assert_eq!(fmt_num(0.02), "0.02");
        assert_eq!(fmt_num(1e9), "1e9");
        assert_eq!(fmt_num(-3.0), "-3");
        assert_eq!(fmt_num(2.5e-5), "2.5e-5");
        assert_eq!(fmt_num(1.5 * 9.4), "14.1");
        assert_eq!(fmt_num(1e6), "1e6");
        assert_eq!(fmt_num(200_000.0), "200000");
    }
}
