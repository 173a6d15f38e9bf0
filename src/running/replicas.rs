//! Replicas: a scene run `run.replicas` times, each replica differing only in the lateral
//! impact point within one lattice cell (`sim::setup::impact_offset`, drawn from `run.seed`),
//! and the statistics over them: mean, standard deviation and standard error of the final
//! h/d and front/d, and the mean depth curve with its band over time.
//!
//! Replicas run one after another on the one device. With a folder, each finished replica is
//! written at once to `replicas/NN/` (summary.json, depth.csv, inputs.txt) and a later call
//! with the same inputs reuses it, so an interrupted set resumes, and a set grown to more
//! replicas runs only the new ones ([`same_run`], which also looks through overrides that a
//! later one replaces). This module writes only replica folders; the set's own files are
//! written by `report::write_replica_set`.

use std::path::Path;
use std::sync::Arc;

use crate::error::Result;
use crate::gpu::GpuContext;
use crate::run::{DepthSample, Progress, RunOutcome, Summary};
use crate::scene::Scene;
use crate::sim::setup;
pub use crate::statistics::{band, combine, replica_dir, BandRow, Moments, ReplicaRun, ReplicaSet};

/// What the set reports while it runs.
pub enum Event<'a> {
    /// Replica `index` of `total` starts (or is looked up).
    Start { index: u32, total: u32 },
    /// A sample of the running replica.
    Sample { index: u32, progress: &'a Progress },
    /// Replica `index` is done (run now or reused).
    Done { run: &'a ReplicaRun, total: u32 },
}

/// The inputs replica `k` of `n` is keyed by: the set's inputs, its index and impact point
/// (`setup::impact_offset`, which needs no lattice).
pub fn replica_key(inputs: &str, k: u32, n: u32, impact_offset: [f64; 2]) -> String {
    format!("{inputs}# replica {k} of {n}, impact offset {impact_offset:?} a\n")
}

/// Whether a run stored under key `stored` (its inputs.txt) is the run that `wanted` asks for:
/// the keys are equal, or equal once two differences that change nothing are looked through.
///
/// - **The set's size.** Replica keys ([`replica_key`]) that differ only in the trailer's
///   `of <n>` and the override line `run.replicas=<n>`. A replica's run depends on the set's
///   inputs, its index and its impact point, which `setup::impact_offset` draws from the seed
///   and the index alone, never on how many replicas the set holds; so a set grown from 4
///   replicas to 8 reuses its first 4 and runs 4. A set size written into the scene file itself
///   is part of the scene's text and is not looked through.
/// - **Overrides that a later one replaces.** Overrides apply in order and a later one of the
///   same key wins (`scene::overrides::apply`), so `w=6, t=3.75, w=9, t=5.625` is the run of
///   `w=9, t=5.625`: the ladder's plate-size check of a rung on a plate of its own appends the
///   bigger plate to the rung's, and names the same run as a rung on the bigger plate. An
///   override is dropped only where a later one has its key and no override sets a table
///   around or inside it (whose order would matter).
pub fn same_run(stored: &str, wanted: &str) -> bool {
    stored == wanted || canonical(stored) == canonical(wanted)
}

/// A run's key with what [`same_run`] looks through taken out.
fn canonical(key: &str) -> String {
    let body = key.strip_suffix('\n').unwrap_or(key);
    let (head, trailer) = match body.rsplit_once('\n').and_then(|(h, t)| replica_trailer(t).map(|r| (h, r))) {
        Some((h, r)) => (h, Some(r)),
        None => (body, None),
    };
    let lines: Vec<&str> = head.lines().collect();
    // The overrides: the lines after the last `# overrides` line (the inputs' own layout,
    // `campaign::sweep::point_inputs`).
    let start = lines.iter().rposition(|l| *l == "# overrides").map_or(lines.len(), |i| i + 1);
    let (text, overrides) = lines.split_at(start);
    let keys: Vec<&str> = overrides.iter().map(|l| l.split_once('=').map_or(*l, |(k, _)| k.trim())).collect();
    let nested = |a: &str, b: &str| a.strip_prefix(b).is_some_and(|r| r.starts_with('.'));
    let mut out = String::with_capacity(key.len());
    for line in text {
        out.push_str(line);
        out.push('\n');
    }
    let set_line = trailer.map(|(_, n, _)| format!("run.replicas={n}"));
    for (i, line) in overrides.iter().enumerate() {
        let k = keys[i];
        let replaced = keys[i + 1..].contains(&k) && !keys.iter().any(|o| nested(o, k) || nested(k, o));
        if replaced {
            continue;
        }
        out.push_str(if Some(*line) == set_line.as_deref() { "run.replicas=<set size>" } else { line });
        out.push('\n');
    }
    if let Some((k, _, offset)) = trailer {
        out.push_str(&format!("# replica {k} of <set size>, impact offset {offset}\n"));
    }
    out
}

/// The parts of a replica key's last line, `# replica <k> of <n>, impact offset <offset>`, for
/// a set of more than one.
fn replica_trailer(line: &str) -> Option<(u32, u32, &str)> {
    let (k, rest) = line.strip_prefix("# replica ")?.split_once(" of ")?;
    let (n, offset) = rest.split_once(", impact offset ")?;
    let (k, n) = (k.parse::<u32>().ok()?, n.parse::<u32>().ok()?);
    (n > 1).then_some((k, n, offset))
}

/// Runs the scene's `run.replicas` replicas (reusing finished ones from `dir` whose inputs.txt
/// names the same run, [`same_run`]) and forms their statistics. With one replica and
/// no folder this is `run::run` with statistics added.
pub fn run_replicas(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    dir: Option<&Path>,
    inputs: &str,
    on_event: impl FnMut(Event<'_>),
) -> Result<ReplicaSet> {
    run_replicas_with(ctx, scene, dir, inputs, RunOptions::default(), on_event)
}

/// How the runs of a set are written besides their results.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions<'a> {
    /// Trajectory dumps into each run's `dumps/`.
    pub dump: Option<DumpSpec>,
    /// Checkpoints into each run's folder every this many µs of simulated time; a run whose
    /// folder holds a checkpoint of the same inputs resumes from it.
    pub checkpoint_every_us: Option<f64>,
    /// The scene's source, kept in the checkpoints (what `crater run --resume` reloads).
    pub source: Option<&'a crate::checkpoint::Source>,
}

/// Runs one replica in `dir` with checkpoints every `every_us` µs (`checkpoint.bin`, keyed by
/// `key`, holding `source`), resuming from a checkpoint there that has the same key, and
/// removing it when the run is done. The outcome is bitwise that of an uninterrupted run.
#[allow(clippy::too_many_arguments)]
pub fn run_resumable(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    st: &crate::sim::setup::Setup,
    dir: &Path,
    key: &str,
    every_us: f64,
    source: Option<&crate::checkpoint::Source>,
    on_progress: impl FnMut(&Progress),
) -> Result<RunOutcome> {
    let ck_path = crate::checkpoint::path_in(dir);
    let resume = crate::checkpoint::read(&ck_path).ok().filter(|c| same_run(&c.key, key)).map(|c| (c.run, c.sim));
    let source = source.cloned().unwrap_or_default();
    let mut save = |host: &crate::run::RunState, device: &crate::sim::SimState| -> Result<()> {
        if !crate::checkpoint::write(&ck_path, key, &source, every_us, host, device)? {
            eprintln!("warning: no checkpoint at step {}: the state holds a non-finite value", device.steps);
        }
        Ok(())
    };
    let ck = crate::run::Checkpointing { every_us: Some(every_us), resume, save: &mut save };
    let out = crate::run::run_checkpointed(ctx, scene, st, on_progress, ck)?;
    if ck_path.exists() {
        std::fs::remove_file(&ck_path)
            .map_err(|source| crate::error::Error::Write { path: ck_path.clone(), source })?;
    }
    Ok(out)
}

/// What `--dump-every-us` asks for: frames every `every_us` into each run's `dumps/`.
#[derive(Debug, Clone, Copy)]
pub struct DumpSpec {
    pub every_us: f64,
    pub format: crate::interop::dump::DumpFormat,
    pub units: crate::interop::dump::DumpUnits,
}

/// [`run_replicas`] with options: trajectory dumps (each replica that runs, not one reused,
/// writes its frames to its folder's `dumps/`, the set's folder for a single run) or
/// checkpoints in each replica's folder.
pub fn run_replicas_with(
    ctx: Arc<GpuContext>,
    scene: &Scene,
    dir: Option<&Path>,
    inputs: &str,
    opts: RunOptions,
    mut on_event: impl FnMut(Event<'_>),
) -> Result<ReplicaSet> {
    let dump = opts.dump;
    let n = scene.run.replicas.max(1);
    // The first replica is built before any run, so a scene that cannot be set up fails at
    // once; the others differ only in the lattice's offset and are built as they come (a
    // paper-scale set would otherwise hold every replica's particles at once).
    let mut first = Some(setup::build_replica(scene, 0)?);
    let mut runs = Vec::with_capacity(n as usize);
    for k in 0..n {
        let st = match first.take() {
            Some(st) => st,
            None => setup::build_replica(scene, k)?,
        };
        on_event(Event::Start { index: k, total: n });
        let rdir = dir.map(|d| if n > 1 { replica_dir(d, k) } else { d.to_path_buf() });
        let key = replica_key(inputs, k, n, st.info.impact_offset);
        let cached = match (&rdir, n > 1) {
            (Some(d), true) => load_finished(d, &key),
            _ => None,
        };
        let run = match cached {
            Some((summary, samples)) => ReplicaRun { index: k, summary, samples, outcome: None, reused: true },
            None => {
                let progress = |p: &Progress| on_event(Event::Sample { index: k, progress: p });
                let out = match (dump, &rdir) {
                    (Some(spec), Some(d)) => {
                        let mut dumper = crate::interop::dump::Dumper::new(
                            &d.join("dumps"),
                            spec.every_us,
                            spec.format,
                            spec.units,
                            &st,
                        );
                        let mut watch = |sim: &crate::sim::Simulation, t_us: f64, _: &DepthSample, last: bool| {
                            dumper.watch(sim, t_us, last)
                        };
                        let every_steps = (st.system.sample_every as u64 / crate::run::WATCHES_PER_SAMPLE).max(1);
                        let watcher = crate::run::Watcher { every_steps, watch: &mut watch };
                        let out = crate::run::run_observed(ctx.clone(), scene, &st, progress, Some(watcher))?;
                        dumper.finish()?;
                        out
                    }
                    (None, Some(d)) if opts.checkpoint_every_us.is_some() => {
                        let every = opts.checkpoint_every_us.unwrap_or(f64::INFINITY);
                        run_resumable(ctx.clone(), scene, &st, d, &key, every, opts.source, progress)?
                    }
                    _ => crate::run::run(ctx.clone(), scene, &st, progress)?,
                };
                if let (Some(d), true) = (&rdir, n > 1) {
                    crate::report::forget_inputs(d)?;
                    crate::report::write_run(d, &out)?;
                    crate::files::write_atomic(&d.join("inputs.txt"), key.as_bytes())?;
                }
                ReplicaRun {
                    index: k,
                    summary: out.summary.clone(),
                    samples: out.samples.clone(),
                    outcome: Some(out),
                    reused: false,
                }
            }
        };
        on_event(Event::Done { run: &run, total: n });
        runs.push(run);
    }
    let seed = scene.run.seed.unwrap_or(crate::scene::schema::DEFAULT_SEED);
    Ok(combine(runs, seed, &scene.warnings))
}

/// A finished run in `dir` made from `inputs` (or from inputs that name the same run,
/// [`same_run`]): its summary and depth.csv.
pub fn load_finished(dir: &Path, inputs: &str) -> Option<(Summary, Vec<DepthSample>)> {
    let same = std::fs::read_to_string(dir.join("inputs.txt")).map(|t| same_run(&t, inputs)).unwrap_or(false);
    if !same {
        return None;
    }
    let summary = serde_json::from_str::<Summary>(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()?;
    let samples = crate::report::read_depth_csv(&std::fs::read_to_string(dir.join("depth.csv")).ok()?)?;
    Some((summary, samples))
}
