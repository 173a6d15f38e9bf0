//! The `crater` command line: argument parsing, progress bars, exit codes. Everything else
//! lives in the library.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context;
use clap::{Parser, Subcommand};
use crater::gpu::{self, GpuContext};
use crater::scene::Scene;
use crater::sim::plan::Plan;
use crater::sim::setup;
use crater::campaign::{self, Calibration, ReferenceCurve};
use crater::{bench, report, Error};

#[derive(Parser)]
#[command(name = "crater", version, about = "GPU discrete-element simulation of a ball penetrating a plate")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene to its end and write summary.json and depth.csv.
    Run {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Output folder (default: the scene's output.dir, else out/<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a scene key: --set projectile.speed_m_s=1500 (value parsed as TOML).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Use the kappa of this calibration file (written by `crater calibrate`); --set
        /// model.kappa still overrides it.
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// Print the passes and buffers the run would create, then exit.
        #[arg(long)]
        dry_run: bool,
        /// With run.replicas > 1: run every replica again instead of reusing the finished
        /// ones in OUT/replicas/ that were made from the same inputs.
        #[arg(long)]
        fresh: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Run a scene and write frames of the crater as it forms (PNG sequence + crater.apng).
    Render {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Output folder for the frames (default: out/<scene name>/frames).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Simulated time between frames, µs (default: about 60 frames over the run).
        #[arg(long)]
        every_us: Option<f64>,
        /// Write only the last frame.
        #[arg(long = "final")]
        final_only: bool,
        /// Frame size, WIDTHxHEIGHT (default: render.size, 1280x720).
        #[arg(long, value_parser = parse_size)]
        size: Option<[u32; 2]>,
        /// Colour mode: body, speed, kinetic, displacement (adds the `displacement` effect) or
        /// damage (adds the `damage` effect);
        /// default: render.color.
        #[arg(long)]
        color: Option<crater::render::ColorMode>,
        /// Colour-map range LOW:HIGH in m/s (speed), J (kinetic) or mm (displacement).
        #[arg(long, value_parser = parse_range)]
        range: Option<(f64, f64)>,
        /// Camera preset: section, oblique or top (default: render.camera); replaces an
        /// explicit camera of the scene.
        #[arg(long)]
        camera: Option<crater::render::Preset>,
        /// Normal of the cut-away plane, X,Y,Z (the side it points to is hidden; default:
        /// render.cut_normal, 0,-1,0).
        #[arg(long, value_parser = parse_vec3)]
        cut_normal: Option<[f32; 3]>,
        /// Offset of the cut-away plane along its normal, mm (default: render.cut_offset_mm).
        #[arg(long)]
        cut_offset_mm: Option<f64>,
        /// Show the whole scene (no cut-away).
        #[arg(long)]
        no_cut: bool,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[arg(long, short)]
        quiet: bool,
    },
    /// Open the interactive explorer: a window that runs the scene live, with a control panel.
    View {
        /// Scene file (TOML).
        scene: PathBuf,
        /// Folder for saved views and recordings (default: out/<scene name>/view).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Window size, WIDTHxHEIGHT (default 1280x800).
        #[arg(long, value_parser = parse_size)]
        size: Option<[u32; 2]>,
        /// Start paused.
        #[arg(long)]
        paused: bool,
        /// Resolution of the drawn view, as a share of the window's pixels (0.25 to 1; lower
        /// draws faster on a software adapter).
        #[arg(long, default_value_t = 1.0, value_parser = parse_resolution)]
        resolution: f32,
        /// Draw this many frames, then exit (for scripts and tests).
        #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
        frames: Option<u64>,
        /// After the last of --frames, save the window's image to this PNG.
        #[arg(long, requires = "frames")]
        screenshot: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Particle-steps per second of the standard impact scene at several sizes.
    Bench {
        /// Base scene (its metal, speed and model; sizes are set by the benchmark).
        #[arg(long, default_value = "scenes/copper-1046.toml")]
        scene: PathBuf,
        /// Total particle counts to time.
        #[arg(long, value_delimiter = ',')]
        sizes: Option<Vec<u64>>,
        /// Timed steps per size.
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Untimed steps before timing.
        #[arg(long, default_value_t = 20)]
        warmup: u64,
        /// Override a key of the base scene (value parsed as TOML).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Also print the GPU time of each pass of a step (needs timestamp queries).
        #[arg(long)]
        passes: bool,
        /// Print each effect's cost in per cent of a step instead, measured on the scene itself
        /// (or at each of --sizes) with every effect on, from timestamp queries.
        #[arg(long)]
        effects: bool,
        /// Time the renderer instead: frame time (1280x720 section, read back, PNG-encoded) at
        /// each size.
        #[arg(long)]
        render: bool,
    },
    /// What accuracy costs in time: run a scene under a matrix of settings (resolution, time
    /// step, potential, precision) and write study.csv, study.md and pareto.png.
    Study {
        /// Scene file (TOML): the base setting every axis varies around.
        scene: PathBuf,
        /// Axis values to start from: quick (11 runs, under 15 min on 2 CPU cores) or full.
        #[arg(long, default_value = "quick")]
        preset: String,
        /// Ball particle counts (replaces the preset's; `none` leaves the axis out).
        #[arg(long, value_parser = parse_list::<u32>)]
        resolutions: Option<ListArg<u32>>,
        /// Fixed steps, fractions of the LJ period T0.
        #[arg(long, value_parser = parse_list::<f64>)]
        fixed_steps: Option<ListArg<f64>>,
        /// Adaptive displacement bounds, a.
        #[arg(long, value_parser = parse_list::<f64>)]
        adaptive: Option<ListArg<f64>>,
        /// Potentials FORM-CUTOFF, e.g. truncated-2.1,shifted-2.1,truncated-2.5.
        #[arg(long, value_parser = parse_list::<crater::study::PotentialVariant>)]
        potentials: Option<ListArg<crater::study::PotentialVariant>>,
        /// Precisions of the integrator state: f32, f64.
        #[arg(long, value_parser = parse_list::<PrecisionArg>)]
        precisions: Option<ListArg<PrecisionArg>>,
        /// Output folder (default: out/<scene name>/study).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a key of the base scene (value parsed as TOML).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Print the settings and exit.
        #[arg(long)]
        dry_run: bool,
        /// Run every setting again instead of reusing finished runs kept in OUT/runs/.
        #[arg(long)]
        fresh: bool,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Find kappa (E = kappa H V_p) so that the final h/d matches the reference curve at one B.
    Calibrate {
        /// Scene file (TOML); its resolution is the one the kappa belongs to.
        scene: PathBuf,
        /// Metal of ball and plate (built-in or a [metals] key of the scene).
        #[arg(long, default_value = "copper")]
        metal: String,
        /// The impact parameter B = rho v^2 / H to match at (sets the speed).
        #[arg(long, default_value_t = 15.0)]
        at_b: f64,
        /// Relative tolerance on h/d.
        #[arg(long, default_value_t = 0.01)]
        tolerance: f64,
        /// Most runs to make.
        #[arg(long, default_value_t = 12)]
        max_trials: u32,
        /// First kappa to try (default: the scene's).
        #[arg(long)]
        kappa_start: Option<f64>,
        /// Reference curve CSV (B,h_over_d; default: the shipped stand-in).
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Calibration file to write (default: out/<scene name>/calibration.json); each trial's
        /// outputs go beside it in trials/.
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run every metal x speed combination (resumable), write sweep.csv, sweep.md and figures.
    Sweep {
        /// Scene file (TOML): everything but metal and speed.
        scene: PathBuf,
        /// Metals, comma-separated.
        #[arg(long, value_delimiter = ',', default_value = "aluminium,copper,steel,duralumin")]
        metals: Vec<String>,
        /// Speeds, m/s: START:STOP:STEP (inclusive) or v1,v2,...
        #[arg(long, default_value = "500:2500:250")]
        speeds: String,
        /// Use the kappa of this calibration file (default: the scene's kappa).
        #[arg(long)]
        calibration: Option<PathBuf>,
        /// Reference curve CSV (default: the shipped stand-in).
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Speed at which each metal's E is fitted for the E-against-H figure, m/s.
        #[arg(long, default_value_t = 1500.0)]
        fit_speed: f64,
        /// Speed of the depth-against-time figure, m/s (the nearest swept speed is used).
        #[arg(long, default_value_t = 1500.0)]
        depth_speed: f64,
        /// Output folder (default: out/sweep-<scene name>).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Measure how much of a longitudinal pulse the absorbing layer reflects, for each
    /// combination of layer thickness, damping rate, profile power and pulse width (a Markdown
    /// table). The defaults measure the scenes' default layer.
    Absorber {
        /// Layer thicknesses, a.
        #[arg(long, value_delimiter = ',', default_value = "4")]
        thickness: Vec<f64>,
        /// Damping rates at the plate's face, per bond period T0.
        #[arg(long, value_delimiter = ',', default_value = "7")]
        rates: Vec<f64>,
        /// Pulse half widths sigma, a (Gaussian strain profile).
        #[arg(long, value_delimiter = ',', default_value = "1.5,3,6,12")]
        sigma: Vec<f64>,
        /// Peak strain of the pulse.
        #[arg(long, default_value_t = 0.01)]
        strain: f64,
        /// Powers of the layer's damping profile (rate s^power).
        #[arg(long, value_delimiter = ',', default_value = "5")]
        power: Vec<f64>,
        /// Length of the undamped plate above the layer, a.
        #[arg(long, default_value_t = 96.0)]
        interior: f64,
    },
    /// List the adapters and their limits.
    Info,
}

/// A comma-separated list on the command line (`none` for an empty one).
#[derive(Debug, Clone)]
struct ListArg<T>(Vec<T>);

fn parse_list<T: std::str::FromStr + Clone + Send + Sync + 'static>(s: &str) -> Result<ListArg<T>, String>
where
    T::Err: std::fmt::Display,
{
    if s.trim() == "none" {
        return Ok(ListArg(Vec::new()));
    }
    s.split(',')
        .map(|x| {
            let x = x.trim();
            x.parse::<T>().map_err(|e| {
                let e = e.to_string();
                if e.contains(&format!("`{x}`")) {
                    e
                } else {
                    format!("`{x}`: {e}")
                }
            })
        })
        .collect::<Result<Vec<_>, _>>()
        .map(ListArg)
}

/// `f32` or `f64`.
#[derive(Debug, Clone, Copy)]
struct PrecisionArg(crater::scene::Precision);

impl std::str::FromStr for PrecisionArg {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "f32" => Ok(PrecisionArg(crater::scene::Precision::F32)),
            "f64" => Ok(PrecisionArg(crater::scene::Precision::F64)),
            _ => Err("expected f32 or f64".into()),
        }
    }
}

/// Mesa's drivers complain unless XDG_RUNTIME_DIR names a private directory.
fn ensure_runtime_dir() {
    let ok = std::env::var_os("XDG_RUNTIME_DIR").map(|d| Path::new(&d).is_dir()).unwrap_or(false);
    if !ok {
        // One private folder reused by every run, so runs leave nothing new behind.
        let dir = std::env::temp_dir().join("crater-xdg-runtime");
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            // Single-threaded here: nothing else reads the environment yet.
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
}

fn main() -> ExitCode {
    ensure_runtime_dir();
    let cli = Cli::parse();
    match dispatch(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let code = match e.downcast_ref::<Error>() {
                Some(Error::Scene(_)) => 2,
                _ => 1,
            };
            eprintln!("error: {e:#}");
            ExitCode::from(code)
        }
    }
}

fn load_scene(path: &Path, set: &[String]) -> anyhow::Result<Scene> {
    let scene = Scene::load(path, set).map_err(Error::Scene)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Run { scene, out, set, calibration, dry_run, fresh, quiet } => {
            let set = with_calibration(calibration.as_deref(), &set)?;
            cmd_run(&scene, out, &set, dry_run, fresh, quiet)
        }
        Command::Calibrate { scene, metal, at_b, tolerance, max_trials, kappa_start, reference, out, set } => {
            let mut spec = campaign::CalibrationSpec::new(metal, at_b);
            spec.tolerance = tolerance;
            spec.max_trials = max_trials;
            spec.kappa_start = kappa_start;
            cmd_calibrate(&scene, &spec, reference.as_deref(), out, &set)
        }
        Command::Sweep { scene, metals, speeds, calibration, reference, fit_speed, depth_speed, out, set } => {
            cmd_sweep(&scene, metals, &speeds, calibration.as_deref(), reference.as_deref(), fit_speed, depth_speed, out, &set)
        }
        Command::Bench { scene, sizes, steps, warmup, set, passes, effects, render } => {
            if render {
                cmd_bench_render(&scene, sizes, &set)
            } else if effects {
                cmd_bench_effects(&scene, sizes, steps, warmup, &set)
            } else {
                cmd_bench(&scene, sizes, steps, warmup, &set, passes)
            }
        }
        Command::Info => cmd_info(),
        Command::Absorber { thickness, rates, sigma, strain, power, interior } => {
            cmd_absorber(&thickness, &rates, &sigma, strain, &power, interior)
        }
        Command::Study {
            scene,
            preset,
            resolutions,
            fixed_steps,
            adaptive,
            potentials,
            precisions,
            out,
            set,
            dry_run,
            fresh,
            quiet,
        } => {
            let mut axes = crater::study::Axes::preset(&preset).ok_or_else(|| {
                anyhow::anyhow!("unknown study preset `{preset}` (allowed: {})", crater::study::Axes::PRESETS.join(", "))
            })?;
            if let Some(v) = resolutions {
                axes.resolutions = v.0;
            }
            if let Some(v) = fixed_steps {
                axes.fixed_steps = v.0;
            }
            if let Some(v) = adaptive {
                axes.adaptive_bounds = v.0;
            }
            if let Some(v) = potentials {
                axes.potentials = v.0;
            }
            if let Some(v) = precisions {
                axes.precisions = v.0.into_iter().map(|p| p.0).collect();
            }
            cmd_study(&scene, &axes, out, &set, dry_run, fresh, quiet)
        }
        Command::View { scene, out, size, paused, resolution, frames, screenshot, set } => {
            cmd_view(&scene, out, size, paused, resolution, frames, screenshot, &set)
        }
        Command::Render {
            scene,
            out,
            every_us,
            final_only,
            size,
            color,
            range,
            camera,
            cut_normal,
            cut_offset_mm,
            no_cut,
            set,
            quiet,
        } => {
            let flags = RenderFlags { size, color, range, camera, cut_normal, cut_offset_mm, no_cut };
            cmd_render(&scene, out, every_us, final_only, &flags, &set, quiet)
        }
    }
}

fn cmd_run(path: &Path, out: Option<PathBuf>, set: &[String], dry_run: bool, fresh: bool, quiet: bool) -> anyhow::Result<()> {
    let scene = load_scene(path, set)?;
    let st = setup::build(&scene).map_err(Error::Scene)?;
    if dry_run {
        let plan = Plan::new(&st.system);
        println!(
            "scene {}: {} particles ({} ball, {} plate), grid {}x{}x{} cells{}",
            scene.name,
            st.system.n(),
            st.info.ball_particles,
            st.info.plate_particles,
            st.system.grid.dims[0],
            st.system.grid.dims[1],
            st.system.grid.dims[2],
            if scene.run.replicas > 1 { format!(", {} replicas run one after another", scene.run.replicas) } else { String::new() }
        );
        print!("{}", plan.describe());
        return Ok(());
    }
    let out_dir = out
        .or_else(|| scene.output.dir.clone())
        .unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    // Before any step: a run must not be lost at the end to a folder it cannot write.
    let created = report::check_writable(&out_dir)?;
    let result = run_and_write(path, &scene, &out_dir, set, fresh, quiet);
    if result.is_err() {
        report::remove_created(&created);
    }
    result
}

fn run_and_write(path: &Path, scene: &Scene, out_dir: &Path, set: &[String], fresh: bool, quiet: bool) -> anyhow::Result<()> {
    let n = scene.run.replicas;
    if fresh && n > 1 {
        let dir = out_dir.join("replicas");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|source| Error::Write { path: dir.clone(), source })?;
        }
    }
    let ctx = Arc::new(GpuContext::new()?);
    eprintln!("adapter: {}", ctx.adapter_name());
    let scene_text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let inputs = format!(
        "# the inputs of this replica; a rerun reuses it only if they match\n{scene_text}\n# overrides\n{}\n",
        set.join("\n")
    );
    let mut bar = None;
    let set_result = crater::replicas::run_replicas(ctx, scene, Some(out_dir), &inputs, |ev| match ev {
        crater::replicas::Event::Start { index, total } => {
            let b = if quiet { indicatif::ProgressBar::hidden() } else { progress_bar(scene.run.end_us) };
            if total > 1 {
                b.set_prefix(format!("replica {index} of {total}"));
            }
            bar = Some(b);
        }
        crater::replicas::Event::Sample { progress: p, .. } => {
            let s = &p.sample;
            if let Some(b) = &bar {
                if let Some(end) = p.end_us {
                    b.set_position((s.time_us / end * 1000.0).min(1000.0) as u64);
                }
                b.set_message(format!(
                    "t = {:.2} µs  {:.0} steps/s  depth {:.2} mm (h/d {:.3}), front {:.2} mm",
                    s.time_us, p.steps_per_s, s.depth_mm, s.h_over_d, s.front_mm
                ));
            }
        }
        crater::replicas::Event::Done { run, total } => {
            if let Some(b) = bar.take() {
                b.finish_and_clear();
            }
            if total > 1 {
                let r = &run.summary;
                eprintln!(
                    "replica {:2} of {total}: h/d = {:.4}, front/d = {:.4}, deepest {:.4} at {:.1} µs, {}{} ({} steps, {:.1} s), offset ({:.3}, {:.3}) a",
                    run.index,
                    r.h_over_d,
                    r.front_over_d,
                    r.max_h_over_d,
                    r.max_depth_us,
                    if r.settled { "settled" } else { "NOT settled" },
                    if run.reused { ", done earlier" } else { "" },
                    r.steps,
                    r.wall_s,
                    r.impact_offset_a[0],
                    r.impact_offset_a[1]
                );
            }
        }
    });
    if let Some(b) = bar.take() {
        b.finish_and_clear();
    }
    let set_result = set_result?;
    for w in set_result.summary.warnings.iter().skip(scene.warnings.len()) {
        eprintln!("warning: {w}");
    }
    print!("{}", report::summary_table(&set_result.summary));
    if n > 1 {
        let r = set_result.stats();
        println!(
            "h/d = {:.4} ± {:.4} (mean ± standard error over {n} replicas), front/d = {:.4} ± {:.4}; {} of {n} settled",
            r.h_over_d_mean,
            r.h_over_d_stderr.unwrap_or(0.0),
            r.front_over_d_mean,
            r.front_over_d_stderr.unwrap_or(0.0),
            r.replicas_settled
        );
    }
    let files = report::write_replica_set(out_dir, &set_result).with_context(|| "writing the results")?;
    for f in files {
        println!("wrote {}", f.display());
    }
    if n > 1 {
        println!("wrote {} (each replica's own files)", out_dir.join("replicas").display());
    }
    Ok(())
}

