// Shared declarations of the sphere impostor stages. The host's RenderParams (src/render/mod.rs)
// is checked against this layout by tests/bindings.rs.

struct RenderParams {
    view: mat4x4<f32>,
    proj: mat4x4<f32>,
    // Cut-away plane: particles with dot(n, p) > d are hidden (n = xyz, d = w).
    plane: vec4<f32>,
    // Direction towards the light, in view space.
    light: vec4<f32>,
    ball_color: vec4<f32>,
    plate_color: vec4<f32>,
    // 0 body, 1 speed, 2 kinetic energy, 3 displacement from the initial site,
    // 4 broken bonds (damage effect).
    mode: u32,
    radius: f32,
    range_min: f32,
    range_max: f32,
    cut: u32,
    // The plate's rigid drift along z since the start (its recoil), a: displacement is
    // measured in the plate's frame.
    drift_z: f32,
    // A ball particle's mass, m (the plate's is 1; the ball's differs with two metals), for
    // the kinetic-energy colours.
    ball_mass: f32,
    _pad2: u32,
}

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    // The quad point and the sphere centre in view space. A quad's four corners share one view
    // depth (it faces the camera), so linear interpolation of `point` is exact; the centre and
    // colour are the same at every corner and are not interpolated at all.
    @location(0) @interpolate(linear) point: vec3<f32>,
    @location(1) @interpolate(flat) centre: vec3<f32>,
    @location(2) @interpolate(flat) color: vec3<f32>,
}

// Viridis (perceptually uniform), 9 control points, linear in between.
fn viridis(t_in: f32) -> vec3<f32> {
    var c = array<vec3<f32>, 9>(
        vec3<f32>(0.267, 0.005, 0.329), vec3<f32>(0.279, 0.175, 0.483),
        vec3<f32>(0.230, 0.322, 0.546), vec3<f32>(0.173, 0.449, 0.558),
        vec3<f32>(0.128, 0.567, 0.551), vec3<f32>(0.157, 0.684, 0.502),
        vec3<f32>(0.369, 0.789, 0.383), vec3<f32>(0.678, 0.864, 0.190),
        vec3<f32>(0.993, 0.906, 0.144));
    let t = clamp(t_in, 0.0, 1.0) * 8.0;
    let i = min(u32(floor(t)), 7u);
    return mix(c[i], c[i + 1u], t - f32(i));
}
