// Lennard-Jones 12-6 forces from the neighbour list (see common/nlist.wgsl): one thread per
// cluster of CLUSTER sorted slots walks the set bits of its masks and reads each neighbour's
// current position (pos_sorted, refreshed by nlist_gather) once for all 8 members. The slots
// and masks are those of the last build, valid while no particle has moved more than half
// the skin since (nlist_check). A cluster whose mask overflowed walks the 27 cells of the
// last build instead (its members' cells then taken from pos_ref), which hold every particle
// within cutoff + skin.
//
// The members are named registers: on lavapipe an array indexed in the inner loop went to
// memory and cost 45% more time. force.w counts the neighbours within params.coord_r2 (for
// the renderer's culling).
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos_sorted: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> pos_ref: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> nl_count: array<u32>;
@group(0) @binding(6) var<storage, read> nl_list: array<u32>;
@group(0) @binding(7) var<storage, read_write> force: array<vec4<f32>>;

// Force on a particle at p (particle i) from the 27 cells around its cell at the last build.
fn walk(p: vec3<f32>, i: u32, rc2: f32) -> vec4<f32> {
    var f = vec4<f32>(0.0);
    if i == INVALID {
        return f;
    }
    let c = cell_coords(pos_ref[i].xyz, params);
    let sb = params.sub_bins;
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            let row = cell_index(vec3<i32>(c.x, c.y + dy, c.z + dz), params);
            let s1 = cell_start[(row + 2u) * sb];
            for (var s = cell_start[(row - 1u) * sb]; s < s1; s++) {
                f += lj_pair(p, pos_sorted[s].xyz, rc2);
            }
        }
    }
    return f;
}

fn put(i: u32, f: vec4<f32>) {
    if i != INVALID {
        force[i] = f;
    }
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    let t0 = c * CLUSTER;
    if t0 >= cell_start[params.n_cells] {
        return;
    }
    let rc2 = params.rc2;
    let p0 = pos_sorted[t0].xyz;
    let p1 = pos_sorted[t0 + 1u].xyz;
    let p2 = pos_sorted[t0 + 2u].xyz;
    let p3 = pos_sorted[t0 + 3u].xyz;
    let p4 = pos_sorted[t0 + 4u].xyz;
    let p5 = pos_sorted[t0 + 5u].xyz;
    let p6 = pos_sorted[t0 + 6u].xyz;
    let p7 = pos_sorted[t0 + 7u].xyz;
    var f0 = vec4<f32>(0.0);
    var f1 = vec4<f32>(0.0);
    var f2 = vec4<f32>(0.0);
    var f3 = vec4<f32>(0.0);
    var f4 = vec4<f32>(0.0);
    var f5 = vec4<f32>(0.0);
    var f6 = vec4<f32>(0.0);
    var f7 = vec4<f32>(0.0);
    let count = nl_count[c];
    if count != NL_OVERFLOW {
        let stride = params.n_clusters;
        for (var q = 0u; q < count; q++) {
            let pj = pos_sorted[nl_list[q * stride + c]].xyz;
            f0 += lj_pair(p0, pj, rc2);
            f1 += lj_pair(p1, pj, rc2);
            f2 += lj_pair(p2, pj, rc2);
            f3 += lj_pair(p3, pj, rc2);
            f4 += lj_pair(p4, pj, rc2);
            f5 += lj_pair(p5, pj, rc2);
            f6 += lj_pair(p6, pj, rc2);
            f7 += lj_pair(p7, pj, rc2);
        }
    } else {
        f0 = walk(p0, sorted[t0], rc2);
        f1 = walk(p1, sorted[t0 + 1u], rc2);
        f2 = walk(p2, sorted[t0 + 2u], rc2);
        f3 = walk(p3, sorted[t0 + 3u], rc2);
        f4 = walk(p4, sorted[t0 + 4u], rc2);
        f5 = walk(p5, sorted[t0 + 5u], rc2);
        f6 = walk(p6, sorted[t0 + 6u], rc2);
        f7 = walk(p7, sorted[t0 + 7u], rc2);
    }
    put(sorted[t0], f0);
    put(sorted[t0 + 1u], f1);
    put(sorted[t0 + 2u], f2);
    put(sorted[t0 + 3u], f3);
    put(sorted[t0 + 4u], f4);
    put(sorted[t0 + 5u], f5);
    put(sorted[t0 + 6u], f6);
    put(sorted[t0 + 7u], f7);
}