/// Prepends the calibration file's kappa to the overrides (so --set model.kappa wins).
fn with_calibration(file: Option<&Path>, set: &[String]) -> anyhow::Result<Vec<String>> {
    let Some(file) = file else { return Ok(set.to_vec()) };
    let cal = Calibration::load(file)?;
    eprintln!(
        "kappa = {} from {} (calibrated on {} at B = {}, {} requested ball particles)",
        cal.kappa,
        file.display(),
        cal.metal,
        cal.b,
        cal.ball_particles_requested
    );
    let mut v = vec![format!("model.kappa={:?}", cal.kappa)];
    v.extend(set.iter().cloned());
    Ok(v)
}

fn load_reference(file: Option<&Path>) -> anyhow::Result<ReferenceCurve> {
    Ok(match file {
        Some(f) => ReferenceCurve::load(f)?,
        None => ReferenceCurve::standin(),
    })
}

fn cmd_calibrate(
    path: &Path,
    spec: &campaign::CalibrationSpec,
    reference: Option<&Path>,
    out: Option<PathBuf>,
    set: &[String],
) -> anyhow::Result<()> {
    let reference = load_reference(reference)?;
    let scene = load_scene(path, set)?;
    let out = out.unwrap_or_else(|| campaign::calibrate::default_path(&scene.name));
    let trials = out.parent().unwrap_or(Path::new(".")).join("trials");
    let ctx = Arc::new(GpuContext::new()?);
    eprintln!("adapter: {}", ctx.adapter_name());
    eprintln!("reference: {}", reference.label);
    eprintln!("calibrating kappa on {} at B = {} (each trial is a full run)", spec.metal, spec.b);
    let cal = campaign::calibrate(ctx, path, set, &reference, spec, Some(&trials), |i, t| {
        eprintln!(
            "  trial {i:2}: kappa = {:.6}  h/d = {:.4}{}{}  ({} steps, {:.1} s)",
            t.kappa,
            t.h_over_d,
            t.stderr.map(|se| format!(" ± {se:.4} ({} replicas)", t.replicas)).unwrap_or_default(),
            if t.settled { "" } else { " (not settled)" },
            t.steps,
            t.wall_s
        );
    })?;
    cal.write(&out)?;
    println!(
        "kappa = {:.6}: h/d = {:.4}{} against {:.4} ({}) at B = {} ({} at {:.1} m/s), {:+.2}%, {} runs, {}",
        cal.kappa,
        cal.achieved_h_over_d,
        cal.achieved_stderr.map(|se| format!(" ± {se:.4}")).unwrap_or_default(),
        cal.target_h_over_d,
        cal.reference,
        cal.b,
        cal.metal,
        cal.speed_m_s,
        100.0 * cal.relative_error,
        cal.iterations,
        if cal.converged { format!("converged (tolerance max({}, 2 SE))", cal.tolerance) } else { "NOT converged".into() }
    );
    println!(
        "resolution: scene {}, {} ball particles (requested {}), {} plate particles; {:.0} s",
        cal.scene, cal.ball_particles, cal.ball_particles_requested, cal.plate_particles, cal.wall_s
    );
    println!("wrote {}", out.display());
    if !cal.converged {
        anyhow::bail!(
            "the calibration did not reach its tolerance in {} runs: {} (the closest trial is in {})",
            cal.iterations,
            cal.note,
            out.display()
        );
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_sweep(
    path: &Path,
    metals: Vec<String>,
    speeds: &str,
    calibration: Option<&Path>,
    reference: Option<&Path>,
    fit_speed: f64,
    depth_speed: f64,
    out: Option<PathBuf>,
    set: &[String],
) -> anyhow::Result<()> {
    let reference = load_reference(reference)?;
    let speeds = campaign::sweep::parse_speeds(speeds)?;
    let cal = calibration.map(Calibration::load).transpose()?;
    let scene = load_scene(path, set)?;
    if let Some(w) = cal.as_ref().and_then(|c| c.resolution_warning(scene.projectile.particles)) {
        eprintln!("warning: {w}");
    }
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(format!("sweep-{}", scene.name)));
    let spec = campaign::SweepSpec { metals, speeds, kappa: cal.as_ref().map(|c| c.kappa), out: out.clone() };
    let ctx = Arc::new(GpuContext::new()?);
    eprintln!("adapter: {}", ctx.adapter_name());
    let start = std::time::Instant::now();
    let rows = campaign::run_sweep(ctx, path, set, &spec, |i, n, name, row| match row {
        None => eprint!("[{:2}/{n}] {name} ... ", i + 1),
        Some(r) if r.reused => eprintln!("done earlier: h/d = {:.4} (B = {:.2})", r.summary.h_over_d, r.b),
        Some(r) => eprintln!(
            "h/d = {:.4} (B = {:.2}), {}{} steps, {:.1} s",
            r.summary.h_over_d,
            r.b,
            if r.summary.settled { "" } else { "NOT settled, " },
            r.summary.steps,
            r.summary.wall_s
        ),
    })?;
    let wall = start.elapsed().as_secs_f64();
    let analysis = campaign::sweep::analyse(&rows, &reference, fit_speed);
    let md = campaign::sweep::markdown(&rows, &analysis, &reference, wall);
    report::write_atomic(&out.join("sweep.csv"), campaign::sweep::csv(&rows).as_bytes())?;
    report::write_atomic(&out.join("sweep.md"), md.as_bytes())?;
    let figs = campaign::figures::write_all(&out, &rows, &reference, &analysis, depth_speed)?;
    print!("{md}");
    println!("wrote {}", out.join("sweep.csv").display());
    println!("wrote {}", out.join("sweep.md").display());
    for f in figs {
        println!("wrote {}", f.display());
    }
    if analysis.fitted.len() < 2 {
        eprintln!("warning: fewer than two metals could be fitted at {fit_speed} m/s: no E-against-H figure");
    }
    Ok(())
}

fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 1280x720"))?;
    let p = |v: &str| v.trim().parse::<u32>().ok().filter(|&n| (16..=8192).contains(&n));
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok([w, h]),
        _ => Err(format!("`{s}`: width and height must be whole numbers in 16..=8192")),
    }
}

