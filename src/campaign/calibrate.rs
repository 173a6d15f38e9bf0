//! One-point calibration of the binding energy: find kappa (E = kappa·H·V_p) so that the final
//! h/d of a scene, run at the speed that gives B for the chosen metal, matches a reference
//! curve at that B. A bracketed root search on ln kappa against ln h/d: secant steps (clamped
//! to a factor of 4) until the root is bracketed, then Illinois false position, with a
//! bisection step whenever false position would land near an end of the bracket. Each trial is
//! a full run to the scene's stop rule, or with `run.replicas > 1` a set of replicas whose
//! mean h/d is the trial's value. A trial meets the target when |h/d − reference| is within
//! max(tolerance · reference, 2 standard errors of the mean) and every replica settled. The
//! result is a JSON file later runs load (`--calibration FILE`).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use super::{bad_option, scene_into, speed_for_b, ReferenceCurve};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::scene::Binding;
use crate::sim::setup;

/// What to calibrate.
#[derive(Debug, Clone)]
pub struct CalibrationSpec {
    /// The ball's metal, and the plate's when `target_metal` is `None`.
    pub metal: String,
    /// The plate's metal when it is another (`--target-metal`).
    pub target_metal: Option<String>,
    /// The impact parameter B at which h/d must match.
    pub b: f64,
    /// Stop when |h/d − reference| ≤ tolerance · reference (relative; default 0.01).
    pub tolerance: f64,
    /// Give up (not converged) when the bracket on kappa is narrower than this factor minus
    /// one (default 1e-3) without h/d meeting the tolerance.
    pub kappa_tolerance: f64,
    /// At most this many runs (default 12).
    pub max_trials: u32,
    /// First kappa tried (default: the scene's kappa).
    pub kappa_start: Option<f64>,
    /// Checkpoints inside each trial's runs every this many µs (a killed calibration resumes
    /// from the last checkpoint of the run it was in; needs a trials folder).
    pub checkpoint_every_us: Option<f64>,
}

impl CalibrationSpec {
    pub fn new(metal: impl Into<String>, b: f64) -> Self {
        CalibrationSpec {
            metal: metal.into(),
            target_metal: None,
            b,
            tolerance: 0.01,
            kappa_tolerance: 1e-3,
            max_trials: 12,
            kappa_start: None,
            checkpoint_every_us: None,
        }
    }
}

/// One run of the search.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Trial {
    pub kappa: f64,
    /// The run's h/d, or the replicas' mean.
    pub h_over_d: f64,
    /// The standard error of the replicas' mean (None for one run).
    #[serde(default)]
    pub stderr: Option<f64>,
    #[serde(default = "one")]
    pub replicas: u32,
    /// Every replica settled.
    pub settled: bool,
    pub steps: u64,
    pub wall_s: f64,
}

/// The calibration file's content.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Calibration {
    /// The kappa found: the trial closest to the reference.
    pub kappa: f64,
    pub metal: String,
    /// The plate's metal when it is another than the ball's (absent for one metal).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_metal: Option<String>,
    pub b: f64,
    pub speed_m_s: f64,
    /// The reference's h/d at B, and the h/d the chosen kappa gave.
    pub target_h_over_d: f64,
    pub achieved_h_over_d: f64,
    /// The standard error of the achieved h/d (the replicas' mean; None for one run each).
    #[serde(default)]
    pub achieved_stderr: Option<f64>,
    /// Replicas per trial.
    #[serde(default = "one")]
    pub replicas: u32,
    /// (achieved − target) / target.
    pub relative_error: f64,
    pub tolerance: f64,
    /// Number of runs made.
    pub iterations: u32,
    /// Whether |h/d − target| ≤ tolerance · target was reached.
    pub converged: bool,
    /// Why the search stopped without converging (empty when it converged).
    #[serde(default)]
    pub note: String,
    /// The resolution the kappa belongs to.
    pub scene: String,
    pub ball_particles_requested: u32,
    pub ball_particles: usize,
    pub plate_particles: usize,
    /// The `--set` overrides the runs used (besides metal, speed and kappa).
    pub overrides: Vec<String>,
    pub reference: String,
    pub adapter: String,
    pub wall_s: f64,
    pub trials: Vec<Trial>,
    /// The standard error of κ where it was measured (the ladder's κ_N, interpolated between
    /// two replica sets); `crater calibrate` runs one κ per trial and leaves it out.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kappa_stderr: Option<f64>,
    /// The command that made the file and when (the ladder's files; empty for `crater
    /// calibrate`, whose command is in docs/campaign.md).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub command: String,
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub date: String,
}

