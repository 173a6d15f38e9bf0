//! `crater study`: what accuracy costs in time, on replica sets, over a matrix of settings.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use crater::gpu::GpuContext;
use crater::study::{self, AbsorberVariant, Axes, PlateVariant, PotentialVariant, StopVariant};
use crater::Error;

use super::common::{parse_list, progress_bar, ListArg, PrecisionArg};

/// Arguments of `crater study`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML): the base setting every axis varies around.
    pub scene: PathBuf,
    /// Axis values to start from: quick (5 settings × 4 replicas at the quick scene's size) or
    /// full (every axis, 8 replicas, for a GPU). The options below replace a preset's axis.
    #[arg(long, default_value = "quick")]
    pub preset: String,
    /// Replicas per setting, [2, 64] (the preset's: quick 4, full 8).
    #[arg(long)]
    pub replicas: Option<u32>,
    /// Adaptive displacement bounds, a (`none` leaves the axis out).
    #[arg(long, value_parser = parse_list::<f64>)]
    pub adaptive: Option<ListArg<f64>>,
    /// Fixed steps, fractions of the LJ period T0.
    #[arg(long, value_parser = parse_list::<f64>)]
    pub fixed_steps: Option<ListArg<f64>>,
    /// Precisions of the integrator state: f32, f64.
    #[arg(long, value_parser = parse_list::<PrecisionArg>)]
    pub precisions: Option<ListArg<PrecisionArg>>,
    /// Potentials FORM-CUTOFF, e.g. truncated-2.1,shifted-2.1,truncated-2.5.
    #[arg(long, value_parser = parse_list::<PotentialVariant>)]
    pub potentials: Option<ListArg<PotentialVariant>>,
    /// Neighbour-list skins, a (0: the cell gather every step).
    #[arg(long, value_parser = parse_list::<f64>)]
    pub skins: Option<ListArg<f64>>,
    /// Plates WIDTHxTHICKNESS in ball diameters, e.g. 3x2,4x2.5,5x3.
    #[arg(long, value_parser = parse_list::<PlateVariant>)]
    pub plates: Option<ListArg<PlateVariant>>,
    /// Absorbing layers: `off` or a thickness in a, e.g. off,2,8.
    #[arg(long, value_parser = parse_list::<AbsorberVariant>)]
    pub absorbers: Option<ListArg<AbsorberVariant>>,
    /// Stop rules: settled-TOLERANCE or end_time, e.g. settled-0.01,end_time.
    #[arg(long, value_parser = parse_list::<StopVariant>)]
    pub stops: Option<ListArg<StopVariant>>,
    /// Ball particle counts (reported against the ladder, not the reference).
    #[arg(long, value_parser = parse_list::<u32>)]
    pub resolutions: Option<ListArg<u32>>,
    /// The master-curve ladder's table (ladder.csv, as `crater ladder` writes it): the
    /// resolution error is measured against its largest resolution at the base's B/κ.
    #[arg(long)]
    pub ladder: Option<PathBuf>,
    /// Particle-steps per second for the dry run's estimate (default: the base's measured rate,
    /// once its replicas are in the study's folder; `crater bench` measures one).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Output folder (default: out/<scene name>/study).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a key of the base scene (value parsed as TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Print the settings and the estimated wall time, and exit.
    #[arg(long)]
    pub dry_run: bool,
    /// Run every setting again instead of reusing finished replicas kept in OUT/runs/.
    #[arg(long)]
    pub fresh: bool,
    /// Checkpoint each replica every this many µs of simulated time (a killed study resumes
    /// inside the replica it was in).
    #[arg(long)]
    pub checkpoint_every_us: Option<f64>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let preset = &a.preset;
    let mut axes = Axes::preset(preset).ok_or_else(|| {
        super::common::usage(
            "preset",
            format!("unknown study preset `{preset}` (allowed: {})", Axes::PRESETS.join(", ")),
        )
    })?;
    macro_rules! take {
        ($opt:expr, $field:ident) => {
            if let Some(v) = $opt {
                axes.$field = v.0;
            }
        };
    }
    take!(a.adaptive, adaptive_bounds);
    take!(a.fixed_steps, fixed_steps);
    take!(a.potentials, potentials);
    take!(a.skins, skins);
    take!(a.plates, plates);
    take!(a.absorbers, absorbers);
    take!(a.stops, stops);
    take!(a.resolutions, resolutions);
    if let Some(v) = a.precisions {
        axes.precisions = v.0.into_iter().map(|p| p.0).collect();
    }
    if let Some(r) = a.replicas {
        axes.replicas = r;
    }
    if let Some(r) = a.rate {
        if !(r.is_finite() && r > 0.0) {
            return Err(super::common::usage("rate", format!("`{r}`: allowed a rate > 0 particle-steps/s")));
        }
    }
    if let Some(e) = a.checkpoint_every_us {
        if !(e.is_finite() && e > 0.0) {
            return Err(super::common::usage("checkpoint-every-us", format!("`{e}`: allowed a time > 0 µs")));
        }
    }
    let ladder = match &a.ladder {
        Some(p) => load_ladder(p)?,
        None => Vec::new(),
    };
    let base = study::Base::load(&a.scene, &a.set).map_err(anyhow::Error::from)?;
    for w in &base.scene.warnings {
        eprintln!("warning: {w}");
    }
    let out_dir = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&base.scene.name).join("study"));
    let opts =
        Options { dry_run: a.dry_run, fresh: a.fresh, quiet: a.quiet, rate: a.rate, every: a.checkpoint_every_us };
    cmd_study(&base, &axes, &out_dir, &ladder, opts)
}

