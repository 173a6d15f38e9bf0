//! The study's numbers from its replica sets, pure functions of the results (tested without a
//! GPU):
//! - each setting's h/d mean ± SE, and its difference from the reference and from the base,
//!   paired (replica k against replica k: the same impact point) with the unpaired SE beside it;
//! - the observed order of convergence along a step axis, with a jackknife error, where the
//!   differences between neighbouring steps are resolved (beyond 2 SE) and monotone;
//! - the Pareto front of error against wall time, the cheapest setting whose error is below a
//!   target with 2-SE confidence, the cost model (steps × particles at the base's rate);
//! - resolution apart: the base's and the resolution settings' h/d against the largest
//!   resolution of the master-curve ladder at the same B.

use super::{Axis, SettingResult};
use crate::statistics::Moments;

/// A difference of means, paired and unpaired.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Paired {
    /// Replica pairs (indices present in both sets).
    pub n: usize,
    /// Mean of h/d(setting)_k − h/d(yardstick)_k.
    pub mean: f64,
    /// SE of that mean from the pairs' scatter.
    pub se_paired: f64,
    /// √(SE_a² + SE_b²): the SE the difference would have without pairing.
    pub se_unpaired: f64,
    /// `mean` over the yardstick's mean h/d.
    pub relative: f64,
    /// `se_paired` over the yardstick's mean h/d.
    pub relative_se: f64,
    /// |mean| > 2 se_paired.
    pub significant: bool,
}

/// The paired difference of two replica sets' h/d; `None` with fewer than two pairs or a
/// yardstick without a crater.
pub fn paired(a: &SettingResult, b: &SettingResult) -> Option<Paired> {
    let diffs: Vec<f64> = a
        .reps
        .iter()
        .filter_map(|ra| b.reps.iter().find(|rb| rb.index == ra.index).map(|rb| ra.h_over_d - rb.h_over_d))
        .collect();
    if diffs.len() < 2 {
        return None;
    }
    let ma = Moments::of(&a.reps.iter().map(|r| r.h_over_d).collect::<Vec<_>>());
    let mb = Moments::of(&b.reps.iter().map(|r| r.h_over_d).collect::<Vec<_>>());
    if !(mb.mean > 0.0) {
        return None;
    }
    let d = Moments::of(&diffs);
    Some(Paired {
        n: diffs.len(),
        mean: d.mean,
        se_paired: d.stderr,
        se_unpaired: (ma.stderr.powi(2) + mb.stderr.powi(2)).sqrt(),
        relative: d.mean / mb.mean,
        relative_se: d.stderr / mb.mean,
        significant: d.mean.abs() > 2.0 * d.stderr,
    })
}

/// One row of the study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    pub result: SettingResult,
    /// h/d over the replicas.
    pub h: Moments,
    pub front: Moments,
    pub settled: usize,
    pub vs_reference: Option<Paired>,
    pub vs_base: Option<Paired>,
    /// Largest energy error of the replicas (NaN with the absorbing layer).
    pub energy_error: f64,
    /// Means per replica.
    pub steps: f64,
    pub wall_s: f64,
    pub particle_steps_per_s: f64,
    pub particles: u64,
    /// Steps × particles at the base's particle-steps/s: the cost model's wall time.
    pub predicted_wall_s: Option<f64>,
    pub pareto: bool,
}

impl Row {
    pub fn ran(&self) -> bool {
        !self.result.reps.is_empty()
    }
}

/// The observed order along a step axis from three steps x1 > x2 > x3 of constant ratio.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Convergence {
    pub axis: Axis,
    pub values: [f64; 3],
    /// Paired means of h(x1) − h(x2) and h(x2) − h(x3), with their SEs.
    pub changes: [(f64, f64); 2],
    /// The order p (h(x) = h0 + C x^p) and its jackknife SE, or why none is given.
    pub order: std::result::Result<(f64, f64), String>,
}

/// The cheapest setting whose error is below a target with 2-SE confidence.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Recommendation {
    pub target: f64,
    pub row: Option<usize>,
}

/// How much the pairing shrinks the SE: se_unpaired / se_paired over the settings compared
/// with the reference.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct PairingGain {
    pub settings: usize,
    pub median: f64,
    pub min: f64,
    pub max: f64,
}

