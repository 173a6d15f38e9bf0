//! Walks the parsed tree, checks every key against [`super::schema`] and builds the [`Scene`].

use std::ops::Range as ByteRange;
use std::path::PathBuf;

use super::metals::{self, KGF_MM2_TO_PA};
use super::overrides::SET_ORIGIN;
use super::schema::{self as s, fmt_num, Range};
use super::suggest::{closest, did_you_mean, list};
use super::tree::{line_col, Node, Val};
use super::*;

mod effect_keys;
mod materials;
mod numerics;
mod output;

pub use effect_keys::ParamTable;
use effect_keys::{effect_item, effect_params, effects};
pub(crate) use materials::sound_speed_m_s;
use materials::{projectile, target, user_metals};
use numerics::{default_kappa_warning, integrator, measure, model, run};
use output::{output, render};

/// Where errors point: the file's name and text (for line and column).
pub(crate) struct Ctx<'a> {
    pub origin: &'a str,
    pub text: &'a str,
}

impl Ctx<'_> {
    fn error(&self, from_set: bool, span: Option<&ByteRange<usize>>, key: &str, message: String) -> SceneError {
        if from_set {
            SceneError { origin: SET_ORIGIN.to_string(), line_col: None, key: Some(key.to_string()), message }
        } else {
            SceneError {
                origin: self.origin.to_string(),
                line_col: span.map(|s| line_col(self.text, s.start)),
                key: Some(key.to_string()),
                message,
            }
        }
    }

    /// An error about `node`'s value.
    fn at(&self, node: &Node, key: &str, message: String) -> SceneError {
        self.error(node.from_set, node.span.as_ref().or(node.key_span.as_ref()), key, message)
    }

    /// An error about `node`'s key (unknown, not allowed here, ...).
    fn at_key(&self, node: &Node, key: &str, message: String) -> SceneError {
        self.error(node.from_set, node.key_span.as_ref().or(node.span.as_ref()), key, message)
    }
}

/// One table of the scene, with its dotted path.
struct Sec<'a> {
    ctx: &'a Ctx<'a>,
    /// `projectile`, `metals.foo`; "" for the root.
    path: String,
    /// The table's node (None when the table is absent).
    node: Option<&'a Node>,
    entries: &'a [(String, Node)],
}

impl<'a> Sec<'a> {
    fn full(&self, key: &str) -> String {
        if self.path.is_empty() {
            key.to_string()
        } else {
            format!("{}.{key}", self.path)
        }
    }

    fn header(&self) -> String {
        if self.path.is_empty() {
            "at the top level".to_string()
        } else {
            format!("in [{}]", self.path)
        }
    }

