//! The master-curve ladder: h/d = F(B/κ) resolution by resolution.
//!
//! crater's h/d depends on x = B/κ alone, so the paper's Fig. 3 is one function F_N(x) per
//! resolution N (requested ball particles), and a one-point calibration only slides it along
//! x. The ladder runs, for one metal and a fixed κ, a grid of B at each of several
//! resolutions ("rungs"), each point a set of replicas, and reports per rung:
//!
//! - F_N at each B: mean ± standard error over the replicas, with the settled count;
//! - the local slope d ln(h/d) / d ln B between neighbouring points, with its error, and a
//!   weighted log–log fit of the slope over a B range (default 5–40);
//! - κ_N, the one-point calibration at the reference's h/d at `calibrate_b` (copper B = 15
//!   by default), read off the rung's own points by log–log interpolation, with its error
//!   propagated from the two points' standard errors;
//! - the threshold x_th: the largest x at which no replica made a crater;
//! - the impact energy per plate particle as a fraction of the lattice's cohesive energy;
//! - the plate-size check at the rung's highest B: the same replicas (same impact points) on
//!   a plate `plate_check` times wider and thicker, the difference in combined standard
//!   errors and the paired difference.
//!
//! Each rung (and each check) is a one-metal sweep in its own folder (`n0100/`,
//! `n0100-plate6x3.75/`), so every point and every replica is reused from its inputs exactly
//! as a sweep's are: an interrupted ladder resumes, and a store whose replica folders hold
//! summary.json, depth.csv and inputs.txt can be committed and resumed on another machine
//! (docs/campaign.md).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::sweep::{run_sweep, SweepRow, SweepSpec};
use super::{bad_option, scene_with, speed_for_b, ReferenceCurve};
use crate::error::Result;
use crate::gpu::GpuContext;
use crate::plot::{Axis, Chart, Corner, Marker, Rgb, Scale, Series, Style, PALETTE};
use crate::scene::Scene;

/// One resolution of the ladder.
#[derive(Debug, Clone, PartialEq)]
pub struct Rung {
    /// Requested ball particles (`projectile.particles`).
    pub particles: u32,
    /// The impact parameters B, ascending.
    pub b: Vec<f64>,
    /// Replicas per point.
    pub replicas: u32,
    /// The plate (width, thickness) in ball diameters, or `None` for the scene's.
    pub plate: Option<[f64; 2]>,
}

/// The ladder the issue asks for: 100, 300 and 1000 requested ball particles at B = 3, 5, 10,
/// 15, 25, 40, 60 with 8 replicas, and 3000 at B = 5, 15, 40 with 4.
pub fn default_rungs() -> Vec<Rung> {
    let full = vec![3.0, 5.0, 10.0, 15.0, 25.0, 40.0, 60.0];
    vec![
        Rung { particles: 100, b: full.clone(), replicas: 8, plate: None },
        Rung { particles: 300, b: full.clone(), replicas: 8, plate: None },
        Rung { particles: 1000, b: full, replicas: 8, plate: None },
        Rung { particles: 3000, b: vec![5.0, 15.0, 40.0], replicas: 4, plate: None },
    ]
}

/// Parses `N:B1,B2,...:R` or `N:B1,B2,...:R:WxT` (plate width and thickness in ball
/// diameters), e.g. `300:5,15,40:8` or `100:3,5,10:8:6x3.75`.
pub fn parse_rung(s: &str) -> Result<Rung> {
    let bad = |m: String| -> crate::error::Error {
        bad_option("--rung", format!("`{s}`: {m}; expected N:B1,B2,...:R[:WxT], e.g. 300:5,15,40:8")).into()
    };
    let parts: Vec<&str> = s.split(':').collect();
    if !(3..=4).contains(&parts.len()) {
        return Err(bad("wrong number of fields".into()));
    }
    let particles = match parts[0].trim().parse::<u32>() {
        Ok(n) if (1..=100_000_000).contains(&n) => n,
        _ => return Err(bad(format!("`{}` is not a particle count in [1, 1e8]", parts[0]))),
    };
    let mut b = Vec::new();
    for t in parts[1].split(',') {
        match t.trim().parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 && v <= 1e4 => b.push(v),
            _ => return Err(bad(format!("`{t}` is not a B in (0, 1e4]"))),
        }
    }
    b.sort_by(f64::total_cmp);
    b.dedup();
    if b.len() > 100 {
        return Err(bad(format!("{} values of B; at most 100", b.len())));
    }
    let replicas = match parts[2].trim().parse::<u32>() {
        Ok(r) if (1..=1000).contains(&r) => r,
        _ => return Err(bad(format!("`{}` is not a replica count in [1, 1000]", parts[2]))),
    };
    let plate = match parts.get(3) {
        None => None,
        Some(p) => {
            let wt: Vec<Option<f64>> =
                p.split('x').map(|v| v.trim().parse::<f64>().ok().filter(|v| v.is_finite() && *v > 0.0)).collect();
            match wt.as_slice() {
                [Some(w), Some(t)] => Some([*w, *t]),
                _ => return Err(bad(format!("`{p}` is not a plate WxT in ball diameters, e.g. 6x3.75"))),
            }
        }
    };
    Ok(Rung { particles, b, replicas, plate })
}

/// What to run.
#[derive(Debug, Clone)]
pub struct LadderSpec {
    pub metal: String,
    pub rungs: Vec<Rung>,
    /// κ for every run, or `None` for the scene's.
    pub kappa: Option<f64>,
    /// Run each rung's highest B again on a plate this many times wider and thicker (the
    /// plate-size check); `None`: no check.
    pub plate_check: Option<f64>,
    /// The B of the one-point calibration (κ_N).
    pub calibrate_b: f64,
    /// The B range of the fitted slope.
    pub slope_range: (f64, f64),
    /// The two B of the chord slope: the slope from one to the other across any points
    /// between, which rungs on different B grids share (see [`RungAnalysis::chord`]).
    pub chord: (f64, f64),
    pub out: PathBuf,
    pub checkpoint_every_us: Option<f64>,
}

/// One sweep of the ladder: a rung, or a rung's plate-size check.
#[derive(Debug, Clone)]
pub struct Job {
    pub rung: usize,
    pub particles: u32,
    /// Plate (width, thickness), ball diameters.
    pub plate: [f64; 2],
    /// Whether this is the plate-size check of its rung.
    pub check: bool,
    pub b: Vec<f64>,
    pub speeds: Vec<f64>,
    /// The overrides of its runs (the user's first), besides metal, speed and κ.
    pub overrides: Vec<String>,
    /// Its folder inside the ladder's.
    pub dir: PathBuf,
    /// The replicas its points run (or, cut down by a report of what the store holds, those
    /// of its points that have finished).
    pub replicas: u32,
    /// The replicas the rung asked for: `replicas` unless a report reads back fewer.
    pub planned: u32,
    /// Particles in all (ball + plate) and the ball's, from the first point's set-up.
    pub particles_total: usize,
    pub ball_particles: usize,
}

/// A job's folder name: `n0100`, `n0100-plate6x3.75`.
pub fn job_name(particles: u32, plate: Option<[f64; 2]>) -> String {
    match plate {
        None => format!("n{particles:04}"),
        Some([w, t]) => format!("n{particles:04}-plate{}x{}", num(w), num(t)),
    }
}

