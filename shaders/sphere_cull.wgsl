// Sphere impostors, before the draw (compute, one thread per particle): keep only what can
// show, and copy it into the renderer's compact instance buffers, counting the instances of the
// indirect draw. Kept: escaped particles (ejecta), particles with fewer than `min_count`
// neighbours within 1.5 nearest-neighbour distances (the force kernels count them in force.w:
// 18 in the bulk of an FCC lattice, fewer in the top two layers of any free surface, through
// whose gaps the second layer shows), and with a cut-away plane the particles within `layer`
// of it on the visible side. The rest lie behind two full layers and cannot be seen. The
// instance order follows the atomic counter; depths decide what shows.
//#include common/params.wgsl

struct CullParams {
    // Cut-away plane: dot(n, p) > d is hidden (n = xyz, d = w).
    plane: vec4<f32>,
    cut: u32,
    n_particles: u32,
    // Fewer neighbours than this: on a surface (0 keeps everything).
    min_count: u32,
    // Distance from the plane within which the cut face shows, a.
    layer: f32,
}

struct DrawArgs {
    vertex_count: u32,
    instance_count: atomic<u32>,
    first_vertex: u32,
    first_instance: u32,
}

@group(0) @binding(0) var<uniform> cp: CullParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read> vel: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> pos0: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> damage: array<u32>;
@group(0) @binding(5) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(6) var<storage, read_write> out_pos: array<vec4<f32>>;
@group(0) @binding(7) var<storage, read_write> out_vel: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> out_pos0: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read_write> out_damage: array<u32>;
@group(0) @binding(10) var<storage, read_write> args: DrawArgs;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= cp.n_particles {
        return;
    }
    let p = pos[i];
    let side = cp.plane.w - dot(cp.plane.xyz, p.xyz);
    if cp.cut != 0u && side < 0.0 {
        return;
    }
    let escaped = (flags_of(p) & FLAG_ESCAPED) != 0u;
    let surface = u32(force[i].w) < cp.min_count;
    let face = cp.cut != 0u && side < cp.layer;
    if !(escaped || surface || face) {
        return;
    }
    let k = atomicAdd(&args.instance_count, 1u);
    out_pos[k] = p;
    out_vel[k] = vel[i];
    out_pos0[k] = pos0[i];
    out_damage[k] = damage[i];
}