    fn get(&self, key: &str) -> Option<&'a Node> {
        self.entries.iter().find(|(k, _)| k == key).map(|(_, n)| n)
    }

    /// The sub-table `key` (empty when absent).
    fn sub(&self, key: &str) -> Result<Sec<'a>, SceneError> {
        let path = self.full(key);
        match self.get(key) {
            None => Ok(Sec { ctx: self.ctx, path, node: None, entries: &[] }),
            Some(node) => match node.entries() {
                Some(entries) => Ok(Sec { ctx: self.ctx, path, node: Some(node), entries }),
                None => Err(self.ctx.at(
                    node,
                    &path,
                    format!("expected a table ([{path}]), found {} {}", node.type_name(), node.show()),
                )),
            },
        }
    }

    /// Refuses keys not in `allowed`, suggesting the closest allowed one.
    fn check_keys(&self, allowed: &[&str]) -> Result<(), SceneError> {
        for (key, node) in self.entries {
            if !allowed.contains(&key.as_str()) {
                return Err(self.ctx.at_key(
                    node,
                    &self.full(key),
                    format!(
                        "unknown key `{key}` {}{} (allowed: {})",
                        self.header(),
                        did_you_mean(key, allowed, "`"),
                        list(allowed, "`")
                    ),
                ));
            }
        }
        Ok(())
    }

    /// A missing required key: points at the table's header when there is one.
    fn missing(&self, key: &str, hint: &str) -> SceneError {
        let message = if self.node.is_none() && !self.path.is_empty() {
            format!("missing required key `{key}`: the [{}] table is missing ({hint})", self.path)
        } else {
            format!("missing required key `{key}` {} ({hint})", self.header())
        };
        match self.node {
            Some(n) => self.ctx.at_key(n, &self.full(key), message),
            None => self.ctx.error(false, None, &self.full(key), message),
        }
    }

    fn required<T>(&self, value: Option<T>, key: &str, hint: &str) -> Result<T, SceneError> {
        value.ok_or_else(|| self.missing(key, hint))
    }

    /// A number in `range` (integers accepted for floats).
    fn num(&self, key: &str, range: &Range) -> Result<Option<f64>, SceneError> {
        let Some(node) = self.get(key) else {
            return Ok(None);
        };
        let Some(x) = node.as_f64() else {
            return Err(self.ctx.at(
                node,
                &self.full(key),
                format!("expected a number {}, found {} {}", range.phrase(), node.type_name(), node.show()),
            ));
        };
        if !x.is_finite() || !range.contains(x) {
            return Err(self.ctx.at(
                node,
                &self.full(key),
                format!("{} is out of range: allowed {range}", node.show()),
            ));
        }
        Ok(Some(x))
    }

    /// A whole number in `range` (a float with no fractional part, like `1e6`, is accepted).
    fn int(&self, key: &str, range: &Range) -> Result<Option<u64>, SceneError> {
        let Some(node) = self.get(key) else {
            return Ok(None);
        };
        let whole = match node.val {
            Val::Int(_) => true,
            Val::Float(x) => x.is_finite() && x.fract() == 0.0,
            _ => false,
        };
        if !whole {
            return Err(self.ctx.at(
                node,
                &self.full(key),
                format!("expected a whole number {}, found {} {}", range.phrase(), node.type_name(), node.show()),
            ));
        }
        let x = self.num(key, range)?.unwrap_or(0.0);
        Ok(Some(x as u64))
    }

    fn string(&self, key: &str) -> Result<Option<(&'a str, &'a Node)>, SceneError> {
        let Some(node) = self.get(key) else {
            return Ok(None);
        };
        match &node.val {
            Val::Str(v) => Ok(Some((v.as_str(), node))),
            _ => Err(self.ctx.at(
                node,
                &self.full(key),
                format!("expected a string, found {} {}", node.type_name(), node.show()),
            )),
        }
    }

    /// One of `allowed`; `what` names it in the message ("integrator kind").
    fn choice(
        &self,
        key: &str,
        allowed: &[&'static str],
        what: &str,
    ) -> Result<Option<(&'static str, &'a Node)>, SceneError> {
        let Some((v, node)) = self.string(key)? else {
            return Ok(None);
        };
        match allowed.iter().find(|&&a| a == v) {
            Some(&a) => Ok(Some((a, node))),
            None => Err(self.ctx.at(
                node,
                &self.full(key),
                format!("unknown {what} {v:?}{} (allowed: {})", did_you_mean(v, allowed, "\""), list(allowed, "\"")),
            )),
        }
    }

    /// Refuses giving both `a` and `b`; points at the one written later.
    fn at_most_one(&self, a: &str, b: &str) -> Result<(), SceneError> {
        if let (Some(na), Some(nb)) = (self.get(a), self.get(b)) {
            let later_is_b = match (&na.key_span, &nb.key_span) {
                (Some(sa), Some(sb)) => sb.start >= sa.start,
                (Some(_), None) => true,
                (None, Some(_)) => false,
                (None, None) => true,
            };
            let (key, node) = if later_is_b { (b, nb) } else { (a, na) };
            return Err(self.ctx.at_key(
                node,
                &self.full(key),
                format!("give either `{}` or `{}`, not both", self.full(a), self.full(b)),
            ));
        }
        Ok(())
    }

    /// Refuses `key` when present, with `why`.
    fn forbid(&self, key: &str, why: &str) -> Result<(), SceneError> {
        match self.get(key) {
            Some(node) => Err(self.ctx.at_key(node, &self.full(key), why.to_string())),
            None => Ok(()),
        }
    }
}

