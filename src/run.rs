//! Running a scene to its end: the sample loop, the stop rules (settled depth, end time, step
//! limit), the stability guard, and the summary. Reports progress through a callback so the
//! CLI can draw a progress bar; writes no files (see `report`).

use std::sync::Arc;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::scene::{Integrator, Potential, Scene, StopRule};
use crate::sim::depth::{self, Depths};
use crate::sim::effects::{phases, profile, Column, Recorder};
use crate::sim::setup::Setup;
use crate::sim::Simulation;
use crate::units::impact_parameter;

/// Share of the run over which the settled criterion looks back (at least the window).
pub const SETTLE_SHARE: f64 = 0.2;
/// The largest displacement per step a fixed step may produce, a: beyond a quarter of the
/// lattice spacing per step the integration is no longer a trajectory (the adaptive step's
/// default bound is 0.02 a).
pub const FIXED_STEP_GUARD: f64 = 0.25;
/// Samples in the running median of the crater floor depth (see `depth::running_median`).
pub const MEDIAN_SAMPLES: usize = 5;
/// Default settle window, in ball transit times d/v.
pub const DEFAULT_SETTLE_TRANSITS: f64 = 8.0;
/// How long, in settle windows, the settled criterion must keep holding before the run stops.
/// A slow oscillation of the crater floor (phase IV, or a plate ringing) looks flat for a
/// while at each turning point; requiring the level to stay put for a further window means
/// the depth is flat over two windows, which a turning point of a ringing curve is not unless
/// its period is several windows long.
pub const SETTLE_HOLD_WINDOWS: f64 = 1.0;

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

/// One crater profile (the `crater_profile` effect): depth against radius at one time.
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

/// What the run's loop reports after each sample.
#[derive(Debug, Clone)]
pub struct Progress {
    pub sample: DepthSample,
    pub end_us: Option<f64>,
    pub steps_per_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum StopReason {
    Settled,
    EndTime,
    MaxSteps,
}

/// The run's summary (also written as summary.json).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    pub scene: String,
    pub metal: String,
    pub speed_m_s: f64,
    /// B = rho v^2 / H.
    pub b: f64,
    pub ball_particles_requested: u32,
    pub ball_particles: usize,
    pub plate_particles: usize,
    pub ball_diameter_mm: f64,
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
}

/// One sample's phase observables (the `phases` effect), physical units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PhaseRow {
    pub time_us: f64,
    pub phase: u8,
    pub front_mm: f64,
    pub rear_mm: f64,
    pub ball_momentum_kg_m_s: f64,
    pub contact_pressure_pa: f64,
    pub rear_speed_m_s: f64,
    pub front_speed_m_s: f64,
}

fn default_precision() -> String {
    "f32".into()
}

#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub summary: Summary,
    pub samples: Vec<DepthSample>,
    /// The phase detector's inputs and observables per sample (the `phases` effect only).
    pub phase_rows: Vec<PhaseRow>,
    /// Crater profiles, the last one at the end (the `crater_profile` effect only).
    pub profiles: Vec<ProfileSnapshot>,
    /// The columns the effects add to depth.csv (each sample's values in
    /// [`DepthSample::columns`]).
    pub columns: Vec<Column>,
    /// The effects' own output files: name and text.
    pub files: Vec<(&'static str, String)>,
}

fn describe_step(scene: &Scene) -> String {
    match scene.integrator {
        Integrator::Fixed { step_fraction } => format!("fixed, {step_fraction} T0"),
        Integrator::Adaptive { max_displacement, max_step_fraction } => {
            format!("adaptive, max displacement {max_displacement} a, cap {max_step_fraction} T0")
        }
    }
}

/// Runs a scene from its set-up until its stop rule is met.
pub fn run(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    setup: &Setup,
    on_progress: impl FnMut(&Progress),
) -> Result<RunOutcome> {
    run_observed(ctx, scene, setup, on_progress, None)
}

/// Something that looks at the simulation between samples (the renderer): called every
/// `every_steps` steps with the simulation, its time in µs and the latest depth sample, and
/// once more at the end (with `last = true`). It must not change the simulation.
/// How many times per sample a [`Watcher`] of the dumps or the frames is called: every
/// `sample_every / WATCHES_PER_SAMPLE` steps (at least every step).
pub const WATCHES_PER_SAMPLE: u64 = 5;

