//! What the commands share: loading a scene, opening the adapter and checking the scene fits
//! it, progress bars, and the parsers of command-line values.

use std::path::Path;
use std::sync::Arc;

use crater::campaign::{Calibration, ReferenceCurve};
use crater::gpu::GpuContext;
use crater::scene::Scene;
use crater::Error;

/// A comma-separated list on the command line (`none` for an empty one).
#[derive(Debug, Clone)]
pub struct ListArg<T>(pub Vec<T>);

pub fn parse_list<T: std::str::FromStr + Clone + Send + Sync + 'static>(s: &str) -> Result<ListArg<T>, String>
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
pub struct PrecisionArg(pub crater::scene::Precision);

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
pub fn ensure_runtime_dir() {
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

pub fn load_scene(path: &Path, set: &[String]) -> anyhow::Result<Scene> {
    let scene = Scene::load(path, set).map_err(Error::Scene)?;
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

/// Prepends the calibration file's kappa to the overrides (so --set model.kappa wins).
pub fn with_calibration(file: Option<&Path>, set: &[String]) -> anyhow::Result<Vec<String>> {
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

pub fn load_reference(file: Option<&Path>) -> anyhow::Result<ReferenceCurve> {
    Ok(match file {
        Some(f) => ReferenceCurve::load(f)?,
        None => ReferenceCurve::standin(),
    })
}

pub fn parse_size(s: &str) -> Result<[u32; 2], String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(|| format!("`{s}`: expected WIDTHxHEIGHT, e.g. 1280x720"))?;
    let p = |v: &str| v.trim().parse::<u32>().ok().filter(|&n| (16..=8192).contains(&n));
    match (p(w), p(h)) {
        (Some(w), Some(h)) => Ok([w, h]),
        _ => Err(format!("`{s}`: width and height must be whole numbers in 16..=8192")),
    }
}

pub fn parse_resolution(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(r) if (0.25..=1.0).contains(&r) => Ok(r),
        _ => Err(format!("`{s}`: expected a number from 0.25 to 1")),
    }
}

pub fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s.split_once(':').ok_or_else(|| format!("`{s}`: expected LOW:HIGH"))?;
    match (a.trim().parse::<f64>(), b.trim().parse::<f64>()) {
        (Ok(a), Ok(b)) if a.is_finite() && b.is_finite() && b > a => Ok((a, b)),
        _ => Err(format!("`{s}`: expected two numbers LOW:HIGH with LOW < HIGH")),
    }
}

pub fn parse_vec3(s: &str) -> Result<[f32; 3], String> {
    let v: Vec<f32> = s.split(',').filter_map(|x| x.trim().parse().ok()).collect();
    match v.as_slice() {
        [x, y, z] if (x * x + y * y + z * z) > 0.0 && [x, y, z].iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!("`{s}`: expected a non-zero vector X,Y,Z")),
    }
}

