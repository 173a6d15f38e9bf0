//! `energy`: kinetic energy of all particles and potential energy of those in the grid, as
//! GPU partial sums on sample steps (every `measure.sample_every` steps), added up in a fixed
//! order. Read back as `energy_total`; the run writes `energy.csv`.

use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};

pub fn register(b: &mut Builder<'_>, partials: u64) {
    b.buffer("energy_partials", 8 * partials, BufferKind::Storage, None);
    b.buffer("energy_total", 8, BufferKind::Storage, None);
    // With a neighbour list the sorted positions are those of the last build: sum over the
    // lists at the current positions instead.
    let terms = if b.sys.skin > 0.0 {
        b.pass(
            "energy_terms_list",
            "energy_terms_list",
            &[
                "params",
                "cell_start",
                "sorted",
                "pos_sorted",
                "pos_ref",
                "vel",
                "nl_count",
                "nl_base",
                "nl_mask",
                "energy_partials",
            ],
            Dispatch::Clusters,
        )
    } else {
        b.pass(
            "energy_terms",
            "energy_terms",
            &["params", "cell_start", "pos_sorted", "vel", "energy_partials"],
            Dispatch::Particles,
        )
    };
    let sum = b.pass("sum_partials (energy)", "sum_partials", &["energy_partials", "energy_total"], Dispatch::Single);
    b.at(Stage::Sample, terms);
    b.at(Stage::Sample, sum);
    b.read_on_sample("energy_total");
}

/// The `energy` effect's [`super::Descriptor`]: kinetic and potential energy on sample steps.
pub struct Energy;

impl super::Descriptor for Energy {
    fn name(&self) -> &'static str {
        "energy"
    }

    fn register(&self, b: &mut Builder<'_>, partials: u64) {
        register(b, partials)
    }
}
