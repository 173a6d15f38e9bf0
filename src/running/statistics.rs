//! The statistics of a replica set, apart from running it: each replica's result, the mean,
//! standard deviation and standard error of the final h/d and front/d over the replicas, and
//! the band over time. Below `replicas` (which runs them), `report` (which writes them) and
//! `interop` (which forms them from dumps), so that none of those needs another.

use std::path::{Path, PathBuf};

use crate::run::{DepthSample, ReplicaStats, RunOutcome, StopReason, Summary};

/// One replica's result: its summary and depth samples (those of a reused replica are read
/// back from its depth.csv, so only the depth.csv columns are filled).
#[derive(Debug, Clone)]
pub struct ReplicaRun {
    pub index: u32,
    pub summary: Summary,
    pub samples: Vec<DepthSample>,
    /// The whole outcome of a replica run now (None when reused).
    pub outcome: Option<RunOutcome>,
    pub reused: bool,
}

/// One row of the band over time: the replicas' depth curves interpolated to a common time
/// (a replica that has stopped holds its last value).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct BandRow {
    pub time_us: f64,
    /// Replicas still running at this time (the others hold their final value).
    pub running: u32,
    pub h_over_d: Moments,
    pub front_over_d: Moments,
    /// Means of the other depth.csv columns.
    pub depth_raw_mm: f64,
    pub surface_z_mm: f64,
    pub escaped: f64,
    pub steps: f64,
}

/// Mean, sample standard deviation, standard error, minimum and maximum of a set of values
/// (std and stderr are 0 for a single value).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Moments {
    pub mean: f64,
    pub std: f64,
    pub stderr: f64,
    pub min: f64,
    pub max: f64,
}

impl Moments {
    pub fn of(v: &[f64]) -> Self {
        let n = v.len();
        if n == 0 {
            return Self { mean: f64::NAN, std: f64::NAN, stderr: f64::NAN, min: f64::NAN, max: f64::NAN };
        }
        let mean = v.iter().sum::<f64>() / n as f64;
        let std = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() } else { 0.0 };
        Self {
            mean,
            std,
            stderr: std / (n as f64).sqrt(),
            min: v.iter().copied().fold(f64::INFINITY, f64::min),
            max: v.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        }
    }
}

/// A finished set of replicas.
#[derive(Debug, Clone)]
pub struct ReplicaSet {
    /// The set's summary: the single-run fields hold the replica means (see
    /// [`Summary::replicas`]), `replicas` the statistics.
    pub summary: Summary,
    pub runs: Vec<ReplicaRun>,
    pub band: Vec<BandRow>,
}

impl ReplicaSet {
    pub fn stats(&self) -> &ReplicaStats {
        self.summary.replicas.as_ref().expect("a replica set has statistics")
    }
}

/// A replica's folder inside a set's folder: `replicas/NN`.
pub fn replica_dir(dir: &Path, k: u32) -> PathBuf {
    dir.join("replicas").join(format!("{k:02}"))
}

/// The statistics and band of finished replicas (at least one). `scene_warnings` are the
/// scene's own warnings (said once; the replicas' other warnings are prefixed with their index).
pub fn combine(runs: Vec<ReplicaRun>, seed: u64, scene_warnings: &[String]) -> ReplicaSet {
    let n = runs.len();
    let hd: Vec<f64> = runs.iter().map(|r| r.summary.h_over_d).collect();
    let fd: Vec<f64> = runs.iter().map(|r| r.summary.front_over_d).collect();
    let mx: Vec<f64> = runs.iter().map(|r| r.summary.max_h_over_d).collect();
    let (h, f, m) = (Moments::of(&hd), Moments::of(&fd), Moments::of(&mx));
    let some = |x: f64| (n > 1).then_some(x);
    let mut stats = ReplicaStats {
        replicas: n as u32,
        seed,
        replicas_settled: runs.iter().filter(|r| r.summary.settled).count() as u32,
        h_over_d_mean: h.mean,
        h_over_d_std: some(h.std),
        h_over_d_stderr: some(h.stderr),
        replica_h_over_d: hd,
        front_over_d_mean: f.mean,
        front_over_d_std: some(f.std),
        front_over_d_stderr: some(f.stderr),
        replica_front_over_d: fd,
        max_h_over_d_mean: m.mean,
        max_h_over_d_stderr: some(m.stderr),
        replica_settled: runs.iter().map(|r| r.summary.settled).collect(),
        replica_offsets_a: runs.iter().map(|r| r.summary.impact_offset_a).collect(),
        replica_wall_s: runs.iter().map(|r| r.summary.wall_s).collect(),
        crater_length_d_stderr: None,
        crater_width_d_stderr: None,
        axis_h_over_d_stderr: None,
        ricochet_mass_fraction_stderr: None,
        ricochet_momentum_fraction_stderr: None,
    };
    let mean = |f: &dyn Fn(&Summary) -> f64| runs.iter().map(|r| f(&r.summary)).sum::<f64>() / n as f64;
    let first = &runs[0].summary;
    let mut summary = first.clone();
    if n > 1 {
        let d = first.ball_diameter_mm;
        summary.depth_mm = h.mean * d;
        summary.h_over_d = h.mean;
        summary.h_over_l = summary.length_diameters.map(|l| h.mean / l);
        summary.front_mm = f.mean * d;
        summary.front_over_d = f.mean;
        summary.max_h_over_d = m.mean;
        summary.max_depth_mm = m.mean * d;
        summary.max_depth_us = mean(&|s| s.max_depth_us);
        summary.escaped = mean(&|s| s.escaped as f64).round() as u32;
        summary.steps = runs.iter().map(|r| r.summary.steps).sum();
        summary.simulated_us = runs.iter().map(|r| r.summary.simulated_us).fold(0.0, f64::max);
        summary.wall_s = runs.iter().map(|r| r.summary.wall_s).sum();
        let particle_steps: f64 = runs.iter().map(|r| r.summary.particle_steps_per_s * r.summary.wall_s).sum();
        summary.particle_steps_per_s = particle_steps / summary.wall_s.max(1e-12);
        summary.settled = runs.iter().all(|r| r.summary.settled);
        summary.stop_reason = runs
            .iter()
            .map(|r| r.summary.stop_reason)
            .find(|&s| s != StopReason::Settled)
            .unwrap_or(StopReason::Settled);
        summary.plateau_from_us =
            if summary.settled { runs.iter().filter_map(|r| r.summary.plateau_from_us).reduce(f64::max) } else { None };
        let all: Vec<&Summary> = runs.iter().map(|r| &r.summary).collect();
        for e in first.effects.iter().filter_map(|name| crate::sim::effects::named(name)) {
            e.descriptor().over_replicas(&all, &mut summary);
        }
        summary.impact_offset_a = [0.0, 0.0];
        oblique_means(&all, &mut summary, &mut stats);
        let mut warnings: Vec<String> = scene_warnings.to_vec();
        for r in &runs {
            for w in r.summary.warnings.iter().filter(|w| !scene_warnings.contains(w)) {
                warnings.push(format!("replica {}: {w}", r.index));
            }
        }
        summary.warnings = warnings;
    }
    summary.replicas = Some(stats);
    let band = band(&runs);
    ReplicaSet { summary, runs, band }
}

