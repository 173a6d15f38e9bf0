// Lennard-Jones 12-6 forces, 27-cell gather over the cell-sorted positions. One thread per
// sorted slot, so neighbouring threads share a cell and walk the same candidates. The three
// cells of a row (x-1, x, x+1) are adjacent in the sorted order, so each of the 9 rows is one
// contiguous range, walked 4 candidates per iteration (measured ~8% faster on lavapipe than
// one; a workgroup per cell or per row of cells, which makes every load uniform, was 2x slower).
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos_sorted: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> force: array<vec4<f32>>;

fn pair(pi: vec3<f32>, pj: vec4<f32>, ok: bool, rc2: f32) -> vec3<f32> {
    let d = pi - pj.xyz;
    let r2 = dot(d, d);
    let near = ok && r2 < rc2 && r2 > 0.0;
    let inv2 = 1.0 / select(1.0, r2, near);
    let s6 = inv2 * inv2 * inv2;
    return d * select(0.0, 12.0 * inv2 * s6 * (s6 - 1.0), near);
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let t = global_index(wid, nwg, lid);
    if t >= cell_start[params.n_cells] {
        return;
    }
    let pi = pos_sorted[t].xyz;
    let c = cell_coords(pi, params);
    let rc2 = params.rc2;
    var f = vec3<f32>(0.0);
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            let row = cell_index(vec3<i32>(c.x, c.y + dy, c.z + dz), params);
            let s0 = cell_start[row - 1u];
            let s1 = cell_start[row + 2u];
            for (var s = s0; s < s1; s += 4u) {
                // pos_sorted has 4 padding entries, so s + 3 is always readable.
                f += pair(pi, pos_sorted[s], true, rc2);
                f += pair(pi, pos_sorted[s + 1u], s + 1u < s1, rc2);
                f += pair(pi, pos_sorted[s + 2u], s + 2u < s1, rc2);
                f += pair(pi, pos_sorted[s + 3u], s + 3u < s1, rc2);
            }
        }
    }
    force[sorted[t]] = vec4<f32>(f, 0.0);
}
