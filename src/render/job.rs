//! `crater render`: a scene run that writes frames of the crater as it forms (PNG sequence and
//! an animated PNG), plus single stills for tests.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;

use crate::error::Result;
use crate::gpu::GpuContext;
use crate::render::output::{write_animation, FrameReader, PngWriter};
use crate::render::{Bounds, Camera, ColorMode, OverlayContent, OverlayLine, Preset, Renderer, View};
use crate::run::{self, DepthSample, Progress, RunOutcome, Watcher};
use crate::scene::Scene;
use crate::sim::setup::Setup;
use crate::sim::Simulation;
use crate::units::impact_parameter;

/// How frames look and when they are taken.
#[derive(Debug, Clone)]
pub struct FrameOptions {
    pub size: [u32; 2],
    pub color: ColorMode,
    /// Colour-map range in physical units (m/s for speed, J for kinetic energy, mm for
    /// displacement); automatic (0 to the impact's value, or d/4) when `None`.
    pub range: Option<(f64, f64)>,
    pub camera: Preset,
    /// A camera by eye and target (mm) and field of view (degrees), overriding `camera`.
    pub explicit_camera: Option<crate::scene::ExplicitCamera>,
    /// Cut-away plane: unit normal and offset in mm (n . p > offset is hidden); `None` shows
    /// the whole scene.
    pub cut: Option<(Vec3, f64)>,
    /// Samples per pixel of saved frames: 4 (4x MSAA, the default) or 1.
    pub samples: u32,
}

impl Default for FrameOptions {
    fn default() -> Self {
        Self {
            size: [1280, 720],
            color: ColorMode::Body,
            range: None,
            camera: Preset::Section,
            explicit_camera: None,
            cut: Some((Vec3::NEG_Y, 0.0)),
            samples: crate::scene::schema::DEFAULT_SAMPLES,
        }
    }
}

impl FrameOptions {
    /// The options a scene's `[render]` table gives (validated there).
    pub fn from_scene(r: &crate::scene::Render) -> Self {
        let v = |a: [f64; 3]| Vec3::new(a[0] as f32, a[1] as f32, a[2] as f32);
        Self {
            size: r.size,
            color: r.color.parse().unwrap_or(ColorMode::Body),
            range: r.range,
            camera: r.camera.parse().unwrap_or(Preset::Section),
            explicit_camera: r.explicit_camera,
            cut: r.cut.map(|(n, d)| (v(n), d)),
            samples: r.samples,
        }
    }
}

/// The box holding the plate and the projectile's starting place, a.
pub fn scene_bounds(setup: &Setup) -> Bounds {
    let i = &setup.info;
    let top = i.gap + i.projectile_length;
    Bounds {
        min: Vec3::new(-i.plate_half_width as f32, -i.plate_half_width as f32, -i.plate_thickness as f32),
        max: Vec3::new(i.plate_half_width as f32, i.plate_half_width as f32, top as f32),
    }
}

/// The view of `opts` for a scene.
pub fn view_for(setup: &Setup, opts: &FrameOptions) -> View {
    let aspect = opts.size[0] as f32 / opts.size[1] as f32;
    let u = &setup.units;
    let v0 = setup.info.speed;
    let range = match (opts.color, opts.range) {
        (ColorMode::Body, _) => (0.0, 1.0),
        (ColorMode::Speed, Some((a, b))) => (u.from_m_s(a) as f32, u.from_m_s(b) as f32),
        (ColorMode::Kinetic, Some((a, b))) => ((a / u.energy_j) as f32, (b / u.energy_j) as f32),
        (ColorMode::Displacement, Some((a, b))) => (u.from_mm(a) as f32, u.from_mm(b) as f32),
        // Up to a quarter of the ball's diameter: the damaged zone stands out.
        (ColorMode::Displacement, None) => (0.0, (0.25 * setup.info.ball_diameter) as f32),
        (ColorMode::Damage, Some((a, b))) => (a as f32, b as f32),
        // All 12 bonds of an FCC particle broken at the top of the map.
        (ColorMode::Damage, None) => (0.0, 12.0),
        (ColorMode::Speed, None) => (0.0, v0 as f32),
        // A ball particle's kinetic energy at impact (its mass is the plate's with one metal).
        (ColorMode::Kinetic, None) => match setup.system.ball_material {
            None => (0.0, (0.5 * v0 * v0) as f32),
            Some(m) => (0.0, (0.5 * m.mass * v0 * v0) as f32),
        },
    };
    let camera = match opts.explicit_camera {
        Some(c) => {
            let p = |a: [f64; 3]| Vec3::new(u.from_mm(a[0]) as f32, u.from_mm(a[1]) as f32, u.from_mm(a[2]) as f32);
            let (eye, target) = (p(c.eye_mm), p(c.target_mm));
            // Up is +z unless the camera looks (nearly) straight up or down.
            let dir = (target - eye).normalize();
            let up = if dir.z.abs() > 0.99 { Vec3::Y } else { Vec3::Z };
            Camera { eye, target, up, fov_y: (c.fov_deg as f32).to_radians() }
        }
        None => Camera::fit(opts.camera, scene_bounds(setup), aspect),
    };
    View {
        camera,
        color: opts.color,
        range,
        cut: opts.cut.map(|(n, mm)| (n.normalize(), u.from_mm(mm) as f32)),
        radius: (0.5 * setup.system_nn()) as f32,
        drift_z: 0.0,
    }
}

