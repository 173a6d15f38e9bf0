//! The GPU simulation against physics: a trajectory against the f64 reference, energy and
//! momentum conservation, bitwise determinism, the adaptive step's bound, escaping particles,
//! and a small impact run to a settled depth. Every test holds the GPU lock and needs an
//! adapter (lavapipe in CI); none skips.

mod common;

use std::path::Path;

use common::{fcc_block, gpu, gpu_lock, to_f64};
use crater::scene::{Effect, Potential, Precision, Scene};
use crater::sim::effects::energy;
use crater::sim::params::flags;
use crater::sim::setup::{self, StepPolicy, System};
use crater::sim::{lattice, reference, Simulation};
use crater::units::lj_period;
use glam::DVec3;

const RC: f64 = 2.1;
const NN: f64 = 0.98;

fn thermal_block(k: i64, amp: f64, vamp: f64, seed: u64) -> (Vec<DVec3>, Vec<DVec3>) {
    common::thermal_block(k, NN, amp, vamp, seed)
}

fn flags_of(p: &[f32; 4]) -> u32 {
    p[3] as u32
}

fn max_dev(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (*x - *y).length()).fold(0.0, f64::max)
}

fn momentum(vel: &[[f32; 4]]) -> DVec3 {
    to_f64(vel).into_iter().sum()
}

fn quick_scene(overrides: &[&str]) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml");
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scene::load(&path, &sets).unwrap_or_else(|e| panic!("quick.toml: {e}"))
}

/// Runs 500 thermal particles for 200 steps of T0/100 on the GPU with the given integrator
/// precision beside the f64 reference; returns the largest position deviation after 50, 100,
/// 150 and 200 steps, a.
fn trajectory_deviation(precision: Precision) -> Vec<f64> {
    // 500 particles, thermal velocities (KE ~0.1 E/particle), step T0/100, 200 steps = 2 T0.
    let (pos, vel) = thermal_block(10, 0.05, 0.45, 11);
    let tau = 0.01 * lj_period();
    let mut sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 4.0);
    sys.precision = precision;
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    // The reference starts from the f32 state the GPU holds and uses the GPU's f32 step.
    let mut p = to_f64(&sys.pos);
    let mut v = to_f64(&sys.vel);
    let mut f = reference::forces(&p, RC);
    let tau32 = tau as f32 as f64;
    let mut devs = Vec::new();
    for chunk in 0..4 {
        sim.advance(50).unwrap();
        for _ in 0..50 {
            reference::verlet_step(&mut p, &mut v, &mut f, tau32, RC);
        }
        let gp = sim.read_positions().unwrap();
        assert!(gp.iter().all(|q| flags_of(q) & flags::ESCAPED == 0), "a particle escaped");
        let dp = max_dev(&to_f64(&gp), &p);
        let dv = max_dev(&to_f64(&sim.read_velocities().unwrap()), &v);
        eprintln!("{precision:?} step {}: max |dx| = {dp:.3e} a, max |dv| = {dv:.3e} a/tau", 50 * (chunk + 1));
        devs.push(dp);
    }
    // The particles moved by much more than the deviation (the comparison is not vacuous).
    let moved = max_dev(&p, &to_f64(&sys.pos));
    assert!(moved > 0.3, "particles moved only {moved} a");
    devs
}

#[test]
fn trajectory_follows_the_f64_reference() {
    let _g = gpu_lock();
    let worst = trajectory_deviation(Precision::F32).into_iter().fold(0.0, f64::max);
    // Measured on lavapipe: max |dx| 3.3e-6 a after 50 steps, 1.7e-5 a after 200 (max |dv|
    // 1.1e-4 a/tau): f32 rounding, amplified by the chaotic dynamics. A force or integration
    // error (a missing half kick, a wrong cutoff, a lost neighbour cell) shows at 1e-2 a and
    // above. Bound: 1e-4 a, 6x the measured value.
    assert!(worst < 1e-4, "GPU trajectory deviates by {worst:e} a from the f64 reference");
}