/// A point of the master-curve ladder (a row of its ladder.csv).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LadderPoint {
    pub particles_requested: u32,
    pub ball_particles: u32,
    pub b: f64,
    /// B/κ: what h/d is a function of.
    pub x: f64,
    pub h_over_d: f64,
    pub stderr: f64,
    pub replicas: u32,
}

/// The ladder's largest resolution at the base's x = B/κ (log–log between the two points
/// that bracket it, or the point itself within 1%).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LadderValue {
    pub ball_particles: u32,
    pub x: f64,
    pub h_over_d: f64,
    pub stderr: f64,
    /// The B of the ladder points it comes from.
    pub from_b: (f64, f64),
}

/// The study's resolution error: a row's h/d against the ladder value.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ResolutionError {
    pub row: usize,
    pub relative: f64,
    /// Combined SE of the two means (unpaired), relative.
    pub relative_se: f64,
}

/// The analysed study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Study {
    pub replicas: u32,
    /// The base's own step axis and value.
    pub base_step: Option<(Axis, f64)>,
    pub rows: Vec<Row>,
    pub base: Option<usize>,
    pub reference: Option<usize>,
    pub convergence: Vec<Convergence>,
    pub recommendations: Vec<Recommendation>,
    pub pairing: Option<PairingGain>,
    /// The base's B and B/κ (from its replicas).
    pub b: Option<f64>,
    pub x: Option<f64>,
    pub ladder: Option<LadderValue>,
    pub resolution: Vec<ResolutionError>,
}

/// Error targets of the recommendations.
pub const TARGETS: [f64; 3] = [0.02, 0.05, 0.10];

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// `base_step`: the base's own step axis and value (the base counts as a point of that axis);
/// `b`, `x`: the base's B and B/κ; `ladder`: the master-curve ladder's points (may be empty).
pub fn analyse(
    results: Vec<SettingResult>,
    replicas: u32,
    base_step: Option<(Axis, f64)>,
    b: Option<f64>,
    x: Option<f64>,
    ladder: &[LadderPoint],
) -> Study {
    let find = |axis: Axis| results.iter().position(|r| r.setting.axis == axis && !r.reps.is_empty());
    let (base, reference) = (find(Axis::Base), find(Axis::Reference));
    let base_rate = base.map(|i| mean(results[i].reps.iter().map(|r| r.particle_steps_per_s)));
    let mut rows: Vec<Row> = results
        .iter()
        .map(|r| {
            let hs: Vec<f64> = r.reps.iter().map(|x| x.h_over_d).collect();
            let steps = mean(r.reps.iter().map(|x| x.steps as f64));
            let particles = r.reps.first().map(|x| x.particles).unwrap_or(0);
            Row {
                result: r.clone(),
                h: Moments::of(&hs),
                front: Moments::of(&r.reps.iter().map(|x| x.front_over_d).collect::<Vec<_>>()),
                settled: r.reps.iter().filter(|x| x.settled).count(),
                vs_reference: reference.and_then(|i| paired(r, &results[i])),
                vs_base: base.and_then(|i| paired(r, &results[i])),
                energy_error: r.reps.iter().map(|x| x.energy_error).fold(f64::NAN, f64::max),
                steps,
                wall_s: mean(r.reps.iter().map(|x| x.wall_s)),
                particle_steps_per_s: mean(r.reps.iter().map(|x| x.particle_steps_per_s)),
                particles,
                predicted_wall_s: base_rate
                    .filter(|&q| q > 0.0 && !r.reps.is_empty())
                    .map(|q| steps * particles as f64 / q),
                pareto: false,
            }
        })
        .collect();
    // Candidates: every setting at the base's resolution compared with the reference.
    let candidates: Vec<usize> = (0..rows.len())
        .filter(|&i| Some(i) != reference && rows[i].result.setting.axis != Axis::Resolution)
        .filter(|&i| rows[i].vs_reference.is_some())
        .collect();
    let pts: Vec<(f64, f64)> =
        candidates.iter().map(|&i| (rows[i].wall_s, rows[i].vs_reference.unwrap().relative.abs())).collect();
    for k in pareto_front(&pts) {
        rows[candidates[k]].pareto = true;
    }
    let recommendations = TARGETS
        .iter()
        .map(|&target| Recommendation {
            target,
            row: candidates
                .iter()
                .copied()
                .filter(|&i| {
                    let p = rows[i].vs_reference.unwrap();
                    p.relative.abs() + 2.0 * p.relative_se < target
                })
                .min_by(|&a, &b| rows[a].wall_s.total_cmp(&rows[b].wall_s)),
        })
        .collect();
    let gains: Vec<f64> = candidates
        .iter()
        .filter_map(|&i| rows[i].vs_reference)
        .filter(|p| p.se_paired > 0.0 && p.se_unpaired.is_finite())
        .map(|p| p.se_unpaired / p.se_paired)
        .collect();
    let pairing = (!gains.is_empty()).then(|| {
        let mut g = gains.clone();
        g.sort_by(f64::total_cmp);
        let median = if g.len() % 2 == 1 { g[g.len() / 2] } else { 0.5 * (g[g.len() / 2 - 1] + g[g.len() / 2]) };
        PairingGain { settings: g.len(), median, min: g[0], max: g[g.len() - 1] }
    });
    let mut convergence = Vec::new();
    for axis in [Axis::AdaptiveStep, Axis::FixedStep] {
        convergence.extend(converge_axis(&results, base, base_step, axis));
    }
    let ladder_value = x.and_then(|x| ladder_at(ladder, x));
    let resolution = match ladder_value {
        Some(l) if l.h_over_d > 0.0 => (0..rows.len())
            .filter(|&i| Some(i) == base || rows[i].result.setting.axis == Axis::Resolution)
            .filter(|&i| rows[i].ran())
            .map(|i| ResolutionError {
                row: i,
                relative: (rows[i].h.mean - l.h_over_d) / l.h_over_d,
                relative_se: (rows[i].h.stderr.powi(2) + l.stderr.powi(2)).sqrt() / l.h_over_d,
            })
            .collect(),
        _ => Vec::new(),
    };
    Study {
        replicas,
        base_step,
        rows,
        base,
        reference,
        convergence,
        recommendations,
        pairing,
        b,
        x,
        ladder: ladder_value,
        resolution,
    }
}

