// Sphere impostors, fragment stage: the ray from the eye through the quad point meets the
// sphere or the fragment is discarded; the hit gives the normal, shaded with diffuse,
// specular and rim light so the lattice reads as 3-D. Depth comes from the quad (the
// sphere's front point, see sphere_vertex.wgsl), so the depth test runs early.
//#include common/render.wgsl

@group(0) @binding(0) var<uniform> rp: RenderParams;

@fragment
fn main(in: VertexOut) -> @location(0) vec4<f32> {
    let dir = normalize(in.point);
    let b = dot(dir, in.centre);
    let c = dot(in.centre, in.centre) - rp.radius * rp.radius;
    let disc = b * b - c;
    if disc < 0.0 {
        discard;
    }
    let t = b - sqrt(disc);
    let hit = dir * t;
    let n = normalize(hit - in.centre);
    let l = normalize(rp.light.xyz);
    let v = -dir;
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 40.0);
    let rim = pow(1.0 - max(dot(n, v), 0.0), 3.0);
    let rgb = in.color * (0.25 + 0.75 * diffuse) + vec3<f32>(0.35 * spec) + in.color * 0.25 * rim;
    return vec4<f32>(rgb, 1.0);
}
