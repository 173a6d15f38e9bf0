//! crater against LAMMPS itself: a small scene exported with `crater export lammps`, run by the
//! LAMMPS binary of the PyPI wheel, read back with `crater analyze`, against `crater run` of
//! the same scene. Both sides use one definition of depth (crater's probe: on the GPU for the
//! run, on the CPU for the dump) and the same fixed step, so the samples fall at the same
//! times. Asserted: the projectile front agrees within 2% of d at every sample of the first
//! transit (contact until the ball has gone one diameter further). The dump is then replayed
//! with `crater render --replay`. A second case does the same with two metals (steel into
//! aluminium: per-type masses and `pair_coeff`), and `crater analyze` refuses its dump with a
//! scene of one metal.
//!
//! LAMMPS comes from `CRATER_LAMMPS_VENV` (a venv with `lammps[mpi]==2025.7.22.4.0`), else from
//! `target/lammps-venv`, which the test creates with `python3 -m venv` and pip if it is missing.
//! Without LAMMPS the test fails; it never skips.

use std::path::{Path, PathBuf};
use std::process::Command;

const WHEEL: &str = "lammps[mpi]==2025.7.22.4.0";

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// ASE, for the test that reads crater's dumps as most atomistic Python code does; installed
/// into the same venv.
const ASE: &str = "ase==3.30.0";

/// One test at a time creates or extends the venv.
static VENV: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The venv's `lmp` binary (installing the wheel when the venv lacks it).
fn lammps() -> (PathBuf, PathBuf) {
    let _one = VENV.lock().unwrap_or_else(|e| e.into_inner());
    let venv =
        std::env::var_os("CRATER_LAMMPS_VENV").map(PathBuf::from).unwrap_or_else(|| root().join("target/lammps-venv"));
    let find = |venv: &Path| -> Option<PathBuf> {
        let lib = venv.join("lib");
        std::fs::read_dir(&lib)
            .ok()?
            .filter_map(|e| e.ok())
            .map(|e| e.path().join("site-packages/lammps/lmp"))
            .find(|p| p.is_file())
    };
    if find(&venv).is_none() {
        eprintln!("installing {WHEEL} into {}", venv.display());
        let ok = Command::new("python3").args(["-m", "venv"]).arg(&venv).status().is_ok_and(|s| s.success());
        assert!(
            ok,
            "`python3 -m venv {}` failed: LAMMPS cannot be installed (Debian: apt-get install python3-venv)",
            venv.display()
        );
        let ok =
            Command::new(venv.join("bin/pip")).args(["install", "--quiet", WHEEL]).status().is_ok_and(|s| s.success());
        assert!(ok, "`pip install {WHEEL}` into {} failed: LAMMPS cannot be installed", venv.display());
    }
    let lmp =
        find(&venv).unwrap_or_else(|| panic!("no lammps/lmp under {}/lib after installing {WHEEL}", venv.display()));
    (lmp, venv.join("lib"))
}

/// The venv's python, with ASE (installed when the venv lacks it).
fn ase_python() -> PathBuf {
    let (_, lib) = lammps();
    let _one = VENV.lock().unwrap_or_else(|e| e.into_inner());
    let venv = lib.parent().unwrap().to_path_buf();
    let py = venv.join("bin/python");
    let has = || Command::new(&py).args(["-c", "import ase"]).status().is_ok_and(|s| s.success());
    if !has() {
        eprintln!("installing {ASE} into {}", venv.display());
        let ok =
            Command::new(venv.join("bin/pip")).args(["install", "--quiet", ASE]).status().is_ok_and(|s| s.success());
        assert!(ok && has(), "`pip install {ASE}` into {} failed", venv.display());
    }
    py
}

fn crater(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_crater")).args(args).current_dir(root()).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "crater {args:?} failed:\n{text}");
    text
}

/// (steps, time µs, front/d, h/d) per row of a depth.csv.
fn depth_rows(path: &Path) -> Vec<(u64, f64, f64, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col =
        |n: &str| head.iter().position(|h| *h == n).unwrap_or_else(|| panic!("{n} missing in {}", path.display()));
    let (cs, ct, cf, ch) = (col("steps"), col("time_us"), col("front_over_d"), col("h_over_d"));
    lines
        .map(|l| {
            let w: Vec<&str> = l.split(',').collect();
            (w[cs].parse().unwrap(), w[ct].parse().unwrap(), w[cf].parse().unwrap(), w[ch].parse().unwrap())
        })
        .collect()
}

