//! A new effect needs one file and one table line: this file defines a toy effect (the ball's
//! z momentum: the core's `ball_momentum` stage into its own buffers, added up by a WGSL stage
//! of its own), adds it with `effects::add`, and checks that a scene may name it, that the plan
//! builds its passes and compiles its stage, and that a run writes its column to depth.csv and
//! its key to summary.json, without any other file naming it.

mod common;

use std::path::Path;

use common::{gpu, gpu_lock};
use crater::run::{DepthSample, Summary};
use crater::scene::schema::{Bound, Range};
use crater::scene::{EffectParams, ParamTable, Scene};
use crater::sim::buffers::{self as buf, Buf};
use crater::sim::effects::{self, Column, Descriptor, Observed, Recorder};
use crater::sim::plan::{BufferKind, Builder, Dispatch, Plan, Stage};
use crater::sim::setup::{self, Setup};
use crater::units::Units;

/// The toy effect: the ball's z momentum on every sample.
struct Toy;

/// Its own stage: one thread adds up the partial sums (z momentum, count) in order.
const TOY_SUM: &str = "
@group(0) @binding(0) var<storage, read> toy_partials: array<vec2<f32>>;
@group(0) @binding(1) var<storage, read_write> toy_total: vec2<f32>;

@compute @workgroup_size(1)
fn main() {
    var s = vec2<f32>(0.0);
    for (var k = 0u; k < arrayLength(&toy_partials); k += 1u) {
        s += toy_partials[k];
    }
    toy_total = s;
}
";

/// Its buffers: the per-workgroup partial sums and their total.
const TOY_PARTIALS: Buf = Buf::named("toy_partials");
const TOY_TOTAL: Buf = Buf::named("toy_total");

impl Descriptor for Toy {
    fn name(&self) -> &'static str {
        "toy_momentum"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        &[("toy_sum", TOY_SUM)]
    }

    fn param_keys(&self) -> &'static [&'static str] {
        &["scale"]
    }

    fn read_params(&self, t: &ParamTable<'_>, p: &mut EffectParams) -> Result<(), crater::SceneError> {
        if let Some(v) = t.num("scale", &SCALE)? {
            p.set(self.name(), "scale", v);
        }
        Ok(())
    }

    fn register(&self, b: &mut Builder<'_>, partials: u64) {
        b.buffer(TOY_PARTIALS, 8 * partials, BufferKind::Storage, None);
        b.buffer(TOY_TOTAL, 8, BufferKind::Storage, None);
        let pass = b.pass(
            "toy (ball momentum)",
            "ball_momentum",
            &[buf::PARAMS, buf::POS, buf::VEL, TOY_PARTIALS],
            Dispatch::Particles,
        );
        let sum = b.pass("toy (sum)", "toy_sum", &[TOY_PARTIALS, TOY_TOTAL], Dispatch::Single);
        b.at(Stage::Sample, pass);
        b.at(Stage::Sample, sum);
        b.read_on_sample(TOY_TOTAL);
    }

    fn recorder(&self, _scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        // Read from the set-up's effect configuration, where the scene's value arrives
        // (`effects::Config::added`), as the effect's passes would read it.
        let scale = setup.system.effect_config.added.get("toy_momentum.scale").copied().unwrap_or(1.0);
        Some(Box::new(ToyRecorder { units: setup.units, scale }))
    }
}

/// Its one parameter, `[effect_params.toy_momentum] scale`: a factor on its column.
const SCALE: Range = Range::new(Bound::Closed(0.5), Bound::Closed(2.0), "(a factor)");

struct ToyRecorder {
    units: Units,
    scale: f64,
}

const COLUMNS: &[Column] = &[Column { name: "toy_ball_pz", unit: "kg_m_s" }];

impl Recorder for ToyRecorder {
    fn columns(&self) -> &'static [Column] {
        COLUMNS
    }

    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> crater::Result<()> {
        let m: Vec<f32> = at.sample.effect_read(TOY_TOTAL).map(bytemuck::pod_collect_to_vec).unwrap_or_default();
        let pz = m.first().copied().unwrap_or(0.0) as f64;
        ds.columns.push(self.scale * pz * self.units.mass_kg * self.units.speed_m_s(1.0));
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
    assert!(effects::stage("toy_sum").is_none(), "its stage is unknown before it is added");
    effects::add(&TOY);
    assert!(effects::stage_source("toy_sum", &[]).is_some_and(|s| s.contains("toy_total = s;")));

    // Its parameter: an unknown key and a value out of its range are refused, naming them.
    let toy = r#"effects=["toy_momentum"]"#;
    let refused = scene(&[toy, "effect_params.toy_momentum.gain=2"]).expect_err("an unknown key");
    assert!(refused.to_string().contains("gain") && refused.to_string().contains("scale"), "{refused}");
    let refused = scene(&[toy, "effect_params.toy_momentum.scale=9"]).expect_err("out of range");
    assert!(refused.to_string().contains("scale") && refused.to_string().contains("[0.5, 2]"), "{refused}");

    let s = scene(&[r#"effects=["energy","toy_momentum"]"#, "effect_params.toy_momentum.scale=2"])
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(s.effect_params.get("toy_momentum", "scale"), Some(2.0));
    let st = setup::build(&s).unwrap();
    assert_eq!(st.system.effect_config.added.get("toy_momentum.scale"), Some(&2.0), "the set-up carries it");
    let plan = Plan::new(&st.system);
    assert!(plan.has_effect("toy_momentum") && plan.buffer(TOY_TOTAL).is_some());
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
    // The ball moves down at the impact speed: its momentum is negative from the start, and
    // before contact it is the set-up's, times the scene's scale.
    assert!(rows.iter().all(|r| r[header.len() - 1] < 0.0), "{depth}");
    let ball = |p: &[f32; 4]| (p[3] as u32 & crater::sim::params::flags::BALL) != 0;
    let pz0: f64 = st.system.pos.iter().zip(&st.system.vel).filter(|(p, _)| ball(p)).map(|(_, v)| v[2] as f64).sum();
    let want = 2.0 * pz0 * st.units.mass_kg * st.units.speed_m_s(1.0);
    let first = rows[0][header.len() - 1];
    assert!((first - want).abs() <= 1e-3 * want.abs(), "first sample {first}, the set-up's momentum x 2 {want}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let pz = summary["toy_final_ball_pz_kg_m_s"].as_f64().expect("the toy's summary key");
    let last = rows.last().unwrap()[header.len() - 1];
    assert!((pz - last).abs() <= 1e-8 * pz.abs(), "summary {pz}, depth.csv {last}");
    assert!(summary["effects"].as_array().unwrap().iter().any(|e| e == "toy_momentum"));
    std::fs::remove_dir_all(&dir).ok();
}
