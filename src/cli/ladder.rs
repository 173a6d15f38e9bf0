//! `crater ladder`: the master curve resolution by resolution (resumable); ladder.csv,
//! ladder.md and two figures.

use std::path::{Path, PathBuf};

use crater::campaign::{self, ladder};
use crater::report;

use super::common::{load_reference, open_for, parse_range};

/// Arguments of `crater ladder`.
#[derive(clap::Args)]
pub struct Args {
    /// Scene file (TOML): everything but the metal, speed, resolution and replicas.
    pub scene: PathBuf,
    /// Metal of ball and plate.
    #[arg(long, default_value = "copper")]
    pub metal: String,
    /// A resolution: N:B1,B2,...:R[:WxT] (requested ball particles, impact parameters,
    /// replicas per point, and optionally the plate in ball diameters). Repeat for each rung.
    /// Default: 100, 300 and 1000 at B = 3,5,10,15,25,40,60 with 8 replicas, 3000 at B =
    /// 5,15,40 with 4.
    #[arg(long = "rung", value_name = "N:B,...:R[:WxT]")]
    pub rungs: Vec<String>,
    /// Run each rung's highest B again on a plate this many times wider and thicker (the
    /// plate-size check); 0 turns it off.
    #[arg(long, default_value_t = 1.5)]
    pub plate_check: f64,
    /// The B of the one-point calibration κ_N (the reference's h/d there).
    #[arg(long, default_value_t = 15.0)]
    pub calibrate_b: f64,
    /// The B range of the fitted slope, LOW:HIGH.
    #[arg(long, default_value = "5:40", value_parser = parse_range)]
    pub slope_range: (f64, f64),
    /// The chord slope's two B, LOW:HIGH: every rung reports the slope between its points
    /// there, across any B between.
    #[arg(long, default_value = "15:40", value_parser = parse_range)]
    pub chord: (f64, f64),
    /// Reference curve CSV (default: the shipped stand-in).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Output folder (default: out/ladder-<scene name>). Each rung is a sweep in its own
    /// folder inside it; finished replicas are reused.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the plan and its estimated wall time; run nothing.
    #[arg(long)]
    pub dry_run: bool,
    /// Particle-steps per second for the dry run's estimate (default: the rate the store's
    /// finished replicas ran at; `crater bench` measures it).
    #[arg(long)]
    pub rate: Option<f64>,
    /// Analyse only the replicas already in the store (run nothing). A point whose replica set
    /// has not finished is read back over its first replicas that have, if at least two (its
    /// remark says how many of how many); a point with fewer is left out.
    #[arg(long)]
    pub report_only: bool,
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Checkpoint each run every this many µs of simulated time, so that a killed ladder
    /// resumes inside the run it was in.
    #[arg(long)]
    pub checkpoint_every_us: Option<f64>,
}

