//! Checkpoint files: a run's whole state at a sample, written atomically, so that `crater run
//! --resume DIR` continues it with outputs bitwise equal to the uninterrupted run's (on the
//! same adapter; wall times aside).
//!
//! Layout: the line `CRATER-CHECKPOINT 4`; the byte length of a JSON header as 16 hex digits
//! and a newline; the header's and the state's checksums ([`crate::files::checksum`]) as 16
//! hex digits each, a space between, and a newline; the header (the scene's text, origin and
//! overrides with their hash, the host's [`RunState`], the step count, the clock, and each
//! buffer's name and length); then each GPU buffer's bytes in the header's order.
//!
//! Reading checks, in order: the format line, the header's length against its bound
//! ([`crate::files::CHECKPOINT_HEADER_MAX_BYTES`]) and the file, the header's checksum, the
//! scene hash against the scene text it carries, the buffers' lengths against the file's
//! length, and the state's checksum. An edited or damaged checkpoint is refused (exit 2) naming
//! the part that failed; it is never resumed from.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::run::RunState;
use crate::sim::SimState;

/// The format's first line. Its number goes up whenever the meaning of a GPU buffer's bytes
/// changes (format 2: the neighbour list's masks and slot list in vec4 groups, `cell_count`
/// zero between binnings; format 3: the list's per-cluster buffers blocked by 8 clusters;
/// format 4: checksums of header and state, the scene's hash), so that a checkpoint of another
/// layout is refused, not misread.
const MAGIC: &str = "CRATER-CHECKPOINT 4\n";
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
    /// [`scene_hash`] of `source`, as 16 hex digits.
    scene_hash: String,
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

/// The hash of a scene's text and overrides that a checkpoint's header carries.
pub fn scene_hash(source: &Source) -> u64 {
    let mut bytes = source.text.as_bytes().to_vec();
    for o in &source.overrides {
        bytes.push(0);
        bytes.extend_from_slice(o.as_bytes());
    }
    crate::files::checksum(&bytes)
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
        scene_hash: format!("{:016x}", scene_hash(source)),
        every_us,
        run: run.clone(),
        steps: sim.steps,
        time: sim.time,
        buffers: sim.buffers.iter().map(|(n, b)| (n.clone(), b.len() as u64)).collect(),
    };
    let json = serde_json::to_vec(&header).map_err(|e| Error::Gpu(format!("encoding the checkpoint: {e}")))?;
    if run.uncarried || serde_json::from_slice::<Header>(&json).is_err() {
        return Ok(false);
    }
    let state_len = sim.buffers.iter().map(|b| b.1.len()).sum::<usize>();
    let mut bytes = Vec::with_capacity(json.len() + state_len + 64);
    bytes.extend_from_slice(MAGIC.as_bytes());
    bytes.extend_from_slice(format!("{:016x}\n", json.len()).as_bytes());
    let sums_at = bytes.len();
    bytes.extend_from_slice(&[b'0'; SUMS_LEN]);
    bytes.extend_from_slice(&json);
    let state_at = bytes.len();
    for (_, b) in &sim.buffers {
        bytes.extend_from_slice(b);
    }
    let sums = format!("{:016x} {:016x}\n", crate::files::checksum(&json), crate::files::checksum(&bytes[state_at..]));
    bytes[sums_at..sums_at + SUMS_LEN].copy_from_slice(sums.as_bytes());
    crate::files::write_atomic(path, &bytes)?;
    Ok(true)
}

/// The checksums' line: two 16-digit hex numbers, a space and a newline.
const SUMS_LEN: usize = 34;

