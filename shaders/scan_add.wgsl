// Cell binning, stage 3c: add each block's offset to its cells' starts.
//#include common/params.wgsl

const CELLS_PER_BLOCK: u32 = 4096u;

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> block_sums: array<u32>;
@group(0) @binding(2) var<storage, read_write> cell_start: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let c = global_index(wid, nwg, lid);
    if c < params.n_cells {
        cell_start[c] += block_sums[c / CELLS_PER_BLOCK];
    }
}