pub fn run(a: Args) -> anyhow::Result<()> {
    let rungs = if a.rungs.is_empty() {
        ladder::default_rungs()
    } else {
        a.rungs.iter().map(|r| ladder::parse_rung(r)).collect::<Result<Vec<_>, _>>()?
    };
    if !(a.plate_check == 0.0 || (a.plate_check > 1.0 && a.plate_check <= 4.0)) {
        return Err(super::common::usage(
            "plate-check",
            format!("`{}`: allowed 0 (off) or a factor in (1, 4]", a.plate_check),
        ));
    }
    if !(a.calibrate_b > 0.0 && a.calibrate_b.is_finite()) {
        return Err(super::common::usage("calibrate-b", format!("`{}`: allowed B > 0", a.calibrate_b)));
    }
    if let Some(r) = a.rate {
        if !(r > 0.0 && r.is_finite()) {
            return Err(super::common::usage("rate", format!("`{r}`: allowed a rate > 0 particle-steps/s")));
        }
    }
    let reference = load_reference(a.reference.as_deref())?;
    let scene = super::common::load_scene(&a.scene, &a.set)?;
    let out = a.out.clone().unwrap_or_else(|| PathBuf::from("out").join(format!("ladder-{}", scene.name)));
    let spec = ladder::LadderSpec {
        metal: a.metal.clone(),
        rungs,
        kappa: None,
        plate_check: (a.plate_check > 0.0).then_some(a.plate_check),
        calibrate_b: a.calibrate_b,
        slope_range: a.slope_range,
        chord: a.chord,
        out: out.clone(),
        checkpoint_every_us: super::common::checkpoint_interval(a.checkpoint_every_us)?,
    };
    let jobs = ladder::plan(&a.scene, &a.set, &spec)?;
    if a.dry_run {
        print!("{}", dry_run(&jobs, &a.scene, &spec, a.rate)?);
        return Ok(());
    }
    let created = report::check_writable(&out)?;
    let result = (|| -> anyhow::Result<()> {
        // With --report-only, only the points the store holds in full are read back, so a
        // planned check that never ran (and may not fit this adapter) is not refused.
        let jobs_run: Vec<ladder::Job> =
            if a.report_only { finished_only(&jobs, &a.scene, &spec)? } else { jobs.clone() };
        if jobs_run.is_empty() {
            return Err(super::common::usage(
                "report-only",
                format!("{} holds no point whose every replica has finished", out.display()),
            ));
        }
        // The largest scene must fit the machine and the adapter before anything runs.
        let big = jobs_run.iter().max_by_key(|j| j.particles_total).expect("plan has jobs");
        let big_scene =
            campaign::scene_with(&a.scene, &big.overrides, &spec.metal, big.speeds.first().copied(), spec.kappa)?;
        let ctx = open_for(&big_scene)?;
        let adapter = ctx.adapter_name();
        eprintln!("adapter: {adapter}");
        let start = std::time::Instant::now();
        let points = ladder::run_ladder(ctx, &a.scene, &spec, &jobs_run, |job, i, row| match row {
            None => eprint!(
                "[n={} {}×{} d] B = {} ... ",
                job.particles,
                ladder::num(job.plate[0]),
                ladder::num(job.plate[1]),
                job.b[i]
            ),
            Some(r) if r.reused => eprintln!("done earlier: h/d = {:.4}{}", r.summary.h_over_d, se(r)),
            Some(r) => eprintln!(
                "h/d = {:.4}{}, {}/{} settled, {:.1} s",
                r.summary.h_over_d,
                se(r),
                r.replicas().1,
                r.replicas().0,
                r.summary.wall_s
            ),
        })?;
        let wall = start.elapsed().as_secs_f64();
        let analyses: Vec<ladder::RungAnalysis> =
            (0..spec.rungs.len()).filter_map(|i| ladder::analyse_rung(&points, i, &spec, &reference)).collect();
        let mut md = ladder::markdown(&points, &analyses, &spec, &reference, &adapter);
        md += &format!("\nThis invocation: {wall:.0} s of wall time (replicas reused from the store cost nothing).\n");
        crater::files::write_atomic(&out.join("ladder.csv"), ladder::csv(&points).as_bytes())?;
        crater::files::write_atomic(&out.join("ladder.md"), md.as_bytes())?;
        let mut figs = ladder::write_figures(&out, &analyses, &spec, &reference)?;
        let command = std::env::args().collect::<Vec<_>>().join(" ");
        for r in &analyses {
            let set =
                jobs.iter().find(|j| j.rung == r.rung && !j.check).map(|j| j.overrides.clone()).unwrap_or_default();
            if let Some(cal) = ladder::calibration(r, &spec, &reference, &set, &adapter, &command, &today()) {
                let p = out.join(format!("calibration-{}.json", r.stem()));
                cal.write(&p)?;
                figs.push(p);
            }
        }
        print!("{md}");
        for f in [out.join("ladder.csv"), out.join("ladder.md")].iter().chain(&figs) {
            println!("wrote {}", f.display());
        }
        Ok(())
    })();
    if result.is_err() {
        report::remove_created(&created);
    }
    result
}

