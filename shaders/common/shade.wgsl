// Ray-sphere hit and shading of the sphere impostors' fragment stage.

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

// Diffuse, specular and rim light at `hit`, seen along the unit ray `dir`.
fn shade(in: VertexOut, rp: RenderParams, hit: vec3<f32>, dir: vec3<f32>) -> vec3<f32> {
    // hit lies on the sphere, so this is the unit normal; the light is normalised on the host.
    let n = (hit - in.centre) / rp.radius;
    let l = rp.light.xyz;
    let v = -dir;
    let diffuse = max(dot(n, l), 0.0);
    let h = normalize(l + v);
    // pow(s, 40) and pow(r, 3) by multiplication (lavapipe's pow is a log and an exp).
    let s = max(dot(n, h), 0.0);
    let s5 = s * s * s * s * s;
    let s10 = s5 * s5;
    let s20 = s10 * s10;
    let spec = s20 * s20;
    let r = 1.0 - max(dot(n, v), 0.0);
    let rim = r * r * r;
    return in.color * (0.25 + 0.75 * diffuse) + vec3<f32>(0.35 * spec) + in.color * 0.25 * rim;
}
