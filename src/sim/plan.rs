//! The schedule: which buffers exist and which passes run when, built only from what the
//! system asks for. The core (binning, forces, Verlet, the depth probe and the fixed step's
//! guard) is always there; every effect (`sim::effects`) registers its own buffers and passes
//! at the stages it names, and only when the scene names it. `Simulation` creates exactly what
//! the plan lists, so the plan is what `crater run --dry-run` prints and what tests inspect.

use crate::scene::{Effect, Precision};
use crate::sim::buffers::{self as buf, Buf};
use crate::sim::params::{NlState, SimParams, StepState, CLUSTER, MOTION_CHUNK, NL_ARGS, SCAN_BLOCK, WG};
use crate::sim::setup::{StepPolicy, System};

/// How many threads a pass launches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Dispatch {
    /// One thread per particle (or sorted slot), WG per workgroup.
    Particles,
    /// One thread per cell, WG per workgroup.
    Cells,
    /// One workgroup per block of the cell prefix sum.
    ScanBlocks,
    /// A single workgroup.
    Single,
    /// One thread per `FORCE_SLOTS` sorted slots (the force kernel), WG per workgroup.
    ForceSlots,
    /// One thread per `MOTION_CHUNK` particles (the adaptive step's reduction).
    MotionChunks,
    /// One thread per item of a list of this length, WG per workgroup.
    Items(u64),
    /// One thread per cluster of `CLUSTER` sorted slots (the neighbour list), WG per workgroup.
    Clusters,
    /// One thread per row of cells (fixed y, z), WG per workgroup.
    Rows,
}

impl Dispatch {
    /// The kinds a rebuild dispatches indirectly, each with a place in `nl_args`.
    pub const INDIRECT: [Dispatch; 6] = [
        Dispatch::Particles,
        Dispatch::Cells,
        Dispatch::ScanBlocks,
        Dispatch::Single,
        Dispatch::Clusters,
        Dispatch::Rows,
    ];

    /// Where the neighbour list's indirect sizes of this kind sit in `nl_args` (words from
    /// the start of a half), for the kinds a rebuild dispatches.
    pub fn arg_slot(self) -> Option<u32> {
        match self {
            Dispatch::Particles => Some(0),
            Dispatch::Cells => Some(3),
            Dispatch::ScanBlocks => Some(6),
            Dispatch::Single => Some(9),
            Dispatch::Clusters => Some(12),
            Dispatch::Rows => Some(15),
            _ => None,
        }
    }
}

/// The neighbour list's layout (see shaders/common/nlist.wgsl): rows of the stencil, and mask
/// words per row.
pub const NL_ROWS: u64 = 9;
/// Entries of a cluster's list of slots at the default list radius (2.1 + 0.3 a): 320 for the
/// 186 neighbours a cluster of 8 has on average in the intact lattice and up to 334 measured
/// in the impact, which then walk their cells.
pub const LIST_CAP: u32 = 320;
/// The list radius [`LIST_CAP`] was measured at: the default cutoff 2.1 a plus skin 0.3 a.
pub const LIST_CAP_RADIUS: f64 = 2.4;

/// Entries of a cluster's list for a system's list radius: [`LIST_CAP`] scaled with the
/// radius cubed (the neighbours within it), in multiples of 32. At skin 0.5 a with the default
/// cap, 18180 clusters overflowed at the impact's start and the run took twice as long.
pub fn list_cap(sys: &System) -> u32 {
    let scale = ((sys.cutoff + sys.skin) / LIST_CAP_RADIUS).powi(3).max(0.25);
    ((LIST_CAP as f64 * scale / 32.0).ceil() as u32).max(1) * 32
}
pub const NL_WORDS: u64 = 4;
/// Clusters per block of the per-cluster list buffers (`NL_BLOCK` in nlist.wgsl).
pub const NL_BLOCK: u64 = 8;

/// The adapter limits a plan must fit, in one place (the counted check before a scene is
/// built, `setup::Estimate::check_adapter`, and the plan's, `sim::check_fits`): the largest
/// storage buffer a pass can bind, bytes, and the most workgroups one dispatch can reach
/// (two dimensions).
pub fn adapter_limits(limits: &wgpu::Limits) -> (u64, u64) {
    let storage = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
    let dim = limits.max_compute_workgroups_per_dimension as u64;
    (storage, dim * dim)
}