/// Today's date (UTC), YYYY-MM-DD.
fn today() -> String {
    let days =
        std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs() / 86_400).unwrap_or(0)
            as i64;
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn se(r: &campaign::SweepRow) -> String {
    r.stderr().map(|s| format!(" ± {s:.4}")).unwrap_or_default()
}

/// The jobs cut down to what the store holds: a point whose every replica has finished, or,
/// of a set not finished yet, its first replicas (at least two) that have, read back as a set
/// of that size (a replica's run does not depend on the set's size, see
/// `replicas::same_run`). A job whose points hold different counts splits into one per count.
fn finished_only(jobs: &[ladder::Job], path: &Path, spec: &ladder::LadderSpec) -> anyhow::Result<Vec<ladder::Job>> {
    let mut out = Vec::new();
    for j in jobs {
        // Replica count → the job cut to the points that hold it.
        let mut by_count: Vec<ladder::Job> = Vec::new();
        for (k, &b) in j.b.iter().enumerate() {
            let found = finished_replicas(j, k, path, spec)?;
            // The leading replicas 0, 1, ... that have finished.
            let n = found.iter().enumerate().take_while(|(i, f)| f.index == *i as u32).count() as u32;
            if !(n == j.replicas || n >= 2) {
                continue;
            }
            let part = match by_count.iter_mut().find(|p| p.replicas == n) {
                Some(p) => p,
                None => {
                    let mut p = j.clone();
                    p.b.clear();
                    p.speeds.clear();
                    if n != j.replicas {
                        // The plan's own `run.replicas` (its last, after the user's), set in
                        // place: the overrides' order is part of a run's key.
                        let at = p.overrides.iter().rposition(|o| o.starts_with("run.replicas="));
                        let at = at.expect("a planned job names its replica count");
                        p.replicas = n;
                        p.overrides[at] = format!("run.replicas={n}");
                    }
                    by_count.push(p);
                    by_count.last_mut().expect("just pushed")
                }
            };
            part.b.push(b);
            part.speeds.push(j.speeds[k]);
        }
        // A report runs nothing: a point whose cut-down set does not find every replica it
        // reads back is left out. (A full set was found under the plan's own key above.)
        for mut p in by_count {
            if p.replicas == j.replicas {
                out.push(p);
                continue;
            }
            let (b, speeds) = (std::mem::take(&mut p.b), std::mem::take(&mut p.speeds));
            for (bk, vk) in b.into_iter().zip(speeds) {
                let one = ladder::Job { b: vec![bk], speeds: vec![vk], ..p.clone() };
                if finished_replicas(&one, 0, path, spec)?.len() as u32 == p.replicas {
                    p.b.push(bk);
                    p.speeds.push(vk);
                }
            }
            if !p.b.is_empty() {
                out.push(p);
            }
        }
    }
    Ok(out)
}

/// A replica the store holds finished.
struct Finished {
    index: u32,
    steps: f64,
    rate: f64,
}

