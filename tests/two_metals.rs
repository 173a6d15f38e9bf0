//! Two metals: the mixed forces and energies against the f64 CPU reference, a trajectory with
//! two masses, momentum conservation, the bitwise reduced-parameter check, and the scene's
//! refusals and warnings. Every GPU test holds the GPU lock and needs an adapter (lavapipe in
//! CI); none skips.

mod common;

use std::path::Path;

use common::{gpu, gpu_lock, to_f64};
use crater::scene::{Effect, Mixing, Potential, Scene};
use crater::sim::effects::energy;
use crater::sim::params::flags;
use crater::sim::reference::{self, Bodies};
use crater::sim::setup::{self, StepPolicy, System};
use crater::sim::Simulation;
use crater::units::{lj_period, BallMaterial};
use glam::DVec3;

const RC: f64 = 2.1;
const NN: f64 = 0.98;

/// Steel into aluminium with the geometric rule: ρ 7850/2700, H 167/26 (docs/model.md).
fn steel_on_aluminium() -> BallMaterial {
    let energy = 167.0 / 26.0;
    BallMaterial::new(7850.0 / 2700.0, energy, Mixing::Geometric.mix(1.0, energy))
}

/// A thermal FCC block whose particles with x above the middle are the ball's: a flat
/// interface through the block, so every kind of bond (ball-ball, ball-plate, plate-plate) is
/// present many times.
fn two_body_block(k: i64, material: BallMaterial, skin: f64) -> (System, Vec<bool>) {
    let (pos, vel) = common::thermal_block(k, NN, 0.05, 0.3, 17);
    let mid = 0.5 * pos.iter().map(|p| p.x).fold(0.0, f64::max);
    let is_ball: Vec<bool> = pos.iter().map(|p| p.x > mid).collect();
    let tau = 0.01 * lj_period();
    let mut sys = System::bare(&pos, &vel, RC, StepPolicy::Fixed { tau }, 4.0).with_skin(skin);
    for (p, &b) in sys.pos.iter_mut().zip(&is_ball) {
        if b {
            p[3] = flags::BALL as f32;
        }
    }
    (sys.with_ball_material(Some(material)), is_ball)
}

/// The largest deviation of the GPU's accelerations from the reference's F/m, over the largest
/// acceleration.
fn acceleration_error(sim: &Simulation, bodies: &Bodies<'_>) -> f64 {
    let p = to_f64(&sim.read_positions().unwrap());
    let f_ref = reference::forces_two(&p, bodies, RC);
    let a_gpu = to_f64(&sim.read_forces().unwrap());
    let scale = f_ref.iter().enumerate().map(|(i, f)| (*f / bodies.mass(i)).length()).fold(0.0, f64::max);
    assert!(scale > 1.0, "the block is nearly at rest (largest acceleration {scale})");
    let worst =
        a_gpu.iter().zip(&f_ref).enumerate().map(|(i, (a, f))| (*a - *f / bodies.mass(i)).length()).fold(0.0, f64::max);
    worst / scale
}

#[test]
fn mixed_forces_match_the_f64_reference_with_cells_and_lists() {
    let _g = gpu_lock();
    let material = steel_on_aluminium();
    for skin in [0.0, 0.3] {
        let (sys, is_ball) = two_body_block(10, material, skin);
        let sim = Simulation::new(gpu(), &sys).unwrap();
        assert!(sim.plan().passes.iter().all(|p| p.defines().contains(&"two_materials")));
        let bodies = Bodies { is_ball: &is_ball, ball: material };
        let err = acceleration_error(&sim, &bodies);
        // The same sums as one metal's with one more f32 product per pair: measured 4.9e-7 of
        // the largest acceleration. A bond with the wrong energy (a swapped table entry, a
        // missing mass) is far off: the one-metal model is off by 1.4 times the largest.
        eprintln!("skin {skin}: max |a_gpu - F/m| = {err:.2e} of the largest");
        assert!(err < 1e-5, "skin {skin}: accelerations deviate by {err:e} of the largest");
        // And the one-metal model would be far off: the check can fail.
        let one = BallMaterial::new(1.0, 1.0, 1.0);
        let err_one = acceleration_error(&sim, &Bodies { is_ball: &is_ball, ball: one });
        eprintln!("skin {skin}: the one-metal model is off by {err_one:.2e} of the largest");
        assert!(err_one > 0.05, "one metal's forces are as close ({err_one:e}): the check cannot tell");
    }
}

