//! The accuracy–cost study on replica sets: one scene run under a matrix of settings, each
//! varied one at a time around the scene's own settings (the base), every setting a set of R
//! replicas with the same impact points, plus one numerical reference: the finest step and the
//! f64 state at the scene's own resolution. For each setting: h/d mean ± SE, its paired
//! difference from the reference and from the base (replica k against replica k), the energy
//! error, steps, wall time per replica and throughput; along the step axes, the observed order
//! of convergence where the data resolve it; the Pareto front of error against seconds and the
//! cheapest setting for each error target; a cost model and the study's estimated wall time.
//! Resolution is reported apart, against the master-curve ladder (docs/campaign.md).
//!
//! A setting is the base scene's text with `--set`-style overrides, so every value a setting
//! takes is checked by the scene's own validation (file, key, allowed range). Owns the
//! settings and their analysis ([`analysis`]); runs the replicas through [`crate::replicas`],
//! each setting in `OUT/runs/<hash>/` (reused by its inputs, so an interrupted study resumes);
//! [`output`] writes the study's own files.

pub mod analysis;
pub mod output;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::scene::{AbsorbThickness, Effect, Integrator, Potential, Precision, Scene, StopRule};
use crate::sim::setup;
use crate::SceneError;

/// Which axis a setting varies.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Axis {
    /// The scene as given.
    Base,
    /// Adaptive step: the bound on the largest displacement per step, a.
    AdaptiveStep,
    /// Fixed step, as a fraction of T0.
    FixedStep,
    /// Precision of the integrator state.
    Precision,
    /// Form of the potential at the cutoff, and the cutoff.
    Potential,
    /// Neighbour-list skin, a (0: the cell gather every step).
    Skin,
    /// Plate width and thickness, ball diameters.
    Plate,
    /// Thickness of the absorbing layer, a (or the layer off).
    Absorber,
    /// The stop rule: settled with its tolerance, or the end time.
    Stop,
    /// Ball particle count: reported against the ladder, not the reference.
    Resolution,
    /// The finest step and the f64 state at the base's resolution: the numerical yardstick.
    Reference,
}

impl Axis {
    pub fn name(self) -> &'static str {
        match self {
            Axis::Base => "base",
            Axis::AdaptiveStep => "adaptive step",
            Axis::FixedStep => "fixed step",
            Axis::Precision => "precision",
            Axis::Potential => "potential",
            Axis::Skin => "skin",
            Axis::Plate => "plate",
            Axis::Absorber => "absorbing layer",
            Axis::Stop => "stop rule",
            Axis::Resolution => "resolution",
            Axis::Reference => "reference",
        }
    }

    /// Every axis, in the order of the tables.
    pub const ALL: [Axis; 11] = [
        Axis::Base,
        Axis::AdaptiveStep,
        Axis::FixedStep,
        Axis::Precision,
        Axis::Potential,
        Axis::Skin,
        Axis::Plate,
        Axis::Absorber,
        Axis::Stop,
        Axis::Resolution,
        Axis::Reference,
    ];
}

/// A potential variant: its form and its cutoff in a.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PotentialVariant {
    pub potential: Potential,
    pub cutoff: f64,
}

impl PotentialVariant {
    pub fn label(&self) -> String {
        format!("{} {}a", potential_name(self.potential), self.cutoff)
    }
}

fn potential_name(p: Potential) -> &'static str {
    match p {
        Potential::Truncated => "truncated",
        Potential::Shifted => "shifted",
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

/// A plate size: width and thickness in ball diameters (`4x2.5`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PlateVariant {
    pub width_d: f64,
    pub thickness_d: f64,
}

impl PlateVariant {
    pub fn label(&self) -> String {
        format!("plate {}×{} d", self.width_d, self.thickness_d)
    }
}

