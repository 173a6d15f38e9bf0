//! `crater render`: frames of the crater as it forms (PNG sequence and an animation).

use std::path::{Path, PathBuf};

use crater::sim::setup;
use crater::{report, Error};

use super::common::{load_scene, open_for, parse_range, parse_size, parse_vec3, progress_bar};

/// Arguments of `crater render`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML).
    #[arg(value_name = "SCENE", required_unless_present = "replay")]
    pub input: Option<PathBuf>,
    /// Draw the frames of a recorded run (a run's folder, a folder of dumps or a dump file)
    /// instead of running a scene: another camera, colour or size without rerunning it.
    #[arg(long, conflicts_with = "input")]
    pub replay: Option<PathBuf>,
    /// The scene a replayed run ran; default: the one its summary.json names, in scenes/.
    #[arg(long, requires = "replay")]
    pub scene: Option<PathBuf>,
    /// The ball's atom type in LAMMPS dumps (with --replay).
    #[arg(long, default_value_t = crater::interop::lammps::TYPE_BALL)]
    pub ball_type: u32,
    /// Time step, tau, for dumps without `ITEM: TIME` (with --replay).
    #[arg(long, requires = "replay")]
    pub dt: Option<f64>,
    /// Output folder for the frames (default: out/<scene name>/frames).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Simulated time between frames, µs (default: about 60 frames over the run).
    #[arg(long)]
    pub every_us: Option<f64>,
    /// Write only the last frame.
    #[arg(long = "final")]
    pub final_only: bool,
    /// Frame size, WIDTHxHEIGHT (default: render.size, 1280x720).
    #[arg(long, value_parser = parse_size)]
    pub size: Option<[u32; 2]>,
    /// Colour mode: body, speed, kinetic, displacement (adds the `displacement` effect) or
    /// damage (adds the `damage` effect);
    /// default: render.color.
    #[arg(long)]
    pub color: Option<crater::render::ColorMode>,
    /// Colour-map range LOW:HIGH in m/s (speed), J (kinetic) or mm (displacement).
    #[arg(long, value_parser = parse_range)]
    pub range: Option<(f64, f64)>,
    /// Camera preset: section, oblique or top (default: render.camera); replaces an
    /// explicit camera of the scene.
    #[arg(long)]
    pub camera: Option<crater::render::Preset>,
    /// Normal of the cut-away plane, X,Y,Z (the side it points to is hidden; default:
    /// render.cut_normal, 0,-1,0).
    #[arg(long, value_parser = parse_vec3)]
    pub cut_normal: Option<[f32; 3]>,
    /// Offset of the cut-away plane along its normal, mm (default: render.cut_offset_mm).
    #[arg(long)]
    pub cut_offset_mm: Option<f64>,
    /// Show the whole scene (no cut-away).
    #[arg(long)]
    pub no_cut: bool,
    /// Samples per pixel: 4 (4x MSAA) or 1 (none; about two thirds of the frame cost on a software
    /// adapter, jagged edges). Default: render.samples, 4.
    #[arg(long, value_parser = parse_samples)]
    pub samples: Option<u32>,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub dump: super::common::DumpArgs,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let dump = a.dump.spec()?;
    let flags = RenderFlags {
        size: a.size,
        color: a.color,
        range: a.range,
        camera: a.camera,
        cut_normal: a.cut_normal,
        cut_offset_mm: a.cut_offset_mm,
        no_cut: a.no_cut,
        samples: a.samples,
    };
    if let Some(dir) = &a.replay {
        if dump.is_some() {
            return Err(super::common::usage(
                "dump-every-us",
                "a replay writes no dumps: it draws the recorded ones (leave out --dump-every-us)".into(),
            ));
        }
        return cmd_replay(dir, &a, &flags);
    }
    let scene = a.input.clone().expect("clap requires a scene without --replay");
    cmd_render(&scene, a.out, a.every_us, a.final_only, &flags, &a.set, a.quiet, dump)
}