pub struct Watcher<'a> {
    pub every_steps: u64,
    pub watch: &'a mut dyn FnMut(&Simulation, f64, &DepthSample, bool) -> Result<()>,
}

/// A [`Tracker`]'s accumulated state (a checkpoint's part of it).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct TrackerState {
    pub raw: Vec<f64>,
    pub curve: Vec<(f64, f64)>,
    pub contact: Option<f64>,
    pub settled_since: Option<f64>,
    pub max_floor: (f64, f64),
    pub last: Option<(Depths, f64)>,
}

/// The host's half of a checkpoint: everything `run` has gathered up to a sample.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunState {
    pub tracker: TrackerState,
    pub samples: Vec<DepthSample>,
    pub profiles: Vec<ProfileSnapshot>,
    pub profile_base: Vec<profile::ProfilePoint>,
    /// The next profile's time, tau (None: no more profiles).
    pub next_profile: Option<f64>,
    pub phase_inputs: Vec<phases::PhaseInput>,
    pub phase_starts: phases::PhaseStarts,
    /// Wall time spent so far, s.
    pub wall_s: f64,
}

/// Checkpoints of a run: `save` is called with the host's and the device's state at the
/// first sample past every `every_us` of simulated time; `resume` starts from one.
pub struct Checkpointing<'a> {
    pub every_us: Option<f64>,
    pub resume: Option<(RunState, crate::sim::SimState)>,
    pub save: &'a mut dyn FnMut(&RunState, &crate::sim::SimState) -> Result<()>,
}

/// Turns the simulation's samples into [`DepthSample`]s and applies the stop rules: the
/// stability guards, the running median of the floor, contact, and the settled / end time /
/// step limit checks. One per run; `crater run`, `crater render` and the interactive explorer
/// all use it, so they measure depth the same way.
pub struct Tracker {
    units: crate::units::Units,
    probe: crate::sim::setup::ProbeConfig,
    step: crate::sim::setup::StepPolicy,
    lj_period: f64,
    step_text: String,
    d_mm: f64,
    end: Option<f64>,
    max_steps: u64,
    tolerance: Option<f64>,
    window: f64,
    raw: Vec<f64>,
    curve: Vec<(f64, f64)>,
    contact: Option<f64>,
    /// The first sample of the current unbroken stretch over which the settled criterion has
    /// held, tau.
    settled_since: Option<f64>,
    /// The largest running-median floor so far and its time, a and tau.
    max_floor: (f64, f64),
    /// The latest sample's depths (reduced units) and running-median floor, a.
    last: Option<(Depths, f64)>,
}

impl Tracker {
    pub fn new(scene: &Scene, setup: &Setup) -> Result<Self> {
        let units = setup.units;
        let probe = setup.system.probe.ok_or_else(|| Error::Gpu("a scene run needs the depth probe".into()))?;
        let transit = setup.info.ball_diameter / setup.info.speed;
        let (tolerance, window) = match scene.run.stop {
            StopRule::Settled { tolerance, window_us } => {
                (Some(tolerance), window_us.map(|w| units.from_us(w)).unwrap_or(DEFAULT_SETTLE_TRANSITS * transit))
            }
            StopRule::EndTime => (None, 0.0),
        };
        Ok(Self {
            units,
            probe,
            step: setup.system.step,
            lj_period: setup.info.lj_period,
            step_text: describe_step(scene),
            d_mm: scene.projectile.diameter_mm,
            end: scene.run.end_us.map(|us| units.from_us(us)),
            max_steps: scene.run.max_steps,
            tolerance,
            window,
            raw: Vec::new(),
            curve: Vec::new(),
            contact: None,
            settled_since: None,
            max_floor: (0.0, 0.0),
            last: None,
        })
    }

