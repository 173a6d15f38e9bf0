// damage effect, stage 1 (every step): each particle checks its initial nearest-neighbour
// bonds (up to 12, INVALID-padded) and marks, in a bit mask, those now longer than
// stretch x their initial length. A broken bond stays broken.
//#include common/params.wgsl

// The host writes it from src/sim/effects/damage.rs (DamageParams); tests/bindings.rs checks the two layouts.
struct DamageParams {
    max_len2: f32,
    n_depth: u32,
    n_radial: u32,
    inv_bin: f32,
    axis_r2: f32,
    zone_depth: f32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<uniform> damage_params: DamageParams;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> damage_bonds: array<u32>;
@group(0) @binding(4) var<storage, read_write> damage_mask: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    var mask = damage_mask[i];
    if mask == 0xfffu {
        return;
    }
    let p = pos[i].xyz;
    for (var b = 0u; b < 12u; b++) {
        let j = damage_bonds[12u * i + b];
        if j == INVALID || (mask & (1u << b)) != 0u {
            continue;
        }
        let d = pos[j].xyz - p;
        if dot(d, d) > damage_params.max_len2 {
            mask |= 1u << b;
        }
    }
    damage_mask[i] = mask;
}
