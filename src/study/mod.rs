//! The accuracy–cost study: one scene run under a matrix of settings (ball resolution, time
//! step, potential, precision), each varied one at a time around the scene's own settings, plus
//! one reference run that is the finest on every axis. For each setting: the final h/d, its
//! error against the reference, the energy error, steps, wall time and throughput; per axis, a
//! Richardson extrapolation where three settings form a geometric sequence; the Pareto front of
//! error against seconds and the cheapest setting for each error target.
//!
//! Owns the settings and their analysis; runs scenes through [`crate::run`] and writes nothing
//! itself (see [`output`]).

pub mod analysis;
pub mod output;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::run::{self, Progress};
use crate::scene::{Effect, Integrator, Potential, Precision, Scene};
use crate::sim::setup;
use crate::SceneError;

/// Which axis a setting varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Axis {
    /// The scene as given.
    Base,
    /// Ball particle count (the plate scales with the ball).
    Resolution,
    /// Fixed step, as a fraction of T0.
    FixedStep,
    /// Adaptive step, bound on the largest displacement per step in a.
    AdaptiveStep,
    /// Form of the potential at the cutoff, and the cutoff.
    Potential,
    /// Precision of the integrator state.
    Precision,
    /// The finest setting of every axis at once: the yardstick for the errors.
    Reference,
}

impl Axis {
    pub fn name(self) -> &'static str {
        match self {
            Axis::Base => "base",
            Axis::Resolution => "resolution",
            Axis::FixedStep => "fixed step",
            Axis::AdaptiveStep => "adaptive step",
            Axis::Potential => "potential",
            Axis::Precision => "precision",
            Axis::Reference => "reference",
        }
    }
}

/// A potential variant: its form and its cutoff in a.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PotentialVariant {
    pub potential: Potential,
    pub cutoff: f64,
}

impl PotentialVariant {
    pub fn label(&self) -> String {
        let form = match self.potential {
            Potential::Truncated => "truncated",
            Potential::Shifted => "shifted",
        };
        format!("{form} {}a", self.cutoff)
    }
}

impl std::str::FromStr for PotentialVariant {
    type Err = String;
    /// `truncated-2.1`, `shifted-2.5`, ...
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (form, cut) = s
            .split_once(['-', ':'])
            .ok_or_else(|| format!("`{s}`: expected FORM-CUTOFF, e.g. truncated-2.1 or shifted-2.5"))?;
        let potential = match form {
            "truncated" => Potential::Truncated,
            "shifted" => Potential::Shifted,
            _ => return Err(format!("`{s}`: the form must be `truncated` or `shifted`")),
        };
        let cutoff: f64 = cut.parse().map_err(|_| format!("`{s}`: the cutoff `{cut}` is not a number"))?;
        if !(1.2..=4.0).contains(&cutoff) {
            return Err(format!("`{s}`: the cutoff {cutoff} is out of range: allowed [1.2, 4.0] a"));
        }
        Ok(PotentialVariant { potential, cutoff })
    }
}

/// The values of each axis. An empty list leaves that axis out.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Axes {
    /// Requested ball particle counts.
    pub resolutions: Vec<u32>,
    /// Fixed steps, fractions of T0.
    pub fixed_steps: Vec<f64>,
    /// Adaptive displacement bounds, a.
    pub adaptive_bounds: Vec<f64>,
    pub potentials: Vec<PotentialVariant>,
    pub precisions: Vec<Precision>,
}

