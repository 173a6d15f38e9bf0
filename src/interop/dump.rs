//! Trajectories that OVITO (and LAMMPS tools) read: `crater run|render --dump-every-us T`
//! writes one file per frame, `dump_NNNNN.lammpstrj` (LAMMPS text dump: `id type x y z vx vy
//! vz`, types as in an exported deck: 1 plate, 2 ball; `ITEM: UNITS` is `lj` for crater's
//! reduced units, `crater_mm` for mm, m/s and µs) or `dump_NNNNN.xyz` (extended XYZ:
//! `Properties=species:S:1:pos:R:3:velo:R:3`, species Plate/Ball, the units in the comment
//! line).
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
use crate::interop::lammps::{self, TYPE_BALL, TYPE_PLATE};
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
}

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
    /// Seconds the run waited for read-backs.
    pub readback_s: f64,
}

/// One frame's text (lengths as `units` says; `time_tau` in tau).
pub fn format_frame(format: DumpFormat, units: DumpUnits, u: &Units, steps: u64, time_tau: f64, pos: &[[f32; 4]], vel: &[[f32; 4]]) -> String {
    // The LAMMPS header's unit style is one word: `lj` for crater's reduced units (what an
    // exported deck runs in), `crater_mm` for mm, m/s and µs.
    let (l, v, t, lu, vu, tu, style) = match units {
        DumpUnits::A => (1.0, 1.0, time_tau, "a", "a/tau", "tau", "lj"),
        DumpUnits::Mm => (u.a_m * 1e3, u.speed_unit_m_s(), u.time_us(time_tau), "mm", "m/s", "us", "crater_mm"),
    };
    let ball = |p: &[f32; 4]| (p[3] as u32 & flags::BALL) != 0;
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
            let _ = writeln!(s, "ITEM: BOX BOUNDS ss ss ss\n{} {}\n{} {}\n{} {}", lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]);
            let _ = writeln!(s, "ITEM: ATOMS id type x y z vx vy vz");
            for (i, (p, w)) in pos.iter().zip(vel).enumerate() {
                let ty = if ball(p) { TYPE_BALL } else { TYPE_PLATE };
                let _ = writeln!(
                    s,
                    "{} {ty} {} {} {} {} {} {}",
                    i + 1,
                    p[0] as f64 * l,
                    p[1] as f64 * l,
                    p[2] as f64 * l,
                    w[0] as f64 * v,
                    w[1] as f64 * v,
                    w[2] as f64 * v
                );
            }
        }
        DumpFormat::Xyz => {
            let _ = writeln!(s, "{}", pos.len());
            let _ = writeln!(
                s,
                "Properties=species:S:1:pos:R:3:velo:R:3 Time={t} Step={steps} units=\"length {lu}, velocity {vu}, time {tu}\" pbc=\"F F F\""
            );
            for (p, w) in pos.iter().zip(vel) {
                let _ = writeln!(
                    s,
                    "{} {} {} {} {} {} {}",
                    if ball(p) { "Ball" } else { "Plate" },
                    p[0] as f64 * l,
                    p[1] as f64 * l,
                    p[2] as f64 * l,
                    w[0] as f64 * v,
                    w[1] as f64 * v,
                    w[2] as f64 * v
                );
            }
        }
    }
    s
}

impl Dumper {
    pub fn new(dir: &Path, every_us: f64, format: DumpFormat, units: DumpUnits, setup: &Setup) -> Self {
        let (tx, rx) = mpsc::channel::<Job>();
        let u = setup.units;
        let worker = std::thread::spawn(move || -> Result<Vec<PathBuf>> {
            let mut written = Vec::new();
            for job in rx {
                let text = format_frame(format, units, &u, job.steps, job.time, &job.pos, &job.vel);
                crate::report::write_atomic(&job.path, text.as_bytes())?;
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
            readback_s: 0.0,
        }
    }

    /// Waits for the frame in flight, if any, and hands it to the writer.
    fn collect(&mut self) -> Result<()> {
        let (Some((path, steps, time)), Some((buf, ready)), Some(ctx)) = (self.pending.take(), &self.staging, &self.ctx) else {
            return Ok(());
        };
        let t0 = std::time::Instant::now();
        while !ready.load(Ordering::SeqCst) {
            ctx.device.poll(wgpu::PollType::wait_indefinitely()).map_err(|e| Error::Gpu(format!("waiting for a dump frame: {e}")))?;
        }
        let (pos, vel) = {
            let data = buf.slice(..).get_mapped_range().map_err(|e| Error::Gpu(format!("dump map failed: {e:?}")))?;
            let half = data.len() / 2;
            (bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&data[..half]), bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&data[half..]))
        };
        buf.unmap();
        self.readback_s += t0.elapsed().as_secs_f64();
        let job = Job { path, steps, time, pos, vel };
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
        let (Some(pos), Some(vel)) = (sim.buffer("pos"), sim.buffer("vel")) else {
            return Err(Error::Gpu("the run has no position or velocity buffer to dump".into()));
        };
        if self.staging.is_none() {
            let buf = ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("dump staging"),
                size: 32 * n.max(1),
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.staging = Some((buf, Arc::new(AtomicBool::new(false))));
        }
        let (buf, ready) = self.staging.as_ref().expect("just made");
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("dump copy") });
        enc.copy_buffer_to_buffer(pos, 0, buf, 0, 16 * n);
        enc.copy_buffer_to_buffer(vel, 0, buf, 16 * n, 16 * n);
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

/// The particles and time of a frame read back from a dump written here (for tests and
/// `crater analyze`): LAMMPS dumps through [`lammps::read_dump`].
pub fn read_lammps(path: &Path) -> Result<lammps::Frame> {
    let mut f = lammps::read_dump(path)?;
    Ok(f.remove(0))
}