#[test]
fn a_two_mass_trajectory_follows_the_reference_and_conserves_momentum() {
    let _g = gpu_lock();
    let material = steel_on_aluminium();
    let (sys, is_ball) = two_body_block(10, material, 0.3);
    let bodies = Bodies { is_ball: &is_ball, ball: material };
    let mut sim = Simulation::new(gpu(), &sys).unwrap();
    let mut p = to_f64(&sys.pos);
    let mut v = to_f64(&sys.vel);
    let mut f = reference::forces_two(&p, &bodies, RC);
    let tau = match sys.step {
        StepPolicy::Fixed { tau } => tau as f32 as f64,
        StepPolicy::Adaptive { .. } => unreachable!(),
    };
    let momentum = |v: &[DVec3]| v.iter().enumerate().map(|(i, v)| *v * bodies.mass(i)).sum::<DVec3>();
    let scale = v.iter().enumerate().map(|(i, v)| v.length() * bodies.mass(i)).sum::<f64>();
    let p0 = momentum(&to_f64(&sim.read_velocities().unwrap()));
    let mut devs = Vec::new();
    for _ in 0..4 {
        for _ in 0..50 {
            reference::verlet_step_two(&mut p, &mut v, &mut f, &bodies, tau, RC);
        }
        sim.advance(50).unwrap();
        let gp = to_f64(&sim.read_positions().unwrap());
        devs.push(gp.iter().zip(&p).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max));
    }
    eprintln!("max |dx| after 50, 100, 150, 200 steps: {devs:?}");
    let gp = sim.read_positions().unwrap();
    assert!(gp.iter().all(|q| (q[3] as u32) & flags::ESCAPED == 0), "a particle escaped");
    let moved = p.iter().zip(to_f64(&sys.pos)).map(|(a, b)| (*a - b).length()).fold(0.0, f64::max);
    let p1 = momentum(&to_f64(&sim.read_velocities().unwrap()));
    let dp = (p1 - p0).length() / scale;
    // The plain momentum sum (unit masses) is not conserved when the masses differ.
    let unit = to_f64(&sim.read_velocities().unwrap()).into_iter().sum::<DVec3>()
        - to_f64(&sys.vel).into_iter().sum::<DVec3>();
    eprintln!(
        "200 steps: moved {moved:.2} a; |dP| = {dp:.2e} of sum m|v|; unit-mass sum changed by {:.2e}",
        unit.length() / scale
    );
    // Measured on lavapipe: max |dx| 2.4e-5 a after 50 steps and 2.2e-5 after 100, then the
    // chaotic dynamics amplify it (7e-5, 2.6e-4 after 150 and 200); one metal's is 3.3e-6 after
    // 50 (tests/gpu_physics.rs): the stiffer ball bonds (E up to 6.4) make each pair crossing
    // the truncated cutoff one step apart kick harder. Bound over the first 100 steps: 1e-4 a.
    // A missing 1/m (a ball particle accelerated 2.9x) is off by about 0.1 a after 50 steps.
    assert!(moved > 0.3, "particles moved only {moved} a");
    assert!(devs[0].max(devs[1]) < 1e-4, "the two-mass trajectory deviates by {devs:?} a from the f64 reference");
    // Newton's third law holds pair by pair, so sum m v is conserved up to f32 rounding
    // (measured 1e-7); with unit masses it is not (measured 1e-2 and more).
    assert!(dp < 1e-5, "momentum changed by {dp:e} of sum m|v|");
    assert!(unit.length() / scale > 1e-3, "the unit-mass sum is conserved too: the masses make no difference?");
}

