//! Frames to files: the target is copied into one of two staging buffers while the previous
//! frame's buffer is read (rows padded to 256 bytes, stripped here), and PNG encoding runs on a
//! worker thread, so the simulation keeps going meanwhile. Finished frames can be assembled
//! into one animated PNG.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::report::write_atomic;

fn padded_row(width: u32) -> u32 {
    let unpadded = 4 * width;
    unpadded.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// Double-buffered read-back of RGBA8 frames.
pub struct FrameReader<M> {
    staging: [wgpu::Buffer; 2],
    ready: [Arc<AtomicBool>; 2],
    next: usize,
    pending: Option<(usize, M)>,
    size: [u32; 2],
}

impl<M> FrameReader<M> {
    pub fn new(ctx: &GpuContext, size: [u32; 2]) -> Self {
        let bytes = padded_row(size[0]) as u64 * size[1] as u64;
        let mk = |i| {
            ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(if i == 0 { "frame staging 0" } else { "frame staging 1" }),
                size: bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        Self {
            staging: [mk(0), mk(1)],
            ready: [Arc::new(AtomicBool::new(false)), Arc::new(AtomicBool::new(false))],
            next: 0,
            pending: None,
            size,
        }
    }

    /// Queues a copy of `target` with its metadata and returns the previously queued frame.
    pub fn push(&mut self, ctx: &GpuContext, target: &wgpu::Texture, meta: M) -> Result<Option<(Vec<u8>, M)>> {
        let done = self.take(ctx)?;
        let i = self.next;
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame copy") });
        enc.copy_texture_to_buffer(
            target.as_image_copy(),
            wgpu::TexelCopyBufferInfo {
                buffer: &self.staging[i],
                layout: wgpu::TexelCopyBufferLayout {
                    offset: 0,
                    bytes_per_row: Some(padded_row(self.size[0])),
                    rows_per_image: Some(self.size[1]),
                },
            },
            wgpu::Extent3d { width: self.size[0], height: self.size[1], depth_or_array_layers: 1 },
        );
        ctx.queue.submit([enc.finish()]);
        self.ready[i].store(false, Ordering::SeqCst);
        let flag = self.ready[i].clone();
        self.staging[i].slice(..).map_async(wgpu::MapMode::Read, move |r| {
            if r.is_ok() {
                flag.store(true, Ordering::SeqCst);
            }
        });
        self.pending = Some((i, meta));
        self.next = 1 - i;
        Ok(done)
    }

    /// Waits for the queued frame, if any, and returns its tightly packed RGBA8 rows.
    pub fn take(&mut self, ctx: &GpuContext) -> Result<Option<(Vec<u8>, M)>> {
        let Some((i, meta)) = self.pending.take() else { return Ok(None) };
        while !self.ready[i].load(Ordering::SeqCst) {
            ctx.device
                .poll(wgpu::PollType::wait_indefinitely())
                .map_err(|e| Error::Gpu(format!("waiting for a frame: {e}")))?;
        }
        let row = padded_row(self.size[0]) as usize;
        let tight = 4 * self.size[0] as usize;
        let mut out = Vec::with_capacity(tight * self.size[1] as usize);
        {
            let data = self.staging[i]
                .slice(..)
                .get_mapped_range()
                .map_err(|e| Error::Gpu(format!("frame map failed: {e:?}")))?;
            for y in 0..self.size[1] as usize {
                out.extend_from_slice(&data[y * row..y * row + tight]);
            }
        }
        self.staging[i].unmap();
        Ok(Some((out, meta)))
    }
}

/// Encodes RGBA8 pixels as a PNG.
pub fn encode_png(rgba: &[u8], size: [u32; 2]) -> Result<Vec<u8>> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, size[0], size[1]);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        // fdeflate's fast mode: on a 1280x720 frame of 500k particles 3 ms instead of the
        // default's 58 ms, for a file of 778 KiB instead of 511 (measured on lavapipe's
        // machine, see performance.md).
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header().map_err(|e| Error::Gpu(format!("PNG encoding: {e}")))?;
        w.write_image_data(rgba).map_err(|e| Error::Gpu(format!("PNG encoding: {e}")))?;
    }
    Ok(bytes)
}

