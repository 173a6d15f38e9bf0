//! The explorer's state without a window: the live run (simulation, depth tracker, samples),
//! the play / pause / step / reset / rebuild controls, steps per frame (fixed, or automatic to
//! keep the window responsive), the view settings and camera, and captures (a still of the
//! view, a PNG sequence at a simulated-time interval). The panel edits it and sends
//! [`Action`]s; the window only draws what [`Explorer::draw`] renders. Tests drive it
//! directly, with a device but no window.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;

use super::camera::OrbitCamera;
use super::params::{self, SceneParams};
use crate::campaign::reference::ReferenceCurve;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::gpu::GpuContext;
use crate::render::job::{overlay_for, scene_bounds, view_for, FrameOptions};
use crate::render::output::{encode_png, write_animation, FrameReader, PngWriter};
use crate::render::{ColorMode, Particles, Preset, Renderer, View};
use crate::replay::{Mark, Player};
use crate::run::{DepthSample, StopReason, Tracker};
use crate::scene::{Effect, Scene};
use crate::sim::effects::energy;
use crate::sim::setup::{self, Setup};
use crate::sim::Simulation;
use crate::units::impact_parameter;

/// The window's frame time the pacing aims for between drawings of the particle view: 13
/// frames per second, so that with a slower frame for each drawing the panel stays above 10
/// whatever a step costs.
pub const PANEL_FRAME_S: f64 = 0.075;
/// A drawing of the particle view that costs more than this share of a frame is made only
/// every [`VIEW_INTERVAL_S`]; the frames between show the last drawing and give their time to
/// the simulation.
pub const CHEAP_DRAW_SHARE: f64 = 0.25;
/// While the particle view changes it is redrawn at least this often: 4 times a second.
pub const VIEW_INTERVAL_S: f64 = 0.25;
/// Bounds of the steps per frame (automatic or set).
pub const MAX_STEPS_PER_FRAME: u64 = 20_000;

/// How many steps each frame advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepsMode {
    /// As many as fit the frame's budget for the simulation (see [`Explorer::tick`]).
    Auto,
    Fixed(u64),
}

/// What the panel's buttons and the keys ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Play,
    Pause,
    TogglePlay,
    /// One simulation step (pauses first).
    Step,
    /// Restart the current scene from t = 0.
    Reset,
    /// Apply the panel's scene parameters and restart.
    Rebuild,
    /// Save the current view as a PNG.
    SaveView,
    /// Start or stop recording a PNG sequence.
    ToggleRecord,
    Preset(Preset),
    /// Fit the scene again, keeping the viewing direction.
    Refit,
    /// One recorded frame back (a replay; pauses first).
    StepBack,
}

/// Colour, range, cut-away and preset of the view, in physical units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSettings {
    pub color: ColorMode,
    /// `None`: automatic (0 to the impact's value). Else m/s, J or mm by mode.
    pub range: Option<(f64, f64)>,
    pub cut: bool,
    pub cut_normal: Vec3,
    /// Offset of the cut plane along its normal, mm.
    pub cut_offset_mm: f64,
    /// The last preset chosen.
    pub preset: Preset,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct DrawnKey {
    size: [u32; 2],
    generation: u64,
    steps: u64,
    /// The recorded frame shown (a replay).
    frame: Option<usize>,
    samples: usize,
    camera: OrbitCamera,
    view: ViewSettings,
}

struct Recording {
    dir: PathBuf,
    every_us: f64,
    next_us: f64,
    size: [u32; 2],
    reader: FrameReader<PathBuf>,
    writer: PngWriter,
    index: u32,
    /// Simulated time per step lately, µs (to land frames on the first step past their time).
    step_us: Option<f64>,
}

