//! Pass fusion (`System::fuse_passes`, on by default): the second kick takes over the
//! velocity corrections that follow it directly (the absorbing layer's damping, the adaptive
//! step's maxima). The fused and unfused plans must give bitwise the same trajectory and clock,
//! the fused one with fewer passes per step. Needs an adapter (lavapipe in CI); holds the GPU
//! lock.

mod common;

use std::path::Path;

use common::{gpu, gpu_lock};
use crater::scene::Scene;
use crater::sim::plan::Op;
use crater::sim::{setup, Simulation};

fn scene(sets: &[&str]) -> Scene {
    scene_from("scenes/quick.toml", sets)
}

fn scene_from(file: &str, sets: &[&str]) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(file);
    let mut all = vec!["projectile.particles=100".to_string()];
    all.extend(sets.iter().map(|s| s.to_string()));
    Scene::load(&path, &all).unwrap_or_else(|e| panic!("{e}"))
}

fn dispatches(sim: &Simulation) -> usize {
    sim.plan().step.iter().filter(|op| matches!(op, Op::Pass(_))).count()
}

/// Runs `steps` steps fused and unfused; returns the fused and unfused pass counts per step
/// (those not conditional on a rebuild).
fn compare(s: &Scene, steps: u64, fused_label: &str) -> (usize, usize) {
    let st = setup::build(s).unwrap_or_else(|e| panic!("{e}"));
    let mut fused = Simulation::new(gpu(), &st.system).unwrap();
    let mut plain = Simulation::new(gpu(), &st.system.clone().with_fusion(false)).unwrap();
    let p = fused.plan();
    let kick = p.step.iter().find_map(|op| match op {
        Op::Pass(i) if p.passes[*i].label == "verlet_kick" => Some(p.passes[*i].full_label()),
        _ => None,
    });
    assert_eq!(kick.as_deref(), Some(fused_label), "{}", p.describe());
    assert!(plain.plan().passes.iter().all(|p| p.parts.is_empty()), "unfused plan has fused passes");
    for k in 0..steps / 50 {
        fused.advance(50).unwrap();
        plain.advance(50).unwrap();
        let (a, b) = (fused.read_positions().unwrap(), plain.read_positions().unwrap());
        let same =
            |x: &[[f32; 4]], y: &[[f32; 4]]| x.iter().zip(y).all(|(u, v)| u.map(f32::to_bits) == v.map(f32::to_bits));
        assert!(same(&a, &b), "positions differ after {} steps", 50 * (k + 1));
        let (a, b) = (fused.read_velocities().unwrap(), plain.read_velocities().unwrap());
        assert!(same(&a, &b), "velocities differ after {} steps", 50 * (k + 1));
        assert_eq!(fused.time().to_bits(), plain.time().to_bits(), "clocks differ after {} steps", 50 * (k + 1));
    }
    (dispatches(&fused), dispatches(&plain))
}

#[test]
fn fused_kick_gives_the_same_trajectory_with_the_adaptive_step() {
    let _g = gpu_lock();
    // The quick scene's effects (absorbing layer, temperature) and the adaptive step: the
    // impact starts at once, so the layer damps and the step shrinks during the run.
    let (fused, plain) = compare(&scene(&[]), 300, "verlet_kick + absorbing_boundary + motion_max");
    assert_eq!(fused + 2, plain, "two passes fewer per step");
}

#[test]
fn the_build_s_positions_are_saved_by_bin_count_when_fused() {
    // With the list, the rebuild's nlist_ref runs inside bin_count (which loads every position
    // anyway); unfused it is a pass of its own. The trajectories of the two plans are compared
    // bitwise above (the quick scene rebuilds its list many times in 300 steps).
    let st = setup::build(&scene(&[])).unwrap_or_else(|e| panic!("{e}"));
    let labels = |sys: &crater::sim::setup::System| {
        let plan = crater::sim::plan::Plan::new(sys);
        let mut v: Vec<String> = plan
            .step
            .iter()
            .filter_map(|op| match op {
                Op::IfRebuild(i) => Some(plan.passes[*i].full_label()),
                _ => None,
            })
            .collect();
        v.truncate(2);
        v
    };
    assert_eq!(labels(&st.system), ["bin_count + nlist_ref", "nlist_pad"]);
    let plain = labels(&st.system.clone().with_fusion(false));
    assert_eq!(plain, ["bin_count", "nlist_pad"]);
    let plan = crater::sim::plan::Plan::new(&st.system.clone().with_fusion(false));
    assert!(
        plan.step.iter().any(|op| matches!(op, Op::IfRebuild(i) if plan.passes[*i].label == "nlist_ref")),
        "{}",
        plan.describe()
    );
}

#[test]
fn fused_kick_gives_the_same_trajectory_with_a_fixed_step_and_without_a_list() {
    let _g = gpu_lock();
    let s = scene_from(
        "tests/scenes/good/minimal.toml",
        &["integrator.kind=fixed", "integrator.skin=0", "effects=[\"absorbing_boundary\"]"],
    );
    let (fused, plain) = compare(&s, 200, "verlet_kick + absorbing_boundary");
    assert_eq!(fused + 1, plain, "one pass fewer per step");
}

#[test]
fn a_correction_between_keeps_the_later_ones_apart() {
    // fixed_base resets the held layer after the kick; the damping and the maxima come after
    // it, so they cannot run inside the kick and keep their own passes, in order.
    let s = scene(&["effects=[\"fixed_base\", \"absorbing_boundary\"]"]);
    let st = setup::build(&s).unwrap_or_else(|e| panic!("{e}"));
    let plan = crater::sim::plan::Plan::new(&st.system);
    let labels: Vec<String> = plan
        .step
        .iter()
        .filter_map(|op| if let Op::Pass(i) = op { Some(plan.passes[*i].full_label()) } else { None })
        .collect();
    let tail: Vec<&str> = labels.iter().skip_while(|l| *l != "verlet_kick").map(|s| s.as_str()).collect();
    assert_eq!(tail, ["verlet_kick", "fixed_base (kick)", "absorbing_boundary", "motion_max"], "{}", plan.describe());
}
