// Neighbour list, stage 2 of every step (one thread): rebuild when some particle has moved
// more than half the skin since the last build (or escaped), as LAMMPS's
// `neigh_modify check yes`. The rebuild passes are dispatched indirectly from the second half
// of nl_args: the full sizes (first half, set by the host) on a rebuild, zero groups otherwise.
//#include common/params.wgsl
//#include common/nlist.wgsl

@group(0) @binding(0) var<uniform> params: SimParams;
@group(0) @binding(1) var<storage, read_write> nl_state: NlState;
@group(0) @binding(2) var<storage, read_write> nl_args: array<u32>;

@compute @workgroup_size(1)
fn main() {
    let rebuild = bitcast<f32>(nl_state.disp2_bits) > params.half_skin2;
    for (var k = 0u; k < N_ARGS; k++) {
        nl_args[N_ARGS + k] = select(0u, nl_args[k], rebuild);
    }
    if rebuild {
        nl_state.builds += 1u;
        nl_state.last_pairs = 0u;
        nl_state.last_clusters = 0u;
    }
    nl_state.disp2_bits = 0u;
}
