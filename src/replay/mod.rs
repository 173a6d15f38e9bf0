//! Replays of finished runs: the frames a run recorded (`crater run|render --dump-every-us`,
//! LAMMPS dumps in crater's or LAMMPS's own layout, extended XYZ, in a or mm) found, read in
//! the background into a bounded cache, and uploaded into buffers of the simulation's layout
//! on the one device, which the renderer draws as it draws a live run. `crater view` plays
//! them on a timeline, `crater render --replay` turns them into frames again.
//!
//! - `index.rs`: each file read once to find its frames (offset, step, time, atom count)
//! - `frame.rs`: one frame put into crater's frame and units, with its neighbour counts
//! - `loader.rs`: the reader thread and the cache of recent frames
//! - `player.rs`: the frame on the GPU, play / pause / step / seek, playback rate
//! - `depth.rs`: the run's depth curve and marks (depth.csv and summary.json, or the
//!   analysis of the frames for runs that have none)
//! - `render.rs`: `crater render --replay`

pub mod depth;
pub mod frame;
pub mod index;
pub mod loader;
pub mod player;
pub mod render;

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::scene::Scene;
use crate::sim::setup::{self, Setup};
pub use depth::{Depth, Mark};
pub use frame::{FrameData, Reader};
pub use index::{Format, FrameInfo, Length};
pub use loader::Loader;
pub use player::Player;

/// What to open: a run's folder, its `dumps/`, a folder of dumps or one dump file.
#[derive(Debug, Clone)]
pub struct OpenSpec {
    pub path: PathBuf,
    /// The scene the run ran; else the one the run's summary.json names, in `scenes/`.
    pub scene: Option<PathBuf>,
    pub set: Vec<String>,
    /// The ball's atom type in LAMMPS dumps.
    pub ball_type: u32,
    /// The time step, tau, for dumps without a time.
    pub dt_tau: Option<f64>,
}

/// A recorded run: its frames and the scene it ran.
#[derive(Debug, Clone)]
pub struct Recording {
    /// Where the frames are (a folder or one file).
    pub source: PathBuf,
    /// The run's folder (depth.csv, summary.json), if there is one.
    pub run_dir: Option<PathBuf>,
    pub files: Vec<PathBuf>,
    pub frames: Vec<FrameInfo>,
    pub format: Format,
    /// Whether the frames are crater's own (`dump_NNNNN.*`, one frame a file).
    pub crater: bool,
    pub scene: Scene,
    /// Where the scene came from.
    pub scene_path: PathBuf,
    pub setup: Setup,
    pub ball_type: u32,
    pub dt_tau: Option<f64>,
    /// a and tau per dump unit beyond the unit style (1 for crater's and exported decks).
    pub length_a: f64,
    pub time_tau: f64,
    /// What was skipped or assumed while opening (a truncated last frame, lost atoms).
    pub warnings: Vec<String>,
}

fn input(path: &Path, m: impl std::fmt::Display) -> Error {
    Error::Input(format!("{}: {m}", path.display()))
}

/// The frame files of a folder, by format, in name order.
fn frame_files(dir: &Path) -> Result<(Vec<PathBuf>, Vec<PathBuf>)> {
    let mut lammps = Vec::new();
    let mut xyz = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| input(dir, format!("cannot read the folder: {e}")))? {
        let p = e.map_err(|e| input(dir, format!("cannot read the folder: {e}")))?.path();
        match p.extension().and_then(|e| e.to_str()) {
            Some("lammpstrj") => lammps.push(p),
            Some("xyz") => xyz.push(p),
            _ => {}
        }
    }
    lammps.sort();
    xyz.sort();
    Ok((lammps, xyz))
}

/// The frames' files, their format and the run's folder for `path`.
fn locate(path: &Path) -> Result<(Vec<PathBuf>, Format, Option<PathBuf>)> {
    let meta = std::fs::metadata(path).map_err(|e| input(path, format!("cannot read the recording: {e}")))?;
    if meta.is_file() {
        let format = if path.extension().is_some_and(|e| e == "xyz") { Format::Xyz } else { Format::Lammps };
        return Ok((vec![path.to_path_buf()], format, None));
    }
    let (dir, run_dir) = if path.join("dumps").is_dir() {
        (path.join("dumps"), Some(path.to_path_buf()))
    } else {
        let parent = path.parent().filter(|p| p.join("depth.csv").is_file() || p.join("summary.json").is_file());
        (
            path.to_path_buf(),
            parent.map(Path::to_path_buf).or_else(|| path.join("depth.csv").is_file().then(|| path.to_path_buf())),
        )
    };
    if path.join("replicas").is_dir() && !path.join("dumps").is_dir() {
        return Err(input(
            path,
            format!("a replica set: replay one replica's run, e.g. {}", path.join("replicas").join("00").display()),
        ));
    }
    let (lammps, xyz) = frame_files(&dir)?;
    match (lammps.is_empty(), xyz.is_empty()) {
        (false, _) => Ok((lammps, Format::Lammps, run_dir)),
        (true, false) => Ok((xyz, Format::Xyz, run_dir)),
        (true, true) => Err(input(
            &dir,
            "a folder without recorded frames: expected LAMMPS dumps (*.lammpstrj) or extended XYZ (*.xyz), as `crater run --dump-every-us` writes to OUT/dumps/, or a run folder holding dumps/",
        )),
    }
}