impl Calibration {
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::files::read_text(path, "calibration file", crate::files::TABLE_MAX_BYTES)?;
        serde_json::from_str(&text).map_err(|e| {
            bad_option(
                &path.display().to_string(),
                format!("not a calibration file (as written by `crater calibrate`): {e}"),
            )
            .into()
        })
    }

    pub fn write(&self, path: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self).map_err(|e| Error::Campaign(e.to_string()))?;
        crate::files::write_atomic(path, (json + "\n").as_bytes())
    }

    /// A warning when a scene's resolution is not the one this kappa was calibrated at.
    pub fn resolution_warning(&self, ball_particles_requested: u32) -> Option<String> {
        (ball_particles_requested != self.ball_particles_requested).then(|| {
            format!(
                "kappa = {} was calibrated with projectile.particles = {}, this run has {}: h/d depends on the resolution, so recalibrate for exact agreement",
                self.kappa, self.ball_particles_requested, ball_particles_requested
            )
        })
    }
}

/// Calibrates kappa on the scene at `path` (with the user's `overrides`). `trial_dir`, if
/// given, receives each trial's summary.json and depth.csv (`trial-01/` ...). `on_trial` is
/// called after each run.
pub fn calibrate(
    ctx: Arc<GpuContext>,
    path: &Path,
    overrides: &[String],
    reference: &ReferenceCurve,
    spec: &CalibrationSpec,
    trial_dir: Option<&Path>,
    mut on_trial: impl FnMut(u32, &Trial),
) -> Result<Calibration> {
    if !(spec.tolerance > 0.0 && spec.tolerance < 0.5) {
        return Err(bad_option("--tolerance", format!("{} is out of range: allowed (0, 0.5)", spec.tolerance)).into());
    }
    if !(spec.b > 0.0 && spec.b.is_finite()) {
        return Err(bad_option("--at-b", format!("{} is out of range: B must be positive", spec.b)).into());
    }
    if spec.max_trials < 2 {
        return Err(bad_option("--max-trials", "at least 2 runs are needed").into());
    }
    let base = scene_into(path, overrides, &spec.metal, spec.target_metal.as_deref(), None, None)?;
    let kappa0 =
        match (spec.kappa_start, base.model.binding) {
            (Some(k), _) => k,
            (None, Binding::Kappa(k)) => k,
            (None, Binding::EnergyJ(_)) => return Err(bad_option(
                &path.display().to_string(),
                "the scene sets model.energy_j; calibration searches kappa, so remove energy_j (or pass --kappa-start)",
            )
            .into()),
        };
    let speed = speed_for_b(&base, spec.b);
    let target = reference.require(spec.b)?;
    let start = std::time::Instant::now();

    let mut trials: Vec<Trial> = Vec::new();
    let mut counts = (0usize, 0usize);
    let mut run_trial = |kappa: f64, trials: &mut Vec<Trial>| -> Result<Eval> {
        let scene = scene_into(path, overrides, &spec.metal, spec.target_metal.as_deref(), Some(speed), Some(kappa))?;
        let st = setup::build(&scene)?;
        counts = (st.info.ball_particles, st.info.plate_particles);
        let dir = trial_dir.map(|d| d.join(format!("trial-{:02}", trials.len() + 1)));
        let opts = crate::replicas::RunOptions { checkpoint_every_us: spec.checkpoint_every_us, ..Default::default() };
        let set = crate::replicas::run_replicas_with(
            ctx.clone(),
            &scene,
            dir.as_deref(),
            &format!("kappa {kappa:?}\n"),
            opts,
            |_| {},
        )?;
        if let Some(dir) = &dir {
            crate::report::write_replica_set(dir, &set)?;
        }
        let s = &set.summary;
        if !s.h_over_d.is_finite() {
            return Err(Error::Campaign(format!("the run with kappa = {kappa} gave h/d = {}", s.h_over_d)));
        }
        let stats = set.stats();
        let t = Trial {
            kappa,
            h_over_d: s.h_over_d,
            stderr: stats.h_over_d_stderr,
            replicas: stats.replicas,
            settled: s.settled,
            steps: s.steps,
            wall_s: s.wall_s,
        };
        trials.push(t.clone());
        on_trial(trials.len() as u32, &t);
        Ok(Eval { h_over_d: s.h_over_d, stderr: stats.h_over_d_stderr.unwrap_or(0.0), settled: s.settled })
    };

    let (converged, note) = search_with_error(kappa0, target, spec, |k| run_trial(k, &mut trials))?;
    // The closest trial (whether it settled is recorded with it, and convergence needs it).
    let best = trials
        .iter()
        .min_by(|a, b| (a.h_over_d / target - 1.0).abs().total_cmp(&(b.h_over_d / target - 1.0).abs()))
        .expect("at least one trial")
        .clone();
    let scene = scene_into(path, overrides, &spec.metal, spec.target_metal.as_deref(), Some(speed), Some(best.kappa))?;
    Ok(Calibration {
        kappa: best.kappa,
        metal: scene.projectile.metal.name.clone(),
        target_metal: scene.two_metals().then(|| scene.target.metal.name.clone()),
        b: spec.b,
        speed_m_s: speed,
        target_h_over_d: target,
        achieved_h_over_d: best.h_over_d,
        achieved_stderr: best.stderr,
        replicas: best.replicas,
        relative_error: best.h_over_d / target - 1.0,
        tolerance: spec.tolerance,
        iterations: trials.len() as u32,
        converged,
        note,
        scene: scene.name.clone(),
        ball_particles_requested: scene.projectile.particles,
        ball_particles: counts.0,
        plate_particles: counts.1,
        overrides: overrides.to_vec(),
        reference: reference.label.clone(),
        adapter: ctx.adapter_name(),
        wall_s: start.elapsed().as_secs_f64(),
        trials,
        kappa_stderr: None,
        command: String::new(),
        date: String::new(),
    })
}

