//! Structs shared with WGSL. Keep in sync with shaders/common/params.wgsl and
//! shaders/common/step.wgsl.

use bytemuck::{Pod, Zeroable};

/// Uniform parameters of every simulation stage (reduced units: a, E, m = 1, tau).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, Pod, Zeroable)]
pub struct SimParams {
    pub n_particles: u32,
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
    pub _pad0: f32,
}
const _: () = assert!(std::mem::size_of::<SimParams>() == 80);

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
const _: () = assert!(std::mem::size_of::<StepState>() == 16);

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
