//! `crater view`: the interactive explorer.

use std::path::{Path, PathBuf};

use crater::sim::setup;
use crater::Error;

use super::common::{load_scene, parse_resolution, parse_size};

/// Arguments of `crater view`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML).
    pub scene: PathBuf,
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

pub fn run(a: Args) -> anyhow::Result<()> {
    cmd_view(&a.scene, a.out, a.size, a.paused, a.resolution, a.frames, a.screenshot, &a.set)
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
