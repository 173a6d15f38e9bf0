//! Oblique incidence (`projectile.angle_deg`): where the projectile starts and how it moves,
//! what is refused and warned, a tilted rod, the floor map that measures the crater at an
//! angle (on a carved crater of known shape, and its histograms on the GPU against the CPU's),
//! and the tangential momentum of an oblique impact. The geometry and map checks need no GPU.

mod common;

use std::path::Path;

use common::{gpu, gpu_lock, to_f64};
use crater::scene::{DepthProbe, Scene};
use crater::sim::depth::{self, MapConfig, ProbeData};
use crater::sim::params::flags;
use crater::sim::setup;
use crater::sim::{lattice, Simulation};
use glam::DVec3;

/// The bundled quick scene with `sets` applied.
fn quick(sets: &[&str]) -> Result<Scene, crater::SceneError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml");
    Scene::load(&path, &sets.iter().map(|s| s.to_string()).collect::<Vec<_>>())
}

/// The ball's particles: positions and velocities, a and a/tau.
fn ball(st: &setup::Setup) -> (Vec<DVec3>, Vec<DVec3>) {
    let s = &st.system;
    let is_ball = |p: &[f32; 4]| p[3] as u32 & flags::BALL != 0;
    let pos = s.pos.iter().filter(|p| is_ball(p)).map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64));
    let vel = s
        .pos
        .iter()
        .zip(&s.vel)
        .filter(|(p, _)| is_ball(p))
        .map(|(_, v)| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64));
    (pos.collect(), vel.collect())
}

#[test]
fn the_path_meets_the_plate_centre_at_every_angle() {
    for angle in [0.0f64, 30.0, 45.0, 60.0] {
        let a = format!("projectile.angle_deg={angle}");
        let st = setup::build(&quick(&[&a]).unwrap()).unwrap();
        let (pos, vel) = ball(&st);
        let centre = pos.iter().copied().sum::<DVec3>() / pos.len() as f64;
        // Every particle moves with the same velocity, at the angle from the normal, at the
        // scene's speed.
        let v = vel[0];
        assert!(vel.iter().all(|w| *w == v));
        let t = angle.to_radians();
        let want = DVec3::new(t.sin(), 0.0, -t.cos()) * st.info.speed;
        assert!((v - want).length() < 1e-5 * st.info.speed, "{angle}°: velocity {v}, want {want}");
        // The path of the centre of mass meets the plate's top (z = 0) at its centre.
        let s = -centre.z / v.z;
        let hit = centre + s * v;
        assert!(hit.x.abs() < 1e-4 && hit.y.abs() < 1e-4, "{angle}°: the path meets the top at {hit}");
        // The vertical gap is the scene's, as at normal incidence.
        let low = pos.iter().map(|p| p.z).fold(f64::MAX, f64::min);
        assert!((low - st.info.gap).abs() < 1e-5, "{angle}°: lowest ball particle at {low}, gap {}", st.info.gap);
    }
}

#[test]
fn normal_incidence_is_the_scene_without_an_angle() {
    let plain = setup::build(&quick(&[]).unwrap()).unwrap();
    let zero = setup::build(&quick(&["projectile.angle_deg=0"]).unwrap()).unwrap();
    assert_eq!(bytemuck::cast_slice::<_, u8>(&plain.system.pos), bytemuck::cast_slice::<_, u8>(&zero.system.pos));
    assert_eq!(bytemuck::cast_slice::<_, u8>(&plain.system.vel), bytemuck::cast_slice::<_, u8>(&zero.system.vel));
    assert_eq!(zero.system.probe.unwrap().map, None, "the axial probe at normal incidence");
    let s = quick(&["projectile.angle_deg=30"]).unwrap();
    assert_eq!(s.measure.depth_probe, DepthProbe::Map, "the floor map by default at an angle");
}

