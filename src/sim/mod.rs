//! The simulation on the GPU: particle buffers, the passes of the plan, the host's clock.
//! Owns its buffers; the renderer (later) borrows `pos` as its instance buffer. Knows
//! nothing of scene files or output formats.

pub mod buffers;
pub mod depth;
pub mod effects;
pub mod lattice;
pub mod params;
pub mod plan;
pub mod reference;
pub mod setup;

use std::collections::HashMap;
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::gpu::{readback, shaders, GpuContext};
use buffers::{self as buf, Buf};
use depth::ProbeData;
use params::{NlState, SimParams, StepState, CLUSTER, FORCE_SLOTS, MOTION_CHUNK, NL_ARGS, SCAN_BLOCK, WG};
use plan::{dispatch_1d, human_bytes, BufferKind, Dispatch, Op, Plan};
use setup::{StepPolicy, System};

/// A compiled pass: its pipeline, bind group and dispatch size.
struct Kernel {
    label: &'static str,
    pipeline: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
    groups: [u32; 3],
    /// Byte offset of its sizes in `nl_args` when dispatched as `Op::IfRebuild`.
    indirect: Option<u64>,
}

/// What the dispatch sizes of a plan's passes are counted in.
#[derive(Clone, Copy)]
struct Sizes {
    particles: u64,
    bins: u64,
    blocks: u64,
    clusters: u64,
    rows: u64,
}

/// Workgroups of a pass of this kind.
fn groups_of(kind: Dispatch, z: Sizes, max_dim: u32) -> [u32; 3] {
    match kind {
        Dispatch::Particles => dispatch_1d(z.particles, WG as u64, max_dim),
        Dispatch::Cells => dispatch_1d(z.bins, WG as u64, max_dim),
        Dispatch::ScanBlocks => dispatch_1d(z.blocks, 1, max_dim),
        Dispatch::Single => [1, 1, 1],
        Dispatch::ForceSlots => dispatch_1d(z.particles, (FORCE_SLOTS * WG) as u64, max_dim),
        Dispatch::MotionChunks => dispatch_1d(z.particles, (MOTION_CHUNK * WG) as u64, max_dim),
        Dispatch::Items(k) => dispatch_1d(k, WG as u64, max_dim),
        Dispatch::Clusters => dispatch_1d(z.clusters, WG as u64, max_dim),
        Dispatch::Rows => dispatch_1d(z.rows, WG as u64, max_dim),
    }
}

/// Steps encoded into one submission with a fixed step (the adaptive step submits up to its
/// log's length, so that the host's clock is never behind by more than the log holds).
const FIXED_STEPS_PER_SUBMIT: u64 = 256;

/// A simulation's state for a checkpoint (see [`Simulation::snapshot`]).
#[derive(Debug, Clone, PartialEq)]
pub struct SimState {
    pub steps: u64,
    /// Simulated time, tau.
    pub time: f64,
    /// Each storage buffer's name and bytes, sorted by name.
    pub buffers: Vec<(String, Vec<u8>)>,
}

/// What a sample step read back.
#[derive(Debug, Clone)]
pub struct Sample {
    /// Steps taken and simulated time, tau.
    pub steps: u64,
    pub time: f64,
    /// Depth probe, if the plan has one.
    pub probe: Option<ProbeData>,
    /// With a fixed step: the largest displacement a particle makes in one step at this
    /// state, v tau + a tau^2 / 2, a (the stability guard).
    pub step_displacement: Option<f64>,
    /// The effects' read-backs (buffer name, bytes), decoded by their units in `effects`.
    pub effect_reads: Vec<(Buf, Vec<u8>)>,
}

impl Sample {
    /// The read-back of an effect's buffer on this sample.
    pub fn effect_read(&self, buffer: Buf) -> Option<&[u8]> {
        self.effect_reads.iter().find(|(n, _)| *n == buffer).map(|(_, b)| b.as_slice())
    }
}

