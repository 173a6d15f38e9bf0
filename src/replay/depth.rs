//! A replay's depth curve and marks: the run's depth.csv and summary.json where the run wrote
//! them; otherwise (a LAMMPS run, frames alone) `crater analyze`'s probe over the frames, on a
//! thread of its own, streamed one frame at a time.

use std::path::Path;
use std::sync::mpsc::{self, Receiver};
use std::sync::Arc;

use super::frame::{analysis_types, Reader};
use super::Recording;
use crate::error::Result;
use crate::interop::analyze::{analyze_frames, AnalyzeSpec};
use crate::interop::lammps::Frame;
use crate::run::{DepthSample, Summary};

/// A moment the run recorded: contact, deepest, settled, a phase's start.
#[derive(Debug, Clone, PartialEq)]
pub struct Mark {
    pub name: String,
    pub time_us: f64,
}

/// The depth curve and where it came from.
#[derive(Debug, Clone, Default)]
pub struct Depth {
    pub samples: Vec<DepthSample>,
    pub marks: Vec<Mark>,
    /// depth.csv, or the analysis of the frames.
    pub source: String,
}

impl Depth {
    /// The sample at `t_us`: the last one at or before it (the first before the first).
    pub fn at(&self, t_us: f64) -> Option<&DepthSample> {
        let k = self.samples.partition_point(|s| s.time_us <= t_us + 1e-9);
        self.samples.get(k.saturating_sub(1))
    }
}

/// The marks of a run: contact (the first sample whose front is at or below the surface),
/// the deepest point and the start of the plateau, and the phases where the run recorded them.
pub fn marks(samples: &[DepthSample], summary: Option<&Summary>) -> Vec<Mark> {
    let mut out = Vec::new();
    let mut push = |name: &str, t: Option<f64>| {
        if let Some(time_us) = t.filter(|t| t.is_finite()) {
            out.push(Mark { name: name.to_string(), time_us });
        }
    };
    let contact = summary
        .and_then(|s| s.phases.and_then(|p| p.contact_us))
        .or_else(|| samples.iter().find(|s| s.front_mm >= 0.0).map(|s| s.time_us));
    push("contact", contact);
    if let Some(p) = summary.and_then(|s| s.phases) {
        push("quasi-steady", p.quasi_steady_us);
        push("inertial", p.inertial_us);
        push("oscillation", p.oscillation_us);
    }
    let deepest = match summary {
        Some(s) => Some(s.max_depth_us),
        None => samples.iter().max_by(|a, b| a.depth_mm.total_cmp(&b.depth_mm)).map(|s| s.time_us),
    };
    push("deepest", deepest);
    push("settled", summary.and_then(|s| s.plateau_from_us));
    out
}

/// The run's own depth.csv and summary.json, if it wrote them.
pub fn from_run(dir: &Path) -> Option<Depth> {
    let text = std::fs::read_to_string(dir.join("depth.csv")).ok()?;
    let samples = crate::report::read_depth_csv(&text)?;
    let summary =
        std::fs::read_to_string(dir.join("summary.json")).ok().and_then(|t| serde_json::from_str::<Summary>(&t).ok());
    let marks = marks(&samples, summary.as_ref());
    Some(Depth { samples, marks, source: format!("{}", dir.join("depth.csv").display()) })
}

/// `crater analyze`'s probe over every frame of the recording (one held at a time).
pub fn analyze(rec: Arc<Recording>) -> Result<Depth> {
    let reader = Reader::new(rec.clone())?;
    let frames = (0..rec.frames.len()).map(|k| {
        reader.atoms(k).map(|a| Frame {
            timestep: a.steps,
            time: Some(a.time_tau),
            types: analysis_types(&a.ball),
            ids: a.ids,
            pos: a.pos,
            vel: None,
        })
    });
    let out = analyze_frames(&rec.scene, frames, &AnalyzeSpec::default(), &rec.source)?;
    let marks = marks(&out.samples, Some(&out.summary));
    Ok(Depth { samples: out.samples, marks, source: "the analysis of the frames (crater analyze's probe)".into() })
}

/// The depth of a recording: its run's files now, or the analysis on a thread (its result
/// through the receiver).
pub enum Pending {
    Ready(Depth),
    Running(Receiver<Result<Depth>>),
}

pub fn start(rec: &Arc<Recording>) -> Pending {
    if let Some(d) = rec.run_dir.as_deref().and_then(from_run) {
        return Pending::Ready(d);
    }
    let (tx, rx) = mpsc::channel();
    let rec = rec.clone();
    let spawned = std::thread::Builder::new().name("crater replay analysis".into()).spawn(move || {
        let _ = tx.send(analyze(rec));
    });
    match spawned {
        Ok(_) => Pending::Running(rx),
        Err(e) => Pending::Ready(Depth { source: format!("no depth curve: {e}"), ..Default::default() }),
    }
}
