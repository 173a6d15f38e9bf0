//! The study's files: `study.csv` (one row per setting), `study-replicas.csv` (one row per
//! replica), `study.md` (the tables and the sentences a user acts on) and `pareto.png` (error
//! against seconds per replica, log–log, ± 1 SE bars, the front joined). Every file is written
//! atomically.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::analysis::{Paired, Row, Study};
use super::Axis;
use crate::error::Result;
use crate::files::write_atomic;
use crate::plot::{Axis as PlotAxis, Chart, Corner, Marker, Rgb, Scale, Series, Style, PALETTE};

fn f(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        String::new()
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
        "setting,axis,value,replicas,settled,particles,h_over_d,h_over_d_stderr,h_over_d_std,front_over_d,diff_vs_reference,diff_vs_reference_se_paired,diff_vs_reference_se_unpaired,relative_error,relative_error_se,significant_2se,diff_vs_base,diff_vs_base_se_paired,energy_error,steps_per_replica,wall_s_per_replica,particle_steps_per_s,model_wall_s_per_replica,pareto,failure\n",
    );
    for r in &study.rows {
        let st = &r.result.setting;
        let p = |x: Option<Paired>, g: fn(Paired) -> f64, d: usize| x.map(|p| f(g(p), d)).unwrap_or_default();
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            csv_field(&st.label),
            st.axis.name(),
            st.value.map(|v| format!("{v}")).unwrap_or_default(),
            r.result.reps.len(),
            r.settled,
            r.particles,
            f(r.h.mean, 6),
            f(r.h.stderr, 6),
            f(r.h.std, 6),
            f(r.front.mean, 6),
            p(r.vs_reference, |p| p.mean, 6),
            p(r.vs_reference, |p| p.se_paired, 6),
            p(r.vs_reference, |p| p.se_unpaired, 6),
            p(r.vs_reference, |p| p.relative, 6),
            p(r.vs_reference, |p| p.relative_se, 6),
            r.vs_reference.map(|p| p.significant.to_string()).unwrap_or_default(),
            p(r.vs_base, |p| p.mean, 6),
            p(r.vs_base, |p| p.se_paired, 6),
            if r.energy_error.is_finite() { format!("{:.3e}", r.energy_error) } else { String::new() },
            f(r.steps, 1),
            f(r.wall_s, 2),
            if r.ran() { format!("{:.3e}", r.particle_steps_per_s) } else { String::new() },
            r.predicted_wall_s.map(|x| f(x, 2)).unwrap_or_default(),
            r.pareto,
            csv_field(r.result.failure.as_deref().unwrap_or("")),
        );
    }
    s
}

/// One row per replica: what the study's statistics are formed from.
pub fn replicas_csv(study: &Study) -> String {
    let mut s = String::from(
        "setting,axis,replica,h_over_d,front_over_d,settled,energy_error,steps,simulated_us,wall_s,particle_steps_per_s,particles,ran_now\n",
    );
    for r in &study.rows {
        for x in &r.result.reps {
            let _ = writeln!(
                s,
                "{},{},{},{:.6},{:.6},{},{},{},{:.3},{:.2},{:.3e},{},{}",
                csv_field(&r.result.setting.label),
                r.result.setting.axis.name(),
                x.index,
                x.h_over_d,
                x.front_over_d,
                x.settled,
                if x.energy_error.is_finite() { format!("{:.3e}", x.energy_error) } else { String::new() },
                x.steps,
                x.simulated_us,
                x.wall_s,
                x.particle_steps_per_s,
                x.particles,
                x.ran
            );
        }
    }
    s
}

fn pct(p: Option<Paired>) -> String {
    match p {
        Some(p) => {
            let star = if p.significant { " *" } else { "" };
            format!("{:+.1}% ± {:.1}%{star}", 100.0 * p.relative, 100.0 * p.relative_se)
        }
        None => "–".into(),
    }
}

fn hd(r: &Row) -> String {
    format!("{:.3} ± {:.3} ({}/{})", r.h.mean, r.h.stderr, r.settled, r.result.reps.len())
}

