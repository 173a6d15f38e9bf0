//! A new effect needs one file and one table line: this file defines a toy effect (the ball's
//! z momentum, from the `ball_momentum` and `sum_partials` stages, into its own buffers),
//! adds it with `effects::add`, and checks that a scene may name it, that the plan builds its
//! passes, and that a run writes its column to depth.csv and its key to summary.json, without
//! any other file naming it.

mod common;

use std::path::Path;

use common::{gpu, gpu_lock};
use crater::run::{DepthSample, Summary};
use crater::scene::Scene;
use crater::sim::effects::{self, Column, Descriptor, Observed, Recorder};
use crater::sim::plan::{BufferKind, Builder, Dispatch, Plan, Stage};
use crater::sim::setup::{self, Setup};
use crater::units::Units;

/// The toy effect: the ball's z momentum on every sample.
struct Toy;

impl Descriptor for Toy {
    fn name(&self) -> &'static str {
        "toy_momentum"
    }

    fn register(&self, b: &mut Builder<'_>, partials: u64) {
        b.buffer("toy_partials", 8 * partials, BufferKind::Storage, None);
        b.buffer("toy_total", 8, BufferKind::Storage, None);
        let pass = b.pass(
            "toy (ball momentum)",
            "ball_momentum",
            &["params", "pos", "vel", "toy_partials"],
            Dispatch::Particles,
        );
        let sum = b.pass("toy (sum)", "sum_partials", &["toy_partials", "toy_total"], Dispatch::Single);
        b.at(Stage::Sample, pass);
        b.at(Stage::Sample, sum);
        b.read_on_sample("toy_total");
    }

    fn recorder(&self, _scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        Some(Box::new(ToyRecorder { units: setup.units }))
    }
}

struct ToyRecorder {
    units: Units,
}

const COLUMNS: &[Column] = &[Column { name: "toy_ball_pz", unit: "kg_m_s" }];

impl Recorder for ToyRecorder {
    fn columns(&self) -> &'static [Column] {
        COLUMNS
    }

    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> crater::Result<()> {
        let m: Vec<f32> = at.sample.effect_read("toy_total").map(bytemuck::pod_collect_to_vec).unwrap_or_default();
        let pz = m.first().copied().unwrap_or(0.0) as f64;
        ds.columns.push(pz * self.units.mass_kg * self.units.speed_m_s(1.0));
        Ok(())
    }

    fn summarise(&self, last: &DepthSample, summary: &mut Summary) {
        let pz = last.columns.first().copied().unwrap_or(f64::NAN);
        summary.recorded.insert("toy_final_ball_pz_kg_m_s".into(), pz.into());
    }
}

static TOY: Toy = Toy;

fn scene(sets: &[&str]) -> Result<Scene, crater::SceneError> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.toml");
    let mut all: Vec<String> = [
        "projectile.particles=60",
        "target.width_diameters=3",
        "target.thickness_diameters=1.5",
        "run.stop=end_time",
        "run.end_us=4",
        "measure.sample_every=25",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    all.extend(sets.iter().map(|s| s.to_string()));
    Scene::load(&path, &all)
}

#[test]
fn a_toy_effect_is_named_planned_and_recorded() {
    let before = scene(&[r#"effects=["toy_momentum"]"#]).expect_err("unknown before it is added");
    assert!(before.to_string().contains("unknown effect \"toy_momentum\""), "{before}");
    effects::add(&TOY);

    let refused = scene(&[r#"effects=["toy_momentum"]"#, "effect_params.toy_momentum.gain=2"]).expect_err("no keys");
    assert!(refused.to_string().contains("takes no parameters"), "{refused}");

    let s = scene(&[r#"effects=["energy","toy_momentum"]"#]).unwrap_or_else(|e| panic!("{e}"));
    let st = setup::build(&s).unwrap();
    let plan = Plan::new(&st.system);
    assert!(plan.has_effect("toy_momentum") && plan.buffer("toy_total").is_some());
    assert!(plan.has_pass("toy (ball momentum)") && plan.has_pass("toy (sum)"));

    let _guard = gpu_lock();
    let out = crater::run::run(gpu(), &s, &st, |_| {}).unwrap();
    let dir = std::env::temp_dir().join(format!("crater-toy-effect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    crater::report::write_run(&dir, &out).unwrap();

    let depth = std::fs::read_to_string(dir.join("depth.csv")).unwrap();
    let mut lines = depth.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header.last(), Some(&"toy_ball_pz_kg_m_s"), "{header:?}");
    let rows: Vec<Vec<f64>> = lines.map(|l| l.split(',').map(|x| x.parse().unwrap()).collect()).collect();
    assert!(rows.len() >= 2 && rows.iter().all(|r| r.len() == header.len()));
    // The ball moves down at the impact speed: its momentum is negative from the start.
    assert!(rows.iter().all(|r| r[header.len() - 1] < 0.0), "{depth}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let pz = summary["toy_final_ball_pz_kg_m_s"].as_f64().expect("the toy's summary key");
    let last = rows.last().unwrap()[header.len() - 1];
    assert!((pz - last).abs() <= 1e-8 * pz.abs(), "summary {pz}, depth.csv {last}");
    assert!(summary["effects"].as_array().unwrap().iter().any(|e| e == "toy_momentum"));
    std::fs::remove_dir_all(&dir).ok();
}
