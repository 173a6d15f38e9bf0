// Lennard-Jones 12-6 forces from the neighbour list (see common/nlist.wgsl): one thread per
// cluster of CLUSTER sorted slots walks its list of slots, four indices to a load, and reads
// each neighbour's current position (pos_sorted, refreshed by nlist_check) once for all 8
// members. On lavapipe every load with a per-lane index runs lane by lane, so one vec4 load
// for four indices saves three of every eight such loads (the pass took 23% less time). The
// slots and masks are those of the last build, valid while no particle has moved more than half
// the skin since (nlist_check). A cluster whose mask overflowed (about 5 in 13 600 at 100k
// particles) walks the union of its members' 27 cells of the last build instead, once for
// all 8 members.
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
@group(0) @binding(6) var<storage, read> nl_list: array<vec4<u32>>;
@group(0) @binding(7) var<storage, read_write> force: array<vec4<f32>>;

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
        let groups = (count + NL_GROUP - 1u) / NL_GROUP;
        for (var g = 0u; g < groups; g++) {
            let js = nl_list[g * stride + c];
            let px = pos_sorted[js.x].xyz;
            f0 += lj_pair(p0, px, rc2);
            f1 += lj_pair(p1, px, rc2);
            f2 += lj_pair(p2, px, rc2);
            f3 += lj_pair(p3, px, rc2);
            f4 += lj_pair(p4, px, rc2);
            f5 += lj_pair(p5, px, rc2);
            f6 += lj_pair(p6, px, rc2);
            f7 += lj_pair(p7, px, rc2);
            let py = pos_sorted[js.y].xyz;
            f0 += lj_pair(p0, py, rc2);
            f1 += lj_pair(p1, py, rc2);
            f2 += lj_pair(p2, py, rc2);
            f3 += lj_pair(p3, py, rc2);
            f4 += lj_pair(p4, py, rc2);
            f5 += lj_pair(p5, py, rc2);
            f6 += lj_pair(p6, py, rc2);
            f7 += lj_pair(p7, py, rc2);
            let pz = pos_sorted[js.z].xyz;
            f0 += lj_pair(p0, pz, rc2);
            f1 += lj_pair(p1, pz, rc2);
            f2 += lj_pair(p2, pz, rc2);
            f3 += lj_pair(p3, pz, rc2);
            f4 += lj_pair(p4, pz, rc2);
            f5 += lj_pair(p5, pz, rc2);
            f6 += lj_pair(p6, pz, rc2);
            f7 += lj_pair(p7, pz, rc2);
            let pw = pos_sorted[js.w].xyz;
            f0 += lj_pair(p0, pw, rc2);
            f1 += lj_pair(p1, pw, rc2);
            f2 += lj_pair(p2, pw, rc2);
            f3 += lj_pair(p3, pw, rc2);
            f4 += lj_pair(p4, pw, rc2);
            f5 += lj_pair(p5, pw, rc2);
            f6 += lj_pair(p6, pw, rc2);
            f7 += lj_pair(p7, pw, rc2);
        }
    } else {
        // The union of the members' 27 cells at the last build (their cells from pos_ref; a
        // cluster lies in one row of cells), walked once for all 8 members: it holds every
        // particle within cutoff + skin of any of them then, and the others add nothing.
        let c0 = cell_coords(pos_ref[sorted[t0]].xyz, params);
        var x0 = c0.x;
        var x1 = c0.x;
        for (var k = 1u; k < CLUSTER; k++) {
            let i = sorted[t0 + k];
            if i != INVALID {
                let x = cell_coords(pos_ref[i].xyz, params).x;
                x0 = min(x0, x);
                x1 = max(x1, x);
            }
        }
        let sb = params.sub_bins;
        for (var dz = -1; dz <= 1; dz++) {
            for (var dy = -1; dy <= 1; dy++) {
                let row = cell_index(vec3<i32>(0, c0.y + dy, c0.z + dz), params);
                let s1 = cell_start[(row + u32(x1) + 2u) * sb];
                for (var s = cell_start[(row + u32(x0) - 1u) * sb]; s < s1; s++) {
                    let pj = pos_sorted[s].xyz;
                    f0 += lj_pair(p0, pj, rc2);
                    f1 += lj_pair(p1, pj, rc2);
                    f2 += lj_pair(p2, pj, rc2);
                    f3 += lj_pair(p3, pj, rc2);
                    f4 += lj_pair(p4, pj, rc2);
                    f5 += lj_pair(p5, pj, rc2);
                    f6 += lj_pair(p6, pj, rc2);
                    f7 += lj_pair(p7, pj, rc2);
                }
            }
        }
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
