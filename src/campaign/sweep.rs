//! The metal × speed campaign: every combination is an independent run of the scene (or a set
//! of `run.replicas` replicas), written to its own folder (`runs/<metal>-<speed>/`, or
//! `runs/<metal>-into-<target>-<speed>/` with a target metal:
//! summary.json, depth.csv, inputs.txt, and with replicas depth_band.csv and
//! `replicas/NN/`). A run (or replica) whose folder holds a summary made from the same inputs
//! (scene text and overrides) is not redone, so an interrupted sweep resumes where it stopped.
//! Then `sweep.csv`, `sweep.md` and the figures (see `figures`). The analysis uses only points
//! whose every replica settled with a crater floor inside the plate, and judges deviations and
//! the collapse of metals against the replicas' standard errors.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::{bad_option, scene_into, ReferenceCurve};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::run::Summary;
use crate::sim::setup;

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepSpec {
    /// The balls' metals.
    pub metals: Vec<String>,
    /// The plate's metal for every run (`None`: each ball's own metal).
    pub target_metal: Option<String>,
    pub speeds: Vec<f64>,
    /// kappa for every run (from a calibration file), or `None` for the scene's.
    pub kappa: Option<f64>,
    /// The output folder.
    pub out: PathBuf,
    /// Checkpoints inside each run every this many µs (a killed sweep resumes from the last
    /// checkpoint of the run it was in).
    pub checkpoint_every_us: Option<f64>,
}

/// One finished run of the sweep.
#[derive(Debug, Clone)]
pub struct SweepRow {
    pub metal: String,
    pub speed_m_s: f64,
    pub b: f64,
    pub hardness_pa: f64,
    pub density: f64,
    /// Plate thickness, mm: a floor deeper than this means none was found (see `floor_found`).
    pub thickness_mm: f64,
    pub summary: Summary,
    /// (time µs, crater floor depth mm, projectile-front depth mm) per sample (the replicas'
    /// mean).
    pub depth: Vec<(f64, f64, f64)>,
    /// The replicas' standard deviation of the floor depth, mm, at each time of `depth`
    /// (empty for one replica).
    pub depth_std: Vec<f64>,
    /// Whether this run was loaded from an earlier sweep rather than run now.
    pub reused: bool,
}

impl SweepRow {
    /// The final h/d of each replica (one value without replicas).
    pub fn replica_h_over_d(&self) -> Vec<f64> {
        match &self.summary.replicas {
            Some(r) => r.replica_h_over_d.clone(),
            None => vec![self.summary.h_over_d],
        }
    }

    /// The standard error of the mean h/d over the replicas (None for one run).
    pub fn stderr(&self) -> Option<f64> {
        self.summary.replicas.as_ref().and_then(|r| r.h_over_d_stderr)
    }

    /// Replicas (1 without) and how many of them settled.
    pub fn replicas(&self) -> (u32, u32) {
        match &self.summary.replicas {
            Some(r) => (r.replicas, r.replicas_settled),
            None => (1, self.summary.settled as u32),
        }
    }

    /// A crater with a floor inside the plate in every replica. h/d = 0 is no crater (the ball
    /// stayed on the surface); a floor at or below the plate's thickness means the probe found
    /// no filled material under the crater down to the plate's bottom (the column became
    /// under-dense, e.g. a hot, expanded or perforated plate), so the depth is not a crater
    /// depth.
    pub fn floor_found(&self) -> bool {
        let d = self.summary.ball_diameter_mm;
        self.replica_h_over_d().iter().all(|&h| h > 0.0 && h * d < self.thickness_mm)
    }

    /// Whether the analysis uses this point: every replica settled, with a crater floor.
    pub fn usable(&self) -> bool {
        self.floor_found() && self.summary.settled
    }

