//! The command line: one module per command, each with its clap arguments and its handler.
//! `main.rs` only parses and dispatches.

mod absorber;
mod analyze;
mod bench;
mod calibrate;
pub mod common;
mod export;
mod info;
mod ladder;
mod render;
mod run;
mod study;
mod sweep;
mod view;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "crater", version, about = "GPU discrete-element simulation of a ball penetrating a plate")]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene to its end and write summary.json and depth.csv.
    Run(run::Args),
    /// Run a scene and write frames of the crater as it forms (PNG sequence + crater.apng).
    Render(render::Args),
    /// Open the interactive explorer: a window that runs the scene live, with a control panel.
    View(view::Args),
    /// Particle-steps per second of the standard impact scene at several sizes.
    Bench(bench::Args),
    /// What accuracy costs in time: run a scene under a matrix of settings (resolution, time
    /// step, potential, precision) and write study.csv, study.md and pareto.png.
    Study(study::Args),
    /// Find kappa (E = kappa H V_p) so that the final h/d matches the reference curve at one B.
    Calibrate(calibrate::Args),
    /// Run every metal x speed combination (resumable), write sweep.csv, sweep.md and figures.
    Sweep(sweep::Args),
    /// The master curve resolution by resolution: a grid of B at several ball resolutions,
    /// each point a replica set (resumable); ladder.csv, ladder.md and two figures.
    Ladder(ladder::Args),
    /// Measure how much of a longitudinal pulse the absorbing layer reflects, for each
    /// combination of layer thickness, damping rate, profile power and pulse width (a Markdown
    /// table). The defaults measure the scenes' default layer.
    Absorber(absorber::Args),
    /// Write a scene for another code: `crater export lammps SCENE DIR` writes a LAMMPS data
    /// file and input deck in crater's reduced units.
    Export(export::Args),
    /// Apply crater's depth probe to LAMMPS dumps and write depth.csv and summary.json.
    Analyze(analyze::Args),
    /// List the adapters and their limits.
    Info,
}

/// Runs the command the arguments name.
pub fn dispatch(cli: Cli) -> anyhow::Result<()> {
    // The commands that run simulations stop at the next sample on SIGINT or SIGTERM and
    // clean up (a second signal stops them at once); the others keep the default.
    if matches!(
        cli.command,
        Command::Run(_)
            | Command::Render(_)
            | Command::Study(_)
            | Command::Calibrate(_)
            | Command::Sweep(_)
            | Command::Ladder(_)
    ) {
        crater::files::stop_at_next_sample_on_signal();
    }
    match cli.command {
        Command::Run(a) => run::run(a),
        Command::Render(a) => render::run(a),
        Command::View(a) => view::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Study(a) => study::run(a),
        Command::Calibrate(a) => calibrate::run(a),
        Command::Sweep(a) => sweep::run(a),
        Command::Ladder(a) => ladder::run(a),
        Command::Absorber(a) => absorber::run(a),
        Command::Export(a) => export::run(a),
        Command::Analyze(a) => analyze::run(a),
        Command::Info => info::run(),
    }
}
