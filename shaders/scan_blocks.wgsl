// Cell binning, stage 3a: exclusive prefix sum of the cell counts within blocks of
// 256 threads x 16 cells; each block's total goes to block_sums. Each count is zeroed after
// its last read, ready for the next binning's bin_count (so no pass clears them).
//#include common/params.wgsl

const PER_THREAD: u32 = 16u;

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> cell_count: array<u32>;
@group(0) @binding(2) var<storage, read_write> cell_start: array<u32>;
@group(0) @binding(3) var<storage, read_write> block_sums: array<u32>;

var<workgroup> partial: array<u32, 256>;

@compute @workgroup_size(256)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let block = wid.y * nwg.x + wid.x;
    let base = (block * 256u + lid) * PER_THREAD;
    var local_sum = 0u;
    for (var k = 0u; k < PER_THREAD; k++) {
        let c = base + k;
        if c < params.n_cells {
            local_sum += cell_count[c];
        }
    }
    partial[lid] = local_sum;
    workgroupBarrier();
    // Hillis-Steele inclusive scan of the 256 thread totals.
    for (var off = 1u; off < 256u; off <<= 1u) {
        var v = partial[lid];
        if lid >= off {
            v += partial[lid - off];
        }
        workgroupBarrier();
        partial[lid] = v;
        workgroupBarrier();
    }
    var run = partial[lid] - local_sum;
    for (var k = 0u; k < PER_THREAD; k++) {
        let c = base + k;
        if c < params.n_cells {
            cell_start[c] = run;
            run += cell_count[c];
            cell_count[c] = 0u;
        }
    }
    if lid == 255u && block < params.n_blocks {
        block_sums[block] = partial[255];
    }
}