pub struct Simulation {
    ctx: Arc<GpuContext>,
    plan: Plan,
    buffers: HashMap<Buf, wgpu::Buffer>,
    kernels: Vec<Kernel>,
    n: usize,
    step: StepPolicy,
    n_log: u32,
    steps: u64,
    time: f64,
    /// Steps whose adaptive tau has not yet been added to `time`.
    unclocked: u32,
}

/// Checks the plan against the adapter's limits before anything is allocated.
pub fn check_fits(ctx: &GpuContext, plan: &Plan, n: usize) -> Result<()> {
    let adapter = ctx.adapter_name();
    let (allowed, max_groups) = plan::adapter_limits(&ctx.limits);
    if let Some(big) = plan.largest_storage() {
        if big.size > allowed {
            return Err(Error::TooLarge {
                adapter,
                what: format!(
                    "{} particles (buffer `{}`; {} in all, {:.0} B/particle)",
                    n,
                    big.name,
                    human_bytes(plan.total_bytes()),
                    plan.bytes_per_particle(n)
                ),
                needed: human_bytes(big.size),
                allowed: format!("{} per storage buffer", human_bytes(allowed)),
            });
        }
    }
    let groups = (n as u64).div_ceil(WG as u64);
    if groups > max_groups {
        return Err(Error::TooLarge {
            adapter,
            what: format!("{n} particles"),
            needed: format!("{groups} workgroups"),
            allowed: format!("{max_groups} workgroups"),
        });
    }
    Ok(())
}

/// The plan's buffers on the device, by name, each with the usages its passes and readers need.
fn create_buffers(device: &wgpu::Device, plan: &Plan) -> HashMap<Buf, wgpu::Buffer> {
    let mut buffers = HashMap::new();
    for spec in &plan.buffers {
        let usage = match spec.kind {
            BufferKind::Uniform => wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            BufferKind::Storage => {
                wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC
            }
        };
        // The renderer's instance inputs (positions, velocities, the effects' colours).
        let usage = if spec.render_input.is_some() { usage | wgpu::BufferUsages::VERTEX } else { usage };
        // The neighbour list's rebuild passes take their sizes from it.
        let usage = if spec.name == buf::NL_ARGS { usage | wgpu::BufferUsages::INDIRECT } else { usage };
        let buf = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(spec.name.name()),
            size: spec.size,
            usage,
            mapped_at_creation: false,
        });
        buffers.insert(spec.name, buf);
    }
    buffers
}

/// The uniforms every stage reads, from the system.
fn sim_params(sys: &System) -> SimParams {
    let n = sys.n();
    let n_cells = sys.grid.n_bins();
    let n_blocks = n_cells.div_ceil(SCAN_BLOCK as u64);
    let (max_disp, tau_cap) = match sys.step {
        StepPolicy::Fixed { tau } => (0.0, tau),
        StepPolicy::Adaptive { max_displacement, tau_cap } => (max_displacement, tau_cap),
    };
    let probe = sys.probe;
    let map = probe.and_then(|p| p.map);
    SimParams {
        n_particles: n as u32,
        n_cells: n_cells as u32,
        dim_x: sys.grid.dims[0],
        dim_y: sys.grid.dims[1],
        dim_z: sys.grid.dims[2],
        n_blocks: n_blocks as u32,
        n_hist: probe.map(|p| p.n_hist).unwrap_or(0),
        n_log: sys.sample_every.max(1),
        origin_x: sys.grid.origin[0] as f32,
        origin_y: sys.grid.origin[1] as f32,
        origin_z: sys.grid.origin[2] as f32,
        inv_cell: (1.0 / sys.grid.cell) as f32,
        rc2: (sys.cutoff * sys.cutoff) as f32,
        energy_shift: sys.energy_shift() as f32,
        max_displacement: max_disp as f32,
        tau_cap: tau_cap as f32,
        column_r2: probe.map(|p| p.column_radius * p.column_radius).unwrap_or(0.0) as f32,
        hist_z0: probe.map(|p| p.hist_z0).unwrap_or(0.0) as f32,
        hist_inv_dz: probe.map(|p| 1.0 / p.hist_dz).unwrap_or(0.0) as f32,
        rl2: ((sys.cutoff + sys.skin) * (sys.cutoff + sys.skin)) as f32,
        half_skin2: (0.25 * sys.skin * sys.skin) as f32,
        list_cap: plan::list_cap(sys),
        n_clusters: plan::sorted_slots(sys).div_ceil(CLUSTER as u64) as u32,
        sub_bins: sys.grid.sub_bins,
        coord_r2: (params::COORD_RADIUS_NN * sys.effect_config.nn).powi(2) as f32,
        map_nx: map.map(|m| m.nx).unwrap_or(0),
        map_inv_cell: map.map(|m| 1.0 / m.cell).unwrap_or(0.0) as f32,
        map_half: map.map(|m| m.half).unwrap_or(0.0) as f32,
        ball_mass: sys.ball_material.map_or(1.0, |m| m.mass) as f32,
        ball_inv_mass: sys.ball_material.map_or(1.0, |m| 1.0 / m.mass) as f32,
        ball_energy: sys.ball_material.map_or(1.0, |m| m.energy) as f32,
        cross_energy: sys.ball_material.map_or(1.0, |m| m.cross_energy) as f32,
    }
}