/// Reads a PNG back as RGBA8 (used for the animation and by the golden-image tests).
pub fn decode_png(path: &Path) -> Result<(Vec<u8>, [u32; 2])> {
    let io = |e: std::io::Error| Error::Io { path: path.to_path_buf(), source: e };
    let file = std::fs::File::open(path).map_err(io)?;
    let dec = png::Decoder::new(std::io::BufReader::new(file));
    let mut reader = dec.read_info().map_err(|e| Error::Gpu(format!("{}: {e}", path.display())))?;
    let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
    let info = reader.next_frame(&mut buf).map_err(|e| Error::Gpu(format!("{}: {e}", path.display())))?;
    buf.truncate(info.buffer_size());
    if info.color_type != png::ColorType::Rgba || info.bit_depth != png::BitDepth::Eight {
        return Err(Error::Gpu(format!("{}: not an 8-bit RGBA PNG", path.display())));
    }
    Ok((buf, [info.width, info.height]))
}

/// PNG encoding and writing on a worker thread.
pub struct PngWriter {
    tx: Option<std::sync::mpsc::Sender<(PathBuf, Vec<u8>, [u32; 2])>>,
    worker: Option<std::thread::JoinHandle<Result<Vec<PathBuf>>>>,
}

impl PngWriter {
    pub fn new() -> Self {
        let (tx, rx) = std::sync::mpsc::channel::<(PathBuf, Vec<u8>, [u32; 2])>();
        let worker = std::thread::spawn(move || {
            let mut written = Vec::new();
            for (path, rgba, size) in rx {
                let png = encode_png(&rgba, size)?;
                write_atomic(&path, &png)?;
                written.push(path);
            }
            Ok(written)
        });
        Self { tx: Some(tx), worker: Some(worker) }
    }

    pub fn write(&self, path: PathBuf, rgba: Vec<u8>, size: [u32; 2]) -> Result<()> {
        self.tx
            .as_ref()
            .and_then(|tx| tx.send((path, rgba, size)).ok())
            .ok_or_else(|| Error::Gpu("the PNG writer stopped (an earlier frame failed to write)".into()))
    }

    /// Waits for every queued frame; returns the files written in order.
    pub fn finish(mut self) -> Result<Vec<PathBuf>> {
        drop(self.tx.take());
        match self.worker.take().map(|w| w.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(Error::Gpu("the PNG writer thread panicked".into())),
            None => Ok(Vec::new()),
        }
    }
}

impl Default for PngWriter {
    fn default() -> Self {
        Self::new()
    }
}

/// Assembles PNG frames (same size) into one animated PNG at `fps`, written atomically.
pub fn write_apng(frames: &[PathBuf], out: &Path, fps: u16) -> Result<()> {
    if frames.is_empty() {
        return Ok(());
    }
    let (_, size) = decode_png(&frames[0])?;
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, size[0], size[1]);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        // The frames' fast compression (see encode_png).
        enc.set_compression(png::Compression::Fast);
        let err = |e: png::EncodingError| Error::Gpu(format!("APNG encoding: {e}"));
        enc.set_animated(frames.len() as u32, 0).map_err(err)?;
        enc.set_frame_delay(1, fps.max(1)).map_err(err)?;
        let mut w = enc.write_header().map_err(err)?;
        for f in frames {
            let (rgba, s) = decode_png(f)?;
            if s != size {
                return Err(Error::Gpu(format!("{}: frame size {:?} differs from {:?}", f.display(), s, size)));
            }
            w.write_image_data(&rgba).map_err(err)?;
        }
        w.finish().map_err(err)?;
    }
    write_atomic(out, &bytes)
}
