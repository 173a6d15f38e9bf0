//! `crater calibrate`: the kappa that matches the reference curve at one B.

use std::path::{Path, PathBuf};

use crater::{campaign, report};

use super::common::{load_reference, load_scene, open_for};

/// Arguments of `crater calibrate`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML); its resolution is the one the kappa belongs to.
    pub scene: PathBuf,
    /// Metal of ball and plate (built-in or a [metals] key of the scene).
    #[arg(long, default_value = "copper")]
    pub metal: String,
    /// The plate's metal, when it is another than the ball's (B = rho_ball v^2 / H_plate).
    #[arg(long)]
    pub target_metal: Option<String>,
    /// The impact parameter B = rho v^2 / H to match at (sets the speed).
    #[arg(long, default_value_t = 15.0)]
    pub at_b: f64,
    /// Relative tolerance on h/d.
    #[arg(long, default_value_t = 0.01)]
    pub tolerance: f64,
    /// Most runs to make.
    #[arg(long, default_value_t = 12)]
    pub max_trials: u32,
    /// First kappa to try (default: the scene's).
    #[arg(long)]
    pub kappa_start: Option<f64>,
    /// Reference curve CSV (B,h_over_d; default: the shipped stand-in).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Calibration file to write (default: out/<scene name>/calibration.json); each trial's
    /// outputs go beside it in trials/.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Checkpoint each run every this many µs of simulated time, so that a killed calibration
    /// resumes inside the run it was in.
    #[arg(long)]
    pub checkpoint_every_us: Option<f64>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let mut spec = campaign::CalibrationSpec::new(a.metal, a.at_b);
    spec.target_metal = a.target_metal;
    spec.tolerance = a.tolerance;
    spec.max_trials = a.max_trials;
    spec.kappa_start = a.kappa_start;
    spec.checkpoint_every_us = super::common::checkpoint_interval(a.checkpoint_every_us)?;
    cmd_calibrate(&a.scene, &spec, a.reference.as_deref(), a.out, &a.set)
}

fn cmd_calibrate(
    path: &Path,
    spec: &campaign::CalibrationSpec,
    reference: Option<&Path>,
    out: Option<PathBuf>,
    set: &[String],
) -> anyhow::Result<()> {
    let reference = load_reference(reference)?;
    if spec.b.is_finite() && spec.b > 0.0 && reference.h_over_d(spec.b).is_none() {
        let (lo, hi) = reference.range();
        return Err(super::common::usage(
            "at-b",
            format!("{} is outside the {}: allowed B from {lo} to {hi}", spec.b, reference.label),
        ));
    }
    let scene = load_scene(path, set)?;
    let out = out.unwrap_or_else(|| campaign::calibrate::default_path(&scene.name));
    let trials = out.parent().unwrap_or(Path::new(".")).join("trials");
    // Before any trial: the calibration file and the trials must have a writable folder.
    let created = report::check_writable(&trials)?;
    let result = (|| -> anyhow::Result<()> {
        let ctx = open_for(&scene)?;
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
            if cal.converged {
                format!("converged (tolerance max({}, 2 SE))", cal.tolerance)
            } else {
                "NOT converged".into()
            }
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
    })();
    if result.is_err() {
        report::remove_created(&created);
    }
    result
}
