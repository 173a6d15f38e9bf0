// The neighbour list. The host's side (src/sim/params.rs: NlState, CLUSTER, NL_*) is checked
// against these declarations by tests/bindings.rs (layout) and tests/shaders.rs (constants).
//
// With a list, each row of cells (fixed y, z) starts at a multiple of CLUSTER sorted slots
// (nlist_pad fills the row's last, never occupied, bin with padding slots: `sorted` INVALID,
// positions far away), so a cluster of CLUSTER consecutive slots always lies in one row. A
// cluster's neighbours in each of the 9 rows of its stencil lie in one contiguous range of
// slots: the list keeps, per row, the first neighbour's slot (nl_base) and a bit mask of
// NL_WORDS x 32 slots from there (nl_mask, one vec4<u32> per row, so that one load or store
// moves a row's mask; row r of cluster c at blocked(c, r, 9)); nl_count holds the number of
// neighbours, or NL_OVERFLOW when some row's neighbours spread over more slots than the mask
// holds (that cluster walks the cells instead). nlist_expand writes the masks out as a list of
// slots in groups of NL_GROUP, the last group filled up with pad_slot(), so that the force
// kernel loads four neighbours' indices with one load.
//
// The per-cluster buffers (nl_base, nl_mask: 9 rows; nl_list: list_cap / NL_GROUP groups) are
// blocked (see blocked()): item k of the NL_BLOCK clusters of a block lie side by side, and
// the block's items follow each other. A GPU's neighbouring threads still touch neighbouring
// words, and a CPU adapter's 8 lanes (8 clusters) walk one run of memory from start to end
// instead of 8 places n_clusters items apart: on lavapipe the expansion, which stores every
// entry, took 0.59 of its time with this layout (the force pass 0.99, the build 1.07).

// Sorted slots per cluster; the kernels hold the members in named variables or fields.
const CLUSTER: u32 = 8u;
// Mask words per row of the stencil: one vec4<u32> in nl_mask.
const NL_WORDS: u32 = 4u;
// Rows of the stencil (dy, dz in -1..1): items per cluster of nl_base and nl_mask.
const NL_ROWS: u32 = 9u;
const NL_OVERFLOW: u32 = 0xffffffffu;
// The position of a padding slot: farther than any cutoff from everything.
const PAD_POS: f32 = 1.0e18;
// Entries of a cluster's list per load (a vec4<u32>).
const NL_GROUP: u32 = 4u;

// Clusters per block of the per-cluster buffers (the lanes of lavapipe's SIMD). The buffers
// hold n_clusters rounded up to a multiple of it.
const NL_BLOCK: u32 = 8u;

// Where item k of cluster c lies in a blocked buffer of n items per cluster.
fn blocked(c: u32, k: u32, n: u32) -> u32 {
    return ((c / NL_BLOCK) * n + k) * NL_BLOCK + c % NL_BLOCK;
}

// The far slot beyond every cluster's slots (pos_sorted holds n_clusters * CLUSTER + 4
// positions; bin_order writes this one far away), which fills the lists' last groups.
fn pad_slot() -> u32 {
    return params.n_clusters * CLUSTER;
}

// Dispatch sizes in nl_args: (x, y, z) for one thread per particle, per bin, per prefix-sum
// block, a single workgroup, per cluster and per row of cells; the first N_ARGS words are the
// full sizes, the next N_ARGS those of this step.
const N_ARGS: u32 = 18u;

struct NlState {
    // Largest squared displacement since the last build (f32 bits), a^2.
    disp2_bits: u32,
    // Builds so far (the set-up's included).
    builds: u32,
    // Most neighbours of a cluster seen at any build.
    max_count: u32,
    // Clusters whose mask overflowed, summed over builds.
    overflows: u32,
    // Neighbours listed, and clusters, at the last build.
    last_pairs: u32,
    last_clusters: u32,
    _pad0: u32,
    _pad1: u32,
}

struct NlStateAtomic {
    disp2_bits: atomic<u32>,
    builds: atomic<u32>,
    max_count: atomic<u32>,
    overflows: atomic<u32>,
    last_pairs: atomic<u32>,
    last_clusters: atomic<u32>,
    _pad0: u32,
    _pad1: u32,
}

// Pair force on a particle at pi from one at pj (zero beyond the cutoff and for the particle
// itself): f(r)/r = 12 (r^-14 - r^-8), positive = repulsive; w is 1 when pj lies within
// params.coord_r2 (the renderer's neighbour count, see sphere_cull.wgsl).
fn lj_pair(pi: vec3<f32>, pj: vec3<f32>, rc2: f32) -> vec4<f32> {
    let d = pi - pj;
    let r2 = dot(d, d);
    let near = r2 < rc2 && r2 > 0.0;
    let inv2 = 1.0 / select(1.0, r2, near);
    let s6 = inv2 * inv2 * inv2;
    let close = select(0.0, 1.0, r2 < params.coord_r2 && r2 > 0.0);
    return vec4<f32>(d * select(0.0, 12.0 * inv2 * s6 * (s6 - 1.0), near), close);
}

// lj_pair for a bond of energy e (two metals); the count in w is not scaled.
fn lj_pair_e(pi: vec3<f32>, pj: vec3<f32>, rc2: f32, e: f32) -> vec4<f32> {
    let d = pi - pj;
    let r2 = dot(d, d);
    let near = r2 < rc2 && r2 > 0.0;
    let inv2 = 1.0 / select(1.0, r2, near);
    let s6 = inv2 * inv2 * inv2;
    let close = select(0.0, 1.0, r2 < params.coord_r2 && r2 > 0.0);
    return vec4<f32>(d * select(0.0, e * 12.0 * inv2 * s6 * (s6 - 1.0), near), close);
}

// Whether a sorted slot's position is a real particle's (not padding).
fn is_real(p: vec3<f32>) -> bool {
    return p.x < 0.5 * PAD_POS;
}
