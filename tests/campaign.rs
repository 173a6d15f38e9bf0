//! Physics checks of the campaign at a resolution CI can afford (60-particle balls): the
//! collapse of metals at equal B, E proportional to H, the calibration's search on a real
//! scene, a small sweep whose runs all settle (and resume without re-running), and the CLI's
//! refusals.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{gpu, gpu_lock};
use crater::campaign::{self, sweep, CalibrationSpec, ReferenceCurve, SweepSpec};
use crater::scene::Scene;
use crater::sim::setup;

/// The tiny scene: quick.toml with a 60-particle ball (about 5000 particles in all), and
/// room in time for slow impacts to settle.
const TINY: &[&str] = &["projectile.particles=60", "run.end_us=2000", "run.max_steps=40000"];
/// A kappa at which the tiny copper ball at B = 15 makes a settled crater (h/d about 0.4).
const TINY_KAPPA: f64 = 0.03;

fn quick() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml")
}

fn tiny() -> Vec<String> {
    TINY.iter().map(|s| s.to_string()).collect()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crater-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn two_metals_at_the_same_b_give_the_same_depth() {
    let _g = gpu_lock();
    // Copper at 1046 m/s is B = 15.3; aluminium at the speed giving the same B. With
    // E = kappa H V_p the reduced problem depends only on B, so h/d must agree; a gap of more
    // than 2% would be a units bug. Both runs end at the same reduced time (tau scales as 1/v
    // at equal B), so they also get the same grid and the same number of steps: at this
    // resolution the impact is chaotic, and a different grid alone changes h/d.
    let end_cu_us = 60.0;
    let scene = |metal: &str, v: f64, end_us: f64| {
        let mut set = tiny();
        set.extend(["run.stop=\"end_time\"".to_string(), format!("run.end_us={end_us:?}")]);
        campaign::scene_with(&quick(), &set, metal, Some(v), Some(TINY_KAPPA)).unwrap()
    };
    let cu = scene("copper", 1046.0, end_cu_us);
    let b = crater::units::impact_parameter(cu.projectile.metal.density, 1046.0, cu.target.metal.hardness_pa);
    let v_al = campaign::speed_for_b(&scene("aluminium", 1000.0, 1.0), b);
    let al = scene("aluminium", v_al, end_cu_us * 1046.0 / v_al);
    let run = |s: &Scene| crater::run::run(gpu(), s, &setup::build(s).unwrap(), |_| {}).unwrap().summary;
    let (a, c) = (run(&al), run(&cu));
    eprintln!(
        "B = {b:.3}: aluminium at {v_al:.1} m/s h/d = {:.5} front/d {:.5} ({} steps), copper at 1046 m/s h/d = {:.5} front/d {:.5} ({} steps)",
        a.h_over_d, a.front_over_d, a.steps, c.h_over_d, c.front_over_d, c.steps
    );
    assert!((a.b - c.b).abs() < 1e-9 * b);
    assert_eq!(a.steps, c.steps, "equal reduced times take equal steps");
    assert!(c.front_over_d > 0.1, "the ball should be in the plate, front/d = {}", c.front_over_d);
    let gap = (a.h_over_d - c.h_over_d).abs() / c.h_over_d.max(0.05);
    assert!(gap < 0.02, "h/d differs by {:.2}% between metals at the same B", 100.0 * gap);
    assert!((a.front_over_d - c.front_over_d).abs() < 0.02 * c.front_over_d);
    // Times scale as 1/v: the same reduced time.
    assert!((a.simulated_us * v_al / (c.simulated_us * 1046.0) - 1.0).abs() < 1e-3);
}

#[test]
fn binding_energy_is_proportional_to_hardness_at_fixed_particle_size() {
    // CPU only: the set-up of each metal at the same ball size and particle count.
    let mut e_over_h = Vec::new();
    for metal in ["aluminium", "copper", "steel", "duralumin"] {
        let s = campaign::scene_with(&quick(), &tiny(), metal, Some(1000.0), Some(0.3)).unwrap();
        let st = setup::build(&s).unwrap();
        e_over_h.push((metal, st.units.energy_j / s.target.metal.hardness_pa, st.units.a_m));
    }
    let (_, k0, a0) = e_over_h[0];
    for &(m, k, a) in &e_over_h {
        assert!((k / k0 - 1.0).abs() < 1e-12, "{m}: E/H = {k:e}, aluminium {k0:e}");
        assert_eq!(a, a0, "{m}: the lattice spacing depends only on size and count");
    }
    // E/H = kappa V_p: doubling kappa doubles it; 8x the particles divides it by 8.
    let s2 = campaign::scene_with(&quick(), &tiny(), "copper", Some(1000.0), Some(0.6)).unwrap();
    let e2 = setup::build(&s2).unwrap().units.energy_j / s2.target.metal.hardness_pa;
    assert!((e2 / k0 - 2.0).abs() < 1e-12);
    let s3 = campaign::scene_with(&quick(), &["projectile.particles=480".into()], "copper", Some(1000.0), Some(0.3))
        .unwrap();
    let e3 = setup::build(&s3).unwrap().units.energy_j / s3.target.metal.hardness_pa;
    assert!((e3 / k0 - 0.125).abs() < 1e-12, "E/H ratio {}", e3 / k0);
}

#[test]
fn calibration_on_a_tiny_scene_runs_its_search_and_reports_honestly() {
    let _g = gpu_lock();
    let reference = ReferenceCurve::standin();
    // At 60 particles the copper impact at B = 15 is bistable: either no crater (h/d = 0) or
    // no floor down to the plate's bottom (h/d about 6), nothing in between, so no kappa meets
    // the target (measured: 10 trials between kappa 0.007 and 0.028). Convergence on a smooth
    // response is the unit test `search_converges_on_a_smooth_response`; here the search must
    // run full trials within its budget, keep the best one, and say that it did not converge.
    let mut spec = CalibrationSpec::new("copper", 15.0);
    spec.tolerance = 0.1;
    spec.max_trials = 4;
    spec.kappa_start = Some(0.028);
    let dir = scratch("calibrate");
    let cal = campaign::calibrate(gpu(), &quick(), &tiny(), &reference, &spec, Some(&dir), |i, t| {
        eprintln!("trial {i}: kappa = {:.5} h/d = {:.4} settled {}", t.kappa, t.h_over_d, t.settled)
    })
    .unwrap();
    let target = 0.34 * 15f64.powf(1.0 / 3.0);
    assert!((cal.target_h_over_d / target - 1.0).abs() < 1e-3);
    let err = |h: f64| (h / cal.target_h_over_d - 1.0).abs();
    assert_eq!(cal.converged, err(cal.achieved_h_over_d) <= spec.tolerance, "{cal:?}");
    assert!(cal.converged || !cal.note.is_empty());
    assert_eq!(cal.iterations as usize, cal.trials.len());
    assert!(cal.iterations <= spec.max_trials);
    assert!(cal.trials.iter().all(|t| err(t.h_over_d) >= err(cal.achieved_h_over_d)), "the best trial is kept");
    // The search moved kappa down after the first run made no crater.
    assert!(cal.trials.len() >= 2 && cal.trials[1].kappa < cal.trials[0].kappa);
    assert_eq!(cal.ball_particles_requested, 60);
    // The chosen kappa reproduces its h/d (runs are bitwise repeatable).
    let s = campaign::scene_with(&quick(), &tiny(), "copper", Some(cal.speed_m_s), Some(cal.kappa)).unwrap();
    let again = crater::run::run(gpu(), &s, &setup::build(&s).unwrap(), |_| {}).unwrap().summary;
    assert_eq!(again.h_over_d, cal.achieved_h_over_d);
    // The file round-trips, and each trial left its outputs.
    let file = dir.join("calibration.json");
    cal.write(&file).unwrap();
    assert_eq!(campaign::Calibration::load(&file).unwrap(), cal);
    assert!(dir.join("trial-01/summary.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_default_kappa_is_the_shipped_calibration() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/calibration/quick.json");
    let cal = campaign::Calibration::load(&path).unwrap();
    assert_eq!(cal.kappa, crater::scene::schema::DEFAULT_KAPPA);
    assert!(cal.converged, "{}", cal.note);
    assert_eq!(cal.scene, "quick");
    let quick = Scene::load(&quick(), &[]).unwrap();
    assert_eq!(
        cal.ball_particles_requested, quick.projectile.particles,
        "the default belongs to the quick scene's resolution"
    );
    assert!(cal.reference.contains("stand-in"));
}

#[test]
fn every_run_of_a_small_sweep_settles_and_a_rerun_reuses_them() {
    let _g = gpu_lock();
    let out = scratch("sweep");
    let spec = SweepSpec {
        metals: vec!["aluminium".into(), "copper".into()],
        target_metal: None,
        speeds: vec![1250.0, 2000.0],
        kappa: Some(TINY_KAPPA),
        out: out.clone(),
        checkpoint_every_us: None,
    };
    let rows = campaign::run_sweep(gpu(), &quick(), &tiny(), &spec, |_, _, _, _| {}).unwrap();
    assert_eq!(rows.len(), 4);
    for r in &rows {
        let s = &r.summary;
        eprintln!(
            "{} {} m/s: B = {:.2} h/d = {:.4} settled {} ({} steps)",
            r.metal, r.speed_m_s, r.b, s.h_over_d, s.settled, s.steps
        );
        assert!(s.settled, "{} at {} m/s did not settle", r.metal, r.speed_m_s);
        assert!(s.h_over_d > 0.0 && s.h_over_d.is_finite());
        assert_eq!(s.kappa, Some(TINY_KAPPA));
        assert!(!r.reused);
        assert!(r.depth.len() > 3);
    }
    // Faster is deeper, for each metal.
    assert!(rows[1].summary.h_over_d > rows[0].summary.h_over_d);
    assert!(rows[3].summary.h_over_d > rows[2].summary.h_over_d);
    // Resume: nothing is run again, and the rows are the same.
    let again = campaign::run_sweep(gpu(), &quick(), &tiny(), &spec, |_, _, _, _| {}).unwrap();
    assert!(again.iter().all(|r| r.reused));
    for (a, b) in rows.iter().zip(&again) {
        assert_eq!(a.summary.h_over_d, b.summary.h_over_d);
        assert_eq!(a.depth.len(), b.depth.len());
    }
    // A changed input runs again.
    let mut other = spec.clone();
    other.kappa = Some(TINY_KAPPA * 1.01);
    other.metals.truncate(1);
    other.speeds.truncate(1);
    let changed = campaign::run_sweep(gpu(), &quick(), &tiny(), &other, |_, _, _, _| {}).unwrap();
    assert!(!changed[0].reused);
    // Table, analysis and figures.
    let reference = ReferenceCurve::standin();
    let a = sweep::analyse(&rows, &reference, 1500.0);
    let csv = sweep::csv(&rows);
    assert_eq!(csv.lines().count(), 5);
    assert!(csv.starts_with("metal,speed_m_s,B,ball_particles"));
    let md = sweep::markdown(&rows, &a, &reference, 1.0);
    assert!(md.contains("stand-in"));
    let figs = campaign::figures::write_all(&out, &rows, &reference, &a, 1500.0).unwrap();
    assert!(figs.len() >= 2);
    for f in figs {
        assert!(std::fs::metadata(&f).unwrap().len() > 1000, "{} is empty", f.display());
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn fitted_energy_follows_hardness_when_the_model_matches_the_reference() {
    // Synthetic rows whose h/d is exactly the reference at B: every metal's fitted kappa is
    // the kappa used, so E is proportional to H with R² = 1.
    let reference = ReferenceCurve::standin();
    let mut rows = Vec::new();
    for metal in ["aluminium", "copper", "steel"] {
        for v in [700.0, 1000.0, 1500.0, 2000.0, 2400.0] {
            let s = campaign::scene_with(&quick(), &tiny(), metal, Some(v), Some(0.25)).unwrap();
            let st = setup::build(&s).unwrap();
            let b = crater::units::impact_parameter(s.projectile.metal.density, v, s.target.metal.hardness_pa);
            let json = format!(
                r#"{{"scene":"t","metal":"{metal}","speed_m_s":{v},"b":{b},"ball_particles_requested":60,"ball_particles":60,"plate_particles":1,
                "ball_diameter_mm":9.4,"a_mm":1,"energy_j":{e},"mass_kg":1,"tau_us":1,"kappa":0.25,"cutoff_a":2.1,"potential":"truncated",
                "time_step":"x","steps":1,"simulated_us":1,"stop_reason":"Settled","settled":true,"depth_mm":1,"h_over_d":{h},"front_mm":1,
                "front_over_d":1,"escaped":0,"wall_s":1,"particle_steps_per_s":1,"adapter":"x","gpu_bytes":1,"warnings":[]}}"#,
                e = st.units.energy_j,
                h = reference.h_over_d(b).unwrap_or(0.0),
            );
            rows.push(sweep::SweepRow {
                metal: metal.into(),
                speed_m_s: v,
                b,
                hardness_pa: s.target.metal.hardness_pa,
                density: s.projectile.metal.density,
                thickness_mm: s.target.thickness_mm,
                summary: serde_json::from_str(&json).unwrap(),
                depth: vec![],
                depth_std: vec![],
                reused: false,
            });
        }
    }
    let a = sweep::analyse(&rows, &reference, 1500.0);
    assert_eq!(a.fitted.len(), 3, "{:?}", a.fitted);
    for (m, _, _, k) in &a.fitted {
        assert!((k / 0.25 - 1.0).abs() < 1e-3, "{m}: fitted kappa {k}");
    }
    let (intercept, slope, r2) = a.fit.unwrap();
    assert!(r2 > 0.999999, "R² = {r2}");
    assert!(intercept.abs() < 1e-3 * slope * 1e9, "intercept {intercept:e}");
    let (gap, ..) = a.collapse_gap.unwrap();
    assert!(gap < 1e-3, "collapse gap {gap}");
    assert!(a.max_deviation.unwrap().0.abs() < 1e-9);
}

fn crater_cli(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_crater")).args(args).current_dir(env!("CARGO_MANIFEST_DIR")).output().unwrap()
}

#[test]
fn bad_campaign_input_exits_2_with_a_clear_message() {
    let dir = scratch("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("curve.csv");
    std::fs::write(&bad, "# B,h_over_d\n1,0.5\n2,0.7\n3,0.6\n").unwrap();
    let out = crater_cli(&["calibrate", "scenes/quick.toml", "--reference", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("curve.csv:4:1") && err.contains("monotonic"), "{err}");
    let out = crater_cli(&["sweep", "scenes/quick.toml", "--speeds", "500:abc:250"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--speeds"));
    let out =
        crater_cli(&["sweep", "scenes/quick.toml", "--metals", "copper,unobtainium", "--out", dir.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("unobtainium"), "{err}");
    let notcal = dir.join("cal.json");
    std::fs::write(&notcal, "{}").unwrap();
    let out = crater_cli(&["run", "scenes/quick.toml", "--calibration", notcal.to_str().unwrap(), "--dry-run"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a calibration file"));
    assert!(!dir.join("runs").exists(), "a refused sweep must not start runs");
    let _ = std::fs::remove_dir_all(&dir);
}