pub fn progress_bar(end_us: Option<f64>) -> indicatif::ProgressBar {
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

/// A refused command-line value (exit 2, like a scene error).
pub fn usage(option: &str, message: String) -> anyhow::Error {
    Error::Scene(crater::SceneError { origin: format!("--{option}"), line_col: None, key: None, message }).into()
}

/// Opens the adapter and refuses, before anything is built, a scene that cannot fit it or the
/// machine's memory (counted from the scene's geometry: see `setup::estimate`).
pub fn open_for(scene: &Scene) -> anyhow::Result<Arc<GpuContext>> {
    let est = crater::sim::setup::estimate(scene);
    est.check_host(scene).map_err(Error::Scene)?;
    let ctx = Arc::new(GpuContext::new()?);
    est.check_adapter(scene, &ctx.limits, &ctx.adapter_name()).map_err(Error::Scene)?;
    Ok(ctx)
}

/// The machine's memory check of [`open_for`] alone.
pub fn check_host(scene: &Scene) -> anyhow::Result<()> {
    crater::sim::setup::estimate(scene).check_host(scene).map_err(Error::Scene)?;
    Ok(())
}

/// The adapter's check of [`open_for`] alone.
pub fn check_adapter(scene: &Scene, ctx: &GpuContext) -> anyhow::Result<()> {
    crater::sim::setup::estimate(scene).check_adapter(scene, &ctx.limits, &ctx.adapter_name()).map_err(Error::Scene)?;
    Ok(())
}

/// `--dump-every-us` and its options, shared by `run` and `render`.
#[derive(clap::Args)]
pub struct DumpArgs {
    /// Write the particles every this many µs of simulated time (and at the end) to
    /// OUT/dumps/ (each replica's folder with replicas), for OVITO or LAMMPS tools.
    #[arg(long)]
    pub dump_every_us: Option<f64>,
    /// Format of the dumps: lammps (text dump, `id type x y z vx vy vz`) or xyz (extended XYZ).
    #[arg(long, default_value = "lammps")]
    pub dump_format: crater::interop::dump::DumpFormat,
    /// Length unit of the dumps: a (crater's reduced units; velocity a/tau, time tau) or mm
    /// (m/s, µs).
    #[arg(long, default_value = "a")]
    pub dump_units: crater::interop::dump::DumpUnits,
}

impl DumpArgs {
    /// The dump request, checked (exit 2 for a bad interval).
    pub fn spec(&self) -> anyhow::Result<Option<crater::replicas::DumpSpec>> {
        match self.dump_every_us {
            None => Ok(None),
            Some(e) if e.is_finite() && e > 0.0 && e <= 1e6 => {
                Ok(Some(crater::replicas::DumpSpec { every_us: e, format: self.dump_format, units: self.dump_units }))
            }
            Some(e) => Err(usage("dump-every-us", format!("{e} is out of range: allowed (0, 1e6] µs"))),
        }
    }
}

/// `--checkpoint-every-us`, checked: (0, 1e6] µs.
pub fn checkpoint_interval(every: Option<f64>) -> anyhow::Result<Option<f64>> {
    match every {
        Some(e) if !(e.is_finite() && e > 0.0 && e <= 1e6) => {
            Err(usage("checkpoint-every-us", format!("{e} is out of range: allowed (0, 1e6] µs")))
        }
        e => Ok(e),
    }
}

/// The most frames, and bytes, of dumps a run writes without a warning.
pub const DUMP_WARN_FRAMES: u64 = 1000;
pub const DUMP_WARN_BYTES: u64 = 10_000_000_000;

/// Before a run with dumps or checkpoints: their size, estimated from the scene's set-up, must
/// fit the free space of the output folder's filesystem (else exit 2, naming both numbers);
/// above [`DUMP_WARN_FRAMES`] frames or [`DUMP_WARN_BYTES`] it warns.
pub fn check_output_space(
    scene: &Scene,
    dump: Option<crater::replicas::DumpSpec>,
    checkpoint_every_us: Option<f64>,
    out_dir: &Path,
) -> anyhow::Result<()> {
    if dump.is_none() && checkpoint_every_us.is_none() {
        return Ok(());
    }
    let st = crater::sim::setup::build(scene).map_err(Error::Scene)?;
    let mut need = 0u64;
    let mut what = Vec::new();
    if let Some(d) = dump {
        let e = crater::interop::dump::estimate(scene, &st, d.every_us, d.format, d.units);
        let runs = scene.run.replicas.max(1) as u64;
        let frames = e.frames.saturating_mul(runs);
        let bytes = e.bytes().saturating_mul(runs);
        need = need.saturating_add(bytes);
        let text = format!(
            "dumps every {} µs: up to {frames} frames{} of about {} each, {} in all",
            d.every_us,
            if runs > 1 { format!(" ({} for each of {runs} replicas)", e.frames) } else { String::new() },
            crater::files::bytes_text(e.bytes_per_frame),
            crater::files::bytes_text(bytes)
        );
        if let Some(k) = e.steps_limit {
            eprintln!(
                "warning: --dump-every-us {} asks for frames more often than they can come: a frame is written at most every {k} steps (measure.sample_every / {}), so about one every {k} steps",
                d.every_us,
                crater::run::WATCHES_PER_SAMPLE
            );
        }
        if frames > DUMP_WARN_FRAMES || bytes > DUMP_WARN_BYTES {
            eprintln!(
                "warning: {text} (more than {DUMP_WARN_FRAMES} frames or {}): a larger --dump-every-us writes fewer",
                crater::files::bytes_text(DUMP_WARN_BYTES)
            );
        }
        what.push(text);
    }
    if checkpoint_every_us.is_some() {
        // The new checkpoint is written beside the old one before it replaces it.
        let bytes = crater::sim::plan::Plan::new(&st.system).total_bytes().saturating_mul(2);
        need = need.saturating_add(bytes);
        what.push(format!(
            "checkpoints: {} (two at a time while one replaces the other)",
            crater::files::bytes_text(bytes)
        ));
    }
    if let Some(free) = crater::files::free_bytes(out_dir) {
        if need > free {
            return Err(Error::Input(format!(
                "{}: the run's {} cannot fit: the folder's filesystem has {} free; {}",
                out_dir.display(),
                what.join(" and "),
                crater::files::bytes_text(free),
                if dump.is_some() { "give a larger --dump-every-us, or another --out" } else { "give another --out" }
            ))
            .into());
        }
    }
    Ok(())
}
