//! Handles on the plan's GPU buffers. The plan lists buffers by handle, a pass binds
//! handles, a sequence clears one and the host reads one back by handle: a misspelt buffer is
//! a compile error, not a lookup that finds nothing. The core's buffers are the constants
//! here; each effect declares its own next to its code (`sim::effects::damage::DAMAGE_MASK`),
//! and an effect defined outside the crate makes its own with [`Buf::named`].
//!
//! A handle's name is what `--dry-run` prints and the GPU label. It is the WGSL variable the
//! buffer binds to, or its role with a prefix (`energy_partials` for `partials`); the binding
//! test (tests/bindings.rs) checks every pass's handles against its stage's declarations by
//! naga reflection: place, uniform or storage, access and element size.

/// A buffer of the plan, by handle. Two handles are the same buffer when their names are.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Buf(&'static str);

impl Buf {
    /// The handle of the buffer `name` (for an effect's own buffers).
    pub const fn named(name: &'static str) -> Buf {
        Buf(name)
    }

    /// Its name: the GPU label, and what the plan's description prints.
    pub const fn name(self) -> &'static str {
        self.0
    }
}

impl std::fmt::Display for Buf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.0)
    }
}

impl std::fmt::Debug for Buf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.0)
    }
}

impl serde::Serialize for Buf {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.0)
    }
}

/// The uniforms every stage reads (`SimParams`).
pub const PARAMS: Buf = Buf("params");
/// The step's state (`StepState`): the step, the clock, the adaptive maxima.
pub const STEP: Buf = Buf("step");
/// Positions and flags, velocities, forces: `vec4<f32>` per particle.
pub const POS: Buf = Buf("pos");
pub const VEL: Buf = Buf("vel");
pub const FORCE: Buf = Buf("force");
/// Binning: positions in cell order, each particle's cell and rank in it, the cell-ordered
/// indices, the counts and starts of the cells and the prefix sum's block sums.
pub const POS_SORTED: Buf = Buf("pos_sorted");
pub const CELL_OF: Buf = Buf("cell_of");
pub const RANK: Buf = Buf("rank");
pub const SORTED: Buf = Buf("sorted");
pub const CELL_COUNT: Buf = Buf("cell_count");
pub const CELL_START: Buf = Buf("cell_start");
pub const BLOCK_SUMS: Buf = Buf("block_sums");
/// The integrator's state in f64 (f64 precision only).
pub const STATE64: Buf = Buf("state64");
/// The fixed step's stability guard (same layout as [`STEP`]).
pub const GUARD: Buf = Buf("guard");
/// The neighbour list: the positions it was built from, per-cluster counts, bases, masks
/// and slots, its state and the rebuild's indirect dispatch sizes.
pub const POS_REF: Buf = Buf("pos_ref");
pub const NL_COUNT: Buf = Buf("nl_count");
pub const NL_BASE: Buf = Buf("nl_base");
pub const NL_MASK: Buf = Buf("nl_mask");
pub const NL_LIST: Buf = Buf("nl_list");
pub const NL_STATE: Buf = Buf("nl_state");
pub const NL_ARGS: Buf = Buf("nl_args");
/// The depth probe: the axis column's and the ball's height histograms, its counters, and
/// the undisturbed surface's partial and total sums.
pub const COLUMN_HIST: Buf = Buf("column_hist");
pub const BALL_HIST: Buf = Buf("ball_hist");
pub const COUNTERS: Buf = Buf("counters");
pub const SURFACE_PARTIALS: Buf = Buf("surface_partials");
pub const SURFACE_TOTAL: Buf = Buf("surface_total");
