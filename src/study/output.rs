//! The study's files: `study.csv` (one row per setting), `study.md` (the table, the
//! extrapolations and the recommendation) and `pareto.png` (error against seconds, log–log,
//! the front highlighted). Every file is written atomically.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::analysis::{Study, TARGETS};
use super::Axis;
use crate::error::Result;
use crate::files::write_atomic;
use crate::plot::{Axis as PlotAxis, Chart, Corner, Marker, Rgb, Scale, Series, Style, PALETTE};

fn opt(x: Option<f64>, digits: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.digits$}"),
        _ => String::new(),
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

pub fn csv(study: &Study) -> String {
    let mut s = String::from(
        "setting,axis,ball_particles_requested,ball_particles,particles,time_step,potential,precision,h_over_d,front_over_d,settled,error_vs_reference,energy_error,steps,simulated_us,wall_s,particle_steps_per_s,pareto,failure\n",
    );
    for r in &study.rows {
        let st = &r.result.setting;
        let m = r.result.outcome.as_ref();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&st.label),
            st.axis.name(),
            st.particles,
            m.map(|m| m.ball_particles.to_string()).unwrap_or_default(),
            m.map(|m| m.particles.to_string()).unwrap_or_default(),
            csv_field(&super::describe_integrator(&st.integrator)),
            csv_field(&st.potential.label()),
            st.precision.name(),
            opt(m.map(|m| m.h_over_d), 6),
            opt(m.map(|m| m.front_over_d), 6),
            m.map(|m| m.settled.to_string()).unwrap_or_default(),
            opt(r.error, 6),
            m.map(|m| format!("{:.3e}", m.energy_error)).unwrap_or_default(),
            m.map(|m| m.steps.to_string()).unwrap_or_default(),
            opt(m.map(|m| m.simulated_us), 3),
            opt(m.map(|m| m.wall_s), 2),
            m.map(|m| format!("{:.3e}", m.particle_steps_per_s)).unwrap_or_default(),
            r.pareto,
            csv_field(r.result.failure.as_deref().unwrap_or("")),
        );
    }
    s
}

/// The Markdown report: a header naming the scene and adapter, the table, the extrapolations
/// and the recommendation.
pub fn markdown(study: &Study, scene: &str, adapter: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "Accuracy–cost study of `{scene}` on {adapter}.\n");
    s.push_str("| setting | N | h/d | error vs ref | energy error | steps | wall s | particle-steps/s |\n");
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in &study.rows {
        let st = &r.result.setting;
        let mark = if r.pareto { " ★" } else { "" };
        match &r.result.outcome {
            Some(m) => {
                let err = match (st.axis, r.error) {
                    (Axis::Reference, _) => "(reference)".to_string(),
                    (_, Some(e)) => format!("{:.1}%", 100.0 * e),
                    (_, None) => "–".to_string(),
                };
                let settled = if m.settled { "" } else { " (not settled)" };
                let _ = writeln!(
                    s,
                    "| {}{mark} | {} | {:.4}{settled} | {err} | {:.2e} | {} | {:.1} | {:.2e} |",
                    st.label, m.particles, m.h_over_d, m.energy_error, m.steps, m.wall_s, m.particle_steps_per_s
                );
            }
            None => {
                let why = r.result.failure.as_deref().unwrap_or("failed");
                let _ = writeln!(s, "| {} | – | failed: {why} | – | – | – | – | – |", st.label);
            }
        }
    }
    s.push_str("\n★ on the Pareto front of error against wall time. Error: |h/d − h/d_ref| / h/d_ref. ");
    s.push_str("Energy error: max |E(t) − E(0)| / KE(0) over the run (NaN with the absorbing layer, which removes energy by design).\n");
    if let Some(sc) = study.scatter {
        let _ = writeln!(
            s,
            "\nRounding scatter: the precision run differs from the base only in floating-point rounding, yet h/d goes from {:.4} to {:.4} ({:.1}%). Differences between settings smaller than about that are the chaotic dynamics, not accuracy.",
            sc.base,
            sc.other,
            100.0 * sc.relative
        );
    }
    if !study.extrapolations.is_empty() {
        s.push_str("\nRichardson extrapolation (three finest settings of an axis):\n\n");
        for e in &study.extrapolations {
            let what = match e.axis {
                Axis::Resolution => "particle size N^(-1/3) → 0",
                Axis::AdaptiveStep => "displacement bound → 0",
                _ => "step → 0",
            };
            let caveat = match study.scatter {
                Some(sc) if e.smallest_change() < 2.0 * sc.relative => format!(
                    "; a change between settings is within twice the rounding scatter ({:.1}%), so this is not meaningful",
                    100.0 * sc.relative
                ),
                _ => String::new(),
            };
            let _ = writeln!(
                s,
                "- {} ({what}): h/d {:.4}, {:.4}, {:.4} → {:.4} (observed order {:.2}{caveat})",
                e.axis.name(),
                e.h_over_d[0],
                e.h_over_d[1],
                e.h_over_d[2],
                e.extrapolated,
                e.order
            );
        }
    } else {
        s.push_str("\nNo axis converges monotonically over three settings, so no Richardson extrapolation is given.\n");
    }
    s.push_str("\nCheapest setting within each error target (the reference excluded):\n\n");
    for rec in &study.recommendations {
        let pct = 100.0 * rec.target;
        match rec.row {
            Some(i) => {
                let r = &study.rows[i];
                let m = r.result.outcome.as_ref().expect("recommended rows ran");
                let _ = writeln!(
                    s,
                    "- {pct:.0}%: {} ({:.1}% error, {:.1} s)",
                    r.result.setting.label,
                    100.0 * r.error.unwrap_or(f64::NAN),
                    m.wall_s
                );
            }
            None => {
                let _ = writeln!(s, "- {pct:.0}%: none of the settings reaches it");
            }
        }
    }
    debug_assert_eq!(study.recommendations.len(), TARGETS.len());
    s
}

