//! What a run records, as plain data: the depth samples, the summary (summary.json), the
//! effects' depth.csv columns and files. It sits below both the run loop and the effects,
//! which fill it (`run` re-exports it), and imports neither.

/// One column an effect adds to depth.csv: written as `NAME_UNIT` (`ball_pz_kg_m_s`), one
/// value per sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Column {
    pub name: &'static str,
    /// The unit, in the file names' spelling (`mm`, `us`, `kg_m_s`, `j`).
    pub unit: &'static str,
}

impl Column {
    /// The column's header in depth.csv.
    pub fn header(&self) -> String {
        format!("{}_{}", self.name, self.unit)
    }
}

/// One depth sample, in physical units (and h/d). `Default` is the state before any sample: an
/// intact plate at rest.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct DepthSample {
    pub steps: u64,
    pub time_us: f64,
    /// Crater floor depth below the plate's surface, mm, and over the ball diameter: the
    /// running median of the last MEDIAN_SAMPLES raw values.
    pub depth_mm: f64,
    pub h_over_d: f64,
    /// The raw crater floor depth of this sample alone, mm.
    pub depth_raw_mm: f64,
    /// Projectile-front depth below the surface, mm (negative before contact), and over d.
    pub front_mm: f64,
    pub front_over_d: f64,
    /// Height of the plate's undisturbed surface (it recoils), mm.
    pub surface_z_mm: f64,
    pub escaped: u32,
    /// Kinetic and potential energy, J (the `energy` effect only).
    pub kinetic_j: Option<f64>,
    pub potential_j: Option<f64>,
    /// The impact's phase at this sample, 0 (before contact) to 4, as far as it is known
    /// yet (the `phases` effect only).
    pub phase: Option<u8>,
    /// Ejecta (the `ejecta` effect only).
    pub ejecta: Option<EjectaSample>,
    /// Broken bonds and the damaged zone (the `damage` effect only).
    pub damage: Option<DamageSample>,
    /// Mean thermal kinetic energy per plate particle in the plate's frame, E (the
    /// `temperature` effect only).
    pub plate_thermal_e: Option<f64>,
    /// The values of the effects' depth.csv columns ([`RunOutcome::columns`]), in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub columns: Vec<f64>,
}

/// Particles thrown above the surface, physical units.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EjectaSample {
    pub count: u32,
    pub mass_kg: f64,
    /// Summed momentum, kg m/s: its upward component and its magnitude.
    pub momentum_z_kg_m_s: f64,
    pub momentum_kg_m_s: f64,
}

/// Damage, physical units.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DamageSample {
    /// Particles with at least one broken nearest-neighbour bond.
    pub damaged_particles: u32,
    pub broken_bonds: u32,
    /// The damaged zone's depth below the surface near the axis and radius near the surface.
    pub zone_depth_mm: f64,
    pub zone_radius_mm: f64,
}

/// Start times of the impact's phases, µs (`None`: not found in the run).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseTimes {
    pub contact_us: Option<f64>,
    pub quasi_steady_us: Option<f64>,
    pub inertial_us: Option<f64>,
    pub oscillation_us: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum StopReason {
    Settled,
    EndTime,
    MaxSteps,
}

/// A ball of another metal than the plate's, in summary.json.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TwoMetals {
    pub target_metal: String,
    /// `model.mixing`: "geometric", "arithmetic" or "harmonic".
    pub mixing: String,
    /// Ball over plate: density ρ_p/ρ_t and hardness H_p/H_t (the ball particle's mass and
    /// bond energy in the plate's units).
    pub density_ratio: f64,
    pub hardness_ratio: f64,
    /// The ball-plate bond energy over the plate's, E_bp/E_t (the mixing rule's).
    pub cross_energy_ratio: f64,
    /// B_t = ρ_t v² / H_t, the plate's own impact parameter (`b` is ρ_p v² / H_t).
    pub b_target: f64,
    /// A ball particle's mass, kg, and the ball-ball and ball-plate bond energies, J
    /// (`mass_kg` and `energy_j` are the plate's).
    pub ball_mass_kg: f64,
    pub ball_energy_j: f64,
    pub cross_energy_j: f64,
}

