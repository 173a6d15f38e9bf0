//! `crater bench`: particle-steps per second of the standard impact scene at several sizes,
//! with the adapter and the GPU memory per particle. Timings only; never used by tests.

use std::sync::Arc;
use std::time::Instant;

use crate::error::Result;
use crate::gpu::GpuContext;
use crate::scene::Scene;
use crate::sim::setup;
use crate::sim::Simulation;

/// Total particles of the standard sizes.
pub const DEFAULT_SIZES: &[u64] = &[25_000, 100_000, 400_000];

/// Plate particles per ball particle in the standard scene (4 d x 4 d x 2 d plate).
const PLATE_PER_BALL: f64 = 32.0 / (std::f64::consts::PI / 6.0);

#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    pub particles: usize,
    pub ball: usize,
    pub plate: usize,
    pub cells: u64,
    pub gpu_bytes: u64,
    pub bytes_per_particle: f64,
    pub steps: u64,
    pub seconds: f64,
    pub particle_steps_per_s: f64,
    /// Neighbour list (skin > 0): builds during the timed steps, the largest cluster list,
    /// clusters that overflowed it.
    pub list: Option<ListStats>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct ListStats {
    pub skin: f64,
    pub builds: u32,
    pub max_count: u32,
    pub overflows: u32,
    /// Pair evaluations per particle of the force kernel: listed neighbours per cluster.
    pub pairs_per_particle: f64,
}

/// The standard scene for `total` particles: `base` with its ball particle count scaled so
/// that ball plus a 4 d x 4 d x 2 d plate hold about `total`.
pub fn scene_for(base: &Scene, total: u64) -> Scene {
    let mut s = base.clone();
    s.projectile.particles = ((total as f64 / (1.0 + PLATE_PER_BALL)).round() as u32).max(13);
    let d = s.projectile.diameter_mm;
    s.target.width_mm = 4.0 * d;
    s.target.thickness_mm = 2.0 * d;
    s
}

/// GPU milliseconds per step of each pass of `scene` (after `warmup` steps), from timestamp
/// queries; `None` without them. `fuse` as `System::fuse_passes`.
pub fn profile_scene(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    warmup: u64,
    steps: u32,
    fuse: bool,
) -> Result<Option<Vec<(String, f64)>>> {
    let st = setup::build(scene)?;
    let mut sim = Simulation::new(ctx, &st.system.with_fusion(fuse))?;
    sim.advance(warmup)?;
    sim.profile_steps(steps)
}

/// Times `steps` steps (after `warmup`) of `scene`; `fuse` as `System::fuse_passes`.
pub fn bench_scene(ctx: Arc<GpuContext>, scene: &Scene, warmup: u64, steps: u64, fuse: bool) -> Result<BenchRow> {
    let mut st = setup::build(scene)?;
    st.system.fuse_passes = fuse;
    let mut sim = Simulation::new(ctx.clone(), &st.system)?;
    let plan = sim.plan().clone();
    sim.advance(warmup)?;
    ctx.wait()?;
    let before = sim.list_state()?;
    let t0 = Instant::now();
    sim.advance(steps)?;
    ctx.wait()?;
    let seconds = t0.elapsed().as_secs_f64();
    let after = sim.list_state()?;
    let list = before.zip(after).map(|(b, a)| ListStats {
        skin: st.system.skin,
        builds: a.builds - b.builds,
        max_count: a.max_count,
        overflows: a.overflows,
        pairs_per_particle: a.last_pairs as f64 / a.last_clusters.max(1) as f64,
    });
    let n = st.system.n();
    Ok(BenchRow {
        particles: n,
        ball: st.info.ball_particles,
        plate: st.info.plate_particles,
        cells: st.system.grid.n_cells(),
        gpu_bytes: plan.total_bytes(),
        bytes_per_particle: plan.bytes_per_particle(n),
        steps,
        seconds,
        particle_steps_per_s: (n as f64 * steps as f64) / seconds,
        list,
    })
}

