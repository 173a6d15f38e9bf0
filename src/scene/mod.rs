//! Scene files: what to simulate, in physical units (mm, m/s, µs, kg/m³, Pa).
//!
//! A scene is a TOML file (see `scenes/*.toml` for commented examples). [`Scene::load`] parses
//! it, applies `--set key.path=value` overrides, checks every key against the schema in
//! [`schema`] and returns a fully resolved [`Scene`] (all defaults filled in) or a
//! [`SceneError`] that names the file, line, column, dotted key and what is allowed.
//! Non-fatal findings (a supersonic impact, ...) go to [`Scene::warnings`].

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::SceneError;

mod metals;
mod overrides;
pub mod schema;
mod suggest;
mod tree;
mod validate;

pub use metals::{builtin_metals, symbol, KGF_MM2_TO_PA};
pub use validate::ParamTable;

/// A fully resolved scene: every default filled in, every value range-checked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scene {
    /// Short name for reports and output folders (`name`); default: the file stem.
    pub name: String,
    /// Free text (`description`); default "".
    pub description: String,
    /// Where the scene came from: the path as given to [`Scene::load`], or the origin passed
    /// to [`Scene::from_toml_str`] (conventionally `<inline>`).
    pub origin: String,
    /// The ball (`[projectile]`).
    pub projectile: Projectile,
    /// The plate (`[target]`).
    pub target: Target,
    /// The interaction model (`[model]`).
    pub model: Model,
    /// Time stepping (`[integrator]`).
    pub integrator: Integrator,
    /// Floating-point precision of the integrator state (`integrator.precision`): `"f32"`
    /// (default) or `"f64"` (needs an adapter with 64-bit floats).
    pub precision: Precision,
    /// Neighbour-list skin in a (`integrator.skin`), range [0, 1], default 0.3: forces come
    /// from lists of the particles within cutoff + skin, rebuilt once some particle has moved
    /// more than half the skin; 0 bins the particles and walks the cells every step.
    pub skin: f64,
    /// When to stop (`[run]`).
    pub run: Run,
    /// How the crater depth is measured (`[measure]`).
    pub measure: Measure,
    /// Optional extra physics or diagnostics (`effects = [...]`); default none.
    pub effects: Vec<Effect>,
    /// Parameters of the effects (`[effect_params.NAME]`).
    pub effect_params: EffectParams,
    /// Where results go (`[output]`).
    pub output: Output,
    /// Frames of `crater render` (`[render]`).
    pub render: Render,
    /// Non-fatal findings, each a full sentence naming the key concerned (e.g. a projectile
    /// faster than the model's sound speed).
    pub warnings: Vec<String>,
}

/// A metal's bulk properties.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metal {
    /// Name as used in scene files (canonical: `steel`, not the alias `mild_steel`).
    pub name: String,
    /// Density in kg/m³ (`density_kg_m3`), range (0, 30000].
    pub density: f64,
    /// Hardness in Pa (`hardness_pa`, or `hardness_kgf_mm2` × 9.80665e6), > 0.
    pub hardness_pa: f64,
}

/// The ball.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Projectile {
    /// The ball's metal (`metal`: a built-in name or a key of `[metals]`); required.
    pub metal: Metal,
    /// Ball diameter in mm (`diameter_mm`), range (0, 1000], default 9.4.
    pub diameter_mm: f64,
    /// Requested number of ball particles (`particles`), range [13, 5e7], required. The lattice
    /// builder may end up with a slightly different count.
    pub particles: u32,
    /// Impact speed in m/s (`speed_m_s`), range (0, 20000], required.
    pub speed_m_s: f64,
    /// Start gap between the plate's top layer and the ball's lowest layer, in a (`gap_a`),
    /// range [-50, 50]; default just outside the cutoff (cutoff + 0.1). A gap inside the
    /// cutoff starts the ball interacting; one that puts particles closer than 0.85 a is
    /// refused at set-up as an overlap.
    pub gap_a: Option<f64>,
    /// Its shape (`shape`, "sphere" (default) or "cylinder", with `length_diameters`).
    #[serde(skip_serializing_if = "Shape::is_sphere")]
    pub shape: Shape,
    /// Angle of incidence from the plate's normal, degrees (`angle_deg`), range [0, 80],
    /// default 0. The velocity lies in the x-z plane, tilted towards +x, and the path meets
    /// the plate's centre.
    #[serde(skip_serializing_if = "is_zero")]
    pub angle_deg: f64,
}

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

