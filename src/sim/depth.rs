//! Crater depth from the depth probe's histograms, measured in the plate's own frame.
//!
//! The plate is free and recoils, so every depth is measured from the plate's undisturbed
//! surface at the same instant: `surface_z`, the mean height of the top-layer plate particles
//! far from the axis (the surface-reference band, 70-95% of the half width).
//!
//! * **Crater floor depth** h: a window of height `WINDOW` a slides down the thin column
//!   around the impact axis (radius `column_radius`), starting with its centre at the surface.
//!   A window is *filled* when it holds at least `fill_fraction` of the particles the intact
//!   lattice would put there (ball material counts as material). The floor is the centre of
//!   the highest window that is filled and has `BELOW` filled windows under it; h is the
//!   surface minus the floor, never below 0. With fill_fraction = 0.5 the floor is where the
//!   column's density crosses half the lattice's, so an intact plate gives h = 0.
//! * **Projectile-front depth**: the height below which only `front_quantile` of the ball's
//!   remaining particles lie (at least one particle is always ignored when the quantile is
//!   positive), measured down from the surface; negative before contact.

use crate::sim::setup::ProbeConfig;

/// Height of the sliding window, a: tall enough to always hold two lattice layers (0.69 a
/// apart), short enough to resolve the floor.
pub const WINDOW: f64 = 1.5;
/// Filled windows required under the floor, so that a dense clump of debris above a void
/// does not count as the floor.
pub const BELOW: usize = 2;

/// What one depth probe read back, in reduced units.
#[derive(Debug, Clone, PartialEq)]
pub struct ProbeData {
    pub column_hist: Vec<u32>,
    pub ball_hist: Vec<u32>,
    pub escaped: u32,
    pub nonfinite: u32,
    pub ball_active: u32,
    pub surface_sum: f64,
    pub surface_count: f64,
}

/// Depths of one sample, a.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Depths {
    /// Height of the plate's undisturbed surface, a.
    pub surface_z: f64,
    /// Crater floor depth below the surface, a.
    pub floor: f64,
    /// Projectile-front depth below the surface, a (negative before contact).
    pub front: f64,
}

pub fn analyse(cfg: &ProbeConfig, d: &ProbeData) -> Depths {
    let surface_z = if d.surface_count > 0.0 { d.surface_sum / d.surface_count } else { 0.0 };
    Depths {
        surface_z,
        floor: floor_depth(cfg, &d.column_hist, surface_z),
        front: surface_z - front_height(cfg, &d.ball_hist),
    }
}

/// Particles of the histogram between heights z0 and z1, counting fractional bins by overlap.
fn count_between(cfg: &ProbeConfig, hist: &[u32], z0: f64, z1: f64) -> f64 {
    let b0 = (z0 - cfg.hist_z0) / cfg.hist_dz;
    let b1 = (z1 - cfg.hist_z0) / cfg.hist_dz;
    let mut total = 0.0;
    let first = b0.floor().max(0.0) as usize;
    let last = (b1.ceil().max(0.0) as usize).min(hist.len());
    for (k, &c) in hist.iter().enumerate().take(last).skip(first) {
        let lo = (k as f64).max(b0);
        let hi = ((k + 1) as f64).min(b1);
        if hi > lo {
            total += c as f64 * (hi - lo);
        }
    }
    total
}

pub fn floor_depth(cfg: &ProbeConfig, column: &[u32], surface_z: f64) -> f64 {
    let expected = cfg.lattice_density * std::f64::consts::PI * cfg.column_radius.powi(2) * WINDOW;
    let need = cfg.fill_fraction * expected;
    let filled = |centre: f64| count_between(cfg, column, centre - 0.5 * WINDOW, centre + 0.5 * WINDOW) >= need;
    let bottom = cfg.hist_z0 + 0.5 * WINDOW * (1 + 2 * BELOW) as f64;
    let mut centre = surface_z;
    while centre >= bottom {
        if (0..=BELOW).all(|k| filled(centre - k as f64 * WINDOW)) {
            return (surface_z - centre).max(0.0);
        }
        centre -= cfg.hist_dz;
    }
    // No filled column at all: the probe has lost the plate (reported as the full range).
    (surface_z - cfg.hist_z0).max(0.0)
}

/// Height of the projectile's front (see the module docs), a.
pub fn front_height(cfg: &ProbeConfig, ball: &[u32]) -> f64 {
    let total: u64 = ball.iter().map(|&c| c as u64).sum();
    if total == 0 {
        return f64::NAN;
    }
    let skip = if cfg.front_quantile > 0.0 {
        ((cfg.front_quantile * total as f64).floor() as u64).max(1).min(total - 1)
    } else {
        0
    };
    let mut below = 0u64;
    for (k, &c) in ball.iter().enumerate() {
        below += c as u64;
        if below > skip {
            return cfg.hist_z0 + (k as f64 + 0.5) * cfg.hist_dz;
        }
    }
    cfg.hist_z0
}

/// Whether a depth curve has settled: over the last `max(window, share * t)` of the run the
/// depth varied by at most `tolerance` of its current value, the depth is positive, and the
/// curve spans the whole window. `samples` are (time, depth) in increasing time.
pub fn settled(samples: &[(f64, f64)], tolerance: f64, window: f64, share: f64) -> bool {
    let Some(&(t, h)) = samples.last() else { return false };
    if h <= 0.0 || !h.is_finite() {
        return false;
    }
    let w = window.max(share * t);
    let start = t - w;
    if samples[0].0 > start {
        return false;
    }
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for &(ts, hs) in samples.iter().rev() {
        if ts < start {
            break;
        }
        lo = lo.min(hs);
        hi = hi.max(hs);
    }
    hi - lo <= tolerance * h
}
