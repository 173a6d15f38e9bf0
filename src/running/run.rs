//! Running a scene to its end: the sample loop, the stop rules (settled depth, end time, step
//! limit), the stability guard, and the summary. Reports progress through a callback so the
//! CLI can draw a progress bar; writes no files (see `report`).

use std::sync::Arc;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
pub use crate::record::{
    DamageSample, DepthSample, EjectaSample, PhaseTimes, Recorded, ReplicaStats, RunOutcome, StopReason, Summary,
};
use crate::scene::{Integrator, Potential, Scene, StopRule};
use crate::sim::depth::{self, Depths};
use crate::sim::effects::{self, Column, Effect, Observed, Recorder, States};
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

/// What the run's loop reports after each sample.
#[derive(Debug, Clone)]
pub struct Progress {
    pub sample: DepthSample,
    pub end_us: Option<f64>,
    pub steps_per_s: f64,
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
    /// The effects' host states: every known effect's keys, in table order (see
    /// [`Recorder::state`] and [`effects::Descriptor::idle_state`]).
    #[serde(flatten)]
    pub effects: States,
    /// Wall time spent so far, s.
    pub wall_s: f64,
    /// An effect's state could not be carried at this sample (see [`effects::carry`]), so no
    /// checkpoint is written of it. Never set in a checkpoint read back.
    #[serde(skip)]
    pub uncarried: bool,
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
    /// The latest sample's floor map, with the map probe (not carried by checkpoints: the
    /// next sample after a resume makes it again).
    last_map: Option<depth::MapFloor>,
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
            last_map: None,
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
        let (dep, map) = depth::analyse_with_map(&self.probe, data);
        self.last_map = map;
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

    /// The latest observed sample's floor map (the map probe only), a.
    pub fn last_map(&self) -> Option<depth::MapFloor> {
        self.last_map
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
    sys.probe.ok_or_else(|| Error::Gpu("a scene run needs the depth probe".into()))?;
    // What the effects record, each through its own recorder.
    let mut recorders: Vec<(Effect, Box<dyn Recorder>)> =
        sys.effects.iter().filter_map(|e| Some((*e, e.descriptor().recorder(scene, setup)?))).collect();
    // Then the floor map's, with the map probe.
    let map = sys.probe.and_then(|p| p.map).is_some();
    let columns: Vec<Column> =
        recorders.iter().flat_map(|r| r.1.columns()).chain(if map { MAP_COLUMNS } else { &[] }).copied().collect();
    let mut tracker = Tracker::new(scene, setup)?;
    let start = Instant::now();
    let mut sim = Simulation::new(ctx.clone(), sys)?;
    let mut samples = Vec::new();
    let mut wall_before = 0.0;
    // Resuming: the state right after a checkpoint's sample; the loop goes on with the
    // advance that followed it.
    let mut resumed = false;
    if let Some((host, device)) = checkpointing.as_mut().and_then(|c| c.resume.take()) {
        wall_before = restore(&mut sim, &mut tracker, &mut samples, &mut recorders, host, &device)?;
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
            let (depths, floor) = tracker.last_depths().expect("a sample was just observed");
            let mut at = Observed { sample: &s, depths, floor, first: samples.is_empty(), sim: &mut sim };
            for (_, r) in &mut recorders {
                r.observe(&mut at, &mut ds)?;
            }
            ds.columns.extend(tracker.last_map().iter().flat_map(|m| map_values(m, units)));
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
                    let wall_s = wall_before + start.elapsed().as_secs_f64();
                    save_checkpoint(c, &mut sim, &tracker, &samples, &recorders, wall_s)?;
                    next_ck = Some((s.time / e).floor() * e + e);
                }
            }
        }
        let n = (sys.sample_every as u64).min(scene.run.max_steps - sim.steps());
        advance_watched(&mut sim, n, watcher.as_mut(), samples.last(), units)?;
    }
    let last = samples.last().cloned().expect("at least one sample");
    for (_, r) in &mut recorders {
        r.finish(&mut sim, &last)?;
    }
    let ricochet = if measures_ricochet(scene, setup) { Some(ricochet_at_end(&sim, &tracker, setup)?) } else { None };
    if let Some(w) = watcher.as_mut() {
        (w.watch)(&sim, units.time_us(sim.time()), &last, true)?;
    }
    let wall_s = wall_before + start.elapsed().as_secs_f64();
    let mut summary = summarise(scene, setup, &tracker, &last, reason, wall_s);
    summary.particle_steps_per_s = last.steps as f64 * sys.n() as f64 / wall_s;
    summary.adapter = ctx.adapter_name();
    summary.gpu_bytes = sim.plan().total_bytes();
    for (_, r) in &recorders {
        r.summarise(&last, &mut summary);
    }
    (summary.ricochet_mass_fraction, summary.ricochet_momentum_fraction) =
        (ricochet.map(|r| r.0), ricochet.map(|r| r.1));
    let mut out = RunOutcome { summary, samples, columns, files: Vec::new() };
    out.files = recorders.iter().flat_map(|r| r.1.files(&out)).collect();
    Ok(out)
}

