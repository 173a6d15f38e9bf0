// Sphere impostors, vertex stage: one camera-facing quad per particle, read straight from the
// simulation's position and velocity buffers (instance inputs; initial sites too with the
// `displacement` effect, else the positions again; the `damage` effect's bond masks). Particles on the hidden side
// of the cut-away plane collapse to nothing. The quad sits at the sphere's front point; the
// fragment stage writes the exact depth.
//#include common/params.wgsl
//#include common/render.wgsl

@group(0) @binding(0) var<uniform> rp: RenderParams;

// The quad is larger than the sphere so that its perspective outline always fits.
const QUAD_SCALE: f32 = 1.15;

@vertex
fn main(@builtin(vertex_index) vi: u32, @location(0) pos: vec4<f32>, @location(1) vel: vec4<f32>,
        @location(2) pos0: vec4<f32>, @location(3) damage: u32) -> VertexOut {
    var out: VertexOut;
    let flags = u32(pos.w);
    if rp.cut != 0u && dot(rp.plane.xyz, pos.xyz) > rp.plane.w {
        out.clip = vec4<f32>(2.0, 2.0, 2.0, 1.0);
        return out;
    }
    let corner = vec2<f32>(f32(vi & 1u), f32((vi >> 1u) & 1u)) * 2.0 - 1.0;
    let centre = (rp.view * vec4<f32>(pos.xyz, 1.0)).xyz;
    let point = centre + vec3<f32>(corner * rp.radius * QUAD_SCALE, 0.0);
    // View space looks down -z: the front of the sphere is at +radius.
    out.clip = rp.proj * vec4<f32>(point + vec3<f32>(0.0, 0.0, rp.radius), 1.0);
    out.point = point;
    out.centre = centre;
    var color: vec3<f32>;
    if rp.mode == 0u {
        color = select(rp.plate_color.rgb, rp.ball_color.rgb, (flags & FLAG_BALL) != 0u);
    } else {
        var q = length(vel.xyz);
        if rp.mode == 2u {
            q = 0.5 * select(1.0, rp.ball_mass, (flags & FLAG_BALL) != 0u) * q * q;
        } else if rp.mode == 3u {
            q = length(pos.xyz - pos0.xyz - vec3<f32>(0.0, 0.0, rp.drift_z));
        } else if rp.mode == 4u {
            q = f32(countOneBits(damage));
        }
        color = viridis((q - rp.range_min) / max(rp.range_max - rp.range_min, 1e-12));
    }
    out.color = color;
    return out;
}
