//! The schedule: which buffers exist and which passes run when, built only from what the
//! system asks for. The adaptive step's reduction exists only with the adaptive integrator,
//! the depth probe only when the run measures depth, the energy passes only when the scene
//! names the `energy` effect. `Simulation` creates exactly what the plan lists, so the plan
//! is what `crater run --dry-run` prints and what tests inspect.

use crate::scene::{Effect, Precision};
use crate::sim::params::{SimParams, StepState, SCAN_BLOCK, WG};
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
}

#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct PassSpec {
    /// Unique label (shader name, with a qualifier where one shader serves twice).
    pub label: &'static str,
    /// The WGSL stage (file stem in shaders/).
    pub shader: &'static str,
    /// The buffers bound at bindings 0, 1, ... in order.
    pub bindings: Vec<&'static str>,
    pub dispatch: Dispatch,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum BufferKind {
    Uniform,
    Storage,
}

#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct BufferSpec {
    pub name: &'static str,
    pub size: u64,
    pub kind: BufferKind,
    /// Bytes per particle, where the buffer scales with the particle count.
    pub per_particle: Option<u64>,
}

/// One step of a sequence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Op {
    /// Dispatch the pass with this index in `Plan::passes`.
    Pass(usize),
    /// Zero a buffer.
    Clear(&'static str),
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
    pub sample_reads: Vec<&'static str>,
    /// Buffers read back for the host's clock (adaptive step only).
    pub clock_reads: Vec<&'static str>,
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

impl Plan {
    pub fn new(sys: &System) -> Self {
        let n = sys.n() as u64;
        let cells = sys.grid.n_cells();
        let blocks = cells.div_ceil(SCAN_BLOCK as u64);
        let groups = dispatch_1d(n, WG as u64, MAX_WORKGROUPS_PER_DIM);
        let partials = groups[0] as u64 * groups[1] as u64;
        let adaptive = matches!(sys.step, StepPolicy::Adaptive { .. });
        let f64_state = sys.precision == Precision::F64;

        let mut b = Vec::new();
        let mut add = |name, size: u64, kind, per_particle| {
            b.push(BufferSpec { name, size: size.max(16), kind, per_particle })
        };
        use BufferKind::*;
        add("params", std::mem::size_of::<SimParams>() as u64, Uniform, None);
        add("step", std::mem::size_of::<StepState>() as u64, Storage, None);
        add("pos", 16 * n, Storage, Some(16));
        add("vel", 16 * n, Storage, Some(16));
        add("force", 16 * n, Storage, Some(16));
        add("pos_sorted", 16 * (n + 4), Storage, Some(16));
        add("cell_of", 4 * n, Storage, Some(4));
        add("rank", 4 * n, Storage, Some(4));
        add("sorted", 4 * n, Storage, Some(4));
        add("cell_count", 4 * cells, Storage, None);
        add("cell_start", 4 * (cells + 1), Storage, None);
        add("block_sums", 4 * blocks, Storage, None);
        if f64_state {
            // The integrator's state in f64: x, y, z, vx, vy, vz per particle.
            add("state64", 48 * n, Storage, Some(48));
        }
        if adaptive {
            add("tau_log", 4 * sys.sample_every as u64, Storage, None);
        } else {
            // The fixed step's stability guard: the largest speed and acceleration on sample
            // steps (same layout as `step`).
            add("guard", std::mem::size_of::<StepState>() as u64, Storage, None);
        }
        if let Some(p) = &sys.probe {
            add("column_hist", 4 * p.n_hist as u64, Storage, None);
            add("ball_hist", 4 * p.n_hist as u64, Storage, None);
            add("counters", 16, Storage, None);
            add("surface_partials", 8 * partials, Storage, None);
            add("surface_total", 8, Storage, None);
        }
        if sys.has_effect(Effect::Displacement) {
            // Initial sites, written once at set-up; read by the renderer. No pass.
            add("pos0", 16 * n, Storage, Some(16));
        }
        let energy = sys.has_effect(Effect::Energy);
        if energy {
            add("energy_partials", 8 * partials, Storage, None);
            add("energy_total", 8, Storage, None);
        }

        let mut passes: Vec<PassSpec> = Vec::new();
        let mut pass = |label, shader, bindings: &[&'static str], dispatch| {
            passes.push(PassSpec { label, shader, bindings: bindings.to_vec(), dispatch });
            Op::Pass(passes.len() - 1)
        };
        use Dispatch::*;
        let binning = vec![
            pass("bin_clear", "bin_clear", &["params", "cell_count"], Cells),
            pass("bin_count", "bin_count", &["params", "pos", "cell_count", "cell_of", "rank"], Particles),
            pass("scan_blocks", "scan_blocks", &["params", "cell_count", "cell_start", "block_sums"], ScanBlocks),
            pass("scan_block_sums", "scan_block_sums", &["params", "block_sums", "cell_start"], Single),
            pass("scan_add", "scan_add", &["params", "block_sums", "cell_start"], Cells),
            pass("bin_scatter", "bin_scatter", &["params", "cell_of", "rank", "cell_start", "sorted"], Particles),
            pass("bin_order", "bin_order", &["params", "cell_start", "sorted", "pos", "pos_sorted"], Cells),
        ];
        let force = pass("lj_force", "lj_force", &["params", "cell_start", "sorted", "pos_sorted", "force"], ForceSlots);
        let (kick_drift, kick) = if f64_state {
            let b = &["params", "step", "force", "pos", "vel", "state64"];
            (
                pass("verlet_kick_drift_f64", "verlet_kick_drift_f64", b, Particles),
                pass("verlet_kick_f64", "verlet_kick_f64", b, Particles),
            )
        } else {
            (
                pass("verlet_kick_drift", "verlet_kick_drift", &["params", "step", "force", "pos", "vel"], Particles),
                pass("verlet_kick", "verlet_kick", &["params", "step", "force", "pos", "vel"], Particles),
            )
        };
        let (motion, step_size) = if adaptive {
            (
                Some(pass("motion_max", "motion_max", &["params", "pos", "vel", "force", "step"], MotionChunks)),
                Some(pass("step_size", "step_size", &["params", "step", "tau_log"], Single)),
            )
        } else {
            (None, None)
        };

        let mut setup = binning.clone();
        setup.push(force);
        setup.extend(motion);

        let mut step = Vec::new();
        step.extend(step_size);
        step.push(kick_drift);
        step.extend(binning.iter().copied());
        step.push(force);
        step.push(kick);
        step.extend(motion);

        let mut sample = Vec::new();
        let mut sample_reads = Vec::new();
        if !adaptive {
            sample.push(Op::Clear("guard"));
            sample.push(pass("motion_max (guard)", "motion_max", &["params", "pos", "vel", "force", "guard"], MotionChunks));
            sample_reads.push("guard");
        }
        if sys.probe.is_some() {
            sample.push(Op::Clear("column_hist"));
            sample.push(Op::Clear("ball_hist"));
            sample.push(Op::Clear("counters"));
            sample.push(pass(
                "depth_histogram",
                "depth_histogram",
                &["params", "pos", "column_hist", "ball_hist", "counters", "surface_partials"],
                Particles,
            ));
            sample.push(pass("sum_partials (surface)", "sum_partials", &["surface_partials", "surface_total"], Single));
            sample_reads.extend(["column_hist", "ball_hist", "counters", "surface_total"]);
        }
        if energy {
            sample.push(pass(
                "energy_terms",
                "energy_terms",
                &["params", "cell_start", "pos_sorted", "vel", "energy_partials"],
                Particles,
            ));
            sample.push(pass("sum_partials (energy)", "sum_partials", &["energy_partials", "energy_total"], Single));
            sample_reads.push("energy_total");
        }
        let clock_reads = if adaptive { vec!["step", "tau_log"] } else { Vec::new() };

        Plan { passes, buffers: b, setup, step, sample, sample_reads, clock_reads }
    }

    pub fn buffer(&self, name: &str) -> Option<&BufferSpec> {
        self.buffers.iter().find(|b| b.name == name)
    }

    pub fn has_pass(&self, label: &str) -> bool {
        self.passes.iter().any(|p| p.label == label)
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
            Op::Pass(i) => {
                let p = &self.passes[*i];
                if p.shader == p.label || p.label.starts_with(&format!("{} ", p.shader)) {
                    p.label.to_string()
                } else {
                    format!("{} ({})", p.label, p.shader)
                }
            }
            Op::Clear(b) => format!("clear {b}"),
        }
    }

    /// The human-readable schedule and buffer list.
    pub fn describe(&self) -> String {
        let mut s = String::new();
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
        s.push_str("buffers:\n");
        for b in &self.buffers {
            let pp = b.per_particle.map(|p| format!("  ({p} B/particle)")).unwrap_or_default();
            s.push_str(&format!("  {:<18} {:>12}{pp}\n", b.name, human_bytes(b.size)));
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