impl Axes {
    /// A preset by name: `quick` (eleven runs at the quick scene's size, under 15 minutes on
    /// 2 CPU cores) or `full` (finer and larger, for a GPU).
    pub fn preset(name: &str) -> Option<Axes> {
        let tr = |c| PotentialVariant { potential: Potential::Truncated, cutoff: c };
        let sh = |c| PotentialVariant { potential: Potential::Shifted, cutoff: c };
        match name {
            "quick" => Some(Axes {
                resolutions: vec![150, 300, 600],
                fixed_steps: vec![0.004],
                adaptive_bounds: vec![0.08, 0.04, 0.02],
                potentials: vec![tr(2.1), sh(2.1), tr(2.5)],
                precisions: vec![Precision::F32, Precision::F64],
            }),
            "full" => Some(Axes {
                resolutions: vec![300, 600, 1200, 2400, 4800],
                fixed_steps: vec![0.004, 0.002, 0.001],
                adaptive_bounds: vec![0.08, 0.04, 0.02, 0.01],
                potentials: vec![tr(2.1), sh(2.1), tr(2.5), sh(2.5)],
                precisions: vec![Precision::F32, Precision::F64],
            }),
            _ => None,
        }
    }

    pub const PRESETS: &'static [&'static str] = &["quick", "full"];
}

/// One run of the study: what it changes in the scene.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Setting {
    pub label: String,
    pub axis: Axis,
    /// The value on its axis that the extrapolation uses (ball particles, step fraction or
    /// displacement bound); `None` for axes without an order (potential, precision).
    pub value: Option<f64>,
    pub particles: u32,
    pub integrator: Integrator,
    pub potential: PotentialVariant,
    pub precision: Precision,
}

impl Setting {
    /// The scene this setting runs: the base with its changes, and the `energy` effect on so
    /// the energy error can be measured.
    pub fn apply(&self, base: &Scene) -> Scene {
        let mut s = base.clone();
        s.name = format!("{} [{}]", base.name, self.label);
        s.projectile.particles = self.particles;
        s.integrator = self.integrator.clone();
        s.model.potential = self.potential.potential;
        s.model.cutoff = self.potential.cutoff;
        s.precision = self.precision;
        if !s.effects.contains(&Effect::Energy) {
            s.effects.push(Effect::Energy);
        }
        s
    }
}

fn describe_integrator(i: &Integrator) -> String {
    match i {
        Integrator::Fixed { step_fraction } => format!("fixed {step_fraction} T0"),
        Integrator::Adaptive { max_displacement, .. } => format!("adaptive {max_displacement} a"),
    }
}

