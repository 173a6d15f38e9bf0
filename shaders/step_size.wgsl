// Adaptive step, stage 2 (one thread): the step tau_k that keeps the largest displacement
// v tau + a tau^2 / 2 within params.max_displacement, capped at params.tau_cap; it is
// logged for the host's clock and the maxima are reset for the next step.
//#include common/params.wgsl
//#include common/step.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> step: StepState;
@group(0) @binding(2) var<storage, read_write> tau_log: array<f32>;

@compute @workgroup_size(1)
fn main() {
    let v = sqrt(bitcast<f32>(step.vmax2_bits));
    let a = sqrt(bitcast<f32>(step.amax2_bits));
    let d = params.max_displacement;
    // Positive root of a/2 tau^2 + v tau - d = 0, in the form that does not cancel.
    let tau_d = 2.0 * d / (v + sqrt(v * v + 2.0 * a * d));
    var tau = params.tau_cap;
    if tau_d < tau {
        tau = tau_d;
    }
    step.tau = tau;
    tau_log[step.count % params.n_log] = tau;
    step.count += 1u;
    step.vmax2_bits = 0u;
    step.amax2_bits = 0u;
}
