//! The f64 CPU reference of the GPU passes: the pair potential, forces (all pairs, so it
//! shares no code with the cell lists it checks), potential energy, a velocity Verlet step,
//! and FCC lattice sums; and the same for two metals ([`Bodies`]: per-body masses and bond
//! energies). Plain Rust, used by tests and small checks; never by a run.

use glam::DVec3;

use crate::units::BallMaterial;

/// Which particles are the ball's, and the ball's material in the plate's units (the plate's
/// particles have m = E = 1): the two-metal model of docs/model.md, "Two metals". A particle
/// past the end of `is_ball` is the plate's, so [`Bodies::ONE`] (no ball particles) is one
/// metal, and the one-metal functions below are the two-metal ones with it (a factor of 1 is
/// exact, so they give the same bits).
pub struct Bodies<'a> {
    pub is_ball: &'a [bool],
    pub ball: BallMaterial,
}

impl Bodies<'_> {
    /// One metal: every particle alike, m = E = 1.
    pub const ONE: Bodies<'static> =
        Bodies { is_ball: &[], ball: BallMaterial { mass: 1.0, energy: 1.0, cross_energy: 1.0 } };

    fn ball(&self, i: usize) -> bool {
        self.is_ball.get(i).copied().unwrap_or(false)
    }
    /// The bond energy between particles i and j, E.
    pub fn energy(&self, i: usize, j: usize) -> f64 {
        match (self.ball(i), self.ball(j)) {
            (false, false) => 1.0,
            (true, true) => self.ball.energy,
            _ => self.ball.cross_energy,
        }
    }
    /// The mass of particle i, m.
    pub fn mass(&self, i: usize) -> f64 {
        if self.ball(i) {
            self.ball.mass
        } else {
            1.0
        }
    }
}

/// [`forces`] with two metals: each pair's force scaled by its bond energy.
pub fn forces_two(pos: &[DVec3], bodies: &Bodies<'_>, cutoff: f64) -> Vec<DVec3> {
    let rc2 = cutoff * cutoff;
    let mut f = vec![DVec3::ZERO; pos.len()];
    for i in 0..pos.len() {
        for j in (i + 1)..pos.len() {
            let d = pos[i] - pos[j];
            let r2 = d.length_squared();
            if r2 < rc2 {
                let fr = bodies.energy(i, j) * lj(r2).1;
                f[i] += d * fr;
                f[j] -= d * fr;
            }
        }
    }
    f
}

/// [`potential_energy`] with two metals, E.
pub fn potential_energy_two(pos: &[DVec3], bodies: &Bodies<'_>, cutoff: f64, shift: f64) -> f64 {
    let rc2 = cutoff * cutoff;
    let mut e = 0.0;
    for i in 0..pos.len() {
        for j in (i + 1)..pos.len() {
            let r2 = (pos[i] - pos[j]).length_squared();
            if r2 < rc2 {
                e += bodies.energy(i, j) * (lj(r2).0 - shift);
            }
        }
    }
    e
}

/// [`kinetic_energy`] with two metals, E.
pub fn kinetic_energy_two(vel: &[DVec3], bodies: &Bodies<'_>) -> f64 {
    vel.iter().enumerate().map(|(i, v)| 0.5 * bodies.mass(i) * v.length_squared()).sum()
}

/// [`verlet_step`] with two metals: a = F / m. `force` holds the forces (not accelerations).
pub fn verlet_step_two(
    pos: &mut [DVec3],
    vel: &mut [DVec3],
    force: &mut Vec<DVec3>,
    bodies: &Bodies<'_>,
    tau: f64,
    cutoff: f64,
) {
    for i in 0..pos.len() {
        vel[i] += 0.5 * tau * force[i] / bodies.mass(i);
        pos[i] += tau * vel[i];
    }
    *force = forces_two(pos, bodies, cutoff);
    for i in 0..pos.len() {
        vel[i] += 0.5 * tau * force[i] / bodies.mass(i);
    }
}

/// Lennard-Jones 12-6 with a = E = 1: returns (Phi(r), f(r)/r) for squared distance `r2`.
/// f(r) = -dPhi/dr, positive = repulsive.
pub fn lj(r2: f64) -> (f64, f64) {
    let inv2 = 1.0 / r2;
    let s6 = inv2 * inv2 * inv2;
    (s6 * (s6 - 2.0), 12.0 * inv2 * s6 * (s6 - 1.0))
}

/// Phi at the cutoff, subtracted per pair by the shifted potential.
pub fn lj_shift(cutoff: f64) -> f64 {
    lj(cutoff * cutoff).0
}

/// Forces on every particle from every other within `cutoff`, O(N^2).
pub fn forces(pos: &[DVec3], cutoff: f64) -> Vec<DVec3> {
    forces_two(pos, &Bodies::ONE, cutoff)
}

/// Potential energy of the whole set, each pair once, minus `shift` per pair, in E.
pub fn potential_energy(pos: &[DVec3], cutoff: f64, shift: f64) -> f64 {
    potential_energy_two(pos, &Bodies::ONE, cutoff, shift)
}

pub fn kinetic_energy(vel: &[DVec3]) -> f64 {
    kinetic_energy_two(vel, &Bodies::ONE)
}

/// One velocity Verlet step of length `tau` (m = 1). `force` holds F(r^k) on entry and
/// F(r^{k+1}) on return.
pub fn verlet_step(pos: &mut [DVec3], vel: &mut [DVec3], force: &mut Vec<DVec3>, tau: f64, cutoff: f64) {
    verlet_step_two(pos, vel, force, &Bodies::ONE, tau, cutoff)
}

/// Energy per particle of a perfect FCC lattice with nearest-neighbour distance `nn`, summed
/// over every site within `cutoff` (each pair shared by two particles, so half of each).
pub fn fcc_energy_per_particle(nn: f64, cutoff: f64) -> f64 {
    let h = nn / std::f64::consts::SQRT_2;
    let k = (cutoff / h).ceil() as i64 + 1;
    let rc2 = cutoff * cutoff;
    let mut e = 0.0;
    for iz in -k..=k {
        for iy in -k..=k {
            for ix in -k..=k {
                if (ix + iy + iz).rem_euclid(2) != 0 || (ix, iy, iz) == (0, 0, 0) {
                    continue;
                }
                let r2 = ((ix * ix + iy * iy + iz * iz) as f64) * h * h;
                if r2 < rc2 {
                    e += 0.5 * lj(r2).0;
                }
            }
        }
    }
    e
}

/// The nearest-neighbour distance that minimises [`fcc_energy_per_particle`] in [lo, hi]
/// (golden-section search), and the energy there.
pub fn relaxed_fcc(cutoff: f64, lo: f64, hi: f64) -> (f64, f64) {
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo, hi);
    let f = |x: f64| fcc_energy_per_particle(x, cutoff);
    let mut c = b - g * (b - a);
    let mut d = a + g * (b - a);
    while (b - a).abs() > 1e-10 {
        if f(c) < f(d) {
            b = d;
        } else {
            a = c;
        }
        c = b - g * (b - a);
        d = a + g * (b - a);
    }
    let x = 0.5 * (a + b);
    (x, f(x))
}
