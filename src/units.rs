//! The one place that converts between physical units (SI, mm, µs, kgf/mm²) and the reduced
//! units of the simulation: length a (the LJ bond length), energy E (the plate's binding
//! energy), mass m (one plate particle), time tau = a sqrt(m/E). Nothing else in the crate
//! converts. With one metal ball and plate particles are alike; with two, the ball's mass and
//! energies in these units are a [`BallMaterial`].
//!
//! This module depends on nothing else in the crate: the scene reaches it through
//! [`Units::new`] (`Units::from_scene` is written beside the scene types).

/// Volume per particle of an FCC packing with unit nearest-neighbour distance, √2/2.
pub const V0: f64 = std::f64::consts::SQRT_2 / 2.0;

/// How the binding energy E is set: the paper's E = κ H V_p, or given in joules.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EnergyRule {
    Kappa { kappa: f64, hardness_pa: f64 },
    Joules(f64),
}

/// Period of one nearest-neighbour bond's oscillation, T0 = 2 pi / sqrt(Phi''(a)) with
/// Phi''(a) = 72 E/a^2, in tau.
pub fn lj_period() -> f64 {
    2.0 * std::f64::consts::PI / 72f64.sqrt()
}

/// Longitudinal sound speed along [100] of the lattice at the paper's gamma, a/tau: the one
/// definition (scene validation and the absorber's pulse test use it too). A static lattice
/// sum at nn = 0.98 a (docs/model.md, "The paper's model and the facts derived from it");
/// c_l = SOUND_SPEED · sqrt(E / m) in any units.
pub const SOUND_SPEED: f64 = 9.30;

/// The ball's volume V_s = π d³ / 6, m³, for a diameter in mm.
pub fn ball_volume_m3(diameter_mm: f64) -> f64 {
    let d = diameter_mm * 1e-3;
    std::f64::consts::PI * d * d * d / 6.0
}

/// The scale of each reduced unit in SI, fixed by a scene.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Units {
    /// a in metres.
    pub a_m: f64,
    /// E in joules.
    pub energy_j: f64,
    /// m in kilograms.
    pub mass_kg: f64,
    /// tau in seconds.
    pub tau_s: f64,
    /// V_p = V_s / N, the ball's volume per requested particle, m^3.
    pub particle_volume_m3: f64,
}

impl Units {
    /// The paper's rule for a ball of `diameter_mm` filled with `particles` particles of a
    /// metal of `density` (kg/m³): a = (1/gamma) (V_s / (beta V0 N))^(1/3); m = rho V_s / N;
    /// E = kappa H V_p (V_p = V_s / N) or an explicit energy.
    pub fn new(diameter_mm: f64, particles: f64, beta: f64, gamma: f64, density: f64, energy: EnergyRule) -> Self {
        let vs = ball_volume_m3(diameter_mm);
        let n = particles;
        let a_m = (vs / (beta * V0 * n)).cbrt() / gamma;
        let vp = vs / n;
        let mass_kg = density * vp;
        let energy_j = match energy {
            EnergyRule::Kappa { kappa, hardness_pa } => kappa * hardness_pa * vp,
            EnergyRule::Joules(e) => e,
        };
        let tau_s = a_m * (mass_kg / energy_j).sqrt();
        Self { a_m, energy_j, mass_kg, tau_s, particle_volume_m3: vp }
    }

    pub fn length_mm(&self, x: f64) -> f64 {
        x * self.a_m * 1e3
    }
    pub fn from_mm(&self, mm: f64) -> f64 {
        mm * 1e-3 / self.a_m
    }
    pub fn time_us(&self, t: f64) -> f64 {
        t * self.tau_s * 1e6
    }
    pub fn from_us(&self, us: f64) -> f64 {
        us * 1e-6 / self.tau_s
    }
    /// a/tau in m/s.
    pub fn speed_unit_m_s(&self) -> f64 {
        self.a_m / self.tau_s
    }
    pub fn speed_m_s(&self, v: f64) -> f64 {
        v * self.speed_unit_m_s()
    }
    pub fn from_m_s(&self, v: f64) -> f64 {
        v / self.speed_unit_m_s()
    }
    pub fn energy_j(&self, e: f64) -> f64 {
        e * self.energy_j
    }
}

/// A ball of another metal than the plate's, in the plate's units (the plate's particles have
/// m = E = 1): a ball particle's mass, the ball-ball bond energy and the ball-plate one. Both
/// bodies share the lattice spacing a, and each body's E is κ H V_p with its own hardness, so
/// the mass is ρ_ball / ρ_plate, the energy H_ball / H_plate, and the cross energy the
/// mixing rule's (docs/model.md, "Two metals").
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BallMaterial {
    pub mass: f64,
    pub energy: f64,
    pub cross_energy: f64,
}

impl BallMaterial {
    /// From the density and hardness ratios, ball over plate, and the mixed cross energy.
    pub fn new(density_ratio: f64, hardness_ratio: f64, cross_energy: f64) -> Self {
        Self { mass: density_ratio, energy: hardness_ratio, cross_energy }
    }
}

/// The dimensionless impact parameter B = rho v^2 / H.
pub fn impact_parameter(density: f64, speed_m_s: f64, hardness_pa: f64) -> f64 {
    density * speed_m_s * speed_m_s / hardness_pa
}
