//! Playback of a recording: the frame on the GPU (uploaded into buffers of the simulation's
//! layout, which [`Player::particles`] hands to the renderer), the frame wanted next (a seek,
//! a step, or playback), the playback rate, and the seek time. Playback advances one frame at
//! a time from the frame shown (and, in the explorer, drawn), so a reader or a drawing slower
//! than the rate slows it down rather than skipping frames.

use std::sync::Arc;
use std::time::Instant;

use super::frame::{FrameData, Reader};
use super::loader::Loader;
use super::Recording;
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::render::Particles;

/// Frames read ahead of the one shown while playing.
pub const READ_AHEAD: usize = 4;
/// Playback rates offered, frames per second.
pub const RATES: std::ops::RangeInclusive<f64> = 0.5..=60.0;

/// A recorded frame's buffers on the device.
struct Buffers {
    capacity: usize,
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    pos0: wgpu::Buffer,
    neighbours: wgpu::Buffer,
}

impl Buffers {
    fn new(ctx: &GpuContext, n: usize) -> Result<Self> {
        let bytes = 16 * n.max(1) as u64;
        if bytes > ctx.limits.max_storage_buffer_binding_size || bytes > ctx.limits.max_buffer_size {
            return Err(Error::Input(format!(
                "a frame of {n} particles needs buffers of {bytes} bytes; this adapter allows {}",
                ctx.limits.max_storage_buffer_binding_size
            )));
        }
        let buf = |label| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes,
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        Ok(Self {
            capacity: n,
            pos: buf("replay pos"),
            vel: buf("replay vel"),
            pos0: buf("replay pos0"),
            neighbours: buf("replay neighbours"),
        })
    }
}

pub struct Player {
    pub recording: Arc<Recording>,
    loader: Loader,
    buffers: Buffers,
    /// The frame on the GPU: index, steps, time (tau), particles drawn, atoms lost.
    shown: Option<(usize, u64, f64, usize, usize)>,
    /// The frame to show next.
    pub wanted: usize,
    /// Playback rate, frames per second.
    pub rate: f64,
    /// Wait for the wanted frame before drawing (scripted runs and `render --replay`).
    pub blocking: bool,
    carry: f64,
    last_tick: Option<Instant>,
    seek_from: Option<Instant>,
    /// Wall time from asking for a frame not in the cache to its upload, s (the last seek).
    pub last_seek_s: Option<f64>,
    /// Frames shown since the start (each new frame uploaded counts).
    pub uploads: u64,
}

impl Player {
    /// Opens the recording's reader (its first frame is read now) and the device buffers.
    pub fn new(ctx: &GpuContext, recording: Arc<Recording>) -> Result<Self> {
        let reader = Reader::new(recording.clone())?;
        let buffers = Buffers::new(ctx, recording.frames[0].atoms)?;
        Ok(Self {
            loader: Loader::new(reader),
            recording,
            buffers,
            shown: None,
            wanted: 0,
            rate: 10.0,
            blocking: false,
            carry: 0.0,
            last_tick: None,
            seek_from: Some(Instant::now()),
            last_seek_s: None,
            uploads: 0,
        })
    }

    pub fn frames(&self) -> usize {
        self.recording.frames.len()
    }

    pub fn cache_capacity(&self) -> usize {
        self.loader.capacity()
    }

    pub fn cached(&self) -> usize {
        self.loader.cached()
    }

    /// The frame on the GPU, if any yet.
    pub fn shown(&self) -> Option<usize> {
        self.shown.map(|s| s.0)
    }

    pub fn steps(&self) -> u64 {
        self.shown.map_or(self.recording.frames[0].steps, |s| s.1)
    }

    pub fn time_tau(&self) -> f64 {
        self.shown.map(|s| s.2).or_else(|| self.recording.time_tau(0)).unwrap_or(0.0)
    }

    /// Particles in the frame shown, and atoms lost from the first frame.
    pub fn particles_shown(&self) -> (usize, usize) {
        self.shown.map_or((self.recording.frames[0].atoms, 0), |s| (s.3, s.4))
    }

    /// Asks for frame `k` (clamped to the recording).
    pub fn seek(&mut self, k: usize) {
        let k = k.min(self.recording.last());
        if k != self.wanted || self.shown() != Some(k) {
            self.wanted = k;
            self.carry = 0.0;
            self.seek_from = Some(Instant::now());
        }
    }

    /// One frame of the window: takes in what the reader finished, advances playback by the
    /// wall time since the last call (at `rate`, from the frame shown), and uploads the wanted
    /// frame once it is read. Returns whether the last frame was reached while playing, and the
    /// reader's errors.
    pub fn tick(&mut self, ctx: &GpuContext, playing: bool) -> Result<bool> {
        let now = Instant::now();
        let dt = self.last_tick.map_or(0.0, |t| now.duration_since(t).as_secs_f64());
        self.last_tick = Some(now);
        let errors = self.loader.poll();
        let mut at_end = false;
        if playing && self.shown() == Some(self.wanted) {
            // At most one frame on per call: every frame is shown, at `rate` or as fast as
            // they are read and drawn if that is slower.
            self.carry = (self.carry + dt * self.rate.clamp(*RATES.start(), *RATES.end())).min(1.0);
            if self.carry >= 1.0 && self.wanted < self.recording.last() {
                self.carry -= 1.0;
                self.wanted += 1;
            }
            at_end = self.wanted == self.recording.last() && self.shown() == Some(self.wanted);
        }
        if !playing {
            self.carry = 0.0;
        }
        let ahead: Vec<usize> = if playing {
            (self.wanted..=(self.wanted + READ_AHEAD).min(self.recording.last())).collect()
        } else {
            vec![self.wanted]
        };
        if self.shown() != Some(self.wanted) {
            let frame =
                if self.blocking { Some(self.loader.wait_for(self.wanted)?) } else { self.loader.get(self.wanted) };
            match frame {
                Some(f) => self.upload(ctx, &f)?,
                None => self.loader.request(&ahead),
            }
        }
        if playing {
            self.loader.request(&ahead);
        }
        if let Some(e) = errors.into_iter().next() {
            return Err(Error::Input(e));
        }
        Ok(at_end)
    }

    fn upload(&mut self, ctx: &GpuContext, f: &FrameData) -> Result<()> {
        let n = f.pos.len();
        if n > self.buffers.capacity {
            self.buffers = Buffers::new(ctx, n)?;
        }
        let b = &self.buffers;
        let q = &ctx.queue;
        q.write_buffer(&b.pos, 0, bytemuck::cast_slice(&f.pos));
        q.write_buffer(&b.vel, 0, bytemuck::cast_slice(&f.vel));
        q.write_buffer(&b.pos0, 0, bytemuck::cast_slice(&f.pos0));
        q.write_buffer(&b.neighbours, 0, bytemuck::cast_slice(&f.neighbours));
        self.shown = Some((f.index, f.steps, f.time_tau, n, f.lost));
        self.uploads += 1;
        if let Some(t) = self.seek_from.take() {
            self.last_seek_s = Some(t.elapsed().as_secs_f64());
        }
        Ok(())
    }

    /// The frame shown, for the renderer (None before the first upload).
    pub fn particles(&self) -> Option<Particles<'_>> {
        let (_, _, _, n, _) = self.shown?;
        let b = &self.buffers;
        Some(Particles {
            pos: &b.pos,
            vel: &b.vel,
            pos0: Some(&b.pos0),
            damage: None,
            neighbours: Some(&b.neighbours),
            n,
        })
    }
}