/// Frame and throughput figures for the readout, refreshed about twice a second.
#[derive(Debug, Clone, Copy, Default)]
pub struct Stats {
    pub fps: f64,
    pub particle_steps_per_s: f64,
    /// Wall time per simulation step (smoothed), s.
    pub step_s: f64,
    /// The automatic steps per frame now in use.
    pub auto_steps: u64,
    /// Steps the last frame took.
    pub last_steps: u64,
    /// Drawings of the particle view per second (at most `fps`).
    pub view_fps: f64,
    /// Wall time of one drawing of the particle view (smoothed), s.
    pub draw_s: f64,
    /// Drawings of the particle view since the start.
    pub draws: u64,
    window_start: Option<Instant>,
    window_frames: u32,
    window_steps: u64,
    window_draws: u32,
    last_frame: Option<Instant>,
    last_draw: Option<Instant>,
}

pub struct Explorer {
    ctx: Arc<GpuContext>,
    text: String,
    origin: String,
    base_set: Vec<String>,
    pub scene: Scene,
    pub setup: Setup,
    pub(super) run: Run,
    pub samples: Vec<DepthSample>,
    /// The run's marks (contact, deepest, settled, phases) where a recording has them.
    pub marks: Vec<Mark>,
    /// Where a replay's depth curve comes from; None while the frames are being analysed.
    pub depth_source: Option<String>,
    pub(super) depth_pending: Option<std::sync::mpsc::Receiver<Result<crate::replay::Depth>>>,
    /// The panel's (maybe not yet applied) scene values.
    pub params: SceneParams,
    pub metals: Vec<String>,
    pub playing: bool,
    pub steps_mode: StepsMode,
    /// Pause when the scene's stop rule (settled, end time, step limit) is first met.
    pub pause_at_stop: bool,
    /// The stop rule met, and when (µs); the run may go on past it.
    pub stopped: Option<(StopReason, f64)>,
    pub view: ViewSettings,
    pub camera: OrbitCamera,
    /// Width / height of the view, for presets and refits (see [`Explorer::set_aspect`]).
    pub aspect: f32,
    /// The camera as the last preset or refit left it: while the user has not moved it, a
    /// new aspect fits the scene again.
    fitted: Option<OrbitCamera>,
    /// Resolution of the drawn view relative to the window's pixels, [0.25, 1].
    pub render_scale: f32,
    /// Where stills and recordings go.
    pub out_dir: PathBuf,
    /// Simulated time between recorded frames, µs.
    pub record_every_us: f64,
    recording: Option<Recording>,
    /// The last message for the user (saved a file, stop rule met), and the last error.
    pub status: Option<String>,
    pub error: Option<String>,
    renderer: Option<Renderer>,
    /// What the renderer's target shows now; an unchanged view is not drawn again.
    drawn: Option<DrawnKey>,
    /// Counts restarts, so that a new run at step 0 is never mistaken for the old one.
    generation: u64,
    pub stats: Stats,
    pub reference: ReferenceCurve,
}

/// What the explorer shows: a live run, or a recorded one played back.
pub(super) enum Run {
    Live { sim: Box<Simulation>, tracker: Box<Tracker> },
    Replay(Box<Player>),
}

fn next_free(dir: &Path, stem: &str, ext: &str) -> PathBuf {
    (1..)
        .map(|k| dir.join(format!("{stem}_{k:04}{ext}")))
        .find(|p| !p.exists())
        .unwrap_or_else(|| dir.join(format!("{stem}{ext}")))
}

/// A live run of one scene: the explorer always keeps the initial sites (the `displacement`
/// effect, 16 B per particle, no pass), so every colour mode is available.
/// The scene and set-up an explorer is assembled around.
struct Live0 {
    scene: Scene,
    setup: Setup,
}

struct Live {
    scene: Scene,
    setup: Setup,
    sim: Simulation,
    tracker: Tracker,
    first: DepthSample,
}

fn start(ctx: &Arc<GpuContext>, mut scene: Scene) -> Result<Live> {
    if !scene.effects.contains(&Effect::Displacement) {
        scene.effects.push(Effect::Displacement);
    }
    let setup = setup::build(&scene)?;
    let mut sim = Simulation::new(ctx.clone(), &setup.system)?;
    let mut tracker = Tracker::new(&scene, &setup)?;
    let s = sim.sample()?;
    let mut first = tracker.observe(&s)?;
    energy::record(&s, &setup.units, &mut first);
    Ok(Live { scene, setup, sim, tracker, first })
}

