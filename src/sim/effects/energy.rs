//! `energy`: kinetic energy of all particles and potential energy of those in the grid, as
//! GPU partial sums on sample steps (every `measure.sample_every` steps), added up in a fixed
//! order. Read back as `energy_total`; the run writes `energy.csv`.

use crate::sim::plan::{Builder, BufferKind, Dispatch, Stage};

pub fn register(b: &mut Builder<'_>, partials: u64) {
    b.buffer("energy_partials", 8 * partials, BufferKind::Storage, None);
    b.buffer("energy_total", 8, BufferKind::Storage, None);
    let terms = b.pass(
        "energy_terms",
        "energy_terms",
        &["params", "cell_start", "pos_sorted", "vel", "energy_partials"],
        Dispatch::Particles,
    );
    let sum = b.pass("sum_partials (energy)", "sum_partials", &["energy_partials", "energy_total"], Dispatch::Single);
    b.at(Stage::Sample, terms);
    b.at(Stage::Sample, sum);
    b.read_on_sample("energy_total");
}
