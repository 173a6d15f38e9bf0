//! `crater run`: a scene (or its replicas) to its end; summary.json, depth.csv and figures.

use std::path::{Path, PathBuf};

use anyhow::Context;
use crater::gpu::GpuContext;
use crater::scene::Scene;
use crater::sim::plan::Plan;
use crater::sim::setup;
use crater::{report, Error};
use std::sync::Arc;

use super::common::{
    check_adapter, check_host, check_output_space, load_scene, open_for, progress_bar, usage, with_calibration,
};

/// Arguments of `crater run`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML); not with --resume, whose checkpoint holds the scene.
    #[arg(required_unless_present = "resume", conflicts_with = "resume")]
    pub scene: Option<PathBuf>,
    /// Output folder (default: the scene's output.dir, else out/<scene name>).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Override a scene key: --set projectile.speed_m_s=1500 (value parsed as TOML).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Use the kappa of this calibration file (written by `crater calibrate`); --set
    /// model.kappa still overrides it.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Print the passes and buffers the run would create, then exit.
    #[arg(long)]
    pub dry_run: bool,
    /// With run.replicas > 1: run every replica again instead of reusing the finished
    /// ones in OUT/replicas/ that were made from the same inputs.
    #[arg(long)]
    pub fresh: bool,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
    #[command(flatten)]
    pub dump: super::common::DumpArgs,
    /// Write the run's whole state to OUT/checkpoint.bin (atomically) at the first sample past
    /// every this many µs of simulated time; `--resume OUT` continues from the last one. A
    /// single run only (run.replicas = 1; replica sets resume per finished replica).
    #[arg(long)]
    pub checkpoint_every_us: Option<f64>,
    /// Continue the run whose checkpoint is in this folder, and write its outputs there.
    #[arg(long, value_name = "DIR", conflicts_with_all = ["set", "calibration", "out", "dry_run", "fresh"])]
    pub resume: Option<PathBuf>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let set = with_calibration(a.calibration.as_deref(), &a.set)?;
    let dump = a.dump.spec()?;
    let every = super::common::checkpoint_interval(a.checkpoint_every_us)?;
    if every.is_some() && dump.is_some() {
        return Err(usage("checkpoint-every-us", "cannot be combined with --dump-every-us".into()));
    }
    if let Some(dir) = &a.resume {
        return resume(dir, every, a.quiet);
    }
    let path = a.scene.expect("clap requires a scene without --resume");
    cmd_run(&path, a.out, &set, a.dry_run, a.fresh, a.quiet, dump, every)
}

/// `--resume DIR`: the checkpoint's scene, continued from its state (at its interval unless
/// `--checkpoint-every-us` gives another).
fn resume(dir: &Path, every_us: Option<f64>, quiet: bool) -> anyhow::Result<()> {
    let ck = crater::checkpoint::read(&crater::checkpoint::path_in(dir))?;
    let src = ck.source;
    let scene = crater::scene::Scene::from_toml_str(&src.text, &src.origin, &src.overrides).map_err(Error::Scene)?;
    eprintln!(
        "resuming {} from {} at step {} ({:.2} µs)",
        scene.name,
        crater::checkpoint::path_in(dir).display(),
        ck.sim.steps,
        ck.run.samples.last().map(|s| s.time_us).unwrap_or(0.0)
    );
    let _claim = report::check_writable(dir)?;
    let ctx = open_for(&scene)?;
    run_and_write(ctx, &scene, dir, &src, false, quiet, None, Some(every_us.unwrap_or(ck.every_us)))
}

#[allow(clippy::too_many_arguments)]
fn cmd_run(
    path: &Path,
    out: Option<PathBuf>,
    set: &[String],
    dry_run: bool,
    fresh: bool,
    quiet: bool,
    dump: Option<crater::replicas::DumpSpec>,
    checkpoint_every_us: Option<f64>,
) -> anyhow::Result<()> {
    let scene = load_scene(path, set)?;
    if checkpoint_every_us.is_some() && scene.run.replicas > 1 {
        return Err(usage(
            "checkpoint-every-us",
            format!(
                "checkpoints a single run, but run.replicas = {} (a replica set resumes per finished replica)",
                scene.run.replicas
            ),
        ));
    }
    if dry_run {
        // Counted first, built only once it is known to fit.
        check_host(&scene)?;
        match GpuContext::new() {
            Ok(ctx) => check_adapter(&scene, &ctx)?,
            Err(e) => eprintln!("warning: the scene was checked against this machine's memory only: {e}"),
        }
        let st = setup::build(&scene).map_err(Error::Scene)?;
        let plan = Plan::new(&st.system);
        println!(
            "scene {}: {} particles ({} ball, {} plate), grid {}x{}x{} cells{}",
            scene.name,
            st.system.n(),
            st.info.ball_particles,
            st.info.plate_particles,
            st.system.grid.dims[0],
            st.system.grid.dims[1],
            st.system.grid.dims[2],
            if scene.run.replicas > 1 {
                format!(", {} replicas run one after another", scene.run.replicas)
            } else {
                String::new()
            }
        );
        if let Some(m) = st.system.ball_material {
            println!(
                "ball {} into plate {} (the units): a ball particle has mass {:.4} m and bond energy {:.4} E, ball-plate bonds {:.4} E ({} mixing)",
                scene.projectile.metal.name,
                scene.target.metal.name,
                m.mass,
                m.energy,
                m.cross_energy,
                scene.model.mixing_rule().name()
            );
        }
        print!("{}", plan.describe());
        return Ok(());
    }
    let out_dir = out.or_else(|| scene.output.dir.clone()).unwrap_or_else(|| PathBuf::from("out").join(&scene.name));
    // Before any step: a run must not be lost at the end to a folder it cannot write, nor
    // start one that cannot fit.
    let text = crater::files::read_text(path, "scene file", crater::files::SCENE_MAX_BYTES)?;
    let created = report::check_writable(&out_dir)?;
    if let Err(e) = check_output_space(&scene, dump, checkpoint_every_us, &out_dir) {
        report::remove_created(&created);
        return Err(e);
    }
    let source = crater::checkpoint::Source { text, origin: path.display().to_string(), overrides: set.to_vec() };
    let result = open_for(&scene)
        .and_then(|ctx| run_and_write(ctx, &scene, &out_dir, &source, fresh, quiet, dump, checkpoint_every_us));
    if result.is_err() {
        report::remove_created(&created);
    }
    result
}