impl Explorer {
    /// Loads the scene text (`origin` names it in errors) with the command line's overrides
    /// and starts it, paused or playing.
    pub fn new(
        ctx: Arc<GpuContext>,
        text: String,
        origin: String,
        base_set: Vec<String>,
        out_dir: PathBuf,
    ) -> Result<Self> {
        let scene = Scene::from_toml_str(&text, &origin, &base_set)?;
        let live = start(&ctx, scene)?;
        let run = Run::Live { sim: Box::new(live.sim), tracker: Box::new(live.tracker) };
        Ok(Self::assemble(ctx, text, origin, base_set, out_dir, (live.scene, live.setup), run, live.first))
    }

    /// The explorer around `run` of `scene` (its first depth sample `first`).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn assemble(
        ctx: Arc<GpuContext>,
        text: String,
        origin: String,
        base_set: Vec<String>,
        out_dir: PathBuf,
        (scene, setup): (Scene, Setup),
        run: Run,
        first: DepthSample,
    ) -> Self {
        let live = Live0 { scene, setup };
        let opts = FrameOptions::from_scene(&live.scene.render);
        let aspect = 16.0 / 10.0;
        let camera = OrbitCamera::from_camera(
            &view_for(&live.setup, &FrameOptions { size: [1600, 1000], ..opts.clone() }).camera,
        );
        let (cut_normal, cut_offset_mm) = live
            .scene
            .render
            .cut
            .map(|(n, d)| (Vec3::new(n[0] as f32, n[1] as f32, n[2] as f32), d))
            .unwrap_or((Vec3::NEG_Y, 0.0));
        let view = ViewSettings {
            color: opts.color,
            range: opts.range,
            cut: opts.cut.is_some(),
            cut_normal,
            cut_offset_mm,
            preset: opts.camera,
        };
        let span_us = live
            .scene
            .run
            .end_us
            .unwrap_or_else(|| 30.0 * live.scene.projectile.diameter_mm * 1e3 / live.scene.projectile.speed_m_s);
        let record_every_us = live.scene.render.every_us.unwrap_or(span_us / 60.0);
        let params = SceneParams::from_scene(&live.scene);
        let metals = params::metal_choices(&text);
        let sample_every = live.setup.system.sample_every as u64;
        let fitted = live.scene.render.explicit_camera.is_none().then_some(camera);
        Self {
            ctx,
            text,
            origin,
            base_set,
            samples: vec![first],
            marks: Vec::new(),
            depth_source: Some("the live run".into()),
            depth_pending: None,
            scene: live.scene,
            setup: live.setup,
            run,
            params,
            metals,
            playing: true,
            steps_mode: StepsMode::Auto,
            pause_at_stop: true,
            stopped: None,
            view,
            camera,
            aspect,
            fitted,
            render_scale: 1.0,
            out_dir,
            record_every_us,
            recording: None,
            status: None,
            error: None,
            renderer: None,
            drawn: None,
            generation: 0,
            stats: Stats { auto_steps: sample_every.max(1), ..Default::default() },
            reference: ReferenceCurve::standin(),
        }
    }

    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }

    /// The live simulation (read-only: the explorer alone advances it); none in a replay.
    pub fn simulation(&self) -> Option<&Simulation> {
        match &self.run {
            Run::Live { sim, .. } => Some(sim.as_ref()),
            Run::Replay(_) => None,
        }
    }

    fn live_sim(&mut self) -> Result<&mut Simulation> {
        match &mut self.run {
            Run::Live { sim, .. } => Ok(sim.as_mut()),
            Run::Replay(_) => Err(Error::Input("a replay has no simulation to advance".into())),
        }
    }

    /// The step of the state shown (a live run's, or the recorded frame's).
    pub fn steps(&self) -> u64 {
        match &self.run {
            Run::Live { sim, .. } => sim.steps(),
            Run::Replay(p) => p.steps(),
        }
    }

    /// Simulated time of the state shown, µs.
    pub fn time_us(&self) -> f64 {
        match &self.run {
            Run::Live { sim, .. } => self.setup.units.time_us(sim.time()),
            Run::Replay(p) => self.setup.units.time_us(p.time_tau()),
        }
    }

    pub fn n_particles(&self) -> usize {
        match &self.run {
            Run::Live { sim, .. } => sim.n_particles(),
            Run::Replay(p) => p.particles_shown().0,
        }
    }

    /// B = rho v^2 / H of the running scene.
    pub fn b(&self) -> f64 {
        let p = &self.scene.projectile;
        impact_parameter(p.metal.density, p.speed_m_s, self.scene.target.metal.hardness_pa)
    }

    /// The depth sample of the state shown: a live run's latest, or a recording's at the
    /// frame's time (the last at or before it).
    pub fn latest(&self) -> &DepthSample {
        match &self.run {
            Run::Live { .. } => self.samples.last().expect("the run starts with a sample"),
            Run::Replay(_) => {
                let t = self.time_us();
                let k = self.samples.partition_point(|s| s.time_us <= t + 1e-9);
                &self.samples[k.saturating_sub(1).min(self.samples.len() - 1)]
            }
        }
    }

    pub fn is_recording(&self) -> bool {
        self.recording.is_some()
    }

    /// The folder of the recording in progress.
    pub fn recording_dir(&self) -> Option<&Path> {
        self.recording.as_ref().map(|r| r.dir.as_path())
    }

    /// Whether the panel's values differ from the running scene's.
    pub fn params_changed(&self) -> bool {
        self.params != SceneParams::from_scene(&self.scene)
    }

    /// Applies an action; a failure is kept in [`Explorer::error`] (the window goes on).
    pub fn apply(&mut self, action: Action) {
        if let Err(e) = self.try_apply(action) {
            self.fail(e);
        }
    }

    fn fail(&mut self, e: Error) {
        self.playing = false;
        self.error = Some(e.to_string());
    }

    fn try_apply(&mut self, action: Action) -> Result<()> {
        match action {
            Action::Play => self.playing = true,
            Action::Pause => self.playing = false,
            Action::TogglePlay => self.playing = !self.playing,
            Action::Step if self.is_replay() => self.replay_step(1),
            Action::StepBack if self.is_replay() => self.replay_step(-1),
            Action::Reset if self.is_replay() => {
                self.playing = false;
                self.seek(0);
                self.status = Some("back to the first frame".into());
            }
            Action::Rebuild if self.is_replay() => {
                return Err(Error::Input(
                    "a recording's scene is fixed: run the scene again with other values to see them".into(),
                ))
            }
            Action::StepBack => self.status = Some("a live run cannot step back: record it and replay it".into()),
            Action::Step => {
                self.playing = false;
                self.advance(1)?;
            }
            Action::Reset => {
                let scene = self.scene.clone();
                self.restart(scene)?;
                self.status = Some("reset to t = 0".into());
            }
            Action::Rebuild => {
                let effects = self.scene.effects.clone();
                let scene = params::rebuild_scene(&self.text, &self.origin, &self.base_set, &effects, &self.params)?;
                self.restart(scene)?;
                self.status = Some(format!(
                    "rebuilt: {} at {} m/s, B = {:.2}, {} particles",
                    self.scene.projectile.metal.name,
                    self.scene.projectile.speed_m_s,
                    self.b(),
                    self.n_particles()
                ));
            }
            Action::SaveView => {
                let path = self.save_view()?;
                self.status = Some(format!("saved {}", path.display()));
            }
            Action::ToggleRecord => {
                if self.recording.is_some() {
                    self.stop_recording()?;
                } else {
                    self.start_recording()?;
                }
            }
            Action::Preset(p) => {
                self.view.preset = p;
                self.camera = OrbitCamera::preset(p, scene_bounds(&self.setup), self.aspect);
                self.fitted = Some(self.camera);
            }
            Action::Refit => {
                self.camera.refit(scene_bounds(&self.setup), self.aspect);
                self.fitted = Some(self.camera);
            }
        }
        Ok(())
    }

    /// Starts `scene` from t = 0; on failure the current run stays.
    fn restart(&mut self, scene: Scene) -> Result<()> {
        self.stop_recording()?;
        let live = start(&self.ctx, scene)?;
        let bounds_changed = scene_bounds(&live.setup) != scene_bounds(&self.setup);
        self.scene = live.scene;
        self.setup = live.setup;
        self.run = Run::Live { sim: Box::new(live.sim), tracker: Box::new(live.tracker) };
        self.samples = vec![live.first];
        self.stopped = None;
        self.error = None;
        self.generation += 1;
        self.params = SceneParams::from_scene(&self.scene);
        if bounds_changed {
            self.camera = OrbitCamera::preset(self.view.preset, scene_bounds(&self.setup), self.aspect);
            self.fitted = Some(self.camera);
        }
        Ok(())
    }

    /// The view's width / height changed (the window): a camera the user has not moved since
    /// its preset or refit is fitted again for it.
    pub fn set_aspect(&mut self, aspect: f32) {
        if !(aspect.is_finite() && aspect > 0.0) || (aspect - self.aspect).abs() < 1e-3 {
            return;
        }
        self.aspect = aspect;
        if self.fitted == Some(self.camera) {
            self.camera.refit(scene_bounds(&self.setup), aspect);
            self.fitted = Some(self.camera);
        }
    }

    /// One frame's work: if playing, advance the steps per frame (fewer if the stop rule
    /// pauses the run), and update the figures. `budget_s` is the wall time the frame can give
    /// the simulation (see [`Explorer::frame_budget`]); the automatic mode fits its steps to it.
    /// Returns the steps taken.
    pub fn tick(&mut self, budget_s: f64) -> u64 {
        let now = Instant::now();
        let mut steps = 0;
        if self.is_replay() {
            self.tick_replay();
        } else if self.playing {
            let n = match self.steps_mode {
                StepsMode::Fixed(n) => n.clamp(1, MAX_STEPS_PER_FRAME),
                StepsMode::Auto => self.stats.auto_steps.max(1),
            };
            let t0 = Instant::now();
            let r = self.advance(n).and_then(|k| self.ctx.wait().map(|_| k));
            match r {
                Ok(k) => {
                    steps = k;
                    if k > 0 {
                        let per = t0.elapsed().as_secs_f64() / k as f64;
                        let s = &mut self.stats;
                        s.step_s = if s.step_s > 0.0 { 0.7 * s.step_s + 0.3 * per } else { per };
                        s.auto_steps = ((budget_s.max(0.005) / s.step_s) as u64).clamp(1, MAX_STEPS_PER_FRAME);
                    }
                }
                Err(e) => self.fail(e),
            }
        }
        let n = self.n_particles();
        let s = &mut self.stats;
        s.last_steps = steps;
        let start = *s.window_start.get_or_insert(now);
        if s.last_frame.is_some() {
            s.window_frames += 1;
        }
        s.last_frame = Some(now);
        s.window_steps += steps;
        let span = now.duration_since(start).as_secs_f64();
        if span >= 0.5 {
            s.fps = s.window_frames as f64 / span;
            s.view_fps = s.window_draws as f64 / span;
            s.window_draws = 0;
            s.particle_steps_per_s = s.window_steps as f64 * n as f64 / span;
            s.window_start = Some(now);
            s.window_frames = 0;
            s.window_steps = 0;
        }
        steps
    }

    /// Advances up to `n` steps, sampling the depth every `sample_every` steps as a run does
    /// and recording frames when due. Stops early when the stop rule pauses the run.
    fn advance(&mut self, n: u64) -> Result<u64> {
        let every = (self.setup.system.sample_every as u64).max(1);
        let chunk = (every / 5).max(1);
        let mut done = 0;
        while done < n {
            let to_sample = every - self.steps() % every;
            let mut k = (n - done).min(to_sample);
            let t0 = self.time_us();
            if let Some(r) = &self.recording {
                // Stop at the first step past the next frame's time (from the recent step size).
                k = match r.step_us {
                    Some(dt) if dt > 0.0 => k.min((((r.next_us - t0) / dt).ceil() as u64).max(1)),
                    _ => k.min(chunk),
                };
            }
            self.live_sim()?.advance(k)?;
            done += k;
            let t1 = self.time_us();
            if let Some(r) = &mut self.recording {
                r.step_us = Some((t1 - t0) / k as f64);
            }
            if self.steps().is_multiple_of(every) {
                self.take_sample()?;
            }
            if self.recording.as_ref().is_some_and(|r| self.time_us() >= r.next_us) {
                self.record_frame()?;
            }
            if !self.playing && n > 1 {
                break;
            }
        }
        Ok(done)
    }

    fn take_sample(&mut self) -> Result<()> {
        let Run::Live { sim, tracker } = &mut self.run else { return Ok(()) };
        let s = sim.sample()?;
        let mut ds = tracker.observe(&s)?;
        // The energy plot's values (the explorer keeps its samples without the recorders).
        energy::record(&s, &self.setup.units, &mut ds);
        let stop = tracker.stop_reason(s.steps, s.time);
        let t = ds.time_us;
        self.samples.push(ds);
        if self.stopped.is_none() {
            if let Some(r) = stop {
                self.stopped = Some((r, t));
                let what = match r {
                    StopReason::Settled => "the depth settled".to_string(),
                    StopReason::EndTime => format!("run.end_us = {} reached", self.scene.run.end_us.unwrap_or(0.0)),
                    StopReason::MaxSteps => format!("run.max_steps = {} reached", self.scene.run.max_steps),
                };
                if self.pause_at_stop {
                    self.playing = false;
                    self.status = Some(format!("paused at t = {t:.2} µs: {what}; play to go on"));
                } else {
                    self.status = Some(format!("at t = {t:.2} µs {what}; going on"));
                }
            }
        }
        Ok(())
    }

    /// The renderer's view for a target of `size`: the panel's colour, range and cut, the
    /// orbit camera, and the plate's drift from the latest sample.
    pub fn render_view(&self, size: [u32; 2]) -> View {
        let opts = FrameOptions {
            size,
            color: self.view.color,
            range: self.view.range,
            camera: self.view.preset,
            explicit_camera: None,
            cut: self.view.cut.then_some((self.view.cut_normal, self.view.cut_offset_mm)),
            samples: crate::scene::schema::DEFAULT_SAMPLES,
        };
        let drift_z = self.setup.units.from_mm(self.latest().surface_z_mm) as f32;
        View { camera: self.camera.camera(), drift_z, ..view_for(&self.setup, &opts) }
    }

    /// The colour range in use (automatic or set), in m/s, J or mm by mode.
    pub fn range_physical(&self) -> (f64, f64) {
        let v = self.render_view([16, 10]);
        let u = &self.setup.units;
        let (lo, hi) = (v.range.0 as f64, v.range.1 as f64);
        match v.color {
            ColorMode::Body => (lo, hi),
            ColorMode::Speed => (u.speed_m_s(lo), u.speed_m_s(hi)),
            ColorMode::Kinetic => (u.energy_j(lo), u.energy_j(hi)),
            ColorMode::Displacement => (u.length_mm(lo), u.length_mm(hi)),
            // A count (the explorer offers no damage mode: it needs the `damage` effect).
            ColorMode::Damage => (lo, hi),
        }
    }

    /// Draws the particles and the overlay into the renderer's target of `size` (made or
    /// remade as needed) and returns it.
    /// Whether this frame draws the particle view: when it has changed (or was never drawn at
    /// this size), and either a drawing is cheap (within [`CHEAP_DRAW_SHARE`] of a frame) or
    /// the last one is [`VIEW_INTERVAL_S`] old. Otherwise the frame shows the last finished
    /// drawing, and the panel and the simulation get the time.
    pub fn draw_due(&self, size: [u32; 2]) -> bool {
        if self.renderer.as_ref().is_none_or(|r| r.size != size) || self.drawn.is_none() {
            return true;
        }
        if self.drawn == Some(self.drawn_key(size)) {
            return false;
        }
        let s = &self.stats;
        s.draw_s <= CHEAP_DRAW_SHARE * PANEL_FRAME_S
            || s.last_draw.is_none_or(|t| t.elapsed().as_secs_f64() >= VIEW_INTERVAL_S)
    }

    /// The wall time this frame can give the simulation: the frame's target less the panel's
    /// work and, when the particle view is due, its drawing.
    pub fn frame_budget(&self, size: Option<[u32; 2]>, panel_s: f64) -> f64 {
        let draw = match size {
            Some(sz) if self.draw_due(sz) => self.stats.draw_s,
            _ => 0.0,
        };
        PANEL_FRAME_S - panel_s - draw
    }

    fn drawn_key(&self, size: [u32; 2]) -> DrawnKey {
        DrawnKey {
            size,
            generation: self.generation,
            steps: self.steps(),
            frame: match &self.run {
                Run::Live { .. } => None,
                Run::Replay(p) => p.shown(),
            },
            samples: self.samples.len(),
            camera: self.camera,
            view: self.view,
        }
    }

    /// Whether the particle view as last drawn shows the recorded frame on the device (a
    /// replay).
    pub(super) fn shown_is_drawn(&self) -> bool {
        match &self.run {
            Run::Replay(p) => self.drawn.is_some_and(|k| k.frame == p.shown()),
            Run::Live { .. } => true,
        }
    }

    /// The particle view as last drawn, if it was drawn at this size.
    pub fn last_drawing(&self, size: [u32; 2]) -> Option<&wgpu::Texture> {
        self.renderer.as_ref().filter(|r| r.size == size && self.drawn.is_some()).map(|r| r.target())
    }

    pub fn draw(&mut self, size: [u32; 2]) -> Result<&wgpu::Texture> {
        if self.renderer.as_ref().is_none_or(|r| r.size != size) {
            // On a software adapter the live view goes without multisampling: resolving four
            // samples a pixel was most of a drawing's cost there. Saved images keep 4x MSAA.
            let samples = if self.ctx.info.device_type == wgpu::DeviceType::Cpu { 1 } else { crate::render::MSAA };
            self.renderer = Some(Renderer::with_samples(&self.ctx, size, samples)?);
            self.drawn = None;
        }
        if let Some(r) = self.renderer.as_mut() {
            // The scene's metals may have changed since (the panel's target metal).
            r.palette = crate::render::Palette::for_scene(&self.scene);
        }
        let key = self.drawn_key(size);
        if self.drawn == Some(key) {
            return Ok(self.renderer.as_ref().expect("made above").target());
        }
        self.drawn = None;
        let view = self.render_view(size);
        let overlay = overlay_for(&self.scene, &self.setup, &view, size, self.time_us(), self.latest());
        let t0 = Instant::now();
        let renderer = self.renderer.as_mut().expect("made above");
        let particles = match &self.run {
            Run::Live { sim, .. } => Particles::of(sim)?,
            Run::Replay(p) => {
                p.particles().ok_or_else(|| Error::Gpu("no recorded frame is on the device yet".into()))?
            }
        };
        renderer.draw_particles(&self.ctx, &particles, &view, &overlay)?;
        // Timed to its end, for the pacing.
        self.ctx.wait()?;
        let s = &mut self.stats;
        let took = t0.elapsed().as_secs_f64();
        s.draw_s = if s.draw_s > 0.0 { 0.7 * s.draw_s + 0.3 * took } else { took };
        // From its start, so that the drawings keep their rate whatever one costs.
        s.last_draw = Some(t0);
        s.window_draws += 1;
        s.draws += 1;
        self.drawn = Some(key);
        Ok(self.renderer.as_ref().expect("made above").target())
    }

    /// Size of the last drawn view.
    pub fn view_size(&self) -> Option<[u32; 2]> {
        self.renderer.as_ref().map(|r| r.size)
    }

    /// Writes the current view (particles and overlay, as last drawn; drawn now at 1280x800
    /// if nothing was) to `out_dir/view_NNNN.png`.
    pub fn save_view(&mut self) -> Result<PathBuf> {
        let size = self.view_size().unwrap_or([1280, 800]);
        self.draw(size)?;
        let target = self.renderer.as_ref().expect("drawn above").target();
        let mut reader: FrameReader<()> = FrameReader::new(&self.ctx, size);
        reader.push(&self.ctx, target, ())?;
        let (rgba, _) =
            reader.take(&self.ctx)?.ok_or_else(|| Error::Gpu("the view's read-back returned nothing".into()))?;
        let path = next_free(&self.out_dir, "view", ".png");
        write_atomic(&path, &encode_png(&rgba, size)?)?;
        Ok(path)
    }

    fn start_recording(&mut self) -> Result<()> {
        if !(self.record_every_us.is_finite() && self.record_every_us > 0.0) {
            return Err(Error::Gpu(format!(
                "the recording interval must be positive, not {} µs",
                self.record_every_us
            )));
        }
        let size = self.view_size().unwrap_or([1280, 800]);
        let dir = next_free(&self.out_dir, "recording", "");
        std::fs::create_dir_all(&dir).map_err(|source| Error::Write { path: dir.clone(), source })?;
        self.recording = Some(Recording {
            dir: dir.clone(),
            every_us: self.record_every_us,
            next_us: self.time_us(),
            size,
            reader: FrameReader::new(&self.ctx, size),
            writer: PngWriter::new(),
            index: 0,
            step_us: None,
        });
        self.record_frame()?;
        self.status = Some(format!("recording every {} µs to {}", self.record_every_us, dir.display()));
        Ok(())
    }

    pub(super) fn record_frame(&mut self) -> Result<()> {
        let Some(size) = self.recording.as_ref().map(|r| r.size) else { return Ok(()) };
        if self.view_size().is_some_and(|s| s != size) {
            self.stop_recording()?;
            self.status = Some(format!("{} (the view was resized)", self.status.clone().unwrap_or_default()));
            return Ok(());
        }
        let t = self.time_us();
        self.draw(size)?;
        let target = self.renderer.as_ref().expect("drawn above").target();
        let rec = self.recording.as_mut().expect("checked above");
        let path = rec.dir.join(format!("frame_{:05}.png", rec.index));
        rec.index += 1;
        if let Some((rgba, p)) = rec.reader.push(&self.ctx, target, path)? {
            rec.writer.write(p, rgba, size)?;
        }
        while rec.next_us <= t {
            rec.next_us += rec.every_us;
        }
        Ok(())
    }

    /// Finishes the recording in progress (if any): the last frame, then `crater.apng`.
    pub fn stop_recording(&mut self) -> Result<()> {
        let Some(mut rec) = self.recording.take() else { return Ok(()) };
        if let Some((rgba, p)) = rec.reader.take(&self.ctx)? {
            rec.writer.write(p, rgba, rec.size)?;
        }
        let frames = rec.writer.finish()?;
        write_animation(&frames, &rec.dir)?;
        self.status = Some(format!("recorded {} frames to {}", frames.len(), rec.dir.display()));
        Ok(())
    }

    /// The reference h/d for the running scene's B, if B is inside the curve's range.
    pub fn reference_h_over_d(&self) -> Option<f64> {
        self.reference.h_over_d(self.b())
    }
}
