//! `phases`: the four phases of the impact (docs/model.md), found from the run's own observables.
//! On sample steps `ball_momentum` sums the ball's z momentum; with the depth probe's
//! projectile front, the ball's rear (from the ball histogram) and the crater depth the host
//! finds each phase's start:
//!
//! * **I, contact and pressure peak**: the first sample with the projectile front below the
//!   surface.
//! * **II, quasi-steady penetration**: the contact pressure has peaked and the front moves
//!   steadily: the first sample, at or after the pressure peak, at which the front's
//!   deceleration would take less than `STEADY` of the impact speed off it over a ball transit
//!   time d/v. The contact pressure is the force on the ball (dP/dt of its momentum) over the
//!   contact area of the undeformed ball at its rear's travel since contact; its peak is
//!   looked for within one transit time of contact.
//! * **III, inertial crater growth**: the ball is used up: its rear no longer outruns its
//!   front (rear speed within `USED_UP_RATIO` of the front's) or the ball is flattened to
//!   under two lattice layers.
//! * **IV, decaying oscillation**: the crater stops growing: the first depth, after III, that
//!   no later depth within `GROWTH_WINDOW` ball transit times (d/v) exceeds by more than
//!   `GROWTH_TOLERANCE`.
//!
//! Speeds and forces are central differences over neighbouring samples, smoothed over
//! three, so a phase is known one to two samples (and for IV a window) after it starts.

use super::{carry, Observed, Recorder, State, States};
use crate::error::Result;
use crate::record::{DepthSample, PhaseTimes, RunOutcome, Summary};
use crate::scene::Scene;
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::{ProbeConfig, Setup};
use crate::units::Units;

/// Its buffers.
pub const PHASE_PARTIALS: Buf = Buf::named("phase_partials");
pub const PHASE_TOTAL: Buf = Buf::named("phase_total");

/// Its WGSL stage (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[("ball_momentum", include_str!("../../../shaders/ball_momentum.wgsl"))];

pub const STEADY: f64 = 0.1;
pub const USED_UP_RATIO: f64 = 1.2;
pub const GROWTH_WINDOW: f64 = 4.0;
pub const GROWTH_TOLERANCE: f64 = 0.01;

pub fn register(b: &mut Builder<'_>, partials: u64) {
    if !b.has_buffer(buf::BALL_HIST) {
        return; // uses the probe's front and ball histogram: needs a scene set-up
    }
    b.buffer(PHASE_PARTIALS, 8 * partials, BufferKind::Storage, None);
    b.buffer(PHASE_TOTAL, 8, BufferKind::Storage, None);
    let pass = b.pass(
        "ball_momentum",
        "ball_momentum",
        &[buf::PARAMS, buf::POS, buf::VEL, PHASE_PARTIALS],
        Dispatch::Particles,
    );
    let sum = b.pass("sum_partials (ball momentum)", "sum_partials", &[PHASE_PARTIALS, PHASE_TOTAL], Dispatch::Single);
    b.at(Stage::Sample, pass);
    b.at(Stage::Sample, sum);
    b.read_on_sample(PHASE_TOTAL);
}

/// Height of the ball's rear, a: the height above which only `front_quantile` of its
/// remaining particles lie (the front's rule, from the top).
pub fn rear_height(cfg: &ProbeConfig, ball: &[u32]) -> f64 {
    crate::sim::depth::quantile_height(cfg, ball, true)
}

/// What the detector needs from one sample, reduced units (a, tau; m = 1).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseInput {
    pub time: f64,
    /// Projectile-front depth below the surface, a (negative before contact).
    pub front: f64,
    /// Height of the ball's rear above the surface, a.
    pub rear: f64,
    /// The ball's z momentum (negative: moving down).
    pub momentum_z: f64,
    /// Crater depth (running median), a.
    pub depth: f64,
}

/// Start times of the phases, tau (`None`: not reached, or not yet recognisable).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseStarts {
    pub contact: Option<f64>,
    pub quasi_steady: Option<f64>,
    pub inertial: Option<f64>,
    pub oscillation: Option<f64>,
}

impl PhaseStarts {
    /// The phase at time t: 1 to 4, or 0 before contact.
    pub fn at(&self, t: f64) -> u8 {
        let starts = [self.contact, self.quasi_steady, self.inertial, self.oscillation];
        starts.iter().take_while(|s| s.is_some_and(|s| s <= t)).count() as u8
    }
}

/// The phase's name as the overlay shows it.
pub fn phase_name(phase: u8) -> &'static str {
    match phase {
        0 => "before contact",
        1 => "I: contact and pressure peak",
        2 => "II: quasi-steady penetration",
        3 => "III: inertial crater growth",
        _ => "IV: decaying oscillation",
    }
}

