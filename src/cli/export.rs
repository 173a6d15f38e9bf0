//! `crater export lammps`: a scene as a LAMMPS data file and input deck.

use std::path::PathBuf;

use crater::interop::lammps;
use crater::report;

use super::common::{check_host, load_scene};

/// Arguments of `crater export`.
#[derive(clap::Args)]
pub struct Args {
    /// What to export to: lammps.
    #[arg(value_parser = ["lammps"])]
    pub format: String,
    /// Scene file (TOML).
    pub scene: PathBuf,
    /// Folder for data.lmp and in.crater.lmp (replicas/NN/ for each replica of run.replicas).
    pub dir: PathBuf,
    /// The dump's interval, µs (default: every `measure.sample_every` steps with a fixed step;
    /// a sixteenth of the settle window with the adaptive step, what `crater analyze` needs).
    #[arg(long)]
    pub dump_every_us: Option<f64>,
    /// Override a scene key (value parsed as TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    if let Some(e) = a.dump_every_us {
        if !(e.is_finite() && e > 0.0) {
            return Err(super::common::usage("dump-every-us", format!("`{e}`: allowed a time > 0 µs")));
        }
    }
    let scene = load_scene(&a.scene, &a.set)?;
    check_host(&scene)?;
    let created = report::check_writable(&a.dir)?;
    let dirs = match lammps::export(&scene, &a.dir, a.dump_every_us) {
        Ok(d) => d,
        Err(e) => {
            report::remove_created(&created);
            return Err(e.into());
        }
    };
    for d in &dirs {
        println!("wrote {} and {}", d.join(lammps::DATA_FILE).display(), d.join(lammps::DECK_FILE).display());
    }
    println!(
        "run: cd {} && lmp -sf omp -pk omp 2 -in {} (or mpirun -np 4 lmp -in ...); then: crater analyze {} --scene {} --out DIR",
        dirs[0].display(),
        lammps::DECK_FILE,
        lammps::DUMP_FILE,
        a.scene.display()
    );
    Ok(())
}
