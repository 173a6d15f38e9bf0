//! Files in and out, below every other module: input files opened only when they are regular
//! files and read only up to a stated size, outputs written atomically, an output folder held
//! by one run at a time, and the free space of a folder's filesystem.
//!
//! The size bounds are listed in `docs/outputs.md` ("Input files"). A device, FIFO, socket or
//! folder given where a file is expected is refused before it is opened (opening a FIFO with
//! no writer would block), with its kind named; a file larger than its bound is refused before
//! a byte is read. Every refusal is [`Error::Input`] (exit 2).

use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The most bytes read from a scene file (1 MiB; the bundled scenes are under 4 KiB).
pub const SCENE_MAX_BYTES: u64 = 1 << 20;
/// The most bytes read from a calibration file or a reference curve (16 MiB).
pub const TABLE_MAX_BYTES: u64 = 16 << 20;
/// The longest line read from a LAMMPS dump (64 KiB); dumps are otherwise streamed frame by
/// frame, so their length is not bounded.
pub const DUMP_LINE_MAX_BYTES: usize = 64 << 10;
/// The most bytes read from a checkpoint's JSON header (256 MiB); its buffers are bounded by
/// the file's size and by the memory the host has free.
pub const CHECKPOINT_HEADER_MAX_BYTES: u64 = 256 << 20;

/// What a path that is not a regular file is, in words.
fn kind_of(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "character device";
        }
        if t.is_block_device() {
            return "block device";
        }
        if t.is_socket() {
            return "socket";
        }
    }
    if t.is_dir() {
        "folder"
    } else {
        "special file"
    }
}

/// Opens the input file at `path` (`what` names it in messages: "scene file", "dump", ...) if
/// it is a regular file (symbolic links followed), and returns it with its length. A missing
/// or unreadable file, or one of another kind, is refused as bad input.
pub fn open_input(path: &Path, what: &str) -> Result<(std::fs::File, u64)> {
    let refuse = |m: String| Error::Input(format!("{}: {m}", path.display()));
    let meta = std::fs::metadata(path).map_err(|e| refuse(format!("cannot read the {what}: {e}")))?;
    if !meta.is_file() {
        return Err(refuse(format!("the {what} is a {}, not a regular file", kind_of(&meta.file_type()))));
    }
    let mut opts = std::fs::OpenOptions::new();
    opts.read(true);
    #[cfg(unix)]
    {
        // Should the path be swapped for a FIFO after the check, the open must not block.
        use std::os::unix::fs::OpenOptionsExt;
        opts.custom_flags(libc::O_NONBLOCK);
    }
    let file = opts.open(path).map_err(|e| refuse(format!("cannot read the {what}: {e}")))?;
    let meta = file.metadata().map_err(|e| refuse(format!("cannot read the {what}: {e}")))?;
    if !meta.is_file() {
        return Err(refuse(format!("the {what} is a {}, not a regular file", kind_of(&meta.file_type()))));
    }
    Ok((file, meta.len()))
}