/// Runs the scene (its replicas, with dumps or checkpoints as asked) and writes the outputs;
/// `source` is the scene's text and overrides, which key the reuse of finished replicas and
/// of checkpoints.
#[allow(clippy::too_many_arguments)]
fn run_and_write(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    out_dir: &Path,
    source: &crater::checkpoint::Source,
    fresh: bool,
    quiet: bool,
    dump: Option<crater::replicas::DumpSpec>,
    checkpoint_every_us: Option<f64>,
) -> anyhow::Result<()> {
    let n = scene.run.replicas;
    if fresh && n > 1 {
        let dir = out_dir.join("replicas");
        if dir.exists() {
            std::fs::remove_dir_all(&dir).map_err(|source| Error::Write { path: dir.clone(), source })?;
        }
    }
    eprintln!("adapter: {}", ctx.adapter_name());
    let inputs = format!(
        "# the inputs of this replica; a rerun reuses it only if they match\n{}\n# overrides\n{}\n",
        source.text,
        source.overrides.join("\n")
    );
    let opts = crater::replicas::RunOptions { dump, checkpoint_every_us, source: Some(source) };
    let mut bar = None;
    let set_result = crater::replicas::run_replicas_with(ctx, scene, Some(out_dir), &inputs, opts, |ev| match ev {
        crater::replicas::Event::Start { index, total } => {
            let b = if quiet { indicatif::ProgressBar::hidden() } else { progress_bar(scene.run.end_us) };
            if total > 1 {
                b.set_prefix(format!("replica {index} of {total}"));
            }
            bar = Some(b);
        }
        crater::replicas::Event::Sample { progress: p, .. } => {
            let s = &p.sample;
            if let Some(b) = &bar {
                if let Some(end) = p.end_us {
                    b.set_position((s.time_us / end * 1000.0).min(1000.0) as u64);
                }
                b.set_message(format!(
                    "t = {:.2} µs  {:.0} steps/s  depth {:.2} mm (h/d {:.3}), front {:.2} mm",
                    s.time_us, p.steps_per_s, s.depth_mm, s.h_over_d, s.front_mm
                ));
            }
        }
        crater::replicas::Event::Done { run, total } => {
            if let Some(b) = bar.take() {
                b.finish_and_clear();
            }
            if total > 1 {
                eprintln!("{}", replica_line(run, total));
            }
        }
    });
    if let Some(b) = bar.take() {
        b.finish_and_clear();
    }
    let set_result = set_result?;
    for w in set_result.summary.warnings.iter().skip(scene.warnings.len()) {
        eprintln!("warning: {w}");
    }
    print!("{}", report::summary_table(&set_result.summary));
    if n > 1 {
        let r = set_result.stats();
        println!(
            "h/d = {:.4} ± {:.4} (mean ± standard error over {n} replicas), front/d = {:.4} ± {:.4}; {} of {n} settled",
            r.h_over_d_mean,
            r.h_over_d_stderr.unwrap_or(0.0),
            r.front_over_d_mean,
            r.front_over_d_stderr.unwrap_or(0.0),
            r.replicas_settled
        );
    }
    write_outputs(out_dir, &set_result, n, dump.is_some())
}

/// One finished replica's line on stderr.
fn replica_line(run: &crater::replicas::ReplicaRun, total: u32) -> String {
    let r = &run.summary;
    format!(
        "replica {:2} of {total}: h/d = {:.4}, front/d = {:.4}, deepest {:.4} at {:.1} µs, {}{} ({} steps, {:.1} s), offset ({:.3}, {:.3}) a",
        run.index,
        r.h_over_d,
        r.front_over_d,
        r.max_h_over_d,
        r.max_depth_us,
        if r.settled { "settled" } else { "NOT settled" },
        if run.reused { ", done earlier" } else { "" },
        r.steps,
        r.wall_s,
        r.impact_offset_a[0],
        r.impact_offset_a[1]
    )
}

/// Writes a finished run's (or replica set's) files into `out_dir`, retires an earlier run's
/// that this one does not write, and lists them.
fn write_outputs(
    out_dir: &Path,
    set_result: &crater::replicas::ReplicaSet,
    n: u32,
    dumped: bool,
) -> anyhow::Result<()> {
    let files = report::write_replica_set(out_dir, set_result).with_context(|| "writing the results")?;
    let mut owned = Vec::new();
    if n > 1 {
        owned.push("replicas");
    } else if dumped {
        owned.push("dumps");
    }
    for f in report::retire_stale(out_dir, &files, &owned)? {
        println!("removed {} (an earlier run's, which this one does not write)", f.display());
    }
    for f in files {
        println!("wrote {}", f.display());
    }
    if n > 1 {
        println!("wrote {} (each replica's own files)", out_dir.join("replicas").display());
    }
    if dumped {
        let d = if n > 1 { out_dir.join("replicas/NN/dumps") } else { out_dir.join("dumps") };
        println!("wrote the dumps to {}", d.display());
    }
    Ok(())
}