/// The means over the replicas of the floor map's and the ricochet's figures into `summary`
/// and their standard errors into `stats` (for the figures every replica has).
fn oblique_means(all: &[&Summary], summary: &mut Summary, stats: &mut ReplicaStats) {
    let moments = |f: &dyn Fn(&Summary) -> Option<f64>| -> Option<Moments> {
        let v: Option<Vec<f64>> = all.iter().map(|s| f(s)).collect();
        v.map(|v| Moments::of(&v))
    };
    let put = |get: fn(&Summary) -> Option<f64>, mean: &mut Option<f64>, stderr: &mut Option<f64>| {
        if let Some(m) = moments(&get) {
            (*mean, *stderr) = (Some(m.mean), Some(m.stderr));
        }
    };
    put(|s| s.crater_length_d, &mut summary.crater_length_d, &mut stats.crater_length_d_stderr);
    put(|s| s.crater_width_d, &mut summary.crater_width_d, &mut stats.crater_width_d_stderr);
    put(|s| s.axis_h_over_d, &mut summary.axis_h_over_d, &mut stats.axis_h_over_d_stderr);
    put(|s| s.ricochet_mass_fraction, &mut summary.ricochet_mass_fraction, &mut stats.ricochet_mass_fraction_stderr);
    put(
        |s| s.ricochet_momentum_fraction,
        &mut summary.ricochet_momentum_fraction,
        &mut stats.ricochet_momentum_fraction_stderr,
    );
    if let (Some(x), Some(y)) = (moments(&|s| s.deepest_at_d.map(|p| p[0])), moments(&|s| s.deepest_at_d.map(|p| p[1])))
    {
        summary.deepest_at_d = Some([x.mean, y.mean]);
    }
}

/// A replica's value of a column at time t: linear between samples, its last value after its
/// last sample.
fn at(samples: &[DepthSample], t: f64, f: impl Fn(&DepthSample) -> f64) -> f64 {
    let i = samples.partition_point(|s| s.time_us <= t);
    if i == 0 {
        return f(&samples[0]);
    }
    if i >= samples.len() {
        return f(&samples[samples.len() - 1]);
    }
    let (a, b) = (&samples[i - 1], &samples[i]);
    let w = if b.time_us > a.time_us { (t - a.time_us) / (b.time_us - a.time_us) } else { 1.0 };
    f(a) + w * (f(b) - f(a))
}

/// The band over time: on the first replica's sample interval (its median), from 0 to the
/// longest replica's end.
pub fn band(runs: &[ReplicaRun]) -> Vec<BandRow> {
    let runs: Vec<&ReplicaRun> = runs.iter().filter(|r| !r.samples.is_empty()).collect();
    let Some(first) = runs.first() else { return Vec::new() };
    let mut dts: Vec<f64> =
        first.samples.windows(2).map(|w| w[1].time_us - w[0].time_us).filter(|d| *d > 0.0).collect();
    dts.sort_by(|a, b| a.total_cmp(b));
    let end = runs.iter().map(|r| r.samples.last().map_or(0.0, |s| s.time_us)).fold(0.0, f64::max);
    let dt = dts.get(dts.len() / 2).copied().unwrap_or(end.max(1e-9));
    let steps = ((end / dt).ceil() as usize).min(1_000_000);
    (0..=steps)
        .map(|i| {
            let t = (i as f64 * dt).min(end);
            let col = |f: &dyn Fn(&DepthSample) -> f64| runs.iter().map(|r| at(&r.samples, t, f)).collect::<Vec<f64>>();
            let mean = |f: &dyn Fn(&DepthSample) -> f64| Moments::of(&col(f)).mean;
            BandRow {
                time_us: t,
                running: runs.iter().filter(|r| r.samples.last().is_some_and(|s| s.time_us >= t)).count() as u32,
                h_over_d: Moments::of(&col(&|s| s.h_over_d)),
                front_over_d: Moments::of(&col(&|s| s.front_over_d)),
                depth_raw_mm: mean(&|s| s.depth_raw_mm),
                surface_z_mm: mean(&|s| s.surface_z_mm),
                escaped: mean(&|s| s.escaped as f64),
                steps: mean(&|s| s.steps as f64),
            }
        })
        .collect()
}