/// Central difference of `f` at sample k (one-sided at the ends), per tau.
fn rate(s: &[PhaseInput], k: usize, f: impl Fn(&PhaseInput) -> f64) -> f64 {
    let (a, b) = (k.saturating_sub(1), (k + 1).min(s.len() - 1));
    if b == a || s[b].time <= s[a].time {
        return 0.0;
    }
    (f(&s[b]) - f(&s[a])) / (s[b].time - s[a].time)
}

/// Mean of `v` over k-1..=k+1.
fn smooth(v: &[f64], k: usize) -> f64 {
    let (a, b) = (k.saturating_sub(1), (k + 1).min(v.len() - 1));
    v[a..=b].iter().sum::<f64>() / (b - a + 1) as f64
}

/// The derived observables of each sample: contact pressure (E/a^3), rear and front speeds
/// (a/tau), each smoothed over three samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Observables {
    pub pressure: f64,
    pub rear_speed: f64,
    pub front_speed: f64,
}

/// [`Observables`] of every sample; `c` is the contact sample.
pub fn observables(s: &[PhaseInput], ball_diameter: f64, nn: f64) -> Vec<Observables> {
    let n = s.len();
    let Some(c) = s.iter().position(|x| x.front > 0.0) else { return vec![Observables::default(); n] };
    let d = ball_diameter;
    let rear0 = s[c].rear;
    let pressure: Vec<f64> = (0..n)
        .map(|k| {
            if k < c {
                return 0.0;
            }
            let force = rate(s, k, |x| x.momentum_z);
            let x = (rear0 - s[k].rear).max(0.0);
            let r2 = if x < 0.5 * d { (d * x - x * x).max(d * nn) } else { 0.25 * d * d };
            force / (std::f64::consts::PI * r2)
        })
        .collect();
    let rear: Vec<f64> = (0..n).map(|k| -rate(s, k, |x| x.rear)).collect();
    let front: Vec<f64> = (0..n).map(|k| rate(s, k, |x| x.front)).collect();
    (0..n)
        .map(|k| Observables {
            pressure: smooth(&pressure, k),
            rear_speed: smooth(&rear, k),
            front_speed: smooth(&front, k),
        })
        .collect()
}

/// Finds the phase starts in the samples so far; `ball_diameter` and `nn` (the
/// nearest-neighbour distance) in a, `transit` = d/v in tau.
pub fn detect(s: &[PhaseInput], ball_diameter: f64, nn: f64, transit: f64) -> PhaseStarts {
    let mut out = PhaseStarts::default();
    let Some(c) = s.iter().position(|x| x.front > 0.0) else { return out };
    out.contact = Some(s[c].time);
    let n = s.len();
    // The last sample has no right neighbour: its differences are one-sided, so the
    // detectors look only at samples with both neighbours.
    let usable = n.saturating_sub(1);
    if usable <= c + 1 {
        return out;
    }
    let obs = observables(s, ball_diameter, nn);
    let p: Vec<f64> = obs.iter().map(|o| o.pressure).collect();
    let t_c = s[c].time;
    let peak_k = (c..usable)
        .take_while(|&k| s[k].time <= t_c + transit)
        .fold(c, |best, k| if p[k] > p[best] { k } else { best });
    let v = ball_diameter / transit;
    let steady = |k: usize| {
        let dt = s[k + 1].time - s[k].time;
        dt > 0.0 && (obs[k + 1].front_speed - obs[k].front_speed).abs() / dt * transit <= STEADY * v
    };
    let Some(k2) = (peak_k..usable).find(|&k| steady(k)) else { return out };
    out.quasi_steady = Some(s[k2].time);

    let Some(k3) = (k2..usable).find(|&k| {
        let flat = s[k].rear - (-s[k].front) < 2.0 * nn;
        flat || obs[k].rear_speed <= USED_UP_RATIO * obs[k].front_speed.max(0.0)
    }) else {
        return out;
    };
    out.inertial = Some(s[k3].time);

    let window = GROWTH_WINDOW * transit;
    let last_t = s[n - 1].time;
    for k in k3..n {
        if s[k].time + window > last_t {
            break;
        }
        let h = s[k].depth;
        let exceeded = s[k + 1..]
            .iter()
            .take_while(|x| x.time <= s[k].time + window)
            .any(|x| x.depth > h * (1.0 + GROWTH_TOLERANCE));
        if !exceeded && h > 0.0 {
            out.oscillation = Some(s[k].time);
            break;
        }
    }
    out
}

/// The `phases` effect's [`super::Descriptor`]: start times of the impact's four phases.
pub struct Phases;

impl super::Descriptor for Phases {
    fn name(&self) -> &'static str {
        "phases"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn register(&self, b: &mut Builder<'_>, partials: u64) {
        register(b, partials)
    }