/// A plate dimension or factor as written in folder names and tables: up to 4 decimals, no
/// trailing zeros.
pub fn num(v: f64) -> String {
    let s = format!("{:.4}", v);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The overrides that give the plate `w` × `t` ball diameters, in whichever form (diameters
/// or mm) the scene accepts.
fn plate_overrides(path: &Path, base: &[String], metal: &str, w: f64, t: f64, d_mm: f64) -> Result<Vec<String>> {
    let by_d = [format!("target.width_diameters={w:?}"), format!("target.thickness_diameters={t:?}")];
    let mut set = base.to_vec();
    set.extend(by_d.iter().cloned());
    if scene_with(path, &set, metal, None, None).is_ok() {
        return Ok(by_d.to_vec());
    }
    let by_mm = [format!("target.width_mm={:?}", w * d_mm), format!("target.thickness_mm={:?}", t * d_mm)];
    let mut set = base.to_vec();
    set.extend(by_mm.iter().cloned());
    scene_with(path, &set, metal, None, None)?;
    Ok(by_mm.to_vec())
}

/// The ladder's sweeps, every scene built (a bad rung or override fails before any run).
pub fn plan(path: &Path, user: &[String], spec: &LadderSpec) -> Result<Vec<Job>> {
    if spec.rungs.is_empty() {
        return Err(bad_option("--rung", "no rungs given").into());
    }
    let mut jobs = Vec::new();
    for (i, r) in spec.rungs.iter().enumerate() {
        let mut set = user.to_vec();
        set.push(format!("projectile.particles={}", r.particles));
        set.push(format!("run.replicas={}", r.replicas));
        let base = scene_with(path, &set, &spec.metal, None, spec.kappa)?;
        let d = base.projectile.diameter_mm;
        if let Some([w, t]) = r.plate {
            set.extend(plate_overrides(path, &set, &spec.metal, w, t, d)?);
        }
        let scene = scene_with(path, &set, &spec.metal, None, spec.kappa)?;
        let plate = [scene.target.width_mm / d, scene.target.thickness_mm / d];
        let mut push = |set: Vec<String>, plate: [f64; 2], b: Vec<f64>, check: bool, name: String| -> Result<()> {
            let speeds: Vec<f64> = b.iter().map(|&b| speed_for_b(&scene, b)).collect();
            let first = scene_with(path, &set, &spec.metal, speeds.first().copied(), spec.kappa)?;
            let st = crate::sim::setup::build(&first)?;
            jobs.push(Job {
                rung: i,
                particles: r.particles,
                plate,
                check,
                b,
                speeds,
                overrides: set,
                dir: spec.out.join(name),
                replicas: r.replicas,
                planned: r.replicas,
                particles_total: st.info.ball_particles + st.info.plate_particles,
                ball_particles: st.info.ball_particles,
            });
            Ok(())
        };
        push(set.clone(), plate, r.b.clone(), false, job_name(r.particles, r.plate))?;
        if let (Some(f), Some(&top)) = (spec.plate_check, r.b.last()) {
            let big = [plate[0] * f, plate[1] * f];
            let mut cset = set.clone();
            cset.extend(plate_overrides(path, &set, &spec.metal, big[0], big[1], d)?);
            push(cset, big, vec![top], true, job_name(r.particles, Some(big)))?;
        }
    }
    Ok(jobs)
}

/// One finished point of the ladder.
#[derive(Debug, Clone)]
pub struct Point {
    pub rung: usize,
    pub particles_requested: u32,
    /// Plate (width, thickness), ball diameters.
    pub plate: [f64; 2],
    pub check: bool,
    pub b: f64,
    /// x = B/κ (κ of the run).
    pub x: f64,
    pub kappa: f64,
    /// Impact kinetic energy over the plate's cohesive energy (both in all).
    pub energy_fraction: f64,
    /// The replicas its rung asked for; more than the row holds where a report read back a
    /// point whose set has not finished.
    pub planned: u32,
    pub row: SweepRow,
}

impl Point {
    /// Each replica's (final h/d, settled).
    pub fn replicas(&self) -> Vec<(f64, bool)> {
        match &self.row.summary.replicas {
            Some(r) => r.replica_h_over_d.iter().copied().zip(r.replica_settled.iter().copied()).collect(),
            None => vec![(self.row.summary.h_over_d, self.row.summary.settled)],
        }
    }
    /// The final h/d of the replicas that settled: the point's statistics use these alone
    /// (an unsettled replica stopped at `run.end_us` with its crater still changing).
    pub fn settled_h(&self) -> Vec<f64> {
        self.replicas().into_iter().filter(|r| r.1).map(|r| r.0).collect()
    }
    fn moments(&self) -> crate::replicas::Moments {
        let h = self.settled_h();
        if h.is_empty() {
            let all: Vec<f64> = self.replicas().iter().map(|r| r.0).collect();
            return crate::replicas::Moments { stderr: 0.0, ..crate::replicas::Moments::of(&all) };
        }
        crate::replicas::Moments::of(&h)
    }
    /// Mean h/d over the settled replicas (over all of them, with no error, when none
    /// settled: such a point is never used).
    pub fn h(&self) -> f64 {
        self.moments().mean
    }
    /// Its standard error (0 for one settled replica).
    pub fn se(&self) -> f64 {
        let m = self.moments();
        if m.stderr.is_finite() {
            m.stderr
        } else {
            0.0
        }
    }
    /// Its standard error where it has one: `None` with fewer than two settled replicas.
    pub fn stderr(&self) -> Option<f64> {
        (self.settled_count().0 >= 2).then(|| self.se())
    }
    /// (settled, all) replicas.
    pub fn settled_count(&self) -> (usize, usize) {
        let r = self.replicas();
        (r.iter().filter(|r| r.1).count(), r.len())
    }
    /// The analysis uses the point: at least two replicas and at least half of them settled,
    /// each of those with a crater floor inside the plate.
    pub fn usable(&self) -> bool {
        let (k, n) = self.settled_count();
        let d = self.row.summary.ball_diameter_mm;
        k >= 2 && 2 * k >= n && self.settled_h().iter().all(|&h| h > 0.0 && h * d < self.row.thickness_mm)
    }
    /// No replica made a crater.
    pub fn no_crater(&self) -> bool {
        self.replicas().iter().all(|r| r.0 <= 0.0)
    }
    /// Wall time per replica, s.
    pub fn wall_per_replica(&self) -> f64 {
        self.row.summary.wall_s / self.row.replicas().0.max(1) as f64
    }
}

/// The impact's kinetic energy over the plate's cohesive energy, from a set-up: each ball
/// particle brings ½ m v² (= B/(2κ) E), each plate particle is bound by the perfect lattice's
/// energy per particle at the scene's cutoff.
pub fn energy_fraction(scene: &Scene) -> Result<f64> {
    let st = crate::sim::setup::build(scene)?;
    let e_coh = crate::sim::reference::fcc_energy_per_particle(st.info.nn, scene.model.cutoff).abs();
    let ke = st.info.ball_particles as f64 * 0.5 * st.info.speed * st.info.speed;
    Ok(ke / (st.info.plate_particles as f64 * e_coh))
}

/// Runs every job (reusing finished replicas) and returns the points, rung by rung (its own
/// plate, then its check) in B order.
/// `on_event(job, point index in the job, row)` is called before each point (row `None`) and
/// after it.
pub fn run_ladder(
    ctx: Arc<GpuContext>,
    path: &Path,
    spec: &LadderSpec,
    jobs: &[Job],
    mut on_event: impl FnMut(&Job, usize, Option<&SweepRow>),
) -> Result<Vec<Point>> {
    let mut points = Vec::new();
    for job in jobs {
        let sweep = SweepSpec {
            metals: vec![spec.metal.clone()],
            target_metal: None,
            speeds: job.speeds.clone(),
            kappa: spec.kappa,
            out: job.dir.clone(),
            checkpoint_every_us: spec.checkpoint_every_us,
        };
        let rows = run_sweep(ctx.clone(), path, &job.overrides, &sweep, |i, _, _, row| on_event(job, i, row))?;
        for (k, row) in rows.into_iter().enumerate() {
            let scene = scene_with(path, &job.overrides, &spec.metal, Some(job.speeds[k]), spec.kappa)?;
            // κ of the run; a scene given `energy_j` has the κ that E implies, E / (H V_p).
            let vp = std::f64::consts::PI * (scene.projectile.diameter_mm * 1e-3).powi(3)
                / 6.0
                / scene.projectile.particles as f64;
            let kappa = row.summary.kappa.unwrap_or(row.summary.energy_j / (scene.target.metal.hardness_pa * vp));
            points.push(Point {
                rung: job.rung,
                particles_requested: job.particles,
                plate: job.plate,
                check: job.check,
                // The nominal B (the row's, from the speed, differs in its last digits).
                b: job.b[k],
                x: job.b[k] / kappa,
                kappa,
                energy_fraction: energy_fraction(&scene)?,
                planned: job.planned,
                row,
            });
        }
    }
    // Rung by rung, its own plate before its check, B ascending: the plan's order, which a
    // report of a half-finished store, splitting a job by its points' replica counts, keeps.
    points.sort_by(|a, b| (a.rung, a.check).cmp(&(b.rung, b.check)).then(a.b.total_cmp(&b.b)));
    Ok(points)
}

/// What the analysis reads off a point: B, x = B/κ, the mean h/d and its standard error, and
/// whether every replica settled with a crater floor inside the plate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obs {
    pub b: f64,
    pub x: f64,
    pub h: f64,
    pub se: f64,
    pub usable: bool,
    /// The plate (width, thickness), ball diameters: slopes and κ_N are read only between
    /// points on the same plate.
    pub plate: [f64; 2],
}

impl Point {
    pub fn obs(&self) -> Obs {
        Obs { b: self.b, x: self.x, h: self.h(), se: self.se(), usable: self.usable(), plate: self.plate }
    }
    /// The floor's deepest point over the run (max h/d), mean ± SE over every replica: it is
    /// reached while the crater forms, before the run stops, so an unsettled replica has it too.
    /// On plates that ring it is the depth the plate size moves least (docs/campaign.md,
    /// "Bigger plates again").
    pub fn max_h(&self) -> Est {
        match &self.row.summary.replicas {
            Some(r) => Est { value: r.max_h_over_d_mean, se: r.max_h_over_d_stderr.unwrap_or(0.0) },
            None => Est { value: self.row.summary.max_h_over_d, se: 0.0 },
        }
    }
    /// [`Point::obs`] with max h/d in place of the settled depth.
    pub fn max_obs(&self) -> Obs {
        let m = self.max_h();
        Obs { h: m.value, se: m.se, ..self.obs() }
    }
}

/// A value with its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Est {
    pub value: f64,
    pub se: f64,
}

