// Cell binning, stage 3b: one workgroup turns the block totals into exclusive block offsets
// (in place) and writes the grand total, the number of binned particles, to
// cell_start[n_cells].
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> block_sums: array<u32>;
@group(0) @binding(2) var<storage, read_write> cell_start: array<u32>;

var<workgroup> partial: array<u32, 256>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) lid: u32) {
    var carry = 0u;
    let chunks = (params.n_blocks + 255u) / 256u;
    for (var ch = 0u; ch < chunks; ch++) {
        let b = ch * 256u + lid;
        var v = 0u;
        if b < params.n_blocks {
            v = block_sums[b];
        }
        let own = v;
        partial[lid] = v;
        workgroupBarrier();
        for (var off = 1u; off < 256u; off <<= 1u) {
            var s = partial[lid];
            if lid >= off {
                s += partial[lid - off];
            }
            workgroupBarrier();
            partial[lid] = s;
            workgroupBarrier();
        }
        if b < params.n_blocks {
            block_sums[b] = carry + partial[lid] - own;
        }
        carry += partial[255];
        workgroupBarrier();
    }
    if lid == 0u {
        cell_start[params.n_cells] = carry;
    }
}
