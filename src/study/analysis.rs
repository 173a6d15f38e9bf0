//! The study's numbers from its runs: each setting's error against the reference, Richardson
//! extrapolation along an axis, the Pareto front of error against wall time, and the cheapest
//! setting for each error target. Pure functions of the results (tested without a GPU).

use super::{Axis, RunResult};

/// One row of the study: a setting, its figures, and its error against the reference.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Row {
    pub result: RunResult,
    /// |h/d - h/d_ref| / h/d_ref; 0 for the reference, `None` for a failed run (or without a
    /// finished reference).
    pub error: Option<f64>,
    /// Whether the setting is on the Pareto front of (wall time, error).
    pub pareto: bool,
}

/// A Richardson-style estimate along one axis.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Extrapolation {
    pub axis: Axis,
    /// The three axis values used, coarsest first (the step or the particle size).
    pub values: [f64; 3],
    pub h_over_d: [f64; 3],
    /// Observed order of convergence in the axis value.
    pub order: f64,
    /// h/d extrapolated to a zero step (or zero particle size).
    pub extrapolated: f64,
}

/// The cheapest setting reaching an error target.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Recommendation {
    /// Relative error target, e.g. 0.01.
    pub target: f64,
    /// Index into the rows, or `None` when no setting (other than the reference) reaches it.
    pub row: Option<usize>,
}

/// The analysed study.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Study {
    pub rows: Vec<Row>,
    pub reference: Option<usize>,
    pub extrapolations: Vec<Extrapolation>,
    pub recommendations: Vec<Recommendation>,
    /// The rounding scatter, when the study has both the base and a precision run. They differ
    /// only in floating-point rounding, so this is how far the chaotic dynamics alone move the
    /// result; smaller differences between settings are noise.
    pub scatter: Option<Scatter>,
}

/// h/d of the base and of the run that changes only the precision, and
/// |h/d(other) − h/d(base)| / h/d(base).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Scatter {
    pub base: f64,
    pub other: f64,
    pub relative: f64,
}

/// Error targets of the recommendation.
pub const TARGETS: [f64; 3] = [0.01, 0.05, 0.10];

pub fn analyse(results: Vec<RunResult>) -> Study {
    let reference = results.iter().position(|r| r.setting.axis == Axis::Reference && r.outcome.is_some());
    let ref_hd = reference.and_then(|i| results[i].outcome.as_ref()).map(|m| m.h_over_d);
    let mut rows: Vec<Row> = results
        .into_iter()
        .map(|r| {
            let error = match (&r.outcome, ref_hd) {
                (Some(m), Some(h)) if h != 0.0 => Some((m.h_over_d - h).abs() / h.abs()),
                _ => None,
            };
            Row { result: r, error, pareto: false }
        })
        .collect();
    // The reference is the yardstick: it is on no front and recommended for no target.
    let candidates: Vec<(usize, f64, f64)> = rows
        .iter()
        .enumerate()
        .filter(|(i, _)| Some(*i) != reference)
        .filter_map(|(i, r)| Some((i, r.result.outcome.as_ref()?.wall_s, r.error?)))
        .collect();
    for i in pareto_front(&candidates.iter().map(|&(_, t, e)| (t, e)).collect::<Vec<_>>()) {
        rows[candidates[i].0].pareto = true;
    }
    let recommendations = TARGETS
        .iter()
        .map(|&target| Recommendation {
            target,
            row: candidates
                .iter()
                .filter(|&&(_, _, e)| e <= target)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|&(i, _, _)| i),
        })
        .collect();
    let extrapolations = [Axis::Resolution, Axis::AdaptiveStep, Axis::FixedStep]
        .into_iter()
        .filter_map(|axis| extrapolate_axis(&rows, axis))
        .collect();
    let hd_of = |axis: Axis| {
        rows.iter().find(|r| r.result.setting.axis == axis).and_then(|r| r.result.outcome.as_ref()).map(|m| m.h_over_d)
    };
    let scatter = match (hd_of(Axis::Base), hd_of(Axis::Precision)) {
        (Some(base), Some(other)) if base > 0.0 => Some(Scatter { base, other, relative: (other - base).abs() / base }),
        _ => None,
    };
    Study { rows, reference, extrapolations, recommendations, scatter }
}

