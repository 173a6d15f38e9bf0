//! The explorer on a recording: the same camera, view settings, overlay, captures and plots as
//! a live run, with a timeline in place of the simulation's controls. The frames come from a
//! [`Player`]; the depth curve from the run's depth.csv, or from the analysis of the frames
//! (on a thread, taken in when it is done).

use std::path::PathBuf;
use std::sync::Arc;

use super::state::{Explorer, Run};
use crate::error::{Error, Result};
use crate::gpu::GpuContext;
use crate::replay::depth::Pending;
use crate::replay::{Player, Recording};
use crate::run::DepthSample;

impl Explorer {
    /// An explorer playing `rec` back, paused on its first frame (read before this returns).
    pub fn replay(ctx: Arc<GpuContext>, rec: Arc<Recording>, out_dir: PathBuf) -> Result<Self> {
        let origin = rec.scene_path.display().to_string();
        let text = crate::scene::read_scene_text(&rec.scene_path).unwrap_or_default();
        let mut player = Player::new(&ctx, rec.clone())?;
        player.blocking = true;
        player.tick(&ctx, false)?;
        player.blocking = false;
        let first = DepthSample { time_us: rec.time_us(0).unwrap_or(0.0), ..Default::default() };
        let scene = (rec.scene.clone(), rec.setup.clone());
        let mut ex =
            Self::assemble(ctx, text, origin, Vec::new(), out_dir, scene, Run::Replay(Box::new(player)), first);
        ex.playing = false;
        ex.params = super::params::SceneParams::from_scene(&ex.scene);
        ex.status = rec.warnings.first().cloned();
        match crate::replay::depth::start(&rec) {
            Pending::Ready(d) => ex.take_depth(Ok(d)),
            Pending::Running(rx) => {
                ex.depth_source = None;
                ex.depth_pending = Some(rx);
            }
        }
        Ok(ex)
    }

    pub fn is_replay(&self) -> bool {
        matches!(self.run, Run::Replay(_))
    }

    pub fn player(&self) -> Option<&Player> {
        match &self.run {
            Run::Replay(p) => Some(p),
            Run::Live { .. } => None,
        }
    }

    pub fn player_mut(&mut self) -> Option<&mut Player> {
        match &mut self.run {
            Run::Replay(p) => Some(p),
            Run::Live { .. } => None,
        }
    }

    /// Asks for recorded frame `k` (a replay; shown once it is read).
    pub fn seek(&mut self, k: usize) {
        if let Some(p) = self.player_mut() {
            p.seek(k);
        }
    }

    /// Waits for the depth analysis, if one is running (scripts and tests).
    pub fn wait_for_depth(&mut self) {
        if let Some(rx) = self.depth_pending.take() {
            let r = rx.recv().unwrap_or_else(|_| Err(Error::Gpu("the depth analysis stopped".into())));
            self.take_depth(r);
        }
    }

    fn take_depth(&mut self, r: Result<crate::replay::Depth>) {
        match r {
            Ok(d) if !d.samples.is_empty() => {
                self.samples = d.samples;
                self.marks = d.marks;
                self.depth_source = Some(d.source);
            }
            Ok(d) => self.depth_source = Some(d.source),
            Err(e) => {
                self.depth_source = Some("none: the analysis of the frames failed".into());
                self.error = Some(e.to_string());
            }
        }
    }

    /// `delta` recorded frames on from the one wanted (pauses first).
    pub(super) fn replay_step(&mut self, delta: i64) {
        self.playing = false;
        if let Some(p) = self.player_mut() {
            let k = (p.wanted as i64 + delta).clamp(0, p.frames() as i64 - 1) as usize;
            p.seek(k);
        }
    }

    /// A replay's frame: the analysis taken in when done, playback, and a frame of the
    /// recording in progress when a new recorded frame is shown.
    pub(super) fn tick_replay(&mut self) {
        if let Some(rx) = &self.depth_pending {
            if let Ok(r) = rx.try_recv() {
                self.depth_pending = None;
                self.take_depth(r);
            }
        }
        // The next frame only once this one has been drawn: every frame is seen.
        let playing = self.playing && self.shown_is_drawn();
        let ctx = self.context().clone();
        let Some(p) = self.player_mut() else { return };
        let before = p.uploads;
        let r = p.tick(&ctx, playing);
        let shown_new = p.uploads != before;
        match r {
            Ok(true) => {
                self.playing = false;
                self.status = Some("the end of the recording: paused".into());
            }
            Ok(false) => {}
            Err(e) => {
                self.playing = false;
                self.error = Some(e.to_string());
            }
        }
        if shown_new && self.is_recording() {
            if let Err(e) = self.record_frame() {
                self.error = Some(e.to_string());
            }
        }
    }
}