/// Runs the exported deck in `dir` with LAMMPS (`lmp`, its libraries in `lib`); its wall
/// time, s. Fails the test, with LAMMPS's output, if LAMMPS fails.
fn run_deck(lmp: &Path, lib: &Path, dir: &Path) -> f64 {
    let t = std::time::Instant::now();
    let out = Command::new(lmp)
        .args(["-in", "in.crater.lmp", "-log", "log.lammps"])
        .env("LD_LIBRARY_PATH", lib)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "LAMMPS failed in {}:\n{}\n{}",
        dir.display(),
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    t.elapsed().as_secs_f64()
}

/// Exports `tests/scenes/good/minimal.toml` with `extra` overrides (on top of a small fixed-step
/// set-up: about 5000 particles, 0.005 T0, 40 µs), runs the deck with LAMMPS, analyzes its dump
/// and runs crater on the same scene; asserts that the fronts agree within 0.02 d over the
/// first transit. Returns the scratch folder (deck/, analysed/, crater/) and the overrides.
fn exported_run_agrees(name: &str, extra: &[&str]) -> (PathBuf, Vec<String>) {
    let (lmp, lib) = lammps();
    let tmp = std::env::temp_dir().join(format!("crater-lammps-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (deck, analysed, ours) = (tmp.join("deck"), tmp.join("analysed"), tmp.join("crater"));
    // About 5000 particles, a fixed step of 0.005 T0, 40 µs (through contact and one transit).
    let set_owned: Vec<String> = [
        "projectile.particles=60",
        "integrator.kind=fixed",
        "integrator.step_fraction=0.005",
        "run.stop=end_time",
        "run.end_us=40",
        "measure.sample_every=10",
        "effects=[\"absorbing_boundary\"]",
    ]
    .iter()
    .chain(extra)
    .flat_map(|s| ["--set".to_string(), s.to_string()])
    .collect();
    let set_ref: Vec<&str> = set_owned.iter().map(String::as_str).collect();
    let set = &set_ref[..];
    let mut args = vec!["export", "lammps", "tests/scenes/good/minimal.toml", deck.to_str().unwrap()];
    args.extend_from_slice(set);
    crater(&args);
    let lammps_s = run_deck(&lmp, &lib, &deck);

    let dump = deck.join("dump.lammpstrj");
    let mut args = vec![
        "analyze",
        dump.to_str().unwrap(),
        "--scene",
        "tests/scenes/good/minimal.toml",
        "--out",
        analysed.to_str().unwrap(),
    ];
    args.extend_from_slice(set);
    crater(&args);
    let t = std::time::Instant::now();
    let mut args = vec!["run", "tests/scenes/good/minimal.toml", "-q", "--out", ours.to_str().unwrap()];
    args.extend_from_slice(set);
    crater(&args);
    let crater_s = t.elapsed().as_secs_f64();

    let l = depth_rows(&analysed.join("depth.csv"));
    let c = depth_rows(&ours.join("depth.csv"));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ours.join("summary.json")).unwrap()).unwrap();
    let speed_mm_us = summary["speed_m_s"].as_f64().unwrap() * 1e-3;
    let d_mm = summary["ball_diameter_mm"].as_f64().unwrap();
    // Contact: the first crater sample with the front below the surface.
    let contact = c.iter().find(|r| r.2 > 0.0).expect("contact within the run").1;
    let transit_end = contact + d_mm / speed_mm_us;
    eprintln!("{name}: LAMMPS {lammps_s:.1} s, crater {crater_s:.1} s; contact {contact:.2} µs, first transit until {transit_end:.2} µs");
    eprintln!("| step | t, µs | front/d LAMMPS | front/d crater | h/d LAMMPS | h/d crater |");
    let mut compared = 0;
    let mut worst: f64 = 0.0;
    for (a, b) in l.iter().zip(&c) {
        assert_eq!(a.0, b.0, "the samples are at other steps: {a:?} against {b:?}");
        assert!((a.1 - b.1).abs() < 1e-3 * b.1.max(1.0), "the same step at other times: {a:?} against {b:?}");
        eprintln!("| {} | {:.2} | {:.4} | {:.4} | {:.4} | {:.4} |", a.0, a.1, a.2, b.2, a.3, b.3);
        if b.1 <= transit_end {
            worst = worst.max((a.2 - b.2).abs());
            compared += 1;
        }
    }
    assert!(compared >= 10, "only {compared} samples in the first transit");
    assert!(worst <= 0.02, "the projectile fronts differ by {worst:.4} d (allowed 0.02 d)");

    let owned = set.iter().map(|s| s.to_string()).collect();
    (tmp, owned)
}