/// The scene: the one given, else `scenes/NAME.toml` for the NAME the run's summary.json
/// gives.
fn find_scene(spec: &OpenSpec, run_dir: Option<&Path>) -> Result<PathBuf> {
    if let Some(s) = &spec.scene {
        return Ok(s.clone());
    }
    let named = run_dir
        .and_then(|d| std::fs::read_to_string(d.join("summary.json")).ok())
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v.get("scene").and_then(|s| s.as_str()).map(str::to_string));
    match named {
        Some(name) if Path::new("scenes").join(format!("{name}.toml")).is_file() => {
            Ok(Path::new("scenes").join(format!("{name}.toml")))
        }
        Some(name) => Err(input(
            &spec.path,
            format!("the run's scene `{name}` is not in scenes/{name}.toml: give the scene it ran with --scene (and its --set overrides)"),
        )),
        None => Err(input(
            &spec.path,
            "the recording names no scene (no summary.json beside it): give the scene the run ran with --scene (its metals, ball and plate)",
        )),
    }
}

/// Finds the frames of `spec.path` and the scene they ran. Every file is indexed (not
/// parsed); a truncated last frame is skipped with a warning; frames whose atom counts
/// differ, other than by atoms lost from a LAMMPS run, are refused.
pub fn open(spec: &OpenSpec) -> Result<Recording> {
    let (files, format, run_dir) = locate(&spec.path)?;
    let scene_path = find_scene(spec, run_dir.as_deref())?;
    let scene = Scene::load(&scene_path, &spec.set)?;
    let setup = setup::build(&scene)?;
    let crater = files.iter().all(|f| f.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("dump_")));
    let mut frames = Vec::new();
    let mut warnings = Vec::new();
    for (k, f) in files.iter().enumerate() {
        let cut = match format {
            Format::Lammps => index::scan_lammps(f, k, &mut frames)?,
            Format::Xyz => index::scan_xyz(f, k, &mut frames)?,
        };
        if let Some(t) = cut {
            if k + 1 < files.len() {
                return Err(input(
                    &t.file,
                    format!("the frame at step {} has {} of its {} atom lines, and later files follow it: a truncated frame can only be the last", t.steps, t.lines, t.atoms),
                ));
            }
            warnings.push(format!(
                "{}: the last frame (step {}) has {} of its {} atom lines (a run stopped while writing it): skipped",
                t.file.display(),
                t.steps,
                t.lines,
                t.atoms
            ));
        }
    }
    let first = *frames
        .first()
        .ok_or_else(|| input(&spec.path, "no whole frame: every frame is truncated or the files are empty"))?;
    check_counts(&frames, &files, first.atoms, crater, &mut warnings)?;
    let n = setup.system.pos.len();
    if first.atoms != n {
        let m = format!(
            "the recording has {} atoms and the scene {} ({} particles): give the scene the run ran (--scene, --set)",
            first.atoms,
            scene_path.display(),
            n
        );
        if crater {
            return Err(input(&files[first.file], m));
        }
        warnings.push(format!("{}: {m}; drawn with the scene's geometry", files[first.file].display()));
    }
    Ok(Recording {
        source: spec.path.clone(),
        run_dir,
        files,
        frames,
        format,
        crater,
        scene,
        scene_path,
        setup,
        ball_type: spec.ball_type,
        dt_tau: spec.dt_tau,
        length_a: 1.0,
        time_tau: 1.0,
        warnings,
    })
}

/// Frames must hold the first frame's atoms; LAMMPS runs (not crater's) may lose some.
fn check_counts(
    frames: &[FrameInfo],
    files: &[PathBuf],
    n0: usize,
    crater: bool,
    warnings: &mut Vec<String>,
) -> Result<()> {
    let mut fewest = n0;
    for (k, f) in frames.iter().enumerate() {
        if f.atoms > n0 || (crater && f.atoms != n0) {
            return Err(input(
                &files[f.file],
                format!(
                    "frame {k} (step {}) has {} atoms and the first frame {n0}: the frames of one run hold the same particles (LAMMPS runs may only lose atoms at a fixed boundary); is this folder a mix of two runs?",
                    f.steps, f.atoms
                ),
            ));
        }
        fewest = fewest.min(f.atoms);
    }
    if fewest < n0 {
        warnings.push(format!("up to {} atoms of the first frame's {n0} are lost in later frames (deleted at a fixed boundary): not drawn there", n0 - fewest));
    }
    Ok(())
}

impl Recording {
    /// The last frame's index.
    pub fn last(&self) -> usize {
        self.frames.len() - 1
    }

    /// The time of frame `k` in tau, from its header (None without one and without --dt).
    pub fn time_tau(&self, k: usize) -> Option<f64> {
        let f = self.frames.get(k)?;
        let u = &self.setup.units;
        match (f.time, f.length) {
            (Some(t), Length::A) => Some(t * self.time_tau),
            (Some(t), Length::Mm) => Some(u.from_us(t)),
            (None, _) => self.dt_tau.map(|dt| f.steps as f64 * dt),
        }
    }

    /// The time of frame `k` in µs.
    pub fn time_us(&self, k: usize) -> Option<f64> {
        self.time_tau(k).map(|t| self.setup.units.time_us(t))
    }

    /// The frame at or just before `t_us` (the first frame before it).
    pub fn frame_at_us(&self, t_us: f64) -> usize {
        (0..self.frames.len()).rev().find(|k| self.time_us(*k).is_some_and(|t| t <= t_us + 1e-9)).unwrap_or(0)
    }

    /// One line about the recording, for the user.
    pub fn describe(&self) -> String {
        let (t0, t1) = (self.time_us(0).unwrap_or(0.0), self.time_us(self.last()).unwrap_or(0.0));
        format!(
            "{} frames of {} atoms, t = {t0:.2} to {t1:.2} µs, from {} ({} file{})",
            self.frames.len(),
            self.frames[0].atoms,
            self.source.display(),
            self.files.len(),
            if self.files.len() == 1 { "" } else { "s" }
        )
    }
}
