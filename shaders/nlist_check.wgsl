// Neighbour list, stage 1 of every step: the largest squared displacement since the last
// build of the particles in the grid, and whether any particle escaped since (which must
// leave the lists), by atomicMax on the f32 bits (non-negative floats order like their bits;
// order-independent, so deterministic). nlist_decide reads it.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> pos_ref: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> nl_state: NlStateAtomic;

// Particles per thread, as in motion_max.
const CHUNK: u32 = 32u;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let first = global_index(wid, nwg, lid) * CHUNK;
    if first >= params.n_particles {
        return;
    }
    let end = min(first + CHUNK, params.n_particles);
    var m = 0.0;
    for (var i = first; i < end; i++) {
        let p = pos[i];
        let r = pos_ref[i];
        let escaped = (flags_of(p) & FLAG_ESCAPED) != 0u;
        if escaped != ((flags_of(r) & FLAG_ESCAPED) != 0u) {
            m = 3.0e38;
        } else if !escaped {
            let d = p.xyz - r.xyz;
            m = max(m, dot(d, d));
        }
    }
    atomicMax(&nl_state.disp2_bits, bitcast<u32>(m));
}
