//! The model, the integrator, the run's stop rule and the measurement.

use super::*;

/// A scene with the default κ at another resolution than the one it was calibrated at gets
/// h/d from a κ that does not belong to it: say so.
pub(super) fn default_kappa_warning(kappa_defaulted: bool, particles: u32) -> Option<String> {
    let ratio = f64::from(particles) / f64::from(s::DEFAULT_KAPPA_PARTICLES);
    let far = !(1.0 / s::DEFAULT_KAPPA_RESOLUTION_RATIO..=s::DEFAULT_KAPPA_RESOLUTION_RATIO).contains(&ratio);
    (kappa_defaulted && far).then(|| {
        format!(
            "model.kappa defaults to {}, calibrated at projectile.particles = {}; this scene has {particles}, and h/d at a fixed κ depends on the resolution: set model.kappa, or pass --calibration with a calibration made at this resolution (docs/campaign.md#the-master-curve-ladder).",
            s::DEFAULT_KAPPA,
            s::DEFAULT_KAPPA_PARTICLES
        )
    })
}

/// The model, and whether its bond energy is the default κ (neither key given).
pub(super) fn model(root: &Sec<'_>) -> Result<(Model, bool), SceneError> {
    let m = root.sub("model")?;
    m.check_keys(s::MODEL_KEYS)?;
    let cutoff = m.num("cutoff", &s::CUTOFF)?.unwrap_or(s::DEFAULT_CUTOFF);
    let gamma = m.num("gamma", &s::GAMMA)?.unwrap_or(s::DEFAULT_GAMMA);
    let beta = m.num("beta", &s::BETA)?.unwrap_or(s::DEFAULT_BETA);
    m.at_most_one("kappa", "energy_j")?;
    let binding = match (m.num("kappa", &s::KAPPA)?, m.num("energy_j", &s::ENERGY_J)?) {
        (Some(k), _) => Binding::Kappa(k),
        (None, Some(e)) => Binding::EnergyJ(e),
        (None, None) => Binding::Kappa(s::DEFAULT_KAPPA),
    };
    let potential = match m.choice("potential", s::POTENTIALS, "potential")? {
        Some(("shifted", _)) => Potential::Shifted,
        _ => Potential::Truncated,
    };
    let mixing = match m.choice("mixing", s::MIXINGS, "mixing rule")? {
        Some(("arithmetic", _)) => Some(Mixing::Arithmetic),
        Some(("harmonic", _)) => Some(Mixing::Harmonic),
        Some(_) => Some(Mixing::Geometric),
        None => None,
    };
    let defaulted = m.num("kappa", &s::KAPPA)?.is_none() && m.num("energy_j", &s::ENERGY_J)?.is_none();
    Ok((Model { cutoff, gamma, beta, binding, potential, mixing }, defaulted))
}

pub(super) fn integrator(root: &Sec<'_>) -> Result<Integrator, SceneError> {
    let i = root.sub("integrator")?;
    i.check_keys(s::INTEGRATOR_KEYS)?;
    let kind = i.choice("kind", s::INTEGRATOR_KINDS, "integrator kind")?;
    let default_note = if kind.is_none() { " (the default)" } else { "" };
    match kind {
        Some(("fixed", _)) => {
            for key in ["max_displacement", "max_step_fraction"] {
                i.forbid(
                    key,
                    &format!(
                        "`{key}` applies only to the adaptive integrator, but integrator.kind is \"fixed\"; the fixed integrator takes `step_fraction` {}",
                        s::STEP_FRACTION.phrase()
                    ),
                )?;
            }
            let step_fraction = i.num("step_fraction", &s::STEP_FRACTION)?.unwrap_or(s::DEFAULT_STEP_FRACTION);
            Ok(Integrator::Fixed { step_fraction })
        }
        _ => {
            i.forbid(
                "step_fraction",
                &format!(
                    "`step_fraction` applies only to the fixed integrator, but integrator.kind is \"adaptive\"{default_note}; the adaptive integrator takes `max_displacement` and `max_step_fraction` (or set kind = \"fixed\")"
                ),
            )?;
            let max_displacement =
                i.num("max_displacement", &s::MAX_DISPLACEMENT)?.unwrap_or(s::DEFAULT_MAX_DISPLACEMENT);
            let max_step_fraction =
                i.num("max_step_fraction", &s::MAX_STEP_FRACTION)?.unwrap_or(s::DEFAULT_MAX_STEP_FRACTION);
            Ok(Integrator::Adaptive { max_displacement, max_step_fraction })
        }
    }
}

