//! Trajectories that OVITO (and LAMMPS tools) read: `crater run|render --dump-every-us T`
//! writes one file per frame, `dump_NNNNN.lammpstrj` (LAMMPS text dump: `id type element x y z
//! vx vy vz`, types as in an exported deck: 1 plate, 2 ball, `element` the body's metal's
//! chemical symbol; `ITEM: UNITS` is `lj` for crater's reduced units, `crater_mm` for mm, m/s
//! and µs) or `dump_NNNNN.xyz` (extended XYZ: `Properties=species:S:1:pos:R:3:velo:R:3:body:S:1`,
//! species the chemical symbol (`scene::symbol`: Cu, Al, Fe; X for a user metal), body `plate`
//! or `ball`, the units in the comment line). An effect may add per-particle columns after these (`sim::effects::DumpColumns`):
//! `displacement` each particle's displacement since the start (`dx dy dz`;
//! `displacement:R:3`), `damage` its count of broken bonds (`broken_bonds`;
//! `broken_bonds:I:1`), in the effects' table order.
//!
//! Positions and velocities are copied on the GPU, in stream order, into a staging buffer at
//! the frame's sample and mapped asynchronously; the run only waits for a frame's copy when
//! the next frame is due (by then long done) or at the end. The text is formatted and
//! written, atomically, on a worker thread while the simulation goes on.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};

use crate::error::{Error, Result};
use crate::interop::lammps::{TYPE_BALL, TYPE_PLATE};
use crate::sim::buffers as buf;
use crate::sim::effects::{self, DumpColumns};
use crate::sim::params::flags;
use crate::sim::setup::Setup;
use crate::sim::Simulation;
use crate::units::Units;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DumpFormat {
    Lammps,
    Xyz,
}

impl std::str::FromStr for DumpFormat {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "lammps" => Ok(Self::Lammps),
            "xyz" => Ok(Self::Xyz),
            _ => Err(format!("`{s}`: expected lammps or xyz")),
        }
    }
}

/// The length unit of a dump: crater's a (velocities a/tau, time tau) or mm (m/s, µs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DumpUnits {
    A,
    Mm,
}

impl std::str::FromStr for DumpUnits {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        match s {
            "a" => Ok(Self::A),
            "mm" => Ok(Self::Mm),
            _ => Err(format!("`{s}`: expected a or mm")),
        }
    }
}

struct Job {
    path: PathBuf,
    steps: u64,
    time: f64,
    pos: Vec<[f32; 4]>,
    vel: Vec<[f32; 4]>,
    extra: Extra,
}

/// What the effects add to a frame: for each effect with dump columns, in table order, its
/// columns and its buffer's bytes (`stride` per particle).
#[derive(Debug, Clone, Default)]
pub struct Extra(pub Vec<(DumpColumns, Vec<u8>)>);

/// Writes dump frames every `every_us` of simulated time (and the run's last state).
pub struct Dumper {
    dir: PathBuf,
    every_us: f64,
    next_us: f64,
    last_us: Option<f64>,
    format: DumpFormat,
    index: u32,
    tx: Option<mpsc::Sender<Job>>,
    worker: Option<std::thread::JoinHandle<Result<Vec<PathBuf>>>>,
    /// Positions then velocities of the frame in flight, and whether its map is done.
    staging: Option<(wgpu::Buffer, Arc<AtomicBool>)>,
    /// The frame in flight: its path, steps and time (tau).
    pending: Option<(PathBuf, u64, f64)>,
    ctx: Option<Arc<crate::gpu::GpuContext>>,
    particles: u64,
    /// The effects' columns of the frame in flight, in the staging buffer's order after the
    /// positions and velocities.
    columns: Vec<DumpColumns>,
}