#[test]
fn an_angle_out_of_range_or_missing_the_plate_is_refused_with_its_key() {
    let e = quick(&["projectile.angle_deg=85"]).unwrap_err().to_string();
    assert!(e.contains("projectile.angle_deg") && e.contains("80"), "{e}");
    let e = quick(&["projectile.angle_deg=-5"]).unwrap_err().to_string();
    assert!(e.contains("projectile.angle_deg"), "{e}");
    // A gap of 20 a at 80° would start the ball 110 a uprange, far beyond a 4 d plate's edge.
    let scene = quick(&["projectile.angle_deg=80", "projectile.gap_a=20"]).unwrap();
    let e = setup::build(&scene).expect_err("refused").to_string();
    assert!(e.contains("projectile.angle_deg") && e.contains("misses the plate") && e.contains("allowed here"), "{e}");
    // The angle it names as allowed is built.
    let max: f64 = e.split("angle_deg <= ").nth(1).and_then(|r| r.split(' ').next()).unwrap().parse().unwrap();
    assert!(max > 10.0 && max < 80.0, "{max}");
    let ok = quick(&[&format!("projectile.angle_deg={max}"), "projectile.gap_a=20"]).unwrap();
    assert!(setup::build(&ok).is_ok());
    // The default gap at 60° fits the quick plate.
    assert!(setup::build(&quick(&["projectile.angle_deg=60"]).unwrap()).is_ok());
}

#[test]
fn an_oblique_scene_warns_where_the_crater_may_reach_the_layer() {
    let reach = |angle: &str| quick(&[angle]).unwrap().warnings.iter().any(|w| w.contains("may reach"));
    assert!(!reach("projectile.angle_deg=0"));
    assert!(!reach("projectile.angle_deg=30"));
    assert!(reach("projectile.angle_deg=60"));
    // A plate as wide as the warning asks for is clear of it.
    let w =
        quick(&["projectile.angle_deg=60"]).unwrap().warnings.into_iter().find(|w| w.contains("may reach")).unwrap();
    let need: f64 = w.split(">= ").nth(1).unwrap().trim_end_matches(|c: char| !c.is_ascii_digit()).parse().unwrap();
    let wider = format!("target.width_diameters={}", need + 0.1);
    assert!(!quick(&["projectile.angle_deg=60", &wider]).unwrap().warnings.iter().any(|w| w.contains("may reach")));
    // The axial probe at an angle is allowed, with a warning.
    let s = quick(&["projectile.angle_deg=30", "measure.depth_probe=\"axis\""]).unwrap();
    assert!(s.warnings.iter().any(|w| w.contains("depth_probe = \"axis\"")), "{:?}", s.warnings);
}

#[test]
fn a_tilted_rod_lies_along_its_velocity() {
    let nn = 0.98;
    let (r, l) = (4.0, 24.0);
    // Along z it is the rod of normal incidence, site for site.
    assert_eq!(lattice::cylinder_along(r, l, nn, DVec3::Z), lattice::cylinder(r, l, nn));
    let axis = setup::direction(45.0);
    let sites = lattice::cylinder_along(r, l, nn, axis);
    let upright = lattice::cylinder(r, l, nn).len() as f64;
    let rel = sites.len() as f64 / upright - 1.0;
    assert!(rel.abs() < 0.05, "{} sites tilted against {upright} upright", sites.len());
    // Every site within the tilted cylinder, and its longest extent along the axis.
    let along: Vec<f64> = sites.iter().map(|p| p.dot(axis)).collect();
    for (p, t) in sites.iter().zip(&along) {
        assert!(t.abs() <= 0.5 * l + 1e-9 && (*p - *t * axis).length() <= r + 1e-9, "{p}");
    }
    let span = along.iter().copied().fold(f64::MIN, f64::max) - along.iter().copied().fold(f64::MAX, f64::min);
    assert!(span > l - 1.5, "extent {span} along the axis, length {l}");
    // In a scene: a 2 d rod at 30° starts with its axis along its velocity.
    let st = setup::build(
        &quick(&["projectile.shape=\"cylinder\"", "projectile.length_diameters=2", "projectile.angle_deg=30"]).unwrap(),
    )
    .unwrap();
    let (pos, vel) = ball(&st);
    let c = pos.iter().copied().sum::<DVec3>() / pos.len() as f64;
    let dir = vel[0].normalize();
    let far = pos.iter().map(|p| (*p - c).dot(dir).abs()).fold(0.0, f64::max);
    assert!((far - st.info.projectile_length / 2.0).abs() < 1.0, "half length {far} along the velocity");
}

