//! From a scene (physical units) to a [`System`] (reduced units): the lattice of ball and
//! plate, the grid, the time-step policy and the depth probe's geometry.

use glam::DVec3;

use crate::error::SceneError;
use crate::scene::{DepthProbe, Effect, Integrator, Potential, Precision, Scene, Shape};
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

/// The uniform grid of cells: origin (a), cell edge (a), cells per axis, and bins per cell.
/// Without a neighbour list the cells are at least the cutoff and each is one bin; with one
/// they are at least the list radius (cutoff + skin) and are binned by octant, so that
/// consecutive sorted particles are close together. Its outer shell of cells is never
/// occupied: a particle that reaches it is escaped.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Grid {
    pub origin: [f64; 3],
    pub cell: f64,
    pub dims: [u32; 3],
    pub sub_bins: u32,
}

impl Grid {
    /// The grid whose interior covers the box [lo, hi] with cells of at least `cutoff + skin`.
    pub fn covering(lo: DVec3, hi: DVec3, cutoff: f64, skin: f64) -> Self {
        // A hair larger than the radius so that f32 rounding never puts a pair within it two
        // cells apart.
        let cell = (cutoff + skin) * (1.0 + 1e-4);
        let n = ((hi - lo) / cell).ceil().max(DVec3::ONE);
        let origin = lo - DVec3::splat(cell);
        Self {
            origin: origin.to_array(),
            cell,
            dims: [n.x as u32 + 2, n.y as u32 + 2, n.z as u32 + 2],
            sub_bins: if skin > 0.0 { 8 } else { 1 },
        }
    }
    /// Bins of the binning (cells times bins per cell).
    pub fn n_bins(&self) -> u64 {
        self.n_cells() * self.sub_bins as u64
    }
    pub fn n_cells(&self) -> u64 {
        self.dims.iter().map(|&d| d as u64).product()
    }
    /// The z range the grid covers, a.
    pub fn z_range(&self) -> (f64, f64) {
        (self.origin[2], self.origin[2] + self.dims[2] as f64 * self.cell)
    }
}