/// The local slope between two points, d ln(h/d) / d ln B, with its error (the two means
/// taken as independent).
pub fn local_slope(a: &Obs, b: &Obs) -> Option<Est> {
    if a.h <= 0.0 || b.h <= 0.0 || b.b <= a.b || a.plate != b.plate {
        return None;
    }
    let l = (b.b / a.b).ln();
    let value = (b.h / a.h).ln() / l;
    let se = ((a.se / a.h).powi(2) + (b.se / b.h).powi(2)).sqrt() / l;
    Some(Est { value, se })
}

/// The chord slope between the points at B = `ends.0` and `ends.1`, across any between:
/// `None` unless both are there, usable and on one plate.
pub fn chord_slope(points: &[Obs], ends: (f64, f64)) -> Option<(f64, f64, Est)> {
    let at = |b: f64| points.iter().find(|p| p.b == b && p.usable);
    let (a, b) = (at(ends.0)?, at(ends.1)?);
    local_slope(a, b).map(|s| (a.b, b.b, s))
}

/// Weighted least squares of ln(h/d) on ln B (weights 1/σ², σ = SE/mean): the slope, its
/// error from the fit's covariance (scaled by √(χ²/dof) when that exceeds 1), and χ²/dof.
/// Needs three points with a crater and a non-zero SE.
pub fn fitted_slope(points: &[Obs]) -> Option<(Est, f64)> {
    let pts: Vec<(f64, f64, f64)> = points
        .iter()
        .filter(|p| p.h > 0.0 && p.se > 0.0)
        .map(|p| (p.b.ln(), p.h.ln(), (p.se / p.h).powi(-2)))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let line = WeightedLine::fit(&pts)?;
    let red = line.chi2 / (pts.len() - 2) as f64;
    Some((Est { value: line.slope, se: line.slope_se * red.max(1.0).sqrt() }, red))
}

/// Weighted least squares y = my + slope (x − mx) over (x, y, weight) points.
struct WeightedLine {
    mx: f64,
    my: f64,
    slope: f64,
    /// The slope's error from the weights alone, (Σ w (x − mx)²)^(−1/2).
    slope_se: f64,
    chi2: f64,
}

impl WeightedLine {
    fn fit(pts: &[(f64, f64, f64)]) -> Option<Self> {
        let sw: f64 = pts.iter().map(|p| p.2).sum();
        let mx = pts.iter().map(|p| p.2 * p.0).sum::<f64>() / sw;
        let my = pts.iter().map(|p| p.2 * p.1).sum::<f64>() / sw;
        let sxx: f64 = pts.iter().map(|p| p.2 * (p.0 - mx).powi(2)).sum();
        if sxx.is_nan() || sxx <= 0.0 {
            return None;
        }
        let slope = pts.iter().map(|p| p.2 * (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
        let chi2 = pts.iter().map(|p| p.2 * (p.1 - my - slope * (p.0 - mx)).powi(2)).sum();
        Some(WeightedLine { mx, my, slope, slope_se: (1.0 / sxx).sqrt(), chi2 })
    }
}

/// κ_N: the κ at which the rung's F reaches `target` h/d at B = `b_cal`, read off its usable
/// points by log–log interpolation between the first pair of neighbours that brackets the
/// target; the error is propagated from the two points' standard errors. Also the two B
/// between which it was read.
pub fn kappa_n(points: &[Obs], b_cal: f64, target: f64) -> Option<(Est, f64, f64)> {
    let used: Vec<&Obs> = points.iter().filter(|p| p.usable && p.h > 0.0).collect();
    for w in used.windows(2) {
        let (p, q) = (w[0], w[1]);
        let (y1, y2) = (p.h, q.h);
        if !((y1 <= target && target <= y2) || (y2 <= target && target <= y1)) || y1 == y2 || p.plate != q.plate {
            continue;
        }
        let l = (q.x / p.x).ln();
        let dd = (y2 / y1).ln();
        let u = (target / y1).ln();
        let ln_x = p.x.ln() + u * l / dd;
        // d ln x / d ln y1 and d ln x / d ln y2.
        let d1 = -(l / dd) * (1.0 - u / dd);
        let d2 = -u * l / (dd * dd);
        let se_ln = ((d1 * p.se / y1).powi(2) + (d2 * q.se / y2).powi(2)).sqrt();
        let kappa = b_cal / ln_x.exp();
        return Some((Est { value: kappa, se: kappa * se_ln }, p.b, q.b));
    }
    None
}

/// The plate-size check of one rung: (base point, bigger plate's point, difference ± combined
/// SE, paired difference ± SE over the replicas with the same index).
pub struct PlateCheck<'a> {
    pub base: &'a Point,
    pub big: &'a Point,
    pub diff: Est,
    pub paired: Option<Est>,
}

impl PlateCheck<'_> {
    /// |difference| within 2 combined standard errors.
    pub fn passes(&self) -> bool {
        self.diff.value.abs() <= 2.0 * self.diff.se
    }
}

pub fn plate_check<'a>(points: &'a [Point], rung: usize) -> Option<PlateCheck<'a>> {
    let big = points.iter().find(|p| p.rung == rung && p.check)?;
    let base = points.iter().find(|p| p.rung == rung && !p.check && p.b == big.b)?;
    let diff = Est { value: big.h() - base.h(), se: (big.se().powi(2) + base.se().powi(2)).sqrt() };
    // Replica k of both sets hits the same impact point: their differences, where both
    // settled.
    let (a, b) = (base.replicas(), big.replicas());
    let d: Vec<f64> = a.iter().zip(&b).filter(|(x, y)| x.1 && y.1).map(|(x, y)| y.0 - x.0).collect();
    // (Over the indices both sets hold: a report of a half-finished store may read back fewer
    // replicas of one set than of the other.)
    let paired = (d.len() > 1).then(|| {
        let m = crate::replicas::Moments::of(&d);
        Est { value: m.mean, se: m.stderr }
    });
    Some(PlateCheck { base, big, diff, paired })
}

/// What one rung shows.
pub struct RungAnalysis<'a> {
    pub rung: usize,
    pub particles_requested: u32,
    pub ball_particles: usize,
    /// The rung's plate (width, thickness) in ball diameters, and whether the rung named it
    /// (`N:B:R:WxT`) rather than taking the scene's: two rungs of one resolution on two
    /// plates are told apart by it in tables, figures and file names.
    pub plate: [f64; 2],
    pub own_plate: bool,
    /// The points the curve uses, B ascending: the base plate's, except where the plate-size
    /// check failed, where the bigger plate's point stands in.
    pub curve: Vec<&'a Point>,
    pub slopes: Vec<(f64, f64, Est)>,
    /// The local slopes of max h/d ([`Point::max_h`]) between the same points.
    pub max_slopes: Vec<(f64, f64, Est)>,
    /// The chord slope between the curve's points at `spec.chord` (both usable, on one
    /// plate), of the settled h/d and of max h/d: one number every rung has whatever B lie
    /// between, so that a rung on a coarser grid (the 3000 rung's 5, 15, 40) compares with
    /// the others.
    pub chord: Option<(f64, f64, Est)>,
    pub max_chord: Option<(f64, f64, Est)>,
    pub fitted: Option<(Est, f64)>,
    pub kappa: Option<(Est, f64, f64)>,
    /// κ_N read off max h/d in place of the settled depth (the same interpolation between
    /// the curve's usable points): the calibration of the depth the plate size moves least.
    /// Reported beside κ_N, never shipped as a calibration file.
    pub max_kappa: Option<(Est, f64, f64)>,
    /// The largest x (and its B) at which no replica made a crater.
    pub threshold: Option<(f64, f64)>,
    pub check: Option<PlateCheck<'a>>,
}

impl RungAnalysis<'_> {
    /// "87 ball particles", or "87 ball particles, 6×3.75 d plate" for a rung on a plate of
    /// its own.
    pub fn label(&self) -> String {
        if self.own_plate {
            format!("{} ball particles, {} d plate", self.ball_particles, plate_text(self.plate))
        } else {
            format!("{} ball particles", self.ball_particles)
        }
    }

    /// The stem of the rung's files: its job's folder name (`n0100`, `n0100-plate6x3.75`).
    pub fn stem(&self) -> String {
        job_name(self.particles_requested, self.own_plate.then_some(self.plate))
    }
}

/// A plate as `W×T` in ball diameters.
pub fn plate_text(plate: [f64; 2]) -> String {
    format!("{}×{}", num(plate[0]), num(plate[1]))
}