/// The Markdown report.
pub fn markdown(study: &Study, scene: &str, adapter: &str, wall_s: Option<f64>) -> String {
    let mut s = String::new();
    md_settings(&mut s, study, scene, adapter);
    md_significance(&mut s, study);
    md_pairing(&mut s, study);
    md_convergence(&mut s, study);
    md_cost(&mut s, study);
    md_recommendations(&mut s, study);
    md_resolution(&mut s, study);
    if let Some(w) = wall_s {
        let _ = writeln!(s, "\nStudy wall time: {w:.0} s (replicas run now; reused ones cost nothing).");
    }
    s
}

/// The settings' table, with its legend.
fn md_settings(s: &mut String, study: &Study, scene: &str, adapter: &str) {
    let _ = writeln!(
        s,
        "Accuracy–cost study of `{scene}` on {adapter}: {} replicas per setting, replica k of every setting hitting the same impact point.\n",
        study.replicas
    );
    s.push_str("| setting | particles | h/d ± SE (settled) | vs reference | vs base | energy error | steps | s/replica | particle-steps/s |\n");
    s.push_str("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for (i, r) in study.rows.iter().enumerate() {
        let st = &r.result.setting;
        if !r.ran() {
            let why = r.result.failure.as_deref().unwrap_or("failed");
            let _ = writeln!(s, "| {} | – | failed: {why} | – | – | – | – | – | – |", st.label);
            continue;
        }
        let mark = if r.pareto { " ★" } else { "" };
        let vs_ref = if Some(i) == study.reference { "(reference)".to_string() } else { pct(r.vs_reference) };
        let vs_base = if Some(i) == study.base { "(base)".to_string() } else { pct(r.vs_base) };
        let energy = if r.energy_error.is_finite() { format!("{:.2e}", r.energy_error) } else { "–".into() };
        let _ = writeln!(
            s,
            "| {}{mark} | {} | {} | {vs_ref} | {vs_base} | {energy} | {:.0} | {:.1} | {:.2e} |",
            st.label,
            r.particles,
            hd(r),
            r.steps,
            r.wall_s,
            r.particle_steps_per_s
        );
    }
    s.push_str("\nvs reference, vs base: the paired difference of h/d (mean over replicas of setting − yardstick, replica by replica) over the yardstick's mean h/d, ± its SE; * marks a difference beyond 2 SE. ★: on the Pareto front of |error| against seconds per replica. ");
    s.push_str(
        "Energy error: max |E(t) − E(0)| / KE(0) (– with the absorbing layer, which removes energy by design). ",
    );
    s.push_str("The resolution settings are compared with the ladder below, not with the reference.\n");
}

/// Which settings differ from the reference at 2 SE.
fn md_significance(s: &mut String, study: &Study) {
    // Which settings differ significantly.
    let (mut sig, mut not) = (Vec::new(), Vec::new());
    for (i, r) in study.rows.iter().enumerate() {
        if Some(i) == study.reference || r.result.setting.axis == Axis::Resolution {
            continue;
        }
        if let Some(p) = r.vs_reference {
            let item =
                format!("{} ({:+.1}% ± {:.1}%)", r.result.setting.label, 100.0 * p.relative, 100.0 * p.relative_se);
            if p.significant {
                sig.push(item)
            } else {
                not.push(item)
            }
        }
    }
    s.push_str("\nAgainst the reference at 2 SE:\n\n");
    let _ = writeln!(s, "- different: {}", if sig.is_empty() { "none".into() } else { sig.join("; ") });
    let _ = writeln!(s, "- not distinguishable: {}", if not.is_empty() { "none".into() } else { not.join("; ") });
}

