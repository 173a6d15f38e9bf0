// Lennard-Jones 12-6 forces, 27-cell gather over the cell-sorted positions. One thread per
// sorted slot, so neighbouring threads share a cell and walk the same candidates. The three
// cells of a row (x-1, x, x+1) are adjacent in the sorted order, so each of the 9 rows is one
// contiguous range.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos_sorted: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> force: array<vec4<f32>>;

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
            for (var s = s0; s < s1; s++) {
                let d = pi - pos_sorted[s].xyz;
                let r2 = dot(d, d);
                if r2 < rc2 && s != t {
                    let inv2 = 1.0 / r2;
                    let s6 = inv2 * inv2 * inv2;
                    // f(r)/r = 12 (r^-14 - r^-8), positive = repulsive.
                    f += d * (12.0 * inv2 * s6 * (s6 - 1.0));
                }
            }
        }
    }
    force[sorted[t]] = vec4<f32>(f, 0.0);
}