pub fn analyse_rung<'a>(
    points: &'a [Point],
    rung: usize,
    spec: &LadderSpec,
    reference: &ReferenceCurve,
) -> Option<RungAnalysis<'a>> {
    let base: Vec<&Point> = points.iter().filter(|p| p.rung == rung && !p.check).collect();
    let first = base.first()?;
    let check = plate_check(points, rung);
    let curve: Vec<&Point> = base
        .iter()
        .map(|p| match &check {
            Some(c) if !c.passes() && c.base.b == p.b => c.big,
            _ => *p,
        })
        .collect();
    let obs: Vec<Obs> = curve.iter().map(|p| p.obs()).collect();
    let slopes_of = |obs: &[Obs]| -> Vec<(f64, f64, Est)> {
        obs.windows(2)
            .filter(|w| w[0].usable && w[1].usable)
            .filter_map(|w| local_slope(&w[0], &w[1]).map(|s| (w[0].b, w[1].b, s)))
            .collect()
    };
    let slopes = slopes_of(&obs);
    let max_obs: Vec<Obs> = curve.iter().map(|p| p.max_obs()).collect();
    let max_slopes = slopes_of(&max_obs);
    let (chord, max_chord) = (chord_slope(&obs, spec.chord), chord_slope(&max_obs, spec.chord));
    // The fit, like the slopes, stays on one plate: the rung's own.
    let in_range: Vec<Obs> = obs
        .iter()
        .copied()
        .filter(|p| p.usable && p.b >= spec.slope_range.0 && p.b <= spec.slope_range.1 && p.plate == first.plate)
        .collect();
    let target = reference.h_over_d(spec.calibrate_b);
    let kappa = target.and_then(|t| kappa_n(&obs, spec.calibrate_b, t));
    let max_kappa = target.and_then(|t| kappa_n(&max_obs, spec.calibrate_b, t));
    let threshold = curve
        .iter()
        .filter(|p| p.no_crater())
        .map(|p| (p.x, p.b))
        .fold(None, |m: Option<(f64, f64)>, v| Some(m.map_or(v, |m| if v.0 > m.0 { v } else { m })));
    Some(RungAnalysis {
        rung,
        particles_requested: first.particles_requested,
        ball_particles: first.row.summary.ball_particles,
        plate: first.plate,
        own_plate: spec.rungs.get(rung).is_some_and(|r| r.plate.is_some()),
        slopes,
        max_slopes,
        chord,
        max_chord,
        fitted: fitted_slope(&in_range),
        kappa,
        max_kappa,
        threshold,
        curve,
        check,
    })
}

/// The one-point calibration of a rung as a calibration file (what `--calibration` reads):
/// κ_N ± its error, read off the rung's two points that bracket the reference at
/// `spec.calibrate_b`. `None` where κ_N is not bracketed.
pub fn calibration(
    r: &RungAnalysis,
    spec: &LadderSpec,
    reference: &ReferenceCurve,
    overrides: &[String],
    adapter: &str,
    command: &str,
    date: &str,
) -> Option<super::Calibration> {
    let (k, lo, hi) = r.kappa?;
    let target = reference.h_over_d(spec.calibrate_b)?;
    let pair: Vec<&&Point> = r.curve.iter().filter(|p| p.b == lo || p.b == hi).collect();
    let first = pair.first()?;
    // The SE of F at the target, interpolated in ln B between the two points' relative SEs.
    let t = (spec.calibrate_b * first.kappa / k.value / lo).ln() / (hi / lo).ln();
    let rel = |p: &Point| if p.h() > 0.0 { p.se() / p.h() } else { 0.0 };
    let se = target * (rel(pair[0]) * (1.0 - t) + rel(pair[pair.len() - 1]) * t);
    let s = &first.row.summary;
    Some(super::Calibration {
        kappa: k.value,
        metal: spec.metal.clone(),
        target_metal: None,
        b: spec.calibrate_b,
        speed_m_s: (spec.calibrate_b / first.b).sqrt() * s.speed_m_s,
        target_h_over_d: target,
        achieved_h_over_d: target,
        achieved_stderr: Some(se),
        replicas: first.row.replicas().0,
        relative_error: 0.0,
        tolerance: 0.0,
        iterations: pair.len() as u32,
        converged: true,
        note: format!(
            "interpolated, not run: κ_N read off the ladder's replica sets at B = {lo} and {hi} (κ = {}), log-log in x = B/κ; no run was made at this κ",
            first.kappa
        ),
        scene: s.scene.clone(),
        ball_particles_requested: r.particles_requested,
        ball_particles: r.ball_particles,
        plate_particles: s.plate_particles,
        overrides: overrides.to_vec(),
        reference: reference.label.clone(),
        adapter: adapter.to_string(),
        wall_s: pair.iter().map(|p| p.row.summary.wall_s).sum(),
        trials: Vec::new(),
        kappa_stderr: Some(k.se),
        command: command.to_string(),
        date: date.to_string(),
    })
}

/// `ladder.csv`: one row per point.
pub fn csv(points: &[Point]) -> String {
    let mut s = String::from(
        "particles_requested,ball_particles,plate_particles,plate_width_d,plate_thickness_d,plate_check,B,x_B_over_kappa,kappa,speed_m_s,replicas,replicas_settled,h_over_d_settled,h_over_d_stderr,h_over_d_std,max_h_over_d,front_over_d,energy_over_cohesive,steps_per_replica,wall_s_per_replica,usable\n",
    );
    for p in points {
        let m = &p.row.summary;
        let (settled, n) = p.settled_count();
        s += &format!(
            "{},{},{},{},{},{},{},{:.3},{},{:.3},{},{},{:.5},{},{},{:.5},{:.5},{:.4},{:.0},{:.2},{}\n",
            p.particles_requested,
            m.ball_particles,
            m.plate_particles,
            num(p.plate[0]),
            num(p.plate[1]),
            p.check,
            p.b,
            p.x,
            p.kappa,
            m.speed_m_s,
            n,
            settled,
            p.h(),
            // No standard error from fewer than two settled replicas: left empty, as the SD.
            p.stderr().map(|se| format!("{se:.5}")).unwrap_or_default(),
            {
                let h = p.settled_h();
                if h.len() > 1 {
                    format!("{:.5}", crate::replicas::Moments::of(&h).std)
                } else {
                    String::new()
                }
            },
            m.max_h_over_d,
            m.front_over_d,
            p.energy_fraction,
            m.steps as f64 / n.max(1) as f64,
            p.wall_per_replica(),
            p.usable()
        );
    }
    s
}

/// `value ± se` with `digits` decimals, or more (up to three more) where the standard error
/// would round to zero: two close replicas give a small SE, and "± 0.00" would read as none.
fn est(e: Est, digits: usize) -> String {
    let (mut digits, most) = (digits, digits + 3);
    while digits < most && e.se > 0.0 && (e.se * 10f64.powi(digits as i32)).round() == 0.0 {
        digits += 1;
    }
    format!("{:.*} ± {:.*}", digits, e.value, digits, e.se)
}