/// Builds and checks the whole scene.
pub(crate) fn scene(ctx: &Ctx<'_>, root: &Node, default_name: String) -> Result<Scene, SceneError> {
    let root = Sec { ctx, path: String::new(), node: Some(root), entries: root.entries().unwrap_or(&[]) };
    root.check_keys(s::ROOT_KEYS)?;

    let name = match root.string("name")? {
        Some((n, node)) if n.trim().is_empty() => {
            return Err(ctx.at(node, "name", "must not be empty (it names reports and output folders)".into()));
        }
        Some((n, _)) => n.to_string(),
        None => default_name,
    };
    let description = root.string("description")?.map_or(String::new(), |(d, _)| d.to_string());

    let user_metals = user_metals(&root)?;
    let projectile = projectile(&root, &user_metals)?;
    let target = target(&root, &user_metals, &projectile)?;
    let (model, kappa_defaulted) = model(&root)?;
    let integrator = integrator(&root)?;
    let precision = match root.sub("integrator")?.choice("precision", s::PRECISIONS, "precision")? {
        Some(("f64", _)) => Precision::F64,
        _ => Precision::F32,
    };
    let skin = root.sub("integrator")?.num("skin", &s::SKIN)?.unwrap_or(s::DEFAULT_SKIN);
    let run = run(&root)?;
    let measure = measure(&root, projectile.angle_deg)?;
    let effects = effects(&root)?;
    let effect_params = effect_params(&root, &effects)?;
    if let (Integrator::Fixed { .. }, Some(item)) = (&integrator, effect_item(&root, Effect::AdaptiveStep)) {
        return Err(ctx.at(
            item,
            "effects",
            "effect \"adaptive_step\" conflicts with integrator.kind = \"fixed\"; drop one (kind = \"adaptive\" names the effect by itself)".into(),
        ));
    }
    if projectile.metal.name != target.metal.name {
        if let Some(item) = effect_item(&root, Effect::Ejecta) {
            return Err(ctx.at(
                item,
                "effects",
                format!(
                    "effect \"ejecta\" is not available with two metals (ball {}, plate {}): its sums count particles and add velocities, which gives no mass or momentum when ball and plate particles differ in mass; drop the effect, or use one metal",
                    projectile.metal.name, target.metal.name
                ),
            ));
        }
    }
    if precision == Precision::F64 {
        // This effect corrects the f32 positions and velocities after a Verlet half, which the
        // f64 state would overwrite on the next step (absorbing_boundary has an f64 stage).
        for e in [Effect::FixedBase] {
            if let Some(item) = effect_item(&root, e) {
                return Err(ctx.at(
                    item,
                    "effects",
                    format!(
                        "effect \"{}\" is not available with integrator.precision = \"f64\" (it corrects the f32 state, which the f64 state would overwrite); use precision = \"f32\" or drop the effect",
                        e.name()
                    ),
                ));
            }
        }
    }
    let output = output(&root)?;
    let render = render(&root)?;

    let mut warnings = Vec::new();
    let c_l = sound_speed_m_s(&projectile, &target, &model);
    if projectile.speed_m_s > c_l {
        let advice = match integrator {
            Integrator::Fixed { .. } => "use the adaptive integrator (integrator.kind = \"adaptive\")",
            Integrator::Adaptive { .. } => "keep the adaptive integrator",
        };
        warnings.push(format!(
            "projectile.speed_m_s = {} m/s is above the model's longitudinal sound speed c_l = {:.0} m/s (Mach {:.2}): the impact is supersonic in the model; {advice}.",
            fmt_num(projectile.speed_m_s),
            c_l,
            projectile.speed_m_s / c_l
        ));
    }
    if let Some(w) = default_kappa_warning(kappa_defaulted, projectile.particles) {
        warnings.push(w);
    }
    if let (Some(mixing), true) = (model.mixing, projectile.metal.name == target.metal.name) {
        warnings.push(format!(
            "model.mixing = \"{}\" has no effect: ball and plate are both {}, so every bond has the same energy (the rule mixes two metals' bond energies).",
            mixing.name(),
            target.metal.name
        ));
    }
    if u64::from(measure.sample_every) > run.max_steps {
        warnings.push(format!(
            "measure.sample_every = {} is larger than run.max_steps = {}: no depth sample will be taken before the step limit.",
            measure.sample_every, run.max_steps
        ));
    }

    let mut scene = Scene {
        name,
        description,
        origin: ctx.origin.to_string(),
        projectile,
        target,
        model,
        integrator,
        precision,
        skin,
        run,
        measure,
        effects,
        effect_params,
        output,
        render,
        warnings,
    };
    meaningful(&scene).map_err(|(key, message)| locate(ctx, &root, key, message))?;
    let oblique = oblique_warnings(&scene);
    scene.warnings.extend(oblique);
    Ok(scene)
}

