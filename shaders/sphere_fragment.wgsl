// Sphere impostors, fragment stage: the ray from the eye through the quad point meets the
// sphere or the fragment is discarded; the hit gives the normal, shaded with diffuse,
// specular and rim light so the lattice reads as 3-D, and the fragment's true depth, so
// intersecting spheres (compressed material) meet along their real curve. (Taking the depth
// from the quad instead measured no faster on lavapipe once quads were tight and drawn front
// to back.)
//#include common/render.wgsl
//#include common/shade.wgsl

@group(0) @binding(0) var<uniform> rp: RenderParams;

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
    out.color = vec4<f32>(shade(in, rp, hit.xyz, normalize(in.point)), 1.0);
    out.depth = clip.z / clip.w;
    return out;
}