#[test]
fn the_f64_integrator_follows_the_reference_more_closely() {
    let _g = gpu_lock();
    let f32_dev = trajectory_deviation(Precision::F32);
    let f64_dev = trajectory_deviation(Precision::F64);
    // With the state in f64 the drift no longer loses part of each small increment tau v to
    // f32 rounding; what is left is the forces' f32 arithmetic and the read-back's rounding to
    // f32 (half an ulp of |x| ~ 5 a is 2.4e-7 a). Measured on lavapipe after 100 steps: f32
    // state 4.9e-6 a, f64 state 8.7e-7 a (5.7x closer). Later the chaotic dynamics amplify
    // the force rounding both share (after 200 steps a pair crossing the truncated cutoff one
    // step apart gives 1.7e-5 a vs 2.7e-5 a), so the comparison is made at 100 steps, where
    // the f64 state must be at least 3x closer, and both stay within the 1e-4 a bound.
    assert!(
        3.0 * f64_dev[1] < f32_dev[1],
        "after 100 steps the f64 state deviates by {:e} a, not 3x less than the f32 state's {:e} a",
        f64_dev[1],
        f32_dev[1]
    );
    let worst = f64_dev.iter().copied().fold(0.0, f64::max);
    assert!(worst < 1e-4, "the f64-state trajectory deviates by {worst:e} a from the reference");
}

#[test]
fn nve_energy_is_conserved_with_the_shifted_potential() {
    let _g = gpu_lock();
    // 4000 particles, KE ~0.3 E/particle (uniform components, <v^2> = 3 A^2/3 = 0.6).
    let (pos, vel) = thermal_block(20, 0.02, 0.6f64.sqrt(), 5);
    let tau = 0.01 * lj_period();
    let mut sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 4.0);
    sys.potential = Potential::Shifted;
    sys.effects = vec![Effect::Energy];
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    assert!(sim.plan().has_pass("energy_terms"));
    let shift = reference::lj_shift(RC);
    let cpu_energy = |sim: &Simulation| common::cpu_energy(sim, RC, shift);
    let check_gpu = |gpu_e: (f64, f64), cpu: (f64, f64), when: &str| {
        // f32 sums of 4000 terms (per-workgroup trees, then one fixed-order tree): measured
        // relative differences ~1e-7; bound 1e-5.
        let (dk, dp) = ((gpu_e.0 - cpu.0) / cpu.0, (gpu_e.1 - cpu.1) / cpu.1);
        eprintln!("{when}: GPU energy effect vs CPU: KE {dk:+.2e}, PE {dp:+.2e} (relative)");
        assert!(dk.abs() < 1e-5 && dp.abs() < 1e-5, "{when}: GPU (KE, PE) {gpu_e:?} vs CPU {cpu:?}");
    };
    let s0 = sim.sample().unwrap();
    let (k0, u0) = cpu_energy(&sim);
    check_gpu(energy::read(&s0).expect("energy effect on"), (k0, u0), "start");
    let e0 = k0 + u0;
    eprintln!("start: KE {:.4} E/particle, PE {:.4} E/particle", k0 / 4000.0, u0 / 4000.0);
    assert!((k0 / 4000.0 - 0.3).abs() < 0.02, "KE per particle {}", k0 / 4000.0);
    // Total energy every 200 steps, relative to the initial kinetic energy.
    let mut errs = Vec::new();
    for _ in 0..10 {
        sim.advance(200).unwrap();
        let (k, u) = energy::read(&sim.sample().unwrap()).unwrap();
        errs.push((k + u - e0) / k0);
    }
    let (k1, u1) = cpu_energy(&sim);
    check_gpu(energy::read(&sim.sample().unwrap()).unwrap(), (k1, u1), "end");
    let end_err = (k1 + u1 - e0) / k0;
    let worst = errs.iter().fold(0.0f64, |w, e| w.max(e.abs()));
    let mean3 = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
    let drift = mean3(&errs[7..]) - mean3(&errs[..3]);
    eprintln!(
        "after 2000 steps (20 T0): KE {:.4} E/particle; dE/KE0: end {end_err:+.3e} (CPU), worst {worst:.3e}, \
         drift (mean of the last 3 samples - first 3) {drift:+.3e}; samples {}",
        k1 / 4000.0,
        errs.iter().map(|e| format!("{e:+.2e}")).collect::<Vec<_>>().join(" ")
    );
    // The system is not frozen: about half the kinetic energy went into the lattice's potential
    // energy (equipartition in a harmonic crystal).
    assert!(k1 < 0.8 * k0 && k1 > 0.3 * k0, "KE {k0} -> {k1}: no exchange with the potential energy?");
    // Measured on lavapipe: within the first 200 steps the total energy jumps by +1.9e-3 KE0
    // and then only fluctuates (+1.74e-3 ... +1.94e-3) with no trend. That offset is velocity
    // Verlet's bounded O(tau^2) error, not drift: the f64 CPU reference shows the same +1.9e-3,
    // and it scales as tau^2 (7.7e-3 at T0/50, 4.6e-4 at T0/200; see
    // `verlet_energy_error_is_second_order_on_the_gpu`). Bounds: |dE| < 3e-3 KE0 at every
    // sample; the drift between the early and late samples (measured 3e-5) < 5e-4 KE0. A
    // missing or doubled half kick gives ~1e-1, an f32 accumulation problem a steady trend.
    assert!(worst < 3e-3 && end_err.abs() < 3e-3, "energy error {worst:e} (end {end_err:e}) of KE0");
    assert!(drift.abs() < 5e-4, "energy drifts by {drift:e} of KE0 over 1800 steps");
    // No particle left the block's grid.
    assert!(sim.read_positions().unwrap().iter().all(|p| flags_of(p) & flags::ESCAPED == 0));
}