/// The buffers' starting contents: the uniforms, positions and velocities (and their f64
/// copy), the effects' initial data, the neighbour list's dispatch sizes and state, the step.
fn write_initial(
    q: &wgpu::Queue,
    buffers: &HashMap<Buf, wgpu::Buffer>,
    plan: &Plan,
    sys: &System,
    params: &SimParams,
    sizes: Sizes,
    max_dim: u32,
) {
    q.write_buffer(&buffers[&buf::PARAMS], 0, bytemuck::bytes_of(params));
    q.write_buffer(&buffers[&buf::POS], 0, bytemuck::cast_slice(&sys.pos));
    q.write_buffer(&buffers[&buf::VEL], 0, bytemuck::cast_slice(&sys.vel));
    if let Some(b) = buffers.get(&buf::STATE64) {
        let state: Vec<f64> = sys
            .pos
            .iter()
            .zip(&sys.vel)
            .flat_map(|(p, v)| [p[0], p[1], p[2], v[0], v[1], v[2]].map(f64::from))
            .collect();
        q.write_buffer(b, 0, bytemuck::cast_slice(&state));
    }
    for spec in plan.buffers.iter().filter(|b| b.effect.is_some()) {
        if let Some(bytes) = crate::sim::effects::initial_data(spec.name, sys) {
            if !bytes.is_empty() {
                q.write_buffer(&buffers[&spec.name], 0, &bytes);
            }
        }
    }
    if let Some(b) = buffers.get(&buf::NL_ARGS) {
        // The full sizes of each kind a rebuild dispatches; the second half (this step's)
        // starts at zero groups.
        let mut args = vec![0u32; 2 * NL_ARGS as usize];
        for kind in Dispatch::INDIRECT {
            if let Some(at) = kind.arg_slot() {
                let at = at as usize;
                args[at..at + 3].copy_from_slice(&groups_of(kind, sizes, max_dim));
            }
        }
        q.write_buffer(b, 0, bytemuck::cast_slice(&args));
    }
    if let Some(b) = buffers.get(&buf::NL_STATE) {
        q.write_buffer(b, 0, bytemuck::bytes_of(&NlState { builds: 1, ..Default::default() }));
    }
    let tau0 = match sys.step {
        StepPolicy::Fixed { tau } => tau,
        StepPolicy::Adaptive { .. } => 0.0,
    };
    let step0 = StepState { tau: tau0 as f32, ..Default::default() };
    q.write_buffer(&buffers[&buf::STEP], 0, bytemuck::bytes_of(&step0));
}