    fn recorder(&self, _scene: &Scene, setup: &Setup) -> Option<Box<dyn Recorder>> {
        let info = &setup.info;
        Some(Box::new(PhasesRecorder {
            units: setup.units,
            probe: setup.system.probe?,
            ball_diameter: info.ball_diameter,
            nn: info.nn,
            transit: info.ball_diameter / info.speed,
            ball_mass: setup.system.ball_material.map_or(1.0, |m| m.mass),
            inputs: Vec::new(),
            starts: PhaseStarts::default(),
        }))
    }

    fn idle_state(&self) -> State {
        state(&[], &PhaseStarts::default()).unwrap_or_default()
    }

    fn summary_rows(&self, s: &Summary) -> Vec<(&'static str, String)> {
        let Some(p) = &s.phases else { return Vec::new() };
        let us = |t: Option<f64>| t.map(|t| format!("{t:.2} µs")).unwrap_or_else(|| "not found".into());
        vec![
            ("phase I (contact)", us(p.contact_us)),
            ("phase II (quasi-steady)", us(p.quasi_steady_us)),
            ("phase III (inertial)", us(p.inertial_us)),
            ("phase IV (oscillation)", us(p.oscillation_us)),
        ]
    }
}

/// The recorder's host state: the detector's inputs so far and the starts found in them.
fn state(inputs: &[PhaseInput], starts: &PhaseStarts) -> Option<State> {
    Some(vec![carry::<Vec<PhaseInput>>("phase_inputs", inputs)?, carry::<PhaseStarts>("phase_starts", starts)?])
}

/// Gathers the detector's inputs sample by sample and finds the phase starts in them; writes
/// `phases.csv` and the summary's `phases`.
struct PhasesRecorder {
    units: Units,
    probe: ProbeConfig,
    /// Ball diameter and nearest-neighbour distance, a; the ball's transit time d/v, tau.
    ball_diameter: f64,
    nn: f64,
    transit: f64,
    /// A ball particle's mass, m (1 with one metal): the GPU sums the ball's velocities.
    ball_mass: f64,
    inputs: Vec<PhaseInput>,
    starts: PhaseStarts,
}

impl Recorder for PhasesRecorder {
    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> Result<()> {
        let s = at.sample;
        let (Some(b), Some(data)) = (s.effect_read(PHASE_TOTAL), s.probe.as_ref()) else { return Ok(()) };
        let m: Vec<f32> = bytemuck::pod_collect_to_vec(b);
        self.inputs.push(PhaseInput {
            time: s.time,
            front: at.depths.front,
            rear: rear_height(&self.probe, &data.ball_hist) - at.depths.surface_z,
            momentum_z: m.first().copied().unwrap_or(0.0) as f64 * self.ball_mass,
            depth: at.floor,
        });
        self.starts = detect(&self.inputs, self.ball_diameter, self.nn, self.transit);
        ds.phase = Some(self.starts.at(s.time));
        Ok(())
    }

    fn state(&self) -> Option<State> {
        state(&self.inputs, &self.starts)
    }

    fn set_state(&mut self, states: &States) -> Result<()> {
        self.inputs = states.get("phase_inputs")?;
        self.starts = states.get("phase_starts")?;
        Ok(())
    }

    fn summarise(&self, _last: &DepthSample, summary: &mut Summary) {
        let us = |t: Option<f64>| t.map(|t| self.units.time_us(t));
        summary.phases = Some(PhaseTimes {
            contact_us: us(self.starts.contact),
            quasi_steady_us: us(self.starts.quasi_steady),
            inertial_us: us(self.starts.inertial),
            oscillation_us: us(self.starts.oscillation),
        });
    }

    fn files(&self, _out: &RunOutcome) -> Vec<(&'static str, String)> {
        self.csv().map(|t| ("phases.csv", t)).into_iter().collect()
    }
}

impl PhasesRecorder {
    /// `phases.csv`: the detector's inputs and observables per sample, physical units, with
    /// the phase as finally found.
    fn csv(&self) -> Option<String> {
        if self.inputs.is_empty() {
            return None;
        }
        let units = &self.units;
        let pressure_pa = units.energy_j / units.a_m.powi(3);
        let obs = observables(&self.inputs, self.ball_diameter, self.nn);
        let mut s = String::from(
            "time_us,phase,front_mm,rear_mm,ball_momentum_kg_m_s,contact_pressure_pa,rear_speed_m_s,front_speed_m_s\n",
        );
        for (x, o) in self.inputs.iter().zip(&obs) {
            s += &format!(
                "{:.6},{},{:.6},{:.6},{:.9e},{:.6e},{:.3},{:.3}\n",
                units.time_us(x.time),
                self.starts.at(x.time),
                units.length_mm(x.front),
                units.length_mm(x.rear),
                x.momentum_z * units.mass_kg * units.speed_m_s(1.0),
                o.pressure * pressure_pa,
                units.speed_m_s(o.rear_speed),
                units.speed_m_s(o.front_speed)
            );
        }
        Some(s)
    }
}