/// Mean of (E(t) - E(0)) / KE0 over 10 samples spread over `steps` steps of `frac` T0
/// (500 particles, KE ~0.3 E/particle, shifted potential).
fn mean_energy_offset(frac: f64, steps: u64) -> f64 {
    let (pos, vel) = thermal_block(10, 0.02, 0.6f64.sqrt(), 5);
    let mut sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau: frac * lj_period() }, 4.0);
    sys.potential = Potential::Shifted;
    sys.effects = vec![Effect::Energy];
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    let (k0, u0) = energy::read(&sim.sample().unwrap()).unwrap();
    let mut sum = 0.0;
    for _ in 0..10 {
        sim.advance(steps / 10).unwrap();
        let (k, u) = energy::read(&sim.sample().unwrap()).unwrap();
        sum += (k + u - k0 - u0) / k0;
    }
    sum / 10.0
}

#[test]
fn verlet_energy_error_is_second_order_on_the_gpu() {
    let _g = gpu_lock();
    // The same 15 T0 of simulated time at T0/100 and T0/200: the bounded energy error of
    // velocity Verlet must shrink 4x. Measured (f64 CPU reference and GPU alike) 1.95e-3 and
    // 4.65e-4, ratio 4.2; allowed 3-5.5 (first order would give 2; an f32 floor would give ~1).
    let e1 = mean_energy_offset(0.01, 1500);
    let e2 = mean_energy_offset(0.005, 3000);
    eprintln!("mean energy error / KE0: {e1:+.3e} at T0/100, {e2:+.3e} at T0/200, ratio {:.2}", e1 / e2);
    assert!(e1.abs() < 3e-3, "energy error {e1:e} at T0/100");
    assert!((3.0..5.5).contains(&(e1 / e2)), "energy error ratio {} for half the step", e1 / e2);
}

/// A ball of radius `r` (FCC, nn 0.98) above a `k`-block, falling at `speed`.
fn ball_onto_block(r: f64, k: i64, speed: f64) -> (Vec<DVec3>, Vec<DVec3>, usize) {
    let block = fcc_block(k, NN);
    let top = block.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let side = block.iter().map(|p| p.x).fold(f64::MIN, f64::max);
    let ball = lattice::ball(r, NN);
    let low = ball.iter().map(|p| p.z).fold(f64::MAX, f64::min);
    let c = DVec3::new(0.5 * side, 0.5 * side, top + RC + 0.1 - low);
    let n_ball = ball.len();
    let mut pos = block.clone();
    let mut vel = vec![DVec3::ZERO; block.len()];
    for p in ball {
        pos.push(p + c);
        vel.push(DVec3::new(0.0, 0.0, -speed));
    }
    (pos, vel, n_ball)
}

