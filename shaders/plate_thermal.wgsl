// temperature effect (on sample steps): per workgroup, the summed velocity and squared speed
// of the plate's particles (not the ball, not escaped or non-finite ones) and their count;
// fixed-order sums, so the plate's thermal kinetic energy per particle in its own frame can be
// formed on the host.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> thermal_partials: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> thermal_count_partials: array<vec4<f32>>;

var<workgroup> acc: array<vec4<f32>, 64>;
var<workgroup> cnt: array<f32, 64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    var mine = vec4<f32>(0.0);
    var one = 0.0;
    if i < params.n_particles {
        let flags = flags_of(pos[i]);
        if (flags & (FLAG_BALL | FLAG_ESCAPED | FLAG_NONFINITE)) == 0u {
            let v = vel[i].xyz;
            mine = vec4<f32>(v, dot(v, v));
            one = 1.0;
        }
    }
    acc[lid] = mine;
    cnt[lid] = one;
    workgroupBarrier();
    for (var off = 32u; off > 0u; off >>= 1u) {
        if lid < off {
            acc[lid] += acc[lid + off];
            cnt[lid] += cnt[lid + off];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        let w = wid.y * nwg.x + wid.x;
        thermal_partials[w] = acc[0];
        thermal_count_partials[w] = vec4<f32>(cnt[0], 0.0, 0.0, 0.0);
    }
}