/// Errors below this are drawn at it (a log axis has no zero; h/d is quantised by the lattice,
/// so two settings can agree exactly).
pub const ERROR_FLOOR: f64 = 1e-4;

/// Error against wall time, log–log: one marker series per axis, the Pareto front joined by a
/// dashed line and ringed. The reference (error 0 by definition) is named in a note.
pub fn pareto_chart(study: &Study, scene: &str, adapter: &str) -> Chart {
    let point = |i: usize| -> Option<(f64, f64)> {
        let r = &study.rows[i];
        Some((r.result.outcome.as_ref()?.wall_s, r.error?.max(ERROR_FLOOR)))
    };
    // Ranges with room: at least a decade of seconds (so the log axis has labelled ticks) and
    // space above the points for the notes.
    let pts: Vec<(f64, f64)> =
        (0..study.rows.len()).filter(|&i| Some(i) != study.reference).filter_map(point).collect();
    let span = |v: Vec<f64>, below: f64, above: f64| -> Option<(f64, f64)> {
        let lo = v.iter().copied().reduce(f64::min)?;
        let hi = v.iter().copied().reduce(f64::max)?;
        Some((lo / below, hi * above))
    };
    let mut x_axis = PlotAxis::new("wall time, s", Scale::Log);
    x_axis.range = span(pts.iter().map(|p| p.0).collect(), 2.0, 2.0);
    let mut y_axis = PlotAxis::new("|h/d − h/d(reference)| / h/d(reference)", Scale::Log);
    y_axis.range = span(pts.iter().map(|p| p.1).collect(), 3.0, 8.0);
    let mut chart = Chart::new(format!("Accuracy against cost: {scene}"), x_axis, y_axis)
        .legend_at(Corner::LowerRight)
        .notes_at(Corner::UpperLeft);
    let axes = [Axis::Base, Axis::Resolution, Axis::FixedStep, Axis::AdaptiveStep, Axis::Potential, Axis::Precision];
    let shapes = [Marker::Square, Marker::Circle, Marker::Triangle, Marker::Triangle, Marker::Cross, Marker::Square];
    for (k, (axis, shape)) in axes.iter().zip(shapes).enumerate() {
        let pts: Vec<(f64, f64)> = (0..study.rows.len())
            .filter(|&i| study.rows[i].result.setting.axis == *axis && Some(i) != study.reference)
            .filter_map(point)
            .collect();
        if !pts.is_empty() {
            chart = chart.with(Series {
                name: axis.name().to_string(),
                points: pts,
                style: Style::Markers { shape, size: 6, filled: k != 3 },
                color: Some(PALETTE[k % PALETTE.len()]),
            });
        }
    }
    let mut front: Vec<(f64, f64)> =
        (0..study.rows.len()).filter(|&i| study.rows[i].pareto).filter_map(point).collect();
    front.sort_by(|a, b| a.0.total_cmp(&b.0));
    if front.len() > 1 {
        chart = chart.with(Series {
            name: String::new(),
            points: front.clone(),
            style: Style::Line { width: 1, dashed: true },
            color: Some(Rgb(0, 0, 0)),
        });
    }
    if !front.is_empty() {
        chart = chart.highlight("Pareto front", front);
    }
    if let Some(i) = study.reference {
        let r = &study.rows[i];
        if let Some(m) = &r.result.outcome {
            chart =
                chart.note(format!("reference: {}, h/d {:.4}, {:.0} s", r.result.setting.label, m.h_over_d, m.wall_s));
        }
    }
    chart.note(format!("errors below {:.2}% drawn at {:.2}%; {adapter}", 100.0 * ERROR_FLOOR, 100.0 * ERROR_FLOOR))
}

/// Writes study.csv, study.md and pareto.png into `dir`; returns the paths.
pub fn write(dir: &Path, study: &Study, scene: &str, adapter: &str) -> Result<Vec<PathBuf>> {
    let csv_path = dir.join("study.csv");
    write_atomic(&csv_path, csv(study).as_bytes())?;
    let md_path = dir.join("study.md");
    write_atomic(&md_path, markdown(study, scene, adapter).as_bytes())?;
    let png_path = dir.join("pareto.png");
    pareto_chart(study, scene, adapter).write_png(&png_path)?;
    Ok(vec![csv_path, md_path, png_path])
}