#[test]
fn momentum_is_conserved_in_a_collision() {
    let _g = gpu_lock();
    // A 177-particle ball at 4 a/tau (Mach 0.43) into a 2048-particle block, 500 steps of
    // T0/50 (7.4 tau): the ball starts just outside the cutoff, is in contact after ~20 steps
    // and rebounds.
    let (pos, vel, n_ball) = ball_onto_block(3.0, 16, 4.0);
    let n = pos.len();
    let sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau: 0.02 * lj_period() }, 6.0);
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    let p0 = momentum(&sys.vel);
    sim.advance(500).unwrap();
    let v = sim.read_velocities().unwrap();
    let p1 = momentum(&v);
    let err = (p1 - p0).length() / p0.length();
    // The ball must have given much of its momentum to the block (the test is not vacuous).
    let ball_pz: f64 = v[n - n_ball..].iter().map(|v| v[2] as f64).sum();
    eprintln!(
        "P0 = {:.3}, P1 = {:.3} {:.3} {:.3}; |dP|/|P0| = {err:.3e}; ball keeps {:.0}% of its momentum",
        p0.z,
        p1.x,
        p1.y,
        p1.z,
        100.0 * ball_pz / p0.z
    );
    assert!(ball_pz / p0.z < 0.7, "the ball kept {ball_pz} of {} momentum: no collision?", p0.z);
    let pos1 = sim.read_positions().unwrap();
    assert!(pos1.iter().chain(&v).all(|q| q[..3].iter().all(|x| x.is_finite())));
    // Pair forces are antisymmetric bit for bit (the same r^2 from d and -d), so only the f32
    // rounding of each particle's force sum and velocity update remains: measured 2e-7 on
    // lavapipe; bound 1e-5.
    assert!(err < 1e-5, "momentum changed by {err:e} of |P0|");
}

#[test]
fn two_runs_are_bitwise_identical() {
    let _g = gpu_lock();
    let scene = quick_scene(&["projectile.particles=100"]);
    let st = setup::build(&scene).unwrap();
    let run = || {
        let mut sim = Simulation::new(gpu(), &st.system).unwrap();
        sim.advance(300).unwrap();
        let s = sim.sample().unwrap();
        (sim.read_positions().unwrap(), sim.read_velocities().unwrap(), sim.time(), s.probe)
    };
    let (p1, v1, t1, probe1) = run();
    let (p2, v2, t2, probe2) = run();
    // Not vacuous: the ball has moved and hit the plate.
    let moved = max_dev(&to_f64(&p1), &to_f64(&st.system.pos));
    assert!(moved > 0.5, "nothing moved ({moved} a)");
    let b1: &[u8] = bytemuck::cast_slice(&p1);
    let b2: &[u8] = bytemuck::cast_slice(&p2);
    let diff = p1.iter().zip(&p2).filter(|(a, b)| bytemuck::bytes_of(*a) != bytemuck::bytes_of(*b)).count();
    assert!(b1 == b2, "positions differ between two runs in {diff} of {} particles", p1.len());
    assert!(bytemuck::cast_slice::<_, u8>(&v1) == bytemuck::cast_slice::<_, u8>(&v2), "velocities differ");
    assert_eq!(t1.to_bits(), t2.to_bits(), "host clocks differ");
    assert_eq!(probe1, probe2, "depth probes differ");
}

