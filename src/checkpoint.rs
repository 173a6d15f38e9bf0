//! Checkpoint files: a run's whole state at a sample, written atomically, so that `crater run
//! --resume DIR` continues it with outputs bitwise equal to the uninterrupted run's (on the
//! same adapter; wall times aside).
//!
//! Layout: the line `CRATER-CHECKPOINT 3`, the byte length of a JSON header as 16 hex digits
//! and a newline, the header (the scene's text, origin and overrides, the host's [`RunState`],
//! the step count, the clock, and each buffer's name and length), then each GPU buffer's bytes
//! in the header's order.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::run::RunState;
use crate::sim::SimState;

/// The format's first line. Its number goes up whenever the meaning of a GPU buffer's bytes
/// changes (format 2: the neighbour list's masks and slot list in vec4 groups, `cell_count`
/// zero between binnings; format 3: the list's per-cluster buffers blocked by 8 clusters), so
/// that a checkpoint of another layout is refused, not misread.
const MAGIC: &str = "CRATER-CHECKPOINT 3\n";
const MAGIC_STEM: &str = "CRATER-CHECKPOINT ";
/// The checkpoint's file name in a run's output folder.
pub const FILE: &str = "checkpoint.bin";

/// Where a run's scene came from: the file's text, its origin (for messages) and the `--set`
/// overrides. A checkpoint keeps it, so `crater run --resume` needs nothing else.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Source {
    pub text: String,
    pub origin: String,
    pub overrides: Vec<String>,
}

/// What a checkpoint holds besides the device's buffers.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
struct Header {
    /// What the run must match to be resumed from this checkpoint (a campaign run's inputs;
    /// empty for `crater run`, which resumes from the scene stored here).
    #[serde(default)]
    key: String,
    source: Source,
    /// The interval the run was checkpointed at, µs.
    every_us: f64,
    run: RunState,
    steps: u64,
    time: f64,
    buffers: Vec<(String, u64)>,
}

/// A checkpoint read back.
pub struct Checkpoint {
    /// The inputs a campaign run must match to resume from it (empty for `crater run`).
    pub key: String,
    /// The scene the run was started with.
    pub source: Source,
    /// The interval it was checkpointed at, µs.
    pub every_us: f64,
    pub run: RunState,
    pub sim: SimState,
}

pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(FILE)
}

/// Writes a checkpoint atomically (the previous one stays until the new one is whole).
/// Returns false, writing nothing, when the state holds a non-finite number the header cannot
/// carry (JSON has no NaN); the next checkpoint is tried as usual.
pub fn write(path: &Path, key: &str, source: &Source, every_us: f64, run: &RunState, sim: &SimState) -> Result<bool> {
    let header = Header {
        key: key.to_string(),
        source: source.clone(),
        every_us,
        run: run.clone(),
        steps: sim.steps,
        time: sim.time,
        buffers: sim.buffers.iter().map(|(n, b)| (n.clone(), b.len() as u64)).collect(),
    };
    let json = serde_json::to_vec(&header).map_err(|e| Error::Gpu(format!("encoding the checkpoint: {e}")))?;
    if serde_json::from_slice::<Header>(&json).is_err() {
        return Ok(false);
    }
    let mut bytes = Vec::with_capacity(json.len() + sim.buffers.iter().map(|b| b.1.len()).sum::<usize>() + 64);
    bytes.extend_from_slice(MAGIC.as_bytes());
    bytes.extend_from_slice(format!("{:016x}\n", json.len()).as_bytes());
    bytes.extend_from_slice(&json);
    for (_, b) in &sim.buffers {
        bytes.extend_from_slice(b);
    }
    crate::report::write_atomic(path, &bytes)?;
    Ok(true)
}

/// Reads a checkpoint; a file that is not one, or is cut short, is refused with its path.
pub fn read(path: &Path) -> Result<Checkpoint> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
    let bad = |what: &str| Error::Input(format!("{}: not a crater checkpoint ({what})", path.display()));
    if !bytes.starts_with(MAGIC.as_bytes()) && bytes.starts_with(MAGIC_STEM.as_bytes()) {
        let line = bytes[MAGIC_STEM.len()..].split(|b| *b == b'\n').next().unwrap_or_default();
        return Err(Error::Input(format!(
            "{}: a checkpoint of format {}, written by another version of crater, whose GPU buffers are laid out differently; this version reads format {} (start the run again without --resume)",
            path.display(),
            String::from_utf8_lossy(&line[..line.len().min(16)]),
            MAGIC[MAGIC_STEM.len()..].trim_end()
        )));
    }
    if !bytes.starts_with(MAGIC.as_bytes()) || bytes.len() < MAGIC.len() + 17 {
        return Err(bad("no header"));
    }
    let at = MAGIC.len();
    let len_text = std::str::from_utf8(&bytes[at..at + 16]).map_err(|_| bad("bad header length"))?;
    let len = usize::from_str_radix(len_text, 16).map_err(|_| bad("bad header length"))?;
    let start = at + 17;
    let json = bytes.get(start..start.saturating_add(len)).ok_or_else(|| bad("cut short"))?;
    let h: Header = serde_json::from_slice(json).map_err(|e| bad(&format!("header: {e}")))?;
    let mut off = start + len;
    let mut buffers = Vec::with_capacity(h.buffers.len());
    for (name, n) in &h.buffers {
        let end = off.checked_add(*n as usize).ok_or_else(|| bad("cut short"))?;
        let b = bytes.get(off..end).ok_or_else(|| bad("cut short"))?;
        buffers.push((name.clone(), b.to_vec()));
        off = end;
    }
    if off != bytes.len() {
        return Err(bad("trailing bytes"));
    }
    Ok(Checkpoint {
        key: h.key,
        source: h.source,
        every_us: h.every_us,
        run: h.run,
        sim: SimState { steps: h.steps, time: h.time, buffers },
    })
}
