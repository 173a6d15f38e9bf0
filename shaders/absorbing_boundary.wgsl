// absorbing_boundary effect (every step, after the second kick): plate particles in the
// damping layer at the plate's sides and bottom lose velocity at the rate
// max_rate * s^power, s the depth into the layer over its thickness (0 at its inner edge, 1 at
// the plate's faces); v *= exp(-rate tau) integrates the damping exactly over the step.
//#include common/params.wgsl
//#include common/step.wgsl
//#include common/absorb.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<uniform> absorbing_params: AbsorbParams;
@group(0) @binding(2) var<storage, read> step: StepState;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let k = absorb_factor(absorbing_params, pos[i], step.tau);
    if k < 1.0 {
        vel[i] = vec4<f32>(vel[i].xyz * k, 0.0);
    }
}
