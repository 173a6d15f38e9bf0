// Cell binning, stage 1: zero the per-cell counters.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> cell_count: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    if c < params.n_cells {
        cell_count[c] = 0u;
    }
}
