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
    /// The floor map, with `measure.depth_probe = "map"`: the column histogram then holds
    /// one z histogram per map cell and the axial column's after them, and the floor is the
    /// map's deepest point.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub map: Option<MapConfig>,
}

/// The floor map's geometry. A square of side 2 `half` over the plate's top, centred on its
/// centre, is cut into `nx` x `nx` cells of side `cell`; the probe's column histogram holds a
/// z histogram per cell, cell (i, j) (i along x) at index `j nx + i`. A floor column is a
/// square of `block` x `block` cells, of the axial column's area, at every position a cell
/// apart: the map's floor there is the axial rule's floor in that column.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct MapConfig {
    pub half: f64,
    pub cell: f64,
    pub nx: u32,
    pub block: u32,
    /// A column deeper than this lies inside the crater (its length and width), a.
    pub edge: f64,
}

/// Cells along a floor column's side (so the map's points lie a fifth of a column apart).
pub const MAP_BLOCK: u32 = 5;
/// The most cells along the map's side (a wider plate gets coarser cells).
pub const MAP_MAX_CELLS: u32 = 160;

impl MapConfig {
    /// The map over a plate of half width `half` (or a little more, in whole cells), a, with columns of the axial column's area
    /// (radius `column_radius`, a) and crater edge `edge`, a.
    pub fn new(column_radius: f64, half: f64, edge: f64) -> Self {
        let side = column_radius * std::f64::consts::PI.sqrt();
        let (mut cell, mut block) = (side / MAP_BLOCK as f64, MAP_BLOCK);
        if (2.0 * half / cell).ceil() > MAP_MAX_CELLS as f64 {
            cell = 2.0 * half / MAP_MAX_CELLS as f64;
            block = ((side / cell).round() as u32).max(1);
        }
        let nx = ((2.0 * half / cell).ceil() as u32).max(block);
        Self { half: 0.5 * nx as f64 * cell, cell, nx, block, edge }
    }

    /// Cells of the map.
    pub fn cells(&self) -> usize {
        (self.nx as usize).pow(2)
    }

    /// The cell a particle at (x, y) falls in, computed in f32 as shaders/depth_histogram.wgsl
    /// does; None off the map.
    pub fn cell_of(&self, x: f32, y: f32) -> Option<usize> {
        let (half, inv) = (self.half as f32, (1.0 / self.cell) as f32);
        let (i, j) = (((x + half) * inv).floor(), ((y + half) * inv).floor());
        let n = self.nx as f32;
        (i >= 0.0 && j >= 0.0 && i < n && j < n).then(|| j as usize * self.nx as usize + i as usize)
    }
}

/// What the floor map shows at one sample, a.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MapFloor {
    /// The deepest floor on the map below the surface, and where (the column's centre, x and y
    /// from the plate's centre).
    pub deepest: f64,
    pub at: [f64; 2],
    /// The extent along x (length, the plane of incidence) and y (width) of the columns
    /// deeper than the edge depth that join the deepest one (0 when it is shallower).
    pub length: f64,
    pub width: f64,
    /// The axial column's floor at the same sample, as the axial probe finds it.
    pub axis: f64,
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
    analyse_with_map(cfg, d).0
}

/// [`analyse`], with the floor map's findings when the probe has a map (its deepest point is
/// then the floor).
pub fn analyse_with_map(cfg: &ProbeConfig, d: &ProbeData) -> (Depths, Option<MapFloor>) {
    let surface_z = if d.surface_count > 0.0 { d.surface_sum / d.surface_count } else { 0.0 };
    let map = cfg.map.map(|m| map_floor(cfg, &m, &d.column_hist, surface_z));
    let floor = match &map {
        Some(f) => f.deepest,
        None => floor_depth(cfg, &d.column_hist, surface_z),
    };
    (Depths { surface_z, floor, front: surface_z - front_height(cfg, &d.ball_hist) }, map)
}

/// The floor map's deepest point and the crater's extent (see [`MapFloor`]) from the per-cell
/// histograms `hist` (`map.cells()` times `n_hist` bins, then the axial column's).
pub fn map_floor(cfg: &ProbeConfig, map: &MapConfig, hist: &[u32], surface_z: f64) -> MapFloor {
    let n = cfg.n_hist as usize;
    let (nx, b) = (map.nx as usize, map.block as usize);
    if hist.len() < map.cells() * n || b > nx {
        return MapFloor::default();
    }
    let need = cfg.fill_fraction * cfg.lattice_density * (b as f64 * map.cell).powi(2) * WINDOW;
    let m = nx + 1 - b; // column positions along each side
    let mut depth = vec![0.0; m * m];
    let mut rows = vec![0u32; nx * n];
    let mut column = vec![0u32; n];
    for j in 0..m {
        // rows[i]: cell column i summed over the block's rows j..j+b.
        rows.fill(0);
        for jj in j..j + b {
            for i in 0..nx {
                let src = &hist[(jj * nx + i) * n..][..n];
                for (d, s) in rows[i * n..][..n].iter_mut().zip(src) {
                    *d += s;
                }
            }
        }
        for i in 0..m {
            column.fill(0);
            for ii in i..i + b {
                for (d, s) in column.iter_mut().zip(&rows[ii * n..][..n]) {
                    *d += s;
                }
            }
            depth[j * m + i] = floor_for(cfg, &column, surface_z, need);
        }
    }
    let best = (0..m * m).fold(0, |k, q| if depth[q] > depth[k] { q } else { k });
    let centre = |k: usize| -map.half + (k as f64 + 0.5 * b as f64) * map.cell;
    let axis = hist.get(map.cells() * n..(map.cells() + 1) * n).map_or(f64::NAN, |h| floor_depth(cfg, h, surface_z));
    let mut out =
        MapFloor { deepest: depth[best], at: [centre(best % m), centre(best / m)], length: 0.0, width: 0.0, axis };
    if depth[best] >= map.edge {
        // The columns deeper than the edge joined to the deepest (4-neighbours).
        let mut seen = vec![false; m * m];
        let mut todo = vec![best];
        seen[best] = true;
        let (mut i0, mut i1, mut j0, mut j1) = (best % m, best % m, best / m, best / m);
        while let Some(k) = todo.pop() {
            let (i, j) = (k % m, k / m);
            (i0, i1, j0, j1) = (i0.min(i), i1.max(i), j0.min(j), j1.max(j));
            let next = [
                (i > 0).then(|| k - 1),
                (i + 1 < m).then(|| k + 1),
                (j > 0).then(|| k - m),
                (j + 1 < m).then(|| k + m),
            ];
            for q in next.into_iter().flatten() {
                if !seen[q] && depth[q] >= map.edge {
                    seen[q] = true;
                    todo.push(q);
                }
            }
        }
        out.length = (i1 - i0 + 1) as f64 * map.cell;
        out.width = (j1 - j0 + 1) as f64 * map.cell;
    }
    out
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
    floor_for(cfg, column, surface_z, cfg.fill_fraction * expected)
}

/// [`floor_depth`] for a column whose filled windows hold at least `need` particles.
fn floor_for(cfg: &ProbeConfig, column: &[u32], surface_z: f64, need: f64) -> f64 {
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