/// The settings of a study of `base` over `axes`: the base itself, each axis value that differs
/// from the base (one at a time), and the reference (the largest resolution, the finest step
/// and f64 if listed, with the base's potential). `has_f64` drops f64 settings when the adapter
/// lacks it.
pub fn settings(base: &Scene, axes: &Axes, has_f64: bool) -> Vec<Setting> {
    let base_pot = PotentialVariant { potential: base.model.potential, cutoff: base.model.cutoff };
    let b = Setting {
        label: format!(
            "base ({} ball, {}, {}, {})",
            base.projectile.particles,
            describe_integrator(&base.integrator),
            base_pot.label(),
            base.precision.name()
        ),
        axis: Axis::Base,
        value: None,
        particles: base.projectile.particles,
        integrator: base.integrator.clone(),
        potential: base_pot,
        precision: base.precision,
    };
    let cap = match base.integrator {
        Integrator::Adaptive { max_step_fraction, .. } => max_step_fraction,
        Integrator::Fixed { .. } => crate::scene::schema::DEFAULT_MAX_STEP_FRACTION,
    };
    let adaptive = |d: f64| Integrator::Adaptive { max_displacement: d, max_step_fraction: cap };
    let mut out = vec![b.clone()];
    for &n in &axes.resolutions {
        if n != b.particles {
            out.push(Setting {
                label: format!("{n} ball particles"),
                axis: Axis::Resolution,
                value: Some(n as f64),
                particles: n,
                ..b.clone()
            });
        }
    }
    for &f in &axes.fixed_steps {
        let i = Integrator::Fixed { step_fraction: f };
        if i != b.integrator {
            out.push(Setting {
                label: format!("fixed step {f} T0"),
                axis: Axis::FixedStep,
                value: Some(f),
                integrator: i,
                ..b.clone()
            });
        }
    }
    for &d in &axes.adaptive_bounds {
        let i = adaptive(d);
        if i != b.integrator {
            out.push(Setting {
                label: format!("adaptive step {d} a"),
                axis: Axis::AdaptiveStep,
                value: Some(d),
                integrator: i,
                ..b.clone()
            });
        }
    }
    for p in &axes.potentials {
        if *p != b.potential {
            out.push(Setting { label: p.label(), axis: Axis::Potential, value: None, potential: *p, ..b.clone() });
        }
    }
    for &p in &axes.precisions {
        if p != b.precision && (p == Precision::F32 || has_f64) {
            out.push(Setting {
                label: format!("{} state", p.name()),
                axis: Axis::Precision,
                value: None,
                precision: p,
                ..b.clone()
            });
        }
    }
    // The reference: finest on every ordered axis, base potential.
    let particles = axes.resolutions.iter().copied().chain([b.particles]).max().unwrap_or(b.particles);
    let integrator = match axes.adaptive_bounds.iter().copied().reduce(f64::min) {
        Some(d) => {
            let base_d = match b.integrator {
                Integrator::Adaptive { max_displacement, .. } => max_displacement,
                Integrator::Fixed { .. } => f64::INFINITY,
            };
            adaptive(d.min(base_d))
        }
        None => match axes.fixed_steps.iter().copied().reduce(f64::min) {
            Some(f) => match b.integrator {
                Integrator::Fixed { step_fraction } => Integrator::Fixed { step_fraction: f.min(step_fraction) },
                _ => Integrator::Fixed { step_fraction: f },
            },
            None => b.integrator.clone(),
        },
    };
    let precision = if has_f64 && (axes.precisions.contains(&Precision::F64) || b.precision == Precision::F64) {
        Precision::F64
    } else {
        b.precision
    };
    let reference = Setting {
        label: format!("reference ({particles} ball, {}, {})", describe_integrator(&integrator), precision.name()),
        axis: Axis::Reference,
        value: None,
        particles,
        integrator,
        potential: b.potential,
        precision,
    };
    // A reference identical to another setting would be the same run twice: mark that one.
    if let Some(same) = out.iter_mut().find(|s| {
        s.particles == reference.particles
            && s.integrator == reference.integrator
            && s.potential == reference.potential
            && s.precision == reference.precision
    }) {
        same.axis = Axis::Reference;
        same.label = format!("{} = reference", same.label);
    } else {
        out.push(reference);
    }
    out
}

/// Checks a setting's values against the scene schema's ranges (the CLI's values bypass the
/// scene file) and that its scene can be set up; the error names the option and the range.
pub fn validate_setting(base: &Scene, s: &Setting) -> std::result::Result<(), SceneError> {
    use crate::scene::schema as sc;
    let check = |origin: &str, key: &str, x: f64, range: &sc::Range| {
        if range.contains(x) {
            Ok(())
        } else {
            Err(SceneError {
                origin: origin.to_string(),
                line_col: None,
                key: Some(key.to_string()),
                message: format!("{} is out of range: allowed {range}", sc::fmt_num(x)),
            })
        }
    };
    check("--resolutions", "projectile.particles", s.particles as f64, &sc::PARTICLES)?;
    match s.integrator {
        Integrator::Fixed { step_fraction } => {
            check("--fixed-steps", "integrator.step_fraction", step_fraction, &sc::STEP_FRACTION)?
        }
        Integrator::Adaptive { max_displacement, .. } => {
            check("--adaptive", "integrator.max_displacement", max_displacement, &sc::MAX_DISPLACEMENT)?
        }
    }
    check("--potentials", "model.cutoff", s.potential.cutoff, &sc::CUTOFF)?;
    if s.precision == Precision::F64 {
        if let Some(e) = base.effects.iter().find(|e| matches!(e, Effect::FixedBase)) {
            return Err(SceneError {
                origin: "--precisions".into(),
                line_col: None,
                key: Some("integrator.precision".into()),
                message: format!(
                    "f64 is not available with the scene's effect \"{}\"; leave f64 out (--precisions f32)",
                    e.name()
                ),
            });
        }
    }
    setup::build(&s.apply(base)).map(|_| ())
}