/// The projectile's shape. A cylinder has the sphere's diameter d, its axis along the
/// velocity (z), and length L = `length_diameters` × d. `particles` keeps setting the
/// resolution: the lattice spacing and the particle mass are those of a sphere of diameter d
/// with that many particles, so a rod holds about 1.5 L/d times as many.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Shape {
    Sphere,
    Cylinder {
        /// L / d, range [0.5, 10].
        length_diameters: f64,
    },
}

impl Shape {
    pub fn is_sphere(&self) -> bool {
        matches!(self, Shape::Sphere)
    }
    /// The name used in scene files.
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Sphere => "sphere",
            Shape::Cylinder { .. } => "cylinder",
        }
    }
    /// The projectile's extent along its velocity over d: 1 for a sphere, L/d for a cylinder.
    pub fn length_diameters(&self) -> f64 {
        match self {
            Shape::Sphere => 1.0,
            Shape::Cylinder { length_diameters } => *length_diameters,
        }
    }
    /// Its volume over the sphere's of the same diameter (π d³/6): 1, or 1.5 L/d.
    pub fn volume_over_sphere(&self) -> f64 {
        match self {
            Shape::Sphere => 1.0,
            Shape::Cylinder { length_diameters } => 1.5 * length_diameters,
        }
    }
}

/// The plate, sizes resolved to mm.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Target {
    /// The plate's metal (`metal`); default: the projectile's metal.
    pub metal: Metal,
    /// Plate width in mm (`width_mm`, or `width_diameters` × ball diameter); default 4 ball
    /// diameters; at least 2 ball diameters.
    pub width_mm: f64,
    /// Plate thickness in mm (`thickness_mm`, or `thickness_diameters` × ball diameter);
    /// default 2 ball diameters; at least 1 ball diameter.
    pub thickness_mm: f64,
}

/// How strong a bond is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Binding {
    /// `kappa`: bond energy E = kappa · H_target · V_s / N (dimensionless), range (0, 100];
    /// the default, with kappa = [`schema::DEFAULT_KAPPA`].
    Kappa(f64),
    /// `energy_j`: bond energy E in joules, > 0.
    EnergyJ(f64),
}

/// The pair potential's form at the cutoff.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Potential {
    /// `"truncated"` (default, as in the paper): the potential is cut off at the cutoff radius.
    Truncated,
    /// `"shifted"`: the potential energy is shifted so that it is 0 at the cutoff radius.
    Shifted,
}

/// The rule for the bond energy between a ball and a plate particle of different metals
/// (`model.mixing`; docs/model.md, "Two metals"). Both bodies share the lattice spacing a, so
/// only the energies mix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Mixing {
    /// `"geometric"` (default; Berthelot): E_bp = sqrt(E_b E_p).
    Geometric,
    /// `"arithmetic"`: E_bp = (E_b + E_p) / 2.
    Arithmetic,
    /// `"harmonic"`: E_bp = 2 E_b E_p / (E_b + E_p).
    Harmonic,
}

impl Mixing {
    pub fn name(self) -> &'static str {
        match self {
            Mixing::Geometric => "geometric",
            Mixing::Arithmetic => "arithmetic",
            Mixing::Harmonic => "harmonic",
        }
    }
    /// The cross energy of two bodies' bond energies (any one unit).
    pub fn mix(self, e1: f64, e2: f64) -> f64 {
        match self {
            Mixing::Geometric => (e1 * e2).sqrt(),
            Mixing::Arithmetic => 0.5 * (e1 + e2),
            Mixing::Harmonic => 2.0 * e1 * e2 / (e1 + e2),
        }
    }
}

