//! `temperature`: on sample steps, the plate's thermal kinetic energy per particle in its own
//! (centre-of-mass) frame, the observable that tells whether a plate heats through. Over the
//! plate particles (not the ball, not escaped ones) the pass sums v and v^2 and counts them
//! (per-workgroup partials, added in a fixed order); the host forms
//! (sum v^2 - |sum v|^2 / N) / (2 N), in E per particle (m = 1). Coherent wave motion counts
//! as well as heat: the figure is the plate's kinetic energy apart from its drift.

use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};

pub fn register(b: &mut Builder<'_>, partials: u64) {
    b.buffer("thermal_partials", 16 * partials, BufferKind::Storage, None);
    b.buffer("thermal_count_partials", 16 * partials, BufferKind::Storage, None);
    b.buffer("thermal_total", 16, BufferKind::Storage, None);
    b.buffer("thermal_count_total", 16, BufferKind::Storage, None);
    let pass = b.pass(
        "plate_thermal",
        "plate_thermal",
        &["params", "pos", "vel", "thermal_partials", "thermal_count_partials"],
        Dispatch::Particles,
    );
    let sum = b.pass(
        "sum_partials4 (temperature)",
        "sum_partials4",
        &["thermal_partials", "thermal_total"],
        Dispatch::Single,
    );
    let count = b.pass(
        "sum_partials4 (temperature count)",
        "sum_partials4",
        &["thermal_count_partials", "thermal_count_total"],
        Dispatch::Single,
    );
    b.at(Stage::Sample, pass);
    b.at(Stage::Sample, sum);
    b.at(Stage::Sample, count);
    b.read_on_sample("thermal_total");
    b.read_on_sample("thermal_count_total");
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