/// Overlay text, legend and scale bar for one frame.
pub fn overlay_for(
    scene: &Scene,
    setup: &Setup,
    view: &View,
    size: [u32; 2],
    t_us: f64,
    d: &DepthSample,
) -> OverlayContent {
    let p = &scene.projectile;
    let b = impact_parameter(p.metal.density, p.speed_m_s, scene.target.metal.hardness_pa);
    let u = &setup.units;
    let legend = match view.color {
        ColorMode::Body => None,
        ColorMode::Speed => Some((
            "speed, m/s".to_string(),
            u.speed_m_s(view.range.0 as f64) as f32,
            u.speed_m_s(view.range.1 as f64) as f32,
        )),
        ColorMode::Kinetic => Some((
            "kinetic energy, µJ".to_string(),
            (u.energy_j(view.range.0 as f64) * 1e6) as f32,
            (u.energy_j(view.range.1 as f64) * 1e6) as f32,
        )),
        ColorMode::Damage => Some(("broken bonds".to_string(), view.range.0, view.range.1)),
        ColorMode::Displacement => Some((
            "displacement, mm".to_string(),
            u.length_mm(view.range.0 as f64) as f32,
            u.length_mm(view.range.1 as f64) as f32,
        )),
    };
    let a_per_px = view.camera.units_per_pixel(size[1]);
    // Rank: the time and the depth are kept longest, then the scene, then the phase.
    let mut lines = vec![
        OverlayLine::new(
            format!(
                "{}: {} {} into {}, {} m/s{}, B = {:.1}",
                scene.name,
                p.metal.name,
                match p.shape {
                    crate::scene::Shape::Sphere => "ball".to_string(),
                    crate::scene::Shape::Cylinder { length_diameters } => format!("rod (L = {length_diameters} d)"),
                },
                scene.target.metal.name,
                p.speed_m_s,
                if p.angle_deg > 0.0 { format!(" at {}° from the normal", p.angle_deg) } else { String::new() },
                b
            ),
            format!("{} {} m/s B={:.1}", p.metal.name, p.speed_m_s, b),
            2,
        ),
        OverlayLine::new(format!("t = {t_us:8.2} µs"), format!("t={t_us:.1} µs"), 0),
        OverlayLine::new(
            format!("crater depth {:.2} mm (h/d {:.3}), projectile front {:.2} mm", d.depth_mm, d.h_over_d, d.front_mm),
            format!("h/d {:.3}", d.h_over_d),
            1,
        ),
    ];
    if let Some(phase) = d.phase {
        let name = crate::sim::effects::phases::phase_name(phase);
        lines.push(OverlayLine::new(format!("phase: {name}"), name.to_string(), 3));
    }
    OverlayContent { lines, legend, px_per_mm: Some((1.0 / (a_per_px as f64 * u.a_m * 1e3)) as f32) }
}

pub struct RenderOutcome {
    pub run: RunOutcome,
    pub frames: Vec<PathBuf>,
    pub animation: Option<PathBuf>,
    /// Wall time spent drawing and reading frames back (encoding runs on another thread).
    pub render_s: f64,
}

