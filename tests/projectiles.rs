//! Rod-shaped projectiles (`projectile.shape = "cylinder"`): the lattice a rod is carved
//! from, its particle count and shape, how a scene asks for one and what is refused, and what
//! a run of one reports. The lattice and scene checks need no GPU; the last test runs a small
//! rod on the shared device.

mod common;

use std::path::Path;

use common::{gpu, gpu_lock};
use crater::scene::{Scene, Shape};
use crater::sim::lattice;
use crater::sim::params::flags;
use crater::sim::setup;
use glam::DVec3;

const NN: f64 = 0.98;

/// The bundled quick scene with `sets` applied.
fn quick(sets: &[&str]) -> Result<Scene, crater::SceneError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml");
    Scene::load(&path, &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
}

#[test]
fn a_cylinder_is_carved_to_its_radius_and_length() {
    let (r, l) = (6.0, 30.0);
    let sites = lattice::cylinder(r, l, NN);
    // Every site inside, none twice, and the extremes at the surface within a lattice step.
    let h = NN / std::f64::consts::SQRT_2;
    let mut seen = std::collections::HashSet::new();
    for p in &sites {
        assert!(p.x * p.x + p.y * p.y <= r * r * (1.0 + 1e-9) && p.z.abs() <= 0.5 * l * (1.0 + 1e-9), "{p}");
        assert!(seen.insert([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()]), "site {p} twice");
    }
    let zmax = sites.iter().map(|p| p.z).fold(f64::MIN, f64::max);
    let zmin = sites.iter().map(|p| p.z).fold(f64::MAX, f64::min);
    let rmax = sites.iter().map(|p| (p.x * p.x + p.y * p.y).sqrt()).fold(0.0, f64::max);
    assert!(0.5 * l - zmax < h && zmin + 0.5 * l < h, "z from {zmin} to {zmax}, half length {}", 0.5 * l);
    assert!(r - rmax < h, "outermost site at {rmax}, radius {r}");
    // Symmetric about its middle (a site at the origin), and FCC: every interior site has 12
    // nearest neighbours.
    assert!(sites.iter().any(|p| p.length_squared() == 0.0));
    let mean: DVec3 = sites.iter().copied().sum::<DVec3>() / sites.len() as f64;
    assert!(mean.length() < 1e-9, "centre of mass {mean}");
    let interior = sites.iter().filter(|p| (p.x * p.x + p.y * p.y).sqrt() < r - 2.0 && p.z.abs() < 0.5 * l - 2.0);
    for p in interior.take(50) {
        let near = sites.iter().filter(|q| ((**q - *p).length() - NN).abs() < 1e-9).count();
        assert_eq!(near, 12, "interior site {p} has {near} nearest neighbours");
    }
    // Its count is the volume over the volume per site, within the surface's counting error.
    let want = std::f64::consts::PI * r * r * l * lattice::density(NN);
    let rel = sites.len() as f64 / want - 1.0;
    assert!(rel.abs() < 0.08, "{} sites against {want:.0} from the volume ({:+.1}%)", sites.len(), 100.0 * rel);
}

