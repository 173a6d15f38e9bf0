//! `crater sweep`: every metal x speed, resumable; sweep.csv, sweep.md and the figures.

use std::path::{Path, PathBuf};

use crater::campaign::{self, Calibration};
use crater::report;

use super::common::{load_reference, load_scene, open_for};

/// Arguments of `crater sweep`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML): everything but metal and speed.
    pub scene: PathBuf,
    /// Metals, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "aluminium,copper,steel,duralumin")]
    pub metals: Vec<String>,
    /// The plate's metal for every run (default: each ball's own metal): balls of the
    /// `--metals` into a plate of this one.
    #[arg(long)]
    pub target_metal: Option<String>,
    /// Speeds, m/s: START:STOP:STEP (inclusive) or v1,v2,...
    #[arg(long, default_value = "500:2500:250")]
    pub speeds: String,
    /// Use the kappa of this calibration file (default: the scene's kappa).
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Reference curve CSV (default: the shipped stand-in).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Speed at which each metal's E is fitted for the E-against-H figure, m/s.
    #[arg(long, default_value_t = 1500.0)]
    pub fit_speed: f64,
    /// Speed of the depth-against-time figure, m/s (the nearest swept speed is used).
    #[arg(long, default_value_t = 1500.0)]
    pub depth_speed: f64,
    /// Output folder (default: out/sweep-<scene name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Checkpoint each run every this many µs of simulated time, so that a killed sweep
    /// resumes inside the run it was in.
    #[arg(long)]
    pub checkpoint_every_us: Option<f64>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let every = super::common::checkpoint_interval(a.checkpoint_every_us)?;
    cmd_sweep(
        &a.scene,
        (a.metals, a.target_metal),
        &a.speeds,
        a.calibration.as_deref(),
        a.reference.as_deref(),
        a.fit_speed,
        a.depth_speed,
        a.out,
        &a.set,
        every,
    )
}

#[allow(clippy::too_many_arguments)]
fn cmd_sweep(
    path: &Path,
    (metals, target_metal): (Vec<String>, Option<String>),
    speeds: &str,
    calibration: Option<&Path>,
    reference: Option<&Path>,
    fit_speed: f64,
    depth_speed: f64,
    out: Option<PathBuf>,
    set: &[String],
    checkpoint_every_us: Option<f64>,
) -> anyhow::Result<()> {
    let reference = load_reference(reference)?;
    let speeds = campaign::sweep::parse_speeds(speeds)?;
    let cal = calibration.map(Calibration::load).transpose()?;
    let scene = load_scene(path, set)?;
    if let Some(w) = cal.as_ref().and_then(|c| c.resolution_warning(scene.projectile.particles)) {
        eprintln!("warning: {w}");
    }
    let out = out.unwrap_or_else(|| PathBuf::from("out").join(format!("sweep-{}", scene.name)));
    // Before any run: the sweep's folder must be writable.
    let created = report::check_writable(&out)?;
    let result = (|| -> anyhow::Result<()> {
        let spec = campaign::SweepSpec {
            metals,
            target_metal,
            speeds,
            kappa: cal.as_ref().map(|c| c.kappa),
            out: out.clone(),
            checkpoint_every_us,
        };
        let ctx = open_for(&scene)?;
        eprintln!("adapter: {}", ctx.adapter_name());
        let start = std::time::Instant::now();
        let rows = campaign::run_sweep(ctx, path, set, &spec, |i, n, name, row| match row {
            None => {
                let resuming = crater::checkpoint::path_in(&out.join("runs").join(name)).exists();
                eprint!(
                    "[{:2}/{n}] {name}{} ... ",
                    i + 1,
                    if resuming { " (resuming from its checkpoint)" } else { "" }
                )
            }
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
        crater::files::write_atomic(&out.join("sweep.csv"), campaign::sweep::csv(&rows).as_bytes())?;
        crater::files::write_atomic(&out.join("sweep.md"), md.as_bytes())?;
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
    })();
    if result.is_err() {
        report::remove_created(&created);
    }
    result
}