/// Every triple of consecutive steps of constant ratio on `axis`, at the base's precision (the
/// base counts as a point of its own step axis).
fn converge_axis(
    results: &[SettingResult],
    base: Option<usize>,
    base_step: Option<(Axis, f64)>,
    axis: Axis,
) -> Vec<Convergence> {
    let base_value = base_step.filter(|(a, _)| *a == axis).map(|(_, v)| v);
    let mut pts: Vec<(f64, &SettingResult)> = results
        .iter()
        .filter(|r| r.setting.axis == axis && !r.reps.is_empty())
        .filter_map(|r| Some((r.setting.value?, r)))
        .collect();
    if let (Some(i), Some(v)) = (base, base_value) {
        pts.push((v, &results[i]));
    }
    pts.sort_by(|a, b| b.0.total_cmp(&a.0));
    pts.dedup_by(|a, b| a.0 == b.0);
    let mut out = Vec::new();
    for w in pts.windows(3) {
        let r = w[0].0 / w[1].0;
        if !(r > 1.0) || ((w[1].0 / w[2].0) / r - 1.0).abs() > 0.02 {
            continue;
        }
        out.push(order_of([w[0].0, w[1].0, w[2].0], [w[0].1, w[1].1, w[2].1], axis));
    }
    out
}

/// The order from three replica sets along an axis, paired replica by replica.
pub fn order_of(values: [f64; 3], sets: [&SettingResult; 3], axis: Axis) -> Convergence {
    let idx: Vec<u32> = sets[0]
        .reps
        .iter()
        .map(|r| r.index)
        .filter(|k| sets[1..].iter().all(|s| s.reps.iter().any(|r| r.index == *k)))
        .collect();
    let h = |s: &SettingResult, k: u32| s.reps.iter().find(|r| r.index == k).map(|r| r.h_over_d).unwrap_or(f64::NAN);
    let d1: Vec<f64> = idx.iter().map(|&k| h(sets[0], k) - h(sets[1], k)).collect();
    let d2: Vec<f64> = idx.iter().map(|&k| h(sets[1], k) - h(sets[2], k)).collect();
    let (m1, m2) = (Moments::of(&d1), Moments::of(&d2));
    let changes = [(m1.mean, m1.stderr), (m2.mean, m2.stderr)];
    let r = values[0] / values[1];
    let order = if idx.len() < 3 {
        Err(format!("{} replica pairs: too few for an order and its error", idx.len()))
    } else if !(m1.mean.abs() > 2.0 * m1.stderr) || !(m2.mean.abs() > 2.0 * m2.stderr) {
        Err("a change between neighbouring steps is within 2 SE of zero: the data do not resolve an order".into())
    } else if m1.mean.signum() != m2.mean.signum() {
        Err("the changes have opposite signs: not a monotone convergence".into())
    } else {
        let p = |a: f64, b: f64| (a / b).ln() / r.ln();
        let p_all = p(m1.mean, m2.mean);
        // Jackknife over the replica pairs.
        let n = idx.len();
        let loo: Vec<f64> = (0..n)
            .map(|j| {
                let sub = |d: &[f64]| (d.iter().sum::<f64>() - d[j]) / (n - 1) as f64;
                p(sub(&d1), sub(&d2))
            })
            .collect();
        let lm = loo.iter().sum::<f64>() / n as f64;
        let se = ((n - 1) as f64 / n as f64 * loo.iter().map(|x| (x - lm).powi(2)).sum::<f64>()).sqrt();
        if p_all.is_finite() && se.is_finite() {
            Ok((p_all, se))
        } else {
            Err("a leave-one-out estimate changes sign: no finite order".into())
        }
    };
    Convergence { axis, values, changes, order }
}

