// Energy effect with the neighbour list, stage 1 (on sample steps only): per workgroup, the
// kinetic energy of the particles CLUSTER t .. CLUSTER t + CLUSTER - 1 (every particle,
// escaped ones too) and the potential energy of the members of cluster t over their listed
// neighbours at the current positions (half of each pair, minus params.energy_shift per pair
// for the shifted potential). An overflowed cluster walks the cells of the last build. With
// two metals (`two_materials`) each particle's kinetic energy has its body's mass (the flags
// in pos_ref) and each pair its bond energy.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos_sorted: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> pos_ref: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read> nl_count: array<u32>;
@group(0) @binding(7) var<storage, read> nl_base: array<u32>;
@group(0) @binding(8) var<storage, read> nl_mask: array<u32>;
@group(0) @binding(9) var<storage, read_write> energy_partials: array<vec2<f32>>;

var<workgroup> acc: array<vec2<f32>, 64>;

fn pair_energy(pi: vec3<f32>, pj: vec3<f32>) -> f32 {
    let d = pi - pj;
    let r2 = dot(d, d);
    if r2 < params.rc2 && r2 > 0.0 {
        let s6 = 1.0 / (r2 * r2 * r2);
        return 0.5 * (s6 * (s6 - 2.0) - params.energy_shift);
    }
    return 0.0;
}

//#if two_materials
// pair_energy with two metals: a bond of a particle of body bi with the one at q.
fn pair_energy_e(pi: vec3<f32>, bi: u32, q: vec4<f32>) -> f32 {
    let d = pi - q.xyz;
    let r2 = dot(d, d);
    if r2 < params.rc2 && r2 > 0.0 {
        let s6 = 1.0 / (r2 * r2 * r2);
        return 0.5 * bond_energy(bi, body_of(q), params) * (s6 * (s6 - 2.0) - params.energy_shift);
    }
    return 0.0;
}
//#endif

// Potential energy of the particle i at pi (sorted slot t) in cluster c.
fn member(c: u32, t: u32, count: u32) -> f32 {
    let i = sorted[t];
    if i == INVALID {
        return 0.0;
    }
    let pi = pos_sorted[t].xyz;
//#if two_materials
    let bi = body_of(pos_sorted[t]);
//#endif
    var pe = 0.0;
    if count != NL_OVERFLOW {
        var w = 0u;
        var m = nl_mask[blocked(c, 0u, NL_ROWS) * NL_WORDS];
        var base = nl_base[blocked(c, 0u, NL_ROWS)];
        for (var q = 0u; q < count; q++) {
            while m == 0u {
                w++;
                m = nl_mask[blocked(c, w / NL_WORDS, NL_ROWS) * NL_WORDS + w % NL_WORDS];
                if w % NL_WORDS == 0u {
                    base = nl_base[blocked(c, w / NL_WORDS, NL_ROWS)];
                }
            }
            let s = base + 32u * (w % NL_WORDS) + countTrailingZeros(m);
            m &= m - 1u;
//#if two_materials
            pe += pair_energy_e(pi, bi, pos_sorted[s]);
//#else
            pe += pair_energy(pi, pos_sorted[s].xyz);
//#endif
        }
    } else {
        let ck = cell_coords(pos_ref[i].xyz, params);
        let sb = params.sub_bins;
        for (var dz = -1; dz <= 1; dz++) {
            for (var dy = -1; dy <= 1; dy++) {
                let row = cell_index(vec3<i32>(ck.x, ck.y + dy, ck.z + dz), params);
                let s1 = cell_start[(row + 2u) * sb];
                for (var s = cell_start[(row - 1u) * sb]; s < s1; s++) {
//#if two_materials
                    pe += pair_energy_e(pi, bi, pos_sorted[s]);
//#else
                    pe += pair_energy(pi, pos_sorted[s].xyz);
//#endif
                }
            }
        }
    }
    return pe;
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    var ke = 0.0;
    var pe = 0.0;
    for (var k = 0u; k < CLUSTER; k++) {
        let i = c * CLUSTER + k;
        if i < params.n_particles {
            let v = vel[i].xyz;
//#if two_materials
            ke += 0.5 * body_mass(body_of(pos_ref[i]), params) * dot(v, v);
//#else
            ke += 0.5 * dot(v, v);
//#endif
        }
    }
    let t0 = c * CLUSTER;
    if t0 < cell_start[params.n_cells] {
        let count = nl_count[c];
        for (var k = 0u; k < CLUSTER; k++) {
            pe += member(c, t0 + k, count);
        }
    }
    acc[lid] = vec2<f32>(ke, pe);
    workgroupBarrier();
    for (var off = 32u; off > 0u; off >>= 1u) {
        if lid < off {
            acc[lid] += acc[lid + off];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        energy_partials[wid.y * nwg.x + wid.x] = acc[0];
    }
}
