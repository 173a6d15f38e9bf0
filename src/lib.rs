//! crater: a GPU discrete-element simulator of a metal ball penetrating a massive metal plate.
//!
//! Ball and plate, of one metal or two (each body its own particle mass and bond energy), are
//! particles on face-centred-cubic lattices that interact through a Lennard-Jones 12-6 pair
//! potential, integrated with velocity Verlet in wgpu compute
//! shaders. A run reports the final crater depth as h/d against the impact parameter
//! B = ρv²/H. The `crater` command line (`main.rs` and `cli/`, one module per command:
//! arguments, progress bars, exit codes) is a thin layer over this library.
//!
//! # Data flow
//!
//! 1. **Scene.** A TOML file in physical units is parsed with spans, `--set` overrides are
//!    applied and every key is checked against the schema ([`scene::Scene::load`]); an error
//!    names the file, line, column and key ([`SceneError`]).
//! 2. **Set-up.** [`sim::setup::build`] turns the scene into reduced units (through [`units`]):
//!    the FCC lattices of ball and plate, the cell grid, the time-step policy and the depth
//!    probe's geometry: a [`sim::setup::System`], with the units, in a [`sim::setup::Setup`].
//! 3. **Schedule.** [`sim::plan::Plan`] lists the buffers and the GPU passes and when each runs
//!    (once at the start, every step, on sample steps, on request). The core (binning, forces,
//!    Verlet, the depth probe, the fixed step's guard) is always there; with a neighbour-list
//!    skin (the default) the binning and the list's build run only on steps that need them,
//!    dispatched indirectly with sizes the GPU chose; each effect the scene
//!    names ([`sim::effects`]) registers its own buffers and passes at its stages through
//!    [`sim::plan::Builder`], and an effect not named allocates and dispatches nothing. The plan
//!    is what `crater run --dry-run` prints and what the tests inspect.
//! 4. **Simulation.** [`sim::Simulation`] checks the plan against the adapter's limits, creates
//!    exactly what it lists on the one wgpu device ([`gpu`]) and encodes its passes; the host
//!    keeps the clock in f64.
//! 5. **Depth samples.** Every `measure.sample_every` steps only small results come back
//!    (histograms, counters, sums; never particle state), and [`sim::depth`] turns them into
//!    the crater floor and the projectile front, measured in the recoiling plate's frame.
//! 6. **Run.** [`run::run`] drives the sample loop; its [`run::Tracker`] applies the stability
//!    guards, the running median, contact and the stop rules (settled, end time, step limit),
//!    the effects' read-outs (each decoded by its effect) are added to the samples, and the run
//!    ends with a [`run::RunOutcome`]: the [`run::Summary`] and every sample. It writes no files.
//! 7. **Consumers.** [`replicas`] runs a scene's replicas through [`run`] and forms their
//!    statistics. [`report`] writes summary.json, depth.csv and the effects' CSVs. The
//!    [`campaign`] (calibrate, sweep, on replica sets) and the [`study`] run many scenes
//!    through [`run`]. The
//!    renderer ([`render`]) draws the simulation's buffers on the same device between samples
//!    (`crater render`), after a compute pass has kept only the particles that can show, and `app` (`crater view`) runs the same
//!    `Simulation`, `Tracker` and renderer live in a window.
//!
//! # Modules
//!
//! - [`scene`]: scene files: the TOML tree with spans, `--set` overrides, the schema (keys,
//!   defaults, ranges, `DEFAULT_KAPPA`), validation and warnings, the built-in metals.
//! - [`units`]: the one place that converts between physical units and the reduced units
//!   (length a, energy E, mass m, time τ).
//! - [`sim`]: the simulation on the GPU: [`sim::setup`] (scene to system), [`sim::lattice`]
//!   (FCC ball and plate), [`sim::plan`] (the schedule), [`sim::effects`] (one unit per
//!   optional effect), [`sim::depth`] (crater floor, front, running median, settled rule),
//!   [`sim::params`] (structs shared with WGSL), [`sim::reference`] (the f64 CPU reference the
//!   tests check the GPU against).
//! - [`gpu`]: adapter and device selection, the registry of embedded WGSL stages (with
//!   `//#include`, and `//#if` sections for the passes a plan fuses), read-back of small
//!   buffers.
//! - [`run`]: a scene run to its end: the sample loop, the stop rules, the stability guard and
//!   the summary; progress through a callback.
//! - [`statistics`]: a replica set's results apart from running it: mean, standard deviation,
//!   standard error, the band over time (`replicas` re-exports them).
//! - [`replicas`]: `run.replicas`: a scene run several times, each replica with its own lateral
//!   impact point drawn from `run.seed`; mean, standard deviation, standard error, the band
//!   over time, and reuse of finished replicas.
//! - [`absorber`]: the absorbing layer's pulse-reflection test (a chain of lattice planes, CPU
//!   f64), behind `crater absorber`.
//! - [`report`]: the output files, each written atomically (a replica set's mean curve, band
//!   and figure too), the output folder's claim (write check, lock, cleanup after a failure)
//!   and manifest, and the summary table of the CLI.
//! - [`campaign`]: the paper's campaign: reference curves h/d(B) (the shipped one is a
//!   stand-in), the one-point calibration of κ, the metal × speed sweep and its figures.
//! - [`study`]: the accuracy–cost study: a matrix of settings around the scene's own, a
//!   reference run, errors, Richardson extrapolation, the Pareto front.
//! - [`plot`]: charts as PNG files, for the campaign's and the study's figures.
//! - [`render`]: the renderer: instanced sphere impostors from the simulation's buffers,
//!   cameras, the egui overlay, frames to PNG and animated PNG.
//! - [`replay`]: recorded runs played back: their frames (crater's dumps, LAMMPS dumps)
//!   indexed, read on a thread into a bounded cache and uploaded into buffers the renderer
//!   draws; `crater render --replay` and the explorer's timeline.
//! - `app` (cargo feature `gui`, on by default): the interactive explorer, `crater view`: a
//!   winit window with an egui control panel driving a live run, or replaying a recorded one.
//! - [`bench`]: `crater bench`: particle-steps per second at several sizes, per-pass and
//!   per-effect GPU times.
//! - [`files`]: below every other module: input files opened only when they are regular files
//!   and read within stated bounds, atomic writes, the output folder's lock, free space,
//!   checksums, and SIGINT/SIGTERM as a stop at the next sample.
//! - [`error`]: the one error type; the CLI maps it to exit codes (2 for bad input, 1 for
//!   everything else).
//!
//! The file tree, the passes of a scene step by step and the design notes (the force kernel,
//! deterministic binning, memory) are in `docs/architecture.md` in the repository; the other
//! files in `docs/` cover scenes, outputs, effects, the model, rendering, the campaign,
//! replicas and convergence, the explorer, accuracy, tests, performance and limitations.

// `!(x >= lo && x <= hi)` is the house idiom for "outside the range, or NaN": the partial_cmp
// form clippy prefers hides exactly that.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(feature = "gui")]
pub mod app;
pub mod campaign;
pub mod error;
pub mod files;
pub mod gpu;
pub mod interop;
pub mod output;
pub mod record;
pub mod render;
pub mod replay;
pub mod running;
pub mod scene;
pub mod sim;
pub mod tools;
pub mod units;

// The modules of the three layers above the simulation, at the crate's root as well, where
// the command modules and the tests name them.
pub use output::{checkpoint, plot, report};
pub use running::{replicas, run, statistics};
pub use tools::{absorber, bench, study};

pub use error::{Error, Result, SceneError};
