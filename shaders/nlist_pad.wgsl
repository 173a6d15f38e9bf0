// Neighbour list, on rebuilds, between bin_count and the prefix sum (one thread per row of
// cells): pad each row to a multiple of CLUSTER slots by giving its last bin (in the outer
// shell of cells, never occupied) the missing count, so that no cluster spans two rows.
// bin_order fills the padding slots.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> cell_count: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let r = global_index(wid, nwg, lid);
    if r >= params.dim_y * params.dim_z {
        return;
    }
    let first = r * params.dim_x * params.sub_bins;
    let end = first + params.dim_x * params.sub_bins;
    var total = 0u;
    for (var b = first; b < end; b++) {
        total += cell_count[b];
    }
    cell_count[end - 1u] = (CLUSTER - total % CLUSTER) % CLUSTER;
}