/// `ladder.md`: per rung its points, slopes, κ_N, threshold and plate check, then the summary
/// over the rungs.
pub fn markdown(
    points: &[Point],
    rungs: &[RungAnalysis],
    spec: &LadderSpec,
    reference: &ReferenceCurve,
    adapter: &str,
) -> String {
    let mut s = String::from("# The master-curve ladder\n\n");
    s += &format!(
        "{} at κ = {}; h/d is the mean ± standard error over the replicas that settled (an unsettled replica is named and left out; a point is used when at least two and at least half of its replicas settled, each with a crater floor inside the plate). x = B/κ. E/E_coh: the impact's kinetic energy over the plate's cohesive energy. Adapter: {adapter}.\n\n",
        spec.metal,
        points.first().map(|p| format!("{}", p.kappa)).unwrap_or_default()
    );
    s += "## Summary\n\n| requested | ball particles | plate (W×T d) | κ_N (calibrated at B = ";
    s += &format!(
        "{}) | fitted slope, B = {}–{} | χ²/dof | x_th (B_th) | wall s per replica | plate check at top B |\n",
        spec.calibrate_b, spec.slope_range.0, spec.slope_range.1
    );
    s += "|---:|---:|---|---|---|---:|---|---:|---|\n";
    for r in rungs {
        // The rung's own plate's points and those a failed check put in the curve differ in
        // cost by the plates' size: one mean over both would describe neither.
        let own: Vec<f64> = r.curve.iter().filter(|p| p.plate == r.plate).map(|p| p.wall_per_replica()).collect();
        let wall: Vec<String> = (!own.is_empty())
            .then(|| format!("{:.0}", own.iter().sum::<f64>() / own.len() as f64))
            .into_iter()
            .chain(r.curve.iter().filter(|p| p.plate != r.plate).map(|p| {
                format!("({:.0} at B = {} on the {} d plate)", p.wall_per_replica(), p.b, plate_text(p.plate))
            }))
            .collect();
        let wall = wall.join(" ");
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.particles_requested,
            r.ball_particles,
            plate_text(r.plate),
            r.kappa
                .map(|(k, lo, hi)| format!("{} (between B = {lo} and {hi})", est(k, 4)))
                .unwrap_or_else(|| "not bracketed".into()),
            r.fitted.map(|(e, _)| est(e, 3)).unwrap_or_else(|| "fewer than 3 usable points".into()),
            r.fitted.map(|(_, c)| format!("{c:.2}")).unwrap_or_default(),
            r.threshold
                .map(|(x, b)| format!("{x:.0} ({b})"))
                .unwrap_or_else(|| "none (every point has a crater)".into()),
            wall,
            r.check.as_ref().map(check_text).unwrap_or_else(|| "not run".into()),
        );
    }
    s += &trend_text(rungs);
    for r in rungs {
        if let Some((worst, within, of)) = calibrated_deviation(r, Depth::Settled, reference, (5.0, 60.0)) {
            s += &format!(
                "\nAt its own κ_N, the curve of {} lies within 10% of the stand-in at {within} of its {of} used points with B' in 5–60; the largest deviation is {:+.1}%.\n",
                r.label(),
                100.0 * worst
            );
        }
    }
    // The same calibration read in the floor's deepest point, the depth the plate size moves
    // least: its κ, and its curve against the stand-in.
    if rungs.iter().any(|r| r.max_kappa.is_some()) {
        s += "\n### Read in max h/d\n\nThe same one-point calibration with max h/d (the floor's deepest point over the run, mean over every replica of a used point) in place of the settled depth. Reported only: the calibration files and figures keep the settled depth.\n";
        for r in rungs {
            let Some((k, lo, hi)) = r.max_kappa else { continue };
            s += &format!("\nThe curve of {}: κ = {} (between B = {lo} and {hi})", r.label(), est(k, 4));
            if let Some((worst, within, of)) = calibrated_deviation(r, Depth::Max, reference, (5.0, 60.0)) {
                s += &format!(
                    "; at that κ it lies within 10% of the stand-in at {within} of its {of} used points with B' in 5–60, the largest deviation {:+.1}%",
                    100.0 * worst
                );
            }
            s += ".\n";
        }
    }
    for r in rungs {
        s += &format!("\n## {} requested ({})\n\n", r.particles_requested, r.label());
        s += "| B | x | plate (W×T d) | plate particles | h/d | settled | max h/d | front/d | E/E_coh | steps/replica | wall s/replica | calibrated B' = B κ_N/κ | stand-in at B' | deviation | remark |\n";
        s += "|---:|---:|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|\n";
        let rows: Vec<&Point> = points.iter().filter(|p| p.rung == r.rung).collect();
        for p in rows {
            let (settled, n) = p.settled_count();
            let m = &p.row.summary;
            let cal = r.kappa.map(|(k, _, _)| p.b * k.value / p.kappa);
            let refh = cal.and_then(|b| reference.h_over_d(b));
            let mut remark = ladder_remark(p);
            if p.check {
                remark =
                    if remark.is_empty() { "plate-size check".into() } else { format!("plate-size check; {remark}") };
            }
            if !r.curve.iter().any(|q| std::ptr::eq(*q, p)) {
                remark = join_remark(remark, curve_remark(p));
            }
            s += &format!(
                "| {} | {:.0} | {}×{} | {} | {} | {settled}/{n} | {:.3} | {:.3} | {:.3} | {:.0} | {:.1} | {} | {} | {} | {} |\n",
                p.b,
                p.x,
                num(p.plate[0]),
                num(p.plate[1]),
                m.plate_particles,
                match p.stderr() {
                    Some(se) => est(Est { value: p.h(), se }, 3),
                    None => format!("{:.3}", p.h()),
                },
                m.max_h_over_d,
                m.front_over_d,
                p.energy_fraction,
                m.steps as f64 / n.max(1) as f64,
                p.wall_per_replica(),
                cal.map(|b| format!("{b:.2}")).unwrap_or_default(),
                refh.map(|h| format!("{h:.3}")).unwrap_or_default(),
                match (refh, p.usable()) {
                    (Some(h), true) => format!("{:+.1}%", 100.0 * (p.h() / h - 1.0)),
                    _ => String::new(),
                },
                remark
            );
        }
        if !r.slopes.is_empty() {
            s += "\nLocal slopes d ln(h/d) / d ln B: ";
            s += &r.slopes.iter().map(|(a, b, e)| format!("{a}–{b}: {}", est(*e, 2))).collect::<Vec<_>>().join("; ");
            s += ".\n";
        }
        if !r.max_slopes.is_empty() {
            s += "\nLocal slopes of max h/d (the floor's deepest point over the run, mean over every replica): ";
            s +=
                &r.max_slopes.iter().map(|(a, b, e)| format!("{a}–{b}: {}", est(*e, 2))).collect::<Vec<_>>().join("; ");
            s += ".\n";
        }
        if let Some((a, b, e)) = r.chord {
            s += &format!("\nChord slope over B = {a}–{b} (across the points between): {}", est(e, 2));
            if let Some((_, _, m)) = r.max_chord {
                s += &format!("; of max h/d: {}", est(m, 2));
            }
            s += ".\n";
        }
        if let Some(c) = &r.check {
            s += &format!("\nPlate-size check at B = {}: {}.\n", c.base.b, check_text(c));
        }
    }
    s += &format!("\nReference: {}.\n", reference.label);
    s
}

/// The fitted slope against ln(ball particles) over the rungs that have one: weighted least
/// squares s = a + b ln N, and where that line reaches 1/3 + 0.1 (an extrapolation).
pub fn slope_trend(fits: &[(f64, Est)]) -> Option<(Est, f64)> {
    let pts: Vec<(f64, f64, f64)> = fits.iter().map(|(n, e)| (n.ln(), e.value, e.se.max(1e-9).powi(-2))).collect();
    if pts.len() < 2 {
        return None;
    }
    let l = WeightedLine::fit(&pts)?;
    let n_star = if l.slope < 0.0 { (l.mx + (1.0 / 3.0 + 0.1 - l.my) / l.slope).exp() } else { f64::INFINITY };
    Some((Est { value: l.slope, se: l.slope_se }, n_star))
}

/// The trend of the fitted slope with resolution, and of the chord slope of both depths, one
/// per plate shape (rungs on one plate in ball diameters): a change of plate never passes for
/// a change of resolution.
fn trend_text(rungs: &[RungAnalysis]) -> String {
    let mut plates: Vec<[f64; 2]> = Vec::new();
    for r in rungs {
        if !plates.contains(&r.plate) {
            plates.push(r.plate);
        }
    }
    let mut s = String::new();
    for plate in &plates {
        let on: Vec<&RungAnalysis> = rungs.iter().filter(|r| r.plate == *plate).collect();
        let where_ =
            if plates.len() > 1 { format!("On the {} d plate, the", plate_text(*plate)) } else { "The".into() };
        let fits: Vec<(f64, Est)> =
            on.iter().filter_map(|r| r.fitted.map(|(e, _)| (r.ball_particles as f64, e))).collect();
        s += &trend_line(&format!("{where_} fitted slope"), &fits);
        // Every rung's chord has the spec's two ends; the settled depth's, then max h/d's.
        type Chord = fn(&RungAnalysis) -> Option<(f64, f64, Est)>;
        let depths: [(&str, Chord); 2] = [("", |r| r.chord), (" of max h/d", |r| r.max_chord)];
        for (of, chord) in depths {
            if let Some((a, b, _)) = on.iter().find_map(|r| chord(r)) {
                let chords: Vec<(f64, Est)> =
                    on.iter().filter_map(|r| chord(r).map(|c| (r.ball_particles as f64, c.2))).collect();
                s += &trend_line(&format!("{where_} chord slope{of} over B = {a}–{b}"), &chords);
            }
        }
    }
    s
}

fn trend_line(what: &str, fits: &[(f64, Est)]) -> String {
    match slope_trend(fits) {
        None => String::new(),
        Some((b, n)) => format!(
            "\n{what} changes by {} per e-fold of ball particles{}.\n",
            est(b, 3),
            if n.is_finite() && n <= fits.iter().map(|f| f.0).fold(0.0, f64::max) {
                format!("; along that line it comes within 0.1 of 1/3 at about {n:.0} ball particles, inside the range the rungs cover")
            } else if n.is_finite() {
                format!("; extrapolated along that line, it would come within 0.1 of 1/3 at about {n:.0} ball particles (an extrapolation over a range the rungs do not cover)")
            } else {
                "; it does not fall with resolution over these rungs".to_string()
            }
        ),
    }
}

/// Which depth a curve is read in: the settled h/d or the floor's deepest point (max h/d).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Depth {
    Settled,
    Max,
}

