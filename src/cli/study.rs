//! `crater study`: what accuracy costs in time, over a matrix of settings.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use crater::gpu::GpuContext;
use crater::Error;

use super::common::{load_scene, parse_list, progress_bar, ListArg, PrecisionArg};

/// Arguments of `crater study`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML): the base setting every axis varies around.
    pub scene: PathBuf,
    /// Axis values to start from: quick (11 runs, under 15 min on 2 CPU cores) or full.
    #[arg(long, default_value = "quick")]
    pub preset: String,
    /// Ball particle counts (replaces the preset's; `none` leaves the axis out).
    #[arg(long, value_parser = parse_list::<u32>)]
    pub resolutions: Option<ListArg<u32>>,
    /// Fixed steps, fractions of the LJ period T0.
    #[arg(long, value_parser = parse_list::<f64>)]
    pub fixed_steps: Option<ListArg<f64>>,
    /// Adaptive displacement bounds, a.
    #[arg(long, value_parser = parse_list::<f64>)]
    pub adaptive: Option<ListArg<f64>>,
    /// Potentials FORM-CUTOFF, e.g. truncated-2.1,shifted-2.1,truncated-2.5.
    #[arg(long, value_parser = parse_list::<crater::study::PotentialVariant>)]
    pub potentials: Option<ListArg<crater::study::PotentialVariant>>,
    /// Precisions of the integrator state: f32, f64.
    #[arg(long, value_parser = parse_list::<PrecisionArg>)]
    pub precisions: Option<ListArg<PrecisionArg>>,
    /// Output folder (default: out/<scene name>/study).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a key of the base scene (value parsed as TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the settings and exit.
    #[arg(long)]
    pub dry_run: bool,
    /// Run every setting again instead of reusing finished runs kept in OUT/runs/.
    #[arg(long)]
    pub fresh: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let preset = &a.preset;
    let mut axes = crater::study::Axes::preset(preset).ok_or_else(|| {
        super::common::usage(
            "preset",
            format!("unknown study preset `{preset}` (allowed: {})", crater::study::Axes::PRESETS.join(", ")),
        )
    })?;
    if let Some(v) = a.resolutions {
        axes.resolutions = v.0;
    }
    if let Some(v) = a.fixed_steps {
        axes.fixed_steps = v.0;
    }
    if let Some(v) = a.adaptive {
        axes.adaptive_bounds = v.0;
    }
    if let Some(v) = a.potentials {
        axes.potentials = v.0;
    }
    if let Some(v) = a.precisions {
        axes.precisions = v.0.into_iter().map(|p| p.0).collect();
    }
    cmd_study(&a.scene, &axes, a.out, &a.set, a.dry_run, a.fresh, a.quiet)
}

fn cmd_study(
    path: &Path,
    axes: &crater::study::Axes,
    out: Option<PathBuf>,
    set: &[String],
    dry_run: bool,
    fresh: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    use crater::study;
    let base = load_scene(path, set)?;
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&base.name).join("study"));
    let ctx = if dry_run { None } else { Some(Arc::new(GpuContext::new()?)) };
    let has_f64 = ctx.as_ref().is_none_or(|c| c.has_f64());
    let settings = study::settings(&base, axes, has_f64);
    // Every setting must make a valid scene before anything runs.
    for s in &settings {
        study::validate_setting(&base, s).map_err(Error::Scene)?;
    }
    if dry_run {
        println!("study of {}: {} runs", base.name, settings.len());
        for (i, s) in settings.iter().enumerate() {
            println!("  {:>2}. [{}] {}", i + 1, s.axis.name(), s.label);
        }
        return Ok(());
    }
    // Before any run: the study's folder must be writable.
    let created = crater::report::check_writable(&out_dir)?;
    let result = (|| -> anyhow::Result<()> {
        let ctx = ctx.expect("a context outside dry runs");
        let adapter = ctx.adapter_name();
        eprintln!("adapter: {adapter}");
        if !has_f64 && axes.precisions.contains(&crater::scene::Precision::F64) {
            eprintln!("warning: the adapter has no 64-bit floats in shaders: the f64 settings are left out");
        }
        let bar = if quiet { indicatif::ProgressBar::hidden() } else { progress_bar(None) };
        let started = std::time::Instant::now();
        let results = study::run_all(
            ctx,
            &base,
            &settings,
            Some(out_dir.as_path()),
            !fresh,
            |i, n, s, reused| {
                let what = if reused { ", reusing the earlier run" } else { "" };
                let line =
                    format!("[{}/{n}] {}{what} ({:.0} s so far)", i + 1, s.label, started.elapsed().as_secs_f64());
                if quiet {
                    eprintln!("{line}");
                } else {
                    bar.println(line);
                }
            },
            |p| {
                let s = &p.sample;
                bar.set_message(format!(
                    "t = {:.1} µs  {:.0} steps/s  h/d {:.3}",
                    s.time_us, p.steps_per_s, s.h_over_d
                ));
            },
        );
        bar.finish_and_clear();
        let analysed = study::analysis::analyse(results?);
        let md = study::output::markdown(&analysed, &base.name, &adapter);
        print!("{md}");
        let files =
            study::output::write(&out_dir, &analysed, &base.name, &adapter).with_context(|| "writing the study")?;
        for f in files {
            println!("wrote {}", f.display());
        }
        println!("study wall time: {:.0} s", started.elapsed().as_secs_f64());
        Ok(())
    })();
    if result.is_err() {
        crater::report::remove_created(&created);
    }
    result
}