    /// "" for a settled crater with a floor, else what went wrong.
    pub fn remark(&self) -> String {
        let h = self.replica_h_over_d();
        let (n, settled) = self.replicas();
        let mut parts = Vec::new();
        if h.iter().all(|&x| x <= 0.0) {
            parts.push("no crater".to_string());
        } else if h.iter().any(|&x| x <= 0.0) {
            parts.push("no crater in some replicas".to_string());
        }
        if h.iter().any(|&x| x > 0.0)
            && !self.floor_found()
            && h.iter().any(|&x| x * self.summary.ball_diameter_mm >= self.thickness_mm)
        {
            parts.push("no floor found".to_string());
        }
        if settled < n {
            parts.push(if n > 1 { format!("not settled ({settled} of {n})") } else { "not settled".to_string() });
        }
        parts.join("; ")
    }
}

/// Parses `START:STOP:STEP` (inclusive) or a comma-separated list of speeds, m/s.
pub fn parse_speeds(s: &str) -> Result<Vec<f64>> {
    let bad = |m: String| -> Error { bad_option("--speeds", m).into() };
    let num = |t: &str| -> Result<f64> {
        match t.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 && v <= 20000.0 => Ok(v),
            _ => Err(bad(format!("`{t}` is not a speed in (0, 20000] m/s"))),
        }
    };
    let parts: Vec<&str> = s.split(':').collect();
    let speeds = match parts.as_slice() {
        [a, b, c] => {
            let (a, b) = (num(a)?, num(b)?);
            let c = match c.trim().parse::<f64>() {
                Ok(v) if v.is_finite() && v > 0.0 && v <= 20000.0 => v,
                _ => return Err(bad(format!("`{s}`: the STEP `{c}` is out of range: allowed (0, 20000] m/s"))),
            };
            if b < a {
                return Err(bad(format!("`{s}`: STOP must not be below START")));
            }
            let n = ((b - a) / c + 1e-9).floor() as usize + 1;
            if n > 1000 {
                return Err(bad(format!("`{s}` gives {n} speeds; at most 1000")));
            }
            (0..n).map(|i| a + c * i as f64).collect()
        }
        [list] => list.split(',').map(num).collect::<Result<Vec<_>>>()?,
        _ => return Err(bad(format!("`{s}`: expected START:STOP:STEP or a list v1,v2,..."))),
    };
    if speeds.is_empty() {
        return Err(bad("no speeds given".into()));
    }
    Ok(speeds)
}

/// A run's folder name, e.g. `copper-1500`.
pub fn run_name(metal: &str, speed: f64) -> String {
    run_name_into(metal, None, speed)
}

/// The plate's metal of a sweep point when it is another than the ball's `metal` (`None` for
/// one metal): what names the point and its inputs apart from a one-metal point.
fn other_target<'a>(metal: &str, target: Option<&'a str>) -> Option<&'a str> {
    target.filter(|t| *t != metal)
}

/// [`run_name`] of a ball of `metal` into a plate of `target` (`<metal>-into-<target>-<speed>`;
/// the same metal, or none given, keeps [`run_name`]'s).
pub fn run_name_into(metal: &str, target: Option<&str>, speed: f64) -> String {
    let v = if speed.fract() == 0.0 { format!("{speed:.0}") } else { format!("{speed}").replace('.', "p") };
    match other_target(metal, target) {
        Some(t) => format!("{metal}-into-{t}-{v}"),
        None => format!("{metal}-{v}"),
    }
}

/// The inputs a sweep point is keyed by (its folder's inputs.txt): the scene's text, the
/// user's overrides, and the metal, speed and κ.
fn inputs_text(scene_text: &str, overrides: &[String], metal: &str, v: f64, kappa: Option<f64>) -> String {
    let mut set = overrides.to_vec();
    set.push(format!("metal={metal} speed={v:?} kappa={kappa:?}"));
    format!(
        "# the inputs of this run; a sweep reuses the run only if they match\n{scene_text}\n# overrides\n{}\n",
        set.join("\n")
    )
}