/// Precision of the integrator's state (`integrator.precision`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Precision {
    /// `"f32"` (default): positions, velocities and forces in 32-bit floats.
    F32,
    /// `"f64"`: positions and velocities are integrated in 64-bit floats (the velocity Verlet
    /// kicks and drift run in f64 on a 64-bit copy of the state); binning, forces, depth and
    /// rendering use the state rounded to f32. Needs the adapter's SHADER_F64.
    F64,
}

impl Precision {
    pub fn name(self) -> &'static str {
        match self {
            Precision::F32 => "f32",
            Precision::F64 => "f64",
        }
    }
}

/// The interaction model, in reduced units of the lattice spacing a.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Model {
    /// Interaction cutoff radius in units of a (`cutoff`), range [1.2, 4.0], default 2.1.
    pub cutoff: f64,
    /// `gamma`, dimensionless, range (0.8, 1.0], default 0.98.
    pub gamma: f64,
    /// `beta`, dimensionless, range (0.5, 1.5], default 1.0.
    pub beta: f64,
    /// The bond energy (`kappa` or `energy_j`); default `Kappa(DEFAULT_KAPPA)`.
    pub binding: Binding,
    /// `potential`: `"truncated"` (default) or `"shifted"`.
    pub potential: Potential,
    /// `mixing`: the cross-interaction rule for two metals, as given (`None`: not given, the
    /// default [`Mixing::Geometric`]; see [`Model::mixing_rule`]).
    pub mixing: Option<Mixing>,
}

impl Model {
    /// The mixing rule in force: the scene's, or the default (geometric).
    pub fn mixing_rule(&self) -> Mixing {
        self.mixing.unwrap_or(Mixing::Geometric)
    }
}

/// Time stepping (`[integrator]`, `kind` default `"adaptive"`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum Integrator {
    /// `kind = "fixed"`: a constant step.
    Fixed {
        /// Step as a fraction of the LJ oscillation period T0 (`step_fraction`), range (0, 0.5],
        /// default 0.02.
        step_fraction: f64,
    },
    /// `kind = "adaptive"` (default): the step shrinks so no particle moves too far.
    Adaptive {
        /// Bound on the largest displacement per step, in units of a (`max_displacement`),
        /// range (0, 0.5], default 0.02.
        max_displacement: f64,
        /// Cap on the step as a fraction of T0 (`max_step_fraction`), range (0, 0.5],
        /// default 0.05.
        max_step_fraction: f64,
    },
}

/// When a run ends (`stop`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub enum StopRule {
    /// `stop = "settled"` (default): stop when the crater depth stops changing.
    Settled {
        /// Relative change of the depth allowed over the window (`settle_tolerance`), range
        /// (0, 0.5], default 0.02.
        tolerance: f64,
        /// Length of the window in µs (`settle_window_us`), range (0, 1e6], optional (the
        /// simulation picks one when absent); never longer than `end_us`.
        window_us: Option<f64>,
    },
    /// `stop = "end_time"`: run until `end_us`.
    EndTime,
}

/// How long to run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Run {
    /// Simulated end time in µs (`end_us`), range (0, 1e6]; required for `EndTime`, an optional
    /// upper bound for `Settled`.
    pub end_us: Option<f64>,
    /// The stop rule (`stop`); default `Settled`.
    pub stop: StopRule,
    /// Hard limit on the number of steps (`max_steps`), range [1, 1e9], default 200000.
    pub max_steps: u64,
    /// Independent runs of the scene (`replicas`), range [1, 1000], default 1. Replica k
    /// differs only in the lateral impact point within one lattice cell, drawn from `seed`
    /// (see `sim::setup::impact_offset`); results are given as mean, standard deviation and
    /// standard error over replicas.
    pub replicas: u32,
    /// Seed of the replicas' impact points (`seed`), a whole number in [0, 2^53 - 1]. Absent:
    /// a single run (`replicas = 1`) hits the axis of a lattice column exactly, and several
    /// replicas draw from seed 1.
    pub seed: Option<u64>,
}