/// One compute pipeline and bind group per pass of the plan, with its dispatch size.
fn build_kernels(
    device: &wgpu::Device,
    plan: &Plan,
    buffers: &HashMap<Buf, wgpu::Buffer>,
    sizes: Sizes,
    max_dim: u32,
) -> Result<Vec<Kernel>> {
    let mut kernels = Vec::with_capacity(plan.passes.len());
    for spec in &plan.passes {
        let src = effects::stage_source(spec.shader, &spec.defines())
            .ok_or_else(|| Error::Gpu(format!("no stage named `{}` (or an unbalanced //#if in it)", spec.shader)))?;
        let module = shaders::compile(device, spec.shader, src);
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(spec.label),
            layout: None,
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let entries: Vec<_> = spec
            .bindings
            .iter()
            .enumerate()
            .map(|(i, name)| wgpu::BindGroupEntry { binding: i as u32, resource: buffers[name].as_entire_binding() })
            .collect();
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some(spec.label),
            layout: &pipeline.get_bind_group_layout(0),
            entries: &entries,
        });
        let groups = groups_of(spec.dispatch, sizes, max_dim);
        let indirect = spec.dispatch.arg_slot().map(|slot| 4 * (NL_ARGS + slot) as u64);
        kernels.push(Kernel { label: spec.label, pipeline, bind_group, groups, indirect });
    }
    Ok(kernels)
}

impl Simulation {
    pub fn new(ctx: Arc<GpuContext>, sys: &System) -> Result<Self> {
        let plan = Plan::new(sys);
        let n = sys.n();
        check_fits(&ctx, &plan, n)?;
        if plan.buffer(buf::STATE64).is_some() && !ctx.has_f64() {
            return Err(Error::Unsupported(format!(
                "integrator.precision = \"f64\" needs 64-bit floats in shaders (SHADER_F64), which adapter `{}` lacks; use precision = \"f32\" or an adapter that has them (e.g. Vulkan lavapipe)",
                ctx.adapter_name()
            )));
        }
        let device = &ctx.device;
        // Capture validation and allocation errors as typed errors instead of wgpu's default
        // handler, which panics.
        let oom_scope = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation_scope = device.push_error_scope(wgpu::ErrorFilter::Validation);

        let buffers = create_buffers(device, &plan);
        let params = sim_params(sys);
        let max_dim = ctx.limits.max_compute_workgroups_per_dimension;
        let sizes = Sizes {
            particles: n as u64,
            bins: params.n_cells as u64,
            blocks: params.n_blocks as u64,
            clusters: params.n_clusters as u64,
            rows: sys.grid.dims[1] as u64 * sys.grid.dims[2] as u64,
        };
        write_initial(&ctx.queue, &buffers, &plan, sys, &params, sizes, max_dim);
        let kernels = build_kernels(device, &plan, &buffers, sizes, max_dim)?;

        let mut sim = Self {
            ctx,
            plan,
            buffers,
            kernels,
            n,
            step: sys.step,
            n_log: params.n_log,
            steps: 0,
            time: 0.0,
            unclocked: 0,
        };
        let setup = sim.plan.setup.clone();
        sim.submit(|s, enc| s.encode(enc, &setup))?;
        if let Some(e) = pollster::block_on(validation_scope.pop()) {
            return Err(Error::Gpu(format!("setting up the simulation failed validation: {e}")));
        }
        if let Some(e) = pollster::block_on(oom_scope.pop()) {
            return Err(Error::Gpu(format!("the adapter ran out of memory: {e}")));
        }
        Ok(sim)
    }

    pub fn plan(&self) -> &Plan {
        &self.plan
    }
    pub fn context(&self) -> &Arc<GpuContext> {
        &self.ctx
    }
    pub fn n_particles(&self) -> usize {
        self.n
    }
    pub fn steps(&self) -> u64 {
        self.steps
    }
    /// Simulated time, tau (up to date after `advance` returns).
    pub fn time(&self) -> f64 {
        self.time
    }
    /// A buffer of the plan, e.g. `pos` for the renderer.
    pub fn buffer(&self, name: Buf) -> Option<&wgpu::Buffer> {
        self.buffers.get(&name)
    }