#[test]
fn an_exported_scene_run_by_lammps_gives_crater_s_front_depth() {
    let (tmp, set) = exported_run_agrees("one", &[]);
    let set: Vec<&str> = set.iter().map(String::as_str).collect();
    let dump = tmp.join("deck/dump.lammpstrj");
    // The LAMMPS run replayed: `render --replay` draws its frames (the depth from the analysis
    // of them), and its last frame shows the plate (blue) with the ball (orange) in it.
    let replayed = tmp.join("replayed");
    let mut args = vec!["render", "--replay", dump.to_str().unwrap(), "--scene", "tests/scenes/good/minimal.toml"];
    args.extend(["--final", "--size", "160x120", "-q", "--out", replayed.to_str().unwrap()]);
    args.extend_from_slice(&set);
    let text = crater(&args);
    assert!(text.contains("depth from the analysis of the frames"), "{text}");
    let (rgba, _) = crater::render::output::decode_png(&replayed.join("frame_00000.png")).unwrap();
    let share = |f: &dyn Fn(&[u8]) -> bool| rgba.chunks(4).filter(|p| f(p)).count() as f64 / (rgba.len() / 4) as f64;
    let plate = share(&|p| p[2] as i32 > p[0] as i32 + 25);
    let ball = share(&|p| p[0] as i32 > p[1] as i32 + 30 && p[1] as i32 > p[2] as i32 + 30);
    eprintln!("the replayed LAMMPS run's last frame: plate {plate:.3}, ball {ball:.4} of the pixels");
    assert!(plate > 0.05 && ball > 0.002, "plate {plate}, ball {ball}");
    let _ = std::fs::remove_dir_all(&tmp);
}

#[test]
fn a_two_metal_deck_run_by_lammps_agrees_and_analyze_checks_its_materials() {
    // Steel into aluminium: the ball's type has mass 7850/2700 and bond energy 167/26, its
    // bonds with the plate the geometric mean of the two.
    let extra = ["projectile.metal=steel", "target.metal=aluminium", "projectile.speed_m_s=1000"];
    let (tmp, set) = exported_run_agrees("two", &extra);
    let deck = tmp.join("deck");
    let m = crater::interop::lammps::read_deck_materials(&deck, 2).unwrap().expect("the deck's materials");
    let (mass, energy) = (7850.0 / 2700.0, 167.0 / 26.0);
    assert_eq!(m.mass, [1.0, mass], "{m:?}");
    assert_eq!(m.energy, [Some(1.0), Some(f64::sqrt(energy)), Some(energy)], "{m:?}");
    // The same dump analyzed with the scene of one metal (steel into steel) is refused.
    let mut set: Vec<&str> = set.iter().map(String::as_str).collect();
    set.extend(["--set", "target.metal=steel"]);
    let dump = deck.join("dump.lammpstrj");
    let mut args = vec!["analyze", dump.to_str().unwrap(), "--scene", "tests/scenes/good/minimal.toml"];
    let wrong = tmp.join("wrong");
    args.extend(["--out", wrong.to_str().unwrap()]);
    args.extend_from_slice(&set);
    let out = Command::new(env!("CARGO_BIN_EXE_crater")).args(&args).current_dir(root()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("data.lmp") && err.contains("the ball's mass") && err.contains("another material"), "{err}");
    assert!(!wrong.exists(), "a refused analysis wrote {}", wrong.display());
    let _ = std::fs::remove_dir_all(&tmp);
}

/// A summary.json's value of `key` (a number).
fn summary_number(dir: &Path, key: &str) -> f64 {
    let path = dir.join("summary.json");
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    s[key].as_f64().unwrap_or_else(|| panic!("no {key} in {}", path.display()))
}

