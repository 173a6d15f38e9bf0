//! The scene parameters the explorer's panel edits (the ball's and the plate's metals, impact
//! speed and angle, ball particles, plate size, the energy effect) and how a "rebuild" turns them into a new, fully validated scene:
//! the scene file's text is re-read with the panel's values as overrides, so every range and
//! rule of `crate::scene` applies, exactly as for `--set` on the command line.

use crate::scene::{builtin_metals, Effect, Scene};
use crate::SceneError;

/// The values the panel edits, in the scene file's units.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneParams {
    /// The ball's metal: a built-in name or a key of the scene's `[metals]`.
    pub metal: String,
    /// The plate's metal (the same choices; another than the ball's makes two metals).
    pub target_metal: String,
    /// Impact speed, m/s.
    pub speed_m_s: f64,
    /// Angle of incidence from the normal, degrees.
    pub angle_deg: f64,
    /// Requested ball particles (sets the lattice spacing).
    pub particles: u32,
    /// Plate width and thickness, mm.
    pub width_mm: f64,
    pub thickness_mm: f64,
    /// The `energy` effect (kinetic / potential / total energy samples and plot).
    pub energy: bool,
}

/// Keys a rebuild sets, and their alternatives it must drop from the file and from the
/// command line's overrides so that each "or" pair keeps one key.
const MANAGED_KEYS: &[&str] = &[
    "projectile.metal",
    "projectile.speed_m_s",
    "projectile.angle_deg",
    "projectile.particles",
    "target.metal",
    "target.width_mm",
    "target.width_diameters",
    "target.thickness_mm",
    "target.thickness_diameters",
    "effects",
];

impl SceneParams {
    pub fn from_scene(scene: &Scene) -> Self {
        Self {
            metal: scene.projectile.metal.name.clone(),
            target_metal: scene.target.metal.name.clone(),
            speed_m_s: scene.projectile.speed_m_s,
            angle_deg: scene.projectile.angle_deg,
            particles: scene.projectile.particles,
            width_mm: scene.target.width_mm,
            thickness_mm: scene.target.thickness_mm,
            energy: scene.effects.contains(&Effect::Energy),
        }
    }
}

/// The metals a scene may use: the built-in ones and the keys of its `[metals]` table.
pub fn metal_choices(scene_text: &str) -> Vec<String> {
    let mut names: Vec<String> = builtin_metals().into_iter().map(|m| m.name).collect();
    if let Ok(doc) = scene_text.parse::<toml::Table>() {
        if let Some(toml::Value::Table(user)) = doc.get("metals") {
            names.extend(user.keys().filter(|k| !names.contains(k)).cloned().collect::<Vec<_>>());
        }
    }
    names
}

fn key_of(set: &str) -> &str {
    set.split_once('=').map(|(k, _)| k.trim()).unwrap_or(set.trim())
}