/// The warnings of an oblique scene: the axial probe at an angle, and a crater that may reach
/// the absorbing layer (or the plate's edge) downrange. The reach is estimated as the ball's
/// radius plus the distance d tan(angle) it travels downrange while it goes one diameter deep.
fn oblique_warnings(scene: &Scene) -> Vec<String> {
    let p = &scene.projectile;
    let mut out = Vec::new();
    if p.angle_deg == 0.0 {
        return out;
    }
    if scene.measure.depth_probe == DepthProbe::Axis {
        out.push(format!(
            "measure.depth_probe = \"axis\" at projectile.angle_deg = {}: the column through the plate's centre need not pass through the crater's deepest point (the default at an angle is \"map\").",
            fmt_num(p.angle_deg)
        ));
    }
    let d = p.diameter_mm;
    let reach = d * (0.5 + p.angle_deg.to_radians().tan());
    let (edge, what) = if scene.has_effect(Effect::AbsorbingBoundary) {
        let a_mm = crate::units::Units::from_scene(scene).a_m * 1e3;
        let layer = scene.effect_params.absorbing_thickness.in_a(d / a_mm) * a_mm;
        (0.5 * scene.target.width_mm - layer, "the absorbing layer's inner edge")
    } else {
        (0.5 * scene.target.width_mm, "the plate's edge")
    };
    if reach > edge {
        let need = 2.0 * (reach + 0.5 * scene.target.width_mm - edge) / d;
        out.push(format!(
            "at projectile.angle_deg = {} the crater may reach {what}: going one diameter deep the ball also travels d tan(angle) downrange, about {:.1} mm from the centre, beyond {:.1} mm; a plate with target.width_diameters >= {:.1} keeps it clear.",
            fmt_num(p.angle_deg),
            reach,
            edge,
            need
        ));
    }
    out
}

/// An error about the dotted `key`, at its line where the scene names it.
fn locate(ctx: &Ctx<'_>, root: &Sec<'_>, key: &str, message: String) -> SceneError {
    let parts: Vec<&str> = key.split('.').collect();
    let mut sec = Ok(Sec { ctx: root.ctx, path: root.path.clone(), node: root.node, entries: root.entries });
    for p in &parts[..parts.len() - 1] {
        sec = sec.and_then(|s| s.sub(p));
    }
    match sec.ok().and_then(|s| s.get(parts[parts.len() - 1])) {
        Some(node) => ctx.at(node, key, message),
        None => SceneError { origin: ctx.origin.to_string(), line_col: None, key: Some(key.to_string()), message },
    }
}

/// The first of `keys` present in `sec` (or the first key when none is).
fn given<'a>(sec: &Sec<'a>, keys: &[&'static str]) -> (&'static str, Option<&'a Node>) {
    for &k in keys {
        if let Some(n) = sec.get(k) {
            return (k, Some(n));
        }
    }
    (keys.first().copied().unwrap_or(""), None)
}

fn position(sec: &Sec<'_>, key: &str, node: Option<&Node>, message: String) -> SceneError {
    match node {
        Some(n) => sec.ctx.at(n, &sec.full(key), message),
        None => sec.ctx.error(false, None, &sec.full(key), message),
    }
}

/// A list of `n` numbers, each in `range`.
fn numbers(sec: &Sec<'_>, key: &str, n: usize, range: &Range) -> Result<Option<Vec<f64>>, SceneError> {
    let Some(node) = sec.get(key) else {
        return Ok(None);
    };
    let bad = |what: String| sec.ctx.at(node, &sec.full(key), what);
    let Val::Array(items) = &node.val else {
        return Err(bad(format!("expected a list of {n} numbers, found {} {}", node.type_name(), node.show())));
    };
    if items.len() != n {
        return Err(bad(format!("expected a list of {n} numbers, found {} items", items.len())));
    }
    let mut out = Vec::with_capacity(n);
    for item in items {
        match item.as_f64() {
            Some(x) if x.is_finite() && range.contains(x) => out.push(x),
            Some(_) => return Err(bad(format!("{} is out of range: allowed {range}", item.show()))),
            None => return Err(bad(format!("expected numbers, found {} {}", item.type_name(), item.show()))),
        }
    }
    Ok(Some(out))
}

/// The most kinetic energy per ball particle a scene may bring, E: B / (2 kappa) in the
/// paper's terms. The binding energy is about 7.9 E per particle and the paper's campaign
/// brings 10–1000 E; beyond this bound the run would measure nothing but numerical heat.
pub const MAX_KINETIC_PER_PARTICLE: f64 = 1e6;