impl std::str::FromStr for PlateVariant {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (w, t) = s
            .split_once(['x', '×'])
            .ok_or_else(|| format!("`{s}`: expected WIDTHxTHICKNESS in ball diameters, e.g. 4x2.5"))?;
        let num = |v: &str| -> std::result::Result<f64, String> {
            v.trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{s}`: `{v}` is not a number"))
        };
        Ok(PlateVariant { width_d: num(w)?, thickness_d: num(t)? })
    }
}

/// The absorbing layer: off, or its thickness in a.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum AbsorberVariant {
    Off,
    ThicknessA(f64),
}

impl AbsorberVariant {
    pub fn label(&self) -> String {
        match self {
            AbsorberVariant::Off => "absorbing layer off".into(),
            AbsorberVariant::ThicknessA(t) => format!("absorbing layer {t} a"),
        }
    }
}

impl std::str::FromStr for AbsorberVariant {
    type Err = String;
    /// `off` or a thickness in a.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s == "off" {
            return Ok(AbsorberVariant::Off);
        }
        s.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .map(AbsorberVariant::ThicknessA)
            .ok_or_else(|| format!("`{s}`: expected `off` or the layer's thickness in a, e.g. 4"))
    }
}

/// The stop rule: settled within a tolerance, or the scene's end time.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub enum StopVariant {
    Settled(f64),
    EndTime,
}

impl StopVariant {
    pub fn label(&self) -> String {
        match self {
            StopVariant::Settled(t) => format!("settled within {t}"),
            StopVariant::EndTime => "to the end time".into(),
        }
    }
}

impl std::str::FromStr for StopVariant {
    type Err = String;
    /// `settled-0.02` or `end_time`.
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        if s == "end_time" {
            return Ok(StopVariant::EndTime);
        }
        let tol = s
            .strip_prefix("settled-")
            .or_else(|| s.strip_prefix("settled:"))
            .ok_or_else(|| format!("`{s}`: expected `settled-TOLERANCE` (e.g. settled-0.01) or `end_time`"))?;
        tol.parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .map(StopVariant::Settled)
            .ok_or_else(|| format!("`{s}`: the tolerance `{tol}` is not a number"))
    }
}

/// The values of each axis and the replicas per setting. An empty list leaves that axis out.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Axes {
    /// Replicas per setting, the same impact points for every setting.
    pub replicas: u32,
    /// Adaptive displacement bounds, a.
    pub adaptive_bounds: Vec<f64>,
    /// Fixed steps, fractions of T0.
    pub fixed_steps: Vec<f64>,
    pub precisions: Vec<Precision>,
    pub potentials: Vec<PotentialVariant>,
    /// Neighbour-list skins, a.
    pub skins: Vec<f64>,
    pub plates: Vec<PlateVariant>,
    pub absorbers: Vec<AbsorberVariant>,
    pub stops: Vec<StopVariant>,
    /// Requested ball particle counts.
    pub resolutions: Vec<u32>,
}

/// The replicas a study allows per setting: at least two (a setting without an error bar is
/// not a result), at most 64.
pub const REPLICAS: std::ops::RangeInclusive<u32> = 2..=64;

impl Axes {
    /// A preset by name.
    /// - `quick`: the step bound and the stop rule, 4 replicas: the base, 0.08 and 0.02 a, the
    ///   settled rule at 0.01, and the reference (0.02 a, f64): five settings, 20 replicas
    ///   (docs/accuracy.md gives the measured time).
    /// - `full`: every axis, 8 replicas, for a GPU.
    pub fn preset(name: &str) -> Option<Axes> {
        let tr = |c| PotentialVariant { potential: Potential::Truncated, cutoff: c };
        let sh = |c| PotentialVariant { potential: Potential::Shifted, cutoff: c };
        let plate = |w, t| PlateVariant { width_d: w, thickness_d: t };
        match name {
            "quick" => Some(Axes {
                replicas: 4,
                adaptive_bounds: vec![0.08, 0.04, 0.02],
                fixed_steps: vec![],
                precisions: vec![],
                potentials: vec![],
                skins: vec![],
                plates: vec![],
                absorbers: vec![],
                stops: vec![StopVariant::Settled(0.02), StopVariant::Settled(0.01)],
                resolutions: vec![],
            }),
            "full" => Some(Axes {
                replicas: 8,
                adaptive_bounds: vec![0.08, 0.04, 0.02, 0.01],
                fixed_steps: vec![0.004, 0.002],
                precisions: vec![Precision::F32, Precision::F64],
                potentials: vec![tr(2.1), sh(2.1), tr(2.5)],
                skins: vec![0.0, 0.2, 0.3, 0.4],
                plates: vec![plate(3.0, 2.0), plate(4.0, 2.5), plate(5.0, 3.0)],
                absorbers: vec![
                    AbsorberVariant::Off,
                    AbsorberVariant::ThicknessA(2.0),
                    AbsorberVariant::ThicknessA(8.0),
                ],
                stops: vec![StopVariant::Settled(0.02), StopVariant::Settled(0.01), StopVariant::EndTime],
                resolutions: vec![150, 600],
            }),
            _ => None,
        }
    }

    pub const PRESETS: &'static [&'static str] = &["quick", "full"];
}

/// One setting of the study: the overrides it applies to the base scene.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Setting {
    pub label: String,
    pub axis: Axis,
    /// The setting's value on an ordered axis (displacement bound, step fraction, skin, plate
    /// width, layer thickness, tolerance, ball particles); `None` otherwise.
    pub value: Option<f64>,
    /// `key.path=value` overrides, applied after the user's own `--set`s.
    pub overrides: Vec<String>,
}

/// The base scene a study varies: its text, origin and the user's overrides (the scene is
/// re-read from them for every setting, so each setting passes the scene's validation).
#[derive(Debug, Clone)]
pub struct Base {
    pub text: String,
    pub origin: String,
    pub overrides: Vec<String>,
    pub scene: Scene,
}

impl Base {
    pub fn load(path: &Path, overrides: &[String]) -> Result<Base> {
        let text = crate::files::read_text(path, "scene file", crate::files::SCENE_MAX_BYTES)?;
        let origin = path.display().to_string();
        let scene = Scene::from_toml_str(&text, &origin, overrides)?;
        Ok(Base { text, origin, overrides: overrides.to_vec(), scene })
    }

    /// The scene of `setting` with `replicas` replicas: the base's text, the user's overrides,
    /// then the setting's. The `energy` effect is added when the plate has no absorbing layer
    /// (the layer removes energy by design, so there is no conservation error to measure).
    pub fn scene_of(&self, setting: &Setting, replicas: u32) -> std::result::Result<Scene, SceneError> {
        let mut set = self.overrides.clone();
        set.extend(setting.overrides.iter().cloned());
        set.push(format!("run.replicas={replicas}"));
        let mut scene = Scene::from_toml_str(&self.text, &self.origin, &set)?;
        if !scene.effects.contains(&Effect::AbsorbingBoundary) && !scene.effects.contains(&Effect::Energy) {
            set.push(effects_override(&scene.effects, &[Effect::Energy], &[]));
            scene = Scene::from_toml_str(&self.text, &self.origin, &set)?;
        }
        scene.name = format!("{} [{}]", self.scene.name, setting.label);
        Ok(scene)
    }

    /// The inputs a setting's replicas are keyed by: the scene text, every override, and the
    /// adapter (wall times are part of the result).
    pub fn inputs_of(&self, setting: &Setting, replicas: u32, adapter: &str) -> String {
        format!(
            "# the inputs of this study setting; a study reuses its replicas only if they match\n{}\n# overrides\n{}\n{}\nrun.replicas={replicas}\n# adapter\n{adapter}\n",
            self.text,
            self.overrides.join("\n"),
            setting.overrides.join("\n")
        )
    }
}

/// `effects=[...]`: the base's effects with `add` added and `remove` removed.
fn effects_override(base: &[Effect], add: &[Effect], remove: &[Effect]) -> String {
    let mut names: Vec<&str> = base.iter().filter(|e| !remove.contains(e)).map(|e| e.name()).collect();
    for e in add {
        if !names.contains(&e.name()) {
            names.push(e.name());
        }
    }
    let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
    format!("effects=[{}]", quoted.join(", "))
}

/// A TOML number that reads back as the same f64.
fn num(x: f64) -> String {
    format!("{x:?}")
}

/// The `integrator` table of `kind` with the base's precision and skin.
fn integrator_override(base: &Scene, i: &Integrator) -> String {
    let tail = format!("precision = \"{}\", skin = {}", base.precision.name(), num(base.skin));
    match i {
        Integrator::Fixed { step_fraction } => {
            format!("integrator={{ kind = \"fixed\", step_fraction = {}, {tail} }}", num(*step_fraction))
        }
        Integrator::Adaptive { max_displacement, max_step_fraction } => format!(
            "integrator={{ kind = \"adaptive\", max_displacement = {}, max_step_fraction = {}, {tail} }}",
            num(*max_displacement),
            num(*max_step_fraction)
        ),
    }
}

fn describe_integrator(i: &Integrator) -> String {
    match i {
        Integrator::Fixed { step_fraction } => format!("fixed {step_fraction} T0"),
        Integrator::Adaptive { max_displacement, .. } => format!("adaptive {max_displacement} a"),
    }
}

/// The base's plate in ball diameters.
fn base_plate(s: &Scene) -> PlateVariant {
    let d = s.projectile.diameter_mm;
    PlateVariant { width_d: s.target.width_mm / d, thickness_d: s.target.thickness_mm / d }
}

/// The base's absorbing layer.
fn base_absorber(s: &Scene) -> AbsorberVariant {
    if !s.effects.contains(&Effect::AbsorbingBoundary) {
        return AbsorberVariant::Off;
    }
    match s.effect_params.absorbing_thickness {
        AbsorbThickness::Lattice(t) => AbsorberVariant::ThicknessA(t),
        // In a at the base's resolution, the value the study's axis takes.
        AbsorbThickness::Diameters(_) => {
            let units = crate::units::Units::from_scene(s);
            let d_a = units.from_mm(s.projectile.diameter_mm);
            AbsorberVariant::ThicknessA(s.effect_params.absorbing_thickness.in_a(d_a))
        }
    }
}

fn base_stop(s: &Scene) -> StopVariant {
    match s.run.stop {
        StopRule::Settled { tolerance, .. } => StopVariant::Settled(tolerance),
        StopRule::EndTime => StopVariant::EndTime,
    }
}

/// The `run` table of a stop rule, keeping the base's other run keys.
fn run_override(s: &Scene, stop: StopVariant) -> String {
    let mut keys = vec![format!("max_steps = {}", s.run.max_steps)];
    if let Some(e) = s.run.end_us {
        keys.push(format!("end_us = {}", num(e)));
    }
    if let Some(seed) = s.run.seed {
        keys.push(format!("seed = {seed}"));
    }
    match stop {
        StopVariant::EndTime => keys.push("stop = \"end_time\"".into()),
        StopVariant::Settled(t) => {
            keys.push("stop = \"settled\"".into());
            keys.push(format!("settle_tolerance = {}", num(t)));
            if let StopRule::Settled { window_us: Some(w), .. } = s.run.stop {
                keys.push(format!("settle_window_us = {}", num(w)));
            }
        }
    }
    format!("run={{ {} }}", keys.join(", "))
}

/// The settings of a study of `base` over `axes`: the base itself, each axis value that differs
/// from the base (one at a time), and the reference: the finest step of the step axes (the
/// base's if finer) and, with `has_f64` (the adapter has 64-bit floats and the scene's effects
/// allow the f64 state: see [`f64_allowed`]), the f64 state; all else the base's. A reference
/// equal to another setting marks that setting instead of running twice. f64 settings of the
/// precision axis are left out without `has_f64`.
pub fn settings(base: &Scene, axes: &Axes, has_f64: bool) -> Vec<Setting> {
    let pot = PotentialVariant { potential: base.model.potential, cutoff: base.model.cutoff };
    let mut out = vec![Setting {
        label: format!(
            "base ({} ball, {}, {}, {})",
            base.projectile.particles,
            describe_integrator(&base.integrator),
            pot.label(),
            base.precision.name()
        ),
        axis: Axis::Base,
        value: None,
        overrides: vec![],
    }];
    step_settings(&mut out, base, axes, has_f64);
    model_settings(&mut out, base, axes);
    geometry_settings(&mut out, base, axes);
    run_settings(&mut out, base, axes);
    reference_setting(&mut out, base, axes, has_f64);
    out
}

/// The adaptive integrator with bound `d` and the base's step cap (the default cap for a
/// fixed-step base).
fn adaptive_like(base: &Scene, d: f64) -> Integrator {
    let cap = match base.integrator {
        Integrator::Adaptive { max_step_fraction, .. } => max_step_fraction,
        Integrator::Fixed { .. } => crate::scene::schema::DEFAULT_MAX_STEP_FRACTION,
    };
    Integrator::Adaptive { max_displacement: d, max_step_fraction: cap }
}

/// The settings of the step and precision axes that differ from the base.
fn step_settings(out: &mut Vec<Setting>, base: &Scene, axes: &Axes, has_f64: bool) {
    let adaptive = |d: f64| adaptive_like(base, d);
    for &d in &axes.adaptive_bounds {
        if adaptive(d) != base.integrator {
            out.push(Setting {
                label: format!("adaptive step {d} a"),
                axis: Axis::AdaptiveStep,
                value: Some(d),
                overrides: vec![integrator_override(base, &adaptive(d))],
            });
        }
    }
    for &f in &axes.fixed_steps {
        let i = Integrator::Fixed { step_fraction: f };
        if i != base.integrator {
            out.push(Setting {
                label: format!("fixed step {f} T0"),
                axis: Axis::FixedStep,
                value: Some(f),
                overrides: vec![integrator_override(base, &i)],
            });
        }
    }
    for &p in &axes.precisions {
        if p != base.precision && (p == Precision::F32 || has_f64) {
            out.push(Setting {
                label: format!("{} state", p.name()),
                axis: Axis::Precision,
                value: None,
                overrides: vec![format!("integrator.precision=\"{}\"", p.name())],
            });
        }
    }
}

/// The settings of the potential and skin axes that differ from the base.
fn model_settings(out: &mut Vec<Setting>, base: &Scene, axes: &Axes) {
    let pot = PotentialVariant { potential: base.model.potential, cutoff: base.model.cutoff };
    for p in &axes.potentials {
        if *p != pot {
            out.push(Setting {
                label: p.label(),
                axis: Axis::Potential,
                value: Some(p.cutoff),
                overrides: vec![
                    format!("model.potential=\"{}\"", potential_name(p.potential)),
                    format!("model.cutoff={}", num(p.cutoff)),
                ],
            });
        }
    }
    for &k in &axes.skins {
        if k != base.skin {
            let label = if k == 0.0 { "skin 0 (cell gather)".to_string() } else { format!("skin {k} a") };
            out.push(Setting {
                label,
                axis: Axis::Skin,
                value: Some(k),
                overrides: vec![format!("integrator.skin={}", num(k))],
            });
        }
    }
}

/// The settings of the plate and absorbing-layer axes that differ from the base.
fn geometry_settings(out: &mut Vec<Setting>, base: &Scene, axes: &Axes) {
    let bp = base_plate(base);
    for p in &axes.plates {
        let same = (p.width_d - bp.width_d).abs() < 1e-9 && (p.thickness_d - bp.thickness_d).abs() < 1e-9;
        if !same {
            out.push(Setting {
                label: p.label(),
                axis: Axis::Plate,
                value: Some(p.width_d * p.width_d * p.thickness_d),
                overrides: vec![format!(
                    "target={{ metal = {:?}, width_diameters = {}, thickness_diameters = {} }}",
                    base.target.metal.name,
                    num(p.width_d),
                    num(p.thickness_d)
                )],
            });
        }
    }
    let ba = base_absorber(base);
    for a in &axes.absorbers {
        if *a == ba {
            continue;
        }
        let overrides = match a {
            AbsorberVariant::Off => vec![effects_override(&base.effects, &[], &[Effect::AbsorbingBoundary])],
            AbsorberVariant::ThicknessA(t) => {
                let p = &base.effect_params;
                vec![
                    effects_override(&base.effects, &[Effect::AbsorbingBoundary], &[]),
                    format!(
                        "effect_params.absorbing_boundary={{ thickness_a = {}, max_rate = {}, power = {} }}",
                        num(*t),
                        num(p.absorbing_max_rate),
                        num(p.absorbing_power)
                    ),
                ]
            }
        };
        let value = match a {
            AbsorberVariant::Off => Some(0.0),
            AbsorberVariant::ThicknessA(t) => Some(*t),
        };
        out.push(Setting { label: a.label(), axis: Axis::Absorber, value, overrides });
    }
}

/// The settings of the stop-rule and resolution axes that differ from the base.
fn run_settings(out: &mut Vec<Setting>, base: &Scene, axes: &Axes) {
    let bs = base_stop(base);
    for s in &axes.stops {
        if *s != bs {
            let value = match s {
                StopVariant::Settled(t) => Some(*t),
                StopVariant::EndTime => None,
            };
            out.push(Setting { label: s.label(), axis: Axis::Stop, value, overrides: vec![run_override(base, *s)] });
        }
    }
    for &n in &axes.resolutions {
        if n != base.projectile.particles {
            out.push(Setting {
                label: format!("{n} ball particles"),
                axis: Axis::Resolution,
                value: Some(n as f64),
                overrides: vec![format!("projectile.particles={n}")],
            });
        }
    }
}

/// The reference, added to `out` (or marked on the setting that is it already).
fn reference_setting(out: &mut Vec<Setting>, base: &Scene, axes: &Axes, has_f64: bool) {
    let adaptive = |d: f64| adaptive_like(base, d);
    // The reference: the finest step and the f64 state, at the base's resolution.
    let integrator = match axes.adaptive_bounds.iter().copied().reduce(f64::min) {
        Some(d) => match base.integrator {
            Integrator::Adaptive { max_displacement, .. } => adaptive(d.min(max_displacement)),
            Integrator::Fixed { .. } => adaptive(d),
        },
        None => match axes.fixed_steps.iter().copied().reduce(f64::min) {
            Some(f) => match base.integrator {
                Integrator::Fixed { step_fraction } => Integrator::Fixed { step_fraction: f.min(step_fraction) },
                _ => Integrator::Fixed { step_fraction: f },
            },
            None => base.integrator.clone(),
        },
    };
    let precision = if has_f64 { Precision::F64 } else { base.precision };
    let mut overrides = Vec::new();
    if integrator != base.integrator {
        overrides.push(integrator_override(base, &integrator));
    }
    if precision != base.precision {
        overrides.push(format!("integrator.precision=\"{}\"", precision.name()));
    }
    let label = format!(
        "reference ({} ball, {}, {})",
        base.projectile.particles,
        describe_integrator(&integrator),
        precision.name()
    );
    // A setting that is the reference already (same integrator and precision, all else the
    // base's): mark it instead of running it twice.
    let matches = |s: &Setting| match s.axis {
        Axis::Base => overrides.is_empty(),
        Axis::AdaptiveStep | Axis::FixedStep => precision == base.precision && s.overrides == overrides,
        Axis::Precision => integrator == base.integrator && s.overrides == overrides,
        _ => false,
    };
    if let Some(same) = out.iter_mut().find(|s| matches(s)) {
        same.axis = Axis::Reference;
        same.label = format!("{} = reference", same.label);
    } else {
        out.push(Setting { label, axis: Axis::Reference, value: None, overrides });
    }
}

/// Whether the base scene takes the f64 state (some effects correct the f32 state and refuse it).
pub fn f64_allowed(base: &Base) -> bool {
    let probe = Setting {
        label: "f64 probe".into(),
        axis: Axis::Precision,
        value: None,
        overrides: vec!["integrator.precision=\"f64\"".into()],
    };
    base.scene_of(&probe, *REPLICAS.start()).is_ok()
}

/// A setting ready to run: its scene (validated, set up once to check it fits) and inputs.
#[derive(Debug, Clone)]
pub struct Job {
    pub setting: Setting,
    pub scene: Scene,
    pub inputs: String,
    /// Where its replicas go: `OUT/runs/<hash of the inputs>`.
    pub dir: PathBuf,
    /// Particles of its set-up (ball + plate).
    pub particles: u64,
    /// The LJ bond period T0, µs (what a fixed step is a fraction of).
    pub t0_us: f64,
}

/// The scene of every setting, each checked by the scene's validation (an error names the
/// setting, the key and the allowed range) and by a set-up, before anything runs.
pub fn jobs(base: &Base, settings: &[Setting], replicas: u32, adapter: &str, out: &Path) -> Result<Vec<Job>> {
    if !REPLICAS.contains(&replicas) {
        return Err(Error::Scene(SceneError {
            origin: "--replicas".into(),
            line_col: None,
            key: Some("run.replicas".into()),
            message: format!(
                "{replicas} replicas per setting: allowed [{}, {}] (a setting needs an error bar)",
                REPLICAS.start(),
                REPLICAS.end()
            ),
        }));
    }
    settings
        .iter()
        .map(|s| {
            let named = |mut e: SceneError| {
                e.message = format!("{} (in the study's setting `{}`)", e.message, s.label);
                Error::Scene(e)
            };
            let scene = base.scene_of(s, replicas).map_err(named)?;
            let st = setup::build(&scene).map_err(named)?;
            let inputs = base.inputs_of(s, replicas, adapter);
            let dir = out.join("runs").join(format!("{:016x}", fnv1a(&inputs)));
            let particles = (st.info.ball_particles + st.info.plate_particles) as u64;
            let t0_us = st.info.lj_period * crate::units::Units::from_scene(&scene).tau_s * 1e6;
            Ok(Job { setting: s.clone(), scene, inputs, dir, particles, t0_us })
        })
        .collect()
}

/// FNV-1a, 64 bits: the folder name of a setting's inputs (the inputs are in the folder in
/// full, so a collision is detected by their text, never reused).
fn fnv1a(s: &str) -> u64 {
    s.bytes().fold(0xcbf29ce484222325u64, |h, b| (h ^ b as u64).wrapping_mul(0x100000001b3))
}

/// One replica's figures.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Rep {
    pub index: u32,
    pub h_over_d: f64,
    pub front_over_d: f64,
    pub settled: bool,
    /// Largest |E(t) − E(0)| / KE(0) (NaN with the absorbing layer).
    pub energy_error: f64,
    pub steps: u64,
    pub simulated_us: f64,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub particles: u64,
    /// Run now (false: reused from the study's folder).
    pub ran: bool,
}

/// What one setting gave: its replicas, or why it failed.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SettingResult {
    pub setting: Setting,
    /// B and κ of its replicas (None when it failed, or for κ, when the scene gives energy_j).
    pub b: Option<f64>,
    pub kappa: Option<f64>,
    pub reps: Vec<Rep>,
    pub failure: Option<String>,
}

/// Largest |E(t) − E(0)| / KE(0) from the rows (time, kinetic, total) of energy.csv.
pub fn energy_error_of(rows: &[(f64, f64, f64)]) -> Option<f64> {
    let &(_, ke0, e0) = rows.first()?;
    if !(ke0 > 0.0) {
        return None;
    }
    rows.iter().map(|&(_, _, e)| (e - e0).abs() / ke0).reduce(f64::max)
}

/// The (time, kinetic, total) rows of an energy.csv.
fn read_energy_csv(path: &Path) -> Option<Vec<(f64, f64, f64)>> {
    let text = crate::files::read_text(path, "energy table", crate::files::TABLE_MAX_BYTES).ok()?;
    text.lines()
        .skip(1)
        .map(|l| {
            let f: Vec<f64> = l.split(',').map(|x| x.trim().parse().unwrap_or(f64::NAN)).collect();
            (f.len() >= 4).then(|| (f[0], f[1], f[3]))
        })
        .collect()
}

/// Runs every job's replicas in order (reusing finished replicas from its folder, unless
/// `fresh`, which removes the folder of each setting before running it). A setting that fails
/// (unstable, too large) is recorded, not fatal; any other error is.
/// `on_event(job index, replica event)` reports progress.
pub fn run_all(
    ctx: Arc<GpuContext>,
    jobs: &[Job],
    checkpoint_every_us: Option<f64>,
    fresh: bool,
    mut on_event: impl FnMut(usize, crate::replicas::Event<'_>),
) -> Result<Vec<SettingResult>> {
    let mut results = Vec::with_capacity(jobs.len());
    for (i, job) in jobs.iter().enumerate() {
        if fresh && job.dir.exists() {
            std::fs::remove_dir_all(&job.dir).map_err(|source| Error::Write { path: job.dir.clone(), source })?;
        }
        let opts = crate::replicas::RunOptions { checkpoint_every_us, ..Default::default() };
        let set = crate::replicas::run_replicas_with(ctx.clone(), &job.scene, Some(&job.dir), &job.inputs, opts, |e| {
            on_event(i, e)
        });
        match set {
            Ok(set) => {
                crate::report::forget_inputs(&job.dir)?;
                crate::report::write_replica_set(&job.dir, &set)?;
                crate::files::write_atomic(&job.dir.join("inputs.txt"), job.inputs.as_bytes())?;
                let absorbing = job.scene.effects.contains(&Effect::AbsorbingBoundary);
                let reps = set
                    .runs
                    .iter()
                    .map(|r| {
                        let s = &r.summary;
                        let energy_error = if absorbing {
                            f64::NAN
                        } else {
                            read_energy_csv(&crate::replicas::replica_dir(&job.dir, r.index).join("energy.csv"))
                                .and_then(|rows| energy_error_of(&rows))
                                .unwrap_or(f64::NAN)
                        };
                        Rep {
                            index: r.index,
                            h_over_d: s.h_over_d,
                            front_over_d: s.front_over_d,
                            settled: s.settled,
                            energy_error,
                            steps: s.steps,
                            simulated_us: s.simulated_us,
                            wall_s: s.wall_s,
                            particle_steps_per_s: s.particle_steps_per_s,
                            particles: (s.ball_particles + s.plate_particles) as u64,
                            ran: !r.reused,
                        }
                    })
                    .collect();
                results.push(SettingResult {
                    setting: job.setting.clone(),
                    b: Some(set.summary.b),
                    kappa: set.summary.kappa,
                    reps,
                    failure: None,
                });
            }
            Err(e @ (Error::Unstable { .. } | Error::TooLarge { .. } | Error::Unsupported(_))) => {
                results.push(SettingResult {
                    setting: job.setting.clone(),
                    b: None,
                    kappa: None,
                    reps: vec![],
                    failure: Some(e.to_string()),
                })
            }
            Err(e) => return Err(e),
        }
    }
    Ok(results)
}

/// What the study's folder already holds of a job: its finished replicas' steps, simulated µs
/// and wall seconds (a replica folder whose inputs match).
pub fn measured_in_folder(job: &Job) -> Vec<(u64, f64, f64)> {
    let n = job.scene.run.replicas;
    (0..n)
        .filter_map(|k| {
            let offset = setup::impact_offset(&job.scene, k);
            let key = crate::replicas::replica_key(&job.inputs, k, n, offset);
            let (s, _) = crate::replicas::load_finished(&crate::replicas::replica_dir(&job.dir, k), &key)?;
            Some((s.steps, s.simulated_us, s.wall_s))
        })
        .collect()
}

/// The base's own step axis and value (the base is a point of that axis's convergence).
pub fn base_step(base: &Scene) -> (Axis, f64) {
    match base.integrator {
        Integrator::Adaptive { max_displacement, .. } => (Axis::AdaptiveStep, max_displacement),
        Integrator::Fixed { step_fraction } => (Axis::FixedStep, step_fraction),
    }
}

/// The dry run's estimate of one setting.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EstimateRow {
    pub label: String,
    pub particles: u64,
    /// Replicas already in the study's folder, of the set's.
    pub finished: u32,
    pub replicas: u32,
    pub steps: Option<f64>,
    pub s_per_replica: Option<f64>,
    /// Where the figure comes from: "measured" (this setting's finished replicas) or "model"
    /// (the base's steps and rate scaled by the cost model).
    pub source: &'static str,
}

impl EstimateRow {
    /// Seconds of the replicas still to run.
    pub fn s_left(&self) -> Option<f64> {
        self.s_per_replica.map(|s| s * (self.replicas - self.finished) as f64)
    }
}

/// The cost model's steps of `job` from the base's measured steps and simulated time: the
/// steps scale as the adaptive bound's inverse, a fixed step takes the base's simulated time
/// over the step, the end-time rule runs to the end time, and a finer ball takes N^(1/3) more
/// steps (the same bound in a, a smaller a).
fn model_steps(base: &Job, job: &Job, base_steps: f64, base_us: f64) -> f64 {
    let mut steps = base_steps;
    let mut us = base_us;
    if let (StopRule::Settled { .. }, StopRule::EndTime) = (&base.scene.run.stop, &job.scene.run.stop) {
        let end = job.scene.run.end_us.unwrap_or(base_us);
        steps *= end / base_us.max(1e-9);
        us = end;
    }
    match (&base.scene.integrator, &job.scene.integrator) {
        (Integrator::Adaptive { max_displacement: db, .. }, Integrator::Adaptive { max_displacement: d, .. }) => {
            steps *= db / d
        }
        (_, Integrator::Fixed { step_fraction }) => steps = us / (step_fraction * job.t0_us),
        _ => {}
    }
    let (nb, n) = (base.scene.projectile.particles as f64, job.scene.projectile.particles as f64);
    steps * (n / nb).cbrt()
}

/// The study's cost before it runs: each setting's replicas from what the study's folder
/// holds (its own finished replicas, or the base's scaled by the cost model), at `rate`
/// particle-steps/s (default: the base's measured rate). With nothing measured and no rate,
/// the rows have no figure.
pub fn estimate(jobs: &[Job], rate: Option<f64>) -> Vec<EstimateRow> {
    let measured: Vec<Vec<(u64, f64, f64)>> = jobs.iter().map(measured_in_folder).collect();
    let base = jobs.iter().position(|j| j.setting.axis == Axis::Base);
    let mean = |v: &[(u64, f64, f64)], g: fn(&(u64, f64, f64)) -> f64| {
        (!v.is_empty()).then(|| v.iter().map(g).sum::<f64>() / v.len() as f64)
    };
    let base_m = base.map(|i| &measured[i]);
    let base_steps = base_m.and_then(|m| mean(m, |x| x.0 as f64));
    let base_us = base_m.and_then(|m| mean(m, |x| x.1));
    let base_wall = base_m.and_then(|m| mean(m, |x| x.2));
    let rate = rate.or_else(|| {
        let i = base?;
        Some(base_steps? * jobs[i].particles as f64 / base_wall?).filter(|r| r.is_finite() && *r > 0.0)
    });
    jobs.iter()
        .zip(&measured)
        .map(|(job, m)| {
            let replicas = job.scene.run.replicas;
            let own_steps = mean(m, |x| x.0 as f64);
            let (steps, source) = match (own_steps, base, base_steps, base_us) {
                (Some(s), _, _, _) => (Some(s), "measured"),
                (None, Some(b), Some(bs), Some(bu)) => (Some(model_steps(&jobs[b], job, bs, bu)), "model"),
                _ => (None, "model"),
            };
            let s_per_replica = match (mean(m, |x| x.2), steps, rate) {
                (Some(w), _, _) => Some(w),
                (None, Some(s), Some(q)) => Some(s * job.particles as f64 / q),
                _ => None,
            };
            EstimateRow {
                label: job.setting.label.clone(),
                particles: job.particles,
                finished: m.len() as u32,
                replicas,
                steps,
                s_per_replica,
                source,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "[projectile]\nmetal = \"copper\"\nparticles = 300\nspeed_m_s = 1046\n[integrator]\nmax_displacement = 0.04\n[run]\nend_us = 800\n";

    fn base() -> Base {
        let scene = Scene::from_toml_str(TEXT, "<inline>", &[]).expect("a valid scene");
        Base { text: TEXT.into(), origin: "<inline>".into(), overrides: vec![], scene }
    }

    #[test]
    fn the_quick_preset_varies_one_axis_at_a_time_and_the_reference_is_finest() {
        let b = base();
        let axes = Axes::preset("quick").unwrap();
        let s = settings(&b.scene, &axes, true);
        let count = |a: Axis| s.iter().filter(|x| x.axis == a).count();
        assert_eq!(s[0].axis, Axis::Base);
        assert_eq!(count(Axis::AdaptiveStep), 2, "0.04 a is the base");
        assert_eq!(count(Axis::Stop), 1, "settled within 0.02 is the base");
        assert_eq!(count(Axis::Reference), 1);
        assert_eq!(s.len(), 5);
        let r = s.iter().find(|x| x.axis == Axis::Reference).unwrap();
        let rs = b.scene_of(r, 4).unwrap();
        assert_eq!(rs.integrator, Integrator::Adaptive { max_displacement: 0.02, max_step_fraction: 0.05 });
        assert_eq!(rs.precision, Precision::F64);
        assert_eq!(rs.projectile.particles, 300);
        assert_eq!(rs.run.replicas, 4);
        // Each setting's scene differs from the base's in its own axis only.
        let bs = b.scene_of(&s[0], 4).unwrap();
        for x in &s[1..] {
            let xs = b.scene_of(x, 4).unwrap_or_else(|e| panic!("{}: {e}", x.label));
            let diffs = [
                xs.integrator != bs.integrator,
                xs.precision != bs.precision,
                xs.skin != bs.skin,
                xs.model != bs.model,
                xs.target != bs.target,
                xs.effects != bs.effects || xs.effect_params != bs.effect_params,
                xs.run != bs.run,
                xs.projectile != bs.projectile,
            ];
            let n = diffs.iter().filter(|&&d| d).count();
            let expected = if x.axis == Axis::Reference { 2 } else { 1 };
            assert_eq!(n, expected, "{} changes {n} things: {diffs:?}", x.label);
        }
    }

    #[test]
    fn every_axis_of_the_full_preset_makes_a_valid_scene() {
        let b = base();
        let s = settings(&b.scene, &Axes::preset("full").unwrap(), true);
        for a in Axis::ALL {
            assert!(s.iter().any(|x| x.axis == a), "no setting on the axis {}", a.name());
        }
        for x in &s {
            let sc = b.scene_of(x, 8).unwrap_or_else(|e| panic!("{}: {e}", x.label));
            match x.axis {
                Axis::Plate => assert!(
                    sc.target.width_mm != b.scene.target.width_mm
                        || sc.target.thickness_mm != b.scene.target.thickness_mm
                ),
                Axis::Absorber if x.value == Some(0.0) => {
                    assert!(!sc.effects.contains(&Effect::AbsorbingBoundary));
                    assert!(sc.effects.contains(&Effect::Energy), "the energy error is measured without the layer");
                }
                Axis::Absorber => {
                    assert_eq!(sc.effect_params.absorbing_thickness, AbsorbThickness::Lattice(x.value.unwrap()))
                }
                Axis::Stop if x.value.is_none() => assert_eq!(sc.run.stop, StopRule::EndTime),
                Axis::Skin => assert_eq!(sc.skin, x.value.unwrap()),
                _ => {}
            }
            assert_eq!(sc.run.end_us, Some(800.0));
        }
    }

    #[test]
    fn without_f64_the_reference_is_the_finest_f32_setting() {
        let mut axes = Axes::preset("quick").unwrap();
        axes.precisions = vec![Precision::F32, Precision::F64];
        let s = settings(&base().scene, &axes, false);
        assert!(s.iter().all(|x| !x.overrides.iter().any(|o| o.contains("f64"))));
        let r: Vec<&Setting> = s.iter().filter(|x| x.axis == Axis::Reference).collect();
        assert_eq!(r.len(), 1);
        assert!(r[0].label.starts_with("adaptive step 0.02 a"), "{}", r[0].label);
    }

    #[test]
    fn out_of_range_values_are_refused_with_the_setting_key_and_range() {
        let b = base();
        assert!(f64_allowed(&b));
        let mut fixed = b.clone();
        fixed.overrides = vec!["effects=[\"fixed_base\"]".into()];
        fixed.scene = Scene::from_toml_str(TEXT, "<inline>", &fixed.overrides).unwrap();
        assert!(!f64_allowed(&fixed), "fixed_base corrects the f32 state");
        let dir = std::env::temp_dir();
        let mut axes = Axes::preset("quick").unwrap();
        axes.adaptive_bounds = vec![0.9];
        let s = settings(&b.scene, &axes, true);
        let e = jobs(&b, &s, 4, "cpu", &dir).unwrap_err().to_string();
        assert!(e.contains("max_displacement") && e.contains("(0, 0.5]") && e.contains("adaptive step 0.9"), "{e}");
        axes.adaptive_bounds = vec![];
        axes.plates = vec![PlateVariant { width_d: 4.0, thickness_d: 0.5 }];
        let s = settings(&b.scene, &axes, true);
        let e = jobs(&b, &s, 4, "cpu", &dir).unwrap_err().to_string();
        assert!(e.contains("thinner than the ball") && e.contains("plate 4×0.5 d"), "{e}");
        let e = jobs(&b, &s[..1], 1, "cpu", &dir).unwrap_err().to_string();
        assert!(e.contains("--replicas") && e.contains("[2, 64]"), "{e}");
    }

    #[test]
    fn variants_parse_and_refuse_bad_input() {
        let p: PotentialVariant = "shifted-2.5".parse().unwrap();
        assert_eq!(p, PotentialVariant { potential: Potential::Shifted, cutoff: 2.5 });
        assert!("cut-2.1".parse::<PotentialVariant>().unwrap_err().contains("truncated"));
        assert!("truncated-9".parse::<PotentialVariant>().unwrap_err().contains("[1.2, 4.0]"));
        assert_eq!("5x3".parse::<PlateVariant>().unwrap(), PlateVariant { width_d: 5.0, thickness_d: 3.0 });
        assert!("5".parse::<PlateVariant>().is_err());
        assert_eq!("off".parse::<AbsorberVariant>().unwrap(), AbsorberVariant::Off);
        assert_eq!("8".parse::<AbsorberVariant>().unwrap(), AbsorberVariant::ThicknessA(8.0));
        assert_eq!("settled-0.01".parse::<StopVariant>().unwrap(), StopVariant::Settled(0.01));
        assert_eq!("end_time".parse::<StopVariant>().unwrap(), StopVariant::EndTime);
        assert!("settled".parse::<StopVariant>().is_err());
    }

    #[test]
    fn energy_error_is_relative_to_the_initial_kinetic_energy() {
        let rows = [(0.0, 10.0, -40.0), (1.0, 6.0, -39.9), (2.0, 5.0, -40.2)];
        assert!((energy_error_of(&rows).unwrap() - 0.02).abs() < 1e-12);
        assert!(energy_error_of(&[]).is_none());
    }

    #[test]
    fn inputs_name_the_setting_and_the_adapter() {
        let b = base();
        let s = settings(&b.scene, &Axes::preset("quick").unwrap(), true);
        let a = b.inputs_of(&s[1], 4, "gpu A");
        assert_ne!(a, b.inputs_of(&s[2], 4, "gpu A"));
        assert_ne!(a, b.inputs_of(&s[1], 4, "gpu B"));
        assert_ne!(a, b.inputs_of(&s[1], 8, "gpu A"));
    }
}