/// At the rung's own κ_N for that depth (κ_N, or the κ read off max h/d): the largest
/// relative deviation from the reference over its used points with B' = B κ/κ_scene inside
/// `range`, how many are within 10%, and of how many.
pub fn calibrated_deviation(
    r: &RungAnalysis,
    depth: Depth,
    reference: &ReferenceCurve,
    range: (f64, f64),
) -> Option<(f64, usize, usize)> {
    let (k, _, _) = match depth {
        Depth::Settled => r.kappa,
        Depth::Max => r.max_kappa,
    }?;
    let devs: Vec<f64> = r
        .curve
        .iter()
        .filter(|p| p.usable())
        .filter_map(|p| {
            let b = p.b * k.value / p.kappa;
            let h = match depth {
                Depth::Settled => p.h(),
                Depth::Max => p.max_h().value,
            };
            (b >= range.0 && b <= range.1).then(|| reference.h_over_d(b).map(|r| h / r - 1.0)).flatten()
        })
        .collect();
    let worst = devs.iter().copied().max_by(|a, b| a.abs().total_cmp(&b.abs()))?;
    Some((worst, devs.iter().filter(|d| d.abs() <= 0.1).count(), devs.len()))
}

/// What the table says of a point besides its numbers.
fn ladder_remark(p: &Point) -> String {
    let mut parts = Vec::new();
    let (k, n) = p.settled_count();
    if p.no_crater() {
        parts.push("no crater".to_string());
    } else if p.replicas().iter().any(|r| r.0 <= 0.0) {
        parts.push("no crater in some replicas".to_string());
    }
    let d = p.row.summary.ball_diameter_mm;
    if p.settled_h().iter().any(|&h| h * d >= p.row.thickness_mm) {
        parts.push("no floor found in some replicas".to_string());
    }
    if k < n {
        let with: Vec<String> = p
            .replicas()
            .iter()
            .enumerate()
            .filter(|(_, r)| !r.1 && r.0 > 0.0)
            .map(|(i, r)| format!("{i} ({:.3})", r.0))
            .collect();
        let without = p.replicas().iter().filter(|r| !r.1 && r.0 <= 0.0).count();
        let mut what = Vec::new();
        if !with.is_empty() {
            what.push(format!("replica {}", with.join(", ")));
        }
        if without > 0 {
            what.push(format!("{without} without a crater"));
        }
        parts.push(format!("{} of {n} not settled, left out: {}", n - k, what.join("; ")));
    }
    if p.planned as usize > n {
        parts.push(format!("{n} of {} planned replicas in the store", p.planned));
    }
    if !p.usable() && !p.no_crater() {
        parts.push(if p.stderr().is_none() {
            "not used: fewer than two settled replicas, so no standard error".to_string()
        } else if 2 * k < n {
            "not used: fewer than half of its replicas settled".to_string()
        } else {
            "not used".to_string()
        });
    }
    parts.join("; ")
}

/// Why a point of a rung is not in its curve: a check that passes leaves the rung's own plate
/// standing; one that fails replaces the rung's point by the bigger plate's.
fn curve_remark(p: &Point) -> &'static str {
    if p.check {
        "not in the curve: the check passes, the rung's own plate stands"
    } else {
        "replaced in the curve by the bigger plate"
    }
}

fn join_remark(remark: String, more: &str) -> String {
    if remark.is_empty() {
        more.to_string()
    } else {
        format!("{remark}; {more}")
    }
}

fn check_text(c: &PlateCheck) -> String {
    let rel = if c.base.h() > 0.0 { format!(" ({:+.1}%)", 100.0 * c.diff.value / c.base.h()) } else { String::new() };
    let sig =
        if c.diff.se > 0.0 { format!(", {:.1} combined SE", c.diff.value.abs() / c.diff.se) } else { String::new() };
    format!(
        "{}×{} d plate {} against {}: {}{rel}{sig}{}; {}",
        num(c.big.plate[0]),
        num(c.big.plate[1]),
        est(Est { value: c.big.h(), se: c.big.se() }, 3),
        est(Est { value: c.base.h(), se: c.base.se() }, 3),
        est(c.diff, 3),
        c.paired.map(|p| format!(", paired {}", est(p, 3))).unwrap_or_default(),
        if c.passes() { "passes (within 2 SE)" } else { "fails (beyond 2 SE): the curve uses the bigger plate here" }
    )
}

/// The colour and marker of series `k`: the shape steps on once per turn of the palette, so
/// that no two of the first 32 series look alike (the colour and the shape alone repeat after 8
/// and 4).
fn look(k: usize) -> (Rgb, Marker) {
    const SHAPES: [Marker; 4] = [Marker::Circle, Marker::Square, Marker::Triangle, Marker::Cross];
    (PALETTE[k % PALETTE.len()], SHAPES[(k + k / PALETTE.len()) % SHAPES.len()])
}

fn error_bar(c: Chart, x: f64, y: f64, se: f64, color: Rgb) -> Chart {
    let lo = (y - se).max(0.02 * y.abs());
    c.with(Series {
        name: String::new(),
        points: vec![(x, lo), (x, y + se)],
        style: Style::Line { width: 1, dashed: false },
        color: Some(color),
    })
}

/// The master curve: each rung's F_N(B/κ_N) against B, log–log, ± 1 SE, with the reference.
/// A rung whose κ_N is not bracketed is drawn at the run's κ, and its legend says so.
pub fn master_curve_chart(rungs: &[RungAnalysis], reference: &ReferenceCurve) -> Chart {
    let mut c = Chart::new(
        "The master curve, each resolution at its own κ_N",
        Axis::new("B = ρv²/H (copper)", Scale::Log),
        Axis::new("h/d", Scale::Log),
    )
    // A legend line per rung and plate: beside the plot, where it covers no point.
    .legend_at(Corner::Beside)
    .size(1560, 700);
    c = c.with(super::figures::reference_series(reference));
    for (k, r) in rungs.iter().enumerate() {
        let (color, shape) = look(k);
        let scale = |p: &Point| r.kappa.map_or(1.0, |(e, _, _)| e.value / p.kappa);
        let used: Vec<&&Point> = r.curve.iter().filter(|p| p.usable()).collect();
        for p in &used {
            c = error_bar(c, p.b * scale(p), p.h(), p.se(), color);
        }
        let name = match r.kappa {
            Some((e, _, _)) => format!("{}, κ_N = {:.4} ± {:.4}", r.label(), e.value, e.se),
            None => format!("{}, at the run's κ (κ_N not bracketed)", r.label()),
        };
        // The rung's own plate joined by a line; a point from a bigger plate (where the
        // plate-size check failed) drawn hollow and apart.
        let own = r.curve.first().map(|p| p.plate);
        let pts: Vec<(f64, f64)> =
            used.iter().filter(|p| Some(p.plate) == own).map(|p| (p.b * scale(p), p.h())).collect();
        let big: Vec<(f64, f64)> =
            used.iter().filter(|p| Some(p.plate) != own).map(|p| (p.b * scale(p), p.h())).collect();
        c = c.with(Series {
            name: String::new(),
            points: pts.clone(),
            style: Style::Line { width: 1, dashed: false },
            color: Some(color),
        });
        // A rung with no point drawn (one run a point, none settled) has no legend line: the
        // note counts its points.
        c = c.with(Series {
            name: if pts.is_empty() { String::new() } else { name },
            points: pts,
            style: Style::Markers { shape, size: 6, filled: true },
            color: Some(color),
        });
        if !big.is_empty() {
            c = c.with(Series {
                name: format!("{} on the plate-size check's bigger plate", r.label()),
                points: big,
                style: Style::Markers { shape, size: 6, filled: false },
                color: Some(color),
            });
        }
    }
    let left: usize = rungs.iter().map(|r| r.curve.iter().filter(|p| !p.usable()).count()).sum();
    if left > 0 {
        c = c.note(format!("{left} points not used (no crater, too few settled replicas, or no floor) are not drawn"));
    }
    c.note("error bars: ± 1 standard error of the replicas' mean")
}