/// One frame's text (lengths as `units` says; `time_tau` in tau).
#[allow(clippy::too_many_arguments)]
pub fn format_frame(
    format: DumpFormat,
    units: DumpUnits,
    u: &Units,
    steps: u64,
    time_tau: f64,
    pos: &[[f32; 4]],
    vel: &[[f32; 4]],
    extra: &Extra,
    species: [&str; 2],
) -> String {
    // The LAMMPS header's unit style is one word: `lj` for crater's reduced units (what an
    // exported deck runs in), `crater_mm` for mm, m/s and µs.
    let (l, v, t, lu, vu, tu, style) = match units {
        DumpUnits::A => (1.0, 1.0, time_tau, "a", "a/tau", "tau", "lj"),
        DumpUnits::Mm => (u.a_m * 1e3, u.speed_unit_m_s(), u.time_us(time_tau), "mm", "m/s", "us", "crater_mm"),
    };
    let ball = |p: &[f32; 4]| (p[3] as u32 & flags::BALL) != 0;
    // The effects' columns of particle i, after x y z vx vy vz.
    let extra_cols = |i: usize| -> String {
        let mut t = String::new();
        for (c, bytes) in &extra.0 {
            let k = c.stride as usize;
            (c.write)(&pos[i], &bytes[i * k..(i + 1) * k], l, &mut t);
        }
        t
    };
    let lammps_names: String = extra.0.iter().map(|(c, _)| c.lammps).collect();
    let xyz_props: String = extra.0.iter().map(|(c, _)| c.xyz).collect();
    let mut s = String::with_capacity(pos.len() * 96);
    match format {
        DumpFormat::Lammps => {
            let (mut lo, mut hi) = ([f64::MAX; 3], [f64::MIN; 3]);
            for p in pos {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k] as f64 * l);
                    hi[k] = hi[k].max(p[k] as f64 * l);
                }
            }
            let _ = writeln!(s, "ITEM: UNITS\n{style}");
            let _ = writeln!(s, "ITEM: TIME\n{t}\nITEM: TIMESTEP\n{steps}\nITEM: NUMBER OF ATOMS\n{}", pos.len());
            let _ =
                writeln!(s, "ITEM: BOX BOUNDS ss ss ss\n{} {}\n{} {}\n{} {}", lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]);
            let _ = writeln!(s, "ITEM: ATOMS id type element x y z vx vy vz{lammps_names}");
            for (i, (p, w)) in pos.iter().zip(vel).enumerate() {
                let (ty, el) = if ball(p) { (TYPE_BALL, species[1]) } else { (TYPE_PLATE, species[0]) };
                let _ = writeln!(
                    s,
                    "{} {ty} {el} {} {} {} {} {} {}{}",
                    i + 1,
                    p[0] as f64 * l,
                    p[1] as f64 * l,
                    p[2] as f64 * l,
                    w[0] as f64 * v,
                    w[1] as f64 * v,
                    w[2] as f64 * v,
                    extra_cols(i)
                );
            }
        }
        DumpFormat::Xyz => {
            let _ = writeln!(s, "{}", pos.len());
            let _ = writeln!(
                s,
                "Properties=species:S:1:pos:R:3:velo:R:3:body:S:1{xyz_props} Time={t} Step={steps} units=\"length {lu}, velocity {vu}, time {tu}\" pbc=\"F F F\""
            );
            for (i, (p, w)) in pos.iter().zip(vel).enumerate() {
                let (sp, body) = if ball(p) { (species[1], "ball") } else { (species[0], "plate") };
                let _ = writeln!(
                    s,
                    "{sp} {} {} {} {} {} {} {body}{}",
                    p[0] as f64 * l,
                    p[1] as f64 * l,
                    p[2] as f64 * l,
                    w[0] as f64 * v,
                    w[1] as f64 * v,
                    w[2] as f64 * v,
                    extra_cols(i)
                );
            }
        }
    }
    s
}

/// What a run's dumps will take, estimated before it starts from its set-up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DumpEstimate {
    /// Frames per run, at most: one per interval over the run's longest span (end_us, or
    /// max_steps at the largest step), never more than one per sample, plus the last state.
    pub frames: u64,
    /// Bytes of one frame: lines formatted from the initial state, moved and moving so that
    /// their numbers print with all their digits, plus a tenth (a moving particle's numbers
    /// vary in length; measured on the quick scene, the estimate was 7–8% below the files).
    pub bytes_per_frame: u64,
    /// Frames can come no more often than every this many steps; set when the interval asks
    /// for more often than that.
    pub steps_limit: Option<u64>,
}

impl DumpEstimate {
    pub fn bytes(&self) -> u64 {
        self.frames.saturating_mul(self.bytes_per_frame)
    }
}

