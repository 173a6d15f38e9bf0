//! Hard cases stay numerically stable: the largest impact parameters of the paper (steel and
//! aluminium at 2500 m/s), a ball starting inside the cutoff, a ball overlapping the plate, a
//! fixed step far too large, and bitwise repeatability of a violent impact. Each asserts
//! physics or a clear refusal, never just "it ran".

mod common;

use std::path::Path;

use common::{gpu, gpu_lock};
use crater::run::{self, RunOutcome};
use crater::scene::Scene;
use crater::sim::params::flags;
use crater::sim::{setup, Simulation};
use crater::Error;

fn scene(sets: &[&str]) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.toml");
    let mut all = vec![
        "projectile.particles=60",
        "target.width_diameters=3",
        "target.thickness_diameters=1.5",
        "run.stop=end_time",
        "run.end_us=10",
        "measure.sample_every=25",
        // The figures quoted in the README were measured with this kappa; pinned so the
        // calibrated default does not move them.
        "model.kappa=0.07",
    ];
    all.extend_from_slice(sets);
    Scene::load(&path, &all.iter().map(|s| s.to_string()).collect::<Vec<_>>()).unwrap_or_else(|e| panic!("{e}"))
}

/// The particles at the end of a run: how many carry the escaped flag, and how many have a
/// non-finite position or velocity.
#[derive(Debug, Default)]
struct FinalState {
    particles: usize,
    escaped: usize,
    non_finite: usize,
}

/// Runs `scene` for `transits` ball transit times d/v, and reads the particles back at the end.
fn run_for(mut scene: Scene, transits: f64) -> (RunOutcome, setup::Setup, FinalState) {
    scene.run.end_us = Some(transits * scene.projectile.diameter_mm * 1e3 / scene.projectile.speed_m_s);
    let st = setup::build(&scene).unwrap_or_else(|e| panic!("{e}"));
    let mut end = FinalState::default();
    let mut look = |sim: &Simulation, _t: f64, _d: &run::DepthSample, last: bool| -> crater::Result<()> {
        if last {
            let (p, v) = (sim.read_positions()?, sim.read_velocities()?);
            end.particles = p.len();
            end.escaped = p.iter().filter(|p| (p[3] as u32) & flags::ESCAPED != 0).count();
            end.non_finite =
                p.iter().zip(&v).filter(|(p, v)| !p[..3].iter().chain(&v[..3]).all(|x| x.is_finite())).count();
        }
        Ok(())
    };
    let watcher = run::Watcher { every_steps: u64::MAX, watch: &mut look };
    let out = run::run_observed(gpu(), &scene, &st, |_| {}, Some(watcher))
        .unwrap_or_else(|e| panic!("{}: {e}", scene.projectile.metal.name));
    (out, st, end)
}

/// The largest B of the paper: 2500 m/s. The adaptive step keeps it stable; the `energy`
/// effect (shifted potential, so energy is continuous at the cutoff) shows the total energy
/// conserved to 1% of the impact's kinetic energy; no particle is lost or non-finite.
fn violent_impact(metal: &str) {
    let _g = gpu_lock();
    let sets = [
        format!("projectile.metal={metal}"),
        "projectile.speed_m_s=2500".to_string(),
        "model.potential=shifted".to_string(),
        "effects=[\"energy\"]".to_string(),
    ];
    let sets: Vec<&str> = sets.iter().map(|s| s.as_str()).collect();
    let (out, st, end) = run_for(scene(&sets), 12.0);
    let s = &out.summary;
    let first = out.samples.first().unwrap();
    let last = out.samples.last().unwrap();
    let e0 = first.kinetic_j.unwrap() + first.potential_j.unwrap();
    let e1 = last.kinetic_j.unwrap() + last.potential_j.unwrap();
    // The impact's kinetic energy: the ball's, since the plate starts at rest.
    let ke0 = first.kinetic_j.unwrap();
    let drift = (e1 - e0).abs() / ke0;
    eprintln!(
        "{metal} 2500 m/s: B = {:.1}, {} steps, h/d {:.3}, front {:.3} d, {} escaped, |dE|/KE0 = {drift:.2e}",
        s.b, s.steps, s.h_over_d, s.front_over_d, s.escaped
    );
    assert!(drift < 0.01, "{metal}: total energy changed by {drift:.3e} of the impact energy");
    assert!(s.h_over_d.is_finite() && s.front_over_d.is_finite());
    // The ball went into the plate.
    assert!(s.front_over_d > 0.1, "{metal}: front only {} d deep", s.front_over_d);
    // Every particle is accounted for: none was lost or became non-finite, and the depth
    // probe's count of escaped ones (a GPU counter) is what the particles' flags say.
    assert_eq!(end.particles, st.system.n(), "{metal}: particles read back");
    assert_eq!(end.non_finite, 0, "{metal}: particles with a non-finite position or velocity");
    assert_eq!(s.escaped as usize, end.escaped, "{metal}: the probe's escaped count against the flags");
    assert!(out.samples.iter().all(|d| d.depth_mm.is_finite() && d.front_mm.is_finite()));
}

