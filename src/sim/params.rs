//! Structs shared with WGSL (shaders/common/params.wgsl, step.wgsl and nlist.wgsl); the
//! sizes and field offsets are checked against the WGSL structs as naga lays them out
//! (tests/bindings.rs).

use bytemuck::{Pod, Zeroable};

/// Uniform parameters of every simulation stage (reduced units: a, and the plate's E and m, tau).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct SimParams {
    pub n_particles: u32,
    /// Bins of the binning (cells times `sub_bins`).
    pub n_cells: u32,
    pub dim_x: u32,
    pub dim_y: u32,
    pub dim_z: u32,
    /// Blocks of the cell prefix sum (4096 cells each).
    pub n_blocks: u32,
    /// Bins of the depth probe's z histograms.
    pub n_hist: u32,
    /// Length of the adaptive step's log (steps between host reads of the clock).
    pub n_log: u32,
    pub origin_x: f32,
    pub origin_y: f32,
    pub origin_z: f32,
    /// 1 / cell size, 1/a.
    pub inv_cell: f32,
    /// Squared cutoff, a^2.
    pub rc2: f32,
    /// Phi(rc) subtracted from each pair's energy with the shifted potential (0 otherwise), E.
    pub energy_shift: f32,
    /// Adaptive step: bound on the largest displacement per step, a.
    pub max_displacement: f32,
    /// Adaptive step: cap on the step, tau.
    pub tau_cap: f32,
    /// Squared radius of the depth probe's axial column, a^2.
    pub column_r2: f32,
    /// Lower edge of the depth histograms, a.
    pub hist_z0: f32,
    /// 1 / histogram bin height, 1/a.
    pub hist_inv_dz: f32,
    /// Neighbour list (skin > 0): squared list radius (cutoff + skin), a^2.
    pub rl2: f32,
    /// Squared half skin: a rebuild follows a larger displacement, a^2.
    pub half_skin2: f32,
    /// Entries per cluster's list of slots.
    pub list_cap: u32,
    /// Clusters of `CLUSTER` sorted slots.
    pub n_clusters: u32,
    /// Bins per cell: 1, or 8 (octants) with a neighbour list (see `Grid`).
    pub sub_bins: u32,
    /// Squared radius within which the force kernels count neighbours into `force.w`
    /// ([`COORD_RADIUS_NN`] nearest-neighbour distances; 0 counts none), a^2.
    pub coord_r2: f32,
    /// The depth probe's floor map (`measure.depth_probe = "map"`): cells along each side (0:
    /// no map, the axial column), 1 / cell side, 1/a, and the map's half side, a.
    pub map_nx: u32,
    pub map_inv_cell: f32,
    pub map_half: f32,
    /// Two metals (`System::ball_material`; read only by the stages' `two_materials`
    /// sections): a ball particle's mass and its inverse, m, and the ball-ball and ball-plate
    /// bond energies, E (the plate's particles have m = E = 1). 1 with one metal.
    pub ball_mass: f32,
    pub ball_inv_mass: f32,
    pub ball_energy: f32,
    pub cross_energy: f32,
}

/// The radius, in nearest-neighbour distances, within which a particle's neighbours are
/// counted for the renderer's culling (between the first shell, 1, and the second, √2).
pub const COORD_RADIUS_NN: f64 = 1.5;

/// The neighbour list's state on the GPU (`NlState` in shaders/common/nlist.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct NlState {
    pub disp2_bits: u32,
    /// Builds so far, the set-up's included.
    pub builds: u32,
    /// Most neighbours of a cluster at any build.
    pub max_count: u32,
    /// Clusters whose mask overflowed, summed over builds.
    pub overflows: u32,
    /// Neighbours listed, and clusters, at the last build.
    pub last_pairs: u32,
    pub last_clusters: u32,
    pub _pad: [u32; 2],
}

/// Sorted slots per cluster of the neighbour list (CLUSTER in nlist.wgsl).
pub const CLUSTER: u32 = 8;
/// Words of dispatch sizes in `nl_args` per half (N_ARGS in nlist.wgsl): 6 kinds x 3.
pub const NL_ARGS: u32 = 18;

/// The time-step state on the GPU.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable, PartialEq)]
pub struct StepState {
    /// The current step, tau.
    pub tau: f32,
    pub vmax2_bits: u32,
    pub amax2_bits: u32,
    /// Adaptive steps taken.
    pub count: u32,
}

/// Particle flags, stored as a small integer in `pos.w`.
pub mod flags {
    pub const BALL: u32 = 1;
    pub const SURFACE_REF: u32 = 2;
    pub const ESCAPED: u32 = 4;
    pub const NONFINITE: u32 = 8;
}

/// Cells per block of the prefix sum (256 threads x 16 cells, see scan_blocks.wgsl).
pub const SCAN_BLOCK: u32 = 4096;
/// Sorted slots per thread of the force kernel (PER_THREAD in lj_force.wgsl).
pub const FORCE_SLOTS: u32 = 5;
/// Particles per thread of the adaptive step's reduction (CHUNK in motion_max.wgsl).
pub const MOTION_CHUNK: u32 = 32;
/// Threads per workgroup of the per-particle kernels (WG in params.wgsl).
pub const WG: u32 = 64;
