// Presenting the renderer's frame in the explorer's window, fragment stage: copies the
// renderer's resolved target (same size as the viewport, so one texel per pixel) into the
// window's surface. Both are sRGB, so the sampled linear value is re-encoded unchanged.

@group(0) @binding(0) var frame: texture_2d<f32>;

@fragment
fn main(@location(0) uv: vec2<f32>) -> @location(0) vec4<f32> {
    let size = vec2<f32>(textureDimensions(frame));
    let texel = vec2<i32>(clamp(uv * size, vec2<f32>(0.0), size - vec2<f32>(1.0)));
    return vec4<f32>(textureLoad(frame, texel, 0).rgb, 1.0);
}
