// One workgroup adds up per-workgroup partial sums (vec4 of f32) in a fixed order, so the
// result is the same in every run. Used by the ejecta effect.

@group(0) @binding(0) var<storage, read> partials: array<vec4<f32>>;
@group(0) @binding(1) var<storage, read_write> total: vec4<f32>;

var<workgroup> acc: array<vec4<f32>, 256>;

@compute @workgroup_size(256)
fn main(@builtin(local_invocation_index) lid: u32) {
    let n = arrayLength(&partials);
    var s = vec4<f32>(0.0);
    for (var k = lid; k < n; k += 256u) {
        s += partials[k];
    }
    acc[lid] = s;
    workgroupBarrier();
    for (var off = 128u; off > 0u; off >>= 1u) {
        if lid < off {
            acc[lid] += acc[lid + off];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        total = acc[0];
    }
}
