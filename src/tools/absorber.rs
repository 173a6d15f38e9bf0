//! How much of a wave the `absorbing_boundary` layer sends back: the pulse-reflection test.
//!
//! A plane longitudinal wave along [001] moves the FCC lattice's (002) planes rigidly, so the
//! plate under such a wave is exactly a chain of planes: each plane a particle of mass m (per
//! lattice site), pushed by the planes within the cutoff through the LJ pair forces summed
//! over one plane's sites (f64, the scene's cutoff and nearest-neighbour distance, plain
//! truncation). It is the lattice with periodic sides, which a finite GPU bar cannot be: in a
//! bar with free sides the pulse disperses into bar modes that trail far behind it. The chain
//! stands on the absorbing layer at its bottom, damped exactly as the
//! `absorbing_boundary` stage damps the plate (v <- v exp(-rate s^power tau) after the second
//! kick, s the depth into the layer over its thickness, 0 at its inner edge and 1 at the
//! plate's face).
//!
//! A longitudinal pulse is launched downwards in the interior as a one-way travelling wave: a
//! Gaussian compressive strain eps(z) = -eps0 exp(-((z - z0)/sigma)^2), with the matching
//! displacement (its integral) and velocity v = c_l eps. The pulse enters the layer, and
//! whatever the layer reflects (from its ramp, or from the plate's bottom face behind it)
//! comes back up into the interior. The reflected share is the interior's energy (kinetic
//! plus half of each pair of planes' potential energy), once the pulse has gone into the
//! layer, over the pulse's energy at the start. A second run without the pulse is
//! subtracted, so the free top's own relaxation does not count.
//!
//! Lengths in a, times in tau, like the rest of `sim`. Used by `crater absorber` and the
//! tests.

use crate::sim::reference::lj;
use crate::units::lj_period;

/// Longitudinal sound speed along [100] of the lattice at nn = 0.98 a, a/tau.
pub const C_L: f64 = crate::units::SOUND_SPEED;

/// One pulse-reflection experiment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PulseSpec {
    /// Nearest-neighbour distance of the lattice, a.
    pub nn: f64,
    /// Cutoff radius of the pair potential, a.
    pub cutoff: f64,
    /// Length of the undamped interior above the layer, a.
    pub interior: f64,
    /// The layer: thickness, a, the damping rate at the bottom face, per T0, and the power of
    /// its profile (rate s^power).
    pub thickness: f64,
    pub rate_per_t0: f64,
    pub power: f64,
    /// The pulse's Gaussian half width sigma, a, and its peak strain.
    pub sigma: f64,
    pub strain: f64,
    /// Fixed time step, in T0.
    pub step_fraction: f64,
}

impl Default for PulseSpec {
    fn default() -> Self {
        Self {
            nn: crate::scene::schema::DEFAULT_GAMMA,
            cutoff: crate::scene::schema::DEFAULT_CUTOFF,
            interior: 96.0,
            thickness: 4.0,
            rate_per_t0: 7.0,
            power: 5.0,
            sigma: 3.0,
            strain: 0.01,
            step_fraction: 0.02,
        }
    }
}

/// What one experiment measured.
#[derive(Debug, Clone, PartialEq)]
pub struct PulseResult {
    pub spec: PulseSpec,
    /// Planes in the chain (interior and layer).
    pub planes: usize,
    pub steps: u64,
    /// The pulse's energy at the start (kinetic and strain), E.
    pub e0: f64,
    /// The reflected share: the interior's mean energy (less the no-pulse run's) over the
    /// window after the pulse has gone into the layer, over `e0`.
    pub reflected: f64,
    /// The window, tau.
    pub window: (f64, f64),
    /// (time tau, interior energy over e0, pulse run less baseline) per sample.
    pub curve: Vec<(f64, f64)>,
}