    /// Checks a sample against the stability guards and turns it into a depth sample (the
    /// floor as the running median of the last [`MEDIAN_SAMPLES`]).
    pub fn observe(&mut self, s: &crate::sim::Sample) -> Result<DepthSample> {
        let units = &self.units;
        let data = s.probe.as_ref().ok_or_else(|| Error::Gpu("depth probe returned nothing".into()))?;
        if data.nonfinite > 0 {
            return Err(Error::Unstable {
                step: s.steps,
                time_us: units.time_us(s.time),
                reason: format!(
                    "{} particles have non-finite positions or velocities (time step: {}); use a smaller time step",
                    data.nonfinite, self.step_text
                ),
            });
        }
        if let (Some(disp), crate::sim::setup::StepPolicy::Fixed { tau }) = (s.step_displacement, self.step) {
            if !(disp <= FIXED_STEP_GUARD) {
                return Err(Error::Unstable {
                    step: s.steps,
                    time_us: units.time_us(s.time),
                    reason: format!(
                        "the fixed step tau = {:.4e} µs ({:.4} T0) moves a particle {disp:.3} a in one step, more than {FIXED_STEP_GUARD} a; use a smaller integrator.step_fraction or the adaptive integrator",
                        units.time_us(tau),
                        tau / self.lj_period
                    ),
                });
            }
        }
        let dep = depth::analyse(&self.probe, data);
        self.raw.push(dep.floor);
        let floor = depth::running_median(&self.raw[self.raw.len().saturating_sub(MEDIAN_SAMPLES)..], MEDIAN_SAMPLES)
            .pop()
            .unwrap_or(dep.floor);
        if self.contact.is_none() && dep.front > 0.0 {
            self.contact = Some(s.time);
        }
        self.curve.push((s.time, floor));
        self.last = Some((dep, floor));
        if floor > self.max_floor.0 {
            self.max_floor = (floor, s.time);
        }
        let flat = match (self.tolerance, self.contact) {
            // Only once a whole window has passed since contact: before it, the floor is 0
            // because the ball fills the crater.
            (Some(tol), Some(tc)) => {
                s.time >= tc + self.window && depth::settled(&self.curve, tol, self.window, SETTLE_SHARE)
            }
            _ => false,
        };
        self.settled_since = if flat { self.settled_since.or(Some(s.time)) } else { None };
        let d_mm = self.d_mm;
        Ok(DepthSample {
            steps: s.steps,
            time_us: units.time_us(s.time),
            depth_mm: units.length_mm(floor),
            h_over_d: units.length_mm(floor) / d_mm,
            depth_raw_mm: units.length_mm(dep.floor),
            front_mm: units.length_mm(dep.front),
            front_over_d: units.length_mm(dep.front) / d_mm,
            surface_z_mm: units.length_mm(dep.surface_z),
            escaped: data.escaped,
            kinetic_j: s.energy.map(|e| units.energy_j(e.0)),
            potential_j: s.energy.map(|e| units.energy_j(e.1)),
            ..Default::default()
        })
    }

    /// What the tracker has accumulated, for a checkpoint.
    pub fn state(&self) -> TrackerState {
        TrackerState {
            raw: self.raw.clone(),
            curve: self.curve.clone(),
            contact: self.contact,
            settled_since: self.settled_since,
            max_floor: self.max_floor,
            last: self.last,
        }
    }

    /// Puts back what [`state`](Self::state) took.
    pub fn set_state(&mut self, s: TrackerState) {
        self.raw = s.raw;
        self.curve = s.curve;
        self.contact = s.contact;
        self.settled_since = s.settled_since;
        self.max_floor = s.max_floor;
        self.last = s.last;
    }

    /// The latest observed sample's depths (reduced units) and its running-median floor, a.
    pub fn last_depths(&self) -> Option<(Depths, f64)> {
        self.last
    }

    /// Whether the run should stop after the latest observed sample (taken at `steps`, `time`
    /// in tau), and why: settled first, then the end time, then the step limit.
    pub fn stop_reason(&self, steps: u64, time: f64) -> Option<StopReason> {
        if self.settled_since.is_some_and(|t0| time - t0 >= SETTLE_HOLD_WINDOWS * self.window) {
            return Some(StopReason::Settled);
        }
        if self.end.is_some_and(|e| time >= e) {
            return Some(StopReason::EndTime);
        }
        if steps >= self.max_steps {
            return Some(StopReason::MaxSteps);
        }
        None
    }

    /// The transient maximum of the crater floor depth (the running median) so far and when
    /// it was reached: (mm, µs).
    pub fn max_depth(&self) -> (f64, f64) {
        (self.units.length_mm(self.max_floor.0), self.units.time_us(self.max_floor.1))
    }

    /// When the depth reached its plateau, µs: the start of the look-back window at the first
    /// sample of the stretch over which the settled criterion held (None if it does not hold
    /// now).
    pub fn plateau_from_us(&self) -> Option<f64> {
        let t0 = self.settled_since?;
        Some(self.units.time_us(t0 - depth::lookback(self.window, SETTLE_SHARE, t0)))
    }

    /// Whether the projectile has touched the plate yet.
    pub fn in_contact(&self) -> bool {
        self.contact.is_some()
    }
}

