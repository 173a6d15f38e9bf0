// Velocity Verlet, second half: v += tau/2 F with the forces at the new positions.
//#include common/params.wgsl
//#include common/step.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> step: StepState;
@group(0) @binding(2) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    if (flags_of(pos[i]) & FLAG_ESCAPED) != 0u {
        return;
    }
    let v = vel[i].xyz + (0.5 * step.tau) * force[i].xyz;
    vel[i] = vec4<f32>(v, 0.0);
}