/// The ladder's largest resolution at `x` = B/κ: the point within 1% of it, or log–log between
/// the points that bracket it (its SE carried linearly in log space).
pub fn ladder_at(points: &[LadderPoint], x: f64) -> Option<LadderValue> {
    let n = points.iter().filter(|p| p.h_over_d > 0.0).map(|p| p.ball_particles).max()?;
    let mut at: Vec<&LadderPoint> = points.iter().filter(|p| p.ball_particles == n && p.h_over_d > 0.0).collect();
    at.sort_by(|a, b| a.x.total_cmp(&b.x));
    if let Some(p) = at.iter().find(|p| (p.x / x - 1.0).abs() < 0.01) {
        return Some(LadderValue { ball_particles: n, x, h_over_d: p.h_over_d, stderr: p.stderr, from_b: (p.b, p.b) });
    }
    let hi = at.iter().position(|p| p.x > x)?;
    if hi == 0 {
        return None;
    }
    let (p, q) = (at[hi - 1], at[hi]);
    let t = (x.ln() - p.x.ln()) / (q.x.ln() - p.x.ln());
    let ln_h = (1.0 - t) * p.h_over_d.ln() + t * q.h_over_d.ln();
    let h = ln_h.exp();
    let rel_se = (((1.0 - t) * p.stderr / p.h_over_d).powi(2) + (t * q.stderr / q.h_over_d).powi(2)).sqrt();
    Some(LadderValue { ball_particles: n, x, h_over_d: h, stderr: h * rel_se, from_b: (p.b, q.b) })
}

/// The ladder's points from its ladder.csv (the plate-check and unusable rows left out).
pub fn parse_ladder_csv(text: &str) -> std::result::Result<Vec<LadderPoint>, String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("an empty file")?.split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or(format!("no column `{name}`"));
    let (pr, bp, bb, xx, h, se, rep, check, usable) = (
        col("particles_requested")?,
        col("ball_particles")?,
        col("B")?,
        col("x_B_over_kappa")?,
        col("h_over_d_settled")?,
        col("h_over_d_stderr")?,
        col("replicas_settled")?,
        col("plate_check")?,
        col("usable")?,
    );
    let mut out = Vec::new();
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let get = |c: usize| f.get(c).copied().ok_or(format!("line {}: too few fields", i + 2));
        let numf = |c: usize| -> std::result::Result<f64, String> {
            get(c)?.parse::<f64>().map_err(|_| format!("line {}: `{}` is not a number", i + 2, get(c).unwrap_or("")))
        };
        if get(check)? == "true" || get(usable)? != "true" {
            continue;
        }
        out.push(LadderPoint {
            particles_requested: numf(pr)? as u32,
            ball_particles: numf(bp)? as u32,
            b: numf(bb)?,
            x: numf(xx)?,
            h_over_d: numf(h)?,
            stderr: numf(se)?,
            replicas: numf(rep)? as u32,
        });
    }
    Ok(out)
}