    /// The buffer the plan marked for the renderer in role `role`, if any
    /// (`plan::Builder::render_input`).
    pub fn drawn(&self, role: plan::Drawn) -> Option<&wgpu::Buffer> {
        let spec = self.plan.buffers.iter().find(|b| b.render_input == Some(role))?;
        self.buffers.get(&spec.name)
    }

    /// Records kernel `i` into `pass`: directly, or (`conditional`, an `Op::IfRebuild`) with
    /// the sizes `nlist_decide` wrote to `nl_args`.
    fn dispatch(&self, pass: &mut wgpu::ComputePass<'_>, i: usize, conditional: bool) {
        let k = &self.kernels[i];
        pass.set_pipeline(&k.pipeline);
        pass.set_bind_group(0, &k.bind_group, &[]);
        if conditional {
            pass.dispatch_workgroups_indirect(&self.buffers[&buf::NL_ARGS], k.indirect.unwrap_or(0));
        } else {
            pass.dispatch_workgroups(k.groups[0], k.groups[1], k.groups[2]);
        }
    }

    fn encode(&self, enc: &mut wgpu::CommandEncoder, ops: &[Op]) {
        let mut cpass: Option<wgpu::ComputePass<'static>> = None;
        for op in ops {
            match op {
                Op::Pass(i) | Op::IfRebuild(i) => {
                    let p = cpass.get_or_insert_with(|| {
                        enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                            label: Some("sim"),
                            timestamp_writes: None,
                        })
                        .forget_lifetime()
                    });
                    self.dispatch(p, *i, matches!(op, Op::IfRebuild(_)));
                }
                Op::Clear(name) => {
                    drop(cpass.take());
                    enc.clear_buffer(&self.buffers[name], 0, None);
                }
            }
        }
    }

    fn submit(&mut self, f: impl FnOnce(&Self, &mut wgpu::CommandEncoder)) -> Result<()> {
        let mut enc = self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("sim") });
        f(self, &mut enc);
        self.ctx.queue.submit([enc.finish()]);
        Ok(())
    }

    /// Advances `n` steps. With the adaptive step the host's clock is read every
    /// `sample_every` steps at most (the GPU logs each tau_k), so `time()` is exact.
    pub fn advance(&mut self, n: u64) -> Result<()> {
        let mut left = n;
        while left > 0 {
            let chunk = match self.step {
                StepPolicy::Fixed { .. } => left.min(FIXED_STEPS_PER_SUBMIT),
                StepPolicy::Adaptive { .. } => left.min((self.n_log - self.unclocked) as u64),
            };
            let ops = self.plan.step.clone();
            self.submit(|s, enc| {
                for _ in 0..chunk {
                    s.encode(enc, &ops);
                }
            })?;
            self.steps += chunk;
            left -= chunk;
            match self.step {
                StepPolicy::Fixed { tau } => {
                    self.time += chunk as f64 * (tau as f32) as f64;
                }
                StepPolicy::Adaptive { .. } => {
                    self.unclocked += chunk as u32;
                    if self.unclocked == self.n_log || left == 0 {
                        self.read_clock()?;
                    }
                }
            }
        }
        Ok(())
    }

    /// Reads the plan's buffers `names` back whole, in order.
    fn read_whole(&self, names: &[Buf]) -> Result<Vec<Vec<u8>>> {
        let sources: Vec<(&wgpu::Buffer, u64)> =
            names.iter().map(|n| (&self.buffers[n], self.plan.buffer(*n).map(|b| b.size).unwrap_or(0))).collect();
        readback::read_buffers(&self.ctx, &sources)
    }

    /// Adds the logged adaptive steps to the host's clock (in f64).
    fn read_clock(&mut self) -> Result<()> {
        if self.unclocked == 0 {
            return Ok(());
        }
        // The plan's clock reads: the step state, then the log of steps (`adaptive_step`).
        let parts = self.read_whole(&self.plan.clock_reads)?;
        let [step, log] = &parts[..] else {
            return Err(Error::Gpu("the plan reads no clock: the step is not adaptive".into()));
        };
        let st: StepState = bytemuck::pod_read_unaligned(step);
        let log: Vec<f32> = bytemuck::pod_collect_to_vec(log);
        let end = st.count as u64; // steps logged so far; the last is at (end - 1) % n_log
        for k in 0..self.unclocked as u64 {
            let idx = ((end - 1 - k) % self.n_log as u64) as usize;
            self.time += log[idx] as f64;
        }
        self.unclocked = 0;
        Ok(())
    }

    /// The whole state of the run for a checkpoint: every storage buffer (positions,
    /// velocities, forces, the step state and log, the effects' buffers), the step count and
    /// the host's clock (brought up to date first). Uniform buffers are set once from the
    /// system and are not part of it.
    pub fn snapshot(&mut self) -> Result<SimState> {
        self.read_clock()?;
        let mut names: Vec<Buf> =
            self.plan.buffers.iter().filter(|b| b.kind == BufferKind::Storage).map(|b| b.name).collect();
        names.sort_unstable();
        let parts = self.read_whole(&names)?;
        Ok(SimState {
            steps: self.steps,
            time: self.time,
            buffers: names.iter().map(|n| n.name().to_string()).zip(parts).collect(),
        })
    }

    /// Puts back a [`snapshot`](Self::snapshot) of a simulation built from the same system.
    pub fn restore(&mut self, state: &SimState) -> Result<()> {
        if let Some(b) = self
            .plan
            .buffers
            .iter()
            .find(|b| b.kind == BufferKind::Storage && !state.buffers.iter().any(|(n, _)| n == b.name.name()))
        {
            return Err(Error::Input(format!(
                "the checkpoint lacks the buffer `{}` this run has: it belongs to another scene",
                b.name
            )));
        }
        for (name, bytes) in &state.buffers {
            let spec = self
                .plan
                .buffers
                .iter()
                .find(|b| b.name.name() == name && b.kind == BufferKind::Storage)
                .ok_or_else(|| Error::Input(format!("the checkpoint has a buffer `{name}` this run does not")))?;
            if spec.size != bytes.len() as u64 {
                return Err(Error::Input(format!(
                    "the checkpoint's buffer `{name}` has {} bytes, this run's {}: it belongs to another scene",
                    bytes.len(),
                    spec.size
                )));
            }
            self.ctx.queue.write_buffer(&self.buffers[&spec.name], 0, bytes);
        }
        self.ctx.queue.submit([]);
        self.steps = state.steps;
        self.time = state.time;
        self.unclocked = 0;
        Ok(())
    }

    /// The neighbour list's counters (builds, largest list, overflows); `None` without a list.
    pub fn list_state(&self) -> Result<Option<NlState>> {
        let Some(b) = self.buffers.get(&buf::NL_STATE) else { return Ok(None) };
        let parts = readback::read_buffers(&self.ctx, &[(b, std::mem::size_of::<NlState>() as u64)])?;
        Ok(Some(bytemuck::pod_read_unaligned(&parts[0])))
    }

    /// The current step state (tau and the step counter).
    pub fn step_state(&self) -> Result<StepState> {
        let parts = readback::read_buffers(&self.ctx, &[(&self.buffers[&buf::STEP], 16)])?;
        Ok(bytemuck::pod_read_unaligned(&parts[0]))
    }

    /// Runs the sample passes (the depth probe, the effects') and reads their results back.
    pub fn sample(&mut self) -> Result<Sample> {
        if self.plan.sample.is_empty() {
            return Ok(Sample {
                steps: self.steps,
                time: self.time,
                probe: None,
                step_displacement: None,
                effect_reads: Vec::new(),
            });
        }
        let ops = self.plan.sample.clone();
        self.submit(|s, enc| s.encode(enc, &ops))?;
        let parts = self.read_whole(&self.plan.sample_reads)?;
        let mut probe = None;
        let mut step_displacement = None;
        let mut effect_reads = Vec::new();
        for (name, bytes) in self.plan.sample_reads.iter().zip(parts) {
            match *name {
                buf::COLUMN_HIST => {
                    probe.get_or_insert_with(ProbeData::default).column_hist = bytemuck::pod_collect_to_vec(&bytes)
                }
                buf::BALL_HIST => {
                    probe.get_or_insert_with(ProbeData::default).ball_hist = bytemuck::pod_collect_to_vec(&bytes)
                }
                buf::COUNTERS => {
                    let c: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
                    let p = probe.get_or_insert_with(ProbeData::default);
                    p.escaped = c[0];
                    p.nonfinite = c[1];
                    p.ball_active = c[2];
                }
                buf::SURFACE_TOTAL => {
                    let v: Vec<f32> = bytemuck::pod_collect_to_vec(&bytes);
                    let p = probe.get_or_insert_with(ProbeData::default);
                    p.surface_sum = v[0] as f64;
                    p.surface_count = v[1] as f64;
                }
                buf::GUARD => {
                    let g: StepState = bytemuck::pod_read_unaligned(&bytes);
                    if let StepPolicy::Fixed { tau } = self.step {
                        let v = (f32::from_bits(g.vmax2_bits) as f64).sqrt();
                        let a = (f32::from_bits(g.amax2_bits) as f64).sqrt();
                        step_displacement = Some(v * tau + 0.5 * a * tau * tau);
                    }
                }
                _ => effect_reads.push((*name, bytes)),
            }
        }
        Ok(Sample { steps: self.steps, time: self.time, probe, step_displacement, effect_reads })
    }

    /// Runs an effect's on-demand sequence (e.g. `crater_profile`) and reads its buffers back;
    /// `None` when the plan has no such sequence.
    #[allow(clippy::type_complexity)]
    pub fn on_demand(&mut self, name: &str) -> Result<Option<Vec<(Buf, Vec<u8>)>>> {
        let Some(d) = self.plan.demand(name).cloned() else { return Ok(None) };
        self.submit(|s, enc| s.encode(enc, &d.ops))?;
        let parts = self.read_whole(&d.reads)?;
        Ok(Some(d.reads.iter().copied().zip(parts).collect()))
    }

    /// Full read-backs of particle state: for tests and small checks, never in a run's loop.
    pub fn read_positions(&self) -> Result<Vec<[f32; 4]>> {
        readback::read_vec(&self.ctx, &self.buffers[&buf::POS], self.n)
    }
    pub fn read_velocities(&self) -> Result<Vec<[f32; 4]>> {
        readback::read_vec(&self.ctx, &self.buffers[&buf::VEL], self.n)
    }
    pub fn read_forces(&self) -> Result<Vec<[f32; 4]>> {
        readback::read_vec(&self.ctx, &self.buffers[&buf::FORCE], self.n)
    }

    /// GPU time of each pass of the step sequence, ms per step averaged over `steps` real
    /// steps (each dispatch in its own compute pass with timestamps, so the run stays a valid
    /// trajectory). `None` when the device has no timestamp queries.
    pub fn profile_steps(&mut self, steps: u32) -> Result<Option<Vec<(String, f64)>>> {
        if !self.ctx.has_timestamps() || steps == 0 {
            return Ok(None);
        }
        let passes: Vec<(usize, bool)> = self
            .plan
            .step
            .iter()
            .filter_map(|op| match op {
                Op::Pass(i) => Some((*i, false)),
                Op::IfRebuild(i) => Some((*i, true)),
                Op::Clear(_) => None,
            })
            .collect();
        let count = 2 * passes.len() as u32;
        let qs = self.ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("profile"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let bytes = 8 * count as u64;
        let resolve = self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("profile resolve"),
            size: bytes,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let period_ns = self.ctx.queue.get_timestamp_period() as f64;
        let mut total = vec![0.0; passes.len()];
        for _ in 0..steps {
            let mut enc =
                self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("profile") });
            for (k, &(i, conditional)) in passes.iter().enumerate() {
                let kern = &self.kernels[i];
                let mut p = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some(kern.label),
                    timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                        query_set: &qs,
                        beginning_of_pass_write_index: Some(2 * k as u32),
                        end_of_pass_write_index: Some(2 * k as u32 + 1),
                    }),
                });
                self.dispatch(&mut p, i, conditional);
            }
            enc.resolve_query_set(&qs, 0..count, &resolve, 0);
            self.ctx.queue.submit([enc.finish()]);
            let ticks: Vec<u64> = readback::read_vec(&self.ctx, &resolve, count as usize)?;
            for k in 0..passes.len() {
                total[k] += ticks[2 * k + 1].saturating_sub(ticks[2 * k]) as f64 * period_ns * 1e-6;
            }
            self.steps += 1;
            self.unclocked += 1;
            if let StepPolicy::Fixed { tau } = self.step {
                self.time += (tau as f32) as f64;
                self.unclocked = 0;
            } else if self.unclocked == self.n_log {
                self.read_clock()?;
            }
        }
        self.read_clock()?;
        Ok(Some(
            passes.iter().zip(total).map(|(&(i, _), t)| (self.plan.passes[i].full_label(), t / steps as f64)).collect(),
        ))
    }

    /// GPU time of each pass of `ops` (a sample or on-demand sequence, which do not advance
    /// the simulation), ms per run averaged over `repeats` runs; `None` without timestamp
    /// queries.
    pub fn profile_ops(&mut self, ops: &[Op], repeats: u32) -> Result<Option<Vec<(String, f64)>>> {
        let passes: Vec<usize> =
            ops.iter().filter_map(|op| if let Op::Pass(i) = op { Some(*i) } else { None }).collect();
        if !self.ctx.has_timestamps() || repeats == 0 || passes.is_empty() {
            return Ok(None);
        }
        let count = 2 * passes.len() as u32;
        let qs = self.ctx.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("profile"),
            ty: wgpu::QueryType::Timestamp,
            count,
        });
        let resolve = self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("profile resolve"),
            size: 8 * count as u64,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let period_ns = self.ctx.queue.get_timestamp_period() as f64;
        let mut total = vec![0.0; passes.len()];
        for _ in 0..repeats {
            let mut enc =
                self.ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("profile") });
            let mut k = 0u32;
            for op in ops {
                match op {
                    Op::Pass(i) => {
                        let kern = &self.kernels[*i];
                        let mut p = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                            label: Some(kern.label),
                            timestamp_writes: Some(wgpu::ComputePassTimestampWrites {
                                query_set: &qs,
                                beginning_of_pass_write_index: Some(2 * k),
                                end_of_pass_write_index: Some(2 * k + 1),
                            }),
                        });
                        self.dispatch(&mut p, *i, false);
                        k += 1;
                    }
                    Op::Clear(name) => enc.clear_buffer(&self.buffers[name], 0, None),
                    Op::IfRebuild(_) => {}
                }
            }
            enc.resolve_query_set(&qs, 0..count, &resolve, 0);
            self.ctx.queue.submit([enc.finish()]);
            let ticks: Vec<u64> = readback::read_vec(&self.ctx, &resolve, count as usize)?;
            for (j, t) in total.iter_mut().enumerate() {
                *t += ticks[2 * j + 1].saturating_sub(ticks[2 * j]) as f64 * period_ns * 1e-6;
            }
        }
        Ok(Some(
            passes.iter().zip(total).map(|(&i, t)| (self.plan.passes[i].full_label(), t / repeats as f64)).collect(),
        ))
    }

    /// Labels of the compiled passes, in plan order.
    pub fn pass_labels(&self) -> Vec<&'static str> {
        self.kernels.iter().map(|k| k.label).collect()
    }
}