pub use crate::sim::depth::{MapConfig, ProbeConfig};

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
    /// Neighbour-list skin, a: 0 bins and gathers over the cells every step; above 0 the
    /// forces come from lists of the particles within cutoff + skin, rebuilt when some
    /// particle has moved more than half the skin.
    pub skin: f64,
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
    /// Whether the plan fuses the velocity corrections that follow the second kick into it
    /// (default; see `Builder::after_kick_fusible`). Off, every effect runs its own pass: the
    /// same trajectory, bit for bit, at the cost of more passes (for tests and per-effect
    /// timings).
    pub fuse_passes: bool,
    /// The ball's mass and bond energies in the plate's units when ball and plate are
    /// different metals (`None`: one metal, every particle alike). Its particles are those
    /// flagged `BALL`; the plan then builds the force and energy stages' `two_materials`
    /// variant.
    pub ball_material: Option<crate::units::BallMaterial>,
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
        let grid = Grid::covering(lo - DVec3::splat(margin), hi + DVec3::splat(margin), cutoff, 0.0);
        Self {
            pos: pos.iter().map(|p| [p.x as f32, p.y as f32, p.z as f32, 0.0]).collect(),
            vel: vel.iter().map(|v| [v.x as f32, v.y as f32, v.z as f32, 0.0]).collect(),
            grid,
            cutoff,
            skin: 0.0,
            potential: Potential::Truncated,
            step,
            precision: Precision::F32,
            sample_every: 50,
            probe: None,
            effects: if matches!(step, StepPolicy::Adaptive { .. }) { vec![Effect::AdaptiveStep] } else { Vec::new() },
            effect_config: effects::Config::default(),
            fuse_passes: true,
            ball_material: None,
        }
    }

    /// The same system with its `BALL`-flagged particles of another material (see
    /// `ball_material`).
    pub fn with_ball_material(mut self, m: Option<crate::units::BallMaterial>) -> Self {
        self.ball_material = m;
        self
    }

    /// The same system with a neighbour list of this skin (0: none), its grid redrawn over
    /// the same box.
    pub fn with_skin(mut self, skin: f64) -> Self {
        let g = self.grid;
        let lo = DVec3::from_array(g.origin) + DVec3::splat(g.cell);
        let hi = DVec3::from_array(g.origin) + DVec3::from_array(g.dims.map(|d| (d.saturating_sub(1)) as f64)) * g.cell;
        self.grid = Grid::covering(lo, hi, self.cutoff, skin);
        self.skin = skin;
        self
    }

    /// The same system with the plan's pass fusion on or off (see `fuse_passes`).
    pub fn with_fusion(mut self, fuse: bool) -> Self {
        self.fuse_passes = fuse;
        self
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
    /// The projectile's extent along its velocity, a: d for a sphere, L for a cylinder.
    pub projectile_length: f64,
    /// The chemical symbols of the plate's and the projectile's metals, as dumps name them
    /// (`scene::symbol`).
    pub species: [&'static str; 2],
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

/// The smallest distance between a ball site (moved by `shift`) and a plate site, a. Only
/// the ball's lowest layers and the plate's top layers can be that close.
fn closest_pair(ball: &[DVec3], shift: DVec3, plate: &[DVec3]) -> f64 {
    let low: Vec<DVec3> = ball.iter().map(|p| *p + shift).filter(|p| p.z < MIN_SEPARATION + 1.0).collect();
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
/// [`impact_offset`]. Refuses, before building anything, a scene whose lattice would not fit
/// the machine's memory ([`estimate`]).
pub fn build_replica(scene: &Scene, k: u32) -> Result<Setup, SceneError> {
    estimate(scene).check_host(scene)?;
    let units = Units::from_scene(scene);
    let nn = scene.model.gamma; // nearest-neighbour distance, a
    let d = units.from_mm(scene.projectile.diameter_mm);
    let speed = units.from_m_s(scene.projectile.speed_m_s);

    let angle = scene.projectile.angle_deg;
    let ball = projectile_sites(scene.projectile.shape, d, nn, angle);
    let offset = impact_offset(scene, k);
    let (plate, top) = lattice::plate_shifted(
        0.5 * units.from_mm(scene.target.width_mm),
        units.from_mm(scene.target.thickness_mm),
        nn,
        offset,
    );
    let ext = Extents {
        plate_half_width: plate.iter().map(|p| p.x.abs().max(p.y.abs())).fold(0.0, f64::max),
        plate_bottom: plate.iter().map(|p| p.z).fold(0.0, f64::min),
        ball_low: ball.iter().map(|p| p.z).fold(0.0, f64::min),
        ball_high: ball.iter().map(|p| p.z).fold(0.0, f64::max),
        n_ball: ball.len() as u64,
        n_plate: plate.len() as u64,
    };
    let plate_half_width = ext.plate_half_width;
    let (gap, centre_z) = ext.gap_and_centre(scene);
    let dir = direction(angle);
    let centre_x = start_centre_x(centre_z, angle);
    let ball_left = ball.iter().map(|p| p.x).fold(f64::MAX, f64::min) + centre_x;
    if ball_left < -plate_half_width {
        return Err(misses_plate(scene, d, nn, plate_half_width, ball_left));
    }
    let shift = DVec3::new(centre_x, 0.0, centre_z);
    if gap < MIN_SEPARATION {
        let closest = closest_pair(&ball, shift, &plate);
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

    let r_in = SURFACE_REF_BAND.0 * plate_half_width;
    let r_out = SURFACE_REF_BAND.1 * plate_half_width;
    let mut pos = Vec::with_capacity(ball.len() + plate.len());
    let mut vel = Vec::with_capacity(ball.len() + plate.len());
    for (p, is_top) in plate.iter().zip(&top) {
        let r = p.x.abs().max(p.y.abs());
        let f = if *is_top && r >= r_in && r <= r_out { flags::SURFACE_REF } else { 0 };
        pos.push([p.x as f32, p.y as f32, p.z as f32, f as f32]);
        vel.push([0.0; 4]);
    }
    let v = speed * dir;
    for p in &ball {
        pos.push([(p.x + centre_x) as f32, p.y as f32, (p.z + centre_z) as f32, flags::BALL as f32]);
        vel.push([v.x as f32, 0.0, v.z as f32, 0.0]);
    }
    let system = assemble(scene, &units, &ext, pos, vel);
    let thickness = -ext.plate_bottom;
    let n_ball = ball.len();
    let n_plate = plate.len();
    let info = SetupInfo {
        requested_ball_particles: scene.projectile.particles,
        ball_particles: n_ball,
        plate_particles: n_plate,
        ball_diameter: d,
        projectile_length: d * scene.projectile.shape.length_diameters(),
        species: [crate::scene::symbol(&scene.target.metal), crate::scene::symbol(&scene.projectile.metal)],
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

/// The projectile's sites for `shape` with diameter `d`, a, centred on the origin, for an
/// angle of incidence `angle_deg`: [`lattice::ball`], or a cylinder whose axis lies along the
/// velocity ([`lattice::cylinder`] at normal incidence, [`lattice::cylinder_along`] tilted).
/// The lattice itself keeps the plate's axes at every angle.
pub fn projectile_sites(shape: Shape, d: f64, nn: f64, angle_deg: f64) -> Vec<DVec3> {
    match shape {
        Shape::Sphere => lattice::ball(0.5 * d, nn),
        Shape::Cylinder { length_diameters } if angle_deg == 0.0 => {
            lattice::cylinder(0.5 * d, length_diameters * d, nn)
        }
        Shape::Cylinder { length_diameters } => {
            lattice::cylinder_along(0.5 * d, length_diameters * d, nn, direction(angle_deg))
        }
    }
}

/// The unit vector of the projectile's velocity at an angle of incidence `angle_deg` from the
/// plate's normal: downwards, tilted towards +x in the x-z plane.
pub fn direction(angle_deg: f64) -> DVec3 {
    let t = angle_deg.to_radians();
    DVec3::new(t.sin(), 0.0, -t.cos())
}

/// The x of the projectile's uprange edge (its leftmost site) where it starts at `angle_deg`, a.
fn start_x(scene: &Scene, d: f64, nn: f64, angle_deg: f64) -> f64 {
    let ball = projectile_sites(scene.projectile.shape, d, nn, angle_deg);
    let low = ball.iter().map(|p| p.z).fold(0.0, f64::min);
    ball.iter().map(|p| p.x).fold(f64::MAX, f64::min) + start_centre_x(scene.gap_a() - low, angle_deg)
}

/// The x of the projectile's centre at the start, a, for a centre `centre_z` above the plate's
/// top: at an angle it starts uprange, so that its path meets the plate's centre (0 at normal
/// incidence).
fn start_centre_x(centre_z: f64, angle_deg: f64) -> f64 {
    if angle_deg == 0.0 {
        return 0.0;
    }
    let dir = direction(angle_deg);
    centre_z * dir.x / dir.z
}

/// The refusal of an angle at which the projectile would start beyond the plate's edge (its
/// path would run over the plate's side before it meets the centre), with the largest angle
/// this plate and gap allow.
fn misses_plate(scene: &Scene, d: f64, nn: f64, half_width: f64, left: f64) -> SceneError {
    let (mut ok, mut bad) = (0.0, scene.projectile.angle_deg);
    for _ in 0..24 {
        let mid = 0.5 * (ok + bad);
        if start_x(scene, d, nn, mid) >= -half_width {
            ok = mid;
        } else {
            bad = mid;
        }
    }
    SceneError {
        origin: scene.origin.clone(),
        line_col: None,
        key: Some("projectile.angle_deg".into()),
        message: format!(
            "the projectile misses the plate: at angle_deg = {} its path meets the plate's centre only if it starts {:.1} a uprange, beyond the plate's edge at {:.1} a; allowed here: angle_deg <= {:.1} (or a wider plate, target.width_*, or a smaller gap, projectile.gap_a)",
            scene.projectile.angle_deg,
            -left,
            half_width,
            (ok * 10.0).floor() / 10.0
        ),
    }
}

/// The extent of the lattices, a, and their particle counts: what the grid, the probe and
/// the effects' geometry are made from.
#[derive(Debug, Clone, Copy)]
struct Extents {
    plate_half_width: f64,
    plate_bottom: f64,
    ball_low: f64,
    ball_high: f64,
    n_ball: u64,
    n_plate: u64,
}

impl Extents {
    /// The initial gap between ball and plate, a, and the ball centre's height.
    fn gap_and_centre(&self, scene: &Scene) -> (f64, f64) {
        // By default just outside the cutoff: no pair interacts before the ball moves.
        let gap = scene.gap_a();
        (gap, gap - self.ball_low)
    }
}

/// The system of a scene around the given particles: grid, step policy, probe and effects.
fn assemble(scene: &Scene, units: &Units, ext: &Extents, pos: Vec<[f32; 4]>, vel: Vec<[f32; 4]>) -> System {
    let nn = scene.model.gamma;
    let cutoff = scene.model.cutoff;
    let d = units.from_mm(scene.projectile.diameter_mm);
    let speed = units.from_m_s(scene.projectile.speed_m_s);
    let (_, centre_z) = ext.gap_and_centre(scene);
    let step = step_policy(scene);
    let tau_max = match step {
        StepPolicy::Fixed { tau } => tau,
        StepPolicy::Adaptive { tau_cap, .. } => tau_cap,
    };

    // The free plate recoils: leave room below it for its drift over the longest possible run
    // (momentum conservation gives its final speed), bounded by one plate thickness.
    let thickness = -ext.plate_bottom;
    let t_bound =
        scene.run.end_us.map(|us| units.from_us(us)).unwrap_or(f64::INFINITY).min(scene.run.max_steps as f64 * tau_max);
    let ball_material = scene.ball_material();
    let drift_speed = match ball_material {
        None => speed * ext.n_ball as f64 / (ext.n_ball + ext.n_plate) as f64,
        Some(b) => speed * b.mass * ext.n_ball as f64 / (b.mass * ext.n_ball as f64 + ext.n_plate as f64),
    };
    let drift = (1.2 * drift_speed * t_bound).min(thickness);
    let side = 2.0 * cutoff;
    let w = ext.plate_half_width;
    let lo = DVec3::new(-w - side, -w - side, ext.plate_bottom - drift - side);
    let hi = DVec3::new(w + side, w + side, centre_z + ext.ball_high + side);
    let skin = scene.skin;
    let grid = Grid::covering(lo, hi, cutoff, skin);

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
        map: (m.depth_probe == DepthProbe::Map).then(|| MapConfig::new(m.column_radius, w, m.map_edge_a)),
    };
    System {
        pos,
        vel,
        grid,
        cutoff,
        skin,
        potential: scene.model.potential,
        step,
        precision: scene.precision,
        sample_every: m.sample_every,
        probe: Some(probe),
        effects: scene.active_effects(),
        effect_config: effects::Config {
            fixed_layers: ep.fixed_base_layers,
            plate_half_width: w,
            plate_bottom: ext.plate_bottom,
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
            added: ep.added.clone(),
        },
        fuse_passes: true,
        ball_material,
    }
}

fn step_policy(scene: &Scene) -> StepPolicy {
    match scene.integrator {
        Integrator::Fixed { step_fraction } => StepPolicy::Fixed { tau: step_fraction * lj_period() },
        Integrator::Adaptive { max_displacement, max_step_fraction } => {
            StepPolicy::Adaptive { max_displacement, tau_cap: max_step_fraction * lj_period() }
        }
    }
}

/// Host memory a run may hold per particle, bytes: the set-up's f64 lattice sites (about
/// 60 B per particle, measured at the dry run's peak), the f32 state and the read-back copies
/// of positions and velocities, and the tracker's per-particle arrays, with room to spare.
pub const HOST_BYTES_PER_PARTICLE: u64 = 200;

/// Share of the machine's available memory a run may plan to use.
const HOST_MEMORY_SHARE: f64 = 0.8;

/// The size of a scene, counted from its geometry without building a lattice: what the dry
/// run prints and what every command checks before it allocates anything.
#[derive(Debug, Clone)]
pub struct Estimate {
    /// Ball particles (within a few per cent: sites inside a sphere) and plate particles (an
    /// upper bound: sites in the plate's box).
    pub ball: u64,
    pub plate: u64,
    /// GPU memory, all buffers, bytes.
    pub gpu_bytes: u64,
    /// The largest storage buffer: its name and bytes.
    pub largest: (crate::sim::buffers::Buf, u64),
    /// Host memory the run may hold, bytes ([`HOST_BYTES_PER_PARTICLE`] per particle).
    pub host_bytes: u64,
}

impl Estimate {
    pub fn particles(&self) -> u64 {
        self.ball + self.plate
    }

    /// Refuses a scene whose run would not fit the machine's available memory (when the
    /// machine says how much it has).
    pub fn check_host(&self, scene: &Scene) -> Result<(), SceneError> {
        let Some(avail) = available_memory() else { return Ok(()) };
        let allowed = (avail as f64 * HOST_MEMORY_SHARE) as u64;
        if self.host_bytes <= allowed {
            return Ok(());
        }
        Err(self.refusal(
            scene,
            format!(
                "it needs about {} of host memory ({HOST_BYTES_PER_PARTICLE} B per particle), more than the {} this machine allows a run ({:.0}% of the {} available)",
                crate::sim::plan::human_bytes(self.host_bytes),
                crate::sim::plan::human_bytes(allowed),
                100.0 * HOST_MEMORY_SHARE,
                crate::sim::plan::human_bytes(avail)
            ),
        ))
    }

    /// Refuses a scene whose buffers would not fit the adapter's limits: the largest storage
    /// buffer against the binding and buffer limits, and the dispatch size.
    pub fn check_adapter(&self, scene: &Scene, limits: &wgpu::Limits, adapter: &str) -> Result<(), SceneError> {
        let (allowed, max_groups) = crate::sim::plan::adapter_limits(limits);
        let (name, big) = self.largest;
        if big > allowed {
            // The neighbour list is the largest buffer (160 B per particle); without it the
            // largest is 16 B per particle.
            let hint = if name == crate::sim::buffers::NL_LIST {
                ", or set integrator.skin = 0 (no neighbour list: the cells are walked every step, about 80 B per particle)"
            } else {
                ""
            };
            return Err(self.refusal(
                scene,
                format!(
                    "its largest buffer (`{name}`, {}) exceeds the {} per storage buffer that adapter `{adapter}` allows ({} on the GPU in all){hint}",
                    crate::sim::plan::human_bytes(big),
                    crate::sim::plan::human_bytes(allowed),
                    crate::sim::plan::human_bytes(self.gpu_bytes)
                ),
            ));
        }
        let groups = self.particles().div_ceil(crate::sim::params::WG as u64);
        if groups > max_groups || self.particles() >= u32::MAX as u64 {
            return Err(self.refusal(
                scene,
                format!(
                    "it needs {groups} workgroups per pass, more than the {max_groups} adapter `{adapter}` can dispatch (or more particles than 32-bit indices count)"
                ),
            ));
        }
        Ok(())
    }

    fn refusal(&self, scene: &Scene, why: String) -> SceneError {
        SceneError {
            origin: scene.origin.clone(),
            line_col: None,
            key: Some("projectile.particles".into()),
            message: format!(
                "the scene cannot fit: about {} particles ({} ball, {} plate): {why}. Lower projectile.particles or the plate size (target.width_*, target.thickness_*)",
                self.particles(),
                self.ball,
                self.plate
            ),
        }
    }
}

/// The size of a scene's run, counted from its geometry alone (see [`Estimate`]): no lattice
/// is built and no buffer is allocated.
pub fn estimate(scene: &Scene) -> Estimate {
    let units = Units::from_scene(scene);
    let nn = scene.model.gamma;
    let h = nn / std::f64::consts::SQRT_2; // half the cube edge
    let d = units.from_mm(scene.projectile.diameter_mm);
    let r = 0.5 * d;
    let shape = scene.projectile.shape;
    let volume = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * shape.volume_over_sphere();
    let ball = (volume * lattice::density(nn)).round().max(1.0);
    let half_length = r * shape.length_diameters();
    // The plate's box as `lattice::plate_shifted` rounds it: (2 nw + 1)^2 sites per layer,
    // half of them on the lattice, nt + 1 layers.
    let nw = (0.5 * units.from_mm(scene.target.width_mm) / h).round().max(1.0);
    let nt = (units.from_mm(scene.target.thickness_mm) / h).round().max(1.0);
    let per_layer = (2.0 * nw + 1.0) * (2.0 * nw + 1.0);
    let plate = ((per_layer + 1.0) / 2.0).floor() * (nt + 1.0);
    let to_u64 = |x: f64| if x.is_finite() && x < 1.8e19 { x as u64 } else { u64::MAX / 4 };
    let (n_ball, n_plate) = (to_u64(ball), to_u64(plate));
    let n = n_ball.saturating_add(n_plate);
    let ext = Extents {
        plate_half_width: nw * h,
        plate_bottom: -nt * h,
        ball_low: -half_length,
        ball_high: half_length,
        n_ball,
        n_plate,
    };
    // The plan of a system without particles, its per-particle buffers scaled to n.
    let skeleton = assemble(scene, &units, &ext, Vec::new(), Vec::new());
    let plan = crate::sim::plan::Plan::new(&skeleton);
    let mut gpu_bytes = 0u64;
    let mut largest = (crate::sim::buffers::Buf::named(""), 0u64);
    for b in &plan.buffers {
        // A per-particle buffer of the skeleton (no particles) holds only what does not scale
        // with them (the neighbour list's padding slots per row of cells).
        let size = match b.per_particle {
            Some(pp) => pp.saturating_mul(n).saturating_add(b.size),
            None => b.size,
        };
        gpu_bytes = gpu_bytes.saturating_add(size);
        if b.kind == crate::sim::plan::BufferKind::Storage && size > largest.1 {
            largest = (b.name, size);
        }
    }
    Estimate { ball: n_ball, plate: n_plate, gpu_bytes, largest, host_bytes: n.saturating_mul(HOST_BYTES_PER_PARTICLE) }
}

/// The memory the machine has available now, bytes (Linux: MemAvailable of /proc/meminfo);
/// None elsewhere.
pub(crate) fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb.saturating_mul(1024))
}