/// The store's finished replicas of point `k` of a job, index ascending.
fn finished_replicas(
    j: &ladder::Job,
    k: usize,
    path: &Path,
    spec: &ladder::LadderSpec,
) -> anyhow::Result<Vec<Finished>> {
    let dir = j.dir.join("runs").join(campaign::sweep::run_name(&spec.metal, j.speeds[k]));
    let inputs = campaign::sweep::point_inputs(path, &j.overrides, &spec.metal, j.speeds[k], spec.kappa)?;
    let scene = campaign::scene_with(path, &j.overrides, &spec.metal, Some(j.speeds[k]), spec.kappa)?;
    // The refusal a replica's build would give, once; the key needs only the impact point.
    crater::sim::setup::estimate(&scene).check_host(&scene).map_err(crater::Error::Scene)?;
    let mut out = Vec::new();
    for r in 0..j.replicas {
        let offset = crater::sim::setup::impact_offset(&scene, r);
        // A point of one replica is one run, keyed by the point's inputs alone (as the sweep
        // stores it); a replica of several is keyed by its index and impact point too.
        let (key, rdir) = if j.replicas > 1 {
            (crater::replicas::replica_key(&inputs, r, j.replicas, offset), crater::replicas::replica_dir(&dir, r))
        } else {
            (inputs.clone(), dir.clone())
        };
        if let Some((s, _)) = crater::replicas::load_finished(&rdir, &key) {
            out.push(Finished { index: r, steps: s.steps as f64, rate: s.particle_steps_per_s });
        }
    }
    Ok(out)
}

/// The plan, what the store already holds, and the estimated wall time of the rest.
fn dry_run(jobs: &[ladder::Job], scene: &Path, spec: &ladder::LadderSpec, rate: Option<f64>) -> anyhow::Result<String> {
    let mut s = format!("ladder: {} at the scene's κ, into {}\n", spec.metal, spec.out.display());
    s += "| job | particles (ball) | B | speed m/s | replicas | in the store | est. steps/replica | est. s/replica | est. s to run |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|\n";
    // Measured steps per replica (per job, and per ball-particle count) and rates (per total
    // particle count) from the store: the plan's own finished replicas or, where those are
    // none, every replica the store holds (another rung's, another plate's, whatever its
    // inputs).
    let mut total = 0.0;
    let mut unknown = 0;
    let mut measured: Vec<Measured> = Vec::new();
    let mut done: Vec<Vec<Vec<Finished>>> = Vec::new();
    for j in jobs {
        let mut per = Vec::new();
        for k in 0..j.b.len() {
            let f = finished_replicas(j, k, scene, spec)?;
            for r in &f {
                measured.push(Measured {
                    ball: j.ball_particles,
                    total: j.particles_total,
                    steps: r.steps,
                    rate: r.rate,
                });
            }
            per.push(f);
        }
        done.push(per);
    }
    if measured.is_empty() {
        measured = store_replicas(&spec.out);
    }
    let rate_of = |n: usize| -> Option<f64> {
        rate.or_else(|| {
            let near = measured.iter().min_by(|a, b| ln_ratio(a.total, n).total_cmp(&ln_ratio(b.total, n)))?;
            let same: Vec<f64> = measured.iter().filter(|m| m.total == near.total).map(|m| m.rate).collect();
            Some(same.iter().sum::<f64>() / same.len() as f64)
        })
    };
    // The job's own folder in the store, for a point of it that has not run.
    let folder_steps = |j: &ladder::Job| -> Option<f64> {
        let same: Vec<f64> = store_replicas(&j.dir).iter().map(|m| m.steps).collect();
        (!same.is_empty()).then(|| same.iter().sum::<f64>() / same.len() as f64)
    };
    for (ji, j) in jobs.iter().enumerate() {
        // The job's folder is read once, for all its points.
        let folder = folder_steps(j);
        for (k, &b) in j.b.iter().enumerate() {
            let have = &done[ji][k];
            // Steps: this point's finished replicas, else this job's, else those in its
            // folder at other B, else the nearest resolution's scaled by the step's N^(-1/3).
            let steps = if !have.is_empty() {
                Some(have.iter().map(|r| r.steps).sum::<f64>() / have.len() as f64)
            } else {
                let job: Vec<f64> = done[ji].iter().flatten().map(|r| r.steps).collect();
                if !job.is_empty() {
                    Some(job.iter().sum::<f64>() / job.len() as f64)
                } else if folder.is_some() {
                    folder
                } else {
                    let n = j.ball_particles;
                    measured.iter().min_by(|a, c| ln_ratio(a.ball, n).total_cmp(&ln_ratio(c.ball, n))).map(|m| {
                        let same: Vec<f64> = measured.iter().filter(|x| x.ball == m.ball).map(|x| x.steps).collect();
                        same.iter().sum::<f64>() / same.len() as f64 * (n as f64 / m.ball as f64).cbrt()
                    })
                }
            };
            let per = match (steps, rate_of(j.particles_total)) {
                (Some(st), Some(r)) => Some(st * j.particles_total as f64 / r),
                _ => None,
            };
            let left = j.replicas as usize - have.len().min(j.replicas as usize);
            let cost = per.map(|p| p * left as f64);
            match cost {
                Some(c) => total += c,
                None if left > 0 => unknown += 1,
                None => {}
            }
            s += &format!(
                "| {} | {} ({}) | {b} | {:.1} | {} | {} | {} | {} | {} |\n",
                j.dir.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default(),
                j.particles_total,
                j.ball_particles,
                j.speeds[k],
                j.replicas,
                have.len(),
                steps.map(|v| format!("{v:.0}")).unwrap_or_else(|| "?".into()),
                per.map(|v| format!("{v:.0}")).unwrap_or_else(|| "?".into()),
                cost.map(|v| format!("{v:.0}")).unwrap_or_else(|| "?".into()),
            );
        }
    }
    s += &format!("estimated wall time of what is left: {:.0} s ({:.1} h)", total, total / 3600.0);
    if unknown > 0 {
        s += &format!(
            ", plus {unknown} points with no estimate (nothing measured yet: pass --rate from `crater bench`, and a first finished point gives the steps)"
        );
    }
    s += "\n";
    Ok(s)
}