pub(super) fn run(root: &Sec<'_>) -> Result<Run, SceneError> {
    let r = root.sub("run")?;
    r.check_keys(s::RUN_KEYS)?;
    let stop_choice = r.choice("stop", s::STOP_RULES, "stop rule")?;
    let end_us = r.num("end_us", &s::END_US)?;
    let max_steps = r.int("max_steps", &s::MAX_STEPS)?.unwrap_or(s::DEFAULT_MAX_STEPS);
    let stop = match stop_choice {
        Some(("end_time", stop_node)) => {
            for key in ["settle_tolerance", "settle_window_us"] {
                r.forbid(key, &format!("`{key}` applies only to stop = \"settled\", but run.stop is \"end_time\""))?;
            }
            if end_us.is_none() {
                return Err(r.ctx.at(
                    stop_node,
                    &r.full("end_us"),
                    format!("stop = \"end_time\" needs `run.end_us` (the simulated end time, {})", s::END_US.phrase()),
                ));
            }
            StopRule::EndTime
        }
        _ => {
            let tolerance = r.num("settle_tolerance", &s::SETTLE_TOLERANCE)?.unwrap_or(s::DEFAULT_SETTLE_TOLERANCE);
            let window_us = r.num("settle_window_us", &s::SETTLE_WINDOW_US)?;
            if let (Some(w), Some(end)) = (window_us, end_us) {
                if w > end {
                    if let Some(node) = r.get("settle_window_us") {
                        return Err(r.ctx.at(
                            node,
                            &r.full("settle_window_us"),
                            format!(
                                "the settle window ({} µs) is longer than run.end_us = {} µs, so the run would end before it could settle; allowed: settle_window_us <= end_us",
                                fmt_num(w),
                                fmt_num(end)
                            ),
                        ));
                    }
                }
            }
            StopRule::Settled { tolerance, window_us }
        }
    };
    let replicas = r.int("replicas", &s::REPLICAS)?.map(|n| n as u32).unwrap_or(s::DEFAULT_REPLICAS);
    let seed = r.int("seed", &s::SEED)?;
    Ok(Run { end_us, stop, max_steps, replicas, seed })
}

/// `[measure]`; `angle_deg` (the projectile's) sets the default depth probe.
pub(super) fn measure(root: &Sec<'_>, angle_deg: f64) -> Result<Measure, SceneError> {
    let m = root.sub("measure")?;
    m.check_keys(s::MEASURE_KEYS)?;
    let depth_probe = match m.choice("depth_probe", s::DEPTH_PROBES, "depth probe")? {
        Some(("map", _)) => DepthProbe::Map,
        Some(_) => DepthProbe::Axis,
        None if angle_deg > 0.0 => DepthProbe::Map,
        None => DepthProbe::Axis,
    };
    let sample_every = m.int("sample_every", &s::SAMPLE_EVERY)?.unwrap_or(s::DEFAULT_SAMPLE_EVERY);
    Ok(Measure {
        // The range check keeps it within u32.
        sample_every: u32::try_from(sample_every).unwrap_or(u32::MAX),
        column_radius: m.num("column_radius", &s::COLUMN_RADIUS)?.unwrap_or(s::DEFAULT_COLUMN_RADIUS),
        fill_fraction: m.num("fill_fraction", &s::FILL_FRACTION)?.unwrap_or(s::DEFAULT_FILL_FRACTION),
        front_quantile: m.num("front_quantile", &s::FRONT_QUANTILE)?.unwrap_or(s::DEFAULT_FRONT_QUANTILE),
        depth_probe,
        map_edge_a: m.num("map_edge_a", &s::MAP_EDGE_A)?.unwrap_or(s::DEFAULT_MAP_EDGE_A),
    })
}
