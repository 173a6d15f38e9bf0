// Depth probe, stage 1 (on sample steps only): histograms along z of (a) all material in the
// thin column around the impact axis, and with the floor map (map_nx > 0) in each of its
// cells first, and (b) ball particles; the sum of z and the count of the
// plate's surface-reference particles per workgroup; and the escaped / non-finite counters.
// Integer atomics and a fixed reduction order keep it deterministic.
//#include common/params.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> column_hist: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> ball_hist: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read_write> counters: array<atomic<u32>, 4>;
@group(0) @binding(5) var<storage, read_write> surface_partials: array<vec2<f32>>;

var<workgroup> zsum: array<f32, 64>;
var<workgroup> zcount: array<f32, 64>;

fn hist_bin(z: f32) -> u32 {
    let b = floor((z - params.hist_z0) * params.hist_inv_dz);
    return u32(clamp(b, 0.0, f32(params.n_hist - 1u)));
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = global_index(wid, nwg, lid);
    var z_ref = 0.0;
    var n_ref = 0.0;
    if i < params.n_particles {
        let p = pos[i];
        let flags = flags_of(p);
        if (flags & FLAG_ESCAPED) != 0u {
            atomicAdd(&counters[0], 1u);
            if (flags & FLAG_NONFINITE) != 0u {
                atomicAdd(&counters[1], 1u);
            }
        } else {
            let b = hist_bin(p.z);
            // The axial column: the first histogram, or the one after the map's cells.
            var axial = 0u;
            if params.map_nx > 0u {
                // The floor map: one histogram per cell of the plate's top.
                let c = floor((p.xy + params.map_half) * params.map_inv_cell);
                let n = f32(params.map_nx);
                if c.x >= 0.0 && c.y >= 0.0 && c.x < n && c.y < n {
                    let cell = u32(c.y) * params.map_nx + u32(c.x);
                    atomicAdd(&column_hist[cell * params.n_hist + b], 1u);
                }
                axial = params.map_nx * params.map_nx * params.n_hist;
            }
            if p.x * p.x + p.y * p.y < params.column_r2 {
                atomicAdd(&column_hist[axial + b], 1u);
            }
            if (flags & FLAG_BALL) != 0u {
                atomicAdd(&ball_hist[b], 1u);
                atomicAdd(&counters[2], 1u);
            }
            if (flags & FLAG_SURFACE_REF) != 0u {
                z_ref = p.z;
                n_ref = 1.0;
            }
        }
    }
    zsum[lid] = z_ref;
    zcount[lid] = n_ref;
    workgroupBarrier();
    for (var off = 32u; off > 0u; off >>= 1u) {
        if lid < off {
            zsum[lid] += zsum[lid + off];
            zcount[lid] += zcount[lid + off];
        }
        workgroupBarrier();
    }
    if lid == 0u {
        surface_partials[wid.y * nwg.x + wid.x] = vec2<f32>(zsum[0], zcount[0]);
    }
}