/// How the crater depth is measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Measure {
    /// Steps between depth samples (`sample_every`), range [1, 100000], default 50.
    pub sample_every: u32,
    /// Radius of the axial column used for the crater floor, in units of a (`column_radius`),
    /// range [0.5, 20], default 3.0.
    pub column_radius: f64,
    /// Share of the intact lattice density that counts as "filled" (`fill_fraction`), range
    /// (0, 1], default 0.5.
    pub fill_fraction: f64,
    /// Share of ball particles ignored below the projectile front (`front_quantile`), range
    /// [0, 0.2], default 0.01.
    pub front_quantile: f64,
    /// Where the crater floor is measured (`depth_probe`): in the axial column, or as the
    /// deepest point of a floor map over the whole plate. Default: the axis at normal
    /// incidence, the map at an angle.
    #[serde(skip_serializing_if = "DepthProbe::is_axis")]
    pub depth_probe: DepthProbe,
    /// A floor-map column deeper than this lies inside the crater (`map_edge_a`), a, range
    /// [0.2, 10], default 1.0; sets the crater's length and width.
    #[serde(skip_serializing_if = "is_default_edge")]
    pub map_edge_a: f64,
}

fn is_default_edge(x: &f64) -> bool {
    *x == schema::DEFAULT_MAP_EDGE_A
}

/// Where the depth probe finds the crater floor (`measure.depth_probe`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum DepthProbe {
    /// The thin column around the impact axis (`measure.column_radius`).
    Axis,
    /// The deepest of the columns of that size centred anywhere on the plate (a 2-D map of
    /// the floor); also gives the crater's length and width.
    Map,
}

impl DepthProbe {
    pub fn is_axis(&self) -> bool {
        matches!(self, DepthProbe::Axis)
    }
    pub fn name(&self) -> &'static str {
        match self {
            DepthProbe::Axis => "axis",
            DepthProbe::Map => "map",
        }
    }
}

/// Optional physics and diagnostics listed in `effects`; each is built and dispatched only
/// when named. Their keys live in `[effect_params.NAME]`. What each one is and does is its own
/// business (see `sim::effects`, whose table lists them).
pub use crate::sim::effects::Effect;

/// The absorbing layer's thickness, in lattice spacings or in ball diameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum AbsorbThickness {
    Lattice(f64),
    Diameters(f64),
}

impl AbsorbThickness {
    /// The thickness in a, for a ball `d` a wide.
    pub fn in_a(self, d: f64) -> f64 {
        match self {
            AbsorbThickness::Lattice(t) => t,
            AbsorbThickness::Diameters(k) => k * d,
        }
    }
}

/// Parameters of the effects (`[effect_params.NAME]`); each table is allowed only when its
/// effect is listed in `effects`. Defaults apply to effects listed without a table.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffectParams {
    /// `fixed_base.layers`: lattice layers at the plate's bottom held fixed, whole, [1, 100],
    /// default 2.
    pub fixed_base_layers: u32,
    /// Depth of the damping layer in from the plate's sides and bottom:
    /// `absorbing_boundary.thickness_a` in lattice spacings, (0, 100], default 4, or
    /// `thickness_diameters` in ball diameters, (0, 2] (at most one of the two).
    pub absorbing_thickness: AbsorbThickness,
    /// `absorbing_boundary.max_rate`: damping rate at the plate's outer faces, per bond
    /// period T0, (0, 50], default 7.
    pub absorbing_max_rate: f64,
    /// `absorbing_boundary.power`: the power of the layer's damping profile (rate s^power, s
    /// the depth into the layer over its thickness), range [1, 6], default 5.
    pub absorbing_power: f64,
    /// `damage.stretch`: a nearest-neighbour bond is broken once longer than `stretch` times
    /// its initial length, (1, 3], default 1.3 (past the LJ force maximum at 1.27 nn).
    pub damage_stretch: f64,
    /// `crater_profile.ring_width_a`: radial bin width, a, [0.25, 10], default 1.
    pub profile_ring_width_a: f64,
    /// `crater_profile.max_radius_diameters`: outer radius of the profile, in ball
    /// diameters, (0, 10], default 1.5 (never beyond the plate's half width).
    pub profile_max_radius_diameters: f64,
    /// `crater_profile.every_us`: also record the profile every this many µs, (0, 1e6];
    /// default none (only at the end).
    pub profile_every_us: Option<f64>,
    /// `ejecta.height_a`: a particle is ejecta when it is more than this above the plate's
    /// surface and moving away from it, a, [0, 100], default 3.
    pub ejecta_height_a: f64,
    /// The values of effects added from outside the crate (`sim::effects::add`), by
    /// `NAME.key`, as their `Descriptor::read_params` stores them (see [`EffectParams::set`]).
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub added: std::collections::BTreeMap<String, f64>,
}