/// The inputs of the sweep point of `metal` at `v` (what [`run_sweep`] keys it by).
pub fn point_inputs(path: &Path, overrides: &[String], metal: &str, v: f64, kappa: Option<f64>) -> Result<String> {
    let scene_text = crate::files::read_text(path, "scene file", crate::files::SCENE_MAX_BYTES)?;
    Ok(inputs_text(&scene_text, overrides, metal, v, kappa))
}

/// Runs every combination (reusing finished ones) and returns the rows in metal, speed order.
/// Every scene is built first, so a bad metal or override fails before any run.
/// `on_event(index, total, name, row)` is called before each run (row `None`) and after it.
pub fn run_sweep(
    ctx: Arc<GpuContext>,
    path: &Path,
    overrides: &[String],
    spec: &SweepSpec,
    mut on_event: impl FnMut(usize, usize, &str, Option<&SweepRow>),
) -> Result<Vec<SweepRow>> {
    if spec.metals.is_empty() {
        return Err(bad_option("--metals", "no metals given").into());
    }
    let scene_text = crate::files::read_text(path, "scene file", crate::files::SCENE_MAX_BYTES)?;
    let mut jobs = Vec::new();
    for metal in &spec.metals {
        for &v in &spec.speeds {
            let target = spec.target_metal.as_deref();
            let scene = scene_into(path, overrides, metal, target, Some(v), spec.kappa)?;
            setup::build(&scene)?;
            // The point's inputs name the plate's metal only when it is another metal.
            let label = match other_target(metal, target) {
                Some(t) => format!("{metal} target={t}"),
                None => metal.clone(),
            };
            let name = run_name_into(metal, target, v);
            jobs.push((scene, name, inputs_text(&scene_text, overrides, &label, v, spec.kappa)));
        }
    }
    let total = jobs.len();
    let mut rows = Vec::with_capacity(total);
    for (i, (scene, name, inputs)) in jobs.into_iter().enumerate() {
        let dir = spec.out.join("runs").join(&name);
        on_event(i, total, &name, None);
        let (summary, depth, depth_std, reused) = if scene.run.replicas > 1 {
            // Replicas: each is reused from runs/<name>/replicas/NN/ when its inputs match.
            let opts =
                crate::replicas::RunOptions { checkpoint_every_us: spec.checkpoint_every_us, ..Default::default() };
            let set = crate::replicas::run_replicas_with(ctx.clone(), &scene, Some(&dir), &inputs, opts, |_| {})?;
            crate::report::forget_inputs(&dir)?;
            crate::report::write_replica_set(&dir, &set)?;
            crate::files::write_atomic(&dir.join("inputs.txt"), inputs.as_bytes())?;
            let d = set.summary.ball_diameter_mm;
            let depth = set.band.iter().map(|b| (b.time_us, b.h_over_d.mean * d, b.front_over_d.mean * d)).collect();
            let std = set.band.iter().map(|b| b.h_over_d.std * d).collect();
            let reused = set.runs.iter().all(|r| r.reused);
            (set.summary, depth, std, reused)
        } else {
            // A finished run is read back as a replica is (summary.json, depth.csv, inputs.txt).
            match crate::replicas::load_finished(&dir, &inputs) {
                Some((s, samples)) => {
                    let depth = samples.iter().map(|d| (d.time_us, d.depth_mm, d.front_mm)).collect();
                    (s, depth, Vec::new(), true)
                }
                None => {
                    let st = setup::build(&scene)?;
                    crate::report::forget_inputs(&dir)?;
                    let out = match spec.checkpoint_every_us {
                        Some(every) => crate::replicas::run_resumable(
                            ctx.clone(),
                            &scene,
                            &st,
                            &dir,
                            &inputs,
                            every,
                            None,
                            |_| {},
                        )?,
                        None => crate::run::run(ctx.clone(), &scene, &st, |_| {})?,
                    };
                    crate::report::write_run(&dir, &out)?;
                    crate::files::write_atomic(&dir.join("inputs.txt"), inputs.as_bytes())?;
                    let depth = out.samples.iter().map(|d| (d.time_us, d.depth_mm, d.front_mm)).collect();
                    (out.summary, depth, Vec::new(), false)
                }
            }
        };
        let row = SweepRow {
            metal: scene.projectile.metal.name.clone(),
            speed_m_s: scene.projectile.speed_m_s,
            b: summary.b,
            hardness_pa: scene.target.metal.hardness_pa,
            density: scene.projectile.metal.density,
            thickness_mm: scene.target.thickness_mm,
            summary,
            depth,
            depth_std,
            reused,
        };
        on_event(i, total, &name, Some(&row));
        rows.push(row);
    }
    Ok(rows)
}