#[test]
fn steel_at_2500_m_s_stays_stable_and_conserves_energy() {
    violent_impact("steel");
}

#[test]
fn aluminium_at_2500_m_s_stays_stable_and_conserves_energy() {
    violent_impact("aluminium");
}

#[test]
fn a_ball_starting_inside_the_cutoff_is_fine() {
    let _g = gpu_lock();
    // 1.2 a: well inside the 2.1 a cutoff, but no closer than the lattice's own neighbours.
    let (out, st, end) = run_for(scene(&["projectile.gap_a=1.2"]), 4.0);
    assert!((st.info.gap - 1.2).abs() < 1e-12);
    assert!(out.summary.front_over_d > 0.0, "the ball never entered");
    assert!(out.samples.iter().all(|d| d.front_mm.is_finite()));
    assert_eq!(end.non_finite, 0, "particles with a non-finite position or velocity");
}

#[test]
fn a_ball_overlapping_the_plate_is_refused_at_setup() {
    let s = scene(&["projectile.gap_a=0.3"]);
    let e = setup::build(&s).expect_err("an overlapping start must be refused");
    let msg = e.to_string();
    assert!(msg.contains("`projectile.gap_a`") && msg.contains("overlaps the plate"), "{msg}");
    assert!(msg.contains("0.85"), "{msg}");
}

#[test]
fn a_fixed_step_far_too_large_stops_with_a_clear_error() {
    let _g = gpu_lock();
    let s = scene(&["integrator.kind=fixed", "integrator.step_fraction=0.1", "run.end_us=20"]);
    let st = setup::build(&s).unwrap();
    match run::run(gpu(), &s, &st, |_| {}) {
        Err(Error::Unstable { reason, .. }) => {
            assert!(reason.contains("fixed step") && reason.contains("T0"), "{reason}");
            assert!(reason.contains("moves a particle") && reason.contains("0.25 a"), "{reason}");
        }
        Err(e) => panic!("wrong error: {e}"),
        Ok(o) => panic!("a step of 0.1 T0 at 1046 m/s ran to the end (h/d {})", o.summary.h_over_d),
    }
}

#[test]
fn a_violent_impact_is_bitwise_repeatable() {
    let _g = gpu_lock();
    let s = scene(&["projectile.metal=steel", "projectile.speed_m_s=2500"]);
    let st = setup::build(&s).unwrap();
    let state = || {
        let mut sim = Simulation::new(gpu(), &st.system).unwrap();
        sim.advance(1500).unwrap();
        (sim.read_positions().unwrap(), sim.read_velocities().unwrap(), sim.time())
    };
    let (p1, v1, t1) = state();
    let (p2, v2, t2) = state();
    assert_eq!(t1.to_bits(), t2.to_bits(), "clocks differ");
    assert!(bytemuck::cast_slice::<_, u8>(&p1) == bytemuck::cast_slice::<_, u8>(&p2), "positions differ");
    assert!(bytemuck::cast_slice::<_, u8>(&v1) == bytemuck::cast_slice::<_, u8>(&v2), "velocities differ");
    // And the impact did happen: the plate, at rest at the start, moves, and nothing is
    // non-finite.
    let escaped = p1.iter().filter(|p| (p[3] as u32) & flags::ESCAPED != 0).count();
    assert!(p1.iter().chain(&v1).all(|p| p[0].is_finite() && p[1].is_finite() && p[2].is_finite()));
    let plate_moving = p1
        .iter()
        .zip(&v1)
        .filter(|(p, v)| (p[3] as u32) & flags::BALL == 0 && v[0] * v[0] + v[1] * v[1] + v[2] * v[2] > 0.0)
        .count();
    assert!(plate_moving > 0, "no plate particle moves after 1500 steps of a 2500 m/s impact");
    eprintln!("steel 2500 m/s after 1500 steps: {escaped} escaped, {plate_moving} plate particles moving");
}