/// `crater render --replay DIR`: the recorded frames drawn again.
fn cmd_replay(dir: &Path, a: &Args, flags: &RenderFlags) -> anyhow::Result<()> {
    check_every(a.every_us)?;
    let rec = super::view::open_recording(dir, a.scene.clone(), &a.set, a.ball_type, a.dt)?;
    let opts = flags.apply(crater::render::job::FrameOptions::from_scene(&rec.scene.render));
    let which = crater::replay::render::pick(&rec, a.every_us.or(rec.scene.render.every_us), a.final_only);
    let out_dir = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(&rec.scene.name).join("replay"));
    let created = report::check_writable(&out_dir)?;
    let result = (|| -> anyhow::Result<()> {
        let ctx = open_for(&rec.scene)?;
        eprintln!("adapter: {}", ctx.adapter_name());
        let bar =
            if a.quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(which.len() as u64) };
        let r = crater::replay::render::render_replay(ctx, rec, &opts, &out_dir, &which, |i, _| {
            bar.set_position(i as u64)
        })?;
        bar.finish_and_clear();
        println!(
            "  frames              {} ({}x{}) of the recording, {:.1} ms per frame; depth from {}",
            r.frames.len(),
            opts.size[0],
            opts.size[1],
            1e3 * r.render_s / (r.frames.len().max(1) as f64),
            r.depth_source
        );
        let mut written = r.frames.clone();
        written.extend(r.animation.iter().cloned());
        for f in report::retire_stale(&out_dir, &written, &[])? {
            println!("removed {} (an earlier render's, which this one does not write)", f.display());
        }
        if let (Some(first), Some(last)) = (r.frames.first(), r.frames.last()) {
            println!("wrote {} .. {}", first.display(), last.display());
        }
        if let Some(p) = r.animation {
            println!("wrote {}", p.display());
        }
        Ok(())
    })();
    if result.is_err() {
        report::remove_created(&created);
    }
    result
}

fn check_every(every_us: Option<f64>) -> anyhow::Result<()> {
    if let Some(e) = every_us {
        if !(e.is_finite() && e > 0.0) {
            return Err(Error::Scene(crater::SceneError {
                origin: "--every-us".into(),
                line_col: None,
                key: None,
                message: format!("{e} is out of range: allowed (0, 1e6] µs"),
            })
            .into());
        }
    }
    Ok(())
}

/// `crater render` options given on the command line; each overrides its `[render]` key.
struct RenderFlags {
    size: Option<[u32; 2]>,
    color: Option<crater::render::ColorMode>,
    range: Option<(f64, f64)>,
    camera: Option<crater::render::Preset>,
    cut_normal: Option<[f32; 3]>,
    cut_offset_mm: Option<f64>,
    no_cut: bool,
    samples: Option<u32>,
}

fn parse_samples(s: &str) -> Result<u32, String> {
    let k: u64 =
        s.trim().parse().map_err(|_| format!("`{}`: expected 1 (no multisampling) or 4 (4x MSAA)", s.trim()))?;
    crater::scene::schema::samples(k)
}

impl RenderFlags {
    fn apply(&self, mut o: crater::render::job::FrameOptions) -> crater::render::job::FrameOptions {
        if let Some(s) = self.size {
            o.size = s;
        }
        if let Some(c) = self.color {
            o.color = c;
        }
        if self.range.is_some() {
            o.range = self.range;
        }
        if let Some(c) = self.camera {
            o.camera = c;
            o.explicit_camera = None;
        }
        if let Some(k) = self.samples {
            o.samples = k;
        }
        if self.no_cut {
            o.cut = None;
        } else if self.cut_normal.is_some() || self.cut_offset_mm.is_some() {
            let (n, d) = o.cut.unwrap_or((glam::Vec3::NEG_Y, 0.0));
            o.cut = Some((self.cut_normal.map(glam::Vec3::from_array).unwrap_or(n), self.cut_offset_mm.unwrap_or(d)));
        }
        o
    }
}