fn load_ladder(path: &Path) -> anyhow::Result<Vec<study::analysis::LadderPoint>> {
    let text = crater::files::read_text(path, "ladder table", crater::files::TABLE_MAX_BYTES)?;
    study::analysis::parse_ladder_csv(&text).map_err(|e| {
        Error::Scene(crater::SceneError {
            origin: path.display().to_string(),
            line_col: None,
            key: None,
            message: format!("not a ladder table (ladder.csv, as `crater ladder` writes it): {e}"),
        })
        .into()
    })
}

struct Options {
    dry_run: bool,
    fresh: bool,
    quiet: bool,
    rate: Option<f64>,
    every: Option<f64>,
}

fn estimate_table(rows: &[study::EstimateRow]) -> String {
    let mut s = String::from(
        "| setting | particles | replicas done | est. steps/replica | est. s/replica | from | est. s to run |\n|---|---:|---:|---:|---:|---|---:|\n",
    );
    let (mut total, mut unknown) = (0.0, 0);
    for r in rows {
        let left = r.s_left();
        match left {
            Some(t) => total += t,
            None => unknown += 1,
        }
        let num = |x: Option<f64>, d: usize| x.map(|v| format!("{v:.d$}")).unwrap_or_else(|| "?".into());
        s += &format!(
            "| {} | {} | {}/{} | {} | {} | {} | {} |\n",
            r.label,
            r.particles,
            r.finished,
            r.replicas,
            num(r.steps, 0),
            num(r.s_per_replica, 1),
            r.source,
            num(left, 0)
        );
    }
    s += &format!("estimated wall time of what is left: {total:.0} s ({:.2} h)", total / 3600.0);
    if unknown > 0 {
        s += &format!(
            ", plus {unknown} settings with no estimate (nothing measured yet: the base's first replicas give the steps, `--rate` from `crater bench` the rate)"
        );
    }
    s.push('\n');
    s
}