/// The run's summary (also written as summary.json).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub scene: String,
    /// The projectile's metal (the plate's too unless `two_metals` names another).
    pub metal: String,
    /// Ball and plate of different metals: the plate's metal and how the two differ (absent
    /// for one metal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub two_metals: Option<TwoMetals>,
    pub speed_m_s: f64,
    /// B = rho v^2 / H: the projectile's density over the target's hardness (the paper's B
    /// with one metal).
    pub b: f64,
    pub ball_particles_requested: u32,
    pub ball_particles: usize,
    pub plate_particles: usize,
    pub ball_diameter_mm: f64,
    /// The projectile's shape when it is not a sphere ("cylinder") and its length over d
    /// (both absent for a sphere).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shape: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub length_diameters: Option<f64>,
    pub a_mm: f64,
    pub energy_j: f64,
    pub mass_kg: f64,
    pub tau_us: f64,
    pub kappa: Option<f64>,
    pub cutoff_a: f64,
    pub potential: String,
    pub time_step: String,
    /// Precision of the integrator state, "f32" or "f64" (summaries written before it existed
    /// read as "f32").
    #[serde(default = "default_precision")]
    pub precision: String,
    pub steps: u64,
    pub simulated_us: f64,
    pub stop_reason: StopReason,
    pub settled: bool,
    /// Final crater floor depth, mm, and h/d.
    pub depth_mm: f64,
    pub h_over_d: f64,
    /// The final depth over the projectile's length, h/L (a cylinder only: h/d over L/d).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub h_over_l: Option<f64>,
    /// The angle of incidence from the normal, degrees (absent at normal incidence).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_deg: Option<f64>,
    /// "map" when the floor is the floor map's deepest point (`measure.depth_probe`; absent
    /// for the axial column), with the map's findings at the end, over d: the crater's length
    /// along the plane of incidence (x) and width across it (y), and where its deepest point
    /// lies from the plate's centre (x, y).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_probe: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crater_length_d: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crater_width_d: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub deepest_at_d: Option<[f64; 2]>,
    /// With the floor map: the axial column's floor at the last sample over d (the raw value,
    /// as the axial probe finds it, for comparison with the map's deepest point).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis_h_over_d: Option<f64>,
    /// Ricochet (at an angle or with the floor map): the shares of the projectile's particles
    /// and of its impact momentum that leave upwards at the end (above the plate by more than
    /// the cutoff, or escaped, and moving up), the momentum as the magnitude of theirs over
    /// the projectile's initial momentum.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ricochet_mass_fraction: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ricochet_momentum_fraction: Option<f64>,
    /// Final projectile-front depth, mm, and over d.
    pub front_mm: f64,
    pub front_over_d: f64,
    /// The transient maximum of the crater floor depth (running median), mm, over d, and when
    /// it was reached, µs.
    #[serde(default)]
    pub max_depth_mm: f64,
    #[serde(default)]
    pub max_h_over_d: f64,
    #[serde(default)]
    pub max_depth_us: f64,
    /// When the settled depth's plateau began, µs (settled runs only).
    #[serde(default)]
    pub plateau_from_us: Option<f64>,
    /// The lateral impact point in the plate's lattice, a (see `sim::setup::impact_offset`).
    #[serde(default)]
    pub impact_offset_a: [f64; 2],
    /// The mean thermal kinetic energy per plate particle in the plate's frame at the end, J
    /// and in E (the `temperature` effect only).
    #[serde(default)]
    pub plate_thermal_j: Option<f64>,
    #[serde(default)]
    pub plate_thermal_e: Option<f64>,
    /// Over the replicas of a scene run with `run.replicas > 1` (absent for one run): their
    /// number, the mean, standard deviation and standard error of the final h/d and front/d,
    /// and each replica's value. The single-run fields above then hold the replica means
    /// (depth, front, h/d, escaped, steps, simulated time), and `settled` is true only if every
    /// replica settled.
    #[serde(default, skip_serializing_if = "Option::is_none", flatten)]
    pub replicas: Option<ReplicaStats>,
    pub escaped: u32,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub adapter: String,
    pub gpu_bytes: u64,
    /// The effects the run built (`adaptive_step` included with the adaptive step).
    #[serde(default)]
    pub effects: Vec<String>,
    /// Phase start times (the `phases` effect only).
    pub phases: Option<PhaseTimes>,
    /// Final ejecta and damage (their effects only).
    pub ejecta: Option<EjectaSample>,
    pub damage: Option<DamageSample>,
    /// The final crater's radius at the surface, mm (the `crater_profile` effect only).
    pub crater_radius_mm: Option<f64>,
    /// The keys the effects add through their recorders (see `sim::effects::Recorder`), by
    /// name; none for the built-in effects, whose keys are the fields above.
    #[serde(flatten)]
    pub recorded: Recorded,
    pub warnings: Vec<String>,
}

/// Summary keys added by the effects: name and value, in key order.
pub type Recorded = std::collections::BTreeMap<String, serde_json::Value>;

/// Statistics over a scene's replicas (see [`Summary::replicas`]).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReplicaStats {
    pub replicas: u32,
    pub seed: u64,
    /// Replicas that settled (the means and errors cover every replica, settled or not; the
    /// sweep and the calibration use a set only when all settled).
    pub replicas_settled: u32,
    pub h_over_d_mean: f64,
    /// Sample standard deviation (n - 1); None for one replica.
    pub h_over_d_std: Option<f64>,
    pub h_over_d_stderr: Option<f64>,
    pub replica_h_over_d: Vec<f64>,
    pub front_over_d_mean: f64,
    pub front_over_d_std: Option<f64>,
    pub front_over_d_stderr: Option<f64>,
    pub replica_front_over_d: Vec<f64>,
    pub max_h_over_d_mean: f64,
    pub max_h_over_d_stderr: Option<f64>,
    pub replica_settled: Vec<bool>,
    pub replica_offsets_a: Vec<[f64; 2]>,
    pub replica_wall_s: Vec<f64>,
    /// The standard errors of the floor map's and the ricochet's means (the summary's fields
    /// of those names hold the means), where the runs have them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crater_length_d_stderr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub crater_width_d_stderr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis_h_over_d_stderr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ricochet_mass_fraction_stderr: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ricochet_momentum_fraction_stderr: Option<f64>,
}

fn default_precision() -> String {
    "f32".into()
}

#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub summary: Summary,
    pub samples: Vec<DepthSample>,
    /// The columns the effects add to depth.csv (each sample's values in
    /// [`DepthSample::columns`]).
    pub columns: Vec<Column>,
    /// The effects' own output files: name and text.
    pub files: Vec<(&'static str, String)>,
}
