// Cell binning, stage 5: sort each bin's slice by particle index, so that the binning (and
// with it every force sum) is the same in every run, then gather the positions in that
// order for the force kernel. The bins of the last cell of each row are never occupied; with
// a neighbour list nlist_pad may have given the very last one padding slots, which get no
// particle (INVALID) and a position far from everything. Thread 0 also writes the far slot
// beyond every cluster (pad_slot in nlist.wgsl) that pads the neighbour lists.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read_write> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> pos_sorted: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    if c >= params.n_cells {
        return;
    }
    if c == 0u {
        pos_sorted[pad_slot()] = vec4<f32>(PAD_POS, PAD_POS, PAD_POS, f32(FLAG_ESCAPED));
    }
    let s0 = cell_start[c];
    let s1 = cell_start[c + 1u];
    if c / params.sub_bins % params.dim_x == params.dim_x - 1u {
        for (var s = s0; s < s1; s++) {
            sorted[s] = INVALID;
            pos_sorted[s] = vec4<f32>(PAD_POS, PAD_POS, PAD_POS, f32(FLAG_ESCAPED));
        }
        return;
    }
    // Insertion sort: cells hold ~15 particles.
    for (var s = s0 + 1u; s < s1; s++) {
        let key = sorted[s];
        var j = s;
        while j > s0 && sorted[j - 1u] > key {
            sorted[j] = sorted[j - 1u];
            j--;
        }
        sorted[j] = key;
    }
    for (var s = s0; s < s1; s++) {
        pos_sorted[s] = pos[sorted[s]];
    }
}
