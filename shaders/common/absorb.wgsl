// The absorbing layer's parameters and damping factor, shared by absorbing_boundary.wgsl and
// absorbing_boundary_f64.wgsl. Needs common/params.wgsl (flags).

// The host writes it from src/sim/effects/absorbing.rs (AbsorbParams); tests/bindings.rs checks the two layouts.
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

// The factor exp(-max_rate * s^power * tau) a plate particle's velocity is multiplied by over a
// step of `tau`, s its depth into the layer over the layer's thickness (0 at the inner edge, 1
// at the plate's face); 1 outside the layer, for the ball, escaped particles and anything
// above the plate's top.
fn absorb_factor(absorb: AbsorbParams, p: vec4<f32>, tau: f32) -> f32 {
    if (flags_of(p) & (FLAG_BALL | FLAG_ESCAPED)) != 0u || p.z > absorb.top_z {
        return 1.0;
    }
    let side = max(abs(p.x), abs(p.y)) - absorb.inner_half_width;
    let bottom = absorb.inner_bottom - p.z;
    let s = clamp(max(side, bottom) * absorb.inv_thickness, 0.0, 1.0);
    if s <= 0.0 {
        return 1.0;
    }
    return exp(-absorb.max_rate * pow(s, absorb.power) * tau);
}
