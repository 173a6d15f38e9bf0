//! CPU-only checks of the lattices, the f64 reference physics and the unit conversions
//! against docs/model.md ("The paper's model and the facts derived from it"). No GPU.

mod common;

use std::collections::HashSet;

use common::{fcc_block, Rng};
use crater::scene::{builtin_metals, Scene, KGF_MM2_TO_PA};
use crater::sim::lattice::{self, V0};
use crater::sim::params::flags;
use crater::sim::{reference, setup};
use crater::units::{self, Units};
use glam::DVec3;

const SQRT2: f64 = std::f64::consts::SQRT_2;

/// A scene with `n` requested ball particles (copper, 1046 m/s, default model).
fn scene_with(n: u32, extra: &str) -> Scene {
    let text = format!(
        "[projectile]\nmetal = \"copper\"\nparticles = {n}\nspeed_m_s = 1046\n\
         [target]\nwidth_diameters = 2.0\nthickness_diameters = 1.0\n{extra}"
    );
    Scene::from_toml_str(&text, "<inline>", &[]).unwrap_or_else(|e| panic!("scene: {e}"))
}

/// Distance from each site to its nearest other site, via a hash of the lattice cells (O(N)).
fn nearest_distances(sites: &[DVec3], cell: f64) -> Vec<f64> {
    use std::collections::HashMap;
    let key = |p: DVec3| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64, (p.z / cell).floor() as i64);
    let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
    for (i, p) in sites.iter().enumerate() {
        grid.entry(key(*p)).or_default().push(i);
    }
    sites
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let (cx, cy, cz) = key(*p);
            let mut best = f64::INFINITY;
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        if let Some(list) = grid.get(&(cx + dx, cy + dy, cz + dz)) {
                            for &j in list {
                                if j != i {
                                    best = best.min((sites[j] - *p).length());
                                }
                            }
                        }
                    }
                }
            }
            best
        })
        .collect()
}

/// Sites as integer multiples of the half cube edge h (exact for lattice points).
fn as_ints(sites: &[DVec3], h: f64) -> HashSet<(i64, i64, i64)> {
    sites.iter().map(|p| ((p.x / h).round() as i64, (p.y / h).round() as i64, (p.z / h).round() as i64)).collect()
}

#[test]
fn ball_sites_are_fcc_at_nn_and_fill_the_sphere() {
    for &(radius, nn) in &[(3.0, 0.98), (5.3, 0.98), (7.7, 0.978)] {
        let sites = lattice::ball(radius, nn);
        let h = nn / SQRT2;
        // Every site's nearest neighbour at exactly nn (f64 rounding of i*h only).
        let nd = nearest_distances(&sites, nn * 1.01);
        for (p, d) in sites.iter().zip(&nd) {
            assert!((d - nn).abs() < 1e-12 * nn, "site {p}: nearest neighbour at {d}, expected {nn}");
        }
        // Inside the sphere, and the sphere is complete: the same set as an independent
        // enumeration from the primitive FCC basis (0,h,h), (h,0,h), (h,h,0).
        assert!(sites.iter().all(|p| p.length() <= radius * (1.0 + 1e-9)));
        let got = as_ints(&sites, h);
        assert_eq!(got.len(), sites.len(), "duplicate sites");
        let k = (2.0 * radius / h).ceil() as i64 + 2;
        let mut want = HashSet::new();
        for i in -k..=k {
            for j in -k..=k {
                for l in -k..=k {
                    let (x, y, z) = (j + l, i + l, i + j);
                    let p = DVec3::new(x as f64, y as f64, z as f64) * h;
                    if p.length() <= radius {
                        want.insert((x, y, z));
                    }
                }
            }
        }
        assert_eq!(got, want, "radius {radius}: carved set differs from the FCC sites in the sphere");
        // Centred on a site: the centre of mass is the origin.
        let com = sites.iter().copied().sum::<DVec3>() / sites.len() as f64;
        assert!(com.length() < 1e-9, "centre of mass {com}");
        // Memory order follows z (the docs promise (z, y, x) order).
        assert!(sites.windows(2).all(|w| (w[0].z, w[0].y, w[0].x) <= (w[1].z, w[1].y, w[1].x)));
    }
}