/// Runs `scene` and writes `frame_NNNNN.png` every `every_us` of simulated time (or only the
/// last frame with `final_only`) and `crater.apng` into `out`, and with `dump` the particles
/// into `out/dumps/`.
#[allow(clippy::too_many_arguments)]
pub fn render_scene(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    setup: &Setup,
    opts: &FrameOptions,
    out: &Path,
    every_us: f64,
    final_only: bool,
    dump: Option<crate::replicas::DumpSpec>,
    on_progress: impl FnMut(&Progress),
) -> Result<RenderOutcome> {
    let mut dumper =
        dump.map(|d| crate::interop::dump::Dumper::new(&out.join("dumps"), d.every_us, d.format, d.units, setup));
    let mut renderer = Renderer::with_samples(&ctx, opts.size, opts.samples)?;
    renderer.palette = crate::render::Palette::for_scene(scene);
    let mut reader: FrameReader<PathBuf> = FrameReader::new(&ctx, opts.size);
    let writer = PngWriter::new();
    let view = view_for(setup, opts);
    let mut next_us = 0.0;
    let mut index = 0u32;
    let mut render_s = 0.0;
    let size = opts.size;
    let mut last_drawn: Option<f64> = None;
    let mut watch = |sim: &Simulation, t_us: f64, d: &DepthSample, last: bool| -> Result<()> {
        if let Some(dm) = dumper.as_mut() {
            dm.watch(sim, t_us, last)?;
        }
        // The end of the run gets a frame unless one was just drawn at that very time.
        let due = if final_only { last } else { (last && last_drawn != Some(t_us)) || t_us >= next_us };
        if !due {
            if last {
                if let Some((rgba, p)) = reader.take(&ctx)? {
                    writer.write(p, rgba, size)?;
                }
            }
            return Ok(());
        }
        last_drawn = Some(t_us);
        let t0 = Instant::now();
        let overlay = overlay_for(scene, setup, &view, size, t_us, d);
        let view = View { drift_z: setup.units.from_mm(d.surface_z_mm) as f32, ..view };
        renderer.draw(&ctx, sim, &view, &overlay)?;
        let path = out.join(format!("frame_{index:05}.png"));
        index += 1;
        if let Some((rgba, p)) = reader.push(&ctx, renderer.target(), path)? {
            writer.write(p, rgba, size)?;
        }
        if last {
            if let Some((rgba, p)) = reader.take(&ctx)? {
                writer.write(p, rgba, size)?;
            }
        }
        while next_us <= t_us {
            next_us += every_us.max(1e-9);
        }
        render_s += t0.elapsed().as_secs_f64();
        Ok(())
    };
    let steps = (setup.system.sample_every as u64 / run::WATCHES_PER_SAMPLE).max(1);
    let run = run::run_observed(
        ctx.clone(),
        scene,
        setup,
        on_progress,
        Some(Watcher { every_steps: steps, watch: &mut watch }),
    )?;
    let frames = writer.finish()?;
    if let Some(d) = dumper {
        d.finish()?;
    }
    let animation = write_animation(&frames, out)?;
    Ok(RenderOutcome { run, frames, animation, render_s })
}

/// One still of the current state of `sim` as RGBA8 (for tests and captures).
pub fn still(
    ctx: &GpuContext,
    sim: &Simulation,
    scene: &Scene,
    setup: &Setup,
    opts: &FrameOptions,
    sample: &DepthSample,
) -> Result<Vec<u8>> {
    let mut renderer = Renderer::with_samples(ctx, opts.size, opts.samples)?;
    renderer.palette = crate::render::Palette::for_scene(scene);
    let view = View { drift_z: setup.units.from_mm(sample.surface_z_mm) as f32, ..view_for(setup, opts) };
    let overlay = overlay_for(scene, setup, &view, opts.size, sample.time_us, sample);
    renderer.draw(ctx, sim, &view, &overlay)?;
    let mut reader: FrameReader<()> = FrameReader::new(ctx, opts.size);
    reader.push(ctx, renderer.target(), ())?;
    Ok(reader.take(ctx)?.map(|(rgba, _)| rgba).unwrap_or_default())
}