/// The frames and bytes of one run's dumps every `every_us` (see [`DumpEstimate`]).
pub fn estimate(
    scene: &crate::scene::Scene,
    setup: &Setup,
    every_us: f64,
    format: DumpFormat,
    units: DumpUnits,
) -> DumpEstimate {
    use crate::sim::setup::StepPolicy;
    let u = setup.units;
    let sys = &setup.system;
    let speed = setup.info.speed.max(1e-12);
    let (tau_min, tau_max) = match sys.step {
        StepPolicy::Fixed { tau } => (tau, tau),
        // The smallest step is taken at the impact speed (nothing moves faster).
        StepPolicy::Adaptive { max_displacement, tau_cap } => ((max_displacement / speed).min(tau_cap), tau_cap),
    };
    let span_tau =
        scene.run.end_us.map(|us| u.from_us(us)).unwrap_or(f64::INFINITY).min(scene.run.max_steps as f64 * tau_max);
    let steps = (span_tau / tau_min).ceil().min(scene.run.max_steps as f64).max(1.0);
    // The dumper is asked for a frame this often (see `run::WATCHES_PER_SAMPLE`).
    let every_steps = (sys.sample_every as u64 / crate::run::WATCHES_PER_SAMPLE).max(1) as f64;
    let chances = (steps / every_steps).ceil() + 1.0;
    let intervals = (u.time_us(span_tau) / every_us).floor() + 1.0;
    let frames = intervals.min(chances) + 1.0;
    let steps_limit = (intervals > chances).then_some(every_steps as u64);
    // A sample of lines: the first particles, each moving at the impact speed along all
    // three axes (as many digits as a moving particle's velocity prints with).
    let k = sys.pos.len().min(256);
    // Most particles move slowly, and a small number prints with more digits.
    let v = (speed * 1e-3) as f32 * 0.987_654_3;
    let vel: Vec<[f32; 4]> = vec![[v, -v, v, 0.0]; k];
    // Lattice sites print with few digits; a moved particle's with all of them.
    let pos: Vec<[f32; 4]> =
        sys.pos[..k].iter().map(|p| [p[0] + 0.012_345_7, p[1] - 0.012_345_7, p[2] + 0.012_345_7, p[3]]).collect();
    let extra = Extra::default();
    let sp = setup.info.species;
    let one = format_frame(format, units, &u, 1_000_000, span_tau, &pos, &vel, &extra, sp).len() as f64;
    let none = format_frame(format, units, &u, 1_000_000, span_tau, &pos[..0], &vel[..0], &extra, sp).len() as f64;
    let per_line = (one - none) / k.max(1) as f64;
    // The effects' columns (displacement and damage: up to four more numbers a line).
    let extra_cols: f64 = scene.effects.iter().filter_map(|e| e.descriptor().dump_columns()).map(|c| c.chars).sum();
    let bytes_per_frame = 1.1 * (none + (per_line + extra_cols) * sys.pos.len() as f64);
    DumpEstimate { frames: frames as u64, bytes_per_frame: bytes_per_frame.ceil() as u64, steps_limit }
}

impl Dumper {
    pub fn new(dir: &Path, every_us: f64, format: DumpFormat, units: DumpUnits, setup: &Setup) -> Self {
        let (tx, rx) = mpsc::channel::<Job>();
        let u = setup.units;
        let species = setup.info.species;
        let worker = std::thread::spawn(move || -> Result<Vec<PathBuf>> {
            let mut written = Vec::new();
            for job in rx {
                let text =
                    format_frame(format, units, &u, job.steps, job.time, &job.pos, &job.vel, &job.extra, species);
                crate::files::write_atomic(&job.path, text.as_bytes())?;
                written.push(job.path);
            }
            Ok(written)
        });
        Self {
            dir: dir.to_path_buf(),
            every_us,
            next_us: 0.0,
            last_us: None,
            format,
            index: 0,
            tx: Some(tx),
            worker: Some(worker),
            staging: None,
            pending: None,
            ctx: None,
            particles: 0,
            columns: Vec::new(),
        }
    }