fn parse_resolution(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(r) if (0.25..=1.0).contains(&r) => Ok(r),
        _ => Err(format!("`{s}`: expected a number from 0.25 to 1")),
    }
}

fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s.split_once(':').ok_or_else(|| format!("`{s}`: expected LOW:HIGH"))?;
    match (a.trim().parse::<f64>(), b.trim().parse::<f64>()) {
        (Ok(a), Ok(b)) if a.is_finite() && b.is_finite() && b > a => Ok((a, b)),
        _ => Err(format!("`{s}`: expected two numbers LOW:HIGH with LOW < HIGH")),
    }
}

fn parse_vec3(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = s.split(',').filter_map(|x| x.trim().parse().ok()).collect();
    match v.as_slice() {
        [x, y, z] if (x * x + y * y + z * z) > 0.0 && [x, y, z].iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("`{s}`: expected a non-zero vector X,Y,Z")),
    }
}

/// `crater render` options given on the command line; each overrides its `[render]` key.
struct RenderFlags {
    size: Option<[u32; 2]>,
    color: Option<crater::render::ColorMode>,
    range: Option<(f64, f64)>,
    camera: Option<crater::render::Preset>,
    cut_normal: Option<[f32; 3]>,
    cut_offset_mm: Option<f64>,
    no_cut: bool,
}

