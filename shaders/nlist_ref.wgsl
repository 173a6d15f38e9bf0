// Neighbour list, on rebuilds: remember every particle's position and flags at this build,
// against which nlist_check measures displacement. Runs only in an unfused plan; otherwise
// bin_count's `nlist_ref` section does this.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> pos_ref: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    pos_ref[i] = pos[i];
}
