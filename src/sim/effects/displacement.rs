//! `displacement`: each particle's initial site (`pos0`, 16 B/particle, written once at
//! set-up), for the renderer's `displacement` colour mode, for analysis and as the dumps'
//! `dx dy dz` columns. No pass.

use crate::sim::buffers::Buf;
use crate::sim::plan::{BufferKind, Builder, Drawn};
use crate::sim::setup::System;

/// Its buffer.
pub const POS0: Buf = Buf::named("pos0");

pub fn register(b: &mut Builder<'_>) {
    b.buffer(POS0, 16 * b.sys.n() as u64, BufferKind::Storage, Some(16));
    b.render_input(POS0, Drawn::StartSite);
}

pub fn init(buffer: Buf, sys: &System) -> Option<Vec<u8>> {
    (buffer == POS0).then(|| bytemuck::cast_slice(&sys.pos).to_vec())
}

/// The `displacement` effect's [`super::Descriptor`]: each particle's initial site.
pub struct Displacement;

impl super::Descriptor for Displacement {
    fn name(&self) -> &'static str {
        "displacement"
    }

    fn register(&self, b: &mut Builder<'_>, _partials: u64) {
        register(b)
    }

    fn init(&self, buffer: Buf, sys: &System) -> Option<Vec<u8>> {
        init(buffer, sys)
    }

    fn dump_columns(&self) -> Option<super::DumpColumns> {
        Some(super::DumpColumns {
            buffer: POS0,
            stride: 16,
            lammps: " dx dy dz",
            xyz: ":displacement:R:3",
            chars: 3.0 * 20.0,
            write: dump_displacement,
        })
    }
}

/// A particle's displacement since the start in a dump frame: `dx dy dz`, its position less
/// its initial site (both f32, subtracted in f64).
fn dump_displacement(pos: &[f32; 4], bytes: &[u8], length: f64, out: &mut String) {
    use std::fmt::Write as _;
    let site: [f32; 4] = bytemuck::pod_read_unaligned(&bytes[..16]);
    for k in 0..3 {
        let _ = write!(out, " {}", (pos[k] as f64 - site[k] as f64) * length);
    }
}
