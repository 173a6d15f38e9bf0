// Energy effect, stage 1 (on sample steps only): per workgroup, the kinetic energy of
// particles t (every particle, escaped ones too) and the potential energy of sorted slot t
// (half of each pair, minus params.energy_shift per pair for the shifted potential). With two
// metals (`two_materials`) each particle's kinetic energy has its body's mass (from `pos`) and
// each pair its bond energy.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> pos_sorted: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> energy_partials: array<vec2<f32>>;
//#if two_materials
@group(0) @binding(5) var<storage, read> pos: array<vec4<f32>>;
//#endif

var<workgroup> acc: array<vec2<f32>, 64>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let t = global_index(wid, nwg, lid);
    var ke = 0.0;
    var pe = 0.0;
    if t < params.n_particles {
        let v = vel[t].xyz;
//#if two_materials
        ke = 0.5 * body_mass(body_of(pos[t]), params) * dot(v, v);
//#else
        ke = 0.5 * dot(v, v);
//#endif
    }
    if t < cell_start[params.n_cells] {
        let pi = pos_sorted[t].xyz;
//#if two_materials
        let bi = body_of(pos_sorted[t]);
//#endif
        let c = cell_coords(pi, params);
        for (var dz = -1; dz <= 1; dz++) {
            for (var dy = -1; dy <= 1; dy++) {
                let row = cell_index(vec3<i32>(c.x, c.y + dy, c.z + dz), params);
                let s1 = cell_start[row + 2u];
                for (var s = cell_start[row - 1u]; s < s1; s++) {
                    let d = pi - pos_sorted[s].xyz;
                    let r2 = dot(d, d);
                    if r2 < params.rc2 && s != t {
                        let s6 = 1.0 / (r2 * r2 * r2);
//#if two_materials
                        let e = bond_energy(bi, body_of(pos_sorted[s]), params);
                        pe += 0.5 * e * (s6 * (s6 - 2.0) - params.energy_shift);
//#else
                        pe += 0.5 * (s6 * (s6 - 2.0) - params.energy_shift);
//#endif
                    }
                }
            }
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
