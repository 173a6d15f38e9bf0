// absorbing_boundary effect (every step, after the second kick): plate particles in the
// damping layer at the plate's sides and bottom lose velocity at the rate
// max_rate * s^power, s the depth into the layer over its thickness (0 at its inner edge, 1 at
// the plate's faces); v *= exp(-rate tau) integrates the damping exactly over the step.
//#include common/params.wgsl
//#include common/step.wgsl

// Keep in sync with src/sim/effects/absorbing.rs (AbsorbParams).
struct AbsorbParams {
    inner_half_width: f32,
    inner_bottom: f32,
    inv_thickness: f32,
    max_rate: f32,
    top_z: f32,
    power: f32,
    _pad1: f32,
    _pad2: f32,
}

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<uniform> absorb: AbsorbParams;
@group(0) @binding(2) var<storage, read> step: StepState;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> vel: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    if i >= params.n_particles {
        return;
    }
    let p = pos[i];
    let flags = flags_of(p);
    if (flags & (FLAG_BALL | FLAG_ESCAPED)) != 0u || p.z > absorb.top_z {
        return;
    }
    let side = max(abs(p.x), abs(p.y)) - absorb.inner_half_width;
    let bottom = absorb.inner_bottom - p.z;
    let s = clamp(max(side, bottom) * absorb.inv_thickness, 0.0, 1.0);
    if s > 0.0 {
        vel[i] = vec4<f32>(vel[i].xyz * exp(-absorb.max_rate * pow(s, absorb.power) * step.tau), 0.0);
    }
}