/// Sorted slots of a system: its particles, and with a neighbour list up to `CLUSTER - 1`
/// padding slots per row of cells.
pub fn sorted_slots(sys: &System) -> u64 {
    let n = sys.n() as u64;
    if sys.skin > 0.0 {
        n + (CLUSTER as u64 - 1) * sys.grid.dims[1] as u64 * sys.grid.dims[2] as u64
    } else {
        n
    }
}

#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PassSpec {
    /// Unique label (shader name, with a qualifier where one shader serves twice).
    pub label: &'static str,
    /// The WGSL stage (file stem in shaders/).
    pub shader: &'static str,
    /// The buffers bound at bindings 0, 1, ... in order.
    pub bindings: Vec<Buf>,
    pub dispatch: Dispatch,
    /// The effect that owns the pass (`None` for the core).
    pub effect: Option<&'static str>,
    /// Other passes fused into this one, in order (their work runs inside it; the shader is
    /// built with each one's define set, see `sim::effects::stage_source`).
    pub parts: Vec<FusedPart>,
    /// Defines of the system that every pass's shader is built with: [`TWO_MATERIALS`] when
    /// ball and plate are different metals (`System::ball_material`), else none.
    pub variant: Vec<&'static str>,
}

/// The define of the stages' sections for two metals (per-body masses and bond energies).
pub const TWO_MATERIALS: &str = "two_materials";

/// A pass fused into another: the label it has when it runs alone, its effect (none for a
/// core pass), and the `//#if` section of the host's stage that does its work.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct FusedPart {
    pub label: &'static str,
    pub effect: Option<&'static str>,
    pub define: &'static str,
}

impl PassSpec {
    /// The defines its shader is built with: those of its fused parts, and the system's.
    pub fn defines(&self) -> Vec<&'static str> {
        self.parts.iter().map(|p| p.define).chain(self.variant.iter().copied()).collect()
    }
    /// Its label with those of its fused parts (`verlet_kick + absorbing_boundary`).
    pub fn full_label(&self) -> String {
        let mut s = self.label.to_string();
        for p in &self.parts {
            s += " + ";
            s += p.label;
        }
        s
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum BufferKind {
    Uniform,
    Storage,
}

#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct BufferSpec {
    pub name: Buf,
    pub size: u64,
    pub kind: BufferKind,
    /// Bytes per particle, where the buffer scales with the particle count.
    pub per_particle: Option<u64>,
    /// The effect that owns the buffer (`None` for the core).
    pub effect: Option<&'static str>,
    /// What the renderer draws from it, if anything (its instance inputs: positions,
    /// velocities, and the effects' per-particle colours); such a buffer is also created as a
    /// vertex buffer.
    #[serde(skip)]
    pub render_input: Option<Drawn>,
}

/// The role of a buffer the renderer draws spheres from: how the renderer finds it
/// (`Simulation::drawn`) without naming the effect that owns it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drawn {
    /// Positions (`vec4`, the core's `pos`).
    Position,
    /// Velocities (`vec4`, the core's `vel`).
    Velocity,
    /// Each particle's initial site (`vec4`), for the `displacement` colour mode.
    StartSite,
    /// Each particle's broken-bond mask (`u32`), for the `damage` colour mode.
    DamageMask,
}

/// One step of a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Op {
    /// Dispatch the pass with this index in `Plan::passes`.
    Pass(usize),
    /// Dispatch it only on steps that rebuild the neighbour list (indirectly, with the sizes
    /// `nlist_decide` wrote to `nl_args`).
    IfRebuild(usize),
    /// Zero a buffer.
    Clear(Buf),
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Plan {
    pub passes: Vec<PassSpec>,
    pub buffers: Vec<BufferSpec>,
    /// Once, before the first step: forces (and the adaptive maxima) of the initial state.
    pub setup: Vec<Op>,
    /// Every step.
    pub step: Vec<Op>,
    /// On sample steps only, after the step.
    pub sample: Vec<Op>,
    /// Buffers read back after the sample sequence.
    pub sample_reads: Vec<Buf>,
    /// Buffers read back for the host's clock (adaptive step only).
    pub clock_reads: Vec<Buf>,
    /// Sequences an effect runs when the host asks (e.g. the crater profile), with the buffers
    /// read back after each.
    pub on_demand: Vec<OnDemand>,
}

#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct OnDemand {
    pub name: &'static str,
    pub ops: Vec<Op>,
    pub reads: Vec<Buf>,
}

