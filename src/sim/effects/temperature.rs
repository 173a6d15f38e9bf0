//! `temperature`: on sample steps, the plate's thermal kinetic energy per particle in its own
//! (centre-of-mass) frame, the observable that tells whether a plate heats through. Over the
//! plate particles (not the ball, not escaped ones) the pass sums v and v^2 and counts them
//! (per-workgroup partials, added in a fixed order); the host forms
//! (sum v^2 - |sum v|^2 / N) / (2 N), in E per particle (m = 1). Coherent wave motion counts
//! as well as heat: the figure is the plate's kinetic energy apart from its drift.

use super::{Observed, Recorder};
use crate::error::Result;
use crate::record::{DepthSample, RunOutcome, Summary};
use crate::scene::Scene;
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::Setup;
use crate::units::Units;

/// Its buffers.
pub const THERMAL_COUNT_PARTIALS: Buf = Buf::named("thermal_count_partials");
pub const THERMAL_COUNT_TOTAL: Buf = Buf::named("thermal_count_total");
pub const THERMAL_PARTIALS: Buf = Buf::named("thermal_partials");
pub const THERMAL_TOTAL: Buf = Buf::named("thermal_total");

/// Its WGSL stage (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[("plate_thermal", include_str!("../../../shaders/plate_thermal.wgsl"))];

pub fn register(b: &mut Builder<'_>, partials: u64) {
    b.buffer(THERMAL_PARTIALS, 16 * partials, BufferKind::Storage, None);
    b.buffer(THERMAL_COUNT_PARTIALS, 16 * partials, BufferKind::Storage, None);
    b.buffer(THERMAL_TOTAL, 16, BufferKind::Storage, None);
    b.buffer(THERMAL_COUNT_TOTAL, 16, BufferKind::Storage, None);
    let pass = b.pass(
        "plate_thermal",
        "plate_thermal",
        &[buf::PARAMS, buf::POS, buf::VEL, THERMAL_PARTIALS, THERMAL_COUNT_PARTIALS],
        Dispatch::Particles,
    );
    let sum =
        b.pass("sum_partials4 (temperature)", "sum_partials4", &[THERMAL_PARTIALS, THERMAL_TOTAL], Dispatch::Single);
    let count = b.pass(
        "sum_partials4 (temperature count)",
        "sum_partials4",
        &[THERMAL_COUNT_PARTIALS, THERMAL_COUNT_TOTAL],
        Dispatch::Single,
    );
    b.at(Stage::Sample, pass);
    b.at(Stage::Sample, sum);
    b.at(Stage::Sample, count);
    b.read_on_sample(THERMAL_TOTAL);
    b.read_on_sample(THERMAL_COUNT_TOTAL);
}

/// Thermal kinetic energy per plate particle in the plate's frame, E, from the two totals
/// (sum of v and of v^2; count of particles); None without particles.
pub fn read(total: &[f32], count: &[f32]) -> Option<f64> {
    let ([vx, vy, vz, v2, ..], [n, ..]) = (total, count) else { return None };
    let n = *n as f64;
    if n < 1.0 {
        return None;
    }
    let p2 = (*vx as f64).powi(2) + (*vy as f64).powi(2) + (*vz as f64).powi(2);
    Some(((*v2 as f64 - p2 / n) / (2.0 * n)).max(0.0))
}

/// The `temperature` effect's [`super::Descriptor`]: the plate's thermal kinetic energy per particle in its own frame.
pub struct Temperature;

impl super::Descriptor for Temperature {
    fn name(&self) -> &'static str {
        "temperature"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn register(&self, b: &mut Builder<'_>, partials: u64) {
        register(b, partials)
    }

    fn summary_rows(&self, s: &Summary) -> Vec<(&'static str, String)> {
        let Some(t) = s.plate_thermal_e else { return Vec::new() };
        vec![("plate thermal KE", format!("{t:.4} E per particle ({:.4e} J), plate frame, at the end", t * s.energy_j))]
    }

    /// The mean over the replicas, when each has one.
    fn over_replicas(&self, replicas: &[&Summary], into: &mut Summary) {
        let n = replicas.len() as f64;
        into.plate_thermal_e = replicas.iter().map(|s| s.plate_thermal_e).sum::<Option<f64>>().map(|t| t / n);
        into.plate_thermal_j = replicas.iter().map(|s| s.plate_thermal_j).sum::<Option<f64>>().map(|t| t / n);
    }

    fn recorder(&self, _scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        Some(Box::new(TemperatureRecorder { units: setup.units }))
    }
}

/// Forms each sample's thermal energy from its two totals; writes `temperature.csv`.
struct TemperatureRecorder {
    units: Units,
}

impl Recorder for TemperatureRecorder {
    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> Result<()> {
        let s = at.sample;
        ds.plate_thermal_e = match (s.effect_read(THERMAL_TOTAL), s.effect_read(THERMAL_COUNT_TOTAL)) {
            (Some(t), Some(c)) => {
                read(&bytemuck::pod_collect_to_vec::<u8, f32>(t), &bytemuck::pod_collect_to_vec::<u8, f32>(c))
            }
            _ => None,
        };
        Ok(())
    }

    fn summarise(&self, last: &DepthSample, summary: &mut Summary) {
        summary.plate_thermal_j = last.plate_thermal_e.map(|e| self.units.energy_j(e));
        summary.plate_thermal_e = last.plate_thermal_e;
    }

    fn files(&self, out: &RunOutcome) -> Vec<(&'static str, String)> {
        csv(out).map(|t| ("temperature.csv", t)).into_iter().collect()
    }
}

/// `temperature.csv`: the plate's thermal kinetic energy per particle in its own frame, in E
/// and in J, one row per sample.
fn csv(out: &RunOutcome) -> Option<String> {
    out.samples.first()?.plate_thermal_e?;
    let e_j = out.summary.energy_j;
    let mut s = String::from("time_us,thermal_e_per_particle,thermal_j_per_particle\n");
    for d in &out.samples {
        let t = d.plate_thermal_e.unwrap_or(f64::NAN);
        s += &format!("{:.6},{:.6e},{:.6e}\n", d.time_us, t, t * e_j);
    }
    Some(s)
}
