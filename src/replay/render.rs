//! `crater render --replay`: a recording's frames drawn again (another camera, colour or
//! size) into a PNG sequence and an animated PNG, without running the scene. Each frame is
//! drawn as `crater render` draws a live one: the same view, the same overlay from the depth
//! sample at its time (the run's depth.csv, or the analysis of the frames), the plate's drift
//! from that sample.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::depth::{self, Depth, Pending};
use super::player::Player;
use super::Recording;
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::render::job::{overlay_for, view_for, FrameOptions};
use crate::render::output::{write_animation, FrameReader, PngWriter};
use crate::render::{ColorMode, Renderer, View};
use crate::run::DepthSample;

pub struct ReplayOutcome {
    pub frames: Vec<PathBuf>,
    pub animation: Option<PathBuf>,
    pub depth_source: String,
    pub render_s: f64,
}

/// The recorded frames to draw: all, those at least `every_us` apart (the first at or past
/// each multiple, as a live render picks them), or the last one.
pub fn pick(rec: &Recording, every_us: Option<f64>, final_only: bool) -> Vec<usize> {
    if final_only {
        return vec![rec.last()];
    }
    let Some(every) = every_us else { return (0..rec.frames.len()).collect() };
    let mut next = 0.0;
    let mut out = Vec::new();
    for k in 0..rec.frames.len() {
        let t = rec.time_us(k).unwrap_or(0.0);
        if t >= next || k == rec.last() {
            out.push(k);
            while next <= t {
                next += every.max(1e-9);
            }
        }
    }
    out
}

/// The depth of a recording, waiting for the analysis if it has to run.
pub fn depth_now(rec: &Arc<Recording>) -> Result<Depth> {
    match depth::start(rec) {
        Pending::Ready(d) => Ok(d),
        Pending::Running(rx) => rx.recv().map_err(|_| Error::Gpu("the depth analysis stopped".into()))?,
    }
}

/// Draws frames `which` of `rec` into `out` (`frame_NNNNN.png`, and `crater.apng` for more
/// than one).
pub fn render_replay(
    ctx: Arc<GpuContext>,
    rec: Arc<Recording>,
    opts: &FrameOptions,
    out: &Path,
    which: &[usize],
    mut on_frame: impl FnMut(usize, usize),
) -> Result<ReplayOutcome> {
    if opts.color == ColorMode::Damage {
        return Err(Error::Input(format!(
            "{}: colour mode `damage` needs the damage effect's bond masks, which a recording does not hold (allowed: body, speed, kinetic, displacement)",
            rec.source.display()
        )));
    }
    let depth = depth_now(&rec)?;
    let setup = &rec.setup;
    let mut player = Player::new(&ctx, rec.clone())?;
    player.blocking = true;
    let mut renderer = Renderer::with_samples(&ctx, opts.size, opts.samples)?;
    renderer.palette = crate::render::Palette::for_scene(&rec.scene);
    let mut reader: FrameReader<PathBuf> = FrameReader::new(&ctx, opts.size);
    let writer = PngWriter::new();
    let base = view_for(setup, opts);
    let t0 = std::time::Instant::now();
    for (i, &k) in which.iter().enumerate() {
        player.seek(k);
        player.tick(&ctx, false)?;
        let t_us = setup.units.time_us(player.time_tau());
        let d = depth.at(t_us).cloned().unwrap_or_default();
        let d = DepthSample { time_us: d.time_us, ..d };
        let view = View { drift_z: setup.units.from_mm(d.surface_z_mm) as f32, ..base };
        let overlay = overlay_for(&rec.scene, setup, &base, opts.size, t_us, &d);
        let particles = player.particles().ok_or_else(|| Error::Gpu("the recorded frame was not uploaded".into()))?;
        renderer.draw_particles(&ctx, &particles, &view, &overlay)?;
        let path = out.join(format!("frame_{i:05}.png"));
        if let Some((rgba, p)) = reader.push(&ctx, renderer.target(), path)? {
            writer.write(p, rgba, opts.size)?;
        }
        on_frame(i + 1, which.len());
    }
    if let Some((rgba, p)) = reader.take(&ctx)? {
        writer.write(p, rgba, opts.size)?;
    }
    let render_s = t0.elapsed().as_secs_f64();
    let frames = writer.finish()?;
    let animation = write_animation(&frames, out)?;
    Ok(ReplayOutcome { frames, animation, depth_source: depth.source, render_s })
}