    /// Waits for the frame in flight, if any, and hands it to the writer.
    fn collect(&mut self) -> Result<()> {
        let (Some((path, steps, time)), Some((buf, ready)), Some(ctx)) =
            (self.pending.take(), &self.staging, &self.ctx)
        else {
            return Ok(());
        };
        while !ready.load(Ordering::SeqCst) {
            ctx.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| Error::Gpu(format!("waiting for a dump frame: {e}")))?;
        }
        let n = self.particles as usize;
        let (pos, vel, extra) = {
            let data = buf.slice(..).get_mapped_range().map_err(|e| Error::Gpu(format!("dump map failed: {e:?}")))?;
            let v4 = |a: usize| bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&data[a..a + 16 * n]);
            let mut at = 32 * n;
            let mut extra = Extra::default();
            for c in &self.columns {
                let len = c.stride as usize * n;
                extra.0.push((*c, data[at..at + len].to_vec()));
                at += len;
            }
            (v4(0), v4(16 * n), extra)
        };
        buf.unmap();
        let job = Job { path, steps, time, pos, vel, extra };
        if let Some(tx) = &self.tx {
            if tx.send(job).is_err() {
                return self.finish_error();
            }
        }
        Ok(())
    }

    /// Called by the run's watcher: writes a frame when one is due (and at the end).
    pub fn watch(&mut self, sim: &Simulation, t_us: f64, last: bool) -> Result<()> {
        let due = t_us >= self.next_us || (last && self.last_us != Some(t_us));
        if !due {
            return Ok(());
        }
        // The previous frame's copy finished long ago; hand it on before reusing the buffer.
        self.collect()?;
        let ctx = sim.context().clone();
        let n = sim.n_particles() as u64;
        let (Some(pos), Some(vel)) = (sim.buffer(buf::POS), sim.buffer(buf::VEL)) else {
            return Err(Error::Gpu("the run has no position or velocity buffer to dump".into()));
        };
        // The columns of the run's effects that have them, in table order.
        let columns: Vec<(DumpColumns, &wgpu::Buffer)> = effects::known()
            .iter()
            .filter_map(|e| e.descriptor().dump_columns())
            .filter_map(|c| Some((c, sim.buffer(c.buffer)?)))
            .collect();
        self.particles = n;
        self.columns = columns.iter().map(|(c, _)| *c).collect();
        if self.staging.is_none() {
            let size = 32 * n + columns.iter().map(|(c, _)| c.stride * n).sum::<u64>();
            let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("dump staging"),
                size: size.max(16),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.staging = Some((buf, Arc::new(AtomicBool::new(false))));
        }
        let (buf, ready) = self.staging.as_ref().expect("just made");
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("dump copy") });
        enc.copy_buffer_to_buffer(pos, 0, buf, 0, 16 * n);
        enc.copy_buffer_to_buffer(vel, 0, buf, 16 * n, 16 * n);
        let mut at = 32 * n;
        for (c, src) in &columns {
            enc.copy_buffer_to_buffer(src, 0, buf, at, c.stride * n);
            at += c.stride * n;
        }
        ctx.queue.submit([enc.finish()]);
        ready.store(false, Ordering::SeqCst);
        let flag = ready.clone();
        buf.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            if r.is_ok() {
                flag.store(true, Ordering::SeqCst);
            }
        });
        let ext = match self.format {
            DumpFormat::Lammps => "lammpstrj",
            DumpFormat::Xyz => "xyz",
        };
        let path = self.dir.join(format!("dump_{:05}.{ext}", self.index));
        self.index += 1;
        self.last_us = Some(t_us);
        while self.next_us <= t_us {
            self.next_us += self.every_us.max(1e-9);
        }
        self.pending = Some((path, sim.steps(), sim.time()));
        self.ctx = Some(ctx);
        if last {
            self.collect()?;
        }
        Ok(())
    }

    fn finish_error(&mut self) -> Result<()> {
        self.tx = None;
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(Err(e))) => Err(e),
            _ => Err(Error::Gpu("the dump writer stopped".into())),
        }
    }

    /// Waits for the last frames; the files written.
    pub fn finish(mut self) -> Result<Vec<PathBuf>> {
        self.collect()?;
        self.tx = None;
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(r)) => r,
            _ => Err(Error::Gpu("the dump writer panicked".into())),
        }
    }
}