/// Reads a checkpoint; a file that is not one, is cut short, edited or damaged is refused with
/// its path and the part that failed.
pub fn read(path: &Path) -> Result<Checkpoint> {
    use std::io::Read;
    let bad = |what: &str| Error::Input(format!("{}: not a usable crater checkpoint ({what})", path.display()));
    let (mut file, file_len) = crate::files::open_input(path, "checkpoint")?;
    let io = |e: std::io::Error| Error::Input(format!("{}: cannot read the checkpoint: {e}", path.display()));
    let mut lead = Vec::with_capacity(MAGIC.len() + 17 + SUMS_LEN);
    (&mut file).take((MAGIC.len() + 17 + SUMS_LEN) as u64).read_to_end(&mut lead).map_err(io)?;
    if !lead.starts_with(MAGIC.as_bytes()) && lead.starts_with(MAGIC_STEM.as_bytes()) {
        let line = lead[MAGIC_STEM.len()..].split(|b| *b == b'\n').next().unwrap_or_default();
        return Err(Error::Input(format!(
            "{}: a checkpoint of format {}, written by another version of crater, whose GPU buffers are laid out differently; this version reads format {} (start the run again without --resume)",
            path.display(),
            String::from_utf8_lossy(&line[..line.len().min(16)]),
            MAGIC[MAGIC_STEM.len()..].trim_end()
        )));
    }
    if !lead.starts_with(MAGIC.as_bytes()) || lead.len() < MAGIC.len() + 17 + SUMS_LEN {
        return Err(bad("no header"));
    }
    let at = MAGIC.len();
    let hex = |b: &[u8], what: &str| {
        std::str::from_utf8(b).ok().and_then(|t| u64::from_str_radix(t, 16).ok()).ok_or_else(|| bad(what))
    };
    let len = hex(&lead[at..at + 16], "bad header length")?;
    let sums = &lead[at + 17..];
    let header_sum = hex(&sums[..16], "bad checksum line")?;
    let state_sum = hex(&sums[17..33], "bad checksum line")?;
    let start = lead.len() as u64;
    if len > crate::files::CHECKPOINT_HEADER_MAX_BYTES || start + len > file_len {
        return Err(bad(&format!("its header length {len} does not fit the file of {file_len} bytes")));
    }
    let mut json = Vec::with_capacity(len as usize);
    (&mut file).take(len).read_to_end(&mut json).map_err(io)?;
    if json.len() as u64 != len {
        return Err(bad("cut short in the header"));
    }
    if crate::files::checksum(&json) != header_sum {
        return Err(bad("the header's checksum does not match: the header was edited or damaged"));
    }
    let h: Header = serde_json::from_slice(&json).map_err(|e| bad(&format!("header: {e}")))?;
    if h.scene_hash != format!("{:016x}", scene_hash(&h.source)) {
        return Err(bad("the scene's hash does not match the scene text it holds"));
    }
    let state_len =
        h.buffers.iter().try_fold(0u64, |s, (_, n)| s.checked_add(*n)).ok_or_else(|| bad("buffer lengths overflow"))?;
    let rest = file_len - start - len;
    if state_len != rest {
        return Err(bad(&format!(
            "the header lists {state_len} bytes of state in {} buffers, the file holds {rest}",
            h.buffers.len()
        )));
    }
    if let Some(free) = crate::sim::setup::available_memory() {
        if state_len > free {
            return Err(bad(&format!("its state of {state_len} bytes is more than the {free} bytes of memory free")));
        }
    }
    let mut sum = crate::files::Checksum::default();
    let mut buffers = Vec::with_capacity(h.buffers.len());
    for (name, n) in &h.buffers {
        let mut b = Vec::with_capacity(*n as usize);
        (&mut file).take(*n).read_to_end(&mut b).map_err(io)?;
        if b.len() as u64 != *n {
            return Err(bad("cut short in the state"));
        }
        sum.update(&b);
        buffers.push((name.clone(), b));
    }
    if sum.finish() != state_sum {
        return Err(bad("the state's checksum does not match: the GPU buffers' bytes were damaged"));
    }
    Ok(Checkpoint {
        key: h.key,
        source: h.source,
        every_us: h.every_us,
        run: h.run,
        sim: SimState { steps: h.steps, time: h.time, buffers },
    })
}
