// Neighbour list, on rebuilds after nlist_build: each cluster's masks written out as a list of
// slots in groups of NL_GROUP (entry q of cluster c is component q % 4 of its group q / 4, in
// the blocked layout of common/nlist.wgsl; the last group filled up with pad_slot()) for the
// force kernel. On lavapipe the build's conditional store per neighbour cost more than the
// build's loads; here every lane stores on every iteration. A cluster with more than params.list_cap neighbours is marked
// NL_OVERFLOW (the force kernel then walks its cells) and counted.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read_write> nl_count: array<u32>;
@group(0) @binding(3) var<storage, read> nl_base: array<u32>;
@group(0) @binding(4) var<storage, read> nl_mask: array<vec4<u32>>;
@group(0) @binding(5) var<storage, read_write> nl_list: array<u32>;
@group(0) @binding(6) var<storage, read_write> nl_state: NlStateAtomic;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    if c * CLUSTER >= cell_start[params.n_cells] {
        return;
    }
    let count = nl_count[c];
    if count == NL_OVERFLOW {
        return;
    }
    if count > params.list_cap {
        nl_count[c] = NL_OVERFLOW;
        atomicAdd(&nl_state.overflows, 1u);
        return;
    }
    let per = params.list_cap / NL_GROUP;
    var q = 0u;
    for (var r = 0u; r < NL_ROWS; r++) {
        let base = nl_base[blocked(c, r, NL_ROWS)];
        let m = nl_mask[blocked(c, r, NL_ROWS)];
        var m0 = m.x;
        var m1 = m.y;
        var m2 = m.z;
        var m3 = m.w;
        let end = q + countOneBits(m0) + countOneBits(m1) + countOneBits(m2) + countOneBits(m3);
        for (; q < end; q++) {
            // The lowest set bit, picked without branches.
            let w = select(select(select(3u, 2u, m2 != 0u), 1u, m1 != 0u), 0u, m0 != 0u);
            let mw = select(select(select(m3, m2, w == 2u), m1, w == 1u), m0, w == 0u);
            let low = mw & (mw - 1u);
            m0 = select(m0, low, w == 0u);
            m1 = select(m1, low, w == 1u);
            m2 = select(m2, low, w == 2u);
            m3 = select(m3, low, w == 3u);
            nl_list[entry(q, per, c)] = base + 32u * w + countTrailingZeros(mw);
        }
    }
    for (; q % NL_GROUP != 0u; q++) {
        nl_list[entry(q, per, c)] = pad_slot();
    }
}

// Where entry q of cluster c lies in the list (`per` groups a cluster), seen as words.
fn entry(q: u32, per: u32, c: u32) -> u32 {
    return blocked(c, q / NL_GROUP, per) * NL_GROUP + q % NL_GROUP;
}
