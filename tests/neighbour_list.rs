//! The neighbour list (`integrator.skin` > 0) against the f64 reference and against the
//! 27-cell gather: forces at the start and after many steps on stale lists, NVE energy with
//! the list's energy pass, escaping particles, bitwise determinism and a checkpoint's exact
//! resume. Every test holds the GPU lock and needs an adapter (lavapipe in CI); none skips.

mod common;

use common::{fcc_block, gpu, gpu_lock, to_f64, Rng};
use crater::scene::{Effect, Potential};
use crater::sim::params::flags;
use crater::sim::setup::{StepPolicy, System};
use crater::sim::{reference, Simulation};
use crater::units::lj_period;
use glam::DVec3;

const RC: f64 = 2.1;
const NN: f64 = 0.98;
const SKIN: f64 = 0.3;

fn thermal_block(k: i64, amp: f64, vamp: f64, seed: u64) -> (Vec<DVec3>, Vec<DVec3>) {
    common::thermal_block(k, NN, amp, vamp, seed)
}

fn rel_l2(a: &[DVec3], b: &[DVec3]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (*x - *y).length_squared()).sum();
    let den: f64 = b.iter().map(|y| y.length_squared()).sum();
    (num / den).sqrt()
}

fn builds(sim: &Simulation) -> u32 {
    sim.list_state().unwrap().expect("a neighbour list").builds
}

#[test]
fn list_forces_match_the_reference_at_the_start() {
    let _g = gpu_lock();
    let (pos, vel) = thermal_block(14, 0.08, 0.0, 1);
    let sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau: 0.005 }, 3.0).with_skin(SKIN);
    let sim = Simulation::new(gpu(), &sys).unwrap();
    assert!(sim.plan().has_pass("lj_force_list") && !sim.plan().has_pass("lj_force"));
    let f_gpu = to_f64(&sim.read_forces().unwrap());
    let f_ref = reference::forces(&to_f64(&sys.pos), RC);
    let err = rel_l2(&f_gpu, &f_ref);
    let st = sim.list_state().unwrap().unwrap();
    eprintln!(
        "{} particles: relative L2 force error {err:.3e}; {:.1} listed neighbours per cluster, {} overflowed",
        pos.len(),
        st.last_pairs as f64 / st.last_clusters.max(1) as f64,
        st.overflows
    );
    // Measured 9e-7 (f32 sums), as the 27-cell gather in gpu_forces.rs.
    assert!(err < 1e-5, "relative L2 error {err:e}");
}

/// Thermal motion with a fixed step: the list is rebuilt several times, and between builds
/// the forces from the stale list equal the reference forces of the current positions (a
/// neighbour missed by the list would show as an error of order 1e-2 or more).
#[test]
fn stale_lists_still_hold_every_neighbour() {
    let _g = gpu_lock();
    // 4000 particles, KE ~0.5 E/particle: each moves ~0.1 a per T0/10.
    let (pos, vel) = thermal_block(20, 0.02, 1.0, 3);
    let tau = 0.01 * lj_period();
    let sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 4.0).with_skin(SKIN);
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    let mut worst = 0.0f64;
    let mut stale_checks = 0;
    for _ in 0..40 {
        let before = builds(&sim);
        sim.advance(7).unwrap();
        let p = to_f64(&sim.read_positions().unwrap());
        let err = rel_l2(&to_f64(&sim.read_forces().unwrap()), &reference::forces(&p, RC));
        worst = worst.max(err);
        if builds(&sim) == before {
            stale_checks += 1;
        }
    }
    let n_builds = builds(&sim);
    eprintln!("280 steps: {n_builds} builds; worst relative L2 force error {worst:.3e}; {stale_checks} checks on lists older than 7 steps");
    assert!(n_builds >= 4, "only {n_builds} builds: the test does not exercise rebuilds");
    assert!(stale_checks >= 5, "only {stale_checks} checks on stale lists");
    assert!(worst < 1e-5, "relative L2 force error {worst:e}");
    // The 27-cell gather on the same start follows the same trajectory to f32 rounding
    // (the sums run in another order).
    let sys0 = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 4.0);
    let mut sim0 = Simulation::new(gpu(), &sys0).unwrap();
    sim0.advance(280).unwrap();
    let a = to_f64(&sim.read_positions().unwrap());
    let b = to_f64(&sim0.read_positions().unwrap());
    let dev = a.iter().zip(&b).map(|(x, y)| (*x - *y).length()).fold(0.0, f64::max);
    eprintln!("largest position difference from the 27-cell gather after 280 steps: {dev:.3e} a");
    assert!(dev < 1e-3, "list and cell gather differ by {dev} a");
}