/// The pair force and energy between two planes `k` apart (k >= 1) at distance `d`, per site:
/// (energy, force along the normal, positive = repulsive). Plane k's sites are offset in the
/// plane by the FCC stacking (sites (i, j) h with i + j + k even, h = nn / sqrt 2).
fn plane_pair(k: usize, d: f64, nn: f64, cutoff: f64) -> (f64, f64) {
    let h = nn / std::f64::consts::SQRT_2;
    let reach = (cutoff / h).ceil() as i64 + 1;
    let (mut e, mut f) = (0.0, 0.0);
    for i in -reach..=reach {
        for j in -reach..=reach {
            if (i + j + k as i64).rem_euclid(2) != 0 {
                continue;
            }
            let r2 = ((i * i + j * j) as f64) * h * h + d * d;
            if r2 < cutoff * cutoff {
                let (phi, fr) = lj(r2);
                e += phi;
                f += fr * d;
            }
        }
    }
    (e, f)
}

/// The chain of planes: positions and velocities, a and a/tau.
struct Chain {
    z: Vec<f64>,
    v: Vec<f64>,
}

/// Forces on every plane (per site) and the potential energy each pair of planes puts on
/// each of its two planes (half each), E.
fn forces(c: &Chain, spec: &PulseSpec, kmax: usize) -> (Vec<f64>, Vec<f64>) {
    let n = c.z.len();
    let mut f = vec![0.0; n];
    let mut e = vec![0.0; n];
    for p in 0..n {
        for k in 1..=kmax {
            let q = p + k;
            if q >= n {
                break;
            }
            let d = c.z[p] - c.z[q]; // plane p is above plane q
            if d.abs() >= spec.cutoff {
                continue;
            }
            let (phi, fd) = plane_pair(k, d.abs(), spec.nn, spec.cutoff);
            let fd = fd * d.signum();
            f[p] += fd;
            f[q] -= fd;
            e[p] += 0.5 * phi;
            e[q] += 0.5 * phi;
        }
    }
    (f, e)
}