#[test]
fn the_energy_effect_weighs_two_metals() {
    let _g = gpu_lock();
    let material = steel_on_aluminium();
    for skin in [0.0, 0.3] {
        let (mut sys, is_ball) = two_body_block(10, material, skin);
        sys.potential = Potential::Shifted;
        sys.effects = vec![Effect::Energy];
        let mut sim = Simulation::new(gpu(), &sys).unwrap();
        sim.advance(50).unwrap();
        let bodies = Bodies { is_ball: &is_ball, ball: material };
        let (k, u) = energy::read(&sim.sample().unwrap()).expect("energy effect on");
        let p = to_f64(&sim.read_positions().unwrap());
        let v = to_f64(&sim.read_velocities().unwrap());
        let k_ref = reference::kinetic_energy_two(&v, &bodies);
        let u_ref = reference::potential_energy_two(&p, &bodies, RC, reference::lj_shift(RC));
        let (dk, du) = ((k - k_ref) / k_ref, (u - u_ref) / u_ref);
        eprintln!("skin {skin}: KE {dk:+.2e}, PE {du:+.2e} (relative to the reference)");
        // f32 sums of 500 terms: measured 8e-8 and less; bound 1e-5. Half the particles have
        // mass 2.9 m and their bonds 6.4 E, so a sum that ignored them would be far off.
        assert!(dk.abs() < 1e-5 && du.abs() < 1e-5, "skin {skin}: GPU ({k}, {u}) vs reference ({k_ref}, {u_ref})");
    }
}

fn scene(text: &str) -> Scene {
    Scene::from_toml_str(text, "two.toml", &[]).unwrap_or_else(|e| panic!("{e}"))
}

/// A small impact in physical units: `ball` into `plate` (user metals) at `speed`, diameter
/// `d_mm`, plate sizes in diameters, a fixed number of steps.
fn impact_text(ball: (f64, f64), plate: (f64, f64), speed: f64, d_mm: f64) -> String {
    format!(
        "[metals.b]\ndensity_kg_m3 = {}\nhardness_kgf_mm2 = {}\n[metals.p]\ndensity_kg_m3 = {}\nhardness_kgf_mm2 = {}\n\
         [projectile]\nmetal = \"b\"\nparticles = 80\nspeed_m_s = {speed}\ndiameter_mm = {d_mm}\n\
         [target]\nmetal = \"p\"\nwidth_diameters = 3\nthickness_diameters = 1.5\n\
         [model]\nkappa = 0.05\n[run]\nstop = \"end_time\"\nend_us = 1000\nmax_steps = 1000000\n",
        ball.0, ball.1, plate.0, plate.1
    )
}