#[test]
fn ball_count_matches_the_requested_particles() {
    // With beta = 1 the lattice spacing is chosen so that the sphere's volume holds exactly N
    // lattice cells of volume V0 (gamma a)^3; the carved count differs from N by the
    // lattice-counting error of the sphere's surface, a share that falls as N^(-1/3).
    // Measured: 300 -> 321 (+7.0%), 500 -> 531 (+6.2%), 1000 -> 959 (-4.1%), 2400 -> 2347
    // (-2.2%), 10319 -> 10185 (-1.3%), 30814 -> 30885 (+0.2%): at most 0.49 N^(-1/3), so we
    // allow 0.6 N^(-1/3) per size (9% at N = 300, 6% at 1000, 2.8% at 10000).
    // A wrong spacing is a bias, not scatter: over 17 sizes from 2000 to 37000 the mean
    // deviation is measured -0.22%; a 1% error in a would shift it by 3%. We allow 0.6%.
    let carved = |n: u32| {
        let scene = scene_with(n, "");
        let u = Units::from_scene(&scene);
        let d = u.from_mm(scene.projectile.diameter_mm);
        lattice::ball(0.5 * d, scene.model.gamma).len()
    };
    for &n in &[300u32, 500, 1000, 4000, 10_000] {
        let count = carved(n);
        let rel = count as f64 / n as f64 - 1.0;
        let tol = 0.6 * (n as f64).powf(-1.0 / 3.0);
        eprintln!("requested {n}: carved {count} ({:+.2}%, allowed {:.2}%)", 100.0 * rel, 100.0 * tol);
        assert!(rel.abs() < tol, "requested {n}, carved {count} ({:+.2}%)", 100.0 * rel);
    }
    let mut sum = 0.0;
    let mut k = 0;
    let mut n = 2000.0f64;
    while n < 40_000.0 {
        let count = carved(n as u32);
        sum += count as f64 / (n as u32) as f64 - 1.0;
        k += 1;
        n *= 1.2;
    }
    let mean = sum / k as f64;
    eprintln!("mean deviation over {k} sizes: {:+.3}%", 100.0 * mean);
    assert!(mean.abs() < 0.006, "mean deviation {:+.3}%: the spacing is biased", 100.0 * mean);
}

#[test]
fn setup_reports_what_it_carved() {
    let scene = scene_with(2000, "");
    let st = setup::build(&scene).expect("build");
    let d = st.units.from_mm(scene.projectile.diameter_mm);
    let ball = lattice::ball(0.5 * d, scene.model.gamma);
    assert_eq!(st.info.requested_ball_particles, 2000);
    assert_eq!(st.info.ball_particles, ball.len());
    let is_ball = |p: &[f32; 4]| (p[3] as u32) & flags::BALL != 0;
    let n_ball = st.system.pos.iter().filter(|p| is_ball(p)).count();
    assert_eq!(n_ball, st.info.ball_particles);
    assert_eq!(st.system.n() - n_ball, st.info.plate_particles);
    assert!((st.info.ball_diameter - d).abs() < 1e-12 * d);
    // The ball starts just outside the cutoff above the plate's top layer (z = 0) and moves
    // down at the impact speed; the plate is at rest.
    let ball_low = st.system.pos.iter().filter(|p| is_ball(p)).map(|p| p[2] as f64).fold(f64::MAX, f64::min);
    let plate_top = st.system.pos.iter().filter(|p| !is_ball(p)).map(|p| p[2] as f64).fold(f64::MIN, f64::max);
    assert_eq!(plate_top, 0.0);
    assert!((ball_low - plate_top - st.info.gap).abs() < 1e-5, "gap {} vs {}", ball_low - plate_top, st.info.gap);
    assert!(st.info.gap > scene.model.cutoff, "ball and plate interact before the impact");
    let v = st.units.from_m_s(1046.0);
    assert!((st.info.speed - v).abs() < 1e-12 * v);
    for (p, vel) in st.system.pos.iter().zip(&st.system.vel) {
        if is_ball(p) {
            assert_eq!([vel[0], vel[1]], [0.0, 0.0]);
            assert!((vel[2] as f64 + v).abs() < 1e-6 * v);
        } else {
            assert_eq!(vel, &[0.0; 4]);
        }
    }
    assert_eq!(st.info.lj_period, units::lj_period());
}

