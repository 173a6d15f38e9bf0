// Neighbour list, build (only on steps that rebuild, see nlist_decide): for each cluster of
// CLUSTER consecutive sorted slots, the particles within the list radius (cutoff + skin) of
// any member, as a slot range and bit mask per row of the stencil (see common/nlist.wgsl).
// Cells are at least the list radius wide and binned by octant (params.sub_bins = 8), so the
// members of a cluster are close together, while each row of cells x-1..x+1 is still one
// contiguous range of slots; a cluster never spans two rows (nlist_pad). One walk over the
// union of the members' stencils loads each candidate once for all of them; on lavapipe the
// build is bound by these loads, and writing a mask instead of an index per neighbour
// halved its cost.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> pos_sorted: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> nl_count: array<u32>;
@group(0) @binding(4) var<storage, read_write> nl_base: array<u32>;
@group(0) @binding(5) var<storage, read_write> nl_mask: array<vec4<u32>>;
@group(0) @binding(6) var<storage, read_write> nl_state: NlStateAtomic;

fn d2(a: vec3<f32>, b: vec3<f32>) -> f32 {
    let d = a - b;
    return dot(d, d);
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    let t0 = c * CLUSTER;
    if t0 >= cell_start[params.n_cells] {
        return;
    }
    // The slots of a row are a multiple of CLUSTER, so all 8 exist; padding ones sit at the
    // row's end, far away, and change no minimum distance.
    let p0 = pos_sorted[t0].xyz;
    let p1 = pos_sorted[t0 + 1u].xyz;
    let p2 = pos_sorted[t0 + 2u].xyz;
    let p3 = pos_sorted[t0 + 3u].xyz;
    let p4 = pos_sorted[t0 + 4u].xyz;
    let p5 = pos_sorted[t0 + 5u].xyz;
    let p6 = pos_sorted[t0 + 6u].xyz;
    let p7 = pos_sorted[t0 + 7u].xyz;
    // The first slot is always a real particle; the members' cells run along x from its cell
    // to the last real member's.
    let c0 = cell_coords(p0, params);
    var x1 = c0.x;
    let members = array<vec3<f32>, 8>(p0, p1, p2, p3, p4, p5, p6, p7);
    for (var k = 1u; k < CLUSTER; k++) {
        if is_real(members[k]) {
            x1 = max(x1, cell_coords(members[k], params).x);
        }
    }
    let rl2 = params.rl2;
    let sb = params.sub_bins;
    let span = 32u * NL_WORDS;
    var count = 0u;
    var overflow = false;
    var k = 0u;
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            let row = cell_index(vec3<i32>(0, c0.y + dy, c0.z + dz), params);
            let s1 = cell_start[(row + u32(x1) + 2u) * sb];
            var base = INVALID;
            var m0 = 0u;
            var m1 = 0u;
            var m2 = 0u;
            var m3 = 0u;
            for (var s = cell_start[(row + u32(c0.x) - 1u) * sb]; s < s1; s++) {
                let pj = pos_sorted[s].xyz;
                let m = min(min(min(d2(p0, pj), d2(p1, pj)), min(d2(p2, pj), d2(p3, pj))),
                            min(min(d2(p4, pj), d2(p5, pj)), min(d2(p6, pj), d2(p7, pj))));
                if m < rl2 {
                    if base == INVALID {
                        base = s;
                    }
                    let off = s - base;
                    overflow = overflow || off >= span;
                    let bit = 1u << (off & 31u);
                    let w = off >> 5u;
                    m0 |= select(0u, bit, w == 0u);
                    m1 |= select(0u, bit, w == 1u);
                    m2 |= select(0u, bit, w == 2u);
                    m3 |= select(0u, bit, w == 3u);
                }
            }
            count += countOneBits(m0) + countOneBits(m1) + countOneBits(m2) + countOneBits(m3);
            nl_base[blocked(c, k, NL_ROWS)] = select(0u, base, base != INVALID);
            nl_mask[blocked(c, k, NL_ROWS)] = vec4<u32>(m0, m1, m2, m3);
            k++;
        }
    }
    nl_count[c] = select(count, NL_OVERFLOW, overflow);
    atomicMax(&nl_state.max_count, count);
    atomicAdd(&nl_state.last_pairs, count);
    atomicAdd(&nl_state.last_clusters, 1u);
    if overflow {
        atomicAdd(&nl_state.overflows, 1u);
    }
}
