// Velocity Verlet, first half: v += tau/2 F; r += tau v. A particle that reaches the grid's
// outer shell of cells is marked escaped (and non-finite positions are marked too): it then
// flies free and takes part in no force.
//#include common/params.wgsl
//#include common/step.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> step: StepState;
@group(0) @binding(2) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let tau = step.tau;
    var p = pos[i];
    var v = vel[i].xyz;
    var flags = flags_of(p);
    if (flags & FLAG_ESCAPED) == 0u {
        v += (0.5 * tau) * force[i].xyz;
    }
    let x = p.xyz + tau * v;
    if (flags & FLAG_ESCAPED) == 0u {
        if !is_finite3(x) || !is_finite3(v) {
            flags |= FLAG_ESCAPED | FLAG_NONFINITE;
        } else if !in_interior(cell_coords(x, params), params) {
            flags |= FLAG_ESCAPED;
        }
    }
    pos[i] = vec4<f32>(x, f32(flags));
    vel[i] = vec4<f32>(v, 0.0);
}
