// Shared declarations for every simulation stage. The host's SimParams (src/sim/params.rs) is
// checked against this layout by tests/bindings.rs.
// Units are reduced: length a, the plate's bond energy E and particle mass m, time tau. With
// one metal every particle has m = 1 and every bond E = 1; with two (the `two_materials`
// sections) the ball's differ (ball_mass, ball_energy, cross_energy below).

struct SimParams {
    n_particles: u32,
    n_cells: u32,
    dim_x: u32,
    dim_y: u32,
    dim_z: u32,
    n_blocks: u32,
    n_hist: u32,
    n_log: u32,
    origin_x: f32,
    origin_y: f32,
    origin_z: f32,
    inv_cell: f32,
    rc2: f32,
    energy_shift: f32,
    max_displacement: f32,
    tau_cap: f32,
    column_r2: f32,
    hist_z0: f32,
    hist_inv_dz: f32,
    // Neighbour list (with a skin > 0): squared list radius (cutoff + skin), a^2; squared half
    // skin, a^2; entries per cluster; clusters.
    rl2: f32,
    half_skin2: f32,
    list_cap: u32,
    n_clusters: u32,
    // Bins per cell: 1, or 8 with a neighbour list (the cell's octants, so that consecutive
    // sorted particles are close together); `cell_start` is indexed by bin.
    sub_bins: u32,
    // Squared radius within which the force kernels count neighbours into force.w (1.5
    // nearest-neighbour distances; 0 counts none), a^2.
    coord_r2: f32,
    // The depth probe's floor map: cells along each side (0: no map, the axial column), 1 /
    // cell side (1/a), and the map's half side (a); cell (i, j) is histogram j * map_nx + i.
    map_nx: u32,
    map_inv_cell: f32,
    map_half: f32,
    // Two metals (read only in the stages' `two_materials` sections): a ball particle's mass
    // and its inverse (m), and the ball-ball and ball-plate bond energies (E); the plate's
    // particles have m = E = 1. All 1 with one metal.
    ball_mass: f32,
    ball_inv_mass: f32,
    ball_energy: f32,
    cross_energy: f32,
}

// Particle flags live in pos.w as a small integer stored in a float.
const FLAG_BALL: u32 = 1u;
const FLAG_SURFACE_REF: u32 = 2u;
const FLAG_ESCAPED: u32 = 4u;
const FLAG_NONFINITE: u32 = 8u;

const INVALID: u32 = 0xffffffffu;

// Threads per workgroup for per-particle kernels; dispatches are 2-D so that more than
// 65535 workgroups fit (see src/sim/kernel.rs, dispatch_1d).
const WG: u32 = 64u;

fn flags_of(p: vec4<f32>) -> u32 {
    return u32(p.w);
}

// The body of a particle (its type with two metals): 1 for the ball, 0 for the plate.
fn body_of(p: vec4<f32>) -> u32 {
    return flags_of(p) & FLAG_BALL;
}

// The bond energy between bodies bi and bj, E (two metals).
fn bond_energy(bi: u32, bj: u32, params: SimParams) -> f32 {
    let both = bi + bj;
    return select(select(params.cross_energy, params.ball_energy, both == 2u), 1.0, both == 0u);
}

// The mass of a particle of body b, m (two metals).
fn body_mass(b: u32, params: SimParams) -> f32 {
    return select(1.0, params.ball_mass, b == 1u);
}

// A force sum turned into the acceleration of a particle of body b (force.w, a count, kept).
fn per_mass(f: vec4<f32>, b: u32, params: SimParams) -> vec4<f32> {
    return vec4<f32>(f.xyz * select(1.0, params.ball_inv_mass, b == 1u), f.w);
}

fn global_index(wid: vec3<u32>, nwg: vec3<u32>, lid: u32) -> u32 {
    return (wid.y * nwg.x + wid.x) * WG + lid;
}

// The first item of a thread that takes `chunk` items, the workgroup's threads taking
// consecutive items in turn (item k of the thread at first + k * WG): a workgroup covers
// WG * chunk consecutive items, and neighbouring threads read neighbouring items.
fn chunk_first(wid: vec3<u32>, nwg: vec3<u32>, lid: u32, chunk: u32) -> u32 {
    return (wid.y * nwg.x + wid.x) * WG * chunk + lid;
}

// Cell coordinates of a position; the outer shell of cells is never occupied (a particle
// that reaches it is escaped), so neighbours of an occupied cell are always in the grid.
fn cell_coords(p: vec3<f32>, params: SimParams) -> vec3<i32> {
    let o = vec3<f32>(params.origin_x, params.origin_y, params.origin_z);
    return vec3<i32>(floor((p - o) * params.inv_cell));
}

fn in_interior(c: vec3<i32>, params: SimParams) -> bool {
    return c.x >= 1 && c.y >= 1 && c.z >= 1 &&
        c.x < i32(params.dim_x) - 1 && c.y < i32(params.dim_y) - 1 && c.z < i32(params.dim_z) - 1;
}

// The bin of a position in cell c: the cell index times params.sub_bins plus, with 8 bins per
// cell, the octant (x fastest). A cell's bins are consecutive, so a row of cells is still one
// contiguous range of sorted slots.
fn bin_index(p: vec3<f32>, c: vec3<i32>, params: SimParams) -> u32 {
    var b = cell_index(c, params) * params.sub_bins;
    if params.sub_bins == 8u {
        let o = vec3<f32>(params.origin_x, params.origin_y, params.origin_z);
        let f = (p - o) * params.inv_cell - vec3<f32>(c);
        b += select(0u, 1u, f.x >= 0.5) + select(0u, 2u, f.y >= 0.5) + select(0u, 4u, f.z >= 0.5);
    }
    return b;
}

fn cell_index(c: vec3<i32>, params: SimParams) -> u32 {
    return (u32(c.z) * params.dim_y + u32(c.y)) * params.dim_x + u32(c.x);
}

fn is_finite3(v: vec3<f32>) -> bool {
    let e = vec3<u32>(0x7f800000u);
    return all((bitcast<vec3<u32>>(v) & e) != e);
}