/// Refuses a scene that is valid key by key but whose run would mean nothing: a ball whose
/// kinetic energy per particle dwarfs the binding energy by more than
/// [`MAX_KINETIC_PER_PARTICLE`], a fixed step that moves the ball past the cutoff in one step,
/// or a ball so slow that it would not reach the plate within `run.max_steps`.
/// Returns the key to blame and the message.
fn meaningful(scene: &Scene) -> Result<(), (&'static str, String)> {
    let err = |key: &'static str, message: String| (key, message);
    let units = crate::units::Units::from_scene(scene);
    let binding_key = match scene.model.binding {
        Binding::Kappa(_) => "model.kappa",
        Binding::EnergyJ(_) => "model.energy_j",
    };
    let binding = match scene.model.binding {
        Binding::Kappa(k) => format!("model.kappa = {}", fmt_num(k)),
        Binding::EnergyJ(e) => format!("model.energy_j = {}", fmt_num(e)),
    };
    let v = units.from_m_s(scene.projectile.speed_m_s); // a/tau
    let kinetic = 0.5 * v * v; // E per ball particle (mass 1)
    if !(kinetic.is_finite() && kinetic <= MAX_KINETIC_PER_PARTICLE && units.tau_s.is_finite() && units.tau_s > 0.0) {
        return Err(err(
            "projectile.speed_m_s",
            format!(
                "{} m/s with {binding} and the metal's density {} kg/m^3 and hardness {} Pa gives each ball particle a kinetic energy of {:.3e} E (reduced speed {:.3e} a/tau, Mach {:.3e}): allowed up to {:.0e} E (the binding energy is about 7.9 E per particle); lower the speed or raise {binding_key}",
                fmt_num(scene.projectile.speed_m_s),
                fmt_num(scene.projectile.metal.density),
                fmt_num(scene.target.metal.hardness_pa),
                kinetic,
                v,
                v / crate::units::SOUND_SPEED,
                MAX_KINETIC_PER_PARTICLE
            ),
        ));
    }
    let period = crate::units::lj_period();
    let (tau_max, step_key) = match scene.integrator {
        Integrator::Fixed { step_fraction } => (step_fraction * period, "integrator.step_fraction"),
        Integrator::Adaptive { max_step_fraction, .. } => (max_step_fraction * period, "integrator.max_step_fraction"),
    };
    if let Integrator::Fixed { step_fraction } = scene.integrator {
        let disp = v * tau_max;
        if disp >= scene.model.cutoff {
            return Err(err(
                step_key,
                format!(
                    "{} T0 at {} m/s moves the ball {disp:.3} a in the first step, past the cutoff of {} a (the particles would jump through each other's range); use a smaller step_fraction or integrator.kind = \"adaptive\"",
                    fmt_num(step_fraction),
                    fmt_num(scene.projectile.speed_m_s),
                    fmt_num(scene.model.cutoff)
                ),
            ));
        }
    }
    // A fixed end time that not even steps of the largest size reach within max_steps.
    if let (StopRule::EndTime, Some(end_us)) = (&scene.run.stop, scene.run.end_us) {
        let least = units.from_us(end_us) / tau_max;
        if least > scene.run.max_steps as f64 {
            return Err(err(
                "run.max_steps",
                format!(
                    "{} steps is too few: stop = \"end_time\" at end_us = {} needs at least {:.3e} steps of at most {:.3e} tau ({step_key}); raise run.max_steps or lower run.end_us",
                    scene.run.max_steps,
                    fmt_num(end_us),
                    least.ceil(),
                    tau_max
                ),
            ));
        }
    }
    // The ball flies freely until it comes within about a bond length of the plate.
    let gap = scene.gap_a();
    let flight = (gap - 1.0).max(0.1);
    let steps_to_contact = flight / (v * tau_max);
    if steps_to_contact > scene.run.max_steps as f64 {
        return Err(err(
            "run.max_steps",
            format!(
                "{} steps is too few: at {} m/s (reduced speed {:.3e} a/tau) with steps of at most {:.3e} tau ({step_key}) the ball needs about {:.3e} steps just to reach the plate; raise the speed, lower {binding_key} or raise run.max_steps",
                scene.run.max_steps,
                fmt_num(scene.projectile.speed_m_s),
                v,
                tau_max,
                steps_to_contact
            ),
        ));
    }
    Ok(())
}