fn one() -> u32 {
    1
}

/// One trial's outcome for the search: h/d (a run's, or the replicas' mean), its standard
/// error (0 for one run) and whether every replica settled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Eval {
    pub h_over_d: f64,
    pub stderr: f64,
    pub settled: bool,
}

/// The root search of [`calibrate`] on any response: `eval(kappa)` gives h/d (one run);
/// returns whether |h/d − target| ≤ tolerance · target was reached, and why not otherwise.
/// Each call of `eval` counts against `spec.max_trials`.
pub fn search(
    kappa0: f64,
    target: f64,
    spec: &CalibrationSpec,
    mut eval: impl FnMut(f64) -> Result<f64>,
) -> Result<(bool, String)> {
    search_with_error(kappa0, target, spec, |k| Ok(Eval { h_over_d: eval(k)?, stderr: 0.0, settled: true }))
}

/// [`search`] on a response with errors: a trial meets the target when it settled and
/// |h/d − target| ≤ max(tolerance · target, 2 stderr).
pub fn search_with_error(
    kappa0: f64,
    target: f64,
    spec: &CalibrationSpec,
    mut eval: impl FnMut(f64) -> Result<Eval>,
) -> Result<(bool, String)> {
    let count = std::cell::Cell::new(0u32);
    // The last trial's standard error and settledness, for `close`: it is always asked about
    // the trial just made.
    let last = std::cell::Cell::new((0.0f64, true));
    // Trials within the tolerance whose replicas did not all settle (they do not count).
    let unsettled_hits = std::cell::Cell::new(0u32);
    let mut eval = |k: f64| -> Result<f64> {
        count.set(count.get() + 1);
        let e = eval(k)?;
        last.set((e.stderr, e.settled));
        if !e.settled && (e.h_over_d - target).abs() <= (spec.tolerance * target).max(2.0 * e.stderr) {
            unsettled_hits.set(unsettled_hits.get() + 1);
        }
        Ok(e.h_over_d)
    };
    // g(x) = ln h/d − ln target, x = ln kappa; g decreases with kappa (a stiffer crystal
    // makes a shallower crater).
    // No crater (h/d = 0: the ball stuck on the surface) counts as far too shallow: one
    // hundredth of the target, so the search steps down by its largest factor.
    let g_of = |h: f64| (h.max(0.01 * target) / target).ln();
    let close = |h: f64| {
        let (se, settled) = last.get();
        settled && (h - target).abs() <= (spec.tolerance * target).max(2.0 * se)
    };
    let mut converged = false;
    let mut note = String::new();
    let (mut x0, mut g0) = (kappa0.ln(), g_of(eval(kappa0)?));
    if close(target * g0.exp()) {
        converged = true;
    } else {
        // Bracketing: first step from the dimensional estimate h/d ∝ kappa^(-1/3), then
        // secant steps; each step at most a factor of 4 in kappa.
        let max_step = 4f64.ln();
        let mut x1 = x0 + (3.0 * g0).clamp(-max_step, max_step);
        let mut g1 = g_of(eval(x1.exp())?);
        while g0.signum() == g1.signum() && !close(target * g1.exp()) {
            if count.get() >= spec.max_trials {
                break;
            }
            let slope = (g1 - g0) / (x1 - x0);
            let step = if slope < 0.0 { -g1 / slope } else { 3.0 * g1 };
            let x2 = x1 + step.clamp(-max_step, max_step);
            let g2 = g_of(eval(x2.exp())?);
            (x0, g0, x1, g1) = (x1, g1, x2, g2);
        }
        if close(target * g1.exp()) {
            converged = true;
        } else if g0.signum() != g1.signum() {
            // Illinois false position on [lo, hi] with g(lo) > 0 > g(hi).
            let (mut lo, mut glo, mut hi, mut ghi) = if g0 > 0.0 { (x0, g0, x1, g1) } else { (x1, g1, x0, g0) };
            let mut side = 0i32;
            // The measured h/d at each end (Illinois scales g, not these).
            let (mut hlo, mut hhi) = (target * glo.exp(), target * ghi.exp());
            while (count.get()) < spec.max_trials {
                if (hi - lo).abs() < spec.kappa_tolerance.ln_1p() {
                    // The bracket has closed but h/d is still outside the tolerance: h/d
                    // jumps across it (a discontinuous or noisy response). Not converged.
                    note = format!(
                        "the kappa bracket [{:.6}, {:.6}] closed with h/d {:.4} and {:.4} on its ends: h/d jumps across the target at this resolution",
                        lo.min(hi).exp(),
                        lo.max(hi).exp(),
                        hlo,
                        hhi
                    );
                    break;
                }
                let mut x = lo - glo * (hi - lo) / (ghi - glo);
                let (a, b) = (lo.min(hi), lo.max(hi));
                let w = b - a;
                if !(x > a + 0.05 * w && x < b - 0.05 * w) {
                    x = 0.5 * (lo + hi);
                }
                let g = g_of(eval(x.exp())?);
                if close(target * g.exp()) {
                    converged = true;
                    break;
                }
                if g > 0.0 {
                    (lo, glo, hlo) = (x, g, target * g.exp());
                    if side == 1 {
                        ghi *= 0.5;
                    }
                    side = 1;
                } else {
                    (hi, ghi, hhi) = (x, g, target * g.exp());
                    if side == -1 {
                        glo *= 0.5;
                    }
                    side = -1;
                }
            }
        }
    }
    if !converged && note.is_empty() {
        note = if unsettled_hits.get() > 0 {
            format!(
                "{} trials came within max(tolerance, 2 SE) of the target, but not every replica settled in them (raise run.end_us); {} runs",
                unsettled_hits.get(),
                count.get()
            )
        } else {
            format!("no trial within the tolerance after {} runs", count.get())
        };
    }
    Ok((converged, note))
}

