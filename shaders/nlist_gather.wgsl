// Neighbour list, every step before the forces: the current positions in the sorted order of
// the last build (padding slots keep their far position).
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> cell_start: array<u32>;
@group(0) @binding(2) var<storage, read> sorted: array<u32>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> pos_sorted: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let s = global_index(wid, nwg, lid);
    if s >= cell_start[params.n_cells] {
        return;
    }
    let i = sorted[s];
    if i != INVALID {
        pos_sorted[s] = pos[i];
    }
}
