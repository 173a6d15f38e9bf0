//! `crater bench`: particle-steps per second, per-pass and per-effect costs, render times.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crater::gpu::GpuContext;
use crater::scene::Scene;
use crater::{bench, Error};

use super::common::load_scene;

/// Arguments of `crater bench`.
#[derive(clap::Args)]
pub struct Args {
    /// Base scene (its metal, speed and model; sizes are set by the benchmark).
    #[arg(long, default_value = "scenes/copper-1046.toml")]
    pub scene: PathBuf,
    /// Total particle counts to time.
    #[arg(long, value_delimiter = ',')]
    pub sizes: Option<Vec<u64>>,
    /// Timed steps per size.
    #[arg(long, default_value_t = 200)]
    pub steps: u64,
    /// Untimed steps before timing.
    #[arg(long, default_value_t = 20)]
    pub warmup: u64,
    /// Override a key of the base scene (value parsed as TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Also print the GPU time of each pass of a step (needs timestamp queries).
    #[arg(long)]
    pub passes: bool,
    /// Build the plan without pass fusion (the velocity corrections after the second kick as
    /// passes of their own, as `--effects` does), to compare with the fused default.
    #[arg(long)]
    pub unfused: bool,
    /// Print each effect's cost in per cent of a step instead, measured on the scene itself
    /// (or at each of --sizes) with every effect on, from timestamp queries.
    #[arg(long)]
    pub effects: bool,
    /// Time the renderer instead: frame time (1280x720 section, read back, PNG-encoded) at
    /// each size.
    #[arg(long)]
    pub render: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if a.render {
        cmd_bench_render(&a.scene, a.sizes, &a.set)
    } else if a.effects {
        cmd_bench_effects(&a.scene, a.sizes, a.steps, a.warmup, &a.set)
    } else {
        cmd_bench(&a.scene, a.sizes, a.steps, a.warmup, &a.set, a.passes, !a.unfused)
    }
}

fn cmd_bench(
    path: &Path,
    sizes: Option<Vec<u64>>,
    steps: u64,
    warmup: u64,
    set: &[String],
    passes: bool,
    fuse: bool,
) -> anyhow::Result<()> {
    let base = load_scene(path, set)?;
    let ctx = Arc::new(GpuContext::new()?);
    let sizes = sizes.unwrap_or_else(|| bench::DEFAULT_SIZES.to_vec());
    let mut rows = Vec::new();
    for &total in &sizes {
        let scene = bench::scene_for(&base, total);
        eprintln!("timing ~{total} particles ...");
        rows.push(bench::bench_scene(ctx.clone(), &scene, warmup, steps, fuse)?);
    }
    println!(
        "scene: {} (ball + 4d x 4d x 2d plate), {}{}",
        base.name,
        run_policy(&base),
        if fuse { "" } else { ", passes unfused" }
    );
    print!("{}", bench::table(&ctx.adapter_name(), &rows));
    if passes {
        for (total, row) in sizes.iter().zip(&rows) {
            let scene = bench::scene_for(&base, *total);
            let Some(prof) = bench::profile_scene(ctx.clone(), &scene, warmup, 20, fuse)? else {
                println!("(the adapter has no timestamp queries: no per-pass times)");
                break;
            };
            let sum: f64 = prof.iter().map(|p| p.1).sum();
            println!("\nGPU time per pass, {} particles (mean of 20 steps, one compute pass each):", row.particles);
            println!("| pass | ms | share |\n|---|---:|---:|");
            for (label, ms) in prof {
                println!("| {label} | {ms:.3} | {:.1}% |", 100.0 * ms / sum);
            }
            println!("| total | {sum:.3} | |");
        }
    }
    Ok(())
}

fn cmd_bench_effects(
    path: &Path,
    sizes: Option<Vec<u64>>,
    steps: u64,
    warmup: u64,
    set: &[String],
) -> anyhow::Result<()> {
    let base = load_scene(path, set)?;
    let ctx = Arc::new(GpuContext::new()?);
    let scenes: Vec<Scene> = match sizes {
        Some(sizes) => sizes.iter().map(|&t| bench::scene_for(&base, t)).collect(),
        None => vec![base.clone()],
    };
    for scene in scenes {
        let st = crater::sim::setup::build(&scene).map_err(Error::Scene)?;
        eprintln!("profiling {} particles with every effect ...", st.system.n());
        let Some((core, rows)) = bench::effect_costs(ctx.clone(), &scene, warmup, steps.min(u32::MAX as u64) as u32)?
        else {
            anyhow::bail!("the adapter has no timestamp queries: effect costs need them");
        };
        println!(
            "{}",
            bench::effects_table(&ctx.adapter_name(), &scene.name, st.system.n(), st.system.sample_every, core, &rows)
        );
    }
    Ok(())
}

fn cmd_bench_render(path: &Path, sizes: Option<Vec<u64>>, set: &[String]) -> anyhow::Result<()> {
    let base = load_scene(path, set)?;
    let ctx = Arc::new(GpuContext::new()?);
    let sizes = sizes.unwrap_or_else(|| vec![32_000, 256_000, 1_000_000]);
    println!("adapter: {}", ctx.adapter_name());
    println!("| particles | frame | drawn (culled) | draw + read-back, ms | same, every particle drawn, ms | same culled, no MSAA, ms | PNG encode, ms | PNG KiB | total, ms |\n|---:|---|---:|---:|---:|---:|---:|---:|---:|");
    for total in sizes {
        let scene = bench::scene_for(&base, total);
        eprintln!("rendering ~{total} particles ...");
        let r = bench::bench_render(ctx.clone(), &scene, [1280, 720], 5)?;
        println!(
            "| {} | {}x{} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.0} | {:.1} |",
            r.particles,
            r.size[0],
            r.size[1],
            r.drawn,
            r.draw_readback_ms,
            r.unculled_ms,
            r.single_sample_ms,
            r.encode_ms,
            r.png_bytes as f64 / 1024.0,
            r.draw_readback_ms + r.encode_ms
        );
    }
    Ok(())
}

fn run_policy(s: &Scene) -> String {
    format!("{:?}", s.integrator)
}