/// Where `crater calibrate` writes by default: `out/<scene name>/calibration.json`.
pub fn default_path(scene_name: &str) -> PathBuf {
    PathBuf::from("out").join(scene_name).join("calibration.json")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn search_converges_on_a_smooth_response() {
        // h/d = 0.3 (kappa / 0.07)^(-0.9): a power law steeper than the first guess assumes.
        let spec = CalibrationSpec { tolerance: 0.01, ..CalibrationSpec::new("copper", 15.0) };
        let target = 0.8385;
        let mut seen = Vec::new();
        let (ok, note) = search(0.07, target, &spec, |k| {
            let h = 0.3 * (k / 0.07f64).powf(-0.9);
            seen.push((k, h));
            Ok(h)
        })
        .unwrap();
        assert!(ok, "{note}: {seen:?}");
        let (_, h) = *seen.last().unwrap();
        assert!((h / target - 1.0).abs() <= 0.01, "{seen:?}");
        assert!(seen.len() <= 6, "{} runs: {seen:?}", seen.len());
        // A run with no crater counts as far too shallow and the search steps down.
        let mut first = true;
        let (ok, _) = search(0.2, target, &spec, |k| {
            let h = if first { 0.0 } else { 0.3 * (k / 0.07f64).powf(-0.9) };
            first = false;
            Ok(h)
        })
        .unwrap();
        assert!(ok);
    }

    #[test]
    fn search_with_error_accepts_two_standard_errors_and_needs_settled_replicas() {
        // A noisy response: each trial's mean is 3% off the smooth law, with an SE of 2%. A
        // 1% tolerance alone would not be met; within 2 SE (4%) it is.
        let spec = CalibrationSpec { tolerance: 0.01, ..CalibrationSpec::new("copper", 15.0) };
        let target = 0.8385;
        let law = |k: f64| 0.3 * (k / 0.07f64).powf(-0.9);
        let (ok, note) = search_with_error(0.07, target, &spec, |k| {
            Ok(Eval { h_over_d: 1.03 * law(k), stderr: 0.02 * target, settled: true })
        })
        .unwrap();
        assert!(ok, "{note}");
        // The same with replicas that never all settle: never converged, and the note says why.
        let spec = CalibrationSpec { max_trials: 6, ..spec };
        let (ok, note) = search_with_error(0.07, target, &spec, |k| {
            Ok(Eval { h_over_d: 1.03 * law(k), stderr: 0.02 * target, settled: false })
        })
        .unwrap();
        assert!(!ok);
        assert!(note.contains("not every replica settled"), "{note}");
    }

    #[test]
    fn search_reports_a_jump_it_cannot_resolve() {
        // h/d jumps from 0.5 to 2 at kappa = 0.05: no kappa gives the target.
        let spec = CalibrationSpec { tolerance: 0.01, max_trials: 40, ..CalibrationSpec::new("copper", 15.0) };
        let mut n = 0;
        let (ok, note) = search(0.07, 0.8385, &spec, |k| {
            n += 1;
            Ok(if k > 0.05 { 0.5 } else { 2.0 })
        })
        .unwrap();
        assert!(!ok);
        assert!(note.contains("jumps") && note.contains("0.05"), "{note}");
        assert!(n < 40, "the closed bracket should stop the search ({n} runs)");
        // And the trial budget is respected.
        let spec = CalibrationSpec { max_trials: 3, ..spec };
        let mut n = 0;
        let (ok, note) = search(0.07, 0.8385, &spec, |_| {
            n += 1;
            Ok(0.5)
        })
        .unwrap();
        assert!(!ok && n == 3, "{n} runs, {note}");
    }
}