impl Extrapolation {
    /// The smallest relative change between neighbouring values of the sequence.
    pub fn smallest_change(&self) -> f64 {
        let h = self.h_over_d;
        ((h[0] - h[1]).abs() / h[1].abs()).min((h[1] - h[2]).abs() / h[2].abs())
    }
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

/// Richardson extrapolation from three values h(x) at x1 > x2 > x3 with a constant ratio
/// r = x1/x2 = x2/x3: h(x) = h0 + C x^p gives p = ln((h1 - h2)/(h2 - h3)) / ln r and
/// h0 = h3 - (h2 - h3)/(r^p - 1). `None` unless the differences have one sign (monotone
/// convergence) and 0.5 <= p <= 6 (outside that the three values are noise, not a trend).
pub fn richardson(x: [f64; 3], h: [f64; 3]) -> Option<(f64, f64)> {
    let r = x[0] / x[1];
    if !(r > 1.0) || ((x[1] / x[2]) / r - 1.0).abs() > 0.02 {
        return None;
    }
    let (d1, d2) = (h[0] - h[1], h[1] - h[2]);
    if d1 == 0.0 || d2 == 0.0 || d1.signum() != d2.signum() {
        return None;
    }
    let p = (d1 / d2).ln() / r.ln();
    if !(0.5..=6.0).contains(&p) {
        return None;
    }
    Some((p, h[2] - d2 / (r.powf(p) - 1.0)))
}

/// The extrapolation along `axis` from its three finest settings (the base counts as a point
/// of every axis), if they form a geometric sequence. For the resolution the axis value is
/// the particle size N^(-1/3).
fn extrapolate_axis(rows: &[Row], axis: Axis) -> Option<Extrapolation> {
    let base = rows.iter().find(|r| r.result.setting.axis == Axis::Base)?;
    let value = |r: &Row| -> Option<f64> {
        let s = &r.result.setting;
        match axis {
            Axis::Resolution => Some((s.particles as f64).powf(-1.0 / 3.0)),
            Axis::AdaptiveStep => match s.integrator {
                crate::scene::Integrator::Adaptive { max_displacement, .. } => Some(max_displacement),
                _ => None,
            },
            Axis::FixedStep => match s.integrator {
                crate::scene::Integrator::Fixed { step_fraction } => Some(step_fraction),
                _ => None,
            },
            _ => None,
        }
    };
    let mut pts: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.result.setting.axis == axis || std::ptr::eq(*r, base))
        .filter_map(|r| Some((value(r)?, r.result.outcome.as_ref()?.h_over_d)))
        .collect();
    pts.sort_by(|a, b| b.0.total_cmp(&a.0));
    pts.dedup_by(|a, b| a.0 == b.0);
    if pts.len() < 3 {
        return None;
    }
    let p = &pts[pts.len() - 3..];
    let (x, h) = ([p[0].0, p[1].0, p[2].0], [p[0].1, p[1].1, p[2].1]);
    let (order, extrapolated) = richardson(x, h)?;
    Some(Extrapolation { axis, values: x, h_over_d: h, order, extrapolated })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pareto_front_keeps_only_undominated_points() {
        // (seconds, error)
        let pts = [(10.0, 0.20), (20.0, 0.05), (15.0, 0.30), (40.0, 0.01), (30.0, 0.06), (50.0, 0.01)];
        let mut f = pareto_front(&pts);
        f.sort();
        assert_eq!(f, vec![0, 1, 3]);
        assert!(pareto_front(&[]).is_empty());
    }

    #[test]
    fn richardson_recovers_a_known_limit_and_order() {
        // h = 0.3 + 2 x^2 at x = 0.08, 0.04, 0.02.
        let x = [0.08, 0.04, 0.02];
        let h = x.map(|x: f64| 0.3 + 2.0 * x * x);
        let (p, h0) = richardson(x, h).expect("a clean sequence extrapolates");
        assert!((p - 2.0).abs() < 1e-9, "order {p}");
        assert!((h0 - 0.3).abs() < 1e-12, "limit {h0}");
        // Non-monotone values (noise) give no extrapolation; nor does a non-geometric sequence.
        assert!(richardson(x, [0.31, 0.30, 0.305]).is_none());
        assert!(richardson([0.08, 0.05, 0.02], h).is_none());
        // Nor an implausible order (values that barely change, then jump).
        assert!(richardson(x, [0.3, 0.2999999, 0.2]).is_none());
    }
}
