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
// Four slots' particles to a load (on lavapipe a load with a per-lane address costs the same
// whatever its width); the buffer holds n_clusters * CLUSTER slots, a multiple of 4.
@group(0) @binding(2) var<storage, read> sorted: array<vec4<u32>>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> pos_ref: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> pos_sorted: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> nl_state: NlStateAtomic;

// Slots per thread, as in motion_max: one atomicMax per thread (laid out by chunk_first, in
// groups of 4 slots).
const CHUNK: u32 = 32u;

// Slot s holding particle i: its current position into pos_sorted, and its squared
// displacement since the build (3e38 if it escaped or came back since; 0 for none).
fn visit(s: u32, i: u32) -> f32 {
    if i == INVALID {
        return 0.0;
    }
    let p = pos[i];
    pos_sorted[s] = p;
    let r = pos_ref[i];
    let escaped = (flags_of(p) & FLAG_ESCAPED) != 0u;
    if escaped != ((flags_of(r) & FLAG_ESCAPED) != 0u) {
        return 3.0e38;
    }
    if escaped {
        return 0.0;
    }
    let d = p.xyz - r.xyz;
    return dot(d, d);
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let first = chunk_first(wid, nwg, lid, CHUNK / 4u);
    let slots = cell_start[params.n_cells];
    var m = 0.0;
    for (var k = 0u; k < CHUNK / 4u; k++) {
        let g = first + k * WG;
        let s = 4u * g;
        if s >= slots {
            break;
        }
        // (Rows hold a multiple of CLUSTER slots, so all 4 exist; checked all the same.)
        let ids = sorted[g];
        m = max(m, visit(s, ids.x));
        if s + 1u < slots {
            m = max(m, visit(s + 1u, ids.y));
        }
        if s + 2u < slots {
            m = max(m, visit(s + 2u, ids.z));
        }
        if s + 3u < slots {
            m = max(m, visit(s + 3u, ids.w));
        }
    }
    atomicMax(&nl_state.disp2_bits, bitcast<u32>(m));
}