/// What one setting's run gave.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RunResult {
    pub setting: Setting,
    /// `None` when the run failed (then `error` says why).
    pub outcome: Option<Measured>,
    pub failure: Option<String>,
}

/// The figures of a finished run.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Measured {
    pub ball_particles: usize,
    pub particles: usize,
    pub h_over_d: f64,
    pub front_over_d: f64,
    pub settled: bool,
    /// Largest |E(t) - E(0)| over the run, over the ball's initial kinetic energy.
    pub energy_error: f64,
    pub steps: u64,
    pub simulated_us: f64,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
}

/// Largest |E(t) - E(0)| / KE(0) over the samples (the first sample is t = 0, before contact).
pub fn energy_error(samples: &[run::DepthSample]) -> Option<f64> {
    let first = samples.first()?;
    let e0 = first.kinetic_j? + first.potential_j?;
    let ke0 = first.kinetic_j?;
    if !(ke0 > 0.0) {
        return None;
    }
    samples.iter().filter_map(|s| Some((s.kinetic_j? + s.potential_j? - e0).abs() / ke0)).reduce(f64::max)
}

/// A finished run as kept in the study's cache: the full scene it ran (so a changed scene or
/// setting never reuses it), the adapter, and its figures.
#[derive(serde::Serialize, serde::Deserialize)]
struct Cached {
    scene: serde_json::Value,
    adapter: String,
    measured: Measured,
}

/// The cache file of a run: `runs/<hash>.json` under the study's folder, the hash (FNV-1a,
/// 64 bits) of the scene it runs and the adapter; the file holds both in full, so a collision
/// is detected, never reused.
fn cache_path(dir: &Path, scene: &Scene, adapter: &str) -> PathBuf {
    let key = format!("{}\n{adapter}", serde_json::to_string(scene).unwrap_or_default());
    let hash = key.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3));
    dir.join("runs").join(format!("{hash:016x}.json"))
}

/// A cached result for this exact scene on this adapter, if one exists.
fn cached(dir: &Path, scene: &Scene, adapter: &str) -> Option<Measured> {
    let text = std::fs::read_to_string(cache_path(dir, scene, adapter)).ok()?;
    let c: Cached = serde_json::from_str(&text).ok()?;
    (c.adapter == adapter && c.scene == serde_json::to_value(scene).ok()?).then_some(c.measured)
}

