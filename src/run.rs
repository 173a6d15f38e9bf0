//! Running a scene to its end: the sample loop, the stop rules (settled depth, end time, step
//! limit), the stability guard, and the summary. Reports progress through a callback so the
//! CLI can draw a progress bar; writes no files (see `report`).

use std::sync::Arc;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::scene::{Integrator, Potential, Scene, StopRule};
use crate::sim::depth;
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

/// One depth sample, in physical units (and h/d). `Default` is the state before any sample: an
/// intact plate at rest.
#[derive(Debug, Clone, Default, serde::Serialize)]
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
}

/// What the run's loop reports after each sample.
#[derive(Debug, Clone)]
pub struct Progress {
    pub sample: DepthSample,
    pub end_us: Option<f64>,
    pub steps_per_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum StopReason {
    Settled,
    EndTime,
    MaxSteps,
}

/// The run's summary (also written as summary.json).
#[derive(Debug, Clone, serde::Serialize)]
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
    pub escaped: u32,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub adapter: String,
    pub gpu_bytes: u64,
    pub warnings: Vec<String>,
}

pub struct RunOutcome {
    pub summary: Summary,
    pub samples: Vec<DepthSample>,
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
pub fn run(ctx: Arc<GpuContext>, scene: &Scene, setup: &Setup, on_progress: impl FnMut(&Progress)) -> Result<RunOutcome> {
    run_observed(ctx, scene, setup, on_progress, None)
}

/// Something that looks at the simulation between samples (the renderer): called every
/// `every_steps` steps with the simulation, its time in µs and the latest depth sample, and
/// once more at the end (with `last = true`). It must not change the simulation.
pub struct Watcher<'a> {
    pub every_steps: u64,
    pub watch: &'a mut dyn FnMut(&Simulation, f64, &DepthSample, bool) -> Result<()>,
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
        })
    }

    /// Whether the run should stop after the latest observed sample (taken at `steps`, `time`
    /// in tau), and why: settled first, then the end time, then the step limit.
    pub fn stop_reason(&self, steps: u64, time: f64) -> Option<StopReason> {
        if let (Some(tol), Some(tc)) = (self.tolerance, self.contact) {
            // Only once a whole window has passed since contact: before it, the floor is 0
            // because the ball fills the crater.
            if time >= tc + self.window && depth::settled(&self.curve, tol, self.window, SETTLE_SHARE) {
                return Some(StopReason::Settled);
            }
        }
        if self.end.is_some_and(|e| time >= e) {
            return Some(StopReason::EndTime);
        }
        if steps >= self.max_steps {
            return Some(StopReason::MaxSteps);
        }
        None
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
    mut on_progress: impl FnMut(&Progress),
    mut watcher: Option<Watcher<'_>>,
) -> Result<RunOutcome> {
    let units = &setup.units;
    let sys = &setup.system;
    let d_mm = scene.projectile.diameter_mm;
    let mut tracker = Tracker::new(scene, setup)?;
    let start = Instant::now();
    let mut sim = Simulation::new(ctx.clone(), sys)?;
    let mut samples = Vec::new();
    let reason;
    loop {
        let s = sim.sample()?;
        let ds = tracker.observe(&s)?;
        let elapsed = start.elapsed().as_secs_f64();
        on_progress(&Progress { sample: ds.clone(), end_us: scene.run.end_us, steps_per_s: s.steps as f64 / elapsed });
        samples.push(ds);
        if let Some(r) = tracker.stop_reason(s.steps, s.time) {
            reason = r;
            break;
        }
        let n = (sys.sample_every as u64).min(scene.run.max_steps - s.steps);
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
    if let Some(w) = watcher.as_mut() {
        (w.watch)(&sim, units.time_us(sim.time()), &last, true)?;
    }
    let wall_s = start.elapsed().as_secs_f64();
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
        warnings.push(format!("{} particles left the grid (escaped ejecta); they fly free and are counted", last.escaped));
    }
    let p = &scene.projectile;
    let summary = Summary {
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
        steps: last.steps,
        simulated_us: last.time_us,
        stop_reason: reason,
        settled,
        depth_mm: last.depth_mm,
        h_over_d: last.h_over_d,
        front_mm: last.front_mm,
        front_over_d: last.front_over_d,
        escaped: last.escaped,
        wall_s,
        particle_steps_per_s: last.steps as f64 * sys.n() as f64 / wall_s,
        adapter: ctx.adapter_name(),
        gpu_bytes: sim.plan().total_bytes(),
        warnings,
    };
    Ok(RunOutcome { summary, samples })
}
