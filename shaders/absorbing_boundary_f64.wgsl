// absorbing_boundary effect with the integrator state in f64 (integrator.precision = "f64"),
// every step after the second kick: as absorbing_boundary.wgsl, but the damping factor is
// applied to the f64 velocity in `state64`, and `vel` receives the rounded f32 copy. Needs
// SHADER_F64.
//#include common/params.wgsl
//#include common/step.wgsl
//#include common/absorb.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<uniform> absorbing_params: AbsorbParams;
@group(0) @binding(2) var<storage, read> step: StepState;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> state64: array<f64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let k = absorb_factor(absorbing_params, pos[i], step.tau);
    if k < 1.0 {
        let b = 6u * i;
        let v = vec3<f64>(state64[b + 3u], state64[b + 4u], state64[b + 5u]) * f64(k);
        state64[b + 3u] = v.x;
        state64[b + 4u] = v.y;
        state64[b + 5u] = v.z;
        vel[i] = vec4<f32>(vec3<f32>(v), 0.0);
    }
}
