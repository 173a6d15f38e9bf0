// Presenting the renderer's frame in the explorer's window, vertex stage: one triangle that
// covers the viewport (the view's rectangle beside the panel), with texture coordinates
// running 0..1 over it. No buffers.

struct PresentOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) uv: vec2<f32>,
};

@vertex
fn main(@builtin(vertex_index) vi: u32) -> PresentOut {
    // (0,0), (2,0), (0,2) in uv: the triangle's inner half covers the unit square.
    let uv = vec2<f32>(f32((vi << 1u) & 2u), f32(vi & 2u));
    var out: PresentOut;
    out.clip = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}