#[test]
fn equal_reduced_parameters_give_bitwise_equal_runs() {
    let _g = gpu_lock();
    // Steel into aluminium at 1500 m/s, 2 mm, and a scene of other metals, speed and size
    // with the same B_t = rho_t v^2 / H_t, rho_p / rho_t and H_p / H_t: densities x2,
    // hardnesses x3, so v^2 x 1.5, and a 5 mm ball.
    let a = scene(&impact_text((7850.0, 167.0), (2700.0, 26.0), 1500.0, 2.0));
    let b = scene(&impact_text((15700.0, 501.0), (5400.0, 78.0), 1500.0 * 1.5f64.sqrt(), 5.0));
    let (sa, sb) = (setup::build(&a).unwrap(), setup::build(&b).unwrap());
    assert_ne!(sa.units.a_m, sb.units.a_m, "the scenes differ physically");
    assert_ne!(sa.units.mass_kg, sb.units.mass_kg);
    assert_eq!(a.ball_material(), b.ball_material(), "the ratios are equal");
    let bits = |v: &[[f32; 4]]| v.iter().flat_map(|p| p.map(f32::to_bits)).collect::<Vec<u32>>();
    assert_eq!(bits(&sa.system.pos), bits(&sb.system.pos), "the reduced lattices differ");
    assert_eq!(bits(&sa.system.vel), bits(&sb.system.vel), "the reduced velocities differ");
    let run = |s: &setup::Setup| {
        let mut sim = Simulation::new(gpu(), &s.system).unwrap();
        sim.advance(300).unwrap();
        (bits(&sim.read_positions().unwrap()), bits(&sim.read_velocities().unwrap()))
    };
    let (ra, rb) = (run(&sa), run(&sb));
    let moved = to_f64(&sa.system.pos)
        .iter()
        .zip(ra.0.chunks(4))
        .map(|(p, q)| {
            (*p - DVec3::new(f32::from_bits(q[0]) as f64, f32::from_bits(q[1]) as f64, f32::from_bits(q[2]) as f64))
                .length()
        })
        .fold(0.0, f64::max);
    assert!(moved > 1.0, "the ball moved only {moved} a: the runs are not an impact");
    assert!(ra == rb, "equal reduced parameters gave different trajectories");
    // A third scene with another hardness ratio gives another trajectory (the check can fail).
    let c = scene(&impact_text((7850.0, 120.0), (2700.0, 26.0), 1500.0, 2.0));
    let rc = run(&setup::build(&c).unwrap());
    assert!(rc != ra, "another hardness ratio gave the same trajectory");
}

#[test]
fn one_metal_builds_the_one_metal_kernels() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml");
    let one = Scene::load(&path, &[]).unwrap();
    assert!(one.ball_material().is_none());
    let s = setup::build(&one).unwrap();
    assert!(s.system.ball_material.is_none());
    let plan = crater::sim::plan::Plan::new(&s.system);
    assert!(plan.passes.iter().all(|p| !p.defines().contains(&"two_materials")));
    let two = Scene::load(&path, &["target.metal=aluminium".into()]).unwrap();
    let m = two.ball_material().expect("copper into aluminium");
    assert!((m.mass - 8900.0 / 2700.0).abs() < 1e-12 && (m.energy - 65.0 / 26.0).abs() < 1e-12);
    assert!((m.cross_energy - m.energy.sqrt()).abs() < 1e-12, "geometric by default");
}

#[test]
fn mixing_rules_and_their_warnings() {
    assert_eq!(Mixing::Geometric.mix(1.0, 4.0), 2.0);
    assert_eq!(Mixing::Arithmetic.mix(1.0, 4.0), 2.5);
    assert_eq!(Mixing::Harmonic.mix(1.0, 4.0), 1.6);
    let base = "[projectile]\nmetal = \"steel\"\nparticles = 80\nspeed_m_s = 1500\n[target]\nmetal = \"aluminium\"\n";
    let s = scene(&format!("{base}[model]\nmixing = \"harmonic\"\n"));
    let m = s.ball_material().unwrap();
    assert!((m.cross_energy - 2.0 * m.energy / (1.0 + m.energy)).abs() < 1e-12);
    assert!(s.warnings.iter().all(|w| !w.contains("mixing")), "{:?}", s.warnings);
    let same =
        scene("[projectile]\nmetal = \"copper\"\nparticles = 80\nspeed_m_s = 1000\n[model]\nmixing = \"arithmetic\"\n");
    assert!(same.warnings.iter().any(|w| w.contains("model.mixing") && w.contains("no effect")), "{:?}", same.warnings);
    let e = Scene::from_toml_str(&format!("{base}[model]\nmixing = \"lorentz\"\n"), "two.toml", &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("model.mixing") && e.contains("geometric"), "{e}");
    let e = Scene::from_toml_str(&format!("effects = [\"ejecta\"]\n{base}"), "two.toml", &[]).unwrap_err().to_string();
    assert!(e.contains("effects") && e.contains("two metals"), "{e}");
}

