// Adaptive step, stage 1: the largest squared speed and squared acceleration (m = 1) of the
// particles still in the grid, with atomicMax on the f32 bit patterns (non-negative floats
// order like their bits). Order-independent, so deterministic.
//#include common/params.wgsl
//#include common/step.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> step: StepAtomics;

// Particles per thread: each thread keeps its own maxima over a contiguous chunk and makes one
// atomicMax per quantity, with no workgroup barrier (barriers are costly on CPU adapters).
// With the default scenes the plan fuses this pass into verlet_kick at every step and runs it
// alone only at set-up (or after another effect's velocity correction).
const CHUNK: u32 = 32u;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let first = global_index(wid, nwg, lid) * CHUNK;
    if first >= params.n_particles {
        return;
    }
    let end = min(first + CHUNK, params.n_particles);
    var v2 = 0.0;
    var a2 = 0.0;
    for (var i = first; i < end; i++) {
        if (flags_of(pos[i]) & FLAG_ESCAPED) == 0u {
            let v = vel[i].xyz;
            let a = force[i].xyz;
            v2 = max(v2, dot(v, v));
            a2 = max(a2, dot(a, a));
        }
    }
    atomicMax(&step.vmax2_bits, bitcast<u32>(v2));
    atomicMax(&step.amax2_bits, bitcast<u32>(a2));
}
