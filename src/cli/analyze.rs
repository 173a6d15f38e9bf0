//! `crater analyze`: crater's depth probe over LAMMPS dumps; depth.csv and summary.json.

use std::path::PathBuf;

use anyhow::Context;
use crater::interop::{analyze, lammps};
use crater::report;

use super::common::{load_scene, usage};

/// Arguments of `crater analyze`.
#[derive(clap::Args)]
pub struct Args {
    /// LAMMPS text dumps (`id type x y z`, optionally `vx vy vz`), one per replica; a folder
    /// stands for one run whose frames are its `*.lammpstrj` files in name order (as
    /// `crater run --dump-every-us` writes them).
    #[arg(required = true)]
    pub dumps: Vec<PathBuf>,
    /// The scene the dumps ran (its units, ball diameter, probe geometry and stop rule).
    #[arg(long)]
    pub scene: PathBuf,
    /// Output folder for depth.csv and summary.json (with several dumps, also depth_band.csv
    /// and replicas/NN/).
    #[arg(long)]
    pub out: PathBuf,
    /// The ball's atom type.
    #[arg(long, default_value_t = lammps::TYPE_BALL)]
    pub ball_type: u32,
    /// The dump's length unit: a (crater's, as the exported deck writes) or sigma (a deck with
    /// sigma = 1, where a = 2^(1/6) sigma).
    #[arg(long, default_value = "a", value_parser = ["a", "sigma"])]
    pub length: String,
    /// Time step in the dump's time unit, for dumps without `ITEM: TIME`.
    #[arg(long)]
    pub dt: Option<f64>,
    /// The replica of the scene's `run.replicas` that a single dump ran (its plate's offset,
    /// and so the grid an escaping atom leaves). Default: the NN of a `replicas/NN/` folder in
    /// the dump's path, else 0; several dumps are replicas 0, 1, ... in order.
    #[arg(long)]
    pub replica: Option<u32>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if let Some(dt) = a.dt {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(usage("dt", format!("{dt} is out of range: allowed > 0")));
        }
    }
    let scene = load_scene(&a.scene, &a.set)?;
    // With sigma = 1, lengths are in sigma = 2^(-1/6) a and times in sigma sqrt(m/E).
    let (length_a, time_tau) = if a.length == "sigma" { (1.0 / lammps::sigma(), lammps::sigma()) } else { (1.0, 1.0) };
    let replica = match a.replica {
        Some(_) if a.dumps.len() > 1 => {
            return Err(usage(
                "replica",
                "goes with a single dump: several dumps are replicas 0, 1, ... in order".into(),
            ))
        }
        Some(k) if k >= scene.run.replicas => {
            return Err(usage(
                "replica",
                format!(
                    "{k} is out of range: the scene has run.replicas = {}, allowed 0 to {}",
                    scene.run.replicas,
                    scene.run.replicas - 1
                ),
            ))
        }
        Some(k) => k,
        // A single dump in a replica set's folder (replicas/NN/) is that replica, where the
        // scene has it.
        None if a.dumps.len() == 1 => match analyze::replica_in_path(&a.dumps[0]) {
            Some(k) if k < scene.run.replicas => {
                eprintln!(
                    "analyzing {} as replica {k} of the scene (from its path; --replica sets it)",
                    a.dumps[0].display()
                );
                k
            }
            _ => 0,
        },
        None => 0,
    };
    let spec = analyze::AnalyzeSpec { ball_type: a.ball_type, length_a, time_tau, dt: a.dt, replica };
    for d in &a.dumps {
        analyze::check_deck(&scene, d, &spec)?;
    }
    let created = report::check_writable(&a.out)?;
    let result = (|| -> anyhow::Result<Vec<PathBuf>> {
        if a.dumps.len() == 1 {
            let path = &a.dumps[0];
            let out = analyze::analyze_frames(&scene, lammps::run_frames(path)?, &spec, path)?;
            warn_new(&scene, &out.summary);
            print!("{}", report::summary_table(&out.summary));
            Ok(report::write_run(&a.out, &out).with_context(|| "writing the results")?)
        } else {
            let set = analyze::analyze_replicas(&scene, &a.dumps, &spec)?;
            for (k, r) in set.runs.iter().enumerate() {
                let dir = crater::replicas::replica_dir(&a.out, k as u32);
                if let Some(o) = &r.outcome {
                    report::write_run(&dir, o)?;
                }
            }
            warn_new(&scene, &set.summary);
            let s = set.stats();
            println!(
                "h/d = {:.4} ± {:.4} (mean ± standard error over {} dumps), front/d = {:.4} ± {:.4}; {} settled",
                s.h_over_d_mean,
                s.h_over_d_stderr.unwrap_or(0.0),
                a.dumps.len(),
                s.front_over_d_mean,
                s.front_over_d_stderr.unwrap_or(0.0),
                s.replicas_settled
            );
            Ok(report::write_replica_set(&a.out, &set).with_context(|| "writing the results")?)
        }
    })();
    match result {
        Ok(files) => {
            let owned: &[&str] = if a.dumps.len() > 1 { &["replicas"] } else { &[] };
            for f in report::retire_stale(&a.out, &files, owned)? {
                println!("removed {} (an earlier command's, which this one does not write)", f.display());
            }
            for f in files {
                println!("wrote {}", f.display());
            }
            Ok(())
        }
        Err(e) => {
            report::remove_created(&created);
            Err(e)
        }
    }
}

/// Prints the summary's warnings that are not the scene's own (those were said at load).
fn warn_new(scene: &crater::scene::Scene, summary: &crater::record::Summary) {
    for w in summary.warnings.iter().filter(|w| !scene.warnings.contains(w)) {
        eprintln!("warning: {w}");
    }
}