#[test]
fn a_rod_keeps_the_resolution_and_holds_one_and_a_half_l_over_d_balls() {
    let ball = setup::build(&quick(&[]).unwrap()).unwrap();
    for l in [1.0, 3.0] {
        let shape = format!("projectile.length_diameters={l}");
        let thick = format!("target.thickness_diameters={}", 2.5f64.max(l + 1.0));
        let scene = quick(&[r#"projectile.shape="cylinder""#, &shape, &thick]).unwrap();
        assert_eq!(scene.projectile.shape, Shape::Cylinder { length_diameters: l });
        let rod = setup::build(&scene).unwrap();
        // The same lattice spacing and particle mass as the ball's: `particles` sets both.
        assert_eq!(rod.units.a_m, ball.units.a_m);
        assert_eq!(rod.units.mass_kg, ball.units.mass_kg);
        assert_eq!(rod.units.energy_j, ball.units.energy_j);
        let ratio = rod.info.ball_particles as f64 / ball.info.ball_particles as f64;
        eprintln!("L = {l} d: {} rod particles, {ratio:.3} x the ball's", rod.info.ball_particles);
        assert!((ratio / (1.5 * l) - 1.0).abs() < 0.08, "L = {l} d: {ratio:.3} x the ball's, against {}", 1.5 * l);
        // The estimate before building agrees with what was carved.
        let est = setup::estimate(&scene);
        let rel = est.ball as f64 / rod.info.ball_particles as f64 - 1.0;
        assert!(rel.abs() < 0.08, "estimated {} rod particles, carved {}", est.ball, rod.info.ball_particles);

        // In the system: on the impact axis, its lowest layer the gap above the plate's top,
        // its length along z, all moving straight down at the impact speed.
        let d = rod.info.ball_diameter;
        let is_ball = |p: &[f32; 4]| (p[3] as u32) & flags::BALL != 0;
        let parts: Vec<(&[f32; 4], &[f32; 4])> =
            rod.system.pos.iter().zip(&rod.system.vel).filter(|(p, _)| is_ball(p)).collect();
        assert_eq!(parts.len(), rod.info.ball_particles);
        let low = parts.iter().map(|(p, _)| p[2] as f64).fold(f64::MAX, f64::min);
        let high = parts.iter().map(|(p, _)| p[2] as f64).fold(f64::MIN, f64::max);
        assert!((low - rod.info.gap).abs() < 1e-4, "lowest layer at {low}, gap {}", rod.info.gap);
        let h = NN / std::f64::consts::SQRT_2;
        assert!((high - low - l * d).abs() < 2.0 * h, "length {} against L = {}", high - low, l * d);
        assert!((rod.info.projectile_length - l * d).abs() < 1e-12);
        let cx = parts.iter().map(|(p, _)| p[0] as f64).sum::<f64>() / parts.len() as f64;
        let cy = parts.iter().map(|(p, _)| p[1] as f64).sum::<f64>() / parts.len() as f64;
        assert!(cx.abs() < 1e-4 && cy.abs() < 1e-4, "axis at ({cx}, {cy})");
        let v = rod.info.speed as f32;
        assert!(parts.iter().all(|(_, u)| u[0] == 0.0 && u[1] == 0.0 && u[2] == -v));
    }
}

#[test]
fn a_sphere_scene_is_unchanged_by_the_shape_keys() {
    // Naming the default shape builds the very same system.
    let plain = setup::build(&quick(&[]).unwrap()).unwrap();
    let named = setup::build(&quick(&[r#"projectile.shape="sphere""#]).unwrap()).unwrap();
    assert_eq!(plain.system.pos, named.system.pos);
    assert_eq!(plain.system.vel, named.system.vel);
    assert_eq!(plain.info.projectile_length, plain.info.ball_diameter);
}

#[test]
fn bad_shapes_are_refused_with_the_key() {
    let refused = |sets: &[&str], key: &str, words: &[&str]| {
        let e = quick(sets).expect_err("refused").to_string();
        assert!(e.contains(key), "{e}");
        for w in words {
            assert!(e.contains(w), "{e}: no {w:?}");
        }
    };
    refused(&[r#"projectile.shape="cone""#], "projectile.shape", &["sphere", "cylinder"]);
    refused(&[r#"projectile.shape="cylinder""#], "projectile.length_diameters", &["[0.5, 10]"]);
    refused(&["projectile.length_diameters=2"], "projectile.length_diameters", &["cylinder"]);
    refused(
        &[r#"projectile.shape="cylinder""#, "projectile.length_diameters=20"],
        "projectile.length_diameters",
        &["[0.5, 10]"],
    );
    // The quick plate is 2.5 d thick: a rod of 3 d is longer.
    refused(
        &[r#"projectile.shape="cylinder""#, "projectile.length_diameters=3"],
        "target.thickness_diameters",
        &["longer than the plate is thick", "> 3"],
    );
    assert!(quick(&[r#"projectile.shape="cylinder""#, "projectile.length_diameters=2"]).is_ok());
}

#[test]
fn the_bundled_rod_scene_loads() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/rod.toml");
    let scene = Scene::load(&path, &[]).unwrap();
    assert_eq!(scene.projectile.shape, Shape::Cylinder { length_diameters: 3.0 });
    assert!(scene.target.thickness_mm > 3.0 * scene.projectile.diameter_mm);
}

#[test]
fn a_rod_run_reports_its_shape_and_h_over_l() {
    let scene = quick(&[
        r#"projectile.shape="cylinder""#,
        "projectile.length_diameters=2",
        "projectile.particles=40",
        "target.width_diameters=3",
        "run.stop=end_time",
        "run.end_us=30",
    ])
    .unwrap();
    let st = setup::build(&scene).unwrap();
    let _guard = gpu_lock();
    let out = crater::run::run(gpu(), &scene, &st, |_| {}).unwrap();
    let s = &out.summary;
    assert_eq!(s.shape.as_deref(), Some("cylinder"));
    assert_eq!(s.length_diameters, Some(2.0));
    let hl = s.h_over_l.expect("h/L for a rod");
    assert!(s.h_over_d > 0.0, "the rod made no crater by 30 µs: h/d {}", s.h_over_d);
    assert!((hl - s.h_over_d / 2.0).abs() < 1e-12, "h/L {hl}, h/d {}", s.h_over_d);
    let json = serde_json::to_value(s).unwrap();
    assert_eq!(json["shape"], "cylinder");
    assert_eq!(json["length_diameters"], 2.0);
    assert!(crater::report::summary_table(s).contains("h/L"));
    // A sphere's summary has none of the three keys.
    let ball =
        quick(&["projectile.particles=40", "target.width_diameters=3", "run.stop=end_time", "run.end_us=2"]).unwrap();
    let bst = setup::build(&ball).unwrap();
    let bout = crater::run::run(gpu(), &ball, &bst, |_| {}).unwrap();
    let json = serde_json::to_value(&bout.summary).unwrap();
    for k in ["shape", "length_diameters", "h_over_l"] {
        assert!(json.get(k).is_none(), "a sphere's summary has `{k}`");
    }
}
