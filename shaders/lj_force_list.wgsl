// Lennard-Jones 12-6 forces from the neighbour list (see common/nlist.wgsl): one thread per
// cluster of CLUSTER sorted slots walks its list of slots, four indices to a load, and reads
// each neighbour's current position (pos_sorted, refreshed by nlist_check) once for all 8
// members. On lavapipe every load with a per-lane index runs lane by lane, so one vec4 load for
// four indices saves three of every eight such loads (the pass took 0.76-0.80 of its time). The
// slots and masks are those of the last build, valid while no particle has moved more than half
// the skin since (nlist_check). A cluster whose mask overflowed (about 5 in 13 600 at 100k
// particles) walks the union of its members' 27 cells of the last build instead, once for all 8
// members.
//
// The members are named fields (Members, Forces; add8 adds one neighbour's pair forces to all
// 8), which stay in registers once inlined, as 8 named variables did (same time): on lavapipe
// an array indexed in the inner loop went to memory and cost 45% more time. force.w counts the
// neighbours within params.coord_r2 (for the renderer's culling).
//
// With two metals (`two_materials`) each pair's force is scaled by its bond energy and each
// sum divided by the member's mass, as in lj_force.wgsl (`force` holds accelerations); with
// one metal the section is not compiled and the stage is the one-metal kernel, line for line.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
// The cluster's 8 particles in two loads (the buffer holds n_clusters * CLUSTER slots).
@group(0) @binding(2) var<storage, read> sorted: array<vec4<u32>>;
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

// The 8 members' positions, and the forces on them so far.
struct Members {
    p0: vec3<f32>, p1: vec3<f32>, p2: vec3<f32>, p3: vec3<f32>,
    p4: vec3<f32>, p5: vec3<f32>, p6: vec3<f32>, p7: vec3<f32>,
//#if two_materials
    b0: u32, b1: u32, b2: u32, b3: u32, b4: u32, b5: u32, b6: u32, b7: u32,
//#endif
}

struct Forces {
    f0: vec4<f32>, f1: vec4<f32>, f2: vec4<f32>, f3: vec4<f32>,
    f4: vec4<f32>, f5: vec4<f32>, f6: vec4<f32>, f7: vec4<f32>,
}

// Adds the pair forces of a neighbour at pj on every member.
fn add8(pj: vec3<f32>, m: Members, f: ptr<function, Forces>, rc2: f32) {
    (*f).f0 += lj_pair(m.p0, pj, rc2);
    (*f).f1 += lj_pair(m.p1, pj, rc2);
    (*f).f2 += lj_pair(m.p2, pj, rc2);
    (*f).f3 += lj_pair(m.p3, pj, rc2);
    (*f).f4 += lj_pair(m.p4, pj, rc2);
    (*f).f5 += lj_pair(m.p5, pj, rc2);
    (*f).f6 += lj_pair(m.p6, pj, rc2);
    (*f).f7 += lj_pair(m.p7, pj, rc2);
}

//#if two_materials
// add8 with two metals: a neighbour with flags (q.w) adds bond-energy-scaled forces.
fn add8_e(q: vec4<f32>, m: Members, f: ptr<function, Forces>, rc2: f32) {
    let pj = q.xyz;
    let bj = body_of(q);
    (*f).f0 += lj_pair_e(m.p0, pj, rc2, bond_energy(m.b0, bj, params));
    (*f).f1 += lj_pair_e(m.p1, pj, rc2, bond_energy(m.b1, bj, params));
    (*f).f2 += lj_pair_e(m.p2, pj, rc2, bond_energy(m.b2, bj, params));
    (*f).f3 += lj_pair_e(m.p3, pj, rc2, bond_energy(m.b3, bj, params));
    (*f).f4 += lj_pair_e(m.p4, pj, rc2, bond_energy(m.b4, bj, params));
    (*f).f5 += lj_pair_e(m.p5, pj, rc2, bond_energy(m.b5, bj, params));
    (*f).f6 += lj_pair_e(m.p6, pj, rc2, bond_energy(m.b6, bj, params));
    (*f).f7 += lj_pair_e(m.p7, pj, rc2, bond_energy(m.b7, bj, params));
}
//#endif

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    let t0 = c * CLUSTER;
    if t0 >= cell_start[params.n_cells] {
        return;
    }
    let rc2 = params.rc2;