/// A finished replica's size and cost, for the dry run's estimate.
struct Measured {
    ball: usize,
    total: usize,
    steps: f64,
    rate: f64,
}

fn ln_ratio(a: usize, b: usize) -> f64 {
    (a.max(1) as f64 / b.max(1) as f64).ln().abs()
}

/// Every finished replica under `dir` (a ladder's store or one of its folders):
/// `**/runs/*/replicas/*/summary.json`, and `**/runs/*/summary.json` of a point of one run, at
/// most five folders down, whatever its inputs. A
/// file that does not parse is skipped: this is an estimate, not a result.
fn store_replicas(dir: &Path) -> Vec<Measured> {
    fn walk(dir: &Path, depth: usize, out: &mut Vec<Measured>) {
        let Ok(entries) = std::fs::read_dir(dir) else { return };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                if depth < 5 {
                    walk(&p, depth + 1, out);
                }
            } else if p.file_name().is_some_and(|f| f == "summary.json") {
                // A replica's (`replicas/NN/`), or a point of one run (`runs/<point>/`); a
                // replica set's own summary there sums its replicas, which count already.
                let grand = p.parent().and_then(|q| q.parent()).and_then(|q| q.file_name());
                let set = grand.is_some_and(|f| f == "runs");
                if grand.is_some_and(|f| f == "replicas") || set {
                    if let Some(m) = measured_from(&p, set) {
                        out.push(m);
                    }
                }
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, 0, &mut out);
    out
}

fn measured_from(path: &Path, one_run_only: bool) -> Option<Measured> {
    // A replica's summary is a few kB; anything far larger is not one.
    if std::fs::metadata(path).ok()?.len() > 1 << 20 {
        return None;
    }
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    if one_run_only && v.get("replicas").is_some_and(|r| !r.is_null()) {
        return None;
    }
    let ball = v.get("ball_particles")?.as_u64()? as usize;
    let plate = v.get("plate_particles")?.as_u64()? as usize;
    let steps = v.get("steps")?.as_f64()?;
    let rate = v.get("particle_steps_per_s")?.as_f64()?;
    (steps > 0.0 && rate > 0.0).then_some(Measured { ball, total: ball + plate, steps, rate })
}