/// [`run`], with a [`Watcher`] called between samples. The depth samples and stop rules are
/// the same with or without it.
pub fn run_observed(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    setup: &Setup,
    on_progress: impl FnMut(&Progress),
    watcher: Option<Watcher<'_>>,
) -> Result<RunOutcome> {
    run_inner(ctx, scene, setup, on_progress, watcher, None)
}

/// [`run`] with checkpoints (and from one): the outputs of a resumed run are bitwise those of
/// the uninterrupted run on the same adapter (the wall times aside).
pub fn run_checkpointed(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    setup: &Setup,
    on_progress: impl FnMut(&Progress),
    checkpointing: Checkpointing<'_>,
) -> Result<RunOutcome> {
    run_inner(ctx, scene, setup, on_progress, None, Some(checkpointing))
}

fn run_inner(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    setup: &Setup,
    mut on_progress: impl FnMut(&Progress),
    mut watcher: Option<Watcher<'_>>,
    mut checkpointing: Option<Checkpointing<'_>>,
) -> Result<RunOutcome> {
    let units = &setup.units;
    let sys = &setup.system;
    let probe = sys.probe.ok_or_else(|| Error::Gpu("a scene run needs the depth probe".into()))?;
    // What the effects record, each through its own recorder.
    let mut recorders: Vec<Box<dyn Recorder>> =
        sys.effects.iter().filter_map(|e| e.descriptor().recorder(setup)).collect();
    let columns: Vec<Column> = recorders.iter().flat_map(|r| r.columns().iter().copied()).collect();
    let raw_profile = |sim: &mut Simulation, surface_z: f64| -> Result<Option<Vec<profile::ProfilePoint>>> {
        let Some(reads) = sim.on_demand(profile::DEMAND)? else { return Ok(None) };
        let hist: Vec<u32> = reads.first().map(|(_, b)| bytemuck::pod_collect_to_vec(b)).unwrap_or_default();
        Ok(Some(profile::read(sys, &hist, surface_z)))
    };
    let mut profile_base: Vec<profile::ProfilePoint> = Vec::new();
    let take_profile =
        |sim: &mut Simulation, surface_z: f64, base: &[profile::ProfilePoint]| -> Result<Option<ProfileSnapshot>> {
            let Some(raw) = raw_profile(sim, surface_z)? else { return Ok(None) };
            let points = profile::relative(&raw, base)
                .iter()
                .map(|q| (units.length_mm(q.radius), units.length_mm(q.depth)))
                .collect();
            Ok(Some(ProfileSnapshot { time_us: units.time_us(sim.time()), points }))
        };
    let profile_every = scene.effect_params.profile_every_us.map(|us| units.from_us(us));
    let mut next_profile = profile_every.unwrap_or(f64::INFINITY);
    let mut profiles = Vec::new();
    let with_phases = sys.has_effect(crate::scene::Effect::Phases);
    let mut phase_inputs: Vec<phases::PhaseInput> = Vec::new();
    let mut phase_starts = phases::PhaseStarts::default();
    let nn = setup.info.nn;

    let transit = setup.info.ball_diameter / setup.info.speed;
    let mut tracker = Tracker::new(scene, setup)?;
    let start = Instant::now();
    let mut sim = Simulation::new(ctx.clone(), sys)?;
    let mut samples = Vec::new();
    let mut wall_before = 0.0;
    // Resuming: the state right after a checkpoint's sample; the loop goes on with the
    // advance that followed it.
    let mut resumed = false;
    if let Some((host, device)) = checkpointing.as_mut().and_then(|c| c.resume.take()) {
        sim.restore(&device)?;
        tracker.set_state(host.tracker);
        samples = host.samples;
        profiles = host.profiles;
        profile_base = host.profile_base;
        next_profile = host.next_profile.unwrap_or(f64::INFINITY);
        phase_inputs = host.phase_inputs;
        phase_starts = host.phase_starts;
        wall_before = host.wall_s;
        resumed = true;
    }
    let every_ck = checkpointing.as_ref().and_then(|c| c.every_us).map(|us| units.from_us(us));
    let mut next_ck = every_ck.map(|e| (sim.time() / e).floor() * e + e);
    let reason;
    loop {
        let signal = crate::files::interrupted();
        if signal != 0 {
            return Err(Error::Interrupted { signal });
        }
        if resumed {
            resumed = false;
        } else {
            let s = sim.sample()?;
            let mut ds = tracker.observe(&s)?;
            for r in &mut recorders {
                r.observe(&s, &mut ds);
            }
            let data = s.probe.as_ref().ok_or_else(|| Error::Gpu("depth probe returned nothing".into()))?;
            let (dep, floor) = tracker.last_depths().expect("a sample was just observed");
            if with_phases {
                if let Some(b) = s.effect_read("phase_total") {
                    let m: Vec<f32> = bytemuck::pod_collect_to_vec(b);
                    phase_inputs.push(phases::PhaseInput {
                        time: s.time,
                        front: dep.front,
                        rear: phases::rear_height(&probe, &data.ball_hist) - dep.surface_z,
                        momentum_z: m.first().copied().unwrap_or(0.0) as f64,
                        depth: floor,
                    });
                    phase_starts = phases::detect(&phase_inputs, setup.info.ball_diameter, nn, transit);
                    ds.phase = Some(phase_starts.at(s.time));
                }
            }
            if samples.is_empty() {
                // The intact plate's profile, the zero of every later one.
                profile_base = raw_profile(&mut sim, dep.surface_z)?.unwrap_or_default();
            }
            if s.time >= next_profile {
                if let Some(p) = take_profile(&mut sim, dep.surface_z, &profile_base)? {
                    profiles.push(p);
                }
                next_profile += profile_every.unwrap_or(f64::INFINITY);
            }
            let elapsed = start.elapsed().as_secs_f64();
            on_progress(&Progress {
                sample: ds.clone(),
                end_us: scene.run.end_us,
                steps_per_s: s.steps as f64 / elapsed,
            });
            samples.push(ds);

            if let Some(r) = tracker.stop_reason(s.steps, s.time) {
                reason = r;
                break;
            }
            if let (Some(t), Some(e), Some(c)) = (next_ck, every_ck, checkpointing.as_mut()) {
                if s.time >= t {
                    let host = RunState {
                        tracker: tracker.state(),
                        samples: samples.clone(),
                        profiles: profiles.clone(),
                        profile_base: profile_base.clone(),
                        next_profile: next_profile.is_finite().then_some(next_profile),
                        phase_inputs: phase_inputs.clone(),
                        phase_starts,
                        wall_s: wall_before + start.elapsed().as_secs_f64(),
                    };
                    let device = sim.snapshot()?;
                    (c.save)(&host, &device)?;
                    next_ck = Some((s.time / e).floor() * e + e);
                }
            }
        }
        let n = (sys.sample_every as u64).min(scene.run.max_steps - sim.steps());
        match watcher.as_mut() {
            None => sim.advance(n)?,
            Some(w) => {
                let sample = samples.last().cloned().expect("a sample was just pushed");
                let mut left = n;
                while left > 0 {
                    let k = w.every_steps.max(1).min(left);
                    sim.advance(k)?;
                    left -= k;
                    (w.watch)(&sim, units.time_us(sim.time()), &sample, false)?;
                }
            }
        }
    }
    let last = samples.last().cloned().expect("at least one sample");
    // The final profile, at the last sample's state (unless one was just taken there).
    if profiles.last().is_none_or(|p: &ProfileSnapshot| (p.time_us - last.time_us).abs() > 1e-9) {
        if let Some(p) = take_profile(&mut sim, units.from_mm(last.surface_z_mm), &profile_base)? {
            profiles.push(p);
        }
    }
    if let Some(w) = watcher.as_mut() {
        (w.watch)(&sim, units.time_us(sim.time()), &last, true)?;
    }
    let wall_s = wall_before + start.elapsed().as_secs_f64();
    let mut summary = summarise(scene, setup, &tracker, &last, reason, wall_s);
    summary.particle_steps_per_s = last.steps as f64 * sys.n() as f64 / wall_s;
    summary.adapter = ctx.adapter_name();
    summary.gpu_bytes = sim.plan().total_bytes();
    summary.phases = with_phases.then(|| PhaseTimes {
        contact_us: phase_starts.contact.map(|t| units.time_us(t)),
        quasi_steady_us: phase_starts.quasi_steady.map(|t| units.time_us(t)),
        inertial_us: phase_starts.inertial.map(|t| units.time_us(t)),
        oscillation_us: phase_starts.oscillation.map(|t| units.time_us(t)),
    });
    for r in &recorders {
        r.summarise(&last, &mut summary);
    }
    summary.crater_radius_mm = profiles.last().and_then(|p| p.crater_radius_mm());
    let obs = phases::observables(&phase_inputs, setup.info.ball_diameter, nn);
    let pressure_pa = units.energy_j / units.a_m.powi(3);
    let phase_rows = phase_inputs
        .iter()
        .zip(&obs)
        .map(|(x, o)| PhaseRow {
            time_us: units.time_us(x.time),
            phase: phase_starts.at(x.time),
            front_mm: units.length_mm(x.front),
            rear_mm: units.length_mm(x.rear),
            ball_momentum_kg_m_s: x.momentum_z * units.mass_kg * units.speed_m_s(1.0),
            contact_pressure_pa: o.pressure * pressure_pa,
            rear_speed_m_s: units.speed_m_s(o.rear_speed),
            front_speed_m_s: units.speed_m_s(o.front_speed),
        })
        .collect();
    let mut out = RunOutcome { summary, samples, profiles, phase_rows, columns, files: Vec::new() };
    out.files = recorders.iter().flat_map(|r| r.files(&out)).collect();
    Ok(out)
}

