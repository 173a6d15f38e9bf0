// damage effect, stage 2 (on sample steps): counts damaged particles (at least one broken
// bond) and broken bond ends, and bins the damaged plate particles by depth below the
// surface near the axis and by radius near the surface, for the damaged zone's size.
// Integer atomics only, so the result does not depend on the order.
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
@group(0) @binding(3) var<storage, read> damage_mask: array<u32>;
@group(0) @binding(4) var<storage, read> surface_total: vec2<f32>;
@group(0) @binding(5) var<storage, read_write> damage_hist: array<atomic<u32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let broken = countOneBits(damage_mask[i]);
    if broken == 0u {
        return;
    }
    atomicAdd(&damage_hist[0], 1u);
    atomicAdd(&damage_hist[1], broken);
    let p = pos[i];
    let flags = flags_of(p);
    if (flags & (FLAG_BALL | FLAG_ESCAPED)) != 0u {
        return;
    }
    let surface = surface_total.x / max(surface_total.y, 1.0);
    let depth = surface - p.z;
    let r2 = p.x * p.x + p.y * p.y;
    if r2 < damage_params.axis_r2 && depth >= 0.0 {
        let b = u32(depth * damage_params.inv_bin);
        if b < damage_params.n_depth {
            atomicAdd(&damage_hist[2u + b], 1u);
        }
    }
    if depth < damage_params.zone_depth {
        let b = u32(sqrt(r2) * damage_params.inv_bin);
        if b < damage_params.n_radial {
            atomicAdd(&damage_hist[2u + damage_params.n_depth + b], 1u);
        }
    }
}