#[test]
fn plate_top_layer_spacing_and_counts() {
    for &(hw, t, nn) in &[(5.0, 3.0, 0.98), (8.3, 4.4, 0.98), (6.0, 6.0, 0.978)] {
        let (sites, top) = lattice::plate(hw, t, nn);
        assert_eq!(sites.len(), top.len());
        let h = nn / SQRT2;
        // The top layer is z = 0 exactly, is what `top` marks, and nothing lies above it.
        for (p, is_top) in sites.iter().zip(&top) {
            assert!(p.z <= 0.0, "site above the top layer: {p}");
            assert_eq!(*is_top, p.z == 0.0, "top flag wrong at {p}");
        }
        // Spacing: every nearest neighbour at nn.
        let nd = nearest_distances(&sites, nn * 1.01);
        assert!(nd.iter().all(|d| (d - nn).abs() < 1e-12 * nn), "a nearest neighbour is not at nn");
        // Extent: whole half-cells, within h/2 of what was asked; the axis x = y = 0 holds sites.
        let nw = (hw / h).round() as i64;
        let nt = (t / h).round() as i64;
        let xmax = sites.iter().map(|p| p.x).fold(f64::MIN, f64::max);
        let zmin = sites.iter().map(|p| p.z).fold(f64::MAX, f64::min);
        assert!((xmax - nw as f64 * h).abs() < 1e-12 && (xmax - hw).abs() <= 0.5 * h + 1e-12);
        assert!((zmin + nt as f64 * h).abs() < 1e-12 && (-zmin - t).abs() <= 0.5 * h + 1e-12);
        assert!(sites.iter().any(|p| p.x == 0.0 && p.y == 0.0 && p.z == 0.0));
        // Counts: nt + 1 layers of the (2 nw + 1)^2 square, every other site taken; layers
        // alternate between (M^2 + 1)/2 (the layer with a site on the axis) and (M^2 - 1)/2.
        let m2 = ((2 * nw + 1) * (2 * nw + 1)) as usize;
        let want: usize = (0..=nt).map(|kz| if kz % 2 == 0 { m2.div_ceil(2) } else { m2 / 2 }).sum();
        assert_eq!(sites.len(), want);
        assert_eq!(top.iter().filter(|t| **t).count(), m2.div_ceil(2));
        // And the density is the FCC density 1/(V0 nn^3), each site owning a cell of h^3 * 2.
        let vol = ((2 * nw + 1) as f64 * h).powi(2) * ((nt + 1) as f64 * h);
        let rel = sites.len() as f64 / vol / lattice::density(nn) - 1.0;
        assert!(rel.abs() < 1e-2, "density off by {rel:e}");
        // Memory order follows z, top layer first (the renderer draws front to back).
        assert!(sites.windows(2).all(|w| w[0].z >= w[1].z));
    }
}

#[test]
fn fcc_density_is_the_inverse_cell_volume() {
    // 4 sites per cube of edge sqrt(2) nn.
    for nn in [0.95, 0.98, 1.0] {
        let edge = SQRT2 * nn;
        assert!((lattice::density(nn) - 4.0 / edge.powi(3)).abs() < 1e-12);
    }
    let blk = fcc_block(20, 1.0);
    assert_eq!(blk.len(), 4000);
    assert!((V0 - 0.5f64.sqrt()).abs() < 1e-15);
}

/// Energy per particle by the explicit shell sum of docs/model.md: 12 at r, 6 at sqrt2 r,
/// 24 at sqrt3 r, 12 at 2r (sqrt5 r = 2.19 a > 2.1 a is cut off), half of each pair.
fn shell_energy(r: f64) -> f64 {
    let phi = |x: f64| x.powi(-12) - 2.0 * x.powi(-6);
    0.5 * (12.0 * phi(r) + 6.0 * phi(2f64.sqrt() * r) + 24.0 * phi(3f64.sqrt() * r) + 12.0 * phi(2.0 * r))
}

