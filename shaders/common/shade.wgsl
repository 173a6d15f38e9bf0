// Ray-sphere hit and shading shared by the two sphere fragment stages.

// The hit point of the eye ray through the quad point, in view space; w < 0 on a miss.
fn sphere_hit(in: VertexOut, rp: RenderParams) -> vec4<f32> {
    let dir = normalize(in.point);
    let b = dot(dir, in.centre);
    let c = dot(in.centre, in.centre) - rp.radius * rp.radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return vec4<f32>(0.0, 0.0, 0.0, -1.0);
    }
    return vec4<f32>(dir * (b - sqrt(disc)), 1.0);
}

// Diffuse, specular and rim light at `hit`.
fn shade(in: VertexOut, rp: RenderParams, hit: vec3<f32>) -> vec3<f32> {
    let n = normalize(hit - in.centre);
    let l = normalize(rp.light.xyz);
    let v = -normalize(hit);
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + v);
    let spec = pow(max(dot(n, h), 0.0), 40.0);
    let rim = pow(1.0 - max(dot(n, v), 0.0), 3.0);
    return in.color * (0.25 + 0.75 * diffuse) + vec3<f32>(0.35 * spec) + in.color * 0.25 * rim;
}
