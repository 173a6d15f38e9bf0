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

/// Geometry of the depth probe (set up by `sim::setup`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ProbeConfig {
    /// Radius of the axial column, a.
    pub column_radius: f64,
    /// Lower edge and bin height of the z histograms, a.
    pub hist_z0: f64,
    pub hist_dz: f64,
    pub n_hist: u32,
    /// Share of the intact density that counts as filled.
    pub fill_fraction: f64,
    /// Share of ball particles ignored below the projectile front.
    pub front_quantile: f64,
    /// Number density of the intact lattice, 1/a^3.
    pub lattice_density: f64,
    /// Ball diameter, a (for h/d).
    pub ball_diameter: f64,
}

/// Height of the sliding window, a: tall enough to always hold two lattice layers (0.69 a
/// apart), short enough to resolve the floor.
pub const WINDOW: f64 = 1.5;
/// Filled windows required under the floor, so that a dense clump of debris above a void
/// does not count as the floor.
pub const BELOW: usize = 2;

/// What one depth probe read back, in reduced units.
#[derive(Debug, Clone, Default, PartialEq)]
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
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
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
pub fn count_between(cfg: &ProbeConfig, hist: &[u32], z0: f64, z1: f64) -> f64 {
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
    let count = |centre: f64| count_between(cfg, column, centre - 0.5 * WINDOW, centre + 0.5 * WINDOW);
    let bottom = cfg.hist_z0 + 0.5 * WINDOW * (1 + 2 * BELOW) as f64;
    let mut centre = surface_z;
    let mut above: Option<f64> = None; // the window count one position higher
    while centre >= bottom {
        let n = count(centre);
        if n >= need && (1..=BELOW).all(|k| count(centre - k as f64 * WINDOW) >= need) {
            // Interpolate where the count crossed `need` between this position and the one
            // above, so the floor moves smoothly instead of in whole bins.
            let z = match above {
                Some(n_up) if n_up < need && n > n_up => centre + cfg.hist_dz * (n - need) / (n - n_up),
                _ => centre,
            };
            return (surface_z - z).max(0.0);
        }
        above = Some(n);
        centre -= cfg.hist_dz;
    }
    // No filled column at all: the probe has lost the plate (reported as the full range).
    (surface_z - cfg.hist_z0).max(0.0)
}

/// Running median of the last `k` values (fewer at the start): the floor signal flickers
/// when loose debris drifts through the column, and the median ignores single samples.
pub fn running_median(values: &[f64], k: usize) -> Vec<f64> {
    (0..values.len())
        .map(|i| {
            let mut w: Vec<f64> = values[i.saturating_sub(k - 1)..=i].to_vec();
            w.sort_by(|a, b| a.total_cmp(b));
            w[w.len() / 2]
        })
        .collect()
}

/// Height of the projectile's front (see the module docs), a.
pub fn front_height(cfg: &ProbeConfig, ball: &[u32]) -> f64 {
    quantile_height(cfg, ball, false)
}

/// The height (bin centre, a) past which only `front_quantile` of the ball's particles lie,
/// counted from the bottom (`from_top = false`: the front) or from the top (the rear); a
/// single outlier never sets it. NaN when the histogram is empty.
pub fn quantile_height(cfg: &ProbeConfig, ball: &[u32], from_top: bool) -> f64 {
    let total: u64 = ball.iter().map(|&c| c as u64).sum();
    if total == 0 {
        return f64::NAN;
    }
    let skip = if cfg.front_quantile > 0.0 {
        ((cfg.front_quantile * total as f64).floor() as u64).max(1).min(total - 1)
    } else {
        0
    };
    let mut seen = 0u64;
    for i in 0..ball.len() {
        let k = if from_top { ball.len() - 1 - i } else { i };
        seen += ball[k] as u64;
        if seen > skip {
            return cfg.hist_z0 + (k as f64 + 0.5) * cfg.hist_dz;
        }
    }
    cfg.hist_z0
}

/// How far back [`settled`] looks at time `t`: `max(window, share * t)`.
pub fn lookback(window: f64, share: f64, t: f64) -> f64 {
    window.max(share * t)
}

/// Whether a depth curve has settled: over the last `max(window, share * t)` of the run,
/// the median depths of the window's three thirds agree within `tolerance` of the last one,
/// and that level is positive. Medians of thirds measure the trend and ignore the
/// sample-to-sample flicker of loose debris; three levels rather than two keep a noisy curve
/// from passing by chance. `samples` are (time, depth) in increasing time; the curve must
/// span the whole window.
pub fn settled(samples: &[(f64, f64)], tolerance: f64, window: f64, share: f64) -> bool {
    let Some(&(t, _)) = samples.last() else { return false };
    let w = lookback(window, share, t);
    let start = t - w;
    if samples[0].0 > start {
        return false;
    }
    let level = |from: f64, to: f64| -> Option<f64> {
        let mut v: Vec<f64> = samples.iter().filter(|s| s.0 >= from && s.0 <= to).map(|s| s.1).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(|a, b| a.total_cmp(b));
        Some(v[v.len() / 2])
    };
    let levels =
        [level(start, start + w / 3.0), level(start + w / 3.0, start + 2.0 * w / 3.0), level(start + 2.0 * w / 3.0, t)];
    let [Some(a), Some(b), Some(c)] = levels else { return false };
    c > 0.0 && c.is_finite() && (a - c).abs() <= tolerance * c && (b - c).abs() <= tolerance * c
}