/// `sweep.csv`: one row per run.
pub fn csv(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "metal,speed_m_s,B,ball_particles,plate_particles,kappa,E_J,h_over_d,floor_depth_mm,front_depth_mm,front_over_d,settled,steps,simulated_us,wall_s,replicas,replicas_settled,h_over_d_std,h_over_d_stderr,max_h_over_d,usable\n",
    );
    for r in rows {
        let m = &r.summary;
        s += &format!(
            "{},{},{:.5},{},{},{},{:.6e},{:.5},{:.5},{:.5},{:.5},{},{},{:.4},{:.2},{},{},{},{},{:.5},{}\n",
            r.metal,
            r.speed_m_s,
            r.b,
            m.ball_particles,
            m.plate_particles,
            m.kappa.map(|k| format!("{k}")).unwrap_or_default(),
            m.energy_j,
            m.h_over_d,
            m.depth_mm,
            m.front_mm,
            m.front_over_d,
            m.settled,
            m.steps,
            m.simulated_us,
            m.wall_s,
            r.replicas().0,
            r.replicas().1,
            m.replicas.as_ref().and_then(|x| x.h_over_d_std).map(|v| format!("{v:.5}")).unwrap_or_default(),
            r.stderr().map(|v| format!("{v:.5}")).unwrap_or_default(),
            m.max_h_over_d,
            r.usable()
        );
    }
    s
}

/// What the campaign shows, computed from its rows.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// Largest |h/d − reference| / reference over the runs inside the curve's range, with the
    /// run: (relative deviation, metal, speed, B).
    pub max_deviation: Option<(f64, String, f64, f64)>,
    /// Largest relative gap between two metals' h/d at the same B (each metal's points
    /// interpolated in log–log where their B ranges overlap): (gap, metal a, metal b, B, gap
    /// in combined standard errors, None without replicas).
    pub collapse_gap: Option<(f64, String, String, f64, Option<f64>)>,
    /// The same pair of metals at every B where both have points: (B, metal a, metal b, h/d a,
    /// h/d b, gap in combined standard errors).
    pub collapse: Vec<(f64, String, String, f64, f64, Option<f64>)>,
    /// Deviation from the reference over the usable points: (metal, speed, B, h/d, SE,
    /// reference, deviation in SE).
    #[allow(clippy::type_complexity)]
    pub deviations: Vec<(String, f64, f64, f64, Option<f64>, f64, Option<f64>)>,
    /// Per metal: (metal, H Pa, fitted E J, fitted kappa) at the fit speed.
    pub fitted: Vec<(String, f64, f64, f64)>,
    /// E = intercept + slope · H over the fitted points, and R².
    pub fit: Option<(f64, f64, f64)>,
    pub fit_speed_m_s: f64,
    pub runs_settled: usize,
    /// Points whose every replica settled with a crater floor inside the plate: the only ones
    /// the deviation, collapse gap and fit use.
    pub runs_with_floor: usize,
}