/// Where in the schedule an effect's operation runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Once, after the initial forces.
    Setup,
    /// Every step, before the first Verlet half (e.g. choosing the step).
    StepStart,
    /// Every step, after the drift and before binning (positions may be corrected here).
    AfterDrift,
    /// Every step, after the second Verlet half (velocities may be corrected here).
    AfterKick,
    /// On sample steps, after the depth probe (its `surface_total` is up to date).
    Sample,
    /// When the host asks for the named sequence.
    OnDemand(&'static str),
}

/// What an effect uses to add itself to the plan: buffers, passes and the stages they run at,
/// all tagged with the effect's name.
pub struct Builder<'a> {
    pub sys: &'a System,
    buffers: Vec<BufferSpec>,
    passes: Vec<PassSpec>,
    staged: Vec<(Stage, Op)>,
    /// Passes staged after the second kick that it may take over, with the buffers they add to
    /// its bindings.
    fusible: Vec<(Op, &'static [Buf])>,
    sample_reads: Vec<Buf>,
    clock_reads: Vec<Buf>,
    demand_reads: Vec<(&'static str, Buf)>,
    owner: Option<&'static str>,
}

impl<'a> Builder<'a> {
    /// Adds a buffer (at least 16 bytes); `per_particle` for those that scale with N.
    pub fn buffer(&mut self, name: Buf, size: u64, kind: BufferKind, per_particle: Option<u64>) {
        self.buffers.push(BufferSpec {
            name,
            size: size.max(16),
            kind,
            per_particle,
            effect: self.owner,
            render_input: None,
        });
    }
    /// Marks a buffer added before as one the renderer draws from, in the role `as_`
    /// (`BufferSpec::render_input`).
    pub fn render_input(&mut self, name: Buf, as_: Drawn) {
        if let Some(spec) = self.buffers.iter_mut().find(|b| b.name == name) {
            spec.render_input = Some(as_);
        }
    }
    /// Adds a pass; it runs wherever its `Op` is staged.
    pub fn pass(&mut self, label: &'static str, shader: &'static str, bindings: &[Buf], dispatch: Dispatch) -> Op {
        self.fused_pass(label, shader, bindings, dispatch, Vec::new())
    }
    /// Adds a pass that also does the work of `parts` (its stage's `//#if` sections).
    fn fused_pass(
        &mut self,
        label: &'static str,
        shader: &'static str,
        bindings: &[Buf],
        dispatch: Dispatch,
        parts: Vec<FusedPart>,
    ) -> Op {
        let variant = if self.sys.ball_material.is_some() { vec![TWO_MATERIALS] } else { Vec::new() };
        self.passes.push(PassSpec {
            label,
            shader,
            bindings: bindings.to_vec(),
            dispatch,
            effect: self.owner,
            parts,
            variant,
        });
        Op::Pass(self.passes.len() - 1)
    }
    pub fn at(&mut self, stage: Stage, op: Op) {
        self.staged.push((stage, op));
    }
    /// Stages `op`, a per-particle velocity correction, after the second kick, and lets the
    /// kick take it over: when it follows the kick directly (only other such corrections
    /// before it) and the plan fuses passes (f32 state, `System::fuse_passes`), the kick's
    /// shader runs its `//#if <effect>` section instead, with `bindings` bound after its own
    /// (shaders/verlet_kick.wgsl), and `op` is not dispatched there. Otherwise `op` runs
    /// where it was staged.
    pub fn after_kick_fusible(&mut self, op: Op, bindings: &'static [Buf]) {
        self.staged.push((Stage::AfterKick, op));
        self.fusible.push((op, bindings));
    }
    /// Whether the second kick can take over corrections (`after_kick_fusible`).
    fn fuses_kick(&self) -> bool {
        self.sys.fuse_passes && self.sys.precision == Precision::F32
    }
    /// Reads `buffer` back after every sample sequence.
    pub fn read_on_sample(&mut self, buffer: Buf) {
        self.sample_reads.push(buffer);
    }
    /// Reads `buffer` back for the host's clock (the adaptive step's state and its log of
    /// steps, in that order: `Simulation` adds up the logged steps).
    pub fn read_on_clock(&mut self, buffer: Buf) {
        self.clock_reads.push(buffer);
    }
    /// Reads `buffer` back after the on-demand sequence `name`.
    pub fn read_on_demand(&mut self, name: &'static str, buffer: Buf) {
        self.demand_reads.push((name, buffer));
    }
    pub fn has_buffer(&self, name: Buf) -> bool {
        self.buffers.iter().any(|b| b.name == name)
    }
    fn ops(&self, stage: Stage) -> Vec<Op> {
        self.staged.iter().filter(|(s, _)| *s == stage).map(|(_, op)| *op).collect()
    }
    /// The on-demand sequences staged so far, each with its read-backs, in the order first named.
    fn on_demand(&self) -> Vec<OnDemand> {
        let mut on_demand: Vec<OnDemand> = Vec::new();
        for (stage, op) in &self.staged {
            if let Stage::OnDemand(name) = stage {
                match on_demand.iter_mut().find(|d| d.name == *name) {
                    Some(d) => d.ops.push(*op),
                    None => on_demand.push(OnDemand { name, ops: vec![*op], reads: Vec::new() }),
                }
            }
        }
        for (name, read) in &self.demand_reads {
            if let Some(d) = on_demand.iter_mut().find(|d| d.name == *name) {
                d.reads.push(*read);
            }
        }
        on_demand
    }
}

/// Workgroups of a 1-D dispatch of `n` items, laid out in 2-D so that no dimension exceeds
/// `max_dim` (each shader rebuilds the flat index from `num_workgroups`).
pub fn dispatch_1d(n: u64, per_group: u64, max_dim: u32) -> [u32; 3] {
    let groups = n.div_ceil(per_group).max(1);
    let x = groups.min(max_dim as u64);
    let y = groups.div_ceil(x);
    [x as u32, y as u32, 1]
}

/// The default per-dimension workgroup limit of WebGPU, used for sizes in the plan.
pub const MAX_WORKGROUPS_PER_DIM: u32 = 65535;

/// The core's binning and force passes: binning (with the list, padded rows), the force
/// kernel, and with the list the passes that rebuild it and the check that decides when.
struct CorePasses {
    binning: Vec<Op>,
    force: Op,
    rebuild: Vec<Op>,
    check: Vec<Op>,
}

/// The core's buffers: state, binning, the f64 state, the fixed step's guard, the neighbour
/// list and the depth probe's histograms.
fn core_buffers(b: &mut Builder<'_>, partials: u64) {
    use BufferKind::*;
    let sys = b.sys;
    let n = sys.n() as u64;
    let cells = sys.grid.n_bins();
    let blocks = cells.div_ceil(SCAN_BLOCK as u64);
    b.buffer(buf::PARAMS, std::mem::size_of::<SimParams>() as u64, Uniform, None);
    b.buffer(buf::STEP, std::mem::size_of::<StepState>() as u64, Storage, None);
    b.buffer(buf::POS, 16 * n, Storage, Some(16));
    b.buffer(buf::VEL, 16 * n, Storage, Some(16));
    b.buffer(buf::FORCE, 16 * n, Storage, Some(16));
    b.render_input(buf::POS, Drawn::Position);
    b.render_input(buf::VEL, Drawn::Velocity);
    let slots = sorted_slots(sys);
    let clusters = slots.div_ceil(CLUSTER as u64);
    // Every cluster's slots, then the far slot (index n_clusters * CLUSTER, nlist.wgsl's
    // pad_slot()) that pads the neighbour lists' last groups.
    b.buffer(buf::POS_SORTED, 16 * (clusters * CLUSTER as u64 + 4), Storage, Some(16));
    b.buffer(buf::CELL_OF, 4 * n, Storage, Some(4));
    b.buffer(buf::RANK, 4 * n, Storage, Some(4));
    // Whole clusters, so that the list's kernels read it four slots to a load.
    b.buffer(buf::SORTED, 4 * clusters * CLUSTER as u64, Storage, Some(4));
    b.buffer(buf::CELL_COUNT, 4 * cells, Storage, None);
    b.buffer(buf::CELL_START, 4 * (cells + 1), Storage, None);
    b.buffer(buf::BLOCK_SUMS, 4 * blocks, Storage, None);
    if sys.precision == Precision::F64 {
        // The integrator's state in f64: x, y, z, vx, vy, vz per particle.
        b.buffer(buf::STATE64, 48 * n, Storage, Some(48));
    }
    if !matches!(sys.step, StepPolicy::Adaptive { .. }) {
        // The fixed step's stability guard: the largest speed and acceleration on sample
        // steps (same layout as `step`).
        b.buffer(buf::GUARD, std::mem::size_of::<StepState>() as u64, Storage, None);
    }
    if sys.skin > 0.0 {
        // Per cluster of 8: a count, a base slot per stencil row and NL_WORDS mask words
        // per row (0.5 + 4.5 + 18 B per particle).
        // nl_base, nl_mask and nl_list are blocked by NL_BLOCK clusters (nlist.wgsl).
        let blocked = clusters.next_multiple_of(NL_BLOCK);
        b.buffer(buf::POS_REF, 16 * n, Storage, Some(16));
        b.buffer(buf::NL_COUNT, 4 * clusters, Storage, Some(1));
        b.buffer(buf::NL_BASE, 4 * NL_ROWS * blocked, Storage, Some(5));
        b.buffer(buf::NL_MASK, 4 * NL_ROWS * NL_WORDS * blocked, Storage, Some(18));
        let cap = list_cap(sys) as u64;
        b.buffer(buf::NL_LIST, 4 * cap * blocked, Storage, Some(cap / 2));
        b.buffer(buf::NL_STATE, std::mem::size_of::<NlState>() as u64, Storage, None);
        b.buffer(buf::NL_ARGS, 8 * NL_ARGS as u64, Storage, None);
    }
    if let Some(p) = &sys.probe {
        let columns = p.map.map_or(1, |m| m.cells() as u64 + 1);
        b.buffer(buf::COLUMN_HIST, 4 * p.n_hist as u64 * columns, Storage, None);
        b.buffer(buf::BALL_HIST, 4 * p.n_hist as u64, Storage, None);
        b.buffer(buf::COUNTERS, 16, Storage, None);
        b.buffer(buf::SURFACE_PARTIALS, 8 * partials, Storage, None);
        b.buffer(buf::SURFACE_TOTAL, 8, Storage, None);
    }
}

/// Binning and forces, with the neighbour list's passes where the system has a skin.
fn core_passes(b: &mut Builder<'_>) -> CorePasses {
    use Dispatch::*;
    let list = b.sys.skin > 0.0;
    // No pass clears the counts: they are zero from the buffer's creation, and scan_blocks
    // zeroes each after its last read. With the list (and pass fusion), bin_count also
    // saves the positions the list is built from (pos_ref; the `nlist_ref` section of its
    // stage) instead of a pass of their own.
    let fold_ref = list && b.sys.fuse_passes;
    let mut count_bind = vec![buf::PARAMS, buf::POS, buf::CELL_COUNT, buf::CELL_OF, buf::RANK];
    let mut count_parts = Vec::new();
    if fold_ref {
        count_bind.push(buf::POS_REF);
        count_parts.push(FusedPart { label: "nlist_ref", effect: None, define: "nlist_ref" });
    }
    let mut binning = vec![b.fused_pass("bin_count", "bin_count", &count_bind, Particles, count_parts)];
    if list {
        binning.push(b.pass("nlist_pad", "nlist_pad", &[buf::PARAMS, buf::CELL_COUNT], Rows));
    }
    binning.extend([
        b.pass(
            "scan_blocks",
            "scan_blocks",
            &[buf::PARAMS, buf::CELL_COUNT, buf::CELL_START, buf::BLOCK_SUMS],
            ScanBlocks,
        ),
        b.pass("scan_block_sums", "scan_block_sums", &[buf::PARAMS, buf::BLOCK_SUMS, buf::CELL_START], Single),
        b.pass("scan_add", "scan_add", &[buf::PARAMS, buf::BLOCK_SUMS, buf::CELL_START], Cells),
        b.pass(
            "bin_scatter",
            "bin_scatter",
            &[buf::PARAMS, buf::CELL_OF, buf::RANK, buf::CELL_START, buf::SORTED],
            Particles,
        ),
        b.pass(
            "bin_order",
            "bin_order",
            &[buf::PARAMS, buf::CELL_START, buf::SORTED, buf::POS, buf::POS_SORTED],
            Cells,
        ),
    ]);
    if !list {
        let force = b.pass(
            "lj_force",
            "lj_force",
            &[buf::PARAMS, buf::CELL_START, buf::SORTED, buf::POS_SORTED, buf::FORCE],
            ForceSlots,
        );
        return CorePasses { binning, force, rebuild: Vec::new(), check: Vec::new() };
    }
    let force = b.pass(
        "lj_force_list",
        "lj_force_list",
        &[
            buf::PARAMS,
            buf::CELL_START,
            buf::SORTED,
            buf::POS_SORTED,
            buf::POS_REF,
            buf::NL_COUNT,
            buf::NL_LIST,
            buf::FORCE,
        ],
        Clusters,
    );
    let build = b.pass(
        "nlist_build",
        "nlist_build",
        &[buf::PARAMS, buf::CELL_START, buf::POS_SORTED, buf::NL_COUNT, buf::NL_BASE, buf::NL_MASK, buf::NL_STATE],
        Clusters,
    );
    let expand = b.pass(
        "nlist_expand",
        "nlist_expand",
        &[buf::PARAMS, buf::CELL_START, buf::NL_COUNT, buf::NL_BASE, buf::NL_MASK, buf::NL_LIST, buf::NL_STATE],
        Clusters,
    );
    let check = vec![
        b.pass(
            "nlist_check",
            "nlist_check",
            &[buf::PARAMS, buf::CELL_START, buf::SORTED, buf::POS, buf::POS_REF, buf::POS_SORTED, buf::NL_STATE],
            Items(sorted_slots(b.sys).div_ceil(MOTION_CHUNK as u64)),
        ),
        b.pass("nlist_decide", "nlist_decide", &[buf::PARAMS, buf::NL_STATE, buf::NL_ARGS], Single),
    ];
    let mut rebuild = Vec::new();
    if !fold_ref {
        rebuild.push(b.pass("nlist_ref", "nlist_ref", &[buf::PARAMS, buf::POS, buf::POS_REF], Particles));
    }
    rebuild.extend([build, expand]);
    CorePasses { binning, force, rebuild, check }
}

/// The core's passes on sample steps (the fixed step's guard, the depth probe) and the
/// buffers read back after them.
fn core_sample(b: &mut Builder<'_>) -> (Vec<Op>, Vec<Buf>) {
    use Dispatch::*;
    let mut sample = Vec::new();
    let mut sample_reads = Vec::new();
    if !matches!(b.sys.step, StepPolicy::Adaptive { .. }) {
        sample.push(Op::Clear(buf::GUARD));
        sample.push(b.pass(
            "motion_max (guard)",
            "motion_max",
            &[buf::PARAMS, buf::POS, buf::VEL, buf::FORCE, buf::GUARD],
            MotionChunks,
        ));
        sample_reads.push(buf::GUARD);
    }
    if b.sys.probe.is_some() {
        sample.push(Op::Clear(buf::COLUMN_HIST));
        sample.push(Op::Clear(buf::BALL_HIST));
        sample.push(Op::Clear(buf::COUNTERS));
        sample.push(b.pass(
            "depth_histogram",
            "depth_histogram",
            &[buf::PARAMS, buf::POS, buf::COLUMN_HIST, buf::BALL_HIST, buf::COUNTERS, buf::SURFACE_PARTIALS],
            Particles,
        ));
        sample.push(b.pass(
            "sum_partials (surface)",
            "sum_partials",
            &[buf::SURFACE_PARTIALS, buf::SURFACE_TOTAL],
            Single,
        ));
        sample_reads.extend([buf::COLUMN_HIST, buf::BALL_HIST, buf::COUNTERS, buf::SURFACE_TOTAL]);
    }
    (sample, sample_reads)
}

/// Each effect the system names adds itself; the rest add nothing. The adaptive step goes
/// last, so its maxima follow every other effect's corrections. The step policy names the
/// adaptive step too (a system may set it directly).
fn register_effects(b: &mut Builder<'_>, partials: u64) {
    let sys = b.sys;
    let mut order: Vec<Effect> = sys.effects.iter().copied().filter(|e| *e != Effect::AdaptiveStep).collect();
    if matches!(sys.step, StepPolicy::Adaptive { .. }) {
        order.push(Effect::AdaptiveStep);
    }
    for e in order {
        b.owner = Some(e.name());
        e.descriptor().register(b, partials);
    }
    b.owner = None;
}

/// The second kick, with the velocity corrections staged after it that follow it directly
/// fused in (`after_kick`, in order); returns it and how many of them it took over.
fn second_kick(b: &mut Builder<'_>, after_kick: &[Op], kick_bind: &[Buf]) -> (Op, usize) {
    use Dispatch::*;
    if b.sys.precision == Precision::F64 {
        let bind = [buf::PARAMS, buf::STEP, buf::FORCE, buf::POS, buf::VEL, buf::STATE64];
        return (b.pass("verlet_kick_f64", "verlet_kick_f64", &bind, Particles), 0);
    }
    let mut bindings = kick_bind.to_vec();
    let mut parts = Vec::new();
    if b.fuses_kick() {
        for op in after_kick {
            let Some((_, extra)) = b.fusible.iter().find(|(f, _)| f == op) else { break };
            let Op::Pass(i) = op else { break };
            let spec = &b.passes[*i];
            parts.push(FusedPart { label: spec.label, effect: spec.effect, define: spec.effect.unwrap_or(spec.label) });
            bindings.extend_from_slice(extra);
        }
    }
    let fused = parts.len();
    let chunks = parts.iter().any(|p| p.effect == Some(Effect::AdaptiveStep.name()));
    (b.fused_pass("verlet_kick", "verlet_kick", &bindings, if chunks { MotionChunks } else { Particles }, parts), fused)
}

impl Plan {
    pub fn new(sys: &System) -> Self {
        let groups = dispatch_1d(sys.n() as u64, WG as u64, MAX_WORKGROUPS_PER_DIM);
        let partials = groups[0] as u64 * groups[1] as u64;
        let list = sys.skin > 0.0;
        let mut b = Builder {
            sys,
            buffers: Vec::new(),
            passes: Vec::new(),
            staged: Vec::new(),
            fusible: Vec::new(),
            sample_reads: Vec::new(),
            clock_reads: Vec::new(),
            demand_reads: Vec::new(),
            owner: None,
        };
        core_buffers(&mut b, partials);
        let core = core_passes(&mut b);
        let kick_bind: &[Buf] = &[buf::PARAMS, buf::STEP, buf::FORCE, buf::POS, buf::VEL];
        let kick_drift = if sys.precision == Precision::F64 {
            let bind = [buf::PARAMS, buf::STEP, buf::FORCE, buf::POS, buf::VEL, buf::STATE64];
            b.pass("verlet_kick_drift_f64", "verlet_kick_drift_f64", &bind, Dispatch::Particles)
        } else {
            b.pass("verlet_kick_drift", "verlet_kick_drift", kick_bind, Dispatch::Particles)
        };
        let (mut sample, mut sample_reads) = core_sample(&mut b);
        register_effects(&mut b, partials);
        let after_kick = b.ops(Stage::AfterKick);
        let (kick, fused) = second_kick(&mut b, &after_kick, kick_bind);

        let mut setup = core.binning.clone();
        setup.extend(core.rebuild.iter().copied());
        setup.push(core.force);
        setup.extend(b.ops(Stage::Setup));

        let mut step = b.ops(Stage::StepStart);
        step.push(kick_drift);
        step.extend(b.ops(Stage::AfterDrift));
        if list {
            step.extend(core.check);
            let conditional = |op: &Op| match op {
                Op::Pass(i) => Op::IfRebuild(*i),
                other => *other,
            };
            step.extend(core.binning.iter().chain(&core.rebuild).map(conditional));
        } else {
            step.extend(core.binning.iter().copied());
        }
        step.push(core.force);
        step.push(kick);
        step.extend(after_kick[fused..].iter().copied());

        sample.extend(b.ops(Stage::Sample));
        sample_reads.extend(b.sample_reads.iter().copied());
        let on_demand = b.on_demand();
        let clock_reads = std::mem::take(&mut b.clock_reads);

        let mut plan =
            Plan { passes: b.passes, buffers: b.buffers, setup, step, sample, sample_reads, clock_reads, on_demand };
        plan.drop_unscheduled();
        plan
    }

    /// Removes the passes no sequence dispatches (those fused into another), renumbering the
    /// rest, so that `Simulation` compiles only what runs.
    fn drop_unscheduled(&mut self) {
        let mut used = vec![false; self.passes.len()];
        let mut mark = |ops: &[Op]| {
            for op in ops {
                if let Op::Pass(i) | Op::IfRebuild(i) = op {
                    used[*i] = true;
                }
            }
        };
        mark(&self.setup);
        mark(&self.step);
        mark(&self.sample);
        for d in &self.on_demand {
            mark(&d.ops);
        }
        let mut new_index = vec![usize::MAX; self.passes.len()];
        let mut kept = Vec::with_capacity(self.passes.len());
        for (i, p) in std::mem::take(&mut self.passes).into_iter().enumerate() {
            if used[i] {
                new_index[i] = kept.len();
                kept.push(p);
            }
        }
        self.passes = kept;
        let renumber = |ops: &mut Vec<Op>| {
            for op in ops.iter_mut() {
                match op {
                    Op::Pass(i) | Op::IfRebuild(i) => *i = new_index[*i],
                    Op::Clear(_) => {}
                }
            }
        };
        renumber(&mut self.setup);
        renumber(&mut self.step);
        renumber(&mut self.sample);
        for d in &mut self.on_demand {
            renumber(&mut d.ops);
        }
    }

    /// Whether anything of the effect `name` is in the plan (a pass or a buffer).
    pub fn has_effect(&self, name: &str) -> bool {
        self.passes.iter().any(|p| p.effect == Some(name) || p.parts.iter().any(|f| f.effect == Some(name)))
            || self.buffers.iter().any(|b| b.effect == Some(name))
    }

    pub fn demand(&self, name: &str) -> Option<&OnDemand> {
        self.on_demand.iter().find(|d| d.name == name)
    }

    pub fn buffer(&self, name: Buf) -> Option<&BufferSpec> {
        self.buffers.iter().find(|b| b.name == name)
    }

    /// Whether the plan runs a pass of this label, alone or fused into another.
    pub fn has_pass(&self, label: &str) -> bool {
        self.passes.iter().any(|p| p.label == label || p.parts.iter().any(|f| f.label == label))
    }

    pub fn total_bytes(&self) -> u64 {
        self.buffers.iter().map(|b| b.size).sum()
    }

    pub fn largest_storage(&self) -> Option<&BufferSpec> {
        self.buffers.iter().filter(|b| b.kind == BufferKind::Storage).max_by_key(|b| b.size)
    }

    /// GPU memory per particle, all buffers included, bytes.
    pub fn bytes_per_particle(&self, n: usize) -> f64 {
        self.total_bytes() as f64 / n.max(1) as f64
    }

    fn op_name(&self, op: &Op) -> String {
        match op {
            Op::IfRebuild(i) => format!("{}  (on rebuilds)", self.op_name(&Op::Pass(*i))),
            Op::Pass(i) => {
                let p = &self.passes[*i];
                let name = if p.shader == p.label || p.label.starts_with(&format!("{} ", p.shader)) {
                    p.full_label()
                } else {
                    format!("{} ({})", p.full_label(), p.shader)
                };
                let owners: Vec<&str> = p.effect.into_iter().chain(p.parts.iter().filter_map(|f| f.effect)).collect();
                if owners.is_empty() {
                    name
                } else {
                    format!("{name}  [{}]", owners.join(", "))
                }
            }
            Op::Clear(b) => format!("clear {b}"),
        }
    }

    /// The human-readable schedule and buffer list.
    pub fn describe(&self) -> String {
        let mut s = String::new();
        if self.passes.iter().any(|p| p.variant.contains(&TWO_MATERIALS)) {
            s.push_str("two metals: the stages built with the `two_materials` define (the force and energy stages weigh by body)\n");
        }
        let seq = |s: &mut String, title: &str, ops: &[Op]| {
            s.push_str(&format!("{title}:\n"));
            for (k, op) in ops.iter().enumerate() {
                s.push_str(&format!("  {:>2}. {}\n", k + 1, self.op_name(op)));
            }
        };
        seq(&mut s, "passes once at start", &self.setup);
        seq(&mut s, "passes every step", &self.step);
        if self.sample.is_empty() {
            s.push_str("passes on sample steps: none\n");
        } else {
            seq(&mut s, "passes on sample steps", &self.sample);
        }
        for d in &self.on_demand {
            seq(&mut s, &format!("passes on request ({})", d.name), &d.ops);
        }
        s.push_str("buffers:\n");
        for b in &self.buffers {
            let pp = b.per_particle.map(|p| format!("  ({p} B/particle)")).unwrap_or_default();
            let owner = b.effect.map(|e| format!("  [{e}]")).unwrap_or_default();
            s.push_str(&format!("  {:<18} {:>12}{pp}{owner}\n", b.name, human_bytes(b.size)));
        }
        s.push_str(&format!("  {:<18} {:>12}\n", "total", human_bytes(self.total_bytes())));
        s
    }
}

pub fn human_bytes(n: u64) -> String {
    let n = n as f64;
    if n >= 1024.0 * 1024.0 * 1024.0 {
        format!("{:.2} GiB", n / (1024.0 * 1024.0 * 1024.0))
    } else if n >= 1024.0 * 1024.0 {
        format!("{:.2} MiB", n / (1024.0 * 1024.0))
    } else if n >= 1024.0 {
        format!("{:.1} KiB", n / 1024.0)
    } else {
        format!("{n} B")
    }
}
