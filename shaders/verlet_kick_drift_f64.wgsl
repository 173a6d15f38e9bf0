// Velocity Verlet, first half, with the integrator state in f64: v += tau/2 F; r += tau v,
// accumulated in `state64` (x, y, z, vx, vy, vz per particle); `pos` and `vel` receive the
// state rounded to f32 for binning, forces, depth and rendering. Escapes are marked as in
// verlet_kick_drift.wgsl. Needs SHADER_F64.
//#include common/params.wgsl
//#include common/step.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> step: StepState;
@group(0) @binding(2) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> state64: array<f64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let tau = f64(step.tau);
    let b = 6u * i;
    var x = vec3<f64>(state64[b], state64[b + 1u], state64[b + 2u]);
    var v = vec3<f64>(state64[b + 3u], state64[b + 4u], state64[b + 5u]);
    var flags = flags_of(pos[i]);
    if (flags & FLAG_ESCAPED) == 0u {
        v += (0.5lf * tau) * vec3<f64>(force[i].xyz);
    }
    x += tau * v;
    let x32 = vec3<f32>(x);
    let v32 = vec3<f32>(v);
    if (flags & FLAG_ESCAPED) == 0u {
        if !is_finite3(x32) || !is_finite3(v32) {
            flags |= FLAG_ESCAPED | FLAG_NONFINITE;
        } else if !in_interior(cell_coords(x32, params), params) {
            flags |= FLAG_ESCAPED;
        }
    }
    state64[b] = x.x;
    state64[b + 1u] = x.y;
    state64[b + 2u] = x.z;
    state64[b + 3u] = v.x;
    state64[b + 4u] = v.y;
    state64[b + 5u] = v.z;
    pos[i] = vec4<f32>(x32, f32(flags));
    vel[i] = vec4<f32>(v32, 0.0);
}
