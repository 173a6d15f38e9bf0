//! Unit tests of the whole pipeline on inline scenes.

use super::*;

const MINIMAL: &str = "[projectile]\nmetal = \"copper\"\nparticles = 300\nspeed_m_s = 1046\n";

fn load(text: &str) -> Result<Scene, SceneError> {
    Scene::from_toml_str(text, "<inline>", &[])
}

fn load_set(text: &str, sets: &[&str]) -> Result<Scene, SceneError> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scene::from_toml_str(text, "t.toml", &sets)
}

fn err(text: &str) -> String {
    match Scene::from_toml_str(text, "t.toml", &[]) {
        Ok(s) => panic!("expected an error, got {s:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn minimal_scene_gets_all_defaults() {
    let s = load(MINIMAL).expect("valid");
    assert_eq!(s.name, "<inline>");
    assert_eq!(s.origin, "<inline>");
    assert_eq!(s.description, "");
    assert_eq!(s.projectile.metal.name, "copper");
    assert_eq!(s.projectile.diameter_mm, 9.4);
    assert_eq!(s.projectile.particles, 300);
    assert_eq!(s.projectile.speed_m_s, 1046.0);
    assert_eq!(s.target.metal, s.projectile.metal);
    assert!((s.target.width_mm - 4.0 * 9.4).abs() < 1e-12);
    assert!((s.target.thickness_mm - 2.0 * 9.4).abs() < 1e-12);
    assert_eq!(
        s.model,
        Model {
            cutoff: 2.1,
            gamma: 0.98,
            beta: 1.0,
            binding: Binding::Kappa(schema::DEFAULT_KAPPA),
            potential: Potential::Truncated,
            mixing: None
        }
    );
    assert_eq!(s.integrator, Integrator::Adaptive { max_displacement: 0.02, max_step_fraction: 0.05 });
    assert_eq!(
        s.run,
        Run {
            end_us: None,
            stop: StopRule::Settled { tolerance: 0.02, window_us: None },
            max_steps: 200_000,
            replicas: 1,
            seed: None
        }
    );
    assert_eq!(
        s.measure,
        Measure {
            sample_every: 50,
            column_radius: schema::DEFAULT_COLUMN_RADIUS,
            fill_fraction: 0.5,
            front_quantile: 0.01,
            depth_probe: DepthProbe::Axis,
            map_edge_a: schema::DEFAULT_MAP_EDGE_A,
        }
    );
    assert!(s.effects.is_empty());
    assert_eq!(s.output.dir, None);
}

#[test]
fn name_defaults_to_the_file_stem() {
    let s = Scene::from_toml_str(MINIMAL, "scenes/quick.toml", &[]).expect("valid");
    assert_eq!(s.name, "quick");
}

#[test]
fn full_scene() {
    let text = r#"
name = "x"
description = "d"
effects = ["energy"]
[projectile]
metal = "mine"
diameter_mm = 5
particles = 1e3
speed_m_s = 500.5
[target]
metal = "mild_steel"
width_mm = 20
thickness_diameters = 1.5
[model]
cutoff = 1.5
energy_j = 1e-5
potential = "shifted"
[integrator]
kind = "fixed"
step_fraction = 0.01
[run]
stop = "end_time"
end_us = 10
max_steps = 1_000
[measure]
sample_every = 10
[output]
dir = "out/x"
[metals.mine]
density_kg_m3 = 7000
hardness_pa = 1e9
"#;
    let s = load(text).expect("valid");
    assert_eq!(s.name, "x");
    assert_eq!(s.effects, vec![Effect::Energy]);
    assert_eq!(s.projectile.metal, Metal { name: "mine".into(), density: 7000.0, hardness_pa: 1e9 });
    assert_eq!(s.projectile.particles, 1000);
    assert_eq!(s.target.metal.name, "steel");
    assert_eq!(s.target.width_mm, 20.0);
    assert_eq!(s.target.thickness_mm, 7.5);
    assert_eq!(s.model.binding, Binding::EnergyJ(1e-5));
    assert_eq!(s.model.potential, Potential::Shifted);
    assert_eq!(s.integrator, Integrator::Fixed { step_fraction: 0.01 });
    assert_eq!(s.run.stop, StopRule::EndTime);
    assert_eq!(s.run.end_us, Some(10.0));
    assert_eq!(s.run.max_steps, 1000);
    assert_eq!(s.output.dir, Some(std::path::PathBuf::from("out/x")));
}

#[test]
fn errors_name_file_line_column_and_key() {
    let e = err("[projectile]\nmetal = \"copper\"\nparticles = 300\nspeed_m_s = 50000\n");
    assert_eq!(e, "t.toml:4:13: `projectile.speed_m_s`: 50000 is out of range: allowed (0, 20000] m/s");
    let e = err("[projectile]\nmetal = \"copper\"\nparticles = 300\nspead_m_s = 5\n");
    assert!(
        e.starts_with(
            "t.toml:4:1: `projectile.spead_m_s`: unknown key `spead_m_s` in [projectile]; did you mean `speed_m_s`? (allowed: "
        ),
        "{e}"
    );
}

#[test]
fn type_errors_have_positions() {
    let e = err("[projectile]\nmetal = \"copper\"\nparticles = 300\nspeed_m_s = \"fast\"\n");
    assert!(e.starts_with("t.toml:4:13: `projectile.speed_m_s`: expected a number"), "{e}");
    let e = err("[projectile]\nmetal = 3\n");
    assert!(e.contains(":2:9: `projectile.metal`: expected a string"), "{e}");
    let e = err("projectile = 3\n");
    assert!(e.contains("expected a table ([projectile])"), "{e}");
    let e = err(&format!("{MINIMAL}[run]\nmax_steps = 2.5\n"));
    assert!(e.contains("`run.max_steps`: expected a whole number"), "{e}");
}

#[test]
fn missing_required_keys() {
    let e = err("[projectile]\nmetal = \"copper\"\nspeed_m_s = 5\n");
    assert!(e.starts_with("t.toml:1:2: `projectile.particles`: missing required key"), "{e}");
    let e = err("");
    assert!(
        e.starts_with("t.toml: `projectile.metal`: missing required key `metal`: the [projectile] table is missing"),
        "{e}"
    );
}

#[test]
fn syntax_errors_have_positions() {
    let e = err("[projectile]\nmetal = \"copper\nparticles = 3\n");
    assert!(e.starts_with("t.toml:2:"), "{e}");
    assert!(e.contains("TOML syntax error"), "{e}");
}

#[test]
fn nonsense_numbers_are_refused() {
    for v in ["nan", "inf", "-inf", "-1", "99999999999999999999999999999999999999999"] {
        let e = err(&format!("[projectile]\nmetal = \"copper\"\nparticles = 300\nspeed_m_s = {v}\n"));
        assert!(e.contains("out of range"), "{v}: {e}");
    }
    let e = err("[projectile]\nmetal = \"copper\"\nparticles = 1e30\nspeed_m_s = 1\n");
    assert!(e.contains("out of range"), "{e}");
}

#[test]
fn overrides() {
    let s = load_set(MINIMAL, &["projectile.speed_m_s=1500", "effects=[\"energy\"]", "model.potential=shifted"])
        .expect("valid");
    assert_eq!(s.projectile.speed_m_s, 1500.0);
    assert_eq!(s.effects, vec![Effect::Energy]);
    assert_eq!(s.model.potential, Potential::Shifted);
    let s = load_set(MINIMAL, &["model.potential=\"shifted\"", "output.dir=out/here"]).expect("valid");
    assert_eq!(s.model.potential, Potential::Shifted);
    assert_eq!(s.output.dir, Some("out/here".into()));

    let e = load_set(MINIMAL, &["projectile.speed_m_s=50000"]).expect_err("out of range");
    assert_eq!(e.origin, "--set");
    assert_eq!(e.line_col, None);
    assert_eq!(e.key.as_deref(), Some("projectile.speed_m_s"));
    let e = load_set(MINIMAL, &["projectile.spead_m_s=5"]).expect_err("unknown");
    assert!(e.to_string().starts_with("--set: `projectile.spead_m_s`: unknown key"), "{e}");
    assert!(e.message.contains("did you mean `speed_m_s`?"), "{e}");
    let e = load_set(MINIMAL, &["projectile.speed_m_s"]).expect_err("malformed");
    assert!(e.to_string().starts_with("--set: malformed override"), "{e}");
    // The file's other keys keep their positions.
    let e = load_set("[projectile]\nmetal = \"copper\"\nparticles = 3\n", &["projectile.speed_m_s=5"])
        .expect_err("too few");
    assert!(e.to_string().starts_with("t.toml:3:13: `projectile.particles`"), "{e}");
}

#[test]
fn supersonic_warning() {
    // kappa = 0.3 makes the model's sound speed (~1.02 km/s) exceed 1046 m/s.
    let s = load_set(MINIMAL, &["model.kappa=0.3"]).expect("valid");
    let c_l = s.sound_speed_m_s();
    let cu = metals::builtin("copper").expect("copper");
    let expect = 9.30 * (0.3 * cu.hardness_pa / cu.density).sqrt();
    assert!((c_l - expect).abs() < 1e-9);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);

    let s = load_set(MINIMAL, &["model.kappa=0.1", "integrator.kind=fixed"]).expect("valid");
    assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
    let w = &s.warnings[0];
    assert!(
        w.starts_with("projectile.speed_m_s = 1046 m/s is above the model's longitudinal sound speed c_l = "),
        "{w}"
    );
    assert!(w.contains("supersonic"), "{w}");
    assert!(w.contains("use the adaptive integrator"), "{w}");
}

#[test]
fn energy_j_sound_speed() {
    // kappa and energy_j giving the same E give the same c_l.
    let s = load(MINIMAL).expect("valid");
    let d = 9.4e-3;
    let v_s = std::f64::consts::PI * d * d * d / 6.0;
    let e = schema::DEFAULT_KAPPA * s.target.metal.hardness_pa * v_s / 300.0;
    let s2 = load_set(MINIMAL, &[&format!("model.energy_j={e:e}")]).expect("valid");
    assert!((s.sound_speed_m_s() - s2.sound_speed_m_s()).abs() < 1e-6 * s.sound_speed_m_s());
}

#[test]
fn never_panics_on_odd_input() {
    let odd = [
        "",
        "=",
        "[[projectile]]\nmetal = 1",
        "projectile = []",
        "effects = \"energy\"",
        "effects = [1]",
        "effects = [\"energy\", \"energy\"]",
        "metals = 1",
        "[metals]\nx = 1",
        "[metals.\"\"]\ndensity_kg_m3 = 1",
        "[projectile]\nmetal = \"copper\"\nparticles = -5\nspeed_m_s = 1",
        "[projectile]\nmetal = \"copper\"\nparticles = 0x10\nspeed_m_s = 1979-05-27",
        "[projectile]\nmetal = \"copper\"\nparticles = 300\nspeed_m_s = 1\n[target]\nwidth_mm = 1e308\n",
        "\u{feff}[projectile]",
        "[run]\nstop = 1",
        "[output]\ndir = \"\"",
        "name = \"\"",
    ];
    for text in odd {
        let r = Scene::from_toml_str(text, "t.toml", &[]);
        assert!(r.is_err(), "{text:?} should fail: {r:?}");
    }
    let sets = ["", "=", "a.=1", ".=1", "projectile=1", "projectile.metal.x=1", "effects={a=1}"];
    for set in sets {
        let r = Scene::from_toml_str(MINIMAL, "t.toml", &[set.to_string()]);
        assert!(r.is_err(), "{set:?} should fail: {r:?}");
    }
}

#[test]
fn default_kappa_at_another_resolution_warns() {
    let with = |set: &[&str]| load_set(MINIMAL, set).expect("valid");
    let says = |s: &Scene| {
        s.warnings.iter().any(|w| {
            w.starts_with("model.kappa defaults to 0.03, calibrated at projectile.particles = 300; this scene has")
        })
    };
    // The resolution the default belongs to, and one within the ratio: no warning.
    assert!(!says(&with(&[])));
    assert!(!says(&with(&["projectile.particles=360"])));
    // Far from it, either way: the warning names the scene's resolution.
    let s = with(&["projectile.particles=1000"]);
    assert!(says(&s), "{:?}", s.warnings);
    assert!(s.warnings.iter().any(|w| w.contains("this scene has 1000")));
    assert!(says(&with(&["projectile.particles=100"])));
    // A κ or E the scene chose: no warning at any resolution.
    assert!(!says(&with(&["projectile.particles=1000", "model.kappa=0.03"])));
    assert!(!says(&with(&["projectile.particles=1000", "model.energy_j=0.01"])));
}