/// Indices of the points (seconds, error) that no other point beats in both (ties kept once).
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..points.len()).collect();
    order.sort_by(|&a, &b| points[a].0.total_cmp(&points[b].0).then(points[a].1.total_cmp(&points[b].1)));
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for i in order {
        if points[i].1 < best {
            best = points[i].1;
            front.push(i);
        }
    }
    front
}

#[cfg(test)]
mod tests {
    use super::super::{Rep, Setting};
    use super::*;

    fn set(axis: Axis, value: Option<f64>, label: &str, h: &[f64], wall: f64) -> SettingResult {
        SettingResult {
            setting: Setting { label: label.into(), axis, value, overrides: vec![] },
            b: Some(15.0),
            kappa: Some(0.03),
            reps: h
                .iter()
                .enumerate()
                .map(|(k, &h)| Rep {
                    index: k as u32,
                    h_over_d: h,
                    front_over_d: h + 0.1,
                    settled: true,
                    energy_error: f64::NAN,
                    steps: 1000,
                    simulated_us: 300.0,
                    wall_s: wall,
                    particle_steps_per_s: 1e6,
                    particles: 25_000,
                    ran: true,
                })
                .collect(),
            failure: None,
        }
    }

    #[test]
    fn pareto_front_keeps_only_undominated_points() {
        let pts = [(10.0, 0.20), (20.0, 0.05), (15.0, 0.30), (40.0, 0.01), (30.0, 0.06), (50.0, 0.01)];
        let mut f = pareto_front(&pts);
        f.sort();
        assert_eq!(f, vec![0, 1, 3]);
        assert!(pareto_front(&[]).is_empty());
    }

    #[test]
    fn pairing_cancels_the_shared_impact_point_scatter() {
        // Replica k of both sets shares a large offset (the impact point); the setting adds a
        // constant 0.02 plus a small noise. Paired SE is far below the unpaired one.
        let common = [0.70, 0.90, 0.80, 1.00, 0.75, 0.95];
        let noise = [0.001, -0.002, 0.0015, 0.0, -0.001, 0.0005];
        let r: Vec<f64> = common.to_vec();
        let a: Vec<f64> = common.iter().zip(noise).map(|(c, n)| c + 0.02 + n).collect();
        let p = paired(&set(Axis::Base, None, "a", &a, 1.0), &set(Axis::Reference, None, "r", &r, 1.0)).unwrap();
        assert_eq!(p.n, 6);
        assert!((p.mean - 0.02).abs() < 1e-3, "{p:?}");
        assert!(p.significant && p.se_unpaired > 20.0 * p.se_paired, "{p:?}");
        assert!((p.relative - p.mean / (r.iter().sum::<f64>() / 6.0)).abs() < 1e-12);
        // One pair is not enough for an error.
        assert!(paired(&set(Axis::Base, None, "a", &a[..1], 1.0), &set(Axis::Reference, None, "r", &r, 1.0)).is_none());
    }

    #[test]
    fn the_order_is_recovered_with_an_error_and_noise_gives_none() {
        // h_k(x) = h0_k + 3 x^2 per replica: order 2, the replicas' own scatter cancels.
        let h0 = [0.5, 0.6, 0.55, 0.65];
        let at = |x: f64| h0.iter().map(|h| h + 3.0 * x * x + 1e-5 * h).collect::<Vec<f64>>();
        let s1 = set(Axis::AdaptiveStep, Some(0.08), "adaptive step 0.08 a", &at(0.08), 1.0);
        let s2 = set(Axis::Base, None, "base (300 ball, adaptive 0.04 a, truncated 2.1a, f32)", &at(0.04), 2.0);
        let s3 = set(Axis::AdaptiveStep, Some(0.02), "adaptive step 0.02 a", &at(0.02), 4.0);
        let study =
            analyse(vec![s2.clone(), s1.clone(), s3.clone()], 4, Some((Axis::AdaptiveStep, 0.04)), None, None, &[]);
        assert_eq!(study.convergence.len(), 1);
        let (p, se) = study.convergence[0].order.clone().expect("a resolved order");
        assert!((p - 2.0).abs() < 1e-3 && se < 0.01, "{p} ± {se}");
        // Noise only: no order, and the reason says so.
        let noisy = |v: [f64; 4]| v.to_vec();
        let c = order_of(
            [0.08, 0.04, 0.02],
            [
                &set(Axis::AdaptiveStep, Some(0.08), "", &noisy([0.5, 0.6, 0.55, 0.7]), 1.0),
                &set(Axis::AdaptiveStep, Some(0.04), "", &noisy([0.6, 0.5, 0.6, 0.6]), 1.0),
                &set(Axis::AdaptiveStep, Some(0.02), "", &noisy([0.55, 0.62, 0.5, 0.64]), 1.0),
            ],
            Axis::AdaptiveStep,
        );
        assert!(c.order.unwrap_err().contains("within 2 SE"));
    }