/// One adaptive step checked against its promise; returns tau.
fn check_adaptive_step(sim: &mut Simulation, max_disp: f64, cap: f64) -> f64 {
    let pos = sim.read_positions().unwrap();
    let vel = sim.read_velocities().unwrap();
    let force = sim.read_forces().unwrap();
    let st = sim.step_state().unwrap();
    // motion_max's maxima are those of the particles still in the grid (m = 1, so a = F).
    let live = |i: usize| flags_of(&pos[i]) & flags::ESCAPED == 0;
    let n2 = |v: &[f32; 4]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let vmax2 = (0..pos.len()).filter(|&i| live(i)).map(|i| n2(&vel[i])).fold(0.0f32, f32::max);
    let amax2 = (0..pos.len()).filter(|&i| live(i)).map(|i| n2(&force[i])).fold(0.0f32, f32::max);
    let (gv, ga) = (f32::from_bits(st.vmax2_bits), f32::from_bits(st.amax2_bits));
    assert!((gv - vmax2).abs() <= 1e-6 * vmax2, "vmax^2 {gv} vs {vmax2}");
    assert!((ga - amax2).abs() <= 1e-6 * amax2.max(1e-30), "amax^2 {ga} vs {amax2}");
    let t0 = sim.time();
    sim.advance(1).unwrap();
    let tau = sim.step_state().unwrap().tau as f64;
    assert_eq!(sim.time() - t0, tau, "the host clock did not add the step's tau");
    let (v, a) = ((vmax2 as f64).sqrt(), (amax2 as f64).sqrt());
    let bound = v * tau + 0.5 * a * tau * tau;
    // f32 rounding of step_size's arithmetic: a few ulps.
    assert!(tau <= cap * (1.0 + 1e-6), "tau {tau} above the cap {cap}");
    assert!(bound <= max_disp * (1.0 + 1e-5), "v tau + a tau^2/2 = {bound} > {max_disp}");
    // And the step is not needlessly small: either capped or the bound is tight.
    assert!(
        (tau - cap).abs() <= 1e-6 * cap || bound >= max_disp * (1.0 - 1e-5),
        "tau {tau} is below both the cap {cap} and the displacement limit ({bound} < {max_disp})"
    );
    // The promise itself: no particle in the grid moved farther than max_displacement.
    let after = sim.read_positions().unwrap();
    let moved = (0..pos.len())
        .filter(|&i| live(i))
        .map(|i| (to_f64(&after[i..i + 1])[0] - to_f64(&pos[i..i + 1])[0]).length())
        .fold(0.0, f64::max);
    assert!(moved <= max_disp * (1.0 + 1e-4), "a particle moved {moved} a in one step (limit {max_disp})");
    tau
}

#[test]
fn adaptive_step_keeps_displacements_within_the_limit() {
    let _g = gpu_lock();
    let (max_disp, cap) = (0.02, 0.05 * lj_period());
    let policy = StepPolicy::Adaptive { max_displacement: max_disp, tau_cap: cap };
    // A collision at 6 a/tau: the speed limits tau before contact, the acceleration during it.
    let (pos, vel, _) = ball_onto_block(2.5, 12, 6.0);
    let sys = System::bare(&pos, &vel, RC, policy, 6.0);
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    let mut taus = vec![check_adaptive_step(&mut sim, max_disp, cap)];
    eprintln!("before contact: tau = {:.4e} (speed limit 0.02/6 = {:.4e})", taus[0], max_disp / 6.0);
    // Free flight: the speed rules (the small residual forces of the unrelaxed nn = 0.98
    // lattices take 0.1% off).
    assert!(taus[0] <= max_disp / 6.0 && taus[0] > 0.99 * max_disp / 6.0, "free flight: tau should be ~d / v");
    for _ in 0..6 {
        sim.advance(60).unwrap();
        taus.push(check_adaptive_step(&mut sim, max_disp, cap));
    }
    eprintln!("taus during the collision: {taus:?}");
    // A quiet, nearly still crystal: the cap rules.
    let (pos, vel) = thermal_block(8, 0.01, 0.05, 3);
    let sys = System::bare(&pos, &vel, RC, policy, 3.0);
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    for _ in 0..3 {
        let tau = check_adaptive_step(&mut sim, max_disp, cap);
        assert_eq!(tau, cap as f32 as f64, "a still crystal should step at the cap");
        sim.advance(20).unwrap();
    }
}