#[test]
fn nve_energy_with_the_list() {
    let _g = gpu_lock();
    let (pos, vel) = thermal_block(20, 0.02, 0.6f64.sqrt(), 5);
    let tau = 0.01 * lj_period();
    let mut sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 4.0).with_skin(SKIN);
    sys.potential = Potential::Shifted;
    sys.effects = vec![Effect::Energy];
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    assert!(sim.plan().has_pass("energy_terms_list"));
    let shift = reference::lj_shift(RC);
    let cpu = |sim: &Simulation| common::cpu_energy(sim, RC, shift);
    let (k0, u0) = cpu(&sim);
    let mut errs = Vec::new();
    for round in 0..6 {
        if round > 0 {
            sim.advance(300).unwrap();
        }
        let (k, u) = crater::sim::effects::energy::read(&sim.sample().unwrap()).unwrap();
        let (kc, uc) = cpu(&sim);
        let (dk, du) = ((k - kc) / kc, (u - uc) / uc);
        assert!(dk.abs() < 1e-5 && du.abs() < 1e-5, "GPU (KE, PE) ({k}, {u}) vs CPU ({kc}, {uc})");
        errs.push((kc + uc - k0 - u0) / k0);
    }
    let n_builds = builds(&sim);
    let worst = errs.iter().fold(0.0f64, |w, e| w.max(e.abs()));
    eprintln!(
        "1500 steps, {n_builds} builds: dE/KE0 {:?}",
        errs.iter().map(|e| format!("{e:+.2e}")).collect::<Vec<_>>()
    );
    assert!(n_builds >= 2, "only {n_builds} builds");
    // As with the cell gather (gpu_physics.rs): a bounded O(tau^2) offset near 2e-3 KE0.
    assert!(worst < 3e-3, "energy error {worst:e} of KE0");
}

#[test]
fn an_escaping_particle_leaves_the_lists() {
    let _g = gpu_lock();
    let (pos, _) = thermal_block(10, 0.03, 0.0, 9);
    let n = pos.len();
    let mut vel = vec![DVec3::ZERO; n];
    let up = (0..n).max_by(|&a, &b| pos[a].z.total_cmp(&pos[b].z)).unwrap();
    vel[up] = DVec3::new(0.0, 0.0, 200.0);
    let tau = 0.01 * lj_period();
    let sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 3.0).with_skin(SKIN);
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    sim.advance(30).unwrap();
    let p = sim.read_positions().unwrap();
    assert_eq!(p[up][3] as u32, flags::ESCAPED, "the fast particle is not flagged escaped");
    for (i, q) in p.iter().enumerate().filter(|(i, _)| *i != up) {
        assert_eq!(q[3] as u32, 0, "particle {i} flagged {}", q[3]);
    }
    let rest: Vec<usize> = (0..n).filter(|&i| i != up).collect();
    let rest_pos: Vec<DVec3> = rest.iter().map(|&i| to_f64(&p[i..i + 1])[0]).collect();
    let f_ref = reference::forces(&rest_pos, RC);
    let f_gpu = to_f64(&sim.read_forces().unwrap());
    let rest_gpu: Vec<DVec3> = rest.iter().map(|&i| f_gpu[i]).collect();
    let err = rel_l2(&rest_gpu, &f_ref);
    eprintln!("forces of the others vs the reference without the escaped one: {err:.3e}");
    assert!(err < 1e-5, "relative L2 force error {err:e}");
}

