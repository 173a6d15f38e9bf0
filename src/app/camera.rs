//! The explorer's orbit camera: yaw and pitch about a target point with +z up, a distance and
//! a field of view. Left drag orbits, right or middle drag pans, the wheel zooms; the presets
//! and "refit" come from the renderer's fitted cameras. Produces the renderer's [`Camera`].

use glam::Vec3;

use crate::render::{Bounds, Camera, Preset};

/// Pitch stays this far from straight up or down, so +z stays a usable up vector.
const MAX_PITCH: f32 = 89.5 * std::f32::consts::PI / 180.0;
/// Radians per pixel of drag.
const ORBIT_RATE: f32 = 0.008;
/// Distance factor per wheel line.
const ZOOM_STEP: f32 = 0.88;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitCamera {
    pub target: Vec3,
    /// Eye to target, a.
    pub distance: f32,
    /// Azimuth of the eye about +z from +x, radians.
    pub yaw: f32,
    /// Elevation of the eye above the target's horizontal plane, radians.
    pub pitch: f32,
    /// Vertical field of view, radians.
    pub fov_y: f32,
}

impl OrbitCamera {
    /// The orbit camera that sees what `c` sees (a straight-down camera keeps its screen-up
    /// direction through the azimuth).
    pub fn from_camera(c: &Camera) -> Self {
        let offset = c.eye - c.target;
        let distance = offset.length().max(1e-3);
        let dir = offset / distance;
        let pitch = dir.z.clamp(-1.0, 1.0).asin().clamp(-MAX_PITCH, MAX_PITCH);
        let yaw = if dir.z.abs() > 0.999 { (-c.up.y).atan2(-c.up.x) } else { dir.y.atan2(dir.x) };
        Self { target: c.target, distance, yaw, pitch, fov_y: c.fov_y }
    }

    /// A preset fitted to `bounds` at `aspect` (width / height).
    pub fn preset(preset: Preset, bounds: Bounds, aspect: f32) -> Self {
        Self::from_camera(&Camera::fit(preset, bounds, aspect))
    }

    /// Unit vector from the target to the eye.
    pub fn direction(&self) -> Vec3 {
        Vec3::new(self.pitch.cos() * self.yaw.cos(), self.pitch.cos() * self.yaw.sin(), self.pitch.sin())
    }

    pub fn camera(&self) -> Camera {
        Camera {
            eye: self.target + self.direction() * self.distance,
            target: self.target,
            up: Vec3::Z,
            fov_y: self.fov_y,
        }
    }

    /// Drag by (dx, dy) pixels: right turns the scene to the right, down tilts it toward the
    /// viewer.
    pub fn orbit(&mut self, dx: f32, dy: f32) {
        self.yaw -= dx * ORBIT_RATE;
        self.pitch = (self.pitch + dy * ORBIT_RATE).clamp(-MAX_PITCH, MAX_PITCH);
    }

    /// Moves the target so that the scene follows a drag of (dx, dy) pixels in a view
    /// `height_px` tall.
    pub fn pan(&mut self, dx: f32, dy: f32, height_px: u32) {
        let cam = self.camera();
        let per_px = cam.units_per_pixel(height_px.max(1));
        let forward = -self.direction();
        let right = forward.cross(Vec3::Z).normalize_or_zero();
        let up = right.cross(forward).normalize_or_zero();
        self.target += (-dx * right + dy * up) * per_px;
    }

    /// Zooms in (positive `lines`) or out by wheel lines.
    pub fn zoom(&mut self, lines: f32) {
        self.distance = (self.distance * ZOOM_STEP.powf(lines)).clamp(0.5, 1e6);
    }

    /// Keeps the viewing direction and fits `bounds` in a view of `aspect` (width / height),
    /// as the presets do.
    pub fn refit(&mut self, bounds: Bounds, aspect: f32) {
        let centre = 0.5 * (bounds.min + bounds.max);
        let forward = -self.direction();
        let right = forward.cross(Vec3::Z).normalize_or_zero();
        let up = right.cross(forward).normalize_or_zero();
        let (mut half_w, mut half_h, mut half_d) = (0.0f32, 0.0f32, 0.0f32);
        for k in 0..8 {
            let corner = Vec3::new(
                if k & 1 == 0 { bounds.min.x } else { bounds.max.x },
                if k & 2 == 0 { bounds.min.y } else { bounds.max.y },
                if k & 4 == 0 { bounds.min.z } else { bounds.max.z },
            ) - centre;
            half_w = half_w.max(corner.dot(right).abs());
            half_h = half_h.max(corner.dot(up).abs());
            half_d = half_d.max(corner.dot(forward).abs());
        }
        let tan = (0.5 * self.fov_y).tan();
        self.target = centre;
        self.distance = (half_h / tan).max(half_w / (tan * aspect.max(1e-3))) * 1.08 + half_d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> Bounds {
        Bounds { min: Vec3::new(-20.0, -20.0, -20.0), max: Vec3::new(20.0, 20.0, 12.0) }
    }

    #[test]
    fn presets_survive_the_round_trip() {
        for p in [Preset::Section, Preset::Oblique] {
            let c = Camera::fit(p, bounds(), 1.6);
            let o = OrbitCamera::from_camera(&c).camera();
            assert!((o.eye - c.eye).length() < 1e-3 * c.eye.length(), "{p:?}: {:?} vs {:?}", o.eye, c.eye);
            assert_eq!(o.target, c.target);
        }
        // Top looks (nearly) straight down with +y up on screen, as the preset does.
        let c = Camera::fit(Preset::Top, bounds(), 1.6);
        let o = OrbitCamera::from_camera(&c);
        let (f, up) = (-o.direction(), Vec3::Z);
        let screen_up = f.cross(up).normalize().cross(f);
        assert!(f.z < -0.99 && screen_up.y > 0.99, "{f:?} {screen_up:?}");
    }

    #[test]
    fn orbit_pan_zoom_and_refit() {
        let mut o = OrbitCamera::preset(Preset::Section, bounds(), 1.6);
        let fitted = o;
        o.orbit(0.0, 1e5);
        assert!((o.pitch - MAX_PITCH).abs() < 1e-6, "pitch is clamped");
        o.zoom(2.0);
        assert!(o.distance < fitted.distance);
        o.pan(100.0, 0.0, 720);
        assert!(o.target.x < fitted.target.x, "dragging right moves the scene right: the target left");
        let mut back = o;
        back.yaw = fitted.yaw;
        back.pitch = fitted.pitch;
        back.refit(bounds(), 1.6);
        assert!(
            (back.distance - fitted.distance).abs() < 1e-3 * fitted.distance,
            "{} vs {}",
            back.distance,
            fitted.distance
        );
        assert_eq!(back.target, fitted.target);
    }
}