/// What pairing the replicas gains: unpaired over paired SE, per setting.
fn md_pairing(s: &mut String, study: &Study) {
    match study.pairing {
        Some(g) => {
            let verdict = if g.median >= 1.5 {
                "pairing helps"
            } else if g.median > 1.1 {
                "pairing helps a little"
            } else {
                "pairing does not help: the replicas' outcomes are not a smooth function of the impact point, so replica k of two settings is no more alike than any two replicas"
            };
            let _ = writeln!(
                s,
                "\nPairing: the unpaired SE of a difference over its paired SE is {:.2} (median of {} settings; range {:.2}–{:.2}): {verdict}.",
                g.median, g.settings, g.min, g.max
            );
            s.push_str("\n| setting | difference vs reference | paired SE | unpaired SE |\n|---|---:|---:|---:|\n");
            for (i, r) in study.rows.iter().enumerate() {
                if let (Some(p), false) = (r.vs_reference, Some(i) == study.reference) {
                    if r.result.setting.axis != Axis::Resolution {
                        let _ = writeln!(
                            s,
                            "| {} | {:+.4} | {:.4} | {:.4} |",
                            r.result.setting.label, p.mean, p.se_paired, p.se_unpaired
                        );
                    }
                }
            }
        }
        None => s.push_str("\nPairing: no setting could be paired with the reference.\n"),
    }
}

/// Convergence along the step axes: h/d per step and the observed order.
fn md_convergence(s: &mut String, study: &Study) {
    // Convergence along the step axes.
    for axis in [Axis::AdaptiveStep, Axis::FixedStep] {
        let mut pts: Vec<(f64, &Row)> = study
            .rows
            .iter()
            .filter(|r| r.ran() && (r.result.setting.axis == axis))
            .filter_map(|r| Some((r.result.setting.value?, r)))
            .collect();
        if let (Some(b), Some(v)) = (study.base, base_value(study, axis)) {
            pts.push((v, &study.rows[b]));
        }
        if pts.len() < 2 {
            continue;
        }
        pts.sort_by(|a, b| b.0.total_cmp(&a.0));
        let unit = if axis == Axis::AdaptiveStep { "a" } else { "T0" };
        let _ = writeln!(
            s,
            "\nConvergence along the {} (at the base's precision; the reference adds the f64 state):\n",
            axis.name()
        );
        let _ = writeln!(s, "| step, {unit} | h/d ± SE | vs reference | s/replica |\n|---:|---:|---:|---:|");
        for (v, r) in &pts {
            let _ = writeln!(s, "| {v} | {} | {} | {:.1} |", hd(r), pct(r.vs_reference), r.wall_s);
        }
        if !study.convergence.iter().any(|c| c.axis == axis) {
            s.push_str("\nNo order: the axis has no three steps of constant ratio.\n");
        }
        for c in study.convergence.iter().filter(|c| c.axis == axis) {
            let ch = |k: usize| format!("{:+.4} ± {:.4}", c.changes[k].0, c.changes[k].1);
            let what = match &c.order {
                Ok((p, se)) => format!("observed order {p:.2} ± {se:.2} (jackknife over the replica pairs)"),
                Err(why) => format!("no order: {why}"),
            };
            let _ = writeln!(
                s,
                "\nSteps {} → {} → {} {unit}: h/d changes by {} then {}; {what}.",
                c.values[0],
                c.values[1],
                c.values[2],
                ch(0),
                ch(1)
            );
        }
    }
}

/// The cost model: wall time against steps × particles.
fn md_cost(s: &mut String, study: &Study) {
    // The cost model.
    s.push_str("\nCost model: a replica's wall time against steps × particles at the base's particle-steps/s.\n\n");
    s.push_str("| setting | steps/replica | particles | s/replica | model s/replica | measured / model |\n|---|---:|---:|---:|---:|---:|\n");
    for r in study.rows.iter().filter(|r| r.ran()) {
        let (model, ratio) = match r.predicted_wall_s {
            Some(m) if m > 0.0 => (format!("{m:.1}"), format!("{:.2}", r.wall_s / m)),
            _ => ("–".into(), "–".into()),
        };
        let _ = writeln!(
            s,
            "| {} | {:.0} | {} | {:.1} | {model} | {ratio} |",
            r.result.setting.label, r.steps, r.particles, r.wall_s
        );
    }
    s.push_str("\nA ratio above 1: the setting runs fewer particle-steps per second than the base (f64 state, a longer cutoff, the cell gather).\n");
}

