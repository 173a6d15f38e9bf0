//! `ejecta`: on sample steps, the particles more than `height_a` above the plate's surface
//! (the depth probe's surface-reference band, so it follows the recoiling plate) and moving
//! away from it, escaped ones included; their count and summed momentum (per-workgroup
//! partials, added in a fixed order). Mass and momentum follow with the particle mass.

use bytemuck::{Pod, Zeroable};

use super::{Observed, Recorder};
use crate::error::Result;
use crate::record::{DepthSample, EjectaSample, RunOutcome, Summary};
use crate::scene::{schema, EffectParams, ParamTable, Scene};
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::{Setup, System};
use crate::units::Units;
use crate::SceneError;

/// Its buffers.
pub const EJECTA_PARAMS: Buf = Buf::named("ejecta_params");
pub const EJECTA_PARTIALS: Buf = Buf::named("ejecta_partials");
pub const EJECTA_TOTAL: Buf = Buf::named("ejecta_total");

/// Its WGSL stage (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[("ejecta", include_str!("../../../shaders/ejecta.wgsl"))];

/// The uniforms of shaders/ejecta.wgsl (`EjectaParams`; tests/bindings.rs checks the layout).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct EjectaParams {
    pub height: f32,
    pub _pad: [f32; 3],
}

pub fn register(b: &mut Builder<'_>, partials: u64) {
    if !b.has_buffer(buf::SURFACE_TOTAL) {
        return; // measured against the probe's surface: needs a scene set-up
    }
    b.buffer(EJECTA_PARAMS, 16, BufferKind::Uniform, None);
    b.buffer(EJECTA_PARTIALS, 16 * partials, BufferKind::Storage, None);
    b.buffer(EJECTA_TOTAL, 16, BufferKind::Storage, None);
    let pass = b.pass(
        "ejecta",
        "ejecta",
        &[buf::PARAMS, EJECTA_PARAMS, buf::POS, buf::VEL, buf::SURFACE_TOTAL, EJECTA_PARTIALS],
        Dispatch::Particles,
    );
    let sum = b.pass("sum_partials4 (ejecta)", "sum_partials4", &[EJECTA_PARTIALS, EJECTA_TOTAL], Dispatch::Single);
    b.at(Stage::Sample, pass);
    b.at(Stage::Sample, sum);
    b.read_on_sample(EJECTA_TOTAL);
}

pub fn init(buffer: Buf, sys: &System) -> Option<Vec<u8>> {
    let p = EjectaParams { height: sys.effect_config.ejecta_height as f32, _pad: [0.0; 3] };
    (buffer == EJECTA_PARAMS).then(|| bytemuck::bytes_of(&p).to_vec())
}

/// One sample's ejecta, reduced units (m = 1: momentum in a/tau per particle mass).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct EjectaReading {
    pub count: u32,
    pub momentum: [f64; 3],
}

pub fn read(total: &[f32]) -> EjectaReading {
    match total {
        [c, px, py, pz, ..] => EjectaReading { count: *c as u32, momentum: [*px as f64, *py as f64, *pz as f64] },
        _ => EjectaReading::default(),
    }
}

/// The `ejecta` effect's [`super::Descriptor`]: particles thrown above the surface, their mass and momentum.
pub struct Ejecta;

impl super::Descriptor for Ejecta {
    fn name(&self) -> &'static str {
        "ejecta"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn param_keys(&self) -> &'static [&'static str] {
        &["height_a"]
    }

    fn read_params(&self, t: &ParamTable<'_>, p: &mut EffectParams) -> Result<(), SceneError> {
        if let Some(x) = t.num("height_a", &schema::EJECTA_HEIGHT_A)? {
            p.ejecta_height_a = x;
        }
        Ok(())
    }

    fn register(&self, b: &mut Builder<'_>, partials: u64) {
        register(b, partials)
    }

    fn init(&self, buffer: Buf, sys: &System) -> Option<Vec<u8>> {
        init(buffer, sys)
    }

    fn summary_rows(&self, s: &Summary) -> Vec<(&'static str, String)> {
        let Some(e) = &s.ejecta else { return Vec::new() };
        vec![("ejecta", format!("{} particles, {:.4e} kg, p_z {:.4e} kg m/s", e.count, e.mass_kg, e.momentum_z_kg_m_s))]
    }

    fn recorder(&self, _scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        Some(Box::new(EjectaRecorder { units: setup.units }))
    }
}

/// Converts each sample's `ejecta_total` to physical units; writes `ejecta.csv`.
struct EjectaRecorder {
    units: Units,
}

impl Recorder for EjectaRecorder {
    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> Result<()> {
        let s = at.sample;
        let units = &self.units;
        ds.ejecta = s.effect_read(EJECTA_TOTAL).map(|b| {
            let r = read(&bytemuck::pod_collect_to_vec::<u8, f32>(b));
            let p = units.mass_kg * units.speed_m_s(1.0);
            let [px, py, pz] = r.momentum;
            EjectaSample {
                count: r.count,
                mass_kg: r.count as f64 * units.mass_kg,
                momentum_z_kg_m_s: pz * p,
                momentum_kg_m_s: (px * px + py * py + pz * pz).sqrt() * p,
            }
        });
        Ok(())
    }

    fn summarise(&self, last: &DepthSample, summary: &mut Summary) {
        summary.ejecta = last.ejecta;
    }

    fn files(&self, out: &RunOutcome) -> Vec<(&'static str, String)> {
        csv(out).map(|t| ("ejecta.csv", t)).into_iter().collect()
    }
}

/// `ejecta.csv`: one row per sample.
fn csv(out: &RunOutcome) -> Option<String> {
    out.samples.first()?.ejecta?;
    let mut s = String::from("time_us,count,mass_kg,momentum_z_kg_m_s,momentum_kg_m_s\n");
    for d in &out.samples {
        let e = d.ejecta.unwrap_or_default();
        s += &format!(
            "{:.6},{},{:.9e},{:.9e},{:.9e}\n",
            d.time_us, e.count, e.mass_kg, e.momentum_z_kg_m_s, e.momentum_kg_m_s
        );
    }
    Some(s)
}
