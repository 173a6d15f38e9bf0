// Sphere impostors, fragment stage: the ray from the eye through the quad point meets the
// sphere or the fragment is discarded; the hit gives the normal, shaded with diffuse,
// specular and rim light so the lattice reads as 3-D, and the fragment's true depth, so
// intersecting spheres (compressed material) meet along their real curve. (Taking the depth
// from the quad instead measured no faster on lavapipe once quads were tight and drawn front
// to back.)
//#include common/render.wgsl
//#include common/shade.wgsl

@group(0) @binding(0) var<uniform> rp: RenderParams;

// Linear to sRGB (IEC 61966-2-1), as an sRGB target stores it.
fn srgb_encode(c: vec3<f32>) -> vec3<f32> {
    let x = clamp(c, vec3<f32>(0.0), vec3<f32>(1.0));
    return select(1.055 * pow(x, vec3<f32>(1.0 / 2.4)) - 0.055, 12.92 * x, x <= vec3<f32>(0.0031308));
}

struct FragOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
}

@fragment
fn main(in: VertexOut) -> FragOut {
    let hit = sphere_hit(in, rp);
    if hit.w < 0.0 {
        discard;
    }
    let clip = rp.proj * vec4<f32>(hit.xyz, 1.0);
    var out: FragOut;
    let color = shade(in, rp, hit.xyz, normalize(in.point));
//#if srgb_out
    // The target is a non-sRGB view of the sRGB frame (src/render/mod.rs, SPHERE_FORMAT).
    out.color = vec4<f32>(srgb_encode(color), 1.0);
//#else
    out.color = vec4<f32>(color, 1.0);
//#endif
    out.depth = clip.z / clip.w;
    return out;
}