/// Interpolation of sorted (x, y) at `x`, linear in ln x and in `ln_y ? ln y : y`; `None`
/// outside.
fn interp_lnx(pts: &[(f64, f64)], x: f64, ln_y: bool) -> Option<f64> {
    if pts.len() < 2 || x < pts[0].0 || x > pts[pts.len() - 1].0 {
        return None;
    }
    let k = pts.partition_point(|p| p.0 < x).clamp(1, pts.len() - 1);
    let ((x0, y0), (x1, y1)) = (pts[k - 1], pts[k]);
    if x1 == x0 {
        return Some(y0);
    }
    let t = (x / x0).ln() / (x1 / x0).ln();
    Some(if ln_y { (y0.ln() + t * (y1 / y0).ln()).exp() } else { y0 + t * (y1 - y0) })
}

/// Log–log interpolation of sorted (x, y) at `x`; `None` outside.
fn interp_loglog(pts: &[(f64, f64)], x: f64) -> Option<f64> {
    interp_lnx(pts, x, true)
}

/// Pool-adjacent-violators: the non-decreasing sequence closest (least squares) to `ys`.
fn monotone(ys: &[f64]) -> Vec<f64> {
    let mut blocks: Vec<(f64, usize)> = Vec::new();
    for &y in ys {
        blocks.push((y, 1));
        while blocks.len() > 1 && blocks[blocks.len() - 2].0 > blocks[blocks.len() - 1].0 {
            let (b, nb) = blocks.pop().expect("two blocks");
            let (a, na) = blocks.pop().expect("two blocks");
            blocks.push(((a * na as f64 + b * nb as f64) / (na + nb) as f64, na + nb));
        }
    }
    blocks.into_iter().flat_map(|(v, n)| std::iter::repeat_n(v, n)).collect()
}

/// Least-squares line y = a + b x and R².
pub fn linear_fit(pts: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let b = sxy / sxx;
    let a = my - b * mx;
    let r2 = if syy == 0.0 { 1.0 } else { sxy * sxy / (sxx * syy) };
    Some((a, b, r2))
}

/// The metals in the order they first appear.
pub fn metals(rows: &[SweepRow]) -> Vec<String> {
    let mut m: Vec<String> = Vec::new();
    for r in rows {
        if !m.contains(&r.metal) {
            m.push(r.metal.clone());
        }
    }
    m
}

