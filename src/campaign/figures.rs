//! The campaign's figures, after the paper's: h/d against B with the reference curve (Fig. 3,
//! with error bars of ± one standard error of the replicas' mean), crater depth against time
//! for aluminium, copper and steel at one speed (Fig. 2, the replicas' mean with a band of ±
//! one standard deviation), and the fitted binding energy against hardness with a linear fit
//! (Fig. 4).

use std::path::{Path, PathBuf};

use super::sweep::{metals, Analysis, SweepRow};
use super::ReferenceCurve;
use crate::error::Result;
use crate::plot::{Axis, Chart, Corner, Marker, Rgb, Scale, Series, Style, PALETTE};

/// A fixed colour and marker per metal, the same in every figure.
fn look(metal: &str, k: usize) -> (Rgb, Marker) {
    match metal {
        "aluminium" => (PALETTE[0], Marker::Circle),
        "copper" => (PALETTE[1], Marker::Square),
        "steel" => (PALETTE[3], Marker::Triangle),
        "duralumin" => (PALETTE[2], Marker::Cross),
        _ => (PALETTE[4 + k % 4], Marker::Circle),
    }
}

fn resolution(rows: &[SweepRow]) -> String {
    rows.first()
        .map(|r| {
            format!(
                "{} ball particles, kappa = {}",
                r.summary.ball_particles,
                r.summary.kappa.map(|k| format!("{k:.4}")).unwrap_or_else(|| "(energy_j)".into())
            )
        })
        .unwrap_or_default()
}

/// Fig. 3: final h/d against B, one marker series per metal, and the reference curve.
/// The reference curve as the campaign's charts draw it: a dashed dark line.
pub fn reference_series(reference: &ReferenceCurve) -> Series {
    Series {
        name: reference.label.clone(),
        points: reference.dense(8),
        style: Style::Line { width: 2, dashed: true },
        color: Some(Rgb(60, 60, 60)),
    }
}

pub fn hd_vs_b(rows: &[SweepRow], reference: &ReferenceCurve) -> Chart {
    let mut c =
        Chart::new("Final crater depth against B", Axis::new("B = ρv²/H", Scale::Log), Axis::new("h/d", Scale::Log))
            .legend_at(Corner::UpperLeft);
    c = c.with(reference_series(reference));
    for (k, m) in metals(rows).iter().enumerate() {
        let (color, shape) = look(m, k);
        let used: Vec<&SweepRow> = rows.iter().filter(|r| &r.metal == m && r.usable()).collect();
        // Error bars: ± one standard error of the mean, as unnamed vertical segments.
        for r in &used {
            if let Some(se) = r.stderr() {
                let h = r.summary.h_over_d;
                let lo = (h - se).max(0.02 * h);
                c = c.with(Series {
                    name: String::new(),
                    points: vec![(r.b, lo), (r.b, h + se)],
                    style: Style::Line { width: 1, dashed: false },
                    color: Some(color),
                });
            }
        }
        let pts = used.iter().map(|r| (r.b, r.summary.h_over_d)).collect();
        c = c.with(Series {
            name: m.clone(),
            points: pts,
            style: Style::Markers { shape, size: 6, filled: true },
            color: Some(color),
        });
    }
    // A floor at or below the plate's bottom in some replica: not a crater depth.
    let no_floor = |r: &SweepRow| {
        let d = r.summary.ball_diameter_mm;
        r.replica_h_over_d().iter().any(|&h| h * d >= r.thickness_mm)
    };
    let left_out: Vec<(f64, f64)> = rows
        .iter()
        .filter(|r| r.summary.h_over_d > 0.0 && !r.usable() && !no_floor(r))
        .map(|r| (r.b, r.summary.h_over_d))
        .collect();
    if !left_out.is_empty() {
        c = c.with(Series {
            name: "not settled, or no crater in some replicas (left out of the analysis)".into(),
            points: left_out,
            style: Style::Markers { shape: Marker::Cross, size: 6, filled: false },
            color: Some(Rgb(150, 150, 150)),
        });
    }
    let lost: Vec<(f64, f64)> =
        rows.iter().filter(|r| r.summary.h_over_d > 0.0 && no_floor(r)).map(|r| (r.b, r.summary.h_over_d)).collect();
    if !lost.is_empty() {
        c = c.with(Series {
            name: "no floor found (probe artifact, any metal)".into(),
            points: lost,
            style: Style::Markers { shape: Marker::Circle, size: 6, filled: false },
            color: Some(Rgb(120, 120, 120)),
        });
    }
    let none = rows.iter().filter(|r| r.summary.h_over_d <= 0.0).count();
    if none > 0 {
        c = c.note(format!("{none} runs without a crater (h/d = 0) not shown"));
    }
    c.note(resolution(rows))
}

/// The speed Fig. 2 shows: `wanted` if the sweep ran it, else the nearest one.
pub fn depth_speed(rows: &[SweepRow], wanted: f64) -> Option<f64> {
    rows.iter().map(|r| r.speed_m_s).min_by(|a, b| (a - wanted).abs().total_cmp(&(b - wanted).abs()))
}