#[allow(clippy::too_many_arguments)]
fn cmd_render(
    path: &Path,
    out: Option<PathBuf>,
    every_us: Option<f64>,
    final_only: bool,
    flags: &RenderFlags,
    set: &[String],
    quiet: bool,
    dump: Option<crater::replicas::DumpSpec>,
) -> anyhow::Result<()> {
    check_every(every_us)?;
    let mut scene = load_scene(path, set)?;
    let opts = &flags.apply(crater::render::job::FrameOptions::from_scene(&scene.render));
    let every_us = every_us.or(scene.render.every_us);
    // A colour mode that needs extra data asks for it through the scene's effects.
    if opts.color == crater::render::ColorMode::Displacement
        && !scene.effects.contains(&crater::scene::Effect::Displacement)
    {
        scene.effects.push(crater::scene::Effect::Displacement);
    }
    if opts.color == crater::render::ColorMode::Damage && !scene.effects.contains(&crater::scene::Effect::Damage) {
        scene.effects.push(crater::scene::Effect::Damage);
    }
    let out_dir = out.unwrap_or_else(|| PathBuf::from("out").join(&scene.name).join("frames"));
    // Before any step: the frames' folder must be writable, and the scene must fit.
    let created = report::check_writable(&out_dir)?;
    if let Err(e) = super::common::check_output_space(&scene, dump, None, &out_dir) {
        report::remove_created(&created);
        return Err(e);
    }
    let result = render_into(&scene, opts, &out_dir, every_us, final_only, quiet, dump);
    if result.is_err() {
        report::remove_created(&created);
    }
    result
}

#[allow(clippy::too_many_arguments)]
fn render_into(
    scene: &crater::scene::Scene,
    opts: &crater::render::job::FrameOptions,
    out_dir: &Path,
    every_us: Option<f64>,
    final_only: bool,
    quiet: bool,
    dump: Option<crater::replicas::DumpSpec>,
) -> anyhow::Result<()> {
    let ctx = open_for(scene)?;
    let st = setup::build(scene).map_err(Error::Scene)?;
    // About 60 frames: over end_us if the scene has one, else over 30 ball transits.
    let span_us =
        scene.run.end_us.unwrap_or_else(|| 30.0 * scene.projectile.diameter_mm * 1e3 / scene.projectile.speed_m_s);
    let every = every_us.unwrap_or(span_us / 60.0);
    eprintln!("adapter: {}", ctx.adapter_name());
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { progress_bar(scene.run.end_us) };
    let result = crater::render::job::render_scene(ctx, scene, &st, opts, out_dir, every, final_only, dump, |p| {
        let s = &p.sample;
        if let Some(end) = p.end_us {
            bar.set_position((s.time_us / end * 1000.0).min(1000.0) as u64);
        }
        bar.set_message(format!("t = {:.2} µs  depth {:.2} mm (h/d {:.3})", s.time_us, s.depth_mm, s.h_over_d));
    });
    bar.finish_and_clear();
    let r = result?;
    print!("{}", report::summary_table(&r.run.summary));
    let wall = r.run.summary.wall_s;
    println!(
        "  frames              {} ({}x{}, {}), rendering {:.2} s of {:.2} s ({:.0}%), {:.1} ms per frame",
        r.frames.len(),
        opts.size[0],
        opts.size[1],
        if opts.samples > 1 { format!("{}x MSAA", opts.samples) } else { "no MSAA".to_string() },
        r.render_s,
        wall,
        100.0 * r.render_s / wall.max(1e-9),
        1e3 * r.render_s / (r.frames.len().max(1) as f64)
    );
    let mut written = r.frames.clone();
    written.extend(r.animation.iter().cloned());
    let owned: &[&str] = if dump.is_some() { &["dumps"] } else { &[] };
    for f in report::retire_stale(out_dir, &written, owned)? {
        println!("removed {} (an earlier render's, which this one does not write)", f.display());
    }
    if let (Some(first), Some(last)) = (r.frames.first(), r.frames.last()) {
        println!("wrote {} .. {}", first.display(), last.display());
    }
    if let Some(a) = r.animation {
        println!("wrote {}", a.display());
    }
    Ok(())
}
