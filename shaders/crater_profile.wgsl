// crater_profile effect (on request): z histograms of all material in rings around the
// impact axis (ring width 1 / inv_ring), the depth probe's z bins in each; the host finds
// each ring's floor like the probe does for the axial column.
//#include common/params.wgsl

// The host writes it from src/sim/effects/profile.rs (ProfileParams); tests/bindings.rs checks the two layouts.
struct ProfileParams {
    inv_ring: f32,
    n_rings: u32,
    _pad0: u32,
    _pad1: u32,
}

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<uniform> profile_params: ProfileParams;
@group(0) @binding(2) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> profile_hist: array<atomic<u32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let p = pos[i];
    if (flags_of(p) & FLAG_ESCAPED) != 0u {
        return;
    }
    let ring = u32(sqrt(p.x * p.x + p.y * p.y) * profile_params.inv_ring);
    if ring >= profile_params.n_rings {
        return;
    }
    let b = u32(clamp(floor((p.z - params.hist_z0) * params.hist_inv_dz), 0.0, f32(params.n_hist - 1u)));
    atomicAdd(&profile_hist[ring * params.n_hist + b], 1u);
}