/// The cheapest setting below each error target with 2-SE confidence.
fn md_recommendations(s: &mut String, study: &Study) {
    s.push_str("\nCheapest setting whose error against the reference is below each target with 2-SE confidence (|difference| + 2 SE < target; the reference excluded):\n\n");
    for rec in &study.recommendations {
        let t = 100.0 * rec.target;
        match rec.row {
            Some(i) => {
                let r = &study.rows[i];
                let p = r.vs_reference.expect("recommended rows are compared");
                let _ = writeln!(
                    s,
                    "- {t:.0}%: {} ({:+.1}% ± {:.1}%), {:.1} s per replica",
                    r.result.setting.label,
                    100.0 * p.relative,
                    100.0 * p.relative_se,
                    r.wall_s
                );
            }
            None => {
                let _ = writeln!(
                    s,
                    "- {t:.0}%: none of the settings is below it with 2-SE confidence at {} replicas",
                    study.replicas
                );
            }
        }
    }
}

/// The resolution error against the ladder's largest rung.
fn md_resolution(s: &mut String, study: &Study) {
    s.push_str("\nResolution error (the discretisation, apart from the numerics): ");
    match study.ladder {
        Some(l) => {
            let from = if l.from_b.0 == l.from_b.1 {
                format!("its point at B = {}", l.from_b.0)
            } else {
                format!("log–log between its points at B = {} and {}", l.from_b.0, l.from_b.1)
            };
            let _ = writeln!(
                s,
                "against the master-curve ladder's largest resolution, {} ball particles, at the base's B/κ = {:.1}: h/d {:.3} ± {:.3} ({from}; docs/campaign.md).\n",
                l.ball_particles, l.x, l.h_over_d, l.stderr
            );
            s.push_str("| setting | particles | h/d ± SE | vs ladder (± combined SE) |\n|---|---:|---:|---:|\n");
            for e in &study.resolution {
                let r = &study.rows[e.row];
                let star = if e.relative.abs() > 2.0 * e.relative_se { " *" } else { "" };
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {:+.1}% ± {:.1}%{star} |",
                    r.result.setting.label,
                    r.particles,
                    hd(r),
                    100.0 * e.relative,
                    100.0 * e.relative_se
                );
            }
        }
        None => {
            let x = study.x.map(|x| format!(" (B/κ = {x:.1})")).unwrap_or_default();
            let _ = writeln!(
                s,
                "no ladder value at the base's B/κ{x}: pass the ladder's table with `--ladder` (docs/campaign.md), whose largest resolution must have points on both sides of it; the ladder is not rerun here."
            );
        }
    }
}

fn base_value(study: &Study, axis: Axis) -> Option<f64> {
    study.base_step.filter(|(a, _)| *a == axis).map(|(_, v)| v)
}

/// Errors below this are drawn at it (a log axis has no zero).
pub const ERROR_FLOOR: f64 = 1e-3;