/// The scene of `text` (from `origin`) with the command line's `base_set` overrides and then
/// the panel's values. The plate's size is set in mm whatever the file used. `keep_effects` are the
/// effects to keep besides `energy`, which `p.energy` decides.
pub fn rebuild_scene(
    text: &str,
    origin: &str,
    base_set: &[String],
    keep_effects: &[Effect],
    p: &SceneParams,
) -> Result<Scene, SceneError> {
    let mut doc: toml::Table = text.parse().map_err(|e: toml::de::Error| SceneError {
        origin: origin.to_string(),
        line_col: None,
        key: None,
        message: format!("TOML syntax error: {}", e.message()),
    })?;
    for key in MANAGED_KEYS {
        let mut parts: Vec<&str> = key.split('.').collect();
        let last = parts.pop().unwrap_or_default();
        let mut table = Some(&mut doc);
        for part in parts {
            table = table.and_then(|t| t.get_mut(part)).and_then(|v| v.as_table_mut());
        }
        if let Some(t) = table {
            t.remove(last);
        }
    }
    let text = toml::to_string(&doc).map_err(|e| SceneError {
        origin: origin.to_string(),
        line_col: None,
        key: None,
        message: format!("cannot rewrite the scene: {e}"),
    })?;
    let mut effects: Vec<&str> = keep_effects.iter().filter(|e| **e != Effect::Energy).map(|e| e.name()).collect();
    if p.energy {
        effects.insert(0, Effect::Energy.name());
    }
    let quoted = |s: &str| toml::Value::String(s.to_string()).to_string();
    let mut set: Vec<String> = base_set.iter().filter(|s| !MANAGED_KEYS.contains(&key_of(s))).cloned().collect();
    set.push(format!("projectile.metal={}", quoted(&p.metal)));
    set.push(format!("target.metal={}", quoted(&p.target_metal)));
    set.push(format!("projectile.speed_m_s={}", p.speed_m_s));
    // Written only when set, so that a scene at normal incidence is rebuilt as it was.
    if p.angle_deg != 0.0 {
        set.push(format!("projectile.angle_deg={}", p.angle_deg));
    }
    set.push(format!("projectile.particles={}", p.particles));
    set.push(format!("target.width_mm={}", p.width_mm));
    set.push(format!("target.thickness_mm={}", p.thickness_mm));
    set.push(format!("effects=[{}]", effects.iter().map(|e| quoted(e)).collect::<Vec<_>>().join(", ")));
    let mut scene = Scene::from_toml_str(&text, origin, &set).map_err(|mut e| {
        // The command line's overrides were checked at start-up, so an override that fails
        // now is one of the panel's values.
        if e.origin == "--set" {
            e.origin = "panel".into();
        }
        e
    })?;
    scene.origin = origin.to_string();
    Ok(scene)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"
name = "t"
[projectile]
metal = "copper"
particles = 300
speed_m_s = 1046
[target]
metal = "copper"
width_diameters = 4.0
thickness_diameters = 2.5
[metals.lead]
density_kg_m3 = 11340
hardness_kgf_mm2 = 5
"#;

    fn base() -> (Scene, SceneParams) {
        let s = Scene::from_toml_str(TEXT, "t.toml", &[]).expect("scene");
        let p = SceneParams::from_scene(&s);
        (s, p)
    }

    #[test]
    fn unchanged_values_give_the_same_physics() {
        let (s, p) = base();
        let r = rebuild_scene(TEXT, "t.toml", &[], &[], &p).expect("rebuild");
        assert_eq!(r.projectile, s.projectile);
        assert!((r.target.width_mm - s.target.width_mm).abs() < 1e-9);
        assert!((r.target.thickness_mm - s.target.thickness_mm).abs() < 1e-9);
        assert_eq!(r.target.metal, s.target.metal);
    }

    #[test]
    fn new_values_apply_and_the_plate_may_be_another_metal() {
        let (_, mut p) = base();
        p.speed_m_s = 1500.0;
        p.angle_deg = 30.0;
        p.metal = "lead".into();
        p.target_metal = "lead".into();
        p.width_mm = 50.0;
        p.energy = true;
        // A command-line override of a managed key gives way to the panel's value.
        let set = vec!["projectile.speed_m_s=900".to_string(), "run.max_steps=500".to_string()];
        let r = rebuild_scene(TEXT, "t.toml", &set, &[Effect::Displacement], &p).expect("rebuild");
        assert_eq!(r.projectile.speed_m_s, 1500.0);
        assert_eq!(r.projectile.angle_deg, 30.0);
        assert_eq!(r.projectile.metal.name, "lead");
        assert_eq!(r.target.metal.name, "lead");
        assert_eq!(r.target.width_mm, 50.0);
        assert_eq!(r.run.max_steps, 500);
        assert_eq!(r.effects, vec![Effect::Energy, Effect::Displacement]);
        assert_eq!(metal_choices(TEXT), vec!["aluminium", "copper", "steel", "duralumin", "lead"]);
        // Another plate metal: two metals.
        p.target_metal = "aluminium".into();
        let r = rebuild_scene(TEXT, "t.toml", &set, &[], &p).expect("rebuild");
        assert_eq!((r.projectile.metal.name.as_str(), r.target.metal.name.as_str()), ("lead", "aluminium"));
        assert!(r.ball_material().is_some());
    }

    #[test]
    fn out_of_range_values_are_scene_errors() {
        let (_, mut p) = base();
        p.speed_m_s = 0.0;
        let e = rebuild_scene(TEXT, "t.toml", &[], &[], &p).expect_err("speed 0 is refused");
        assert_eq!(e.key.as_deref(), Some("projectile.speed_m_s"));
        assert!(e.to_string().starts_with("panel: `projectile.speed_m_s`: "), "{e}");
        let (_, mut p) = base();
        p.width_mm = 5.0;
        let e = rebuild_scene(TEXT, "t.toml", &[], &[], &p).expect_err("a plate narrower than 2 d is refused");
        assert!(e.to_string().contains("width"), "{e}");
    }
}