fn cmd_study(
    base: &study::Base,
    axes: &Axes,
    out_dir: &Path,
    ladder: &[study::analysis::LadderPoint],
    o: Options,
) -> anyhow::Result<()> {
    let ctx = if o.dry_run { None } else { Some(Arc::new(GpuContext::new()?)) };
    let adapter_f64 = ctx.as_ref().is_none_or(|c| c.has_f64());
    let has_f64 = adapter_f64 && study::f64_allowed(base);
    let adapter = ctx.as_ref().map(|c| c.adapter_name()).unwrap_or_else(|| "(dry run: no adapter)".into());
    let settings = study::settings(&base.scene, axes, has_f64);
    // Every setting must make a valid scene that can be set up before anything runs.
    let jobs = study::jobs(base, &settings, axes.replicas, &adapter, out_dir)?;
    if o.dry_run {
        return print_plan(base, &settings, &jobs, axes.replicas, out_dir, o.rate);
    }
    // Before any run: the study's folder must be writable (and no other crater writes it).
    let claim = crater::report::check_writable(out_dir)?;
    let result = (|| -> anyhow::Result<()> {
        let ctx = ctx.expect("a context outside dry runs");
        eprintln!("adapter: {adapter}");
        if !adapter_f64 {
            eprintln!("warning: the adapter has no 64-bit floats in shaders: the reference keeps the base's precision and the f64 settings are left out");
        } else if !has_f64 {
            eprintln!("warning: the scene's effects do not allow the f64 state: the reference keeps the base's precision and the f64 settings are left out");
        }
        eprint!("{}", estimate_table(&study::estimate(&jobs, o.rate)));
        let bar = if o.quiet { indicatif::ProgressBar::hidden() } else { progress_bar(None) };
        let started = std::time::Instant::now();
        let n = jobs.len();
        let mut last_job = usize::MAX;
        let results = study::run_all(ctx, &jobs, o.every, o.fresh, |i, e| {
            use crater::replicas::Event;
            let say = |line: String| if o.quiet { eprintln!("{line}") } else { bar.println(line) };
            match e {
                Event::Start { index, total } => {
                    if i != last_job {
                        if i == 1 && last_job == 0 {
                            // The base is measured now: the rest's estimate from it.
                            let rows = study::estimate(&jobs, o.rate);
                            let left: f64 = rows[1..].iter().filter_map(|r| r.s_left()).sum();
                            say(format!("estimated time for the other settings: {left:.0} s ({:.2} h)", left / 3600.0));
                        }
                        last_job = i;
                    }
                    bar.set_message(format!("[{}/{n}] {} replica {}/{total}", i + 1, jobs[i].setting.label, index + 1));
                }
                Event::Sample { progress, .. } => {
                    let s = &progress.sample;
                    bar.set_message(format!(
                        "[{}/{n}] {}: t = {:.1} µs  {:.0} steps/s  h/d {:.3}",
                        i + 1,
                        jobs[i].setting.label,
                        s.time_us,
                        progress.steps_per_s,
                        s.h_over_d
                    ));
                }
                Event::Done { run, total } => {
                    let what = if run.reused { ", reused" } else { "" };
                    say(format!(
                        "[{}/{n}] {} replica {}/{total}: h/d {:.3}, {} steps, {:.0} s{what} ({:.0} s so far)",
                        i + 1,
                        jobs[i].setting.label,
                        run.index + 1,
                        run.summary.h_over_d,
                        run.summary.steps,
                        run.summary.wall_s,
                        started.elapsed().as_secs_f64()
                    ));
                }
            }
        });
        bar.finish_and_clear();
        let results = results?;
        let b = results.iter().find(|r| r.setting.axis == study::Axis::Base).and_then(|r| r.b.zip(r.kappa));
        let analysed = study::analysis::analyse(
            results,
            axes.replicas,
            Some(study::base_step(&base.scene)),
            b.map(|(b, _)| b),
            b.map(|(b, k)| b / k),
            ladder,
        );
        let wall = started.elapsed().as_secs_f64();
        let md = study::output::markdown(&analysed, &base.scene.name, &adapter, Some(wall));
        print!("{md}");
        let files = study::output::write(out_dir, &analysed, &base.scene.name, &adapter, Some(wall))
            .with_context(|| "writing the study")?;
        for f in files {
            println!("wrote {}", f.display());
        }
        println!("study wall time: {wall:.0} s");
        Ok(())
    })();
    if result.is_err() {
        crater::report::remove_created(&claim);
    }
    result
}

/// The dry run: the settings and the estimate of what is left.
fn print_plan(
    base: &study::Base,
    settings: &[study::Setting],
    jobs: &[study::Job],
    replicas: u32,
    out_dir: &Path,
    rate: Option<f64>,
) -> anyhow::Result<()> {
    println!("study of {}: {} settings × {} replicas", base.scene.name, jobs.len(), replicas);
    for (i, j) in jobs.iter().enumerate() {
        println!("  {:>2}. [{}] {}", i + 1, j.setting.axis.name(), j.setting.label);
    }
    // A dry run has no adapter: the folder's replicas were keyed by one. Look them up under
    // every adapter name the folder's inputs give.
    let rows = dry_estimate(base, settings, replicas, out_dir, rate)?;
    print!("{}", estimate_table(&rows));
    Ok(())
}

/// The dry run's estimate: the folder's replicas were keyed by the adapter that ran them,
/// which a dry run does not open; the adapter named in the base's first replica is used.
fn dry_estimate(
    base: &study::Base,
    settings: &[study::Setting],
    replicas: u32,
    out_dir: &Path,
    rate: Option<f64>,
) -> anyhow::Result<Vec<study::EstimateRow>> {
    let adapter = adapter_in_folder(out_dir).unwrap_or_default();
    let jobs = study::jobs(base, settings, replicas, &adapter, out_dir)?;
    Ok(study::estimate(&jobs, rate))
}

/// The adapter named by the newest inputs.txt under OUT/runs/*/ (the study writes it last).
fn adapter_in_folder(out_dir: &Path) -> Option<String> {
    let mut newest: Option<(std::time::SystemTime, String)> = None;
    for e in std::fs::read_dir(out_dir.join("runs")).ok()?.flatten() {
        let p = e.path().join("inputs.txt");
        let text = crater::files::read_text(&p, "study inputs", crater::files::TABLE_MAX_BYTES);
        let (Ok(meta), Ok(text)) = (std::fs::metadata(&p), text) else { continue };
        let Some(a) = text.split("\n# adapter\n").nth(1).and_then(|t| t.lines().next()) else { continue };
        let t = meta.modified().ok()?;
        if newest.as_ref().is_none_or(|(n, _)| t > *n) {
            newest = Some((t, a.to_string()));
        }
    }
    newest.map(|(_, a)| a)
}