#[test]
fn relaxed_fcc_lattice_matches_method_md() {
    let (nn, e) = reference::relaxed_fcc(2.1, 0.9, 1.05);
    eprintln!("relaxed FCC: nn = {nn:.6} a, E = {e:.6} E/particle");
    // docs/model.md: minimum at 0.978 a with -7.880 E (table: -7.8802).
    assert!((nn - 0.978).abs() < 5e-4, "relaxed nn {nn}");
    assert!((e + 7.880).abs() < 5e-4, "relaxed energy {e}");
    assert!((e + 7.8802).abs() < 1e-4, "relaxed energy {e} vs the table's -7.8802");
    // At the paper's gamma = 0.98: -7.8795 E (table value, 4 decimals).
    let e98 = reference::fcc_energy_per_particle(0.98, 2.1);
    assert!((e98 + 7.8795).abs() < 1e-4, "E(0.98) = {e98}");
    // The lattice sum agrees with the explicit shell sum (a different code path).
    for r in [0.96, 0.978, 0.98, 1.0] {
        let (a, b) = (reference::fcc_energy_per_particle(r, 2.1), shell_energy(r));
        assert!((a - b).abs() < 1e-12, "r = {r}: lattice sum {a} vs shells {b}");
    }
    // It is a minimum: the energy is higher on both sides.
    assert!(reference::fcc_energy_per_particle(nn - 0.01, 2.1) > e);
    assert!(reference::fcc_energy_per_particle(nn + 0.01, 2.1) > e);
    // Below 1: the outer shells attract (gamma < 1, docs/model.md).
    assert!(nn < 1.0);
}

#[test]
fn lj_force_is_minus_the_potential_derivative() {
    let phi = |r: f64| reference::lj(r * r).0;
    // At a: Phi = -E (the binding energy) and no force.
    let (p1, f1) = reference::lj(1.0);
    assert_eq!(p1, -1.0);
    assert_eq!(f1, 0.0);
    // Shifted potential: zero at the cutoff.
    assert!((phi(2.1) - reference::lj_shift(2.1)).abs() < 1e-15);
    // f(r) = -dPhi/dr, by central differences with step 1e-5 (truncation error
    // ~ h^2 Phi''' / 6 ~ 1e-9 relative, rounding ~ 1e-16 Phi / h ~ 1e-11).
    for r in [0.85, 0.9, 0.95, 1.05, 1.12, 1.3, 1.6, 2.0, 2.09] {
        let h = 1e-5;
        let fd = -(phi(r + h) - phi(r - h)) / (2.0 * h);
        let (_, f_over_r) = reference::lj(r * r);
        let f = f_over_r * r;
        let rel = (f - fd).abs() / fd.abs();
        assert!(rel < 1e-6, "r = {r}: f = {f}, -dPhi/dr = {fd}, relative error {rel:e}");
        // Sign: repulsive inside a, attractive outside.
        assert_eq!(f > 0.0, r < 1.0, "r = {r}: wrong sign");
        // Against the closed form of docs/model.md, 12 [(1/r)^13 - (1/r)^7].
        let closed = 12.0 * (r.powi(-13) - r.powi(-7));
        assert!((f - closed).abs() < 1e-12 * closed.abs().max(1.0));
    }
    // The bond's spring constant Phi''(a) = 72 E/a^2 (sets T0).
    let h = 1e-4;
    let k = (phi(1.0 + h) - 2.0 * phi(1.0) + phi(1.0 - h)) / (h * h);
    assert!((k - 72.0).abs() < 1e-3 * 72.0, "Phi''(a) = {k}");
}

/// A perturbed FCC cluster, no two particles closer than ~0.8 a.
fn cluster(seed: u64) -> Vec<DVec3> {
    let mut rng = Rng::new(seed);
    fcc_block(8, 0.98).into_iter().map(|p| p + rng.vec(0.07)).collect()
}