//#if two_materials
    let q0 = pos_sorted[t0];
    let q1 = pos_sorted[t0 + 1u];
    let q2 = pos_sorted[t0 + 2u];
    let q3 = pos_sorted[t0 + 3u];
    let q4 = pos_sorted[t0 + 4u];
    let q5 = pos_sorted[t0 + 5u];
    let q6 = pos_sorted[t0 + 6u];
    let q7 = pos_sorted[t0 + 7u];
    let m = Members(
        q0.xyz, q1.xyz, q2.xyz, q3.xyz, q4.xyz, q5.xyz, q6.xyz, q7.xyz,
        body_of(q0), body_of(q1), body_of(q2), body_of(q3),
        body_of(q4), body_of(q5), body_of(q6), body_of(q7),
    );
//#else
    let m = Members(
        pos_sorted[t0].xyz,
        pos_sorted[t0 + 1u].xyz,
        pos_sorted[t0 + 2u].xyz,
        pos_sorted[t0 + 3u].xyz,
        pos_sorted[t0 + 4u].xyz,
        pos_sorted[t0 + 5u].xyz,
        pos_sorted[t0 + 6u].xyz,
        pos_sorted[t0 + 7u].xyz,
    );
//#endif
    let zero = vec4<f32>(0.0);
    var f = Forces(zero, zero, zero, zero, zero, zero, zero, zero);
    let ia = sorted[2u * c];
    let ib = sorted[2u * c + 1u];
    let count = nl_count[c];
    if count != NL_OVERFLOW {
        let per = params.list_cap / NL_GROUP;
        let groups = (count + NL_GROUP - 1u) / NL_GROUP;
        for (var g = 0u; g < groups; g++) {
            let js = nl_list[blocked(c, g, per)];
//#if two_materials
            add8_e(pos_sorted[js.x], m, &f, rc2);
            add8_e(pos_sorted[js.y], m, &f, rc2);
            add8_e(pos_sorted[js.z], m, &f, rc2);
            add8_e(pos_sorted[js.w], m, &f, rc2);
//#else
            add8(pos_sorted[js.x].xyz, m, &f, rc2);
            add8(pos_sorted[js.y].xyz, m, &f, rc2);
            add8(pos_sorted[js.z].xyz, m, &f, rc2);
            add8(pos_sorted[js.w].xyz, m, &f, rc2);
//#endif
        }
    } else {
        // The union of the members' 27 cells at the last build (their cells from pos_ref; a
        // cluster lies in one row of cells), walked once for all 8 members: it holds every
        // particle within cutoff + skin of any of them then, and the others add nothing.
        let ids = array<u32, 8>(ia.x, ia.y, ia.z, ia.w, ib.x, ib.y, ib.z, ib.w);
        let c0 = cell_coords(pos_ref[ia.x].xyz, params);
        var x0 = c0.x;
        var x1 = c0.x;
        for (var k = 1u; k < CLUSTER; k++) {
            let i = ids[k];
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
//#if two_materials
                    add8_e(pos_sorted[s], m, &f, rc2);
//#else
                    add8(pos_sorted[s].xyz, m, &f, rc2);
//#endif
                }
            }
        }
    }
//#if two_materials
    f.f0 = per_mass(f.f0, m.b0, params);
    f.f1 = per_mass(f.f1, m.b1, params);
    f.f2 = per_mass(f.f2, m.b2, params);
    f.f3 = per_mass(f.f3, m.b3, params);
    f.f4 = per_mass(f.f4, m.b4, params);
    f.f5 = per_mass(f.f5, m.b5, params);
    f.f6 = per_mass(f.f6, m.b6, params);
    f.f7 = per_mass(f.f7, m.b7, params);
//#endif
    put(ia.x, f.f0);
    put(ia.y, f.f1);
    put(ia.z, f.f2);
    put(ia.w, f.f3);
    put(ib.x, f.f4);
    put(ib.y, f.f5);
    put(ib.z, f.f6);
    put(ib.w, f.f7);
}