/// The probe's per-cell histograms (and the axial column's after them) of an intact plate's
/// lattice with a box of `(x0..x1, y0..y1)` a carved `depth` a deep, binned as the shader bins
/// them (`MapConfig::cell_of`).
fn carved(cfg: &depth::ProbeConfig, map: &MapConfig, half: f64, boxed: [f64; 4], depth: f64) -> ProbeData {
    let (plate, _) = lattice::plate_shifted(half, 12.0, 1.0, [0.0, 0.0]);
    let n = cfg.n_hist as usize;
    let mut d = ProbeData { column_hist: vec![0; (map.cells() + 1) * n], ball_hist: vec![0; n], ..Default::default() };
    for p in plate {
        let inside = p.x > boxed[0] && p.x < boxed[1] && p.y > boxed[2] && p.y < boxed[3] && p.z > -depth;
        if inside {
            continue;
        }
        let b = ((p.z - cfg.hist_z0) / cfg.hist_dz).floor().clamp(0.0, (n - 1) as f64) as usize;
        if let Some(c) = map.cell_of(p.x as f32, p.y as f32) {
            d.column_hist[c * n + b] += 1;
        }
        if p.x * p.x + p.y * p.y < cfg.column_radius * cfg.column_radius {
            d.column_hist[map.cells() * n + b] += 1;
        }
    }
    d.surface_sum = 0.0;
    d.surface_count = 1.0;
    d
}

#[test]
fn the_floor_map_finds_a_crater_off_the_axis_with_its_length_and_width() {
    let half = 20.0;
    let map = MapConfig::new(3.0, half, 1.0);
    let cfg = depth::ProbeConfig {
        column_radius: 3.0,
        hist_z0: -16.0,
        hist_dz: 0.2,
        n_hist: 100,
        fill_fraction: 0.5,
        front_quantile: 0.01,
        lattice_density: lattice::density(1.0),
        ball_diameter: 8.0,
        map: Some(map),
    };
    // Intact: no crater anywhere on the map.
    let intact = carved(&cfg, &map, half, [0.0; 4], 0.0);
    let f = depth::map_floor(&cfg, &map, &intact.column_hist, 0.0);
    assert!(f.deepest < 0.8, "an intact plate's deepest floor {}", f.deepest);
    assert_eq!((f.length, f.width), (0.0, 0.0));
    // A box 16 a long in x and 10 a wide, 6 a deep, centred at x = 10, y = -2: off the axis.
    let d = carved(&cfg, &map, half, [2.0, 18.0, -7.0, 3.0], 6.0);
    let (dep, found) = depth::analyse_with_map(&cfg, &d);
    let f = found.expect("the map probe reports its map");
    eprintln!("carved box: {f:?}");
    assert_eq!(dep.floor, f.deepest, "the map's deepest point is the floor");
    assert!((f.deepest - 6.0).abs() < 1.0, "deepest {} a for a 6 a deep box", f.deepest);
    assert!((f.at[0] - 10.0).abs() < 4.0 && (f.at[1] + 2.0).abs() < 3.0, "deepest at {:?}", f.at);
    // The columns that reach 1 a deep: the box, give or take one column side (5.3 a) less a
    // cell, as a column straddling the wall is partly filled.
    let side = 3.0 * std::f64::consts::PI.sqrt();
    assert!(f.length > 16.0 - side && f.length < 16.0 + side, "length {} a of a 16 a box", f.length);
    assert!(f.width > 10.0 - side && f.width < 10.0 + side, "width {} a of a 10 a box", f.width);
    assert!(f.length > f.width + 3.0, "length {} against width {}", f.length, f.width);
    // The axial column (radius 3 a) only grazes the box's edge at x = 2: it sees no crater.
    assert!(f.axis.is_finite() && f.axis < 0.8, "axial floor {} a", f.axis);
}