#[test]
fn an_oblique_deck_run_by_lammps_gives_crater_s_ricochet() {
    // 60° at 87 ball particles, 4 replicas to 200 µs: most of the ball leaves upwards. crater's
    // ricochet against the one `analyze` reads from the exported decks' dumps (velocities in
    // them; atoms LAMMPS drops counted as escaped). Measured when the test was written: mass
    // 0.736 ± 0.008 against 0.739 ± 0.024, momentum 0.449 ± 0.008 against 0.448 ± 0.014.
    let (lmp, lib) = lammps();
    let tmp = std::env::temp_dir().join(format!("crater-lammps-oblique-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let (deck, analysed, ours) = (tmp.join("deck"), tmp.join("analysed"), tmp.join("crater"));
    let set: Vec<&str> = [
        "projectile.particles=100",
        "projectile.angle_deg=60",
        "run.stop=end_time",
        "run.end_us=200",
        "run.replicas=4",
    ]
    .iter()
    .flat_map(|s| ["--set", s])
    .collect();
    let scene = "scenes/quick.toml";
    let with = |head: &[&str]| -> Vec<String> { head.iter().chain(&set).map(|s| s.to_string()).collect() };
    let args = with(&["export", "lammps", scene, deck.to_str().unwrap()]);
    crater(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let mut dumps = Vec::new();
    for k in 0..4 {
        let dir = deck.join(format!("replicas/{k:02}"));
        let text = std::fs::read_to_string(dir.join("in.crater.lmp")).unwrap();
        assert!(text.contains(" x y z vx vy vz "), "the deck dumps velocities at an angle");
        run_deck(&lmp, &lib, &dir);
        dumps.push(dir.join("dump.lammpstrj").to_str().unwrap().to_string());
    }
    let mut args = vec!["analyze".to_string()];
    args.extend(dumps);
    args.extend(with(&["--scene", scene, "--out", analysed.to_str().unwrap()]));
    crater(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let args = with(&["run", scene, "-q", "--out", ours.to_str().unwrap()]);
    crater(&args.iter().map(String::as_str).collect::<Vec<_>>());
    for key in ["ricochet_mass_fraction", "ricochet_momentum_fraction"] {
        let (l, c) = (summary_number(&analysed, key), summary_number(&ours, key));
        let se_key = format!("{key}_stderr");
        let se = summary_number(&analysed, &se_key).hypot(summary_number(&ours, &se_key));
        eprintln!("{key}: LAMMPS {l:.3}, crater {c:.3}, combined standard error {se:.3}");
        assert!(l > 0.1 && c > 0.1, "a 60° impact at 87 particles ricochets: {l}, {c}");
        assert!((l - c).abs() <= 3.0 * se, "{key}: LAMMPS {l:.3} against crater {c:.3}, beyond 3 SE ({se:.3})");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}

/// What ASE reads from a dump (`ase.io.read`, the last frame): atom count, chemical symbols,
/// the `body` column's counts (extended XYZ) and the first atom's position.
fn ase_read(py: &Path, file: &Path, format: &str) -> serde_json::Value {
    let script = r#"
import collections, json, sys
import ase.io
a = ase.io.read(sys.argv[1], format=sys.argv[2])
body = a.arrays.get("body")
print(json.dumps({
    "n": len(a),
    "symbols": sorted(set(a.get_chemical_symbols())),
    "counts": dict(collections.Counter(a.get_chemical_symbols())),
    "body": dict(collections.Counter(body.tolist())) if body is not None else None,
    "first": a.positions[0].tolist(),
}))
"#;
    let out = Command::new(py).args(["-c", script]).arg(file).arg(format).output().unwrap();
    assert!(out.status.success(), "ASE cannot read {}:\n{}", file.display(), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn ase_reads_crater_s_dumps_with_chemical_symbols() {
    let py = ase_python();
    let tmp = std::env::temp_dir().join(format!("crater-ase-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    // Steel (an iron alloy: Fe), in both dump formats.
    let tiny = [
        "--set",
        "projectile.metal=\"steel\"",
        "--set",
        "projectile.particles=40",
        "--set",
        "target.width_diameters=3",
        "--set",
        "run.stop=\"end_time\"",
        "--set",
        "run.end_us=2",
        "--dump-every-us",
        "1",
    ];
    // And a steel ball into an aluminium plate: each body its metal's symbol.
    let cases = [("xyz", "mm", "Fe"), ("lammps", "a", "Fe"), ("xyz", "mm", "Al"), ("lammps", "a", "Al")];
    for (format, units, plate_symbol) in cases {
        let out = tmp.join(format!("{format}-{plate_symbol}"));
        let mut args = vec!["run", "scenes/quick.toml", "-q", "--out", out.to_str().unwrap()];
        args.extend_from_slice(&tiny);
        if plate_symbol == "Al" {
            args.extend_from_slice(&["--set", "target.metal=\"aluminium\""]);
        }
        args.extend_from_slice(&["--dump-format", format, "--dump-units", units]);
        crater(&args);
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let (ball, plate) = (summary["ball_particles"].as_u64().unwrap(), summary["plate_particles"].as_u64().unwrap());
        let mut files: Vec<PathBuf> =
            std::fs::read_dir(out.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        let last = files.last().unwrap();
        let ase_format = if format == "xyz" { "extxyz" } else { "lammps-dump-text" };
        let got = ase_read(&py, last, ase_format);
        eprintln!("{format}: ASE read {got}");
        assert_eq!(got["n"].as_u64(), Some(ball + plate), "{got}");
        if plate_symbol == "Fe" {
            assert_eq!(got["symbols"], serde_json::json!(["Fe"]), "{got}");
        } else {
            assert_eq!(got["counts"], serde_json::json!({"Fe": ball, "Al": plate}), "{got}");
        }
        if format == "xyz" {
            assert_eq!(got["body"], serde_json::json!({"ball": ball, "plate": plate}), "{got}");
            // The first atom line's position, as crater wrote it (in mm).
            let text = std::fs::read_to_string(last).unwrap();
            let line: Vec<f64> =
                text.lines().nth(2).unwrap().split_whitespace().skip(1).take(3).map(|w| w.parse().unwrap()).collect();
            let first: Vec<f64> = got["first"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            assert_eq!(first, line, "ASE's first position against the file's");
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
