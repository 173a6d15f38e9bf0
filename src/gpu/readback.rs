//! Copying small GPU buffers back to the host: several sources into one staging buffer,
//! one map, one wait. Used on sample steps for reduction results (never for full particle
//! state in a run) and by tests.

use crate::error::{Error, Result};
use crate::gpu::GpuContext;

/// Copies `size` bytes from the start of each source buffer and returns them in order.
pub fn read_buffers(ctx: &GpuContext, sources: &[(&wgpu::Buffer, u64)]) -> Result<Vec<Vec<u8>>> {
    let align = wgpu::COPY_BUFFER_ALIGNMENT;
    let mut offsets = Vec::with_capacity(sources.len());
    let mut total = 0u64;
    for (_, size) in sources {
        offsets.push(total);
        total += size.div_ceil(align) * align;
    }
    let staging = ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback staging"),
        size: total.max(align),
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("readback") });
    for ((buf, size), off) in sources.iter().zip(&offsets) {
        let padded = size.div_ceil(align) * align;
        if padded > 0 {
            enc.copy_buffer_to_buffer(buf, 0, &staging, *off, padded);
        }
    }
    ctx.queue.submit([enc.finish()]);
    read_staging(ctx, &staging, sources.iter().map(|s| s.1).zip(offsets).collect())
}

fn read_staging(ctx: &GpuContext, staging: &wgpu::Buffer, parts: Vec<(u64, u64)>) -> Result<Vec<Vec<u8>>> {
    let slice = staging.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    ctx.wait()?;
    rx.recv()
        .map_err(|e| Error::Gpu(format!("read-back channel closed: {e}")))?
        .map_err(|e| Error::Gpu(format!("buffer map failed: {e}")))?;
    let out = {
        let data = slice.get_mapped_range().map_err(|e| Error::Gpu(format!("mapped range unavailable: {e:?}")))?;
        parts.iter().map(|(size, off)| data[*off as usize..(*off + *size) as usize].to_vec()).collect()
    };
    staging.unmap();
    Ok(out)
}

/// Reads a whole buffer as a vector of `T`.
pub fn read_vec<T: bytemuck::Pod>(ctx: &GpuContext, buf: &wgpu::Buffer, count: usize) -> Result<Vec<T>> {
    let bytes = (count * std::mem::size_of::<T>()) as u64;
    let mut parts = read_buffers(ctx, &[(buf, bytes)])?;
    Ok(bytemuck::pod_collect_to_vec(&parts.remove(0)))
}
