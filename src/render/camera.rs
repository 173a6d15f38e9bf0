//! Cameras fitted to a scene: `section` looks square-on at the cut face (from -y), `oblique`
//! from above and to the side, `top` straight down. An explicit camera (eye, target, fov) overrides.

use glam::{Mat4, Vec3};

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Preset {
    Section,
    Oblique,
    Top,
}

impl std::str::FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "section" => Ok(Preset::Section),
            "oblique" => Ok(Preset::Oblique),
            "top" => Ok(Preset::Top),
            _ => Err(format!("unknown camera `{s}` (allowed: section, oblique, top)")),
        }
    }
}

/// A perspective camera, world units a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

/// The box the camera must show, a.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub min: Vec3,
    pub max: Vec3,
}

impl Camera {
    /// A preset fitted so that `b` fills the frame of aspect `aspect` (width / height).
    pub fn fit(preset: Preset, b: Bounds, aspect: f32) -> Self {
        let fov_y = 30f32.to_radians();
        let centre = 0.5 * (b.min + b.max);
        let ext = b.max - b.min;
        let (dir, up, half_w, half_h) = match preset {
            // The cut plane is y = 0 with y < 0 hidden, so look along +y at the cut face (the
            // lattice's memory order then runs front to back).
            Preset::Section => (Vec3::new(0.0, -1.0, 0.0), Vec3::Z, 0.5 * ext.x, 0.5 * ext.z),
            Preset::Top => (Vec3::Z, Vec3::Y, 0.5 * ext.x, 0.5 * ext.y),
            Preset::Oblique => {
                let d = Vec3::new(0.6, -1.0, 0.7).normalize();
                (d, Vec3::Z, 0.5 * ext.length() * 0.85, 0.5 * ext.length() * 0.6)
            }
        };
        let tan = (0.5 * fov_y).tan();
        let dist_h = half_h / tan;
        let dist_w = half_w / (tan * aspect);
        let depth_half = 0.5 * (ext.x.max(ext.y).max(ext.z));
        let dist = dist_h.max(dist_w) * 1.08 + depth_half;
        Camera { eye: centre + dir * dist, target: centre, up, fov_y }
    }

    pub fn view(&self) -> Mat4 {
        glam::camera::rh::view::look_at_mat4(self.eye, self.target, self.up)
    }

    pub fn proj(&self, aspect: f32) -> Mat4 {
        let dist = (self.eye - self.target).length();
        glam::camera::rh::proj::directx::perspective(self.fov_y, aspect, (0.02 * dist).max(0.1), 10.0 * dist)
    }

    /// World units per pixel at the target's distance (for the scale bar).
    pub fn units_per_pixel(&self, height_px: u32) -> f32 {
        let dist = (self.eye - self.target).length();
        2.0 * dist * (0.5 * self.fov_y).tan() / height_px as f32
    }
}
