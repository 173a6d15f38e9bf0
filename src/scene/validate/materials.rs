//! The metals (built in and `[[metal]]` tables), the projectile and the target.

use super::*;

/// c_l = [`crate::units::SOUND_SPEED`] · sqrt(E / m); see [`Scene::sound_speed_m_s`].
pub(crate) fn sound_speed_m_s(p: &Projectile, t: &Target, m: &Model) -> f64 {
    let e_over_m = match m.binding {
        // E / m = kappa H V_s / N / (rho V_s / N), the plate's
        Binding::Kappa(kappa) => kappa * t.metal.hardness_pa / t.metal.density,
        Binding::EnergyJ(e) => {
            let v_s = crate::units::ball_volume_m3(p.diameter_mm);
            let mass = t.metal.density * v_s / f64::from(p.particles);
            e / mass
        }
    };
    crate::units::SOUND_SPEED * e_over_m.sqrt()
}

pub(super) fn user_metals(root: &Sec<'_>) -> Result<Vec<Metal>, SceneError> {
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
pub(super) fn metal(sec: &Sec<'_>, key: &str, user: &[Metal]) -> Result<Option<Metal>, SceneError> {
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

pub(super) fn known_metals_hint(user: &[Metal]) -> String {
    let mut known = metals::builtin_names();
    known.extend(user.iter().map(|m| m.name.as_str()));
    format!("a metal name: {}", list(&known, "\""))
}

pub(super) fn projectile(root: &Sec<'_>, user: &[Metal]) -> Result<Projectile, SceneError> {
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
    let shape =
        match (p.choice("shape", s::SHAPES, "projectile shape")?, p.num("length_diameters", &s::LENGTH_DIAMETERS)?) {
            (Some(("cylinder", _)), Some(l)) => Shape::Cylinder { length_diameters: l },
            (Some(("cylinder", _)), None) => {
                return Err(p.missing(
                    "length_diameters",
                    &format!("a cylinder needs its length over its diameter, allowed {}", s::LENGTH_DIAMETERS),
                ))
            }
            (_, Some(_)) => {
                let node = p.get("length_diameters").expect("read above");
                return Err(p.ctx.at_key(
                    node,
                    &p.full("length_diameters"),
                    "applies only to projectile.shape = \"cylinder\" (the shape is \"sphere\")".into(),
                ));
            }
            (_, None) => Shape::Sphere,
        };
    let angle_deg = p.num("angle_deg", &s::ANGLE_DEG)?.unwrap_or(0.0);
    Ok(Projectile {
        metal,
        diameter_mm,
        // The range check keeps it within u32.
        particles: u32::try_from(particles).unwrap_or(u32::MAX),
        speed_m_s,
        gap_a,
        shape,
        angle_deg,
    })
}

pub(super) fn target(root: &Sec<'_>, user: &[Metal], p: &Projectile) -> Result<Target, SceneError> {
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
    let length_mm = p.shape.length_diameters() * d;
    if !p.shape.is_sphere() && thickness_mm <= length_mm {
        let (key, node) = given(&t, &["thickness_mm", "thickness_diameters"]);
        let message = format!(
            "the rod is longer than the plate is thick: projectile.length_diameters = {} gives L = {} mm >= thickness {} mm; allowed: a plate thicker than the rod (thickness_diameters > {})",
            fmt_num(p.shape.length_diameters()),
            fmt_num(length_mm),
            fmt_num(thickness_mm),
            fmt_num(p.shape.length_diameters())
        );
        return Err(position(&t, key, node, message));
    }
    Ok(Target { metal, width_mm, thickness_mm })
}