#[test]
fn reference_forces_obey_newtons_third_law_and_the_energy() {
    let pos = cluster(7);
    let f = reference::forces(&pos, 2.1);
    let total: DVec3 = f.iter().copied().sum();
    let scale: f64 = f.iter().map(|x| x.length()).sum();
    eprintln!("{} particles: |sum F| = {:.3e}, sum |F| = {scale:.3e}", pos.len(), total.length());
    // Each pair adds +f and -f: only f64 rounding remains.
    assert!(scale > 100.0, "the cluster should be strained");
    assert!(total.length() < 1e-12 * scale, "|sum F| = {:e}", total.length());
    // Total torque is zero too (central forces).
    let torque: DVec3 = pos.iter().zip(&f).map(|(r, f)| r.cross(*f)).sum();
    assert!(torque.length() < 1e-11 * scale, "torque {torque}");
    // F_i = -dU/dr_i for the potential energy (the force's cutoff and the energy's agree),
    // by central differences (h = 1e-6 a: error ~ 1e-9 of |F|); shifted or not alike.
    for shift in [0.0, reference::lj_shift(2.1)] {
        for &i in &[0usize, 37, 101, 200] {
            for axis in 0..3 {
                let mut p = pos.clone();
                let h = 1e-6;
                p[i][axis] += h;
                let up = reference::potential_energy(&p, 2.1, shift);
                p[i][axis] -= 2.0 * h;
                let down = reference::potential_energy(&p, 2.1, shift);
                let fd = -(up - down) / (2.0 * h);
                let err = (fd - f[i][axis]).abs();
                assert!(
                    err < 1e-5 * f[i].length().max(1.0),
                    "particle {i} axis {axis}: F = {}, -dU/dx = {fd}",
                    f[i][axis]
                );
            }
        }
    }
    // Pairs beyond the cutoff do not interact.
    let two = [DVec3::ZERO, DVec3::new(2.1 + 1e-9, 0.0, 0.0)];
    assert_eq!(reference::forces(&two, 2.1), vec![DVec3::ZERO; 2]);
    assert_eq!(reference::potential_energy(&two, 2.1, 0.0), 0.0);
}

/// Worst total-energy error of a stretched dimer over 1000 steps of `tau`.
fn dimer_energy_error(tau: f64) -> (f64, f64) {
    let mut pos = vec![DVec3::ZERO, DVec3::new(1.05, 0.0, 0.0)];
    let mut vel = vec![DVec3::ZERO; 2];
    let mut f = reference::forces(&pos, 2.1);
    let e0 = reference::potential_energy(&pos, 2.1, 0.0);
    let mut worst: f64 = 0.0;
    for _ in 0..1000 {
        reference::verlet_step(&mut pos, &mut vel, &mut f, tau, 2.1);
        let e = reference::potential_energy(&pos, 2.1, 0.0) + reference::kinetic_energy(&vel);
        worst = worst.max((e - e0).abs());
    }
    assert!((vel[0] + vel[1]).length() < 1e-12, "dimer momentum not conserved");
    (worst, e0 + 1.0) // vibration energy above the bond's minimum -E
}

#[test]
fn verlet_step_is_second_order() {
    // A dimer (reduced mass 1/2, omega = 12/tau) stretched to 1.05 a. Velocity Verlet's energy
    // error is bounded and O(tau^2): about (omega tau)^2 / 8 of the vibration energy, 1e-3 at
    // tau = T0/100. Measured 1.8e-3 at T0/100; halving tau must quarter it (ratio 4, we allow
    // 3.5-4.5); a first-order scheme would give 2.
    let t0 = units::lj_period();
    let (e1, ev) = dimer_energy_error(t0 / 100.0);
    let (e2, _) = dimer_energy_error(t0 / 200.0);
    eprintln!(
        "dimer: energy error {:.3e} (T0/100), {:.3e} (T0/200) of {ev:.3e}; ratio {:.3}",
        e1 / ev,
        e2 / ev,
        e1 / e2
    );
    assert!(e1 < 4e-3 * ev, "energy error {:e} of the vibration energy", e1 / ev);
    assert!((3.5..4.5).contains(&(e1 / e2)), "error ratio {} for half the step", e1 / e2);
}

