//! `energy`: kinetic energy of all particles and potential energy of those in the grid, as
//! GPU partial sums on sample steps (every `measure.sample_every` steps), added up in a fixed
//! order. Read back as `energy_total`; the run writes `energy.csv`.

use crate::sim::buffers::{self as buf, Buf};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};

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
}
