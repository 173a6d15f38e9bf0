// phases effect (on sample steps): per workgroup, the ball's summed z velocity (its z
// momentum, m = 1) and particle count, for the force on the ball; fixed-order sums.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> phase_partials: array<vec2<f32>>;

var<workgroup> acc: array<vec2<f32>, 64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    var mine = vec2<f32>(0.0);
    if i < params.n_particles {
        let flags = flags_of(pos[i]);
        if (flags & FLAG_BALL) != 0u && (flags & FLAG_NONFINITE) == 0u {
            mine = vec2<f32>(vel[i].z, 1.0);
        }
    }
    acc[lid] = mine;
    workgroupBarrier();
    for (var off = 32u; off > 0u; off >>= 1u) {
        if lid < off {
            acc[lid] += acc[lid + off];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        phase_partials[wid.y * nwg.x + wid.x] = acc[0];
    }
}
