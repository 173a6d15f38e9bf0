// Adaptive step, stage 1: the largest squared speed and squared acceleration (m = 1) of the
// particles still in the grid, reduced per workgroup and then with atomicMax on the f32 bit
// patterns (non-negative floats order like their bits). Order-independent, so deterministic.
//#include common/params.wgsl
//#include common/step.wgsl

struct StepAtomics {
    tau: f32,
    vmax2_bits: atomic<u32>,
    amax2_bits: atomic<u32>,
    count: u32,
}

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> step: StepAtomics;

var<workgroup> vmax: array<f32, 64>;
var<workgroup> amax: array<f32, 64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    var v2 = 0.0;
    var a2 = 0.0;
    if i < params.n_particles && (flags_of(pos[i]) & FLAG_ESCAPED) == 0u {
        let v = vel[i].xyz;
        let a = force[i].xyz;
        v2 = dot(v, v);
        a2 = dot(a, a);
    }
    vmax[lid] = v2;
    amax[lid] = a2;
    workgroupBarrier();
    for (var off = 32u; off > 0u; off >>= 1u) {
        if lid < off {
            vmax[lid] = max(vmax[lid], vmax[lid + off]);
            amax[lid] = max(amax[lid], amax[lid + off]);
        }
        workgroupBarrier();
    }
    if lid == 0u {
        atomicMax(&step.vmax2_bits, bitcast<u32>(vmax[0]));
        atomicMax(&step.amax2_bits, bitcast<u32>(amax[0]));
    }
}