#[test]
fn an_escaping_particle_flies_free_and_changes_nothing_else() {
    let _g = gpu_lock();
    let (pos, _) = thermal_block(10, 0.03, 0.0, 9);
    let n = pos.len();
    let mut vel = vec![DVec3::ZERO; n];
    // The highest particle shoots straight up at 200 a/tau (1.5 a per step of T0/100).
    let up = (0..n).max_by(|&a, &b| pos[a].z.total_cmp(&pos[b].z)).unwrap();
    vel[up] = DVec3::new(0.0, 0.0, 200.0);
    let tau = 0.01 * lj_period();
    let sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 3.0);
    let (_, z_hi) = sys.grid.z_range();
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    sim.advance(20).unwrap();
    let p = sim.read_positions().unwrap();
    let v = sim.read_velocities().unwrap();
    assert_eq!(sim.n_particles(), n);
    assert_eq!(p.len(), n);
    assert_eq!(flags_of(&p[up]), flags::ESCAPED, "the fast particle is not flagged escaped (only)");
    assert!(p[up][2] as f64 > z_hi - sys.grid.cell, "it is flagged but still inside the grid");
    for i in (0..n).filter(|&i| i != up) {
        assert_eq!(flags_of(&p[i]), 0, "particle {i} flagged {}", flags_of(&p[i]));
    }
    assert!(p.iter().chain(&v).all(|q| q[..3].iter().all(|x| x.is_finite())), "NaN or infinity in the state");
    // It flies free: constant velocity, straight line.
    sim.advance(10).unwrap();
    let p2 = sim.read_positions().unwrap();
    let v2 = sim.read_velocities().unwrap();
    assert_eq!(v2[up], v[up], "an escaped particle's velocity changed");
    for c in 0..3 {
        let expect = p[up][c] as f64 + 10.0 * (tau as f32 as f64) * v[up][c] as f64;
        let got = p2[up][c] as f64;
        assert!((got - expect).abs() < 1e-5 * expect.abs().max(1.0), "axis {c}: {got} instead of {expect}");
    }
    // The others' forces are those of the system without it.
    let rest: Vec<usize> = (0..n).filter(|&i| i != up).collect();
    let rest_pos: Vec<DVec3> = rest.iter().map(|&i| to_f64(&p2[i..i + 1])[0]).collect();
    let f_ref = reference::forces(&rest_pos, RC);
    let f_gpu = to_f64(&sim.read_forces().unwrap());
    let num: f64 = rest.iter().zip(&f_ref).map(|(&i, r)| (f_gpu[i] - *r).length_squared()).sum();
    let den: f64 = f_ref.iter().map(|r| r.length_squared()).sum();
    let err = (num / den).sqrt();
    eprintln!("forces of the {} others vs the reference without the escaped one: relative L2 {err:.3e}", n - 1);
    // Measured 9.2e-7 (f32 force sums), as in gpu_forces.rs; bound 1e-5. If the binning
    // handled the escaped particle inconsistently (counted but not scattered, or clamped into
    // an edge cell), every later cell's slice would shift: an error of order 1.
    assert!(err < 1e-5, "relative L2 force error {err:e}");

    // With the adaptive step, the fast particle limits tau only until it has escaped.
    let (max_disp, cap) = (0.02, 0.05 * lj_period());
    let mut sys = sys.clone();
    sys.step = StepPolicy::Adaptive { max_displacement: max_disp, tau_cap: cap };
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    sim.advance(1).unwrap();
    let tau_fast = sim.step_state().unwrap().tau as f64;
    assert!(tau_fast < 1.01 * max_disp / 200.0, "tau {tau_fast} with a particle at 200 a/tau");
    // It needs ~6 a / 0.02 a = 300 steps to leave.
    sim.advance(500).unwrap();
    let p = sim.read_positions().unwrap();
    assert_eq!(flags_of(&p[up]), flags::ESCAPED);
    let tau_after = sim.step_state().unwrap().tau as f64;
    eprintln!("adaptive tau: {tau_fast:.3e} with the fast particle, {tau_after:.3e} after it escaped");
    assert!(tau_after > 50.0 * tau_fast, "the escaped particle still limits the step ({tau_after})");
}

#[test]
fn the_depth_probe_sees_an_intact_plate_before_contact() {
    let _g = gpu_lock();
    let scene = quick_scene(&["projectile.particles=100"]);
    let st = setup::build(&scene).unwrap();
    let mut sim = Simulation::new(gpu(), &st.system).unwrap();
    let s = sim.sample().unwrap();
    let probe = st.system.probe.unwrap();
    let data = s.probe.expect("a scene run has the depth probe");
    let dep = crater::sim::depth::analyse(&probe, &data);
    // The intact plate: the surface-reference band is the top layer (z = 0), the floor is the
    // surface, every ball particle is counted and the front is the gap above it (within a
    // lattice layer, 0.69 a, for the skipped 1% and one 0.2 a bin).
    assert_eq!(data.escaped, 0);
    assert_eq!(data.ball_active as usize, st.info.ball_particles);
    assert!(data.surface_count > 0.0);
    assert!(dep.surface_z.abs() < 1e-6, "surface at {}", dep.surface_z);
    assert_eq!(dep.floor, 0.0, "an intact plate has a crater {} a deep", dep.floor);
    assert!((-dep.front - st.info.gap).abs() < 0.7 + 0.2, "front {} a, gap {} a", dep.front, st.info.gap);
    // The histograms count exactly the particles the CPU finds in the column and in the ball.
    let r2 = (probe.column_radius * probe.column_radius) as f32;
    let in_column = st.system.pos.iter().filter(|p| p[0] * p[0] + p[1] * p[1] < r2).count();
    assert_eq!(data.column_hist.iter().sum::<u32>() as usize, in_column);
    assert_eq!(data.ball_hist.iter().sum::<u32>() as usize, st.info.ball_particles);
}