/// Deviation from the reference, collapse gap, and the per-metal fitted E, over the runs
/// with a crater floor inside the plate ([`SweepRow::floor_found`]).
///
/// Fitted E: the paper fits E for each metal at one speed. With E = kappa·H·V_p the model's
/// h/d is a function F of B/kappa alone (the collapse this module's tests check), so the
/// kappa that makes metal M match the reference at `fit_speed` is kappa_M = B_M / x_M, where
/// F(x_M) = reference(B_M). F is read off all runs of the sweep together (made non-decreasing
/// by pool-adjacent-violators, interpolated log–log); no further runs are needed. A metal whose
/// reference h/d lies outside the sweep's F is left out.
pub fn analyse(rows: &[SweepRow], reference: &ReferenceCurve, fit_speed: f64) -> Analysis {
    let hd = |r: &SweepRow| r.summary.h_over_d;
    let all = rows;
    let valid: Vec<SweepRow> = rows.iter().filter(|r| r.usable()).cloned().collect();
    let rows = &valid[..];
    let max_deviation = rows
        .iter()
        .filter_map(|r| reference.h_over_d(r.b).map(|h| (hd(r) / h - 1.0, r)))
        .max_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
        .map(|(d, r)| (d, r.metal.clone(), r.speed_m_s, r.b));

    let deviations = rows
        .iter()
        .filter_map(|r| {
            let h = reference.h_over_d(r.b)?;
            let se = r.stderr();
            Some((r.metal.clone(), r.speed_m_s, r.b, hd(r), se, h, se.filter(|s| *s > 0.0).map(|s| (hd(r) - h) / s)))
        })
        .collect();
    let names = metals(rows);
    let curve = |m: &str| {
        let mut p: Vec<(f64, f64, f64)> = rows
            .iter()
            .filter(|r| r.metal == m && hd(r) > 0.0)
            .map(|r| (r.b, hd(r), r.stderr().unwrap_or(f64::NAN)))
            .collect();
        p.sort_by(|a, b| a.0.total_cmp(&b.0));
        p
    };
    let mut collapse_gap: Option<(f64, String, String, f64, Option<f64>)> = None;
    let mut collapse = Vec::new();
    for (i, a) in names.iter().enumerate() {
        for b in &names[i + 1..] {
            let (ca, cb) = (curve(a), curve(b));
            let cb_h: Vec<(f64, f64)> = cb.iter().map(|p| (p.0, p.1)).collect();
            let cb_se: Vec<(f64, f64)> = cb.iter().map(|p| (p.0, p.2)).collect();
            for &(x, ya, sa) in &ca {
                if let Some(yb) = interp_loglog(&cb_h, x) {
                    let gap = (ya - yb).abs() / (0.5 * (ya + yb));
                    // The interpolated point's SE: interpolated between its neighbours' SEs.
                    let sb = interp_lnx(&cb_se, x, false).unwrap_or(f64::NAN);
                    let combined = (sa * sa + sb * sb).sqrt();
                    let in_se = (combined.is_finite() && combined > 0.0).then(|| (ya - yb).abs() / combined);
                    collapse.push((x, a.clone(), b.clone(), ya, yb, in_se));
                    if collapse_gap.as_ref().is_none_or(|g| gap > g.0) {
                        collapse_gap = Some((gap, a.clone(), b.clone(), x, in_se));
                    }
                }
            }
        }
    }

    // F(x), x = B / kappa, over all runs.
    let mut f: Vec<(f64, f64)> =
        rows.iter().filter_map(|r| r.summary.kappa.filter(|_| hd(r) > 0.0).map(|k| (r.b / k, hd(r)))).collect();
    f.sort_by(|a, b| a.0.total_cmp(&b.0));
    let ys = monotone(&f.iter().map(|p| p.1).collect::<Vec<_>>());
    // Inverse: x as a function of h/d, over the strictly increasing part.
    let mut inv: Vec<(f64, f64)> = Vec::new();
    for (p, y) in f.iter().zip(ys) {
        if inv.last().is_none_or(|l| y > l.0) {
            inv.push((y, p.0));
        }
    }
    let mut fitted = Vec::new();
    for m in &names {
        let Some(r) = rows.iter().find(|r| &r.metal == m) else { continue };
        let Some(k0) = r.summary.kappa else { continue };
        let b = r.density * fit_speed * fit_speed / r.hardness_pa;
        let Some(target) = reference.h_over_d(b) else { continue };
        let Some(x) = interp_loglog(&inv, target) else { continue };
        let kappa = b / x;
        fitted.push((m.clone(), r.hardness_pa, r.summary.energy_j * kappa / k0, kappa));
    }
    let fit = linear_fit(&fitted.iter().map(|f| (f.1, f.2)).collect::<Vec<_>>());
    Analysis {
        max_deviation,
        collapse_gap,
        collapse,
        deviations,
        fitted,
        fit,
        fit_speed_m_s: fit_speed,
        runs_settled: all.iter().filter(|r| r.summary.settled).count(),
        runs_with_floor: rows.len(),
    }
}