impl EffectParams {
    /// Stores the value of an added effect's key (`NAME.key`).
    pub fn set(&mut self, effect: &str, key: &str, value: f64) {
        self.added.insert(format!("{effect}.{key}"), value);
    }

    /// The value an added effect stored for `key`, if the scene gave one.
    pub fn get(&self, effect: &str, key: &str) -> Option<f64> {
        self.added.get(&format!("{effect}.{key}")).copied()
    }
}

impl Default for EffectParams {
    fn default() -> Self {
        Self {
            fixed_base_layers: 2,
            absorbing_thickness: AbsorbThickness::Lattice(4.0),
            absorbing_max_rate: 7.0,
            absorbing_power: 5.0,
            damage_stretch: 1.3,
            profile_ring_width_a: 1.0,
            profile_max_radius_diameters: 1.5,
            profile_every_us: None,
            ejecta_height_a: 3.0,
            added: std::collections::BTreeMap::new(),
        }
    }
}

/// How `crater render` draws frames (`[render]`); command-line options override each key.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Render {
    /// Camera preset (`camera`): `"section"` (default), `"oblique"` or `"top"`.
    pub camera: String,
    /// An explicit camera (`camera_eye_mm`, `camera_target_mm`: [x, y, z] in mm, both or
    /// neither; `fov_deg` in [1, 120], default 30) that overrides the preset.
    pub explicit_camera: Option<ExplicitCamera>,
    /// Colour mode (`color`): `"body"` (default), `"speed"`, `"kinetic"`, `"displacement"`.
    pub color: String,
    /// Colour-map range (`range = [low, high]`): m/s, J or mm by mode; default automatic.
    pub range: Option<(f64, f64)>,
    /// Simulated time between frames (`every_us`), (0, 1e6] µs; default ~60 frames a run.
    pub every_us: Option<f64>,
    /// Frame size (`size = [width, height]`), each in [16, 8192] pixels; default [1280, 720].
    pub size: [u32; 2],
    /// Samples per pixel (`samples`): 4 (default, 4x multisampling) or 1 (none: jagged
    /// sphere edges, about two thirds of the frame cost on a software adapter).
    pub samples: u32,
    /// Cut-away plane (`cut`, default true; `cut_normal` [x, y, z], default [0, -1, 0], the
    /// side it points to is hidden; `cut_offset_mm`, default 0); `None` when `cut = false`.
    pub cut: Option<([f64; 3], f64)>,
}

/// A camera given by position and target, mm, and vertical field of view, degrees.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ExplicitCamera {
    pub eye_mm: [f64; 3],
    pub target_mm: [f64; 3],
    pub fov_deg: f64,
}

/// Where results go.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Output {
    /// Output folder (`[output] dir`), as written (relative paths are relative to the working
    /// directory); default none (the caller decides).
    pub dir: Option<PathBuf>,
}

/// A scene file's text: a regular file of at most [`crate::files::SCENE_MAX_BYTES`], in UTF-8;
/// anything else is refused as a scene error naming the file.
pub fn read_scene_text(path: &Path) -> Result<String, SceneError> {
    crate::files::read_text(path, "scene file", crate::files::SCENE_MAX_BYTES).map_err(|e| {
        let text = e.to_string();
        let prefix = format!("{}: ", path.display());
        SceneError {
            origin: path.display().to_string(),
            line_col: None,
            key: None,
            message: text.strip_prefix(&prefix).unwrap_or(&text).to_string(),
        }
    })
}