#[test]
fn sweep_and_calibrate_take_a_target_metal() {
    let quick = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml");
    let s = crater::campaign::sweep::run_name_into("steel", Some("aluminium"), 1500.0);
    assert_eq!(s, "steel-into-aluminium-1500");
    assert_eq!(crater::campaign::sweep::run_name_into("copper", Some("copper"), 1046.0), "copper-1046");
    let scene = crater::campaign::scene_into(&quick, &[], "steel", Some("aluminium"), Some(1500.0), None).unwrap();
    assert_eq!((scene.projectile.metal.name.as_str(), scene.target.metal.name.as_str()), ("steel", "aluminium"));
    // B = rho_ball v^2 / H_plate: the speed for B is the plate's hardness over the ball's density.
    let v = crater::campaign::speed_for_b(&scene, 40.0);
    assert!((v - (40.0 * scene.target.metal.hardness_pa / 7850.0).sqrt()).abs() < 1e-9);
    // An unknown target metal is refused before any run, naming the key (exit 2).
    for cmd in [&["sweep", "--metals", "steel", "--speeds", "1500"][..], &["calibrate", "--metal", "steel"][..]] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_crater"))
            .args(cmd)
            .arg(&quick)
            .args(["--target-metal", "unobtainium", "--out"])
            .arg(std::env::temp_dir().join(format!("crater-two-{}-{}", cmd[0], std::process::id())))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{cmd:?}: {err}");
        assert!(err.contains("target.metal") && err.contains("unobtainium"), "{cmd:?}: {err}");
    }
}

#[test]
fn the_renderer_colours_each_metal() {
    use crater::render::job::{still, FrameOptions};
    use crater::render::{ColorMode, Preset};
    let _g = gpu_lock();
    let quick = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml");
    let shares = |ball: &str, plate: &str| {
        let sets: Vec<String> = [
            "projectile.particles=60",
            "target.width_diameters=3",
            "target.thickness_diameters=1.5",
            "effects=[]",
            &format!("projectile.metal=\"{ball}\""),
            &format!("target.metal=\"{plate}\""),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let scene = Scene::load(&quick, &sets).unwrap();
        let st = setup::build(&scene).unwrap();
        let ctx = gpu();
        let sim = Simulation::new(ctx.clone(), &st.system).unwrap();
        let opts =
            FrameOptions { size: [160, 120], color: ColorMode::Body, camera: Preset::Section, ..Default::default() };
        let rgba = still(&ctx, &sim, &scene, &st, &opts, &Default::default()).unwrap();
        let share =
            |f: &dyn Fn(&[u8]) -> bool| rgba.chunks(4).filter(|p| f(p)).count() as f64 / (rgba.len() / 4) as f64;
        let orange = share(&|p| p[0] as i32 > p[1] as i32 + 30 && p[1] as i32 > p[2] as i32 + 30);
        let blue = share(&|p| p[2] as i32 > p[0] as i32 + 25);
        let silver = share(&|p| p[0] > 150 && p[2] > 150 && (p[0] as i32 - p[2] as i32).abs() < 20);
        eprintln!("{ball} into {plate}: orange {orange:.4}, blue {blue:.4}, silver {silver:.4} of the pixels");
        (orange, blue, silver)
    };
    // One metal: the bodies apart, an orange ball and a blue plate.
    let (orange, blue, _) = shares("copper", "copper");
    assert!(orange > 0.002 && blue > 0.05, "copper into copper: orange {orange}, blue {blue}");
    // A copper ball into aluminium: the copper ball stays orange, the plate turns silver.
    let (orange, blue, silver) = shares("copper", "aluminium");
    assert!(orange > 0.002 && silver > 0.05 && blue < 0.01, "copper into aluminium: {orange} {blue} {silver}");
    // Steel into aluminium: no orange at all.
    let (orange, _, silver) = shares("steel", "aluminium");
    assert!(orange < 1e-4 && silver > 0.05, "steel into aluminium: orange {orange}, silver {silver}");
}