/// `sweep.md`: the table and the analysis, for a README or a report.
pub fn markdown(rows: &[SweepRow], a: &Analysis, reference: &ReferenceCurve, wall_s: f64) -> String {
    let mut s = String::new();
    if let Some(r) = rows.first() {
        s += &format!(
            "Scene `{}`: {} ball particles (requested {}), {} plate particles, kappa = {}; adapter {}.\n\n",
            r.summary.scene,
            r.summary.ball_particles,
            r.summary.ball_particles_requested,
            r.summary.plate_particles,
            r.summary.kappa.map(|k| format!("{k}")).unwrap_or_else(|| "(energy_j)".into()),
            r.summary.adapter
        );
    }
    s += &format!("Reference: {}.\n\n", reference.label);
    s += "| metal | v, m/s | B | h/d (± SE) | reference h/d | deviation | deepest h/d | front/d | settled | steps | wall s | remark |\n";
    s += "|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|---|\n";
    for r in rows {
        let refh = reference.h_over_d(r.b);
        let (n, settled) = r.replicas();
        s += &format!(
            "| {} | {} | {:.2} | {} | {} | {} | {:.3} | {:.3} | {} | {} | {:.1} | {} |\n",
            r.metal,
            r.speed_m_s,
            r.b,
            match r.stderr() {
                Some(se) => format!("{:.3} ± {se:.3}", r.summary.h_over_d),
                None => format!("{:.3}", r.summary.h_over_d),
            },
            refh.map(|h| format!("{h:.3}")).unwrap_or_else(|| "–".into()),
            refh.map(|h| format!("{:+.1}%", 100.0 * (r.summary.h_over_d / h - 1.0))).unwrap_or_else(|| "–".into()),
            r.summary.max_h_over_d,
            r.summary.front_over_d,
            if n > 1 {
                format!("{settled}/{n}")
            } else if settled == 1 {
                "yes".into()
            } else {
                "no".into()
            },
            r.summary.steps,
            r.summary.wall_s,
            r.remark()
        );
    }
    s += &format!(
        "\nPoints settled (every replica): {} of {}. Points used below (every replica settled, with a crater floor inside the plate): {}.\n",
        a.runs_settled,
        rows.len(),
        a.runs_with_floor
    );
    if let Some((d, m, v, b)) = &a.max_deviation {
        s += &format!("Largest deviation from the reference: {:+.1}% ({m} at {v} m/s, B = {b:.2}).\n", 100.0 * d);
    }
    let in_se: Vec<f64> = a.deviations.iter().filter_map(|d| d.6).collect();
    if !in_se.is_empty() {
        let within = in_se.iter().filter(|x| x.abs() <= 2.0).count();
        s += &format!(
            "Deviation in standard errors of the mean: {within} of {} points within 2 SE of the reference.\n",
            in_se.len()
        );
    }
    if let Some((g, ma, mb, b, se)) = &a.collapse_gap {
        s += &format!(
            "Largest collapse gap between metals at equal B: {:.1}% ({ma} vs {mb} at B = {b:.2}){}.\n",
            100.0 * g,
            se.map(|x| format!(", {x:.1} combined SE")).unwrap_or_default()
        );
    }
    let gaps: Vec<f64> = a.collapse.iter().filter_map(|c| c.5).collect();
    if !gaps.is_empty() {
        let within = gaps.iter().filter(|x| **x <= 2.0).count();
        s += &format!("Collapse: {within} of {} metal pairs at equal B agree within 2 combined SE.\n", gaps.len());
    }
    if !a.fitted.is_empty() {
        s += &format!(
            "\nFitted binding energy at {} m/s (from the collapsed curve, see `campaign::sweep::analyse`):\n\n",
            a.fit_speed_m_s
        );
        s += "| metal | H, Pa | fitted kappa | fitted E, J |\n|---|---:|---:|---:|\n";
        for (m, h, e, k) in &a.fitted {
            s += &format!("| {m} | {h:.4e} | {k:.4} | {e:.4e} |\n");
        }
        if let Some((i, sl, r2)) = a.fit {
            s += &format!("\nLinear fit E = {i:.3e} J + {sl:.4e} J/Pa · H, R² = {r2:.4}.\n");
        }
    }
    let total: f64 = rows.iter().map(|r| r.summary.wall_s).sum();
    let reused = rows.iter().filter(|r| r.reused).count();
    s += &format!(
        "\nWall time: {total:.0} s summed over the {} runs; this invocation took {wall_s:.0} s ({reused} runs reused from an earlier one).\n",
        rows.len()
    );
    s
}
