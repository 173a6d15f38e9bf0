//! GPU passes against the f64 CPU reference: forces, a 200-step trajectory, energy drift,
//! momentum, determinism.

mod common;

use common::{fcc_block, gpu, gpu_lock, to_f64, Rng};
use crater::sim::reference;
use crater::sim::setup::{StepPolicy, System};
use crater::sim::Simulation;
use glam::DVec3;

const RC: f64 = 2.1;

fn perturbed_block(k: i64, amp: f64, seed: u64) -> Vec<DVec3> {
    let mut rng = Rng::new(seed);
    fcc_block(k, 0.98).into_iter().map(|p| p + rng.vec(amp)).collect()
}

fn rel_l2(a: &[DVec3], b: &[DVec3]) -> f64 {
    let num: f64 = a.iter().zip(b).map(|(x, y)| (*x - *y).length_squared()).sum();
    let den: f64 = b.iter().map(|y| y.length_squared()).sum();
    (num / den).sqrt()
}

#[test]
fn gpu_forces_match_f64_reference() {
    let _g = gpu_lock();
    let pos = perturbed_block(14, 0.08, 1);
    let vel = vec![DVec3::ZERO; pos.len()];
    let sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau: 0.005 }, 3.0);
    let sim = Simulation::new(gpu(), &sys).unwrap();
    let f_gpu = to_f64(&sim.read_forces().unwrap());
    // The reference starts from the same f32 positions the GPU holds.
    let p32 = to_f64(&sys.pos);
    let f_ref = reference::forces(&p32, RC);
    let err = rel_l2(&f_gpu, &f_ref);
    eprintln!("{} particles, relative L2 force error {err:.3e}", pos.len());
    assert!(err < 1e-5, "relative L2 error {err:e} >= 1e-5");
}
