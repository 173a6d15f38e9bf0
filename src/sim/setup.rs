//! From a scene (physical units) to a [`System`] (reduced units): the lattice of ball and
//! plate, the grid, the time-step policy and the depth probe's geometry.

use glam::DVec3;

use crate::error::SceneError;
use crate::scene::{Effect, Integrator, Potential, Precision, Scene};
use crate::sim::effects;
use crate::sim::lattice;
use crate::sim::params::flags;
use crate::sim::reference;
use crate::units::{lj_period, Units};

/// How the time step is chosen, in tau.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum StepPolicy {
    /// The same step every time.
    Fixed { tau: f64 },
    /// tau_k keeps the largest displacement per step within `max_displacement` (a), capped
    /// at `tau_cap`.
    Adaptive { max_displacement: f64, tau_cap: f64 },
}

/// The uniform grid of cells: origin (a), cell edge (a, at least the cutoff), cells per axis.
/// Its outer shell of cells is never occupied: a particle that reaches it is escaped.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Grid {
    pub origin: [f64; 3],
    pub cell: f64,
    pub dims: [u32; 3],
}

impl Grid {
    /// The grid whose interior covers the box [lo, hi] with cells of at least `cutoff`.
    pub fn covering(lo: DVec3, hi: DVec3, cutoff: f64) -> Self {
        // A hair larger than the cutoff so that f32 rounding never puts a pair within the
        // cutoff two cells apart.
        let cell = cutoff * (1.0 + 1e-4);
        let n = ((hi - lo) / cell).ceil().max(DVec3::ONE);
        let origin = lo - DVec3::splat(cell);
        Self {
            origin: origin.to_array(),
            cell,
            dims: [n.x as u32 + 2, n.y as u32 + 2, n.z as u32 + 2],
        }
    }
    pub fn n_cells(&self) -> u64 {
        self.dims.iter().map(|&d| d as u64).product()
    }
    /// The z range the grid covers, a.
    pub fn z_range(&self) -> (f64, f64) {
        (self.origin[2], self.origin[2] + self.dims[2] as f64 * self.cell)
    }
}

/// Geometry of the depth probe (see `sim::depth`).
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

/// A set of particles ready for the GPU, in reduced units, with everything the passes need.
#[derive(Debug, Clone)]
pub struct System {
    /// xyz position (a) and flags (see `params::flags`) in w.
    pub pos: Vec<[f32; 4]>,
    /// Velocity (a/tau); w unused.
    pub vel: Vec<[f32; 4]>,
    pub grid: Grid,
    /// Cutoff radius, a.
    pub cutoff: f64,
    pub potential: Potential,
    pub step: StepPolicy,
    /// Precision of the integrator state.
    pub precision: Precision,
    /// Steps between samples (depth probe, energy, host clock).
    pub sample_every: u32,
    /// The depth probe, if the run measures depth.
    pub probe: Option<ProbeConfig>,
    /// The effects the plan builds (see `sim::effects`), `adaptive_step` included with the
    /// adaptive step.
    pub effects: Vec<Effect>,
    /// The effects' parameters in reduced units.
    pub effect_config: effects::Config,
}

impl System {
    /// A bare system for tests and benchmarks: the given particles (all plate), a grid with
    /// `margin` a of room on every side, no probe, no effects but the adaptive step (when
    /// `step` is adaptive).
    pub fn bare(pos: &[DVec3], vel: &[DVec3], cutoff: f64, step: StepPolicy, margin: f64) -> Self {
        let (mut lo, mut hi) = (DVec3::splat(f64::MAX), DVec3::splat(f64::MIN));
        for p in pos {
            lo = lo.min(*p);
            hi = hi.max(*p);
        }
        let grid = Grid::covering(lo - DVec3::splat(margin), hi + DVec3::splat(margin), cutoff);
        Self {
            pos: pos.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32, 0.0]).collect(),
            vel: vel.iter().map(|v| [v.x as f32, v.y as f32, v.z as f32, 0.0]).collect(),
            grid,
            cutoff,
            potential: Potential::Truncated,
            step,
            precision: Precision::F32,
            sample_every: 50,
            probe: None,
            effects: if matches!(step, StepPolicy::Adaptive { .. }) { vec![Effect::AdaptiveStep] } else { Vec::new() },
            effect_config: effects::Config::default(),
        }
    }

    pub fn n(&self) -> usize {
        self.pos.len()
    }

    /// Phi(rc), subtracted per pair by the shifted potential; 0 when truncated.
    pub fn energy_shift(&self) -> f64 {
        match self.potential {
            Potential::Truncated => 0.0,
            Potential::Shifted => reference::lj_shift(self.cutoff),
        }
    }

    pub fn has_effect(&self, e: Effect) -> bool {
        self.effects.contains(&e)
    }
}

