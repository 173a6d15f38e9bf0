//! Scene files on disk: the good ones load, the bad ones fail with the message their first
//! line promises (`# expect: <text>`), overrides work, and the bundled scenes load.

use std::fs;
use std::path::{Path, PathBuf};

use crater::scene::{Effect, Integrator, Potential, Scene};

fn dir(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(sub)
}

fn toml_files(sub: &str) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = fs::read_dir(dir(sub))
        .unwrap_or_else(|e| panic!("cannot list {sub}: {e}"))
        .map(|e| e.expect("dir entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    files
}

/// The text after `# <tag>: ` on the file's first line.
fn first_line_tag(path: &Path, tag: &str) -> Option<String> {
    let text = fs::read_to_string(path).expect("readable");
    let first = text.lines().next()?;
    first.strip_prefix(&format!("# {tag}: ")).map(|s| s.trim_end().to_string())
}

fn sets(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn good_scenes_load() {
    let files = toml_files("tests/scenes/good");
    assert!(files.len() >= 5, "good scenes missing");
    for path in files {
        let scene = Scene::load(&path, &[]).unwrap_or_else(|e| panic!("{} should load: {e}", path.display()));
        match first_line_tag(&path, "warns") {
            Some(w) => assert!(
                scene.warnings.iter().any(|x| x.contains(&w)),
                "{}: expected a warning containing {w:?}, got {:?}",
                path.display(),
                scene.warnings
            ),
            None => assert!(scene.warnings.is_empty(), "{}: unexpected warnings {:?}", path.display(), scene.warnings),
        }
    }
}

#[test]
fn bad_scenes_fail_with_the_promised_message() {
    let files = toml_files("tests/scenes/bad");
    assert!(files.len() >= 15, "bad scenes missing");
    let mut wrong = Vec::new();
    for path in files {
        let expect = first_line_tag(&path, "expect")
            .unwrap_or_else(|| panic!("{} lacks a `# expect: ` first line", path.display()));
        match Scene::load(&path, &[]) {
            Ok(_) => wrong.push(format!("{}: loaded, expected an error containing {expect:?}", path.display())),
            Err(e) => {
                let shown = e.to_string();
                println!("{shown}");
                if !shown.contains(&expect) {
                    wrong.push(format!("{}:\n  expected: {expect}\n  got:      {shown}", path.display()));
                }
                assert!(shown.starts_with(&path.display().to_string()), "{shown} does not name its file");
                assert!(e.line_col.is_some(), "{shown} has no line:col");
            }
        }
    }
    assert!(wrong.is_empty(), "\n{}", wrong.join("\n"));
}

#[test]
fn bundled_scenes_load() {
    for name in ["quick", "copper-1046", "paper-scale"] {
        let path = dir("scenes").join(format!("{name}.toml"));
        let scene = Scene::load(&path, &[]).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(scene.name, name);
        assert_eq!(scene.projectile.metal.name, "copper");
        assert_eq!(scene.projectile.speed_m_s, 1046.0);
        assert!(matches!(scene.integrator, Integrator::Adaptive { .. }));
    }
    let quick = Scene::load(&dir("scenes/quick.toml"), &[]).expect("quick");
    assert_eq!(quick.projectile.particles, 300);
    assert_eq!(quick.run.max_steps, 20_000);
    assert_eq!(quick.measure.sample_every, 25);
}

fn minimal() -> PathBuf {
    dir("tests/scenes/good/minimal.toml")
}

#[test]
fn override_a_number() {
    let s = Scene::load(&minimal(), &sets(&["projectile.speed_m_s=1500"])).expect("valid");
    assert_eq!(s.projectile.speed_m_s, 1500.0);
    // Later overrides win.
    let s =
        Scene::load(&minimal(), &sets(&["projectile.speed_m_s=1500", "projectile.speed_m_s = 700.5"])).expect("valid");
    assert_eq!(s.projectile.speed_m_s, 700.5);
}

#[test]
fn override_a_list() {
    let s = Scene::load(&minimal(), &sets(&["effects=[\"energy\"]"])).expect("valid");
    assert_eq!(s.effects, vec![Effect::Energy]);
}

#[test]
fn override_a_string_quoted_or_bare() {
    let s = Scene::load(&minimal(), &sets(&["model.potential=\"shifted\""])).expect("valid");
    assert_eq!(s.model.potential, Potential::Shifted);
    let s = Scene::load(&minimal(), &sets(&["model.potential=shifted", "target.metal=steel"])).expect("valid");
    assert_eq!(s.model.potential, Potential::Shifted);
    assert_eq!(s.target.metal.name, "steel");
}

#[test]
fn override_creates_tables() {
    let s = Scene::load(
        &minimal(),
        &sets(&[
            "metals.lead.density_kg_m3=11340",
            "metals.lead.hardness_kgf_mm2=5",
            "projectile.metal=lead",
            "integrator={ kind = \"fixed\", step_fraction = 0.01 }",
        ]),
    )
    .expect("valid");
    assert_eq!(s.projectile.metal.name, "lead");
    assert_eq!(s.integrator, Integrator::Fixed { step_fraction: 0.01 });
}

#[test]
fn override_a_bad_key_suggests() {
    let e = Scene::load(&minimal(), &sets(&["projectile.spead_m_s=1500"])).expect_err("unknown key");
    assert_eq!(e.origin, "--set");
    assert_eq!(e.line_col, None);
    assert_eq!(e.key.as_deref(), Some("projectile.spead_m_s"));
    assert!(
        e.to_string().starts_with(
            "--set: `projectile.spead_m_s`: unknown key `spead_m_s` in [projectile]; did you mean `speed_m_s`?"
        ),
        "{e}"
    );
}

#[test]
fn override_a_bad_value() {
    let e = Scene::load(&minimal(), &sets(&["projectile.speed_m_s=50000"])).expect_err("out of range");
    assert_eq!(e.to_string(), "--set: `projectile.speed_m_s`: 50000 is out of range: allowed (0, 20000] m/s");
    let e = Scene::load(&minimal(), &sets(&["projectile.speed_m_s=fast"])).expect_err("not a number");
    assert!(e.to_string().starts_with("--set: `projectile.speed_m_s`: expected a number"), "{e}");
    let e = Scene::load(&minimal(), &sets(&["model.potential=cut"])).expect_err("bad enum");
    assert!(e.to_string().contains("unknown potential \"cut\""), "{e}");
}

#[test]
fn malformed_override() {
    let e = Scene::load(&minimal(), &sets(&["projectile.speed_m_s"])).expect_err("no =");
    assert_eq!(e.origin, "--set");
    assert!(e.message.contains("expected key.path=value"), "{e}");
}

#[test]
fn supersonic_is_a_warning() {
    let s = Scene::load(&minimal(), &sets(&["model.kappa=0.05", "integrator.kind=fixed"])).expect("only a warning");
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    let w = &s.warnings[0];
    let c_l = s.sound_speed_m_s();
    assert!(c_l < 1046.0);
    let expect = format!(
        "projectile.speed_m_s = 1046 m/s is above the model's longitudinal sound speed c_l = {c_l:.0} m/s (Mach {:.2}): the impact is supersonic in the model; use the adaptive integrator",
        1046.0 / c_l
    );
    assert!(w.starts_with(&expect), "{w}\n{expect}");
    // Subsonic: no warning.
    let s = Scene::load(&minimal(), &sets(&["projectile.speed_m_s=100"])).expect("valid");
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

#[test]
fn unreadable_file() {
    let e = Scene::load(Path::new("tests/scenes/no-such-file.toml"), &[]).expect_err("missing");
    assert!(e.to_string().starts_with("tests/scenes/no-such-file.toml: cannot read the scene file"), "{e}");
}

#[test]
fn good_and_bundled_scenes_build_a_setup() {
    // Loading is not enough: every good scene must also give a lattice, grid and units.
    let mut files = toml_files("tests/scenes/good");
    files.extend(toml_files("scenes"));
    for path in files {
        let scene = Scene::load(&path, &[]).unwrap_or_else(|e| panic!("{e}"));
        if scene.projectile.particles > 20_000 {
            continue; // the paper-scale lattice takes long to carve in a test
        }
        let st = crater::sim::setup::build(&scene).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(st.info.ball_particles >= 13, "{}", path.display());
        assert!(st.info.plate_particles > st.info.ball_particles, "{}", path.display());
        // The size counted before the build (what refuses a scene that cannot fit) agrees
        // with the lattice built: the plate exactly or from above, the ball and the GPU bytes
        // within a few per cent.
        let est = crater::sim::setup::estimate(&scene);
        let (ball, plate) = (st.info.ball_particles as f64, st.info.plate_particles as f64);
        let plan = crater::sim::plan::Plan::new(&st.system);
        let gpu = plan.total_bytes() as f64;
        println!(
            "{}: ball {} (counted {}), plate {} (counted {}), GPU {} B (counted {})",
            path.display(),
            ball,
            est.ball,
            plate,
            est.plate,
            gpu,
            est.gpu_bytes
        );
        assert!(
            (est.ball as f64 - ball).abs() <= 0.12 * ball + 8.0,
            "{}: ball {ball} counted {}",
            path.display(),
            est.ball
        );
        assert!(
            est.plate as f64 >= plate && est.plate as f64 <= 1.02 * plate,
            "{}: plate {plate} counted {}",
            path.display(),
            est.plate
        );
        assert!(
            (est.gpu_bytes as f64 - gpu).abs() <= 0.05 * gpu,
            "{}: GPU bytes {gpu} counted {}",
            path.display(),
            est.gpu_bytes
        );
    }
}

#[test]
fn render_table_defaults_and_values() {
    let s = Scene::load(&dir("tests/scenes/good/minimal.toml"), &[]).unwrap();
    assert_eq!(s.render.camera, "section");
    assert_eq!(s.render.color, "body");
    assert_eq!(s.render.size, [1280, 720]);
    assert_eq!(s.render.cut, Some(([0.0, -1.0, 0.0], 0.0)));
    assert!(s.render.explicit_camera.is_none() && s.render.every_us.is_none() && s.render.range.is_none());

    let s = Scene::load(&dir("tests/scenes/good/every_key.toml"), &[]).unwrap();
    assert_eq!(s.render.camera, "oblique");
    assert_eq!(s.render.color, "speed");
    assert_eq!(s.render.range, Some((0.0, 900.0)));
    assert_eq!(s.render.every_us, Some(2.5));
    assert_eq!(s.render.size, [640, 360]);
    assert_eq!(s.render.cut, Some(([0.0, -1.0, 0.0], 1.5)));
    let c = s.render.explicit_camera.expect("explicit camera");
    assert_eq!((c.eye_mm, c.target_mm, c.fov_deg), ([0.0, -120.0, 40.0], [0.0, 0.0, -5.0], 35.0));

    let s = Scene::load(&dir("tests/scenes/good/minimal.toml"), &sets(&["render.cut=false"])).unwrap();
    assert_eq!(s.render.cut, None);
    let e = Scene::load(&dir("tests/scenes/good/minimal.toml"), &sets(&["render.size=[10, 720]"])).unwrap_err();
    assert!(e.to_string().contains("`render.size`") && e.to_string().contains("[16, 8192]"), "{e}");
}