/// Fig. 2: crater-floor depth (solid) and projectile-front depth (dashed) against time for
/// aluminium, copper and steel (those the sweep has) at the speed nearest `wanted`.
pub fn depth_vs_time(rows: &[SweepRow], wanted: f64) -> Chart {
    let v = depth_speed(rows, wanted).unwrap_or(wanted);
    let mut c = Chart::new(
        format!("Crater depth against time at {v} m/s"),
        Axis::new("time, µs", Scale::Linear),
        Axis::new("depth below the surface, mm", Scale::Linear),
    )
    .legend_at(Corner::UpperRight)
    .notes_at(Corner::UpperLeft);
    for (k, m) in ["aluminium", "copper", "steel"].iter().enumerate() {
        let Some(r) = rows.iter().find(|r| r.metal == *m && r.speed_m_s == v) else { continue };
        let (color, _) = look(m, k);
        let floor = r.depth.iter().map(|d| (d.0, d.1)).collect();
        let front = r.depth.iter().filter(|d| d.2 >= 0.0).map(|d| (d.0, d.2)).collect();
        if r.depth_std.len() == r.depth.len() && !r.depth_std.is_empty() {
            // The replicas' band: mean ± one standard deviation of the floor depth.
            for sign in [-1.0, 1.0] {
                let edge = r.depth.iter().zip(&r.depth_std).map(|(d, s)| (d.0, (d.1 + sign * s).max(0.0))).collect();
                c = c.with(Series {
                    name: if sign > 0.0 {
                        format!("{m}, ± 1 std over {} replicas", r.replicas().0)
                    } else {
                        String::new()
                    },
                    points: edge,
                    style: Style::Line { width: 1, dashed: false },
                    color: Some(Rgb(color.0 / 2 + 127, color.1 / 2 + 127, color.2 / 2 + 127)),
                });
            }
        }
        c = c.with(Series {
            name: format!("{m}, crater floor (B = {:.1})", r.b),
            points: floor,
            style: Style::Line { width: 2, dashed: false },
            color: Some(color),
        });
        c = c.with(Series {
            name: format!("{m}, projectile front"),
            points: front,
            style: Style::Line { width: 1, dashed: true },
            color: Some(color),
        });
    }
    c.note(resolution(rows))
}

/// Fig. 4: fitted E against H with the least-squares line and R².
pub fn energy_vs_hardness(rows: &[SweepRow], a: &Analysis) -> Chart {
    let mut c = Chart::new(
        format!("Fitted binding energy against hardness (fit at {} m/s)", a.fit_speed_m_s),
        Axis::new("H, GPa", Scale::Linear),
        Axis::new("E, J", Scale::Linear),
    )
    .legend_at(Corner::UpperLeft);
    let scale = |h: f64, e: f64| (h * 1e-9, e);
    if let Some((i, s, r2)) = a.fit {
        let hmax = a.fitted.iter().map(|f| f.1).fold(0.0, f64::max) * 1.1;
        c = c.with(Series {
            name: format!("linear fit, R² = {r2:.4}"),
            points: vec![scale(0.0, i), scale(hmax, i + s * hmax)],
            style: Style::Line { width: 2, dashed: true },
            color: Some(Rgb(60, 60, 60)),
        });
        c = c.note(format!("E = {:.3e} J + {:.3e} J/Pa · H", i, s));
    }
    for (k, (m, h, e, _)) in a.fitted.iter().enumerate() {
        let (color, shape) = look(m, k);
        c = c.with(Series {
            name: m.clone(),
            points: vec![scale(*h, *e)],
            style: Style::Markers { shape, size: 7, filled: true },
            color: Some(color),
        });
    }
    c.x.range = Some((0.0, a.fitted.iter().map(|f| f.1 * 1e-9).fold(0.5, f64::max) * 1.15));
    let emax = a.fitted.iter().map(|f| f.2).fold(0.0, f64::max);
    if emax > 0.0 {
        c.y.range = Some((0.0, emax * 1.2));
    }
    c.note(resolution(rows))
}

/// Writes the three figures into `dir`; returns their paths. Fig. 4 is skipped (with a
/// message in the returned list's place) when fewer than two metals could be fitted.
pub fn write_all(
    dir: &Path,
    rows: &[SweepRow],
    reference: &ReferenceCurve,
    a: &Analysis,
    depth_speed: f64,
) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let p = dir.join("fig3-hd-vs-B.png");
    hd_vs_b(rows, reference).write_png(&p)?;
    out.push(p);
    let p = dir.join("fig2-depth-vs-time.png");
    depth_vs_time(rows, depth_speed).write_png(&p)?;
    out.push(p);
    if a.fitted.len() >= 2 {
        let p = dir.join("fig4-E-vs-H.png");
        energy_vs_hardness(rows, a).write_png(&p)?;
        out.push(p);
    }
    Ok(out)
}