/// The summary of a run from its tracker and last sample: the scene's facts, the final and
/// deepest depths, the stop reason and its warnings. The GPU's figures (adapter, bytes, speed)
/// and the effects' summaries are left empty for the caller (`run::run` fills them; `crater
/// analyze` of a LAMMPS dump has none).
pub fn summarise(
    scene: &Scene,
    setup: &Setup,
    tracker: &Tracker,
    last: &DepthSample,
    reason: StopReason,
    wall_s: f64,
) -> Summary {
    let units = &setup.units;
    let d_mm = scene.projectile.diameter_mm;
    let mut warnings = scene.warnings.clone();
    let settled = reason == StopReason::Settled;
    if matches!(scene.run.stop, StopRule::Settled { .. }) && !settled {
        warnings.push(format!(
            "the depth did not settle within {} (stopped by {:?}); the final depth is the last sample",
            match reason {
                StopReason::MaxSteps => format!("run.max_steps = {}", scene.run.max_steps),
                _ => format!("run.end_us = {}", scene.run.end_us.unwrap_or(0.0)),
            },
            reason
        ));
    }
    if last.escaped > 0 {
        warnings
            .push(format!("{} particles left the grid (escaped ejecta); they fly free and are counted", last.escaped));
    }
    let p = &scene.projectile;
    Summary {
        scene: scene.name.clone(),
        metal: p.metal.name.clone(),
        speed_m_s: p.speed_m_s,
        b: impact_parameter(p.metal.density, p.speed_m_s, scene.target.metal.hardness_pa),
        ball_particles_requested: p.particles,
        ball_particles: setup.info.ball_particles,
        plate_particles: setup.info.plate_particles,
        ball_diameter_mm: d_mm,
        a_mm: units.a_m * 1e3,
        energy_j: units.energy_j,
        mass_kg: units.mass_kg,
        tau_us: units.tau_s * 1e6,
        kappa: match scene.model.binding {
            crate::scene::Binding::Kappa(k) => Some(k),
            crate::scene::Binding::EnergyJ(_) => None,
        },
        cutoff_a: scene.model.cutoff,
        potential: match scene.model.potential {
            Potential::Truncated => "truncated".into(),
            Potential::Shifted => "shifted".into(),
        },
        time_step: describe_step(scene),
        precision: scene.precision.name().to_string(),
        steps: last.steps,
        simulated_us: last.time_us,
        stop_reason: reason,
        settled,
        depth_mm: last.depth_mm,
        h_over_d: last.h_over_d,
        front_mm: last.front_mm,
        front_over_d: last.front_over_d,
        max_depth_mm: tracker.max_depth().0,
        max_h_over_d: tracker.max_depth().0 / d_mm,
        max_depth_us: tracker.max_depth().1,
        plateau_from_us: if settled { tracker.plateau_from_us() } else { None },
        impact_offset_a: setup.info.impact_offset,
        plate_thermal_j: None,
        plate_thermal_e: None,
        replicas: None,
        escaped: last.escaped,
        wall_s,
        particle_steps_per_s: 0.0,
        adapter: String::new(),
        gpu_bytes: 0,
        effects: setup.system.effects.iter().map(|e| e.name().to_string()).collect(),
        phases: None,
        ejecta: None,
        damage: None,
        crater_radius_mm: None,
        recorded: Recorded::new(),
        warnings,
    }
}