/// Runs every setting in order. `on_start(i, n, setting, reused)` is called before each run
/// and `on_progress` during it; a run that fails (unstable, too large) is recorded, not fatal,
/// except a scene error, which is (it means the study's own settings are invalid). With a
/// `cache` folder, each finished run is kept in `cache/runs/` and, with `reuse`, a later study of the
/// same scene, setting and adapter reuses it instead of running again (an interrupted study
/// resumes where it stopped).
pub fn run_all(
    ctx: Arc<GpuContext>,
    base: &Scene,
    settings: &[Setting],
    cache: Option<&Path>,
    reuse: bool,
    mut on_start: impl FnMut(usize, usize, &Setting, bool),
    mut on_progress: impl FnMut(&Progress),
) -> Result<Vec<RunResult>> {
    let adapter = ctx.adapter_name();
    let mut results = Vec::with_capacity(settings.len());
    for (i, setting) in settings.iter().enumerate() {
        let scene = setting.apply(base);
        if let Some(m) = cache.filter(|_| reuse).and_then(|dir| cached(dir, &scene, &adapter)) {
            on_start(i, settings.len(), setting, true);
            results.push(RunResult { setting: setting.clone(), outcome: Some(m), failure: None });
            continue;
        }
        on_start(i, settings.len(), setting, false);
        let st = setup::build(&scene).map_err(Error::Scene)?;
        match run::run(ctx.clone(), &scene, &st, &mut on_progress) {
            Ok(out) => {
                let s = &out.summary;
                let measured = Measured {
                    ball_particles: s.ball_particles,
                    particles: s.ball_particles + s.plate_particles,
                    h_over_d: s.h_over_d,
                    front_over_d: s.front_over_d,
                    settled: s.settled,
                    // The absorbing layer removes energy by design: no conservation error then.
                    energy_error: if scene.effects.contains(&Effect::AbsorbingBoundary) {
                        f64::NAN
                    } else {
                        energy_error(&out.samples).unwrap_or(f64::NAN)
                    },
                    steps: s.steps,
                    simulated_us: s.simulated_us,
                    wall_s: s.wall_s,
                    particle_steps_per_s: s.particle_steps_per_s,
                };
                if let Some(dir) = cache {
                    let c = Cached {
                        scene: serde_json::to_value(&scene).map_err(|e| Error::Gpu(e.to_string()))?,
                        adapter: adapter.clone(),
                        measured: measured.clone(),
                    };
                    let json = serde_json::to_string_pretty(&c).map_err(|e| Error::Gpu(e.to_string()))?;
                    crate::files::write_atomic(&cache_path(dir, &scene, &adapter), json.as_bytes())?;
                }
                results.push(RunResult { setting: setting.clone(), outcome: Some(measured), failure: None });
            }
            Err(e @ (Error::Unstable { .. } | Error::TooLarge { .. } | Error::Unsupported(_))) => {
                results.push(RunResult { setting: setting.clone(), outcome: None, failure: Some(e.to_string()) });
            }
            Err(e) => return Err(e),
        }
    }
    Ok(results)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Scene {
        let text = "[projectile]\nmetal = \"copper\"\nparticles = 300\nspeed_m_s = 1046\n[integrator]\nmax_displacement = 0.04\n";
        Scene::from_toml_str(text, "<inline>", &[]).expect("a valid scene")
    }

    #[test]
    fn the_quick_preset_varies_one_axis_at_a_time_around_the_base() {
        let b = base();
        let axes = Axes::preset("quick").unwrap();
        let s = settings(&b, &axes, true);
        let count = |a: Axis| s.iter().filter(|x| x.axis == a).count();
        assert_eq!(s[0].axis, Axis::Base);
        // 300 is the base: 150 and 600 remain; 0.04 a is the base: 0.08 and 0.02 remain.
        assert_eq!(count(Axis::Resolution), 2);
        assert_eq!(count(Axis::AdaptiveStep), 2);
        assert_eq!(count(Axis::FixedStep), 1);
        assert_eq!(count(Axis::Potential), 2, "truncated 2.1 is the base");
        assert_eq!(count(Axis::Precision), 1);
        assert_eq!(count(Axis::Reference), 1);
        assert!(s.len() >= 6, "the quick preset needs at least six settings");
        let r = s.iter().find(|x| x.axis == Axis::Reference).unwrap();
        assert_eq!(r.particles, 600);
        assert_eq!(r.integrator, Integrator::Adaptive { max_displacement: 0.02, max_step_fraction: 0.05 });
        assert_eq!(r.precision, Precision::F64);
        assert_eq!(r.potential, PotentialVariant { potential: Potential::Truncated, cutoff: 2.1 });
        // Each non-base setting differs from the base in exactly its own axis.
        for x in &s[1..] {
            if x.axis == Axis::Reference {
                continue;
            }
            let diffs = [
                x.particles != s[0].particles,
                x.integrator != s[0].integrator,
                x.potential != s[0].potential,
                x.precision != s[0].precision,
            ];
            assert_eq!(diffs.iter().filter(|&&d| d).count(), 1, "{} changes more than one axis", x.label);
        }
        for x in &s {
            validate_setting(&b, x).unwrap_or_else(|e| panic!("{}: {e}", x.label));
        }
    }

    #[test]
    fn without_f64_the_reference_stays_f32_and_f64_settings_are_dropped() {
        let s = settings(&base(), &Axes::preset("quick").unwrap(), false);
        assert!(s.iter().all(|x| x.precision == Precision::F32));
    }

    #[test]
    fn a_reference_equal_to_a_setting_is_not_run_twice() {
        let axes = Axes {
            resolutions: vec![],
            fixed_steps: vec![],
            adaptive_bounds: vec![],
            potentials: vec![],
            precisions: vec![Precision::F64],
        };
        let s = settings(&base(), &axes, true);
        assert_eq!(s.len(), 2);
        assert_eq!(s[1].axis, Axis::Reference);
        assert_eq!(s[1].precision, Precision::F64);
    }

    #[test]
    fn out_of_range_values_are_refused_with_the_option_and_range() {
        let b = base();
        let mut s = settings(&b, &Axes::preset("quick").unwrap(), true).remove(0);
        s.integrator = Integrator::Adaptive { max_displacement: 0.9, max_step_fraction: 0.05 };
        let e = validate_setting(&b, &s).unwrap_err().to_string();
        assert!(e.contains("--adaptive") && e.contains("integrator.max_displacement") && e.contains("(0, 0.5]"), "{e}");
        s.integrator = b.integrator.clone();
        s.particles = 5;
        let e = validate_setting(&b, &s).unwrap_err().to_string();
        assert!(e.contains("--resolutions") && e.contains("[13, 5e7]"), "{e}");
    }

    #[test]
    fn the_cache_serves_only_the_same_scene_on_the_same_adapter() {
        let dir = std::env::temp_dir().join(format!("crater-study-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let a = base();
        let mut b = base();
        b.projectile.speed_m_s = 1500.0;
        let m = Measured {
            ball_particles: 321,
            particles: 25283,
            h_over_d: 0.3,
            front_over_d: 0.4,
            settled: true,
            energy_error: 1e-3,
            steps: 1000,
            simulated_us: 300.0,
            wall_s: 40.0,
            particle_steps_per_s: 2e6,
        };
        let c = Cached { scene: serde_json::to_value(&a).unwrap(), adapter: "gpu A".into(), measured: m };
        crate::files::write_atomic(&cache_path(&dir, &a, "gpu A"), serde_json::to_string(&c).unwrap().as_bytes())
            .unwrap();
        assert_eq!(cached(&dir, &a, "gpu A").map(|m| m.h_over_d), Some(0.3));
        assert!(cached(&dir, &b, "gpu A").is_none(), "another scene");
        assert!(cached(&dir, &a, "gpu B").is_none(), "another adapter");
        // A cache file whose contents name another scene (a hash collision, an edit) is ignored.
        std::fs::copy(cache_path(&dir, &a, "gpu A"), cache_path(&dir, &b, "gpu A")).unwrap();
        assert!(cached(&dir, &b, "gpu A").is_none());
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn potential_variants_parse_and_refuse_bad_input() {
        let p: PotentialVariant = "shifted-2.5".parse().unwrap();
        assert_eq!(p, PotentialVariant { potential: Potential::Shifted, cutoff: 2.5 });
        assert_eq!(p.label(), "shifted 2.5a");
        assert!("cut-2.1".parse::<PotentialVariant>().unwrap_err().contains("truncated"));
        assert!("truncated-9".parse::<PotentialVariant>().unwrap_err().contains("[1.2, 4.0]"));
        assert!("truncated".parse::<PotentialVariant>().is_err());
    }

    #[test]
    fn energy_error_is_relative_to_the_initial_kinetic_energy() {
        let s = |k: f64, p: f64| run::DepthSample { kinetic_j: Some(k), potential_j: Some(p), ..Default::default() };
        let samples = [s(10.0, -50.0), s(6.0, -45.9), s(5.0, -45.2)];
        let e = energy_error(&samples).unwrap();
        assert!((e - 0.02).abs() < 1e-12, "{e}");
        assert!(energy_error(&[run::DepthSample::default()]).is_none(), "no energy effect, no figure");
    }
}
