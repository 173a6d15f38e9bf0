//! `adaptive_step`: the variable step tau_k = min(cap, 2 d / (v + sqrt(v^2 + 2 a d))), from
//! the largest speed and acceleration at the end of the previous step (`motion_max`, after
//! the forces at set-up and at the end of every step) and chosen at the start of each step
//! (`step_size`), which logs it in `tau_log` for the host's clock. Named by
//! `integrator.kind = "adaptive"`; registered last so that its maxima see the velocities
//! after every other effect's corrections.

use crate::sim::plan::{BufferKind, Builder, Dispatch, Stage};
use crate::sim::setup::StepPolicy;

pub fn register(b: &mut Builder<'_>) {
    if !matches!(b.sys.step, StepPolicy::Adaptive { .. }) {
        return;
    }
    b.buffer("tau_log", 4 * b.sys.sample_every.max(1) as u64, BufferKind::Storage, None);
    let motion = b.pass("motion_max", "motion_max", &["params", "pos", "vel", "force", "step"], Dispatch::MotionChunks);
    let size = b.pass("step_size", "step_size", &["params", "step", "tau_log"], Dispatch::Single);
    b.at(Stage::Setup, motion);
    b.at(Stage::StepStart, size);
    // After the second kick every step: run by the kick itself when no other correction comes
    // between (shaders/verlet_kick.wgsl).
    b.after_kick_fusible(motion, &[]);
}

/// The `adaptive_step` effect's [`super::Descriptor`]: the variable step.
pub struct AdaptiveStep;

impl super::Descriptor for AdaptiveStep {
    fn name(&self) -> &'static str {
        "adaptive_step"
    }

    fn register(&self, b: &mut Builder<'_>, _partials: u64) {
        register(b)
    }
}