/// |error| against seconds per replica, log–log, ± 1 SE bars: one marker series per axis,
/// the Pareto front dashed. The reference (error 0 by definition) is named in a note.
pub fn pareto_chart(study: &Study, scene: &str, adapter: &str) -> Chart {
    let cands: Vec<usize> = (0..study.rows.len())
        .filter(|&i| Some(i) != study.reference && study.rows[i].result.setting.axis != Axis::Resolution)
        .filter(|&i| study.rows[i].vs_reference.is_some())
        .collect();
    let point = |i: usize| {
        let r = &study.rows[i];
        (r.wall_s, r.vs_reference.map(|p| p.relative.abs()).unwrap_or(f64::NAN).max(ERROR_FLOOR))
    };
    let span = |v: Vec<f64>, below: f64, above: f64| -> Option<(f64, f64)> {
        let lo = v.iter().copied().reduce(f64::min)?;
        let hi = v.iter().copied().reduce(f64::max)?;
        Some((lo / below, hi * above))
    };
    let hi_err: Vec<f64> =
        cands.iter().map(|&i| point(i).1 + study.rows[i].vs_reference.map(|p| p.relative_se).unwrap_or(0.0)).collect();
    let mut x_axis = PlotAxis::new("wall time per replica, s", Scale::Log);
    x_axis.range = span(cands.iter().map(|&i| point(i).0).collect(), 2.0, 2.0);
    let mut y_axis = PlotAxis::new("|h/d − h/d(reference)| / h/d(reference)", Scale::Log);
    // Down to the floor when a bar reaches it (an error consistent with 0 ends there).
    let reaches_floor = cands.iter().any(|&i| {
        let se = study.rows[i].vs_reference.map(|p| p.relative_se).unwrap_or(0.0);
        point(i).1 - se <= ERROR_FLOOR
    });
    y_axis.range = span(cands.iter().map(|&i| point(i).1).chain(hi_err).collect(), 3.0, 8.0)
        .map(|(lo, hi)| (if reaches_floor { lo.min(ERROR_FLOOR) } else { lo }, hi));
    let mut chart = Chart::new(format!("Accuracy against cost: {scene}, {} replicas", study.replicas), x_axis, y_axis)
        .legend_at(Corner::LowerRight)
        .notes_at(Corner::UpperLeft);
    let shapes = [Marker::Square, Marker::Triangle, Marker::Circle, Marker::Cross];
    // Colours and shapes by the axes present, so that no two share both.
    let present: Vec<Axis> =
        Axis::ALL.iter().copied().filter(|a| cands.iter().any(|&i| study.rows[i].result.setting.axis == *a)).collect();
    for (k, axis) in present.iter().enumerate() {
        let mine: Vec<usize> = cands.iter().copied().filter(|&i| study.rows[i].result.setting.axis == *axis).collect();
        let color = PALETTE[k % PALETTE.len()];
        for &i in &mine {
            let (x, y) = point(i);
            let se = study.rows[i].vs_reference.map(|p| p.relative_se).unwrap_or(0.0);
            if se > 0.0 {
                chart = chart.with(Series {
                    name: String::new(),
                    points: vec![(x, (y - se).max(ERROR_FLOOR)), (x, y + se)],
                    style: Style::Line { width: 1, dashed: false },
                    color: Some(color),
                });
            }
        }
        chart = chart.with(Series {
            name: axis.name().to_string(),
            points: mine.iter().map(|&i| point(i)).collect(),
            style: Style::Markers { shape: shapes[k % shapes.len()], size: 6, filled: k % 2 == 0 },
            color: Some(color),
        });
    }
    let mut front: Vec<(f64, f64)> = cands.iter().copied().filter(|&i| study.rows[i].pareto).map(point).collect();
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
        chart = chart.note(format!(
            "reference: {}, h/d {:.3} ± {:.3}, {:.0} s per replica",
            r.result.setting.label, r.h.mean, r.h.stderr, r.wall_s
        ));
    }
    chart.note(format!(
        "bars ± 1 paired SE; errors below {:.1}% drawn at {:.1}%; {adapter}",
        100.0 * ERROR_FLOOR,
        100.0 * ERROR_FLOOR
    ))
}

/// Writes study.csv, study-replicas.csv, study.md and pareto.png into `dir`; returns the paths.
pub fn write(dir: &Path, study: &Study, scene: &str, adapter: &str, wall_s: Option<f64>) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut put = |name: &str, text: String| -> Result<()> {
        let p = dir.join(name);
        write_atomic(&p, text.as_bytes())?;
        out.push(p);
        Ok(())
    };
    put("study.csv", csv(study))?;
    put("study-replicas.csv", replicas_csv(study))?;
    put("study.md", markdown(study, scene, adapter, wall_s))?;
    let png_path = dir.join("pareto.png");
    pareto_chart(study, scene, adapter).write_png(&png_path)?;
    out.push(png_path);
    Ok(out)
}