impl crate::units::Units {
    /// The units a scene fixes: its ball (diameter, requested particles), the plate's density
    /// (m, the plate particle's mass; the ball's too with one metal), the lattice's beta and
    /// gamma, and its binding (κ with the target's hardness, or E in joules); the rules are
    /// [`crate::units::Units::new`]'s.
    pub fn from_scene(scene: &Scene) -> Self {
        let p = &scene.projectile;
        let energy = match scene.model.binding {
            Binding::Kappa(kappa) => {
                crate::units::EnergyRule::Kappa { kappa, hardness_pa: scene.target.metal.hardness_pa }
            }
            Binding::EnergyJ(e) => crate::units::EnergyRule::Joules(e),
        };
        Self::new(
            p.diameter_mm,
            p.particles as f64,
            scene.model.beta,
            scene.model.gamma,
            scene.target.metal.density,
            energy,
        )
    }
}

impl Scene {
    /// Whether ball and plate are different metals (by name).
    pub fn two_metals(&self) -> bool {
        self.projectile.metal.name != self.target.metal.name
    }

    /// The ball's material in the plate's units when it is another metal than the plate's
    /// (`None` for one metal): its density and hardness over the plate's, and the cross energy
    /// of `model.mixing`. An explicit `model.energy_j` is the plate's E; the ball's is scaled
    /// by the hardness ratio, as κ H V_p would be.
    pub fn ball_material(&self) -> Option<crate::units::BallMaterial> {
        if !self.two_metals() {
            return None;
        }
        let (p, t) = (&self.projectile.metal, &self.target.metal);
        let energy = p.hardness_pa / t.hardness_pa;
        Some(crate::units::BallMaterial::new(p.density / t.density, energy, self.model.mixing_rule().mix(1.0, energy)))
    }
}

impl Scene {
    /// Reads, overrides and validates the scene file at `path`. `overrides` are
    /// `key.path=value` strings (`--set`), applied in order before validation.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Scene, SceneError> {
        let origin = path.display().to_string();
        let text = read_scene_text(path)?;
        Scene::from_toml_str(&text, &origin, overrides)
    }

    /// Like [`Scene::load`] for TOML text; `origin` names it in errors (e.g. `<inline>`) and
    /// its file stem is the default name.
    pub fn from_toml_str(text: &str, origin: &str, overrides: &[String]) -> Result<Scene, SceneError> {
        let doc = toml::de::DeTable::parse(text).map_err(|e| {
            let message = e.message().trim().to_string();
            SceneError {
                origin: origin.to_string(),
                line_col: e.span().map(|s| tree::line_col(text, s.start)),
                key: None,
                message: format!("TOML syntax error: {message}"),
            }
        })?;
        let mut root = tree::from_document(doc.get_ref());
        overrides::apply(&mut root, overrides)?;
        let default_name = Path::new(origin)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "scene".to_string());
        let ctx = validate::Ctx { origin, text };
        validate::scene(&ctx, &root, default_name)
    }

    /// The initial gap between the ball's lowest layer and the plate's top layer, a:
    /// `projectile.gap_a`, or just outside the cutoff (cutoff + [`schema::DEFAULT_GAP_BEYOND_CUTOFF`]).
    pub fn gap_a(&self) -> f64 {
        self.projectile.gap_a.unwrap_or(self.model.cutoff + schema::DEFAULT_GAP_BEYOND_CUTOFF)
    }

    /// The model's longitudinal sound speed in m/s: c_l = 9.30 · sqrt(E / m) with
    /// m = rho_projectile · V_s / N and E the bond energy (kappa · H_target · V_s / N, or
    /// `energy_j`), V_s = pi d³ / 6.
    /// The effects the run builds: those listed, plus `adaptive_step` when the integrator is
    /// adaptive (the way existing scenes name it), in the order of the effects' table
    /// ([`crate::sim::effects::known`]).
    pub fn active_effects(&self) -> Vec<Effect> {
        let adaptive = matches!(self.integrator, Integrator::Adaptive { .. });
        crate::sim::effects::known()
            .into_iter()
            .filter(|e| self.effects.contains(e) || (*e == Effect::AdaptiveStep && adaptive))
            .collect()
    }

    pub fn has_effect(&self, e: Effect) -> bool {
        self.active_effects().contains(&e)
    }

    pub fn sound_speed_m_s(&self) -> f64 {
        validate::sound_speed_m_s(&self.projectile, &self.target, &self.model)
    }
}

#[cfg(test)]
mod tests;