impl RenderFlags {
    fn apply(&self, mut o: crater::render::job::FrameOptions) -> crater::render::job::FrameOptions {
        if let Some(s) = self.size {
            o.size = s;
        }
        if let Some(c) = self.color {
            o.color = c;
        }
        if self.range.is_some() {
            o.range = self.range;
        }
        if let Some(c) = self.camera {
            o.camera = c;
            o.explicit_camera = None;
        }
        if self.no_cut {
            o.cut = None;
        } else if self.cut_normal.is_some() || self.cut_offset_mm.is_some() {
            let (n, d) = o.cut.unwrap_or((glam::Vec3::NEG_Y, 0.0));
            o.cut = Some((self.cut_normal.map(glam::Vec3::from_array).unwrap_or(n), self.cut_offset_mm.unwrap_or(d)));
        }
        o
    }
}

fn cmd_render(
    path: &Path,
    out: Option<PathBuf>,
    every_us: Option<f64>,
    final_only: bool,
    flags: &RenderFlags,
    set: &[String],
    quiet: bool,
) -> anyhow::Result<()> {
    if let Some(e) = every_us {
        if !(e.is_finite() && e > 0.0) {
            return Err(Error::Scene(crater::SceneError {
                origin: "--every-us".into(),
                line_col: None,
                key: None,
                message: format!("{e} is out of range: allowed (0, 1e6] µs"),
            })
            .into());
        }
    }
    let mut scene = load_scene(path, set)?;
    let opts = &flags.apply(crater::render::job::FrameOptions::from_scene(&scene.render));
    let every_us = every_us.or(scene.render.every_us);
    // A colour mode that needs extra data asks for it through the scene's effects.
    if opts.color == crater::render::ColorMode::Displacement && !scene.effects.contains(&crater::scene::Effect::Displacement) {
        scene.effects.push(crater::scene::Effect::Displacement);
    }
    if opts.color == crater::render::ColorMode::Damage && !scene.effects.contains(&crater::scene::Effect::Damage) {
        scene.effects.push(crater::scene::Effect::Damage);
    }
    let st = setup::build(&scene).map_err(Error::Scene)?;
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name).join("frames"));
    // About 60 frames: over end_us if the scene has one, else over 30 ball transits.
    let span_us = scene.run.end_us.unwrap_or_else(|| 30.0 * scene.projectile.diameter_mm * 1e3 / scene.projectile.speed_m_s);
    let every = every_us.unwrap_or(span_us / 60.0);
    let ctx = Arc::new(GpuContext::new()?);
    eprintln!("adapter: {}", ctx.adapter_name());
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { progress_bar(scene.run.end_us) };
    let result = crater::render::job::render_scene(ctx, &scene, &st, opts, &out_dir, every, final_only, |p| {
        let s = &p.sample;
        if let Some(end) = p.end_us {
            bar.set_position((s.time_us / end * 1000.0).min(1000.0) as u64);
        }
        bar.set_message(format!("t = {:.2} µs  depth {:.2} mm (h/d {:.3})", s.time_us, s.depth_mm, s.h_over_d));
    });
    bar.finish_and_clear();
    let r = result?;
    print!("{}", report::summary_table(&r.run.summary));
    let wall = r.run.summary.wall_s;
    println!(
        "  frames              {} ({}x{}), rendering {:.2} s of {:.2} s ({:.0}%), {:.1} ms per frame",
        r.frames.len(),
        opts.size[0],
        opts.size[1],
        r.render_s,
        wall,
        100.0 * r.render_s / wall.max(1e-9),
        1e3 * r.render_s / (r.frames.len().max(1) as f64)
    );
    if let (Some(first), Some(last)) = (r.frames.first(), r.frames.last()) {
        println!("wrote {} .. {}", first.display(), last.display());
    }
    if let Some(a) = r.animation {
        println!("wrote {}", a.display());
    }
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn cmd_view(
    path: &Path,
    out: Option<PathBuf>,
    size: Option<[u32; 2]>,
    paused: bool,
    resolution: f32,
    frames: Option<u64>,
    screenshot: Option<PathBuf>,
    set: &[String],
) -> anyhow::Result<()> {
    // Scene errors first (exit 2), before any window or device.
    let scene = load_scene(path, set)?;
    setup::build(&scene).map_err(Error::Scene)?;
    #[cfg(feature = "gui")]
    {
        let args = crater::app::ViewArgs {
            scene: path.to_path_buf(),
            set: set.to_vec(),
            out_dir: out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name).join("view")),
            size: size.unwrap_or([1280, 800]),
            paused,
            resolution,
            frames,
            screenshot,
        };
        crater::app::run(args)?;
        Ok(())
    }
    #[cfg(not(feature = "gui"))]
    {
        let _ = (out, size, paused, resolution, frames, screenshot);
        anyhow::bail!("this crater was built without the `gui` feature: `crater view` is not available; use `crater render`")
    }
}