/// Facts about the set-up that reports show.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SetupInfo {
    pub requested_ball_particles: u32,
    pub ball_particles: usize,
    pub plate_particles: usize,
    /// Ball diameter, a.
    pub ball_diameter: f64,
    /// Impact speed, a/tau.
    pub speed: f64,
    /// Plate half width and thickness, a (as carved).
    pub plate_half_width: f64,
    pub plate_thickness: f64,
    /// Initial gap between the ball's lowest layer and the plate's top layer, a.
    pub gap: f64,
    /// The LJ bond period T0, tau.
    pub lj_period: f64,
    /// The replica's lateral impact point in the plate's lattice (see [`impact_offset`]), a.
    pub impact_offset: [f64; 2],
    /// Nearest-neighbour distance of the lattice (gamma), a.
    pub nn: f64,
}

/// Everything a run needs from a scene.
#[derive(Debug, Clone)]
pub struct Setup {
    pub system: System,
    pub units: Units,
    pub info: SetupInfo,
}

impl Setup {
    /// Nearest-neighbour distance of the lattice, a.
    pub fn system_nn(&self) -> f64 {
        self.info.nn
    }
}

/// Where the plate's surface-reference particles lie: the top layer between these shares of
/// the half width, far from the crater and from the plate's edge.
const SURFACE_REF_BAND: (f64, f64) = (0.7, 0.95);
/// Height of a depth-histogram bin, a.
const HIST_DZ: f64 = 0.2;

/// Closest distance at set-up between a ball and a plate particle that is still accepted, a:
/// closer, the LJ repulsion (62 E/a at 0.85 a, growing as r^-13) would throw particles apart
/// at once.
pub const MIN_SEPARATION: f64 = 0.85;

/// The smallest distance between a ball site (shifted up by `dz`) and a plate site, a. Only
/// the ball's lowest layers and the plate's top layers can be that close.
fn closest_pair(ball: &[DVec3], dz: f64, plate: &[DVec3]) -> f64 {
    let low: Vec<DVec3> = ball.iter().map(|p| *p + DVec3::Z * dz).filter(|p| p.z < MIN_SEPARATION + 1.0).collect();
    let lowest = low.iter().map(|p| p.z).fold(f64::MAX, f64::min);
    let mut best = f64::MAX;
    for q in plate.iter().filter(|q| q.z > lowest - MIN_SEPARATION - 1.0) {
        for p in &low {
            best = best.min((*p - *q).length());
        }
    }
    best
}

/// A deterministic 64-bit mix (splitmix64): the replicas' random numbers, the same on every
/// machine and in every build.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The lateral impact point of replica `k` of a scene, a: where the impact axis meets the
/// plate's lattice, as an offset of the lattice drawn uniformly within one cubic cell (edge
/// `lattice::cube_edge(nn)`) from `run.seed` and `k`. A single run without a seed
/// (`replicas = 1`, no `seed`) is not perturbed: the axis passes through a column of sites.
/// Nothing else differs between replicas.
pub fn impact_offset(scene: &Scene, k: u32) -> [f64; 2] {
    if scene.run.replicas <= 1 && scene.run.seed.is_none() {
        return [0.0, 0.0];
    }
    let seed = scene.run.seed.unwrap_or(crate::scene::schema::DEFAULT_SEED);
    let edge = lattice::cube_edge(scene.model.gamma);
    let a = splitmix64(seed ^ splitmix64(k as u64 ^ 0xC7A7_E500_0000_0000));
    let b = splitmix64(a);
    // 53 random bits to a uniform number in [0, 1).
    let unit = |x: u64| (x >> 11) as f64 / (1u64 << 53) as f64;
    [unit(a) * edge, unit(b) * edge]
}

/// Builds the lattice, grid and policies of a scene (its first replica).
pub fn build(scene: &Scene) -> Result<Setup, SceneError> {
    build_replica(scene, 0)
}

