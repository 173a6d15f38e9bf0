//! `crater view`: the interactive explorer, on a live run of a scene or on a recorded run.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crater::sim::setup;
use crater::Error;

use super::common::{load_scene, parse_resolution, parse_size, usage};

/// Arguments of `crater view`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML) to run live, or a recorded run to replay: a run's folder (with
    /// dumps/), a folder of dumps, or one dump file.
    #[arg(required_unless_present = "replay")]
    pub input: Option<PathBuf>,
    /// Replay this recorded run (as a folder or file above) instead of running a scene.
    #[arg(long, conflicts_with = "input")]
    pub replay: Option<PathBuf>,
    /// The scene a replayed run ran (its metals, ball and plate); default: the one its
    /// summary.json names, in scenes/.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// The ball's atom type in LAMMPS dumps (a replay).
    #[arg(long, default_value_t = crater::interop::lammps::TYPE_BALL)]
    pub ball_type: u32,
    /// Time step, tau, for dumps without `ITEM: TIME` (a replay).
    #[arg(long)]
    pub dt: Option<f64>,
    /// The recorded frame to open on: a number from 0, or `last` (a replay).
    #[arg(long)]
    pub frame: Option<String>,
    /// Start a replay playing (it opens paused on its frame).
    #[arg(long)]
    pub play: bool,
    /// A replay's playback rate, recorded frames per second (0.5 to 60; default 10).
    #[arg(long, value_parser = parse_rate)]
    pub rate: Option<f64>,
    /// Folder for saved views and recordings (default: out/<scene name>/view).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Window size, WIDTHxHEIGHT (default 1280x800).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Start paused.
    #[arg(long)]
    pub paused: bool,
    /// Resolution of the drawn view, as a share of the window's pixels (0.25 to 1; lower
    /// draws faster on a software adapter).
    #[arg(long, default_value_t = 1.0, value_parser = parse_resolution)]
    pub resolution: f32,
    /// Draw this many frames, then exit (for scripts and tests).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub frames: Option<u64>,
    /// After the last of --frames, save the window's image to this PNG.
    #[arg(long, requires = "frames")]
    pub screenshot: Option<PathBuf>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
}

fn parse_rate(s: &str) -> Result<f64, String> {
    let r = crater::replay::player::RATES;
    match s.trim().parse::<f64>() {
        Ok(v) if r.contains(&v) => Ok(v),
        _ => Err(format!("`{}` is out of range: allowed {} to {} frames per second", s.trim(), r.start(), r.end())),
    }
}

/// Whether `path` is a recording rather than a scene file: a folder, or a dump file.
fn is_recording(path: &Path) -> bool {
    path.is_dir() || path.extension().is_some_and(|e| e == "lammpstrj" || e == "xyz")
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let input = a.replay.clone().or(a.input.clone()).expect("clap requires one");
    if a.replay.is_some() || is_recording(&input) {
        return cmd_replay(&input, &a);
    }
    cmd_view(&input, a.out, a.size, a.paused, a.resolution, a.frames, a.screenshot, &a.set)
}

/// The recording of `path` (exit 2 on bad input, before any window).
pub fn open_recording(
    path: &Path,
    scene: Option<PathBuf>,
    set: &[String],
    ball_type: u32,
    dt: Option<f64>,
) -> anyhow::Result<Arc<crater::replay::Recording>> {
    if let Some(dt) = dt {
        if !(dt.is_finite() && dt > 0.0) {
            return Err(usage("dt", format!("{dt} is out of range: allowed > 0")));
        }
    }
    let spec = crater::replay::OpenSpec { path: path.to_path_buf(), scene, set: set.to_vec(), ball_type, dt_tau: dt };
    let rec = crater::replay::open(&spec)?;
    eprintln!("replay: {} (scene {})", rec.describe(), rec.scene_path.display());
    for w in &rec.warnings {
        eprintln!("warning: {w}");
    }
    Ok(Arc::new(rec))
}

fn cmd_replay(path: &Path, a: &Args) -> anyhow::Result<()> {
    let rec = open_recording(path, a.scene.clone(), &a.set, a.ball_type, a.dt)?;
    let frame = match a.frame.as_deref() {
        None => None,
        Some("last") => Some(rec.last()),
        Some(s) => match s.trim().parse::<usize>() {
            Ok(k) if k <= rec.last() => Some(k),
            _ => {
                return Err(usage(
                    "frame",
                    format!("`{s}` is out of range: allowed 0 to {} (the recording's frames) or `last`", rec.last()),
                ))
            }
        },
    };
    #[cfg(feature = "gui")]
    {
        let out_dir = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&rec.scene.name).join("view"));
        let created = crater::report::check_writable(&out_dir)?;
        let args = crater::app::ViewArgs {
            scene: rec.scene_path.clone(),
            set: a.set.clone(),
            out_dir,
            size: a.size.unwrap_or([1280, 800]),
            paused: true,
            resolution: a.resolution,
            frames: a.frames,
            screenshot: a.screenshot.clone(),
            replay: Some(rec),
            frame,
            play: a.play,
            rate: a.rate,
        };
        let result = crater::app::run(args);
        crater::report::remove_created(&created);
        result?;
        Ok(())
    }
    #[cfg(not(feature = "gui"))]
    {
        let _ = (rec, frame);
        anyhow::bail!(
            "this crater was built without the `gui` feature: `crater view` is not available; use `crater render --replay`"
        )
    }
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
        let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name).join("view"));
        // Saved views and recordings must not fail late: the folder is checked now, and
        // removed again at the end if nothing was saved in it.
        let created = crater::report::check_writable(&out_dir)?;
        let args = crater::app::ViewArgs {
            scene: path.to_path_buf(),
            set: set.to_vec(),
            out_dir,
            size: size.unwrap_or([1280, 800]),
            paused,
            resolution,
            frames,
            screenshot,
            replay: None,
            frame: None,
            play: false,
            rate: None,
        };
        let result = crater::app::run(args);
        crater::report::remove_created(&created);
        result?;
        Ok(())
    }
    #[cfg(not(feature = "gui"))]
    {
        let _ = (out, size, paused, resolution, frames, screenshot);
        anyhow::bail!(
            "this crater was built without the `gui` feature: `crater view` is not available; use `crater render`"
        )
    }
}