pub fn table(adapter: &str, rows: &[BenchRow]) -> String {
    let mut t = format!("adapter: {adapter}\n");
    t += "| particles | ball | plate | cells | GPU MiB | B/particle | steps | seconds | particle-steps/s |\n";
    t += "|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        t += &format!(
            "| {} | {} | {} | {} | {:.1} | {:.0} | {} | {:.3} | {:.3e} |\n",
            r.particles,
            r.ball,
            r.plate,
            r.cells,
            r.gpu_bytes as f64 / (1024.0 * 1024.0),
            r.bytes_per_particle,
            r.steps,
            r.seconds,
            r.particle_steps_per_s
        );
    }
    for r in rows {
        if let Some(l) = &r.list {
            t += &format!(
                "neighbour list at {} particles: skin {} a, {} builds in {} steps, {:.1} pair evaluations per particle (clusters of {}), at most {} neighbours per cluster, {} overflowed clusters\n",
                r.particles,
                l.skin,
                l.builds,
                r.steps,
                l.pairs_per_particle,
                crate::sim::params::CLUSTER,
                l.max_count,
                l.overflows
            );
        }
    }
    t
}

/// Frame cost of the renderer at one size, ms per frame.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RenderRow {
    pub particles: usize,
    pub size: [u32; 2],
    /// Particles the culled frame drew.
    pub drawn: u32,
    /// Draw (cull pass, spheres, overlay) and read-back to the host, waiting for the GPU.
    pub draw_readback_ms: f64,
    /// The same drawing every particle (culling off).
    pub unculled_ms: f64,
    /// The culled frame without multisampling (`render.samples = 1`).
    pub single_sample_ms: f64,
    /// PNG encoding of one frame on the host.
    pub encode_ms: f64,
    /// The encoded frame, bytes.
    pub png_bytes: usize,
}

/// Times `frames` section frames of `scene`'s initial state at `size`, culled and not. The
/// physics runs without the neighbour list (integrator.skin = 0), so that a million particles
/// fit lavapipe's 128 MiB buffers; the renderer does not depend on it.
pub fn bench_render(ctx: Arc<GpuContext>, scene: &Scene, size: [u32; 2], frames: u32) -> Result<RenderRow> {
    use crate::render::job::{overlay_for, view_for, FrameOptions};
    use crate::render::output::{encode_png, FrameReader};
    let mut scene = scene.clone();
    scene.skin = 0.0;
    let st = setup::build(&scene)?;
    let sim = Simulation::new(ctx.clone(), &st.system)?;
    let opts = FrameOptions { size, ..Default::default() };
    let view = view_for(&st, &opts);
    let mut renderer = crate::render::Renderer::new(&ctx, size)?;
    let mut reader: FrameReader<()> = FrameReader::new(&ctx, size);
    let sample = crate::run::DepthSample::default();
    let overlay = overlay_for(&scene, &st, &view, size, 0.0, &sample);
    let mut time = |renderer: &mut crate::render::Renderer, culling: bool| -> Result<(f64, Vec<u8>)> {
        renderer.culling = culling;
        // One untimed frame compiles the pipelines and uploads the font atlas.
        renderer.draw(&ctx, &sim, &view, &overlay)?;
        reader.push(&ctx, renderer.target(), ())?;
        let mut rgba = reader.take(&ctx)?.map(|f| f.0).unwrap_or_default();
        let t0 = Instant::now();
        for _ in 0..frames {
            renderer.draw(&ctx, &sim, &view, &overlay)?;
            reader.push(&ctx, renderer.target(), ())?;
            rgba = reader.take(&ctx)?.map(|f| f.0).unwrap_or_default();
        }
        Ok((t0.elapsed().as_secs_f64() * 1e3 / frames.max(1) as f64, rgba))
    };
    let (unculled_ms, _) = time(&mut renderer, false)?;
    let (draw_readback_ms, rgba) = time(&mut renderer, true)?;
    let drawn = renderer.last_drawn(&ctx)?.unwrap_or(0);
    let (single_sample_ms, _) = time(&mut crate::render::Renderer::with_samples(&ctx, size, 1)?, true)?;
    let t1 = Instant::now();
    let mut png_bytes = 0;
    for _ in 0..frames {
        png_bytes = encode_png(&rgba, size)?.len();
    }
    let encode_ms = t1.elapsed().as_secs_f64() * 1e3 / frames.max(1) as f64;
    Ok(RenderRow {
        particles: st.system.n(),
        size,
        drawn,
        draw_readback_ms,
        unculled_ms,
        single_sample_ms,
        encode_ms,
        png_bytes,
    })
}

