//! Replicas: impact points drawn within one lattice cell from the seed, deterministic sets,
//! their statistics and band, reuse of finished replicas, and the CLI's files.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{gpu, gpu_lock};
use crater::replicas::{self, Moments};
use crater::scene::Scene;
use crater::sim::{lattice, setup};

fn quick() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml")
}

/// The quick scene with a 60-particle ball, run for 40 µs (through contact and the early
/// crater): a few seconds per replica.
fn tiny(extra: &[&str]) -> Scene {
    let mut set: Vec<String> =
        ["projectile.particles=60", "run.stop=\"end_time\"", "run.end_us=40"].iter().map(|s| s.to_string()).collect();
    set.extend(extra.iter().map(|s| s.to_string()));
    Scene::load(&quick(), &set).unwrap_or_else(|e| panic!("{e}"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crater-replicas-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn impact_points_lie_within_one_cell_and_follow_the_seed() {
    let one = tiny(&[]);
    assert_eq!(setup::impact_offset(&one, 0), [0.0, 0.0], "a single unseeded run is not perturbed");
    let edge = lattice::cube_edge(one.model.gamma);
    let set = tiny(&["run.replicas=16", "run.seed=7"]);
    let offsets: Vec<[f64; 2]> = (0..16).map(|k| setup::impact_offset(&set, k)).collect();
    for o in &offsets {
        assert!(o.iter().all(|&x| (0.0..edge).contains(&x)), "{o:?} outside [0, {edge})");
    }
    for i in 0..16 {
        for j in 0..i {
            assert_ne!(offsets[i], offsets[j], "replicas {i} and {j} share an impact point");
        }
    }
    // The same seed gives the same points; another seed other points.
    assert_eq!(offsets[3], setup::impact_offset(&tiny(&["run.replicas=16", "run.seed=7"]), 3));
    assert_ne!(offsets[3], setup::impact_offset(&tiny(&["run.replicas=16", "run.seed=8"]), 3));
    // Spread over the cell: the mean of 16 uniform draws is near the cell's centre.
    let mean = offsets.iter().map(|o| o[0] + o[1]).sum::<f64>() / 32.0;
    assert!((mean - 0.5 * edge).abs() < 0.25 * edge, "mean offset {mean} for a cell of {edge}");
    // The plate keeps its size: the shifted lattice fills the same box.
    let a = setup::build_replica(&set, 0).unwrap();
    let b = setup::build_replica(&set, 1).unwrap();
    let ratio = a.info.plate_particles as f64 / b.info.plate_particles as f64;
    assert!(
        (ratio - 1.0).abs() < 0.02,
        "plates of {} and {} particles",
        a.info.plate_particles,
        b.info.plate_particles
    );
    assert!((a.info.plate_half_width - b.info.plate_half_width).abs() < 1e-9 + edge);
}

#[test]
fn a_run_is_found_whatever_its_set_size_or_replaced_overrides_and_no_other() {
    let inputs = |n: u32| {
        format!("# the inputs\nreplicas = 2\n\n# overrides\nprojectile.particles=100\nrun.replicas={n}\nmetal=copper speed=1036.5 kappa=None\n")
    };
    let key = |k: u32, n: u32, o: f64| replicas::replica_key(&inputs(n), k, n, [o, 0.25]);
    assert!(replicas::same_run(&key(2, 4, 0.5), &key(2, 4, 0.5)));
    assert!(replicas::same_run(&key(2, 4, 0.5), &key(2, 8, 0.5)), "the set's size is looked through");
    assert!(!replicas::same_run(&key(2, 4, 0.5), &key(3, 8, 0.5)), "another index");
    assert!(!replicas::same_run(&key(2, 4, 0.5), &key(2, 8, 0.6)), "another impact point");
    // Any other difference in the inputs is one.
    let other = replicas::replica_key(&inputs(8).replace("particles=100", "particles=300"), 2, 8, [0.5, 0.25]);
    assert!(!replicas::same_run(&key(2, 4, 0.5), &other));
    // The size is looked through only as the override that states it: the scene text's own
    // `replicas = 2`, or an override naming another count than the trailer, is inputs.
    let in_text = |n: u32| {
        replicas::replica_key(&inputs(n).replace("replicas = 2", &format!("replicas = {n}")), 0, n, [0.5, 0.25])
    };
    assert!(!replicas::same_run(&in_text(4), &in_text(8)));
    let mismatched = replicas::replica_key(&inputs(4), 0, 8, [0.5, 0.25]);
    assert!(!replicas::same_run(&replicas::replica_key(&inputs(4), 0, 4, [0.5, 0.25]), &mismatched));
    // A single run's key (the point's inputs alone) is never taken for a replica's.
    assert!(!replicas::same_run(&inputs(4), &inputs(8)));
    assert!(!replicas::same_run(&inputs(4), &key(0, 4, 0.5)));
    // An override that a later one of the same key replaces changes nothing: the ladder's check
    // of a rung on its own plate appends the bigger plate to the rung's.
    let plate = |ov: &str| {
        let text = format!("# the inputs\n\n# overrides\nprojectile.particles=300\nrun.replicas=4\n{ov}metal=copper speed=1692.5 kappa=None\n");
        replicas::replica_key(&text, 1, 4, [0.5, 0.25])
    };
    let rung = plate("target.width_diameters=9.0\ntarget.thickness_diameters=5.625\n");
    let check = plate("target.width_diameters=6.0\ntarget.thickness_diameters=3.75\ntarget.width_diameters=9.0\ntarget.thickness_diameters=5.625\n");
    assert!(replicas::same_run(&check, &rung) && replicas::same_run(&rung, &check));
    // ... but the last value is what counts, and the order matters where a table is set around
    // one of its keys.
    let other = plate("target.width_diameters=9.0\ntarget.thickness_diameters=5.625\ntarget.width_diameters=6.0\n");
    assert!(!replicas::same_run(&other, &rung));
    let tabled = plate("target.width_diameters=6.0\ntarget={ width_diameters = 6.0 }\ntarget.width_diameters=9.0\ntarget.thickness_diameters=5.625\n");
    assert!(!replicas::same_run(&tabled, &rung));
    // The same holds for a single run's key.
    let single = |ov: &str| format!("# the inputs\n\n# overrides\n{ov}metal=copper speed=1692.5 kappa=None\n");
    assert!(replicas::same_run(&single("a.b=1\na.b=2\n"), &single("a.b=2\n")));
    assert!(!replicas::same_run(&single("a.b=1\na.b=2\n"), &single("a.b=1\n")));
}

#[test]
fn moments_are_the_textbook_ones() {
    let m = Moments::of(&[1.0, 2.0, 3.0, 4.0]);
    assert!((m.mean - 2.5).abs() < 1e-12);
    assert!((m.std - (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
    assert!((m.stderr - m.std / 2.0).abs() < 1e-12);
    assert_eq!((m.min, m.max), (1.0, 4.0));
    let one = Moments::of(&[0.7]);
    assert_eq!((one.mean, one.std, one.stderr), (0.7, 0.0, 0.0));
}

#[test]
fn a_replica_set_is_deterministic_and_its_statistics_add_up() {
    let _g = gpu_lock();
    let scene = tiny(&["run.replicas=3", "run.seed=11"]);
    let dir = scratch("set");
    let set = replicas::run_replicas(gpu(), &scene, Some(&dir), "inputs\n", |_| {}).unwrap();
    let st = set.stats();
    assert_eq!(st.replicas, 3);
    assert_eq!(st.replica_h_over_d.len(), 3);
    let mean = st.replica_h_over_d.iter().sum::<f64>() / 3.0;
    assert!((st.h_over_d_mean - mean).abs() < 1e-12 && (set.summary.h_over_d - mean).abs() < 1e-12);
    let m = Moments::of(&st.replica_h_over_d);
    assert!((st.h_over_d_stderr.unwrap() - m.stderr).abs() < 1e-12);
    let fm = Moments::of(&st.replica_front_over_d);
    assert!((st.front_over_d_mean - fm.mean).abs() < 1e-12);
    eprintln!("tiny replicas: h/d {:?}, front/d {:?}", st.replica_h_over_d, st.replica_front_over_d);
    // The impact points differ, so the replicas are not copies of each other.
    assert!(st.replica_front_over_d.windows(2).any(|w| w[0] != w[1]), "three replicas gave one front");
    // The band: at each time the mean lies within min..max, and at the end it is the mean of
    // the replicas' final values (each holds its last sample).
    for b in &set.band {
        assert!(b.h_over_d.min - 1e-12 <= b.h_over_d.mean && b.h_over_d.mean <= b.h_over_d.max + 1e-12);
    }
    let last = set.band.last().unwrap();
    assert!((last.h_over_d.mean - mean).abs() < 1e-9, "band ends at {} against {mean}", last.h_over_d.mean);
    // Each replica wrote its folder as it finished; a second call reuses them all and gives
    // the same statistics.
    for k in 0..3 {
        assert!(replicas::replica_dir(&dir, k).join("summary.json").is_file());
    }
    let again = replicas::run_replicas(gpu(), &scene, Some(&dir), "inputs\n", |_| {}).unwrap();
    assert!(again.runs.iter().all(|r| r.reused));
    assert_eq!(again.stats().replica_h_over_d, st.replica_h_over_d);
    // The set grown to 4 replicas: the first 3 are reused, the fourth runs.
    let grown =
        replicas::run_replicas(gpu(), &tiny(&["run.replicas=4", "run.seed=11"]), Some(&dir), "inputs\n", |_| {})
            .unwrap();
    assert_eq!(grown.runs.iter().map(|r| r.reused).collect::<Vec<_>>(), [true, true, true, false]);
    assert_eq!(grown.stats().replica_h_over_d[..3], st.replica_h_over_d[..]);
    // Other inputs: nothing is reused, and running them again gives bitwise the same values.
    let fresh = replicas::run_replicas(gpu(), &scene, Some(&dir), "other inputs\n", |_| {}).unwrap();
    assert!(fresh.runs.iter().all(|r| !r.reused));
    assert_eq!(fresh.stats().replica_h_over_d, st.replica_h_over_d, "replicas are deterministic given the seed");
    assert_eq!(fresh.stats().replica_front_over_d, st.replica_front_over_d);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn crater_run_with_replicas_writes_the_set_and_each_replica() {
    let _g = gpu_lock();
    let dir = scratch("cli");
    let out = Command::new(env!("CARGO_BIN_EXE_crater"))
        .args(["run", quick().to_str().unwrap(), "-q", "--out", dir.to_str().unwrap()])
        .args(["--set", "projectile.particles=60", "--set", "run.stop=\"end_time\"", "--set", "run.end_us=30"])
        .args(["--set", "run.replicas=2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("mean ± standard error over 2 replicas"), "{stdout}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "replicas",
        "h_over_d_mean",
        "h_over_d_std",
        "h_over_d_stderr",
        "replica_h_over_d",
        "front_over_d_mean",
        "front_over_d_stderr",
        "replica_front_over_d",
    ] {
        assert!(summary.get(key).is_some(), "summary.json lacks {key}");
    }
    assert_eq!(summary["replicas"], 2);
    let band = std::fs::read_to_string(dir.join("depth_band.csv")).unwrap();
    assert!(band.starts_with("time_us,running,h_over_d_mean,h_over_d_std,h_over_d_stderr"));
    let mean = std::fs::read_to_string(dir.join("depth.csv")).unwrap();
    assert!(mean.starts_with("time_us,depth_mm,h_over_d"), "the mean curve keeps depth.csv's columns");
    let particles = summary["ball_particles"].as_f64().unwrap() + summary["plate_particles"].as_f64().unwrap();
    let (mut particle_steps, mut wall) = (0.0, 0.0);
    for k in 0..2 {
        let r = replicas::replica_dir(&dir, k);
        assert!(r.join("summary.json").is_file() && r.join("depth.csv").is_file(), "{}", r.display());
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(r.join("summary.json")).unwrap()).unwrap();
        particle_steps += s["steps"].as_f64().unwrap() * particles;
        wall += s["wall_s"].as_f64().unwrap();
    }
    // The set's rate: every replica's particle-steps over the set's wall time (the replicas
    // run one after another), not one replica's particle-steps over it.
    let rate = summary["particle_steps_per_s"].as_f64().unwrap();
    assert!(
        (rate / (particle_steps / wall) - 1.0).abs() < 1e-9,
        "set rate {rate}, replicas' {}",
        particle_steps / wall
    );
    assert_eq!(summary["steps"].as_f64().unwrap() * particles, particle_steps);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_output_folder_that_cannot_be_written_is_refused_before_the_run() {
    let out = Command::new(env!("CARGO_BIN_EXE_crater"))
        .args(["run", quick().to_str().unwrap(), "-q", "--out", "/proc/crater-cannot-write"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("cannot write /proc/crater-cannot-write"), "{stderr}");
    assert!(!stderr.contains("adapter:"), "the run started before the folder was checked: {stderr}");
}
