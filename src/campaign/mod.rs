//! The paper's campaign: reference curves h/d(B), the one-point calibration of the binding
//! energy (kappa in E = kappa·H·V_p), the metal × speed sweep with its table, and the figures
//! (h/d against B, depth against time, fitted E against H). Each trial or sweep point is an
//! ordinary scene run (`run::run`) of the scene file with `--set`-style overrides; this module
//! writes files only through `report`.

pub mod calibrate;
pub mod figures;
pub mod ladder;
pub mod reference;
pub mod sweep;

use std::path::Path;

use crate::error::{Result, SceneError};
use crate::scene::Scene;

pub use calibrate::{calibrate, Calibration, CalibrationSpec};
pub use reference::ReferenceCurve;
pub use sweep::{run_sweep, SweepRow, SweepSpec};

/// Loads `path` with the user's overrides, then sets the metal of ball and plate and, where
/// given, the speed and kappa (these win over the user's overrides).
pub fn scene_with(
    path: &Path,
    user: &[String],
    metal: &str,
    speed_m_s: Option<f64>,
    kappa: Option<f64>,
) -> Result<Scene> {
    scene_into(path, user, metal, None, speed_m_s, kappa)
}

/// [`scene_with`] with a ball of `metal` into a plate of `target` (`None`: the same metal).
pub fn scene_into(
    path: &Path,
    user: &[String],
    metal: &str,
    target: Option<&str>,
    speed_m_s: Option<f64>,
    kappa: Option<f64>,
) -> Result<Scene> {
    let mut set = user.to_vec();
    set.push(format!("projectile.metal=\"{metal}\""));
    set.push(format!("target.metal=\"{}\"", target.unwrap_or(metal)));
    if let Some(v) = speed_m_s {
        set.push(format!("projectile.speed_m_s={v:?}"));
    }
    if let Some(k) = kappa {
        set.push(format!("model.kappa={k:?}"));
    }
    Ok(Scene::load(path, &set)?)
}

/// The impact speed that gives `b` for the scene's metal: v = sqrt(B H / rho).
pub fn speed_for_b(scene: &Scene, b: f64) -> f64 {
    (b * scene.target.metal.hardness_pa / scene.projectile.metal.density).sqrt()
}

/// A refused command-line value, reported like a scene error (exit 2).
pub(crate) fn bad_option(option: &str, message: impl Into<String>) -> SceneError {
    SceneError { origin: option.to_string(), line_col: None, key: None, message: message.into() }
}