/// The floor map's depth.csv columns (the map probe only): the crater's length and width,
/// where its deepest point lies, and the axial column's floor of the same sample (see
/// `depth::MapFloor`).
pub const MAP_COLUMNS: &[Column] = &[
    Column { name: "crater_length", unit: "mm" },
    Column { name: "crater_width", unit: "mm" },
    Column { name: "deepest_x", unit: "mm" },
    Column { name: "deepest_y", unit: "mm" },
    Column { name: "axis_depth", unit: "mm" },
];

/// Puts a checkpoint's state back (the device's buffers, the tracker, the samples, the
/// recorders' states) and returns the wall time the run had taken until then, s.
fn restore(
    sim: &mut Simulation,
    tracker: &mut Tracker,
    samples: &mut Vec<DepthSample>,
    recorders: &mut [(Effect, Box<dyn Recorder>)],
    host: RunState,
    device: &crate::sim::SimState,
) -> Result<f64> {
    sim.restore(device)?;
    tracker.set_state(host.tracker);
    *samples = host.samples;
    for (_, r) in recorders.iter_mut() {
        r.set_state(&host.effects)?;
    }
    Ok(host.wall_s)
}

/// The values of [`MAP_COLUMNS`] for one sample's floor map, mm.
fn map_values(m: &depth::MapFloor, units: &crate::units::Units) -> [f64; 5] {
    [m.length, m.width, m.at[0], m.at[1], m.axis].map(|x| units.length_mm(x))
}

/// [`ricochet`] of the simulation's state, measured from the last sample's surface.
fn ricochet_at_end(sim: &Simulation, tracker: &Tracker, setup: &Setup) -> Result<(f64, f64)> {
    let surface_z = tracker.last_depths().map_or(0.0, |(d, _)| d.surface_z);
    let (pos, vel) = (sim.read_positions()?, sim.read_velocities()?);
    Ok(ricochet(&pos, &vel, surface_z, setup.system.cutoff, setup.info.speed))
}

/// Whether a run of the scene measures the ricochet: at an angle, or with the floor map
/// (summary.json's `ricochet_mass_fraction` and `ricochet_momentum_fraction`).
pub fn measures_ricochet(scene: &Scene, setup: &Setup) -> bool {
    setup.system.probe.and_then(|p| p.map).is_some() || scene.projectile.angle_deg > 0.0
}

/// The ricochet at the end of a run: the shares of the projectile's particles, and of its
/// initial momentum (`n_ball` particles at `speed`, a/tau), carried by those that leave
/// upwards: escaped, or higher than `cutoff` above the surface at `surface_z`, and moving up.
/// The momentum share is the magnitude of their summed momentum over the initial one.
pub fn ricochet(pos: &[[f32; 4]], vel: &[[f32; 4]], surface_z: f64, cutoff: f64, speed: f64) -> (f64, f64) {
    use crate::sim::params::flags;
    let ball = pos.iter().zip(vel).filter(|(x, _)| x[3] as u32 & flags::BALL != 0).map(|(x, v)| {
        let away = x[3] as u32 & flags::ESCAPED != 0 || f64::from(x[2]) > surface_z + cutoff;
        (away, [v[0], v[1], v[2]].map(f64::from))
    });
    ricochet_of(ball, speed)
}

/// [`ricochet`] of the projectile's particles given as (whether it is away: escaped, or above
/// the surface by more than the cutoff; its velocity, a/tau): the share of them that are away
/// and moving up, and the magnitude of their summed momentum over the initial one (as many
/// particles at `speed`). No particles give (0, 0).
pub fn ricochet_of(ball: impl IntoIterator<Item = (bool, [f64; 3])>, speed: f64) -> (f64, f64) {
    let (mut n_ball, mut n_up, mut p) = (0usize, 0usize, [0.0f64; 3]);
    for (away, v) in ball {
        n_ball += 1;
        if away && v[2] > 0.0 {
            n_up += 1;
            for k in 0..3 {
                p[k] += v[k];
            }
        }
    }
    if n_ball == 0 {
        return (0.0, 0.0);
    }
    let p_up = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    (n_up as f64 / n_ball as f64, p_up / (n_ball as f64 * speed))
}