/// Builds replica `k` of a scene: the scene with the plate's lattice moved by
/// [`impact_offset`].
pub fn build_replica(scene: &Scene, k: u32) -> Result<Setup, SceneError> {
    if scene.projectile.metal.name != scene.target.metal.name {
        return Err(SceneError {
            origin: scene.origin.clone(),
            line_col: None,
            key: Some("target.metal".into()),
            message: format!(
                "ball ({}) and plate ({}) must be the same metal: the model uses one kind of particle for both",
                scene.projectile.metal.name, scene.target.metal.name
            ),
        });
    }
    let units = Units::from_scene(scene);
    let nn = scene.model.gamma; // nearest-neighbour distance, a
    let cutoff = scene.model.cutoff;
    let d = units.from_mm(scene.projectile.diameter_mm);
    let speed = units.from_m_s(scene.projectile.speed_m_s);

    let ball = lattice::ball(0.5 * d, nn);
    let offset = impact_offset(scene, k);
    let (plate, top) =
        lattice::plate_shifted(0.5 * units.from_mm(scene.target.width_mm), units.from_mm(scene.target.thickness_mm), nn, offset);
    let plate_half_width = plate.iter().map(|p| p.x.abs().max(p.y.abs())).fold(0.0, f64::max);
    let plate_bottom = plate.iter().map(|p| p.z).fold(0.0, f64::min);
    let ball_low = ball.iter().map(|p| p.z).fold(0.0, f64::min);
    let ball_high = ball.iter().map(|p| p.z).fold(0.0, f64::max);
    // By default just outside the cutoff: no pair interacts before the ball moves.
    let gap = scene.projectile.gap_a.unwrap_or(cutoff + 0.1);
    let centre_z = gap - ball_low;
    if gap < MIN_SEPARATION {
        let closest = closest_pair(&ball, centre_z, &plate);
        if closest < MIN_SEPARATION {
            return Err(SceneError {
                origin: scene.origin.clone(),
                line_col: None,
                key: Some("projectile.gap_a".into()),
                message: format!(
                    "the ball overlaps the plate: with gap_a = {gap} a the closest ball and plate particles are {closest:.3} a apart (< {MIN_SEPARATION} a, where the repulsion exceeds {:.0} E/a); use gap_a >= {MIN_SEPARATION}",
                    reference::lj(MIN_SEPARATION * MIN_SEPARATION).1 * MIN_SEPARATION
                ),
            });
        }
    }

    let step = match scene.integrator {
        Integrator::Fixed { step_fraction } => StepPolicy::Fixed { tau: step_fraction * lj_period() },
        Integrator::Adaptive { max_displacement, max_step_fraction } => {
            StepPolicy::Adaptive { max_displacement, tau_cap: max_step_fraction * lj_period() }
        }
    };
    let tau_max = match step {
        StepPolicy::Fixed { tau } => tau,
        StepPolicy::Adaptive { tau_cap, .. } => tau_cap,
    };

    // The free plate recoils: leave room below it for its drift over the longest possible run
    // (momentum conservation gives its final speed), bounded by one plate thickness.
    let thickness = -plate_bottom;
    let n_ball = ball.len();
    let n_plate = plate.len();
    let t_bound = scene
        .run
        .end_us
        .map(|us| units.from_us(us))
        .unwrap_or(f64::INFINITY)
        .min(scene.run.max_steps as f64 * tau_max);
    let drift_speed = speed * n_ball as f64 / (n_ball + n_plate) as f64;
    let drift = (1.2 * drift_speed * t_bound).min(thickness);
    let side = 2.0 * cutoff;
    let lo = DVec3::new(-plate_half_width - side, -plate_half_width - side, plate_bottom - drift - side);
    let hi = DVec3::new(plate_half_width + side, plate_half_width + side, centre_z + ball_high + side);
    let grid = Grid::covering(lo, hi, cutoff);

    let r_in = SURFACE_REF_BAND.0 * plate_half_width;
    let r_out = SURFACE_REF_BAND.1 * plate_half_width;
    let mut pos = Vec::with_capacity(n_ball + n_plate);
    let mut vel = Vec::with_capacity(n_ball + n_plate);
    for (p, is_top) in plate.iter().zip(&top) {
        let r = p.x.abs().max(p.y.abs());
        let f = if *is_top && r >= r_in && r <= r_out { flags::SURFACE_REF } else { 0 };
        pos.push([p.x as f32, p.y as f32, p.z as f32, f as f32]);
        vel.push([0.0; 4]);
    }
    for p in &ball {
        pos.push([p.x as f32, p.y as f32, (p.z + centre_z) as f32, flags::BALL as f32]);
        vel.push([0.0, 0.0, -speed as f32, 0.0]);
    }

    let (z0, z1) = grid.z_range();
    let n_hist = ((z1 - z0) / HIST_DZ).ceil() as u32;
    let m = &scene.measure;
    let ep = &scene.effect_params;
    let probe = ProbeConfig {
        column_radius: m.column_radius,
        hist_z0: z0,
        hist_dz: HIST_DZ,
        n_hist,
        fill_fraction: m.fill_fraction,
        front_quantile: m.front_quantile,
        lattice_density: lattice::density(nn),
        ball_diameter: d,
    };
    let system = System {
        pos,
        vel,
        grid,
        cutoff,
        potential: scene.model.potential.clone(),
        step,
        precision: scene.precision,
        sample_every: m.sample_every,
        probe: Some(probe),
        effects: scene.active_effects(),
        effect_config: effects::Config {
            fixed_layers: ep.fixed_base_layers,
            plate_half_width,
            plate_bottom,
            plate_top: 0.0,
            nn,
            ball_diameter: d,
            absorb_thickness: ep.absorbing_thickness.in_a(d),
            absorb_rate: ep.absorbing_max_rate / lj_period(),
            absorb_power: ep.absorbing_power,
            damage_stretch: ep.damage_stretch,
            ring_width: ep.profile_ring_width_a,
            profile_radius: ep.profile_max_radius_diameters * d,
            ejecta_height: ep.ejecta_height_a,
        },
    };
    let info = SetupInfo {
        requested_ball_particles: scene.projectile.particles,
        ball_particles: n_ball,
        plate_particles: n_plate,
        ball_diameter: d,
        speed,
        plate_half_width,
        plate_thickness: thickness,
        gap,
        lj_period: lj_period(),
        nn,
        impact_offset: offset,
    };
    Ok(Setup { system, units, info })
}