#[test]
fn the_map_histograms_on_the_gpu_count_what_the_cpu_bins() {
    let _g = gpu_lock();
    let scene = quick(&["projectile.particles=100", "projectile.angle_deg=45"]).unwrap();
    let st = setup::build(&scene).unwrap();
    let cfg = st.system.probe.unwrap();
    let map = cfg.map.expect("the map probe at an angle");
    let mut sim = Simulation::new(gpu(), &st.system).unwrap();
    sim.advance(200).unwrap();
    let s = sim.sample().unwrap();
    let data = s.probe.expect("the depth probe");
    // One histogram per cell, then the axial column's.
    assert_eq!(data.column_hist.len(), (map.cells() + 1) * cfg.n_hist as usize);
    let pos = sim.read_positions().unwrap();
    let n = cfg.n_hist as usize;
    let mut want = vec![0u32; map.cells()];
    for p in pos.iter().filter(|p| p[3] as u32 & flags::ESCAPED == 0) {
        if let Some(c) = map.cell_of(p[0], p[1]) {
            want[c] += 1;
        }
    }
    let got: Vec<u32> = (0..map.cells()).map(|c| data.column_hist[c * n..][..n].iter().sum()).collect();
    assert_eq!(got, want, "particles per map cell");
    let r2 = (cfg.column_radius * cfg.column_radius) as f32;
    let in_column = pos.iter().filter(|p| p[3] as u32 & flags::ESCAPED == 0 && p[0] * p[0] + p[1] * p[1] < r2).count();
    assert_eq!(data.column_hist[map.cells() * n..].iter().sum::<u32>() as usize, in_column, "the axial column");
    let (dep, found) = depth::analyse_with_map(&cfg, &data);
    assert!(found.is_some() && dep.floor.is_finite());
}

#[test]
fn an_oblique_impact_keeps_its_tangential_momentum() {
    let _g = gpu_lock();
    // No absorbing layer (it damps momentum); 87 ball particles at 45° into the free plate,
    // 1500 adaptive steps: the ball is deep in the plate by then.
    let scene = quick(&["projectile.particles=100", "projectile.angle_deg=45", "effects=[]"]).unwrap();
    let st = setup::build(&scene).unwrap();
    let mut sim = Simulation::new(gpu(), &st.system).unwrap();
    let p0: DVec3 = to_f64(&st.system.vel).into_iter().sum();
    sim.advance(1500).unwrap();
    let v = sim.read_velocities().unwrap();
    let p1: DVec3 = to_f64(&v).into_iter().sum();
    let n_ball = st.info.ball_particles;
    let ball_px: f64 = v[v.len() - n_ball..].iter().map(|v| v[0] as f64).sum();
    eprintln!("P0 = {p0:.4}, P1 = {p1:.4}; the ball keeps {:.0}% of its x momentum", 100.0 * ball_px / p0.x);
    // The collision happened: the ball gave much of its tangential momentum to the plate.
    assert!(ball_px / p0.x < 0.8, "the ball kept {ball_px} of {} x momentum", p0.x);
    // Both components stay, to the f32 rounding of the force sums (bound as for normal
    // incidence, 1e-5 of |P0|).
    assert!((p1 - p0).length() / p0.length() < 1e-5, "momentum changed from {p0} to {p1}");
}

#[test]
fn a_replica_set_reports_the_means_and_errors_of_the_map_and_the_ricochet() {
    // Three replica summaries, from a committed oblique replica with its figures replaced.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/campaign/oblique/a0/replicas/00/summary.json");
    let template: crater::run::Summary = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let runs: Vec<crater::statistics::ReplicaRun> = [(1.8, 0.2), (2.0, 0.3), (2.2, 0.4)]
        .iter()
        .enumerate()
        .map(|(k, &(length, mass))| {
            let mut s = template.clone();
            s.crater_length_d = Some(length);
            s.crater_width_d = Some(2.0);
            s.ricochet_mass_fraction = Some(mass);
            s.deepest_at_d = Some([0.1 * k as f64, 0.0]);
            crater::statistics::ReplicaRun {
                index: k as u32,
                summary: s,
                samples: Vec::new(),
                outcome: None,
                reused: true,
            }
        })
        .collect();
    let set = crater::statistics::combine(runs, 1, &[]);
    let (s, r) = (&set.summary, set.stats());
    assert!((s.crater_length_d.unwrap() - 2.0).abs() < 1e-12);
    assert!((r.crater_length_d_stderr.unwrap() - 0.2 / 3f64.sqrt()).abs() < 1e-12);
    assert_eq!(r.crater_width_d_stderr, Some(0.0));
    assert!((s.ricochet_mass_fraction.unwrap() - 0.3).abs() < 1e-12);
    assert!((r.ricochet_mass_fraction_stderr.unwrap() - 0.1 / 3f64.sqrt()).abs() < 1e-12);
    assert!((s.deepest_at_d.unwrap()[0] - 0.1).abs() < 1e-12);
    // The table prints them with their errors.
    let table = crater::report::summary_table(s);
    assert!(table.contains("crater length x width") && table.contains("2.000 ± 0.115"), "{table}");
}