/// The local slope against ball particles (log x), one series per B interval, ± 1 SE, with
/// the fitted slope over the slope range and the line 1/3.
pub fn slope_chart(rungs: &[RungAnalysis], spec: &LadderSpec) -> Chart {
    let mut c = Chart::new(
        "Local slope d ln(h/d) / d ln B against resolution",
        Axis::new("ball particles", Scale::Log),
        Axis::new("slope", Scale::Linear),
    )
    .legend_at(Corner::UpperRight);
    let ns: Vec<f64> = rungs.iter().map(|r| r.ball_particles as f64).collect();
    let (lo, hi) = (ns.iter().copied().fold(f64::INFINITY, f64::min), ns.iter().copied().fold(0.0, f64::max));
    if lo.is_finite() {
        c = c.with(Series {
            name: "1/3 (the stand-in's slope)".into(),
            points: vec![(lo / 1.5, 1.0 / 3.0), (hi * 1.5, 1.0 / 3.0)],
            style: Style::Line { width: 2, dashed: true },
            color: Some(Rgb(60, 60, 60)),
        });
    }
    // One series per B interval and plate: the scene's plate filled, a rung's own plate
    // (`N:B:R:WxT`) hollow and named, so that a change of plate never reads as one of N.
    let own = |r: &RungAnalysis| r.own_plate.then_some(r.plate);
    let mut intervals: Vec<(f64, f64, Option<[f64; 2]>)> = Vec::new();
    // Each rung's slopes, once: its neighbours' and the chord (where B lie between its ends).
    let slopes: Vec<Vec<(f64, f64, Est)>> = rungs
        .iter()
        .map(|r| {
            let mut v = r.slopes.clone();
            v.extend(r.chord.filter(|c| !r.slopes.iter().any(|s| (s.0, s.1) == (c.0, c.1))));
            v
        })
        .collect();
    for (r, rs) in rungs.iter().zip(&slopes) {
        for &(a, b, _) in rs {
            if a >= spec.slope_range.0 && b <= spec.slope_range.1 && !intervals.contains(&(a, b, own(r))) {
                intervals.push((a, b, own(r)));
            }
        }
    }
    intervals.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.total_cmp(&q.1)).then(p.2.is_some().cmp(&q.2.is_some())));
    for (k, iv) in intervals.iter().enumerate() {
        let (color, shape) = look(k + 1);
        let mut pts = Vec::new();
        for (r, rs) in rungs.iter().zip(&slopes).filter(|(r, _)| own(r) == iv.2) {
            if let Some((_, _, e)) = rs.iter().find(|s| (s.0, s.1) == (iv.0, iv.1)) {
                // A small offset per interval so the error bars do not overlap.
                let x = r.ball_particles as f64 * (1.0 + 0.04 * k as f64);
                c = c.with(Series {
                    name: String::new(),
                    points: vec![(x, e.value - e.se), (x, e.value + e.se)],
                    style: Style::Line { width: 1, dashed: false },
                    color: Some(color),
                });
                pts.push((x, e.value));
            }
        }
        c = c.with(Series {
            name: match iv.2 {
                None => format!("B = {}–{}", iv.0, iv.1),
                Some(p) => format!("B = {}–{}, {} d plate", iv.0, iv.1, plate_text(p)),
            },
            points: pts,
            style: Style::Markers { shape, size: 5, filled: iv.2.is_none() },
            color: Some(color),
        });
    }
    // The fitted slope, one series per plate as above: the scene's plate black, a rung's own
    // plate grey and named.
    let mut plates: Vec<Option<[f64; 2]>> = Vec::new();
    for r in rungs.iter().filter(|r| r.fitted.is_some()) {
        if !plates.contains(&own(r)) {
            plates.push(own(r));
        }
    }
    plates.sort_by_key(|p| p.is_some());
    for plate in plates {
        let fitted: Vec<(f64, Est)> = rungs
            .iter()
            .filter(|r| own(r) == plate)
            .filter_map(|r| r.fitted.map(|(e, _)| (r.ball_particles as f64, e)))
            .collect();
        let color = if plate.is_none() { Rgb(0, 0, 0) } else { Rgb(110, 110, 110) };
        for (n, e) in &fitted {
            c = c.with(Series {
                name: String::new(),
                points: vec![(*n, e.value - e.se), (*n, e.value + e.se)],
                style: Style::Line { width: 2, dashed: false },
                color: Some(color),
            });
        }
        let range = format!("fitted over B = {}–{}", spec.slope_range.0, spec.slope_range.1);
        c = c.with(Series {
            name: match plate {
                None => range,
                Some(p) => format!("{range}, {} d plate", plate_text(p)),
            },
            points: fitted.iter().map(|(n, e)| (*n, e.value)).collect(),
            style: Style::Markers { shape: Marker::Square, size: 7, filled: false },
            color: Some(color),
        });
    }
    // Room above the data for the legend.
    let top = c.series.iter().flat_map(|s| s.points.iter().map(|p| p.1)).fold(1.0 / 3.0, f64::max);
    c.y.range = Some((0.0, top * 1.5));
    c.note("error bars: ± 1 standard error")
}

