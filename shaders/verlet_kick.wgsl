// Velocity Verlet, second half: v += tau/2 F with the forces at the new positions.
//
// The velocity corrections that follow it every step are fused into this pass when they come
// right after it (see `Builder::at_fusible` in src/sim/plan.rs), so a step reads and writes the
// velocities once instead of once per pass:
// - `absorbing_boundary`: the damping layer's v *= exp(-rate tau) (common/absorb.wgsl);
// - `adaptive_step`: the largest squared speed and acceleration of the particles still in the
//   grid, for the next step (motion_max's reduction, then done per chunk of CHUNK particles).
// The arithmetic is that of the separate passes, in the same order, so fused and separate
// plans give bitwise the same trajectory (tests/fusion.rs).
//#include common/params.wgsl
//#include common/step.wgsl
//#if absorbing_boundary
//#include common/absorb.wgsl
//#endif

@group(0) @binding(0) var<uniform> params: SimParams;
//#if adaptive_step
@group(0) @binding(1) var<storage, read_write> step: StepAtomics;
//#else
@group(0) @binding(1) var<storage, read> step: StepState;
//#endif
@group(0) @binding(2) var<storage, read> force: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;
//#if absorbing_boundary
@group(0) @binding(5) var<uniform> absorbing_params: AbsorbParams;
//#endif

// Particles per thread: with the maxima, each thread keeps its own over CHUNK particles (laid
// out by chunk_first) and makes one atomicMax per quantity, as motion_max does; without them,
// one particle per thread.
//#if adaptive_step
const CHUNK: u32 = 32u;
//#else
const CHUNK: u32 = 1u;
//#endif

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let first = chunk_first(wid, nwg, lid, CHUNK);
    let tau = step.tau;
    var v2 = 0.0;
    var a2 = 0.0;
    for (var k = 0u; k < CHUNK; k++) {
        let i = first + k * WG;
        if i >= params.n_particles {
            break;
        }
        let p = pos[i];
        let inside = (flags_of(p) & FLAG_ESCAPED) == 0u;
        var v = vel[i].xyz;
        let f = force[i].xyz;
        if inside {
            v = v + (0.5 * tau) * f;
        }
//#if absorbing_boundary
        let damp = absorb_factor(absorbing_params, p, tau);
        if damp < 1.0 {
            v = v * damp;
        }
//#endif
        vel[i] = vec4<f32>(v, 0.0);
//#if adaptive_step
        if inside {
            v2 = max(v2, dot(v, v));
            a2 = max(a2, dot(f, f));
        }
//#endif
    }
//#if adaptive_step
    atomicMax(&step.vmax2_bits, bitcast<u32>(v2));
    atomicMax(&step.amax2_bits, bitcast<u32>(a2));
//#endif
}