#[test]
fn list_runs_are_bitwise_identical_and_resume_exactly() {
    let _g = gpu_lock();
    let (pos, vel) = thermal_block(16, 0.03, 0.9, 21);
    let policy = StepPolicy::Adaptive { max_displacement: 0.03, tau_cap: 0.05 * lj_period() };
    let sys = System::bare(&pos, &vel, RC, policy, 4.0).with_skin(SKIN);
    let run = |steps: u64| {
        let mut sim = Simulation::new(gpu(), &sys).unwrap();
        sim.advance(steps).unwrap();
        sim
    };
    let mut a = run(150);
    let state = a.snapshot().unwrap();
    a.advance(150).unwrap();
    let b = run(300);
    let pa = a.read_positions().unwrap();
    let pb = b.read_positions().unwrap();
    assert!(bytemuck::cast_slice::<_, u8>(&pa) == bytemuck::cast_slice::<_, u8>(&pb), "two runs differ");
    assert!(builds(&a) >= 3, "only {} builds", builds(&a));
    // A simulation restored from the snapshot at step 150 continues bit for bit.
    let mut c = Simulation::new(gpu(), &sys).unwrap();
    c.restore(&state).unwrap();
    c.advance(150).unwrap();
    let pc = c.read_positions().unwrap();
    assert!(bytemuck::cast_slice::<_, u8>(&pa) == bytemuck::cast_slice::<_, u8>(&pc), "the resumed run differs");
    assert_eq!(a.time().to_bits(), c.time().to_bits());
    assert_eq!(builds(&a), builds(&c));
}

/// A compressed block (nearest neighbours 0.72 a, not 0.98): the neighbours of many clusters
/// spread over more slots than a mask holds, or exceed the list's capacity; those clusters
/// walk the cells, and the forces still match the reference.
#[test]
fn overflowing_clusters_walk_the_cells() {
    let _g = gpu_lock();
    let mut rng = Rng::new(4);
    let pos: Vec<DVec3> = fcc_block(20, 0.72).into_iter().map(|p| p + rng.vec(0.02)).collect();
    let vel = vec![DVec3::ZERO; pos.len()];
    let sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau: 0.001 }, 3.0).with_skin(SKIN);
    let sim = Simulation::new(gpu(), &sys).unwrap();
    let st = sim.list_state().unwrap().unwrap();
    let err = rel_l2(&to_f64(&sim.read_forces().unwrap()), &reference::forces(&to_f64(&sys.pos), RC));
    eprintln!(
        "{} particles, {} of {} clusters overflowed; relative L2 force error {err:.3e}",
        pos.len(),
        st.overflows,
        st.last_clusters
    );
    assert!(st.overflows > 0, "nothing overflowed: the test does not reach the fallback");
    assert!(err < 1e-5, "relative L2 force error {err:e}");
}

/// The impact (quick scene, 60-particle ball) with the list and with the cell gather: the
/// same run to f32 rounding, which a supersonic impact amplifies in the few particles it
/// throws about, not in the bulk.
#[test]
fn an_impact_with_the_list_follows_the_cell_gather() {
    let _g = gpu_lock();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml");
    let run = |skin: &str, steps: u64| {
        let sets: Vec<String> = [
            "projectile.particles=60",
            "target.width_diameters=3",
            "target.thickness_diameters=1.5",
            "model.kappa=0.07",
            "effects=[]",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([format!("integrator.skin={skin}")])
        .collect();
        let scene = crater::scene::Scene::load(&path, &sets).unwrap();
        let st = crater::sim::setup::build(&scene).unwrap();
        let mut sim = Simulation::new(gpu(), &st.system).unwrap();
        sim.advance(steps).unwrap();
        (to_f64(&sim.read_positions().unwrap()), sim.time())
    };
    for steps in [100, 300] {
        let (a, ta) = run("0.3", steps);
        let (b, tb) = run("0", steps);
        let mut dev: Vec<f64> = a.iter().zip(&b).map(|(x, y)| (*x - *y).length()).collect();
        dev.sort_by(f64::total_cmp);
        let q = |f: f64| dev[((dev.len() - 1) as f64 * f) as usize];
        eprintln!(
            "{steps} steps ({} particles): clock {ta:.6} vs {tb:.6} tau; position differences median {:.2e}, 99% {:.2e}, max {:.2e} a",
            a.len(),
            q(0.5),
            q(0.99),
            q(1.0)
        );
        assert!(((ta - tb) / tb).abs() < 1e-3, "clocks {ta} vs {tb}");
        assert!(q(0.5) < 1e-3 && q(0.99) < 0.1, "median {} or 99th percentile {} a", q(0.5), q(0.99));
    }
}
