//! Frames to files: the target is copied into one of two staging buffers while the previous
//! frame's buffer is read (rows padded to 256 bytes, stripped here), and PNG encoding runs on a
//! worker thread, so the simulation keeps going meanwhile. Finished frames can be assembled
//! into one animated PNG.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::gpu::GpuContext;

fn padded_row(width: u32) -> u32 {
    let unpadded = 4 * width;
    unpadded.div_ceil(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT) * wgpu::COPY_BYTES_PER_ROW_ALIGNMENT
}

/// Double-buffered read-back of RGBA8 frames.
pub struct FrameReader<M> {
    staging: [wgpu::Buffer; 2],
    ready: [Arc<AtomicBool>; 2],
    next: usize,
    /// The staging buffer being filled, the submission of its copy, and its metadata.
    pending: Option<(usize, wgpu::SubmissionIndex, M)>,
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
        let submitted = ctx.queue.submit([enc.finish()]);
        self.ready[i].store(false, Ordering::SeqCst);
        let flag = self.ready[i].clone();
        self.staging[i].slice(..).map_async(wgpu::MapMode::Read, move |r| {
            if r.is_ok() {
                flag.store(true, Ordering::SeqCst);
            }
        });
        self.pending = Some((i, submitted, meta));
        self.next = 1 - i;
        Ok(done)
    }

    /// Waits for the queued frame, if any, and returns its tightly packed RGBA8 rows. Only its
    /// own copy is waited for, not the work submitted since (the next frame's drawing, the
    /// simulation's steps).
    pub fn take(&mut self, ctx: &GpuContext) -> Result<Option<(Vec<u8>, M)>> {
        let Some((i, submitted, meta)) = self.pending.take() else { return Ok(None) };
        while !self.ready[i].load(Ordering::SeqCst) {
            ctx.device
                .poll(wgpu::PollType::Wait { submission_index: Some(submitted.clone()), timeout: None })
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
    /// Frames to write: path, RGBA8 and size.
    #[allow(clippy::type_complexity)]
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

/// The animation of a set of frames: `dir/crater.apng` at 12 frames per second when there
/// is more than one frame ([`write_apng`]); its path, or `None` for a single frame.
pub fn write_animation(frames: &[PathBuf], dir: &Path) -> Result<Option<PathBuf>> {
    if frames.len() < 2 {
        return Ok(None);
    }
    let p = dir.join("crater.apng");
    write_apng(frames, &p, 12)?;
    Ok(Some(p))
}

/// Assembles PNG frames (same size and format) into one animated PNG at `fps`, written
/// atomically. The frames' compressed image data is copied, not decoded and encoded again:
/// frame 0's IDAT chunks stay IDAT (the still image for viewers without APNG), the others'
/// become fdAT chunks, each frame behind its fcTL.
pub fn write_apng(frames: &[PathBuf], out: &Path, fps: u16) -> Result<()> {
    if frames.is_empty() {
        return Ok(());
    }
    let mut bytes = Vec::new();
    bytes.extend_from_slice(&PNG_SIGNATURE);
    let mut seq = 0u32;
    let mut header: Option<Vec<u8>> = None;
    for (k, f) in frames.iter().enumerate() {
        let file = std::fs::read(f).map_err(|e| Error::Io { path: f.clone(), source: e })?;
        let (ihdr, idats) = png_parts(&file).map_err(|why| Error::Gpu(format!("{}: {why}", f.display())))?;
        match &header {
            None => {
                push_chunk(&mut bytes, b"IHDR", ihdr);
                let mut actl = Vec::with_capacity(8);
                actl.extend_from_slice(&(frames.len() as u32).to_be_bytes());
                actl.extend_from_slice(&0u32.to_be_bytes()); // loop for ever
                push_chunk(&mut bytes, b"acTL", &actl);
                header = Some(ihdr.to_vec());
            }
            Some(h) if h.as_slice() != ihdr => {
                return Err(Error::Gpu(format!(
                    "{}: frame size or format differs from {}",
                    f.display(),
                    frames[0].display()
                )));
            }
            Some(_) => {}
        }
        let mut fctl = Vec::with_capacity(26);
        fctl.extend_from_slice(&seq.to_be_bytes());
        fctl.extend_from_slice(&ihdr[0..8]); // width, height
        fctl.extend_from_slice(&[0; 8]); // x and y offsets
        fctl.extend_from_slice(&1u16.to_be_bytes());
        fctl.extend_from_slice(&fps.max(1).to_be_bytes());
        fctl.extend_from_slice(&[0, 0]); // dispose: none; blend: source
        push_chunk(&mut bytes, b"fcTL", &fctl);
        seq += 1;
        for data in idats {
            if k == 0 {
                push_chunk(&mut bytes, b"IDAT", data);
            } else {
                let mut fdat = Vec::with_capacity(4 + data.len());
                fdat.extend_from_slice(&seq.to_be_bytes());
                fdat.extend_from_slice(data);
                push_chunk(&mut bytes, b"fdAT", &fdat);
                seq += 1;
            }
        }
    }
    push_chunk(&mut bytes, b"IEND", &[]);
    write_atomic(out, &bytes)
}

const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

fn push_chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let mut crc = crc32fast::Hasher::new();
    crc.update(kind);
    crc.update(data);
    out.extend_from_slice(&crc.finalize().to_be_bytes());
}

/// A PNG file's IHDR data and its IDAT chunks' data, in order (CRCs checked).
fn png_parts(file: &[u8]) -> std::result::Result<(&[u8], Vec<&[u8]>), String> {
    if file.len() < 8 || file[..8] != PNG_SIGNATURE {
        return Err("not a PNG file".into());
    }
    let mut at = 8;
    let (mut ihdr, mut idats) = (None, Vec::new());
    while at + 12 <= file.len() {
        let len = u32::from_be_bytes(file[at..at + 4].try_into().expect("4 bytes")) as usize;
        let kind = &file[at + 4..at + 8];
        let end = at + 8 + len;
        if end + 4 > file.len() {
            return Err(format!("chunk {} runs past the end of the file", String::from_utf8_lossy(kind)));
        }
        let data = &file[at + 8..end];
        let mut crc = crc32fast::Hasher::new();
        crc.update(kind);
        crc.update(data);
        if crc.finalize().to_be_bytes() != file[end..end + 4] {
            return Err(format!("chunk {} has a bad CRC", String::from_utf8_lossy(kind)));
        }
        match kind {
            b"IHDR" if len == 13 => ihdr = Some(data),
            b"IHDR" => return Err("IHDR is not 13 bytes".into()),
            b"IDAT" => idats.push(data),
            b"IEND" => break,
            _ => {}
        }
        at = end + 4;
    }
    match (ihdr, idats.is_empty()) {
        (Some(h), false) => Ok((h, idats)),
        (None, _) => Err("no IHDR chunk".into()),
        (Some(_), true) => Err("no image data (IDAT)".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(size: [u32; 2], seed: u32) -> Vec<u8> {
        (0..4 * size[0] * size[1]).map(|i| (i.wrapping_mul(2654435761u32.wrapping_add(seed)) >> 13) as u8).collect()
    }

    fn write_frames(dir: &Path, frames: &[(Vec<u8>, [u32; 2])]) -> Vec<PathBuf> {
        std::fs::create_dir_all(dir).unwrap();
        frames
            .iter()
            .enumerate()
            .map(|(k, (rgba, size))| {
                let p = dir.join(format!("frame_{k:05}.png"));
                std::fs::write(&p, encode_png(rgba, *size).unwrap()).unwrap();
                p
            })
            .collect()
    }

    #[test]
    fn the_animation_holds_every_frame_unchanged() {
        let dir = std::env::temp_dir().join(format!("crater-apng-{}", std::process::id()));
        let size = [37, 11];
        let originals: Vec<(Vec<u8>, [u32; 2])> = (0..3).map(|k| (frame(size, k), size)).collect();
        let paths = write_frames(&dir, &originals);
        let out = dir.join("crater.apng");
        write_apng(&paths, &out, 12).unwrap();

        let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&out).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let actl = reader.info().animation_control.expect("an animation control chunk");
        assert_eq!((actl.num_frames, actl.num_plays), (3, 0));
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        for (k, (rgba, _)) in originals.iter().enumerate() {
            let info = reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("frame {k}: {e}"));
            assert_eq!((info.width, info.height), (size[0], size[1]));
            assert_eq!(&buf[..info.buffer_size()], rgba.as_slice(), "frame {k} changed");
            let fc = reader.info().frame_control.expect("a frame control chunk");
            assert_eq!((fc.sequence_number > 0) as u32, (k > 0) as u32);
            assert_eq!((fc.delay_num, fc.delay_den), (1, 12));
        }

        // A frame of another size is refused, and nothing is written.
        let other = write_frames(&dir.join("mixed"), &[(frame(size, 0), size), (frame([11, 37], 1), [11, 37])]);
        let bad = dir.join("mixed.apng");
        let e = write_apng(&other, &bad, 12).expect_err("mixed sizes");
        assert!(e.to_string().contains("differs"), "{e}");
        assert!(!bad.exists());
        // Not a PNG.
        std::fs::write(&other[1], b"not a png").unwrap();
        assert!(write_apng(&other, &bad, 12).unwrap_err().to_string().contains("not a PNG"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
