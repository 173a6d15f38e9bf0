// fixed_base effect (every step, after the drift and after the second kick): the plate's
// bottom layers go back to their sites with zero velocity, so the base never moves.
//#include common/params.wgsl

// The host writes it from src/sim/effects/fixed_base.rs (FixedParams); tests/bindings.rs checks the two layouts.
struct FixedParams {
    count: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
}

@group(0) @binding(0) var<uniform> fixed_base_params: FixedParams;
@group(0) @binding(1) var<storage, read> fixed_ids: array<u32>;
@group(0) @binding(2) var<storage, read> fixed_sites: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let k = global_index(wid, nwg, lid);
    if k >= fixed_base_params.count {
        return;
    }
    let i = fixed_ids[k];
    pos[i] = vec4<f32>(fixed_sites[k].xyz, pos[i].w);
    vel[i] = vec4<f32>(0.0);
}
