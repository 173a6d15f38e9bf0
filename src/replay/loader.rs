//! The reader thread and the cache: frames are read in the background, the most recent request
//! first (a seek drops what an older one still queued), and kept in a cache of at most
//! [`Loader::capacity`] frames, least recently used out first. Memory stays bounded: the
//! cache, the frame being read, and the first frame the reader matches ids against.

use std::collections::{HashMap, VecDeque};
use std::sync::mpsc::{self, Receiver, Sender, TryRecvError};
use std::sync::Arc;

use super::frame::{FrameData, Reader};
use crate::error::{Error, Result};

/// The cache holds at most this many bytes of frames (64 bytes a particle)...
pub const CACHE_BYTES: usize = 256 << 20;
/// ...and at most this many frames, at least [`MIN_CACHED`].
pub const MAX_CACHED: usize = 32;
pub const MIN_CACHED: usize = 2;

pub struct Loader {
    tx: Option<Sender<Vec<usize>>>,
    rx: Receiver<(usize, Result<Arc<FrameData>>)>,
    worker: Option<std::thread::JoinHandle<()>>,
    cache: HashMap<usize, Arc<FrameData>>,
    /// Cached frames, least recently used first.
    order: VecDeque<usize>,
    capacity: usize,
    /// The last request's frames not yet back.
    pending: Vec<usize>,
    /// Frames that could not be read, with why.
    failed: HashMap<usize, String>,
    frames: usize,
}

fn worker(reader: Reader, rx: Receiver<Vec<usize>>, tx: Sender<(usize, Result<Arc<FrameData>>)>) {
    let mut queue: VecDeque<usize> = VecDeque::new();
    loop {
        let next = if queue.is_empty() {
            rx.recv().ok()
        } else {
            match rx.try_recv() {
                Ok(q) => Some(q),
                Err(TryRecvError::Empty) => None,
                Err(TryRecvError::Disconnected) => return,
            }
        };
        if let Some(q) = next {
            queue = q.into();
        } else if queue.is_empty() {
            return;
        }
        // Drain to the newest request.
        while let Ok(q) = rx.try_recv() {
            queue = q.into();
        }
        let Some(k) = queue.pop_front() else { continue };
        let r = reader.read(k).map(Arc::new);
        if tx.send((k, r)).is_err() {
            return;
        }
    }
}

impl Loader {
    /// The cache's size for frames of `atoms` particles: [`CACHE_BYTES`] of them, within
    /// [`MIN_CACHED`] and [`MAX_CACHED`] frames.
    pub fn capacity_for(atoms: usize) -> usize {
        (CACHE_BYTES / (64 * atoms.max(1))).clamp(MIN_CACHED, MAX_CACHED)
    }

    /// Starts the reader thread.
    pub fn new(reader: Reader) -> Self {
        let frames = reader.recording().frames.len();
        let capacity = Self::capacity_for(reader.recording().frames[0].atoms);
        let (tx, wrx) = mpsc::channel();
        let (wtx, rx) = mpsc::channel();
        let worker = std::thread::Builder::new()
            .name("crater replay reader".into())
            .spawn(move || worker(reader, wrx, wtx))
            .ok();
        Self {
            tx: Some(tx),
            rx,
            worker,
            cache: HashMap::new(),
            order: VecDeque::new(),
            capacity,
            pending: Vec::new(),
            failed: HashMap::new(),
            frames,
        }
    }

    /// Frames the cache holds at most.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    pub fn cached(&self) -> usize {
        self.cache.len()
    }

    /// Asks for `frames`, first one first; those cached, failed or out of range are left out.
    /// Replaces what an earlier request still has queued.
    pub fn request(&mut self, frames: &[usize]) {
        let want: Vec<usize> = frames
            .iter()
            .copied()
            .filter(|k| *k < self.frames && !self.cache.contains_key(k) && !self.failed.contains_key(k))
            .take(self.capacity.saturating_sub(1).max(1))
            .collect();
        if want.is_empty() || want == self.pending {
            return;
        }
        self.pending = want.clone();
        if let Some(tx) = &self.tx {
            let _ = tx.send(want);
        }
    }

    fn insert(&mut self, k: usize, f: Arc<FrameData>) {
        self.pending.retain(|p| *p != k);
        if self.cache.insert(k, f).is_none() {
            self.order.push_back(k);
        }
        while self.cache.len() > self.capacity {
            if let Some(old) = self.order.pop_front() {
                self.cache.remove(&old);
            }
        }
    }

    /// Takes in what the reader has finished; returns the errors of frames it could not read.
    pub fn poll(&mut self) -> Vec<String> {
        let mut errors = Vec::new();
        while let Ok((k, r)) = self.rx.try_recv() {
            match r {
                Ok(f) => self.insert(k, f),
                Err(e) => {
                    self.pending.retain(|p| *p != k);
                    errors.push(e.to_string());
                    self.failed.insert(k, e.to_string());
                }
            }
        }
        errors
    }

    /// Frame `k` if it is cached (it becomes the most recently used).
    pub fn get(&mut self, k: usize) -> Option<Arc<FrameData>> {
        let f = self.cache.get(&k)?.clone();
        if let Some(i) = self.order.iter().position(|o| *o == k) {
            self.order.remove(i);
            self.order.push_back(k);
        }
        Some(f)
    }

    /// Frame `k`, waiting for the reader if need be.
    pub fn wait_for(&mut self, k: usize) -> Result<Arc<FrameData>> {
        loop {
            if let Some(f) = self.get(k) {
                return Ok(f);
            }
            if let Some(e) = self.failed.get(&k) {
                return Err(Error::Input(e.clone()));
            }
            if !self.pending.contains(&k) {
                let rest: Vec<usize> = std::iter::once(k).chain(self.pending.iter().copied()).collect();
                self.pending.clear();
                self.request(&rest);
            }
            match self.rx.recv() {
                Ok((j, Ok(f))) => self.insert(j, f),
                Ok((j, Err(e))) => {
                    self.pending.retain(|p| *p != j);
                    self.failed.insert(j, e.to_string());
                }
                Err(_) => return Err(Error::Gpu("the replay's reader thread stopped".into())),
            }
        }
    }
}

impl Drop for Loader {
    fn drop(&mut self) {
        self.tx = None;
        // The reader finishes the frame it is reading, then sees the request channel closed.
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}
