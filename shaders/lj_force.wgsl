// Lennard-Jones 12-6 forces, 27-cell gather over the cell-sorted positions.
//
// Each thread takes PER_THREAD consecutive sorted slots (nearly always one or two adjacent
// cells of one row) and walks the union of their candidate ranges once, so each candidate
// position is loaded once for PER_THREAD pair evaluations. On lavapipe the one-slot kernel was
// bound by these per-lane loads (1.5e6 particle-steps/s at 100k particles; 1.7e6 with the
// arithmetic removed, 3.6e6 with the loads removed); 4 slots gave 2.4e6, 5 and 6 about 2.8e6,
// 7 and 8 less (register pressure). Keep PER_THREAD equal to FORCE_SLOTS in src/sim/params.rs.
//
// A candidate from a neighbour slot's stencil lies at least one cell (>= the cutoff) away and
// adds exactly zero, so every particle's force is the same sum, in the same order, as a
// one-particle-per-thread walk. The cells x-1..x+1 of a row are adjacent in the sorted order,
// so each of the 9 rows is one contiguous range. When the slots straddle two rows of cells
// (rare), each walks its own ranges.
//
// With two metals (`two_materials`) each pair's force is scaled by its bond energy
// (bond_energy of the two bodies) and each sum divided by the particle's mass (per_mass), so
// `force` holds accelerations and the integrators, f32 or f64, fused or not, and the adaptive
// step's bound read it unchanged. With one metal (m = E = 1) the section is not compiled and
// the stage is the one-metal kernel, line for line.
//#include common/params.wgsl
//#include common/nlist.wgsl

const PER_THREAD: u32 = 5u;

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos_sorted: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> force: array<vec4<f32>>;

// Force on one particle at p from the 27 cells around cell c.
fn single(p: vec3<f32>, c: vec3<i32>, rc2: f32) -> vec4<f32> {
    var f = vec4<f32>(0.0);
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            let row = cell_index(vec3<i32>(c.x, c.y + dy, c.z + dz), params);
            let s1 = cell_start[row + 2u];
            for (var s = cell_start[row - 1u]; s < s1; s++) {
                f += lj_pair(p, pos_sorted[s].xyz, rc2);
            }
        }
    }
    return f;
}

//#if two_materials
// single() for a particle of body b with two metals: the acceleration.
fn single_e(p: vec3<f32>, b: u32, c: vec3<i32>, rc2: f32) -> vec4<f32> {
    var f = vec4<f32>(0.0);
    for (var dz = -1; dz <= 1; dz++) {
        for (var dy = -1; dy <= 1; dy++) {
            let row = cell_index(vec3<i32>(c.x, c.y + dy, c.z + dz), params);
            let s1 = cell_start[row + 2u];
            for (var s = cell_start[row - 1u]; s < s1; s++) {
                let q = pos_sorted[s];
                f += lj_pair_e(p, q.xyz, rc2, bond_energy(b, body_of(q), params));
            }
        }
    }
    return per_mass(f, b, params);
}
//#endif

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let n_valid = cell_start[params.n_cells];
    let t0 = global_index(wid, nwg, lid) * PER_THREAD;
    if t0 >= n_valid {
        return;
    }
    let last = n_valid - 1u;
    // Slots past the end repeat the last one and are not written.
    let p0 = pos_sorted[t0].xyz;
    let p1 = pos_sorted[min(t0 + 1u, last)].xyz;
    let p2 = pos_sorted[min(t0 + 2u, last)].xyz;
    let p3 = pos_sorted[min(t0 + 3u, last)].xyz;
    let p4 = pos_sorted[min(t0 + 4u, last)].xyz;
//#if two_materials
    let b0 = body_of(pos_sorted[t0]);
    let b1 = body_of(pos_sorted[min(t0 + 1u, last)]);
    let b2 = body_of(pos_sorted[min(t0 + 2u, last)]);
    let b3 = body_of(pos_sorted[min(t0 + 3u, last)]);
    let b4 = body_of(pos_sorted[min(t0 + 4u, last)]);
//#endif
    let c0 = cell_coords(p0, params);
    let c1 = cell_coords(p1, params);
    let c2 = cell_coords(p2, params);
    let c3 = cell_coords(p3, params);
    let c4 = cell_coords(p4, params);
    let rc2 = params.rc2;
    var f0 = vec4<f32>(0.0);
    var f1 = vec4<f32>(0.0);
    var f2 = vec4<f32>(0.0);
    var f3 = vec4<f32>(0.0);
    var f4 = vec4<f32>(0.0);
    let same_row = all(c0.yz == c1.yz) && all(c0.yz == c2.yz) && all(c0.yz == c3.yz) && all(c0.yz == c4.yz);
    if same_row {
        // Sorted order runs along x, so c0.x <= c1.x <= c2.x <= c3.x.
        for (var dz = -1; dz <= 1; dz++) {
            for (var dy = -1; dy <= 1; dy++) {
                let row = cell_index(vec3<i32>(0, c0.y + dy, c0.z + dz), params);
                let s1 = cell_start[row + u32(c4.x) + 2u];
                for (var s = cell_start[row + u32(c0.x) - 1u]; s < s1; s++) {
//#if two_materials
                    let q = pos_sorted[s];
                    let pj = q.xyz;
                    let bj = body_of(q);
                    f0 += lj_pair_e(p0, pj, rc2, bond_energy(b0, bj, params));
                    f1 += lj_pair_e(p1, pj, rc2, bond_energy(b1, bj, params));
                    f2 += lj_pair_e(p2, pj, rc2, bond_energy(b2, bj, params));
                    f3 += lj_pair_e(p3, pj, rc2, bond_energy(b3, bj, params));
                    f4 += lj_pair_e(p4, pj, rc2, bond_energy(b4, bj, params));
//#else
                    let pj = pos_sorted[s].xyz;
                    f0 += lj_pair(p0, pj, rc2);
                    f1 += lj_pair(p1, pj, rc2);
                    f2 += lj_pair(p2, pj, rc2);
                    f3 += lj_pair(p3, pj, rc2);
                    f4 += lj_pair(p4, pj, rc2);
//#endif
                }
            }
        }
//#if two_materials
        f0 = per_mass(f0, b0, params);
        f1 = per_mass(f1, b1, params);
        f2 = per_mass(f2, b2, params);
        f3 = per_mass(f3, b3, params);
        f4 = per_mass(f4, b4, params);
//#endif
    } else {
//#if two_materials
        f0 = single_e(p0, b0, c0, rc2);
        f1 = single_e(p1, b1, c1, rc2);
        f2 = single_e(p2, b2, c2, rc2);
        f3 = single_e(p3, b3, c3, rc2);
        f4 = single_e(p4, b4, c4, rc2);
//#else
        f0 = single(p0, c0, rc2);
        f1 = single(p1, c1, rc2);
        f2 = single(p2, c2, rc2);
        f3 = single(p3, c3, rc2);
        f4 = single(p4, c4, rc2);
//#endif
    }
    force[sorted[t0]] = f0;
    if t0 + 1u <= last {
        force[sorted[t0 + 1u]] = f1;
    }
    if t0 + 2u <= last {
        force[sorted[t0 + 2u]] = f2;
    }
    if t0 + 3u <= last {
        force[sorted[t0 + 3u]] = f3;
    }
    if t0 + 4u <= last {
        force[sorted[t0 + 4u]] = f4;
    }
}