    #[test]
    fn the_recommendation_needs_the_error_below_target_at_two_se() {
        let r = set(Axis::Reference, None, "ref", &[1.0, 1.1, 0.9, 1.0], 10.0);
        // 3% off, tight: below 5% with confidence, not below 2%.
        let a = set(Axis::AdaptiveStep, Some(0.04), "a", &[1.03, 1.133, 0.927, 1.03], 2.0);
        // 1% off but loose (paired SE about 5%): not below 10% at 2 SE.
        let b = set(Axis::AdaptiveStep, Some(0.08), "b", &[1.10, 1.02, 0.99, 0.93], 1.0);
        let s = analyse(vec![a, b, r], 3, None, None, None, &[]);
        let rec = |t: f64| s.recommendations.iter().find(|x| x.target == t).unwrap().row;
        assert_eq!(rec(0.02), None);
        assert_eq!(rec(0.05), Some(0));
        assert_eq!(rec(0.10), Some(0), "b is cheaper but its 2-SE bound is above 10%");
        // b is cheaper and closer on its mean: it alone is on the front (the reference never is).
        assert!(!s.rows[0].pareto && s.rows[1].pareto && !s.rows[2].pareto);
        let g = s.pairing.unwrap();
        assert_eq!(g.settings, 2);
    }

    #[test]
    fn the_ladder_value_is_interpolated_log_log_at_the_largest_resolution() {
        let p = |n: u32, b: f64, h: f64| LadderPoint {
            particles_requested: n,
            ball_particles: n,
            b,
            x: b / 0.03,
            h_over_d: h,
            stderr: 0.01 * h,
            replicas: 4,
        };
        let pts = [p(300, 15.0, 0.8), p(959, 10.0, 0.6), p(959, 15.0, 1.0), p(959, 40.0, 1.8)];
        let v = ladder_at(&pts, 15.05 / 0.03).unwrap();
        assert_eq!((v.ball_particles, v.h_over_d), (959, 1.0));
        let v = ladder_at(&pts, 20.0 / 0.03).unwrap();
        let t = (20f64.ln() - 15f64.ln()) / (40f64.ln() - 15f64.ln());
        assert!((v.h_over_d.ln() - ((1.0 - t) * 1f64.ln() + t * 1.8f64.ln())).abs() < 1e-12);
        assert_eq!(v.from_b, (15.0, 40.0));
        assert!(ladder_at(&pts, 5.0 / 0.03).is_none(), "outside the ladder's B: no value");
        let csv = "particles_requested,ball_particles,plate_particles,plate_width_d,plate_thickness_d,plate_check,B,x_B_over_kappa,kappa,speed_m_s,replicas,replicas_settled,h_over_d_settled,h_over_d_stderr,h_over_d_std,max_h_over_d,front_over_d,energy_over_cohesive,steps_per_replica,wall_s_per_replica,usable\n1000,959,76880,4,2.5,false,15,500,0.03,1036.5,4,4,0.978,0.009,0.018,1,1,0.4,2000,1000,true\n1000,959,266000,6,3.75,true,40,1333,0.03,1692,4,4,1.6,0.02,0.04,1.7,1.7,0.3,3000,4000,true\n";
        let pts = parse_ladder_csv(csv).unwrap();
        assert_eq!(pts.len(), 1, "the plate check is left out");
        assert_eq!((pts[0].ball_particles, pts[0].h_over_d, pts[0].replicas), (959, 0.978, 4));
        assert!(parse_ladder_csv("a,b\n1,2\n").unwrap_err().contains("particles_requested"));
    }
}
