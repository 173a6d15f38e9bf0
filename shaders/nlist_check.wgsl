// Neighbour list, every step after the drift: for each sorted slot of the last build,
//  - the particle's current position into pos_sorted, for the forces (padding slots keep
//    their far position; on a step that rebuilds, bin_order writes the new order over it);
//  - the largest squared displacement since the last build, and whether any particle escaped
//    since (it must leave the lists), by atomicMax on the f32 bits (non-negative floats order
//    like their bits; order-independent, so deterministic). nlist_decide reads it.
// A particle that had escaped at the last build is in no slot; it stays escaped, so no change
// is missed. Walking the slots (not the particles) lets one pass do both jobs.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> pos_ref: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> pos_sorted: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> nl_state: NlStateAtomic;

// Slots per thread, as in motion_max: one atomicMax per thread (laid out by chunk_first).
const CHUNK: u32 = 32u;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let first = chunk_first(wid, nwg, lid, CHUNK);
    let slots = cell_start[params.n_cells];
    var m = 0.0;
    for (var k = 0u; k < CHUNK; k++) {
        let s = first + k * WG;
        if s >= slots {
            break;
        }
        let i = sorted[s];
        if i == INVALID {
            continue;
        }
        let p = pos[i];
        pos_sorted[s] = p;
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
