//! Walks the parsed tree, checks every key against [`super::schema`] and builds the [`Scene`].

use std::ops::Range as ByteRange;
use std::path::PathBuf;

use super::metals::{self, KGF_MM2_TO_PA};
use super::overrides::SET_ORIGIN;
use super::schema::{self as s, fmt_num, Range};
use super::suggest::{closest, did_you_mean, list};
use super::tree::{line_col, Node, Val};
use super::*;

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
    let measure = measure(&root)?;
    let effects = effects(&root)?;
    let effect_params = effect_params(&root, &effects)?;
    if let (Integrator::Fixed { .. }, Some(item)) = (&integrator, effect_item(&root, Effect::AdaptiveStep)) {
        return Err(ctx.at(
            item,
            "effects",
            "effect \"adaptive_step\" conflicts with integrator.kind = \"fixed\"; drop one (kind = \"adaptive\" names the effect by itself)".into(),
        ));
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
    if u64::from(measure.sample_every) > run.max_steps {
        warnings.push(format!(
            "measure.sample_every = {} is larger than run.max_steps = {}: no depth sample will be taken before the step limit.",
            measure.sample_every, run.max_steps
        ));
    }

    let scene = Scene {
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
    Ok(scene)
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

/// c_l = [`crate::units::SOUND_SPEED`] · sqrt(E / m); see [`Scene::sound_speed_m_s`].
pub(crate) fn sound_speed_m_s(p: &Projectile, t: &Target, m: &Model) -> f64 {
    let e_over_m = match m.binding {
        // E / m = kappa H V_s / N / (rho V_s / N)
        Binding::Kappa(kappa) => kappa * t.metal.hardness_pa / p.metal.density,
        Binding::EnergyJ(e) => {
            let v_s = crate::units::ball_volume_m3(p.diameter_mm);
            let mass = p.metal.density * v_s / f64::from(p.particles);
            e / mass
        }
    };
    crate::units::SOUND_SPEED * e_over_m.sqrt()
}

fn user_metals(root: &Sec<'_>) -> Result<Vec<Metal>, SceneError> {
    let table = root.sub("metals")?;
    let builtins = metals::builtin_names();
    let mut out = Vec::new();
    for (name, node) in table.entries {
        let path = table.full(name);
        if name.trim().is_empty() {
            return Err(table.ctx.at_key(node, &path, "a metal name must not be empty".into()));
        }
        if builtins.iter().any(|b| b.eq_ignore_ascii_case(name)) {
            return Err(table.ctx.at_key(
                node,
                &path,
                format!(
                    "`{name}` is a built-in metal; a user metal needs a name of its own (built-in: {})",
                    list(&builtins, "")
                ),
            ));
        }
        let m = table.sub(name)?;
        m.check_keys(s::METAL_KEYS)?;
        let density = m.num("density_kg_m3", &s::DENSITY_KG_M3)?;
        let density = m.required(density, "density_kg_m3", &format!("allowed {}", s::DENSITY_KG_M3))?;
        m.at_most_one("hardness_kgf_mm2", "hardness_pa")?;
        let kgf = m.num("hardness_kgf_mm2", &s::HARDNESS_KGF_MM2)?;
        let pa = m.num("hardness_pa", &s::HARDNESS_PA)?;
        let hardness_pa = match (kgf, pa) {
            (Some(h), _) => h * KGF_MM2_TO_PA,
            (None, Some(h)) => h,
            (None, None) => {
                return Err(m.missing(
                    "hardness_kgf_mm2",
                    &format!("give `hardness_kgf_mm2` ({}) or `hardness_pa` ({})", s::HARDNESS_KGF_MM2, s::HARDNESS_PA),
                ))
            }
        };
        out.push(Metal { name: name.clone(), density, hardness_pa });
    }
    Ok(out)
}

/// The metal named by `sec.key`, built in or user-defined.
fn metal(sec: &Sec<'_>, key: &str, user: &[Metal]) -> Result<Option<Metal>, SceneError> {
    let Some((name, node)) = sec.string(key)? else {
        return Ok(None);
    };
    if let Some(m) = metals::builtin(name) {
        return Ok(Some(m));
    }
    if let Some(m) = user.iter().find(|m| m.name == name) {
        return Ok(Some(m.clone()));
    }
    let mut known = metals::builtin_names();
    known.extend(user.iter().map(|m| m.name.as_str()));
    Err(sec.ctx.at(
        node,
        &sec.full(key),
        format!(
            "unknown metal {name:?}{} (known: {}; define others under [metals.NAME])",
            did_you_mean(name, &known, "\""),
            list(&known, "\"")
        ),
    ))
}

fn known_metals_hint(user: &[Metal]) -> String {
    let mut known = metals::builtin_names();
    known.extend(user.iter().map(|m| m.name.as_str()));
    format!("a metal name: {}", list(&known, "\""))
}

fn projectile(root: &Sec<'_>, user: &[Metal]) -> Result<Projectile, SceneError> {
    let p = root.sub("projectile")?;
    p.check_keys(s::PROJECTILE_KEYS)?;
    let metal = metal(&p, "metal", user)?;
    let metal = p.required(metal, "metal", &known_metals_hint(user))?;
    let diameter_mm = p.num("diameter_mm", &s::DIAMETER_MM)?.unwrap_or(s::DEFAULT_DIAMETER_MM);
    if let Some(node) = p.get("particles") {
        if node.as_f64().is_some_and(|n| n < s::MIN_PARTICLES as f64) {
            return Err(p.ctx.at(
                node,
                &p.full("particles"),
                format!(
                    "{} is too few: fewer than 13 particles cannot form an FCC ball with one full shell (allowed {})",
                    node.show(),
                    s::PARTICLES
                ),
            ));
        }
    }
    let particles = p.int("particles", &s::PARTICLES)?;
    let particles = p.required(particles, "particles", &format!("allowed {}", s::PARTICLES))?;
    let speed_m_s = p.num("speed_m_s", &s::SPEED_M_S)?;
    let speed_m_s = p.required(speed_m_s, "speed_m_s", &format!("allowed {}", s::SPEED_M_S))?;
    let gap_a = p.num("gap_a", &s::GAP_A)?;
    Ok(Projectile {
        metal,
        diameter_mm,
        // The range check keeps it within u32.
        particles: u32::try_from(particles).unwrap_or(u32::MAX),
        speed_m_s,
        gap_a,
    })
}

fn target(root: &Sec<'_>, user: &[Metal], p: &Projectile) -> Result<Target, SceneError> {
    let t = root.sub("target")?;
    t.check_keys(s::TARGET_KEYS)?;
    let metal = metal(&t, "metal", user)?.unwrap_or_else(|| p.metal.clone());
    let d = p.diameter_mm;

    t.at_most_one("width_mm", "width_diameters")?;
    let width_mm = match (t.num("width_mm", &s::PLATE_MM)?, t.num("width_diameters", &s::PLATE_DIAMETERS)?) {
        (Some(w), _) => w,
        (None, Some(k)) => k * d,
        (None, None) => s::DEFAULT_WIDTH_DIAMETERS * d,
    };
    if width_mm < 2.0 * d {
        let (key, node) = given(&t, &["width_mm", "width_diameters"]);
        let message = format!(
            "the plate is narrower than 2 ball diameters: width {} mm < 2 × {} mm = {} mm; allowed: width_diameters >= 2 (width_mm >= {})",
            fmt_num(width_mm),
            fmt_num(d),
            fmt_num(2.0 * d),
            fmt_num(2.0 * d)
        );
        return Err(position(&t, key, node, message));
    }

    t.at_most_one("thickness_mm", "thickness_diameters")?;
    let thickness_mm = match (t.num("thickness_mm", &s::PLATE_MM)?, t.num("thickness_diameters", &s::PLATE_DIAMETERS)?)
    {
        (Some(h), _) => h,
        (None, Some(k)) => k * d,
        (None, None) => s::DEFAULT_THICKNESS_DIAMETERS * d,
    };
    if thickness_mm < d {
        let (key, node) = given(&t, &["thickness_mm", "thickness_diameters"]);
        let message = format!(
            "the plate is thinner than the ball: thickness {} mm < projectile.diameter_mm = {} mm; allowed: thickness_diameters >= 1 (thickness_mm >= {})",
            fmt_num(thickness_mm),
            fmt_num(d),
            fmt_num(d)
        );
        return Err(position(&t, key, node, message));
    }
    Ok(Target { metal, width_mm, thickness_mm })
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

/// A scene with the default κ at another resolution than the one it was calibrated at gets
/// h/d from a κ that does not belong to it: say so.
fn default_kappa_warning(kappa_defaulted: bool, particles: u32) -> Option<String> {
    let ratio = f64::from(particles) / f64::from(s::DEFAULT_KAPPA_PARTICLES);
    let far = !(1.0 / s::DEFAULT_KAPPA_RESOLUTION_RATIO..=s::DEFAULT_KAPPA_RESOLUTION_RATIO).contains(&ratio);
    (kappa_defaulted && far).then(|| {
        format!(
            "model.kappa defaults to {}, calibrated at projectile.particles = {}; this scene has {particles}, and h/d at a fixed κ depends on the resolution: set model.kappa, or pass --calibration with a calibration made at this resolution (docs/campaign.md#the-master-curve-ladder).",
            s::DEFAULT_KAPPA,
            s::DEFAULT_KAPPA_PARTICLES
        )
    })
}

/// The model, and whether its bond energy is the default κ (neither key given).
fn model(root: &Sec<'_>) -> Result<(Model, bool), SceneError> {
    let m = root.sub("model")?;
    m.check_keys(s::MODEL_KEYS)?;
    let cutoff = m.num("cutoff", &s::CUTOFF)?.unwrap_or(s::DEFAULT_CUTOFF);
    let gamma = m.num("gamma", &s::GAMMA)?.unwrap_or(s::DEFAULT_GAMMA);
    let beta = m.num("beta", &s::BETA)?.unwrap_or(s::DEFAULT_BETA);
    m.at_most_one("kappa", "energy_j")?;
    let binding = match (m.num("kappa", &s::KAPPA)?, m.num("energy_j", &s::ENERGY_J)?) {
        (Some(k), _) => Binding::Kappa(k),
        (None, Some(e)) => Binding::EnergyJ(e),
        (None, None) => Binding::Kappa(s::DEFAULT_KAPPA),
    };
    let potential = match m.choice("potential", s::POTENTIALS, "potential")? {
        Some(("shifted", _)) => Potential::Shifted,
        _ => Potential::Truncated,
    };
    let defaulted = m.num("kappa", &s::KAPPA)?.is_none() && m.num("energy_j", &s::ENERGY_J)?.is_none();
    Ok((Model { cutoff, gamma, beta, binding, potential }, defaulted))
}

fn integrator(root: &Sec<'_>) -> Result<Integrator, SceneError> {
    let i = root.sub("integrator")?;
    i.check_keys(s::INTEGRATOR_KEYS)?;
    let kind = i.choice("kind", s::INTEGRATOR_KINDS, "integrator kind")?;
    let default_note = if kind.is_none() { " (the default)" } else { "" };
    match kind {
        Some(("fixed", _)) => {
            for key in ["max_displacement", "max_step_fraction"] {
                i.forbid(
                    key,
                    &format!(
                        "`{key}` applies only to the adaptive integrator, but integrator.kind is \"fixed\"; the fixed integrator takes `step_fraction` {}",
                        s::STEP_FRACTION.phrase()
                    ),
                )?;
            }
            let step_fraction = i.num("step_fraction", &s::STEP_FRACTION)?.unwrap_or(s::DEFAULT_STEP_FRACTION);
            Ok(Integrator::Fixed { step_fraction })
        }
        _ => {
            i.forbid(
                "step_fraction",
                &format!(
                    "`step_fraction` applies only to the fixed integrator, but integrator.kind is \"adaptive\"{default_note}; the adaptive integrator takes `max_displacement` and `max_step_fraction` (or set kind = \"fixed\")"
                ),
            )?;
            let max_displacement =
                i.num("max_displacement", &s::MAX_DISPLACEMENT)?.unwrap_or(s::DEFAULT_MAX_DISPLACEMENT);
            let max_step_fraction =
                i.num("max_step_fraction", &s::MAX_STEP_FRACTION)?.unwrap_or(s::DEFAULT_MAX_STEP_FRACTION);
            Ok(Integrator::Adaptive { max_displacement, max_step_fraction })
        }
    }
}

fn run(root: &Sec<'_>) -> Result<Run, SceneError> {
    let r = root.sub("run")?;
    r.check_keys(s::RUN_KEYS)?;
    let stop_choice = r.choice("stop", s::STOP_RULES, "stop rule")?;
    let end_us = r.num("end_us", &s::END_US)?;
    let max_steps = r.int("max_steps", &s::MAX_STEPS)?.unwrap_or(s::DEFAULT_MAX_STEPS);
    let stop = match stop_choice {
        Some(("end_time", stop_node)) => {
            for key in ["settle_tolerance", "settle_window_us"] {
                r.forbid(key, &format!("`{key}` applies only to stop = \"settled\", but run.stop is \"end_time\""))?;
            }
            if end_us.is_none() {
                return Err(r.ctx.at(
                    stop_node,
                    &r.full("end_us"),
                    format!("stop = \"end_time\" needs `run.end_us` (the simulated end time, {})", s::END_US.phrase()),
                ));
            }
            StopRule::EndTime
        }
        _ => {
            let tolerance = r.num("settle_tolerance", &s::SETTLE_TOLERANCE)?.unwrap_or(s::DEFAULT_SETTLE_TOLERANCE);
            let window_us = r.num("settle_window_us", &s::SETTLE_WINDOW_US)?;
            if let (Some(w), Some(end)) = (window_us, end_us) {
                if w > end {
                    if let Some(node) = r.get("settle_window_us") {
                        return Err(r.ctx.at(
                            node,
                            &r.full("settle_window_us"),
                            format!(
                                "the settle window ({} µs) is longer than run.end_us = {} µs, so the run would end before it could settle; allowed: settle_window_us <= end_us",
                                fmt_num(w),
                                fmt_num(end)
                            ),
                        ));
                    }
                }
            }
            StopRule::Settled { tolerance, window_us }
        }
    };
    let replicas = r.int("replicas", &s::REPLICAS)?.map(|n| n as u32).unwrap_or(s::DEFAULT_REPLICAS);
    let seed = r.int("seed", &s::SEED)?;
    Ok(Run { end_us, stop, max_steps, replicas, seed })
}

fn measure(root: &Sec<'_>) -> Result<Measure, SceneError> {
    let m = root.sub("measure")?;
    m.check_keys(s::MEASURE_KEYS)?;
    let sample_every = m.int("sample_every", &s::SAMPLE_EVERY)?.unwrap_or(s::DEFAULT_SAMPLE_EVERY);
    Ok(Measure {
        // The range check keeps it within u32.
        sample_every: u32::try_from(sample_every).unwrap_or(u32::MAX),
        column_radius: m.num("column_radius", &s::COLUMN_RADIUS)?.unwrap_or(s::DEFAULT_COLUMN_RADIUS),
        fill_fraction: m.num("fill_fraction", &s::FILL_FRACTION)?.unwrap_or(s::DEFAULT_FILL_FRACTION),
        front_quantile: m.num("front_quantile", &s::FRONT_QUANTILE)?.unwrap_or(s::DEFAULT_FRONT_QUANTILE),
    })
}

fn effects(root: &Sec<'_>) -> Result<Vec<Effect>, SceneError> {
    let Some(node) = root.get("effects") else {
        return Ok(Vec::new());
    };
    let known: Vec<&str> = crate::sim::effects::known().iter().map(|e| e.name()).collect();
    let Val::Array(items) = &node.val else {
        return Err(root.ctx.at(
            node,
            "effects",
            format!(
                "expected a list of effect names like [\"energy\"], found {} {} (known: {})",
                node.type_name(),
                node.show(),
                list(&known, "\"")
            ),
        ));
    };
    let mut out: Vec<Effect> = Vec::new();
    for item in items {
        let Val::Str(name) = &item.val else {
            return Err(root.ctx.at(
                item,
                "effects",
                format!(
                    "expected an effect name (a string), found {} {} (known: {})",
                    item.type_name(),
                    item.show(),
                    list(&known, "\"")
                ),
            ));
        };
        let Some(effect) = crate::sim::effects::named(name) else {
            let dym = match closest(name, &known) {
                Some(c) => format!("; did you mean \"{c}\"?"),
                None => String::new(),
            };
            return Err(root.ctx.at(
                item,
                "effects",
                format!("unknown effect {name:?}{dym} (known: {})", list(&known, "\"")),
            ));
        };
        if out.contains(&effect) {
            return Err(root.ctx.at(item, "effects", format!("effect {name:?} is listed twice")));
        }
        out.push(effect);
    }
    Ok(out)
}

/// The `effects` list item naming `e`, if any.
fn effect_item<'a>(root: &Sec<'a>, e: Effect) -> Option<&'a Node> {
    let Val::Array(items) = &root.get("effects")?.val else { return None };
    items.iter().find(|i| matches!(&i.val, Val::Str(n) if n == e.name()))
}

fn effect_params(root: &Sec<'_>, effects: &[Effect]) -> Result<EffectParams, SceneError> {
    let t = root.sub("effect_params")?;
    let mut p = EffectParams::default();
    for (name, node) in t.entries {
        let path = t.full(name);
        let Some(effect) = crate::sim::effects::named(name) else {
            let known: Vec<&str> = crate::sim::effects::known().iter().map(|e| e.name()).collect();
            return Err(t.ctx.at_key(
                node,
                &path,
                format!(
                    "unknown effect `{name}` in [effect_params]{} (known: {})",
                    did_you_mean(name, &known, "`"),
                    list(&known, "`")
                ),
            ));
        };
        if !effects.contains(&effect) {
            return Err(t.ctx.at_key(
                node,
                &path,
                format!("[effect_params.{name}] is given but \"{name}\" is not in `effects`; add it there or drop the table"),
            ));
        }
        let sec = t.sub(name)?;
        let keys = effect.descriptor().param_keys();
        if keys.is_empty() {
            if let Some((key, n)) = sec.entries.first() {
                return Err(t.ctx.at_key(n, &sec.full(key), format!("effect \"{name}\" takes no parameters")));
            }
        }
        sec.check_keys(keys)?;
        effect.descriptor().read_params(&ParamTable(sec), &mut p)?;
    }
    Ok(p)
}

/// One effect's `[effect_params.NAME]` table, its keys already checked against the effect's
/// own list: what [`crate::sim::effects::Descriptor::read_params`] reads its values from.
pub struct ParamTable<'a>(Sec<'a>);