#[test]
fn units_follow_the_papers_rules() {
    let scene = scene_with(1000, "");
    let cu = builtin_metals().into_iter().find(|m| m.name == "copper").unwrap();
    assert_eq!(cu.density, 8900.0);
    assert!((cu.hardness_pa - 65.0 * KGF_MM2_TO_PA).abs() < 1e-3);
    // B = rho v^2 / H: 8900 * 1046^2 / (65 * 9.80665e6) = 15.277. The paper says "B = 15":
    // that is this value rounded (1.8% off), so we check the exact value within 0.5% and the
    // paper's rounded value within 2%.
    let b = units::impact_parameter(cu.density, 1046.0, cu.hardness_pa);
    eprintln!("copper at 1046 m/s: B = {b:.4}");
    assert!((b - 15.277).abs() < 0.005 * 15.277, "B = {b}");
    assert!((b - 15.0).abs() < 0.02 * 15.0, "B = {b}, the paper's value is 15");

    let u = Units::from_scene(&scene);
    let d = 9.4e-3;
    let vs = std::f64::consts::PI * d * d * d / 6.0;
    let n = 1000.0;
    let vp = vs / n;
    let (gamma, beta) = (scene.model.gamma, scene.model.beta);
    let kappa = match scene.model.binding {
        crater::scene::Binding::Kappa(k) => k,
        _ => panic!("default binding is kappa"),
    };
    let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * y.abs();
    assert!(close(u.particle_volume_m3, vp));
    // a = (1/gamma) (V_s / (beta V0 N))^(1/3)
    assert!(close(u.a_m, (vs / (beta * V0 * n)).cbrt() / gamma));
    // The FCC lattice at nn = gamma a has volume V0 (gamma a)^3 = V_p / beta per site.
    assert!(close(V0 * (gamma * u.a_m).powi(3), vp / beta));
    assert!(close(u.mass_kg, 8900.0 * vp));
    assert!(close(u.energy_j, kappa * cu.hardness_pa * vp));
    assert!(close(u.tau_s, u.a_m * (u.mass_kg / u.energy_j).sqrt()));
    // The lattice's number density times m is the metal's density (beta = 1).
    let rho = lattice::density(gamma) / u.a_m.powi(3) * u.mass_kg;
    assert!((rho - 8900.0).abs() < 1e-9 * 8900.0, "lattice density {rho} kg/m^3");
    // The dimensionless speed m v^2 / E equals B / kappa (the dimensional argument of docs/model.md);
    // in reduced units m = E = 1, so it is the reduced speed squared.
    let v = u.from_m_s(1046.0);
    assert!((v * v - b / kappa).abs() < 1e-9 * b / kappa, "m v^2/E = {} vs B/kappa = {}", v * v, b / kappa);
    // Round trips and the derived units.
    assert!(close(u.length_mm(u.from_mm(9.4)), 9.4));
    assert!(close(u.time_us(u.from_us(40.0)), 40.0));
    assert!(close(u.speed_m_s(v), 1046.0));
    assert!(close(u.speed_unit_m_s(), u.a_m / u.tau_s));
    assert!(close(u.energy_j(2.0), 2.0 * u.energy_j));
    // The model's sound speed c_l = 9.30 sqrt(E/m) (Scene::sound_speed_m_s).
    assert!((scene.sound_speed_m_s() - units::SOUND_SPEED * u.speed_unit_m_s()).abs() < 1e-9 * scene.sound_speed_m_s());
    // T0 = 2 pi / sqrt(72) tau = 0.7405 tau.
    let t0 = units::lj_period();
    assert!((t0 - 0.7405).abs() < 5e-5, "T0 = {t0}");
    assert!((t0 - 2.0 * std::f64::consts::PI / 72f64.sqrt()).abs() < 1e-15);
}

#[test]
fn units_scale_with_the_scene() {
    // E linear in H at a fixed particle size; a scales as N^(-1/3); an explicit energy_j wins.
    let u1 = Units::from_scene(&scene_with(1000, ""));
    let u8 = Units::from_scene(&scene_with(8000, ""));
    assert!((u1.a_m / u8.a_m - 2.0).abs() < 1e-12);
    let ue = Units::from_scene(&scene_with(1000, "[model]\nenergy_j = 0.5\n"));
    assert_eq!(ue.energy_j, 0.5);
    assert_eq!(ue.a_m, u1.a_m);
    let uk = Units::from_scene(&scene_with(1000, "[model]\nkappa = 0.6\n"));
    assert!((uk.energy_j / u1.energy_j - 0.6 / crater::scene::schema::DEFAULT_KAPPA).abs() < 1e-12);
    assert!((u1.tau_s / uk.tau_s - (0.6f64 / crater::scene::schema::DEFAULT_KAPPA).sqrt()).abs() < 1e-12);
}
