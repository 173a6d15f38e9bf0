// ejecta effect (on sample steps): per workgroup, the count and summed velocity (momentum,
// m = 1) of particles more than `height` above the plate's surface and moving away from it
// (escaped ones included: they fly free); fixed-order sums.
//#include common/params.wgsl

// The host writes it from src/sim/effects/ejecta.rs (EjectaParams); tests/bindings.rs checks the two layouts.
struct EjectaParams {
    height: f32,
    _pad0: f32,
    _pad1: f32,
    _pad2: f32,
}

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<uniform> ejecta_params: EjectaParams;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> surface_total: vec2<f32>;
@group(0) @binding(5) var<storage, read_write> ejecta_partials: array<vec4<f32>>;

var<workgroup> acc: array<vec4<f32>, 64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    var mine = vec4<f32>(0.0);
    if i < params.n_particles {
        let p = pos[i];
        let v = vel[i].xyz;
        let surface = surface_total.x / max(surface_total.y, 1.0);
        if (flags_of(p) & FLAG_NONFINITE) == 0u && p.z > surface + ejecta_params.height && v.z > 0.0 {
            mine = vec4<f32>(1.0, v);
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
        ejecta_partials[wid.y * nwg.x + wid.x] = acc[0];
    }
}