impl ParamTable<'_> {
    /// The number at `key` if given, checked against `range`.
    pub(crate) fn num(&self, key: &str, range: &s::Range) -> Result<Option<f64>, SceneError> {
        self.0.num(key, range)
    }

    /// The whole number at `key` if given, checked against `range`.
    pub(crate) fn int(&self, key: &str, range: &s::Range) -> Result<Option<u64>, SceneError> {
        self.0.int(key, range)
    }

    /// Refuses `key` if given, saying `why`.
    pub(crate) fn forbid(&self, key: &str, why: &str) -> Result<(), SceneError> {
        self.0.forbid(key, why)
    }
}

fn output(root: &Sec<'_>) -> Result<Output, SceneError> {
    let o = root.sub("output")?;
    o.check_keys(s::OUTPUT_KEYS)?;
    let dir = match o.string("dir")? {
        Some((d, node)) if d.trim().is_empty() => {
            return Err(o.ctx.at(node, "output.dir", "must not be empty; leave the key out for the default".into()));
        }
        Some((d, _)) => Some(PathBuf::from(d)),
        None => None,
    };
    Ok(Output { dir })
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

fn render(root: &Sec<'_>) -> Result<Render, SceneError> {
    let r = root.sub("render")?;
    r.check_keys(s::RENDER_KEYS)?;
    let camera = r.choice("camera", s::CAMERAS, "camera preset")?.map_or("section", |c| c.0).to_string();
    let color = r.choice("color", s::COLOR_MODES, "colour mode")?.map_or("body", |c| c.0).to_string();
    let range = match numbers(&r, "range", 2, &s::ANY)? {
        Some(v) if v[1] <= v[0] => {
            let node = r.get("range").expect("range was read");
            return Err(r.ctx.at(
                node,
                "render.range",
                format!("[{}, {}]: the high end must exceed the low end", v[0], v[1]),
            ));
        }
        Some(v) => Some((v[0], v[1])),
        None => None,
    };
    let every_us = r.num("every_us", &s::EVERY_US)?;
    let size = match numbers(&r, "size", 2, &s::FRAME_SIDE)? {
        Some(v) if v.iter().any(|x| x.fract() != 0.0) => {
            let node = r.get("size").expect("size was read");
            return Err(r.ctx.at(node, "render.size", "expected whole numbers of pixels [width, height]".into()));
        }
        Some(v) => [v[0] as u32, v[1] as u32],
        None => s::DEFAULT_FRAME_SIZE,
    };
    let samples = match r.int("samples", &s::SAMPLES)? {
        None => s::DEFAULT_SAMPLES,
        Some(k) => {
            s::samples(k).map_err(|why| r.ctx.at(r.get("samples").expect("samples was read"), "render.samples", why))?
        }
    };
    let cut_on = match r.get("cut") {
        None => true,
        Some(node) => match node.val {
            Val::Bool(b) => b,
            _ => {
                return Err(r.ctx.at(
                    node,
                    "render.cut",
                    format!("expected true or false, found {} {}", node.type_name(), node.show()),
                ))
            }
        },
    };
    let normal = numbers(&r, "cut_normal", 3, &s::ANY)?.unwrap_or(vec![0.0, -1.0, 0.0]);
    if normal.iter().map(|x| x * x).sum::<f64>() == 0.0 {
        let node = r.get("cut_normal").expect("a zero normal was read from the file");
        return Err(r.ctx.at(node, "render.cut_normal", "the normal must not be zero".into()));
    }
    let offset = r.num("cut_offset_mm", &s::CUT_OFFSET_MM)?.unwrap_or(0.0);
    if !cut_on {
        for k in ["cut_normal", "cut_offset_mm"] {
            r.forbid(k, "render.cut is false")?;
        }
    }
    let eye = numbers(&r, "camera_eye_mm", 3, &s::ANY_MM)?;
    let target = numbers(&r, "camera_target_mm", 3, &s::ANY_MM)?;
    let fov = r.num("fov_deg", &s::FOV_DEG)?;
    let explicit_camera = match (eye, target) {
        (Some(e), Some(t)) => {
            if e == t {
                let node = r.get("camera_eye_mm").expect("eye was read");
                return Err(r.ctx.at(node, "render.camera_eye_mm", "the eye must differ from camera_target_mm".into()));
            }
            Some(ExplicitCamera {
                eye_mm: [e[0], e[1], e[2]],
                target_mm: [t[0], t[1], t[2]],
                fov_deg: fov.unwrap_or(s::DEFAULT_FOV_DEG),
            })
        }
        (None, None) => {
            if fov.is_some() {
                r.forbid("fov_deg", "no explicit camera is given (camera_eye_mm and camera_target_mm)")?;
            }
            None
        }
        (Some(_), None) => {
            return Err(r.missing(
                "camera_target_mm",
                "an explicit camera needs both camera_eye_mm and camera_target_mm, [x, y, z] in mm",
            ))
        }
        (None, Some(_)) => {
            return Err(r.missing(
                "camera_eye_mm",
                "an explicit camera needs both camera_eye_mm and camera_target_mm, [x, y, z] in mm",
            ))
        }
    };
    Ok(Render {
        camera,
        explicit_camera,
        color,
        range,
        every_us,
        size,
        samples,
        cut: cut_on.then_some(([normal[0], normal[1], normal[2]], offset)),
    })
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
