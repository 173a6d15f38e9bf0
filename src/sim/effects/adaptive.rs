//! `adaptive_step`: the variable step tau_k = min(cap, 2 d / (v + sqrt(v^2 + 2 a d))), from
//! the largest speed and acceleration at the end of the previous step (`motion_max`, after
//! the forces at set-up and at the end of every step) and chosen at the start of each step
//! (`step_size`), which logs it in `tau_log` for the host's clock. Named by
//! `integrator.kind = "adaptive"`; registered last so that its maxima see the velocities
//! after every other effect's corrections.

use crate::sim::buffers::{self as buf, Buf};
use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::StepPolicy;

/// Its buffer.
pub const TAU_LOG: Buf = Buf::named("tau_log");

/// Its WGSL stage (name = file stem in shaders/, source).
pub const STAGES: &[(&str, &str)] = &[("step_size", include_str!("../../../shaders/step_size.wgsl"))];

pub fn register(b: &mut Builder<'_>) {
    if !matches!(b.sys.step, StepPolicy::Adaptive { .. }) {
        return;
    }
    b.buffer(TAU_LOG, 4 * b.sys.sample_every.max(1) as u64, BufferKind::Storage, None);
    let motion = b.pass(
        "motion_max",
        "motion_max",
        &[buf::PARAMS, buf::POS, buf::VEL, buf::FORCE, buf::STEP],
        Dispatch::MotionChunks,
    );
    let size = b.pass("step_size", "step_size", &[buf::PARAMS, buf::STEP, TAU_LOG], Dispatch::Single);
    b.at(Stage::Setup, motion);
    b.at(Stage::StepStart, size);
    // After the second kick every step: run by the kick itself when no other correction comes
    // between (shaders/verlet_kick.wgsl).
    b.after_kick_fusible(motion, &[]);
    // The host's clock adds up the logged steps.
    b.read_on_clock(buf::STEP);
    b.read_on_clock(TAU_LOG);
}

/// The `adaptive_step` effect's [`super::Descriptor`]: the variable step.
pub struct AdaptiveStep;

impl super::Descriptor for AdaptiveStep {
    fn name(&self) -> &'static str {
        "adaptive_step"
    }

    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        STAGES
    }

    fn register(&self, b: &mut Builder<'_>, _partials: u64) {
        register(b)
    }
}
