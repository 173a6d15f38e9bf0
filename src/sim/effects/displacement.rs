//! `displacement`: each particle's initial site (`pos0`, 16 B/particle, written once at
//! set-up), for the renderer's `displacement` colour mode and for analysis. No pass.

use crate::sim::plan::{BufferKind, Builder};
use crate::sim::setup::System;

pub fn register(b: &mut Builder<'_>) {
    b.buffer("pos0", 16 * b.sys.n() as u64, BufferKind::Storage, Some(16));
}

pub fn init(buffer: &str, sys: &System) -> Option<Vec<u8>> {
    (buffer == "pos0").then(|| bytemuck::cast_slice(&sys.pos).to_vec())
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

    fn init(&self, buffer: &str, sys: &System) -> Option<Vec<u8>> {
        init(buffer, sys)
    }
}