/// Writes the two figures into `dir`; returns their paths.
pub fn write_figures(
    dir: &Path,
    rungs: &[RungAnalysis],
    spec: &LadderSpec,
    reference: &ReferenceCurve,
) -> Result<Vec<PathBuf>> {
    let a = dir.join("fig-master-curve.png");
    master_curve_chart(rungs, reference).write_png(&a)?;
    let b = dir.join("fig-slope-vs-n.png");
    slope_chart(rungs, spec).write_png(&b)?;
    Ok(vec![a, b])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rungs_parse_and_refuse() {
        let r = parse_rung("300:40,5,15:8").unwrap();
        assert_eq!(r, Rung { particles: 300, b: vec![5.0, 15.0, 40.0], replicas: 8, plate: None });
        assert_eq!(parse_rung("100:3:4:6x3.75").unwrap().plate, Some([6.0, 3.75]));
        for bad in ["300", "300:5", "0:5:8", "300:-1:8", "300:5:0", "300:5:8:6", "300:5:8:6x", "x:5:8"] {
            assert!(parse_rung(bad).is_err(), "{bad}");
        }
        assert_eq!(job_name(100, None), "n0100");
        assert_eq!(job_name(3000, Some([6.0, 3.75])), "n3000-plate6x3.75");
    }

    #[test]
    fn an_estimate_keeps_a_digit_of_its_error() {
        let e = |value, se| Est { value, se };
        assert_eq!(est(e(0.3604, 0.0404), 2), "0.36 ± 0.04");
        assert_eq!(est(e(0.3604, 0.0031), 2), "0.360 ± 0.003");
        assert_eq!(est(e(0.3604, 0.00004), 2), "0.36040 ± 0.00004");
        // Three digits more at the most, and an error of zero stays as it is.
        assert_eq!(est(e(0.3604, 1e-9), 2), "0.36040 ± 0.00000");
        assert_eq!(est(e(0.3604, 0.0), 2), "0.36 ± 0.00");
    }

    /// Points of h/d = c B^s at κ = 0.03, each with a relative error `rel`.
    fn power_law(c: f64, s: f64, rel: f64, bs: &[f64]) -> Vec<Obs> {
        bs.iter()
            .map(|&b| Obs {
                b,
                x: b / 0.03,
                h: c * b.powf(s),
                se: rel * c * b.powf(s),
                usable: true,
                plate: [4.0, 2.5],
            })
            .collect()
    }

    #[test]
    fn slopes_of_a_power_law_are_its_exponent() {
        let pts = power_law(0.05, 0.7, 0.02, &[5.0, 10.0, 15.0, 25.0, 40.0]);
        let l = local_slope(&pts[0], &pts[1]).unwrap();
        assert!((l.value - 0.7).abs() < 1e-12);
        // Two 2% errors over a factor of 2 in B.
        assert!((l.se - (2.0f64 * 0.02 * 0.02).sqrt() / 2f64.ln()).abs() < 1e-12);
        let (f, chi2) = fitted_slope(&pts).unwrap();
        assert!((f.value - 0.7).abs() < 1e-12 && chi2 < 1e-20 && f.se > 0.0);
        // A point off the line raises χ² and widens the error.
        let mut off = pts.clone();
        off[2].h *= 1.3;
        let (g, chi2) = fitted_slope(&off).unwrap();
        assert!(chi2 > 1.0 && g.se > f.se);
        assert!(fitted_slope(&pts[..2]).is_none());
        // Two plates: no slope between them.
        let mut other = pts[1];
        other.plate = [6.0, 3.75];
        assert!(local_slope(&pts[0], &other).is_none());
        // The chord from 15 to 40 crosses 25; its error is that of its two ends alone.
        let (a, b, c) = chord_slope(&pts, (15.0, 40.0)).unwrap();
        assert_eq!((a, b), (15.0, 40.0));
        assert!((c.value - 0.7).abs() < 1e-12);
        assert!((c.se - (2.0f64 * 0.02 * 0.02).sqrt() / (40.0f64 / 15.0).ln()).abs() < 1e-12);
        let mut skip = pts.clone();
        skip[3].usable = false;
        assert_eq!(chord_slope(&skip, (15.0, 40.0)).map(|c| c.2), Some(c), "a point between does not matter");
        skip[4].usable = false;
        assert!(chord_slope(&skip, (15.0, 40.0)).is_none(), "an unusable end gives none");
        assert!(chord_slope(&pts, (15.0, 60.0)).is_none(), "a B the rung lacks gives none");
        let mut moved = pts.clone();
        moved[4].plate = [6.0, 3.75];
        assert!(chord_slope(&moved, (15.0, 40.0)).is_none(), "no chord across plates");
    }

    /// A copper ladder's spec with the default slope range and chord, for the charts.
    fn chart_spec() -> LadderSpec {
        LadderSpec {
            metal: "copper".into(),
            rungs: Vec::new(),
            kappa: None,
            plate_check: None,
            calibrate_b: 15.0,
            slope_range: (5.0, 40.0),
            chord: (15.0, 40.0),
            out: PathBuf::new(),
            checkpoint_every_us: None,
        }
    }

    /// The slope chart draws each rung's chord in the series of its interval, beside a rung
    /// whose neighbouring B are the chord's ends.
    #[test]
    fn the_slope_chart_puts_a_chord_beside_a_neighbour_slope_of_the_same_interval() {
        let e = |v: f64| Est { value: v, se: 0.05 };
        let mut fine = rung(300, [4.0, 2.5], false, None);
        fine.slopes = vec![(15.0, 25.0, e(0.8)), (25.0, 40.0, e(0.6))];
        fine.chord = Some((15.0, 40.0, e(0.7)));
        let mut coarse = rung(3000, [4.0, 2.5], false, None);
        coarse.slopes = vec![(15.0, 40.0, e(0.4))];
        coarse.chord = coarse.slopes.first().copied();
        let spec = chart_spec();
        let c = slope_chart(&[fine, coarse], &spec);
        let named = |n: &str| c.series.iter().find(|s| s.name == n).unwrap_or_else(|| panic!("no series {n}"));
        let ys = |n: &str| named(n).points.iter().map(|p| p.1).collect::<Vec<_>>();
        assert_eq!(ys("B = 15–40"), vec![0.7, 0.4], "the chord once per rung, not twice at the coarse one");
        assert_eq!(ys("B = 15–25"), vec![0.8]);
        assert_eq!(ys("B = 25–40"), vec![0.6]);
        assert!(c.png().is_ok());
    }

    /// A fitted slope on a rung's own plate is a series of its own, named by the plate, never a
    /// point of the scene's plate's series.
    #[test]
    fn the_slope_chart_keeps_each_plate_s_fitted_slope_apart() {
        let (quick, big) = (rung(300, [4.0, 2.5], false, Some(0.9)), rung(3000, [6.0, 3.75], true, Some(0.5)));
        let c = slope_chart(&[quick, big], &chart_spec());
        let ys =
            |n: &str| c.series.iter().find(|s| s.name == n).unwrap_or_else(|| panic!("no series {n}")).points.clone();
        assert_eq!(ys("fitted over B = 5–40"), vec![(300.0, 0.9)]);
        assert_eq!(ys("fitted over B = 5–40, 6×3.75 d plate"), vec![(3000.0, 0.5)]);
    }

    #[test]
    fn series_look_different() {
        let looks: Vec<(Rgb, Marker)> = (0..32).map(look).collect();
        for i in 0..looks.len() {
            for j in 0..i {
                assert!(looks[i] != looks[j], "series {i} and {j} look alike");
            }
        }
    }

    #[test]
    fn the_slope_trend_extrapolates_in_log_n() {
        let e = |v: f64| Est { value: v, se: 0.05 };
        // 1.0 at 100 and 0.8 at 1000 ball particles: -0.2 per decade.
        let (b, n) = slope_trend(&[(100.0, e(1.0)), (1000.0, e(0.8))]).unwrap();
        assert!((b.value + 0.2 / 10f64.ln()).abs() < 1e-12);
        let want = 10f64.powf(2.0 + (1.0 - (1.0 / 3.0 + 0.1)) / 0.2);
        assert!((n / want - 1.0).abs() < 1e-9, "{n} against {want}");
        // A slope that does not fall never gets there.
        assert!(slope_trend(&[(100.0, e(0.8)), (1000.0, e(0.9))]).unwrap().1.is_infinite());
        assert!(slope_trend(&[(100.0, e(0.8))]).is_none());
    }

    fn rung(n: usize, plate: [f64; 2], own_plate: bool, fitted: Option<f64>) -> RungAnalysis<'static> {
        RungAnalysis {
            rung: 0,
            particles_requested: n as u32,
            ball_particles: n,
            plate,
            own_plate,
            curve: Vec::new(),
            slopes: Vec::new(),
            max_slopes: Vec::new(),
            chord: None,
            max_chord: None,
            fitted: fitted.map(|v| (Est { value: v, se: 0.05 }, 1.0)),
            kappa: None,
            max_kappa: None,
            threshold: None,
            check: None,
        }
    }

    /// A rung none of whose points is used (the 1e4 rung's one run) gets no legend line.
    #[test]
    fn a_rung_with_no_point_drawn_has_no_legend_line() {
        let c = master_curve_chart(&[rung(10000, [4.0, 2.5], false, None)], &ReferenceCurve::standin());
        assert!(c.series.iter().all(|s| !s.name.contains("ball particles")), "{:?}", c.series);
        assert!(c.series.iter().any(|s| s.name.contains("stand-in")));
        assert!(c.png().is_ok());
    }

    #[test]
    fn rungs_of_one_resolution_on_two_plates_are_told_apart() {
        let a = rung(100, [4.0, 2.5], false, Some(1.0));
        let b = rung(100, [6.0, 3.75], true, Some(0.9));
        assert_eq!((a.label(), a.stem()), ("100 ball particles".to_string(), "n0100".to_string()));
        assert_eq!(b.label(), "100 ball particles, 6×3.75 d plate");
        // The calibration file of a rung on its own plate is named after its folder.
        assert_eq!(b.stem(), "n0100-plate6x3.75");
        // One plate: one trend, unnamed.
        let quick = |n: usize, f: f64| rung(n, [4.0, 2.5], false, Some(f));
        let big = |n: usize, f: f64| rung(n, [6.0, 3.75], true, Some(f));
        let one = trend_text(&[quick(100, 1.0), quick(1000, 0.8)]);
        assert!(one.starts_with("\nThe fitted slope changes by"), "{one}");
        // Two plates: a trend per plate that has two fits, never one across plates.
        let two = trend_text(&[quick(100, 1.0), big(100, 0.9), quick(1000, 0.8)]);
        assert!(two.contains("On the 4×2.5 d plate, the fitted slope changes by"), "{two}");
        assert!(!two.contains("6×3.75"), "{two}");
        let both = trend_text(&[quick(100, 1.0), big(100, 0.9), quick(1000, 0.8), big(1000, 0.5)]);
        assert_eq!(both.matches("fitted slope changes by").count(), 2, "{both}");
        assert!(both.contains("On the 6×3.75 d plate, the fitted slope changes by -0.174"), "{both}");
        // The chord slopes get a trend of their own, on one plate too.
        let chord = |n: usize, v: f64| {
            let mut r = quick(n, v);
            r.chord = Some((15.0, 40.0, Est { value: v, se: 0.05 }));
            r
        };
        let text = trend_text(&[chord(100, 1.0), chord(1000, 0.8)]);
        assert!(text.contains("\nThe chord slope over B = 15–40 changes by -0.087"), "{text}");
        assert_eq!(text.matches("changes by -0.087").count(), 2, "the fitted and the chord slope: {text}");
        assert!(text.contains("(an extrapolation over a range the rungs do not cover)"), "{text}");
        // 1.0 at 100 and 0.4 at 1000 reach 1/3 + 0.1 near 880: inside the rungs' range.
        let e = |v: f64| Est { value: v, se: 0.05 };
        let inside = trend_line("The slope", &[(100.0, e(1.0)), (1000.0, e(0.4))]);
        assert!(inside.contains("at about 880 ball particles, inside the range the rungs cover"), "{inside}");
    }

    #[test]
    fn kappa_n_inverts_a_power_law_and_carries_its_error() {
        // h/d = c x^s with x = B/κ: the κ that gives the target at b_cal is exact under
        // log–log interpolation.
        let (c, s) = (0.004, 0.9);
        let obs: Vec<Obs> = [3.0, 5.0, 10.0, 15.0, 25.0]
            .iter()
            .map(|&b| {
                let x = b / 0.03;
                Obs { b, x, h: c * x.powf(s), se: 0.01 * c * x.powf(s), usable: true, plate: [4.0, 2.5] }
            })
            .collect();
        let target = 0.8385;
        let (k, lo, hi) = kappa_n(&obs, 15.0, target).unwrap();
        let want = 15.0 / (target / c).powf(1.0 / s);
        assert!((k.value / want - 1.0).abs() < 1e-12, "{} against {want}", k.value);
        assert!(obs.iter().any(|o| o.b == lo) && obs.iter().any(|o| o.b == hi) && lo < hi);
        // Relative error of κ is about (1%)/s from each end of the interval, less than both added.
        assert!(k.se > 0.0 && k.se / k.value < 2.0 * 0.01 / s);
        // Not bracketed: no κ.
        assert!(kappa_n(&obs, 15.0, 100.0).is_none());
        // Unusable points are skipped.
        let mut some = obs.clone();
        for o in &mut some {
            o.usable = false;
        }
        assert!(kappa_n(&some, 15.0, target).is_none());
    }
}