/// The spacing of the planes at which the chain's bulk is free of normal stress (the sum of
/// k F_k(k h) over the planes within the cutoff vanishes), a: the chain then starts at rest
/// apart from the small relaxation at its free ends. Bisection near the cubic lattice's
/// nn / sqrt 2.
pub fn stress_free_spacing(nn: f64, cutoff: f64) -> f64 {
    let h0 = nn / std::f64::consts::SQRT_2;
    let kmax = (cutoff / (0.9 * h0)).ceil() as usize + 1;
    let stress = |h: f64| -> f64 { (1..=kmax).map(|k| k as f64 * plane_pair(k, k as f64 * h, nn, cutoff).1).sum() };
    let (mut lo, mut hi) = (0.95 * h0, 1.05 * h0);
    if stress(lo).signum() == stress(hi).signum() {
        return h0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if stress(mid).signum() == stress(lo).signum() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Runs the chain with or without the pulse to `t_end` and returns (time, interior energy)
/// every `every` steps, and the number of steps. The interior is the planes that start above
/// the layer (a plane that drifts across the layer's edge is still counted where it began).
fn run_chain(spec: &PulseSpec, with_pulse: bool, t_end: f64, every: u64) -> (Vec<(f64, f64)>, u64, usize) {
    let h = stress_free_spacing(spec.nn, spec.cutoff);
    let n = ((spec.interior + spec.thickness) / h).round() as usize + 1;
    let bottom = -((n - 1) as f64) * h;
    let layer_top = bottom + spec.thickness;
    let z0 = -spec.interior / 4.0;
    let g = |z: f64| (-((z - z0) / spec.sigma).powi(2)).exp();
    // u(z) = -eps0 * (integral of g from below the pulse up to z): 0 below the pulse, a
    // constant shift above it; the trapezoid rule on a fine grid.
    let u = |z: f64| -> f64 {
        let (a, b) = (z0 - 6.0 * spec.sigma, z.clamp(z0 - 6.0 * spec.sigma, z0 + 6.0 * spec.sigma));
        if b <= a {
            return 0.0;
        }
        let m = 400;
        let dz = (b - a) / m as f64;
        let s: f64 = (0..=m).map(|i| g(a + i as f64 * dz) * if i == 0 || i == m { 0.5 } else { 1.0 }).sum();
        -spec.strain * s * dz
    };
    let mut c = Chain { z: Vec::with_capacity(n), v: Vec::with_capacity(n) };
    for p in 0..n {
        let z = -(p as f64) * h;
        if with_pulse {
            c.z.push(z + u(z));
            c.v.push(-C_L * spec.strain * g(z));
        } else {
            c.z.push(z);
            c.v.push(0.0);
        }
    }
    let kmax = (spec.cutoff / (0.9 * h)).ceil() as usize + 1;
    let interior: Vec<usize> = (0..n).filter(|&p| -(p as f64) * h > layer_top).collect();
    let tau = spec.step_fraction * lj_period();
    let rate = spec.rate_per_t0 / lj_period();
    let damp = |z: f64| -> f64 {
        let s = ((layer_top - z) / spec.thickness).clamp(0.0, 1.0);
        if s > 0.0 {
            (-rate * s.powf(spec.power) * tau).exp()
        } else {
            1.0
        }
    };
    let energy = |c: &Chain, e: &[f64]| -> f64 { interior.iter().map(|&p| 0.5 * c.v[p] * c.v[p] + e[p]).sum() };
    let (mut f, mut e) = forces(&c, spec, kmax);
    let mut curve = vec![(0.0, energy(&c, &e))];
    let mut steps = 0u64;
    let mut t = 0.0;
    while t < t_end {
        for _ in 0..every {
            for ((v, z), fp) in c.v.iter_mut().zip(c.z.iter_mut()).zip(&f).take(n) {
                *v += 0.5 * tau * fp;
                *z += tau * *v;
            }
            (f, e) = forces(&c, spec, kmax);
            for ((v, z), fp) in c.v.iter_mut().zip(&c.z).zip(&f).take(n) {
                *v += 0.5 * tau * fp;
                *v *= damp(*z);
            }
            steps += 1;
        }
        t = steps as f64 * tau;
        curve.push((t, energy(&c, &e)));
    }
    (curve, steps, n)
}

/// Runs one experiment: the chain with and without the pulse.
pub fn reflection(spec: &PulseSpec) -> PulseResult {
    // The pulse's centre starts a quarter of the way down the interior. It has gone into the
    // layer, and what the layer's far face sends back has come out of it, by t_in (its tail
    // 3 sigma behind the centre, two crossings of the layer); what came back stays in the
    // interior until it has gone up to the free top and down again, no earlier than the
    // pulse's front (3 sigma ahead) plus two interior crossings. The reflected share is the
    // interior's mean energy over that window.
    let c = C_L;
    let t_in = (0.75 * spec.interior + 3.0 * spec.sigma + 2.0 * spec.thickness) / c;
    let t_out = (0.75 * spec.interior - 3.0 * spec.sigma + 2.0 * spec.interior) / c;
    let window = (t_in, t_out.max(t_in + 1.0));
    let every = 10;
    let (pulse, steps, n) = run_chain(spec, true, window.1, every);
    let (base, _, _) = run_chain(spec, false, window.1, every);
    let e0 = pulse[0].1 - base[0].1;
    let curve: Vec<(f64, f64)> = pulse.iter().zip(&base).map(|(a, b)| (a.0, (a.1 - b.1) / e0)).collect();
    let inside: Vec<f64> = curve.iter().filter(|(t, _)| *t >= window.0 && *t <= window.1).map(|c| c.1).collect();
    let reflected = inside.iter().sum::<f64>() / inside.len().max(1) as f64;
    PulseResult { spec: *spec, planes: n, steps, e0, reflected, window, curve }
}