/// What one effect costs on a scene (`crater bench --effects`).
#[derive(Debug, Clone, serde::Serialize)]
pub struct EffectCost {
    pub effect: &'static str,
    /// GPU ms of its passes in every step, and per sample (run every `sample_every` steps).
    pub step_ms: f64,
    pub sample_ms: f64,
    /// GPU ms per run of its on-demand sequence (the crater profile), if it has one.
    pub demand_ms: Option<f64>,
    /// Its cost per step (step + sample / sample_every), ms, and in per cent of the core step.
    pub per_step_ms: f64,
    pub percent: f64,
    /// GPU memory of its buffers, bytes.
    pub bytes: u64,
}

/// The cost of every effect, measured on one simulation of `scene` with every effect named
/// (each pass owned by an effect is timed with timestamp queries, `steps` steps and as many
/// sample sequences after `warmup` steps), against the core's own passes (binning, forces,
/// Verlet, depth probe per sample). The plan is built unfused (`System::fuse_passes` off), so
/// that every effect's work is a pass of its own. Returns the core's ms per step and the table rows;
/// `None` without timestamp queries.
pub fn effect_costs(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    warmup: u64,
    steps: u32,
) -> Result<Option<(f64, Vec<EffectCost>)>> {
    use crate::scene::{Effect, Integrator};
    let mut s = scene.clone();
    let adaptive = matches!(s.integrator, Integrator::Adaptive { .. });
    s.effects = Effect::ALL.iter().copied().filter(|e| *e != Effect::AdaptiveStep || adaptive).collect();
    let mut st = setup::build(&s)?;
    st.system.fuse_passes = false;
    let every = st.system.sample_every.max(1) as f64;
    let mut sim = Simulation::new(ctx, &st.system)?;
    sim.advance(warmup)?;
    let plan = sim.plan().clone();
    let Some(step) = sim.profile_steps(steps)? else { return Ok(None) };
    let sample = sim.profile_ops(&plan.sample, steps)?.unwrap_or_default();
    let owner = |label: &str| plan.passes.iter().find(|p| p.label == label).and_then(|p| p.effect);
    let sum = |rows: &[(String, f64)], who: Option<&str>| {
        rows.iter().filter(|(l, _)| owner(l) == who).map(|r| r.1).sum::<f64>() + 0.0
    };
    let core = sum(&step, None) + sum(&sample, None) / every;
    let mut rows = Vec::new();
    for e in Effect::ALL.iter().filter(|e| st.system.effects.contains(e)) {
        let name = e.name();
        let demand_ms = match plan.on_demand.iter().find(|d| {
            d.ops.iter().any(|op| matches!(op, crate::sim::plan::Op::Pass(i) if plan.passes[*i].effect == Some(name)))
        }) {
            Some(d) => sim.profile_ops(&d.ops, steps.clamp(1, 20))?.map(|r| r.iter().map(|x| x.1).sum()),
            None => None,
        };
        let (step_ms, sample_ms) = (sum(&step, Some(name)), sum(&sample, Some(name)));
        let per_step_ms = step_ms + sample_ms / every;
        rows.push(EffectCost {
            effect: name,
            step_ms,
            sample_ms,
            demand_ms,
            per_step_ms,
            percent: 100.0 * per_step_ms / core,
            bytes: plan.buffers.iter().filter(|b| b.effect == Some(name)).map(|b| b.size).sum(),
        });
    }
    Ok(Some((core, rows)))
}

pub fn effects_table(
    adapter: &str,
    scene: &str,
    particles: usize,
    sample_every: u32,
    core_ms: f64,
    rows: &[EffectCost],
) -> String {
    let mut t = format!("adapter: {adapter}\nscene: {scene}, {particles} particles, a sample every {sample_every} steps; core step {core_ms:.3} ms (GPU)\n");
    t += "| effect | every step, ms | per sample, ms | on request, ms | per step, ms | % of a step | GPU memory |\n";
    t += "|---|---:|---:|---:|---:|---:|---:|\n";
    for r in rows {
        t += &format!(
            "| {} | {:.3} | {:.3} | {} | {:.3} | {:.1} | {} |\n",
            r.effect,
            r.step_ms,
            r.sample_ms,
            r.demand_ms.map(|m| format!("{m:.3}")).unwrap_or_else(|| "-".into()),
            r.per_step_ms,
            r.percent,
            crate::sim::plan::human_bytes(r.bytes)
        );
    }
    t
}