#[test]
fn a_small_impact_settles_to_a_finite_depth() {
    let _g = gpu_lock();
    // The quick scene as shipped (the default kappa, the absorbing layer, the temperature
    // effect), with the `phases` effect added (a sample-step reduction only; the trajectory is
    // the same). Measured with kappa 0.030 and the neighbour list: settled at 516.5 µs, h/d
    // 0.762 (with the cell gather 526 µs, 0.753; with kappa 0.0474: 549 µs, 0.475). On the free plate with kappa 0.07 the
    // depth still crept by 3.6% over the last fifth at 800 µs, and the stop rule (which must
    // hold for a further window) rightly did not call it settled.
    // Samples every 10 steps, so that each third of the last fifth holds several.
    let scene =
        quick_scene(&["effects=[\"absorbing_boundary\",\"temperature\",\"phases\"]", "measure.sample_every=10"]);
    let st = setup::build(&scene).unwrap();
    let t = std::time::Instant::now();
    let out = crater::run::run(gpu(), &scene, &st, |_| {}).unwrap();
    let s = &out.summary;
    eprintln!(
        "{} particles: stopped by {:?} after {} steps, {:.2} us, h/d = {:.4} ({:.1} s)",
        st.system.n(),
        s.stop_reason,
        s.steps,
        s.simulated_us,
        s.h_over_d,
        t.elapsed().as_secs_f64()
    );
    assert!(s.h_over_d.is_finite() && s.h_over_d > 0.0, "h/d = {}", s.h_over_d);
    // The four phases are found, in order, within the run, and contact comes after the ball
    // crossed its start gap. Measured with kappa 0.030: 2.93, 12.94, 12.94 and 98.41 µs. With a sample every 25
    // steps the steady-front rule fired only once the ball was used up (II and III both at
    // 19.92 µs), so II and III may fall on the same sample.
    let ph = s.phases.expect("phases effect");
    eprintln!("phases: {ph:?}");
    let times =
        [ph.contact_us, ph.quasi_steady_us, ph.inertial_us, ph.oscillation_us].map(|t| t.expect("every phase found"));
    assert!(
        times[0] < times[1] && times[1] <= times[2] && times[2] < times[3] && times[3] < s.simulated_us,
        "{times:?}"
    );
    let gap_us = st.info.gap * st.units.a_m * 1e3 / scene.projectile.speed_m_s * 1e3;
    assert!(times[0] >= gap_us, "contact at {} us before the ball crossed the {gap_us} us gap", times[0]);
    assert!(s.depth_mm > 0.0 && s.depth_mm < scene.target.thickness_mm, "depth {} mm", s.depth_mm);
    // Settled: the depth changed by less than 2% (the scene's default tolerance) over the last
    // fifth of the run: the level (median) of each third of that fifth is within 2% of the
    // last third's. Loose debris makes single samples flicker, so levels, not the range, are
    // compared.
    let t_end = out.samples.last().unwrap().time_us;
    let level = |from: f64, to: f64| {
        let mut v: Vec<f64> =
            out.samples.iter().filter(|d| d.time_us >= from && d.time_us <= to).map(|d| d.depth_mm).collect();
        assert!(v.len() >= 3, "only {} samples in [{from}, {to}] us", v.len());
        v.sort_by(|a, b| a.total_cmp(b));
        v[v.len() / 2]
    };
    let f = |k: f64| (0.8 + 0.2 * k / 3.0) * t_end;
    let levels = [level(f(0.0), f(1.0)), level(f(1.0), f(2.0)), level(f(2.0), f(3.0))];
    for l in &levels[..2] {
        assert!((l - levels[2]).abs() <= 0.02 * levels[2], "depth levels {levels:?} mm over the last fifth");
    }
    assert!(s.settled, "summary says not settled (stopped by {:?})", s.stop_reason);
    assert_eq!(s.stop_reason, crater::run::StopReason::Settled);
}
