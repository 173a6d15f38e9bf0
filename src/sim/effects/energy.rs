//! `energy`: kinetic energy of all particles and potential energy of those in the grid, as
//! GPU partial sums on sample steps (every `measure.sample_every` steps), added up in a fixed
//! order. Read back as `energy_total`; its recorder puts them into the depth samples (J) and
//! writes `energy.csv`.

use super::{Observed, Recorder};
use crate::error::Result;
use crate::record::{DepthSample, RunOutcome};
use crate::scene::Scene;
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::Setup;
use crate::sim::Sample;
use crate::units::Units;

/// Its buffers.
pub const ENERGY_PARTIALS: Buf = Buf::named("energy_partials");
pub const ENERGY_TOTAL: Buf = Buf::named("energy_total");

/// Its WGSL stages (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[
    ("energy_terms", include_str!("../../../shaders/energy_terms.wgsl")),
    ("energy_terms_list", include_str!("../../../shaders/energy_terms_list.wgsl")),
];

pub fn register(b: &mut Builder<'_>, partials: u64) {
    b.buffer(ENERGY_PARTIALS, 8 * partials, BufferKind::Storage, None);
    b.buffer(ENERGY_TOTAL, 8, BufferKind::Storage, None);
    // With a neighbour list the sorted positions are those of the last build: sum over the
    // lists at the current positions instead.
    let terms = if b.sys.skin > 0.0 {
        b.pass(
            "energy_terms_list",
            "energy_terms_list",
            &[
                buf::PARAMS,
                buf::CELL_START,
                buf::SORTED,
                buf::POS_SORTED,
                buf::POS_REF,
                buf::VEL,
                buf::NL_COUNT,
                buf::NL_BASE,
                buf::NL_MASK,
                ENERGY_PARTIALS,
            ],
            Dispatch::Clusters,
        )
    } else if b.sys.ball_material.is_some() {
        // Two metals: the kinetic energy needs each particle's body, from `pos`.
        b.pass(
            "energy_terms",
            "energy_terms",
            &[buf::PARAMS, buf::CELL_START, buf::POS_SORTED, buf::VEL, ENERGY_PARTIALS, buf::POS],
            Dispatch::Particles,
        )
    } else {
        b.pass(
            "energy_terms",
            "energy_terms",
            &[buf::PARAMS, buf::CELL_START, buf::POS_SORTED, buf::VEL, ENERGY_PARTIALS],
            Dispatch::Particles,
        )
    };
    let sum = b.pass("sum_partials (energy)", "sum_partials", &[ENERGY_PARTIALS, ENERGY_TOTAL], Dispatch::Single);
    b.at(Stage::Sample, terms);
    b.at(Stage::Sample, sum);
    b.read_on_sample(ENERGY_TOTAL);
}

/// The `energy` effect's [`super::Descriptor`]: kinetic and potential energy on sample steps.
pub struct Energy;

impl super::Descriptor for Energy {
    fn name(&self) -> &'static str {
        "energy"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn register(&self, b: &mut Builder<'_>, partials: u64) {
        register(b, partials)
    }

    fn recorder(&self, _scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        Some(Box::new(EnergyRecorder { units: setup.units }))
    }
}

/// A sample's kinetic and potential energy in reduced units (E), where it read them back.
pub fn read(sample: &Sample) -> Option<(f64, f64)> {
    let v: Vec<f32> = bytemuck::pod_collect_to_vec(sample.effect_read(ENERGY_TOTAL)?);
    Some((*v.first()? as f64, *v.get(1)? as f64))
}

/// Puts a sample's energies, J, into its depth sample (nothing where it has none): the
/// recorder's work, also done by the explorer, which keeps its own samples.
pub fn record(sample: &Sample, units: &Units, ds: &mut DepthSample) {
    if let Some((k, u)) = read(sample) {
        ds.kinetic_j = Some(units.energy_j(k));
        ds.potential_j = Some(units.energy_j(u));
    }
}

/// `energy.csv`: time, kinetic, potential and total energy, J, one row per sample; `None`
/// when the samples hold no energies.
pub fn energy_csv(out: &RunOutcome) -> Option<String> {
    out.samples.first()?.kinetic_j?;
    let mut s = String::from("time_us,kinetic_j,potential_j,total_j\n");
    for d in &out.samples {
        let (k, p) = (d.kinetic_j.unwrap_or(f64::NAN), d.potential_j.unwrap_or(f64::NAN));
        s += &format!("{:.6},{:.9e},{:.9e},{:.9e}\n", d.time_us, k, p, k + p);
    }
    Some(s)
}

/// The energy effect's part in a run: the energies of each sample, and energy.csv.
struct EnergyRecorder {
    units: Units,
}

impl Recorder for EnergyRecorder {
    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> Result<()> {
        record(at.sample, &self.units, ds);
        Ok(())
    }

    fn files(&self, out: &RunOutcome) -> Vec<(&'static str, String)> {
        energy_csv(out).map(|text| ("energy.csv", text)).into_iter().collect()
    }
}
