// Cell binning, stage 2: count the particles of each bin (a cell, or with a neighbour list a
// cell's octant) and remember each particle's bin and its arrival rank in it (the rank order
// is not deterministic; bin_order fixes that). The counts start at zero: they are zero when
// the buffer is made, and scan_blocks zeroes each after its last read (no clearing pass).
// With a neighbour list the `nlist_ref` section also saves every particle's position and
// flags at this build (pos_ref), against which nlist_check measures displacement.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> cell_count: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> cell_of: array<u32>;
@group(0) @binding(4) var<storage, read_write> rank: array<u32>;
//#if nlist_ref
@group(0) @binding(5) var<storage, read_write> pos_ref: array<vec4<f32>>;
//#endif

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let p = pos[i];
//#if nlist_ref
    pos_ref[i] = p;
//#endif
    let c = cell_coords(p.xyz, params);
    if (flags_of(p) & FLAG_ESCAPED) != 0u || !in_interior(c, params) {
        cell_of[i] = INVALID;
        return;
    }
    let ci = bin_index(p.xyz, c, params);
    cell_of[i] = ci;
    rank[i] = atomicAdd(&cell_count[ci], 1u);
}