fn progress_bar(end_us: Option<f64>) -> indicatif::ProgressBar {
    let bar = match end_us {
        Some(_) => indicatif::ProgressBar::new(1000),
        None => indicatif::ProgressBar::new_spinner(),
    };
    let style = indicatif::ProgressStyle::with_template("{spinner} {prefix} [{elapsed_precise}] {bar:30} {msg}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar.enable_steady_tick(std::time::Duration::from_millis(200));
    bar
}

fn cmd_bench(
    path: &Path,
    sizes: Option<Vec<u64>>,
    steps: u64,
    warmup: u64,
    set: &[String],
    passes: bool,
) -> anyhow::Result<()> {
    let base = load_scene(path, set)?;
    let ctx = Arc::new(GpuContext::new()?);
    let sizes = sizes.unwrap_or_else(|| bench::DEFAULT_SIZES.to_vec());
    let mut rows = Vec::new();
    for &total in &sizes {
        let scene = bench::scene_for(&base, total);
        eprintln!("timing ~{total} particles ...");
        rows.push(bench::bench_scene(ctx.clone(), &scene, warmup, steps)?);
    }
    println!("scene: {} (ball + 4d x 4d x 2d plate), {}", base.name, run_policy(&base));
    print!("{}", bench::table(&ctx.adapter_name(), &rows));
    if passes {
        for (total, row) in sizes.iter().zip(&rows) {
            let scene = bench::scene_for(&base, *total);
            let Some(prof) = bench::profile_scene(ctx.clone(), &scene, warmup, 20)? else {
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

fn cmd_bench_effects(path: &Path, sizes: Option<Vec<u64>>, steps: u64, warmup: u64, set: &[String]) -> anyhow::Result<()> {
    let base = load_scene(path, set)?;
    let ctx = Arc::new(GpuContext::new()?);
    let scenes: Vec<Scene> = match sizes {
        Some(sizes) => sizes.iter().map(|&t| bench::scene_for(&base, t)).collect(),
        None => vec![base.clone()],
    };
    for scene in scenes {
        let st = crater::sim::setup::build(&scene).map_err(Error::Scene)?;
        eprintln!("profiling {} particles with every effect ...", st.system.n());
        let Some((core, rows)) = bench::effect_costs(ctx.clone(), &scene, warmup, steps.min(u32::MAX as u64) as u32)? else {
            anyhow::bail!("the adapter has no timestamp queries: effect costs need them");
        };
        println!("{}", bench::effects_table(&ctx.adapter_name(), &scene.name, st.system.n(), st.system.sample_every, core, &rows));
    }
    Ok(())
}

fn cmd_bench_render(path: &Path, sizes: Option<Vec<u64>>, set: &[String]) -> anyhow::Result<()> {
    let base = load_scene(path, set)?;
    let ctx = Arc::new(GpuContext::new()?);
    let sizes = sizes.unwrap_or_else(|| vec![32_000, 256_000, 1_000_000]);
    println!("adapter: {}", ctx.adapter_name());
    println!("| particles | frame | draw + read-back, ms | PNG encode, ms | total, ms |\n|---:|---|---:|---:|---:|");
    for total in sizes {
        let scene = bench::scene_for(&base, total);
        eprintln!("rendering ~{total} particles ...");
        let r = bench::bench_render(ctx.clone(), &scene, [1280, 720], 5)?;
        println!(
            "| {} | {}x{} | {:.1} | {:.1} | {:.1} |",
            r.particles,
            r.size[0],
            r.size[1],
            r.draw_readback_ms,
            r.encode_ms,
            r.draw_readback_ms + r.encode_ms
        );
    }
    Ok(())
}

fn run_policy(s: &Scene) -> String {
    format!("{:?}", s.integrator)
}

/// A refused command-line value (exit 2, like a scene error).
fn usage(option: &str, message: String) -> anyhow::Error {
    Error::Scene(crater::SceneError { origin: format!("--{option}"), line_col: None, key: None, message }).into()
}

fn cmd_absorber(thickness: &[f64], rates: &[f64], sigma: &[f64], strain: f64, power: &[f64], interior: f64) -> anyhow::Result<()> {
    let check = |name: &str, v: &[f64], lo: f64, hi: f64| -> anyhow::Result<()> {
        match v.iter().find(|x| !(x.is_finite() && **x > lo && **x <= hi)) {
            Some(x) => Err(usage(name, format!("{x} is out of range: allowed ({lo}, {hi}]"))),
            None if v.is_empty() => Err(usage(name, "no values given".into())),
            None => Ok(()),
        }
    };
    check("thickness", thickness, 0.0, 200.0)?;
    check("rates", rates, 0.0, 50.0)?;
    check("sigma", sigma, 0.0, 12.0)?;
    check("strain", &[strain], 0.0, 0.05)?;
    check("power", power, 0.0, 6.0)?;
    check("interior", &[interior], 12.0, 400.0)?;
    println!("| layer thickness, a | rate, 1/T0 | profile power | pulse sigma, a | reflected energy |");
    println!("|---:|---:|---:|---:|---:|");
    for &t in thickness {
        for &r in rates {
            for &pw in power {
                for &sg in sigma {
                    let spec = crater::absorber::PulseSpec {
                        thickness: t,
                        rate_per_t0: r,
                        power: pw,
                        sigma: sg,
                        strain,
                        interior,
                        ..Default::default()
                    };
                    let res = crater::absorber::reflection(&spec);
                    println!("| {t} | {r} | {pw} | {sg} | {:.2}% |", 100.0 * res.reflected);
                }
            }
        }
    }
    Ok(())
}

fn cmd_info() -> anyhow::Result<()> {
    let instance = gpu::new_instance();
    let adapters = gpu::list_adapters(&instance);
    if adapters.is_empty() {
        return Err(Error::NoAdapter { detail: String::new() }.into());
    }
    for (k, a) in adapters.iter().enumerate() {
        let info = a.get_info();
        let l = a.limits();
        let f = a.features();
        println!("{}{}", if k == 0 { "* " } else { "  " }, gpu::describe(&info));
        println!("    driver: {} {}", info.driver, info.driver_info);
        println!("    max storage buffer binding: {}", crater::sim::plan::human_bytes(l.max_storage_buffer_binding_size as u64));
        println!("    max buffer size: {}", crater::sim::plan::human_bytes(l.max_buffer_size));
        println!("    storage buffers per stage: {}", l.max_storage_buffers_per_shader_stage);
        println!("    workgroups per dimension: {}", l.max_compute_workgroups_per_dimension);
        println!("    invocations per workgroup: {}", l.max_compute_invocations_per_workgroup);
        println!(
            "    f64: {}  subgroups: {}  timestamps: {}",
            f.contains(wgpu::Features::SHADER_F64),
            f.contains(wgpu::Features::SUBGROUP),
            f.contains(wgpu::Features::TIMESTAMP_QUERY)
        );
    }
    println!("(* = the adapter runs use; WGPU_BACKEND and WGPU_ADAPTER_NAME select another)");
    Ok(())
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
            let line = format!("[{}/{n}] {}{what} ({:.0} s so far)", i + 1, s.label, started.elapsed().as_secs_f64());
            if quiet {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        },
        |p| {
            let s = &p.sample;
            bar.set_message(format!("t = {:.1} µs  {:.0} steps/s  h/d {:.3}", s.time_us, p.steps_per_s, s.h_over_d));
        },
    );
    bar.finish_and_clear();
    let analysed = study::analysis::analyse(results?);
    let md = study::output::markdown(&analysed, &base.name, &adapter);
    print!("{md}");
    let files = study::output::write(&out_dir, &analysed, &base.name, &adapter).with_context(|| "writing the study")?;
    for f in files {
        println!("wrote {}", f.display());
    }
    println!("study wall time: {:.0} s", started.elapsed().as_secs_f64());
    Ok(())
}