/// Reads at most `max` bytes of the regular file at `path`; a larger file is refused before
/// it is read, naming its size and the bound.
pub fn read_bytes(path: &Path, what: &str, max: u64) -> Result<Vec<u8>> {
    let (file, len) = open_input(path, what)?;
    let too_big = |n: u64| {
        Error::Input(format!(
            "{}: the {what} has {n} bytes, more than the {} read from one (see docs/outputs.md, \"Input files\")",
            path.display(),
            bytes_text(max)
        ))
    };
    if len > max {
        return Err(too_big(len));
    }
    let mut bytes = Vec::with_capacity(len as usize);
    // The file may grow while it is read: never past the bound.
    file.take(max + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::Input(format!("{}: cannot read the {what}: {e}", path.display())))?;
    if bytes.len() as u64 > max {
        return Err(too_big(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_bytes`] for a text file: UTF-8, or refused naming the first bad byte's offset.
pub fn read_text(path: &Path, what: &str, max: u64) -> Result<String> {
    let bytes = read_bytes(path, what, max)?;
    String::from_utf8(bytes).map_err(|e| {
        Error::Input(format!(
            "{}: the {what} is not UTF-8 text (byte {} is not): is it the right file?",
            path.display(),
            e.utf8_error().valid_up_to()
        ))
    })
}

/// `n` bytes in words: 1 MiB, 16 MiB, 3.2 GB.
pub fn bytes_text(n: u64) -> String {
    if n >= 1 << 20 && n.is_multiple_of(1 << 20) && n < 1 << 30 {
        format!("{} MiB", n >> 20)
    } else if n >= 1 << 10 && n.is_multiple_of(1 << 10) && n < 1 << 20 {
        format!("{} KiB", n >> 10)
    } else if n >= 1_000_000_000 {
        format!("{:.1} GB", n as f64 / 1e9)
    } else if n >= 1_000_000 {
        format!("{:.1} MB", n as f64 / 1e6)
    } else {
        format!("{n} bytes")
    }
}

/// Writes `bytes` to `path` through a temporary file and a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |source| Error::Write { path: path.to_path_buf(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// The bytes free to an unprivileged writer on the filesystem holding `dir` (or its nearest
/// existing ancestor); `None` where the platform cannot say.
pub fn free_bytes(dir: &Path) -> Option<u64> {
    let mut p = Some(dir);
    while let Some(d) = p {
        if d.exists() {
            return statvfs_free(if d.as_os_str().is_empty() { Path::new(".") } else { d });
        }
        p = d.parent();
    }
    statvfs_free(Path::new("."))
}

#[cfg(unix)]
fn statvfs_free(dir: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).ok()?;
    let mut s: libc::statvfs = unsafe { std::mem::zeroed() };
    // SAFETY: `c` is a NUL-terminated path and `s` a statvfs the call fills.
    if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
        return None;
    }
    Some((s.f_bavail as u64).saturating_mul(s.f_frsize as u64))
}

#[cfg(not(unix))]
fn statvfs_free(_dir: &Path) -> Option<u64> {
    None
}

static INTERRUPTED: std::sync::atomic::AtomicI32 = std::sync::atomic::AtomicI32::new(0);

/// The signal (SIGINT or SIGTERM) that asked this process to stop, once one has; the run loop
/// checks it at every sample and ends the run with [`Error::Interrupted`], so that the command
/// removes the folders it created and left empty. Zero while none has.
pub fn interrupted() -> i32 {
    INTERRUPTED.load(std::sync::atomic::Ordering::Relaxed)
}

#[cfg(unix)]
extern "C" fn on_signal(sig: libc::c_int) {
    // A second signal stops the process at once, as if no handler were there.
    if INTERRUPTED.swap(sig, std::sync::atomic::Ordering::Relaxed) != 0 {
        // SAFETY: signal and raise are async-signal-safe.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
    }
}

/// Makes SIGINT and SIGTERM end the run at its next sample (see [`interrupted`]); a second
/// one ends the process at once. Commands that run simulations call it; the explorer does not.
pub fn stop_at_next_sample_on_signal() {
    #[cfg(unix)]
    // SAFETY: the handler only stores to an atomic, or restores the default and re-raises.
    unsafe {
        let h = on_signal as extern "C" fn(libc::c_int) as libc::sighandler_t;
        libc::signal(libc::SIGINT, h);
        libc::signal(libc::SIGTERM, h);
    }
}

/// The lock file that marks an output folder as a running command's.
pub const LOCK_FILE: &str = ".crater.lock";

/// An output folder held by this process: an OS lock on `DIR/.crater.lock`, which holds the
/// holder's PID and command. The lock goes with the process (a run killed with SIGKILL leaves
/// the file, but not the lock, so it never blocks the next run); dropping the guard releases
/// it and removes the file.
pub struct FolderLock {
    file: std::fs::File,
    path: PathBuf,
}

impl FolderLock {
    /// Takes `dir`'s lock (the folder must exist). A folder another live process holds is
    /// refused as bad input (exit 2), naming the holder's PID and command.
    pub fn take(dir: &Path, command: &str) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let io = |source| Error::Write { path: path.clone(), source };
        // A holder that ends removes its file between another's open and lock; the lock then
        // sits on a removed file, and the next try opens the new one. A few tries settle it.
        for _ in 0..8 {
            let mut file = std::fs::OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) if !same_file(&file, &path) => continue,
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    let mut holder = String::new();
                    let _ = (&file).take(4096).read_to_string(&mut holder);
                    let holder = holder.trim();
                    return Err(Error::Input(format!(
                        "{}: the folder is in use by another crater process ({}); wait for it to finish, or give another --out",
                        dir.display(),
                        if holder.is_empty() { "its PID is not written yet".to_string() } else { holder.replace('\n', ", ") }
                    )));
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
            }
            file.set_len(0).map_err(io)?;
            file.write_all(format!("pid {}\ncommand {command}\n", std::process::id()).as_bytes()).map_err(io)?;
            return Ok(FolderLock { file, path });
        }
        Err(Error::Input(format!(
            "{}: the folder's lock file kept changing while it was taken; is another crater process starting there?",
            dir.display()
        )))
    }
}

/// Whether the open `file` is still the one at `path` (not removed or replaced since).
fn same_file(file: &std::fs::File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

impl FolderLock {
    /// Removes the lock file now (the lock itself holds until the guard is dropped), so that
    /// a folder the command created can be removed while it still runs.
    pub fn remove_file(&self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // Removed while still locked, so no other process can take a lock on the old file
        // and then see it vanish.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// A 64-bit checksum of `bytes` ([`Checksum`] in one call).
pub fn checksum(bytes: &[u8]) -> u64 {
    let mut c = Checksum::default();
    c.update(bytes);
    c.finish()
}

/// A running 64-bit checksum: each 8-byte word is mixed in by a bijection of the running
/// value, so a change to any one word (any one byte) always changes the sum, and the length
/// is mixed in last. Fed in pieces, it gives what one call over their concatenation gives.
#[derive(Debug, Clone)]
pub struct Checksum {
    h: u64,
    len: u64,
    pending: [u8; 8],
    npending: usize,
}

impl Default for Checksum {
    fn default() -> Self {
        Checksum { h: 0xCBF2_9CE4_8422_2325, len: 0, pending: [0; 8], npending: 0 }
    }
}

impl Checksum {
    const K: u64 = 0x9E37_79B9_7F4A_7C15;

    fn word(&mut self, w: [u8; 8]) {
        self.h = (self.h ^ u64::from_le_bytes(w)).wrapping_mul(Self::K).rotate_left(29);
    }

    pub fn update(&mut self, mut bytes: &[u8]) {
        self.len += bytes.len() as u64;
        if self.npending > 0 {
            let take = (8 - self.npending).min(bytes.len());
            self.pending[self.npending..self.npending + take].copy_from_slice(&bytes[..take]);
            self.npending += take;
            bytes = &bytes[take..];
            if self.npending < 8 {
                return;
            }
            self.word(self.pending);
            self.npending = 0;
        }
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            let mut w = [0u8; 8];
            w.copy_from_slice(c);
            self.word(w);
        }
        let rest = chunks.remainder();
        self.pending[..rest.len()].copy_from_slice(rest);
        self.npending = rest.len();
    }

    pub fn finish(mut self) -> u64 {
        if self.npending > 0 {
            let mut w = [0u8; 8];
            w[..self.npending].copy_from_slice(&self.pending[..self.npending]);
            self.word(w);
        }
        let h = (self.h ^ self.len).wrapping_mul(Self::K);
        h ^ (h >> 31)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fifo_a_device_and_a_folder_are_refused_by_kind_without_blocking() {
        let dir = std::env::temp_dir().join(format!("crater-files-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("f");
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        for (p, kind) in
            [(fifo.as_path(), "FIFO"), (Path::new("/dev/zero"), "character device"), (dir.as_path(), "folder")]
        {
            let e = read_text(p, "scene file", SCENE_MAX_BYTES).unwrap_err().to_string();
            assert!(e.contains(kind) && e.contains("not a regular file"), "{e}");
        }
        let big = dir.join("big");
        std::fs::write(&big, vec![b'x'; 2000]).unwrap();
        let e = read_text(&big, "scene file", 1000).unwrap_err().to_string();
        assert!(e.contains("2000 bytes"), "{e}");
        std::fs::write(&big, [b'a', 0xff, b'b']).unwrap();
        let e = read_text(&big, "scene file", 1000).unwrap_err().to_string();
        assert!(e.contains("not UTF-8") && e.contains("byte 1"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_checksum_sees_every_single_byte_flip() {
        let base: Vec<u8> = (0..203u32).map(|i| (i * 37 % 251) as u8).collect();
        let h = checksum(&base);
        for i in 0..base.len() {
            for bit in [0x01u8, 0x80] {
                let mut b = base.clone();
                b[i] ^= bit;
                assert_ne!(checksum(&b), h, "byte {i}");
            }
        }
        assert_ne!(checksum(&base[..202]), h);
        let mut c = Checksum::default();
        for piece in base.chunks(5) {
            c.update(piece);
        }
        assert_eq!(c.finish(), h);
    }

    #[test]
    fn a_held_folder_is_refused_and_freed_with_its_guard() {
        let dir = std::env::temp_dir().join(format!("crater-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let held = FolderLock::take(&dir, "crater run a").unwrap();
        let e = FolderLock::take(&dir, "crater run b").err().unwrap().to_string();
        assert!(
            e.contains("in use") && e.contains(&format!("pid {}", std::process::id())) && e.contains("crater run a"),
            "{e}"
        );
        drop(held);
        assert!(!dir.join(LOCK_FILE).exists());
        drop(FolderLock::take(&dir, "crater run b").unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