/// Writes a checkpoint of the run as it stands after a sample: the host's state (tracker,
/// samples, the effects' states, wall time so far) and the device's.
fn save_checkpoint(
    c: &mut Checkpointing<'_>,
    sim: &mut Simulation,
    tracker: &Tracker,
    samples: &[DepthSample],
    recorders: &[(Effect, Box<dyn Recorder>)],
    wall_s: f64,
) -> Result<()> {
    let (effects, uncarried) = effect_states(recorders);
    let host = RunState { tracker: tracker.state(), samples: samples.to_vec(), effects, wall_s, uncarried };
    let device = sim.snapshot()?;
    (c.save)(&host, &device)
}

/// Advances `n` steps; with a watcher, in its strides, showing it the state after each with
/// the latest sample.
fn advance_watched(
    sim: &mut Simulation,
    n: u64,
    watcher: Option<&mut Watcher<'_>>,
    latest: Option<&DepthSample>,
    units: &crate::units::Units,
) -> Result<()> {
    let Some(w) = watcher else { return sim.advance(n) };
    let sample = latest.cloned().expect("a sample was just pushed");
    let mut left = n;
    while left > 0 {
        let k = w.every_steps.max(1).min(left);
        sim.advance(k)?;
        left -= k;
        (w.watch)(sim, units.time_us(sim.time()), &sample, false)?;
    }
    Ok(())
}

/// The effects' host states for a checkpoint: every known effect's keys in table order, from
/// its recorder when the run has one and its idle state when not; and whether a recorder's
/// state could not be carried.
fn effect_states(recorders: &[(Effect, Box<dyn Recorder>)]) -> (States, bool) {
    let mut states = Vec::new();
    let mut uncarried = false;
    for e in effects::known() {
        let state = match recorders.iter().find(|(r, _)| *r == e) {
            Some((_, r)) => r.state().unwrap_or_else(|| {
                uncarried = true;
                Vec::new()
            }),
            None => e.descriptor().idle_state(),
        };
        states.extend(state.into_iter().map(|(k, v)| (k.to_string(), v)));
    }
    (States(states), uncarried)
}

/// The summary's account of two metals (`None` for one).
fn two_metals(scene: &Scene, units: &crate::units::Units) -> Option<crate::record::TwoMetals> {
    let m = scene.ball_material()?;
    let t = &scene.target.metal;
    Some(crate::record::TwoMetals {
        target_metal: t.name.clone(),
        mixing: scene.model.mixing_rule().name().to_string(),
        density_ratio: m.mass,
        hardness_ratio: m.energy,
        cross_energy_ratio: m.cross_energy,
        b_target: impact_parameter(t.density, scene.projectile.speed_m_s, t.hardness_pa),
        ball_mass_kg: m.mass * units.mass_kg,
        ball_energy_j: m.energy * units.energy_j,
        cross_energy_j: m.cross_energy * units.energy_j,
    })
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
    let map = tracker.last_map();
    Summary {
        scene: scene.name.clone(),
        metal: p.metal.name.clone(),
        two_metals: two_metals(scene, units),
        speed_m_s: p.speed_m_s,
        b: impact_parameter(p.metal.density, p.speed_m_s, scene.target.metal.hardness_pa),
        ball_particles_requested: p.particles,
        ball_particles: setup.info.ball_particles,
        plate_particles: setup.info.plate_particles,
        ball_diameter_mm: d_mm,
        shape: (!p.shape.is_sphere()).then(|| p.shape.name().to_string()),
        length_diameters: (!p.shape.is_sphere()).then(|| p.shape.length_diameters()),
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
        h_over_l: (!p.shape.is_sphere()).then(|| last.h_over_d / p.shape.length_diameters()),
        angle_deg: (p.angle_deg > 0.0).then_some(p.angle_deg),
        depth_probe: map.map(|_| "map".to_string()),
        crater_length_d: map.map(|m| units.length_mm(m.length) / d_mm),
        crater_width_d: map.map(|m| units.length_mm(m.width) / d_mm),
        deepest_at_d: map.map(|m| m.at.map(|x| units.length_mm(x) / d_mm)),
        axis_h_over_d: map.map(|m| units.length_mm(m.axis) / d_mm),
        ricochet_mass_fraction: None,
        ricochet_momentum_fraction: None,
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
