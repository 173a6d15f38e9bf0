//! `crater analyze`: crater's depth probe, on the CPU in f64, over the frames of LAMMPS dumps
//! (written by an exported deck or by hand). The probe is the GPU's definition: the same
//! histograms of the axial column and of the ball, the same surface-reference band, and the
//! same [`run::Tracker`] (running median of the floor, contact, the settled rule), so
//! depth.csv and summary.json mean what they mean for `crater run`.

use std::path::Path;

use crate::error::{Error, Result};
use crate::interop::lammps::{Frame, TYPE_BALL};
use crate::run::{self, DepthSample, RunOutcome, StopReason, Tracker};
use crate::scene::Scene;
use crate::sim::depth::ProbeData;
use crate::sim::setup::{self, Setup};
use crate::statistics::{ReplicaRun, ReplicaSet};

/// How a dump's numbers map to crater's frame.
#[derive(Debug, Clone, Copy)]
pub struct AnalyzeSpec {
    /// The ball's atom type (2 in exported decks and the peers' deck).
    pub ball_type: u32,
    /// a per dump length unit: 1 for crater's exported decks, 2^(1/6) for a deck in sigma.
    pub length_a: f64,
    /// tau per dump time unit (1 for exported decks).
    pub time_tau: f64,
    /// The time step, dump time units, for dumps without `ITEM: TIME` (time = step x dt).
    pub dt: Option<f64>,
    /// The replica of the scene that the dump ran (its plate's offset, and so its grid: an atom
    /// that leaves the grid's interior is escaped, as in crater).
    pub replica: u32,
}

impl Default for AnalyzeSpec {
    fn default() -> Self {
        Self { ball_type: TYPE_BALL, length_a: 1.0, time_tau: 1.0, dt: None, replica: 0 }
    }
}

/// Checks the exported deck beside a dump (its folder's data.lmp and in.crater.lmp, when
/// there) against the scene it is analyzed with: the plate's and the ball's masses and bond
/// energies must be the scene's (with one metal all 1), else the dump ran another material
/// and is refused, naming both values. A dump with no deck beside it is not checked.
pub fn check_deck(scene: &Scene, dump: &Path, spec: &AnalyzeSpec) -> Result<()> {
    let dir = if dump.is_dir() { dump.to_path_buf() } else { dump.parent().map(Path::to_path_buf).unwrap_or_default() };
    let dir = if dir.as_os_str().is_empty() { std::path::PathBuf::from(".") } else { dir };
    let Some(deck) = crate::interop::lammps::read_deck_materials(&dir, spec.ball_type)? else {
        return Ok(());
    };
    let b = scene.ball_material().unwrap_or(crate::units::BallMaterial::new(1.0, 1.0, 1.0));
    let metals = format!("{} into {}", scene.projectile.metal.name, scene.target.metal.name);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * b.abs().max(1.0);
    let mut checks = vec![
        ("the plate's mass (type 1)", deck.mass[0], 1.0, crate::interop::lammps::DATA_FILE),
        ("the ball's mass", deck.mass[1], b.mass, crate::interop::lammps::DATA_FILE),
    ];
    let bonds = [
        ("the plate-plate bond energy", 1.0),
        ("the ball-plate bond energy", b.cross_energy),
        ("the ball-ball bond energy", b.energy),
    ];
    for ((what, want), found) in bonds.into_iter().zip(deck.energy) {
        if let Some(found) = found {
            checks.push((what, found, want, crate::interop::lammps::DECK_FILE));
        }
    }
    for (what, found, want, file) in checks {
        if !close(found, want) {
            return Err(Error::Input(format!(
                "{}: {what} is {found}, but the scene {} ({metals}, model.mixing = \"{}\") gives {want}: the dump ran another material; analyze it with the scene it was exported from",
                dir.join(file).display(),
                scene.origin,
                scene.model.mixing_rule().name()
            )));
        }
    }
    Ok(())
}

/// What frame 0 fixes: the shift into crater's frame (the axis through the ball's centre, or
/// at an angle through the point where its path meets the plate, the plate's top layer at z =
/// 0), which particles are ball, the surface-reference band, and the scene's grid interior in
/// crater's frame (None where frame 0 does not fit in it: the dump is of another geometry).
struct Reference {
    shift: [f64; 3],
    ball: Vec<bool>,
    surface_ref: Vec<bool>,
    interior: Option<Interior>,
}

/// The grid's interior, [lo, hi) in crater's frame, a: crater marks a particle that leaves it
/// escaped ([Model](docs/model.md)), and an exported deck's box is this box (LAMMPS drops an
/// atom that leaves it).
#[derive(Debug, Clone, Copy)]
struct Interior {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Interior {
    /// Room for the text dump's rounding (`%.9g`) of a particle that sits on the box's face at
    /// the start, a.
    const SLACK: f64 = 1e-4;

    fn contains(&self, q: [f64; 3]) -> bool {
        (0..3).all(|k| q[k] >= self.lo[k] - Self::SLACK && q[k] < self.hi[k] + Self::SLACK)
    }
}

/// The shift into crater's frame of a state, from its atoms' positions (a) and whether each is
/// the ball's: minus the ball's centre (at an angle, the point where its path meets the plate's
/// top) across, minus the plate's top up.
fn frame_shift(atoms: impl Iterator<Item = ([f64; 3], bool)>, angle_deg: f64) -> [f64; 3] {
    let (mut c, mut n_ball, mut top) = ([0.0f64; 3], 0usize, f64::MIN);
    for (p, b) in atoms {
        if b {
            (0..3).for_each(|k| c[k] += p[k]);
            n_ball += 1;
        } else {
            top = top.max(p[2]);
        }
    }
    let n = n_ball.max(1) as f64;
    let (mut cx, cy, cz) = (c[0] / n, c[1] / n, c[2] / n);
    if angle_deg > 0.0 {
        // At an angle the axis is where the ball's path meets the plate's top.
        cx += (cz - top) * angle_deg.to_radians().tan();
    }
    [-cx, -cy, -top]
}

/// The grid interior of `setup` in crater's frame.
fn interior(setup: &Setup, angle_deg: f64) -> Interior {
    use crate::sim::params::flags;
    let atoms = setup.system.pos.iter().map(|p| ([p[0], p[1], p[2]].map(f64::from), p[3] as u32 & flags::BALL != 0));
    let shift = frame_shift(atoms, angle_deg);
    let g = &setup.system.grid;
    let lo = std::array::from_fn(|k| g.origin[k] + g.cell + shift[k]);
    let hi = std::array::from_fn(|k| g.origin[k] + (g.dims[k] as f64 - 1.0) * g.cell + shift[k]);
    Interior { lo, hi }
}

fn reference(frame: &Frame, spec: &AnalyzeSpec, setup: &Setup, angle_deg: f64, path: &Path) -> Result<Reference> {
    let s = spec.length_a;
    let nn = setup.info.nn;
    let ball: Vec<bool> = frame.types.iter().map(|t| *t == spec.ball_type).collect();
    let n_ball = ball.iter().filter(|b| **b).count();
    if n_ball == 0 || n_ball == ball.len() {
        return Err(Error::Input(format!(
            "{}: the first frame has {n_ball} atoms of the ball's type {} among {}: give the ball's type with --ball-type",
            path.display(),
            spec.ball_type,
            ball.len()
        )));
    }
    let shift = frame_shift(frame.pos.iter().zip(&ball).map(|(p, b)| (p.map(|x| x * s), *b)), angle_deg);
    let at = |p: &[f64; 3]| [p[0] * s + shift[0], p[1] * s + shift[1], p[2] * s + shift[2]];
    let half_width = frame.pos.iter().zip(&ball).filter(|(_, b)| !**b).map(|(p, _)| {
        let q = at(p);
        q[0].abs().max(q[1].abs())
    });
    let half_width = half_width.fold(0.0, f64::max);
    // The top layer (z = 0 in crater's frame, within a quarter of a layer spacing) in the
    // band 70-95% of the half width, as `setup::build` marks it.
    let surface_ref = frame
        .pos
        .iter()
        .zip(&ball)
        .map(|(p, b)| {
            let q = at(p);
            let r = q[0].abs().max(q[1].abs());
            !*b && q[2] > -0.25 * nn && r >= 0.7 * half_width && r <= 0.95 * half_width
        })
        .collect();
    let grid = interior(setup, angle_deg);
    let interior = frame.pos.iter().all(|p| grid.contains(at(p))).then_some(grid);
    Ok(Reference { shift, ball, surface_ref, interior })
}

/// The probe's read-out of one frame, computed as `shaders/depth_histogram.wgsl` does.
/// `index[i]`: frame atom i's position in the first frame (None: the frames hold the same
/// atoms); `lost`: the first frame's atoms this one lacks, counted as escaped (LAMMPS deletes
/// an atom that leaves a fixed boundary, as crater's grid marks one escaped). `escaped[i]`:
/// whether first-frame atom i has left the grid's interior, in this frame or before (crater's
/// own dumps keep such a particle where it flies); an escaped atom is counted and takes no part
/// in the histograms or the surface, as on the GPU.
fn probe(
    setup: &Setup,
    r: &Reference,
    frame: &Frame,
    spec: &AnalyzeSpec,
    index: Option<&[usize]>,
    lost: u32,
    escaped: &mut [bool],
) -> ProbeData {
    let cfg = setup.system.probe.expect("a scene's set-up has a probe");
    let n = cfg.n_hist as usize;
    let columns = cfg.map.map_or(1, |m| m.cells() + 1);
    let axial = cfg.map.map_or(0, |m| m.cells() * n);
    let mut d =
        ProbeData { column_hist: vec![0; n * columns], ball_hist: vec![0; n], escaped: lost, ..Default::default() };
    let r2 = cfg.column_radius * cfg.column_radius;
    for (j, p) in frame.pos.iter().enumerate() {
        let i = index.map_or(j, |ix| ix[j]);
        let x = p[0] * spec.length_a + r.shift[0];
        let y = p[1] * spec.length_a + r.shift[1];
        let z = p[2] * spec.length_a + r.shift[2];
        if let Some(interior) = &r.interior {
            escaped[i] |= !interior.contains([x, y, z]);
        }
        if escaped[i] {
            d.escaped += 1;
            continue;
        }
        let b = ((z - cfg.hist_z0) / cfg.hist_dz).floor().clamp(0.0, (n - 1) as f64) as usize;
        if let Some(c) = cfg.map.and_then(|m| m.cell_of(x as f32, y as f32)) {
            d.column_hist[c * n + b] += 1;
        }
        if x * x + y * y < r2 {
            d.column_hist[axial + b] += 1;
        }
        if r.ball[i] {
            d.ball_hist[b] += 1;
            d.ball_active += 1;
        }
        if r.surface_ref[i] {
            d.surface_sum += z;
            d.surface_count += 1.0;
        }
    }
    d
}

/// The ricochet read from a dump's frames, as `crater run` measures it at its end
/// ([`run::ricochet`]): a ball atom counts when it is away (more than the cutoff above the
/// surface, or lost: LAMMPS drops an atom that leaves crater's grid, where crater marks it
/// escaped) and moving up. A lost atom keeps the velocity of the last frame that held it, as an
/// escaped particle in crater flies on unchanged.
struct Ricochet {
    /// Each first-frame atom's place among the ball's atoms (None: a plate atom).
    slot: Vec<Option<u32>>,
    /// Each ball atom's velocity in the last frame that held it, a/tau.
    last_vel: Vec<[f64; 3]>,
    /// (mass share, momentum share) at the latest frame observed, None where a frame had no
    /// velocities.
    at_judged: Option<(f64, f64)>,
}

impl Ricochet {
    fn new(r: &Reference) -> Self {
        let mut n = 0u32;
        let slot = r
            .ball
            .iter()
            .map(|b| {
                b.then(|| {
                    n += 1;
                    n - 1
                })
            })
            .collect();
        Self { slot, last_vel: vec![[0.0; 3]; n as usize], at_judged: None }
    }

    /// The ricochet of one frame (`index` as for [`probe`]).
    fn observe(
        &mut self,
        frame: &Frame,
        index: Option<&[usize]>,
        r: &Reference,
        spec: &AnalyzeSpec,
        away: &Away<'_>,
        speed: f64,
    ) {
        let Some(vel) = frame.vel.as_ref() else {
            self.at_judged = None;
            return;
        };
        // Every ball atom starts as lost (away, at its last velocity); those the frame holds
        // are then placed.
        let mut state: Vec<(bool, [f64; 3])> = self.last_vel.iter().map(|v| (true, *v)).collect();
        let scale = spec.length_a / spec.time_tau;
        for (j, (p, v)) in frame.pos.iter().zip(vel).enumerate() {
            let i = index.map_or(j, |ix| ix[j]);
            if let Some(k) = self.slot[i] {
                let v = v.map(|c| c * scale);
                let z = p[2] * spec.length_a + r.shift[2];
                self.last_vel[k as usize] = v;
                state[k as usize] = (away.escaped[i] || z > away.surface_z + away.cutoff, v);
            }
        }
        self.at_judged = Some(run::ricochet_of(state, speed));
    }
}

/// What makes a present ball atom away from the plate for the ricochet: escaped (left the
/// grid's interior, by first-frame index), or more than `cutoff` above the surface at
/// `surface_z` (crater's frame, a) that the probe read of the frame.
struct Away<'a> {
    surface_z: f64,
    cutoff: f64,
    escaped: &'a [bool],
}

/// One dump's analysis: a depth sample per frame and the run's summary, as `crater run` gives.
/// The frames are streamed: one is held at a time, besides the first one's ids.
pub fn analyze_frames(
    scene: &Scene,
    frames: impl IntoIterator<Item = Result<Frame>>,
    spec: &AnalyzeSpec,
    path: &Path,
) -> Result<RunOutcome> {
    let started = std::time::Instant::now();
    let setup = setup::build_replica(scene, spec.replica)?;
    let mut frames = frames.into_iter();
    let first = frames.next().ok_or_else(|| Error::Input(format!("{}: no frames", path.display())))??;
    let r = reference(&first, spec, &setup, scene.projectile.angle_deg, path)?;
    let mut escaped = vec![false; first.ids.len()];
    let first_ids = first.ids.clone();
    let mut first_index: Option<std::collections::HashMap<_, usize>> = None;
    let mut tracker = Tracker::new(scene, &setup)?;
    let mut samples: Vec<DepthSample> = Vec::new();
    let mut reason = StopReason::EndTime;
    let mut settled_at: Option<usize> = None;
    let mut ricochet = run::measures_ricochet(scene, &setup).then(|| Ricochet::new(&r));
    for (k, f) in std::iter::once(Ok(first)).chain(frames).enumerate() {
        let f = f?;
        // A frame may lack atoms of the first (lost beyond a fixed boundary: escaped), never
        // hold others.
        let index: Option<Vec<usize>> = if f.ids == first_ids {
            None
        } else {
            let of_id = first_index.get_or_insert_with(|| {
                first_ids.iter().enumerate().map(|(i, id)| (*id, i)).collect::<std::collections::HashMap<_, _>>()
            });
            let ix: Option<Vec<usize>> = f.ids.iter().map(|id| of_id.get(id).copied()).collect();
            match ix {
                Some(ix) if f.ids.len() < first_ids.len() => Some(ix),
                _ => {
                    return Err(Error::Input(format!(
                        "{}: frame {k} (timestep {}) holds atoms the first frame does not ({} against {}); crater analyzes dumps of every atom, from which atoms may only be lost",
                        path.display(),
                        f.timestep,
                        f.ids.len(),
                        first_ids.len()
                    )))
                }
            }
        };
        let lost = first_ids.len().saturating_sub(f.ids.len()) as u32;
        let time = match (f.time, spec.dt) {
            (Some(t), _) => t * spec.time_tau,
            (None, Some(dt)) => f.timestep as f64 * dt * spec.time_tau,
            (None, None) => {
                return Err(Error::Input(format!(
                    "{}: the dump has no `ITEM: TIME` (dump_modify time yes): give the time step with --dt",
                    path.display()
                )))
            }
        };
        let sample = crate::sim::Sample {
            steps: f.timestep,
            time,
            probe: Some(probe(&setup, &r, &f, spec, index.as_deref(), lost, &mut escaped)),
            step_displacement: None,
            effect_reads: Vec::new(),
        };
        samples.push(tracker.observe(&sample)?);
        if settled_at.is_none() {
            // The ricochet of the frame the run is judged at: the last before it settles.
            if let Some(rc) = ricochet.as_mut() {
                let surface_z = tracker.last_depths().map_or(0.0, |(d, _)| d.surface_z);
                let away = Away { surface_z, cutoff: setup.system.cutoff, escaped: &escaped };
                rc.observe(&f, index.as_deref(), &r, spec, &away, setup.info.speed);
            }
            if tracker.stop_reason(f.timestep, time) == Some(StopReason::Settled) {
                settled_at = Some(k);
            }
        }
    }
    // A dump runs on past the plateau (LAMMPS has no settled rule): the run is judged at the
    // first frame crater's rule would have stopped at, and the later frames are kept in
    // depth.csv.
    let last_k = match settled_at {
        Some(k) => {
            reason = StopReason::Settled;
            k
        }
        None => samples.len() - 1,
    };
    let last = samples[last_k].clone();
    let mut summary = run::summarise(scene, &setup, &tracker, &last, reason, started.elapsed().as_secs_f64());
    summary.adapter = format!("LAMMPS dump {} (crater analyze, CPU f64)", path.display());
    summary.effects = Vec::new();
    match ricochet.map(|rc| rc.at_judged) {
        Some(Some((mass, momentum))) => {
            (summary.ricochet_mass_fraction, summary.ricochet_momentum_fraction) = (Some(mass), Some(momentum))
        }
        Some(None) => summary.warnings.push(format!(
            "{}: the scene measures the ricochet (at an angle, or with the floor map), but the dump has no velocities (vx vy vz), so summary.json has none; a deck that crater exports for this scene dumps them",
            path.display()
        )),
        None => {}
    }
    if r.interior.is_none() {
        summary.warnings.push(format!(
            "{}: the first frame has atoms outside the grid of the scene's replica {} (its box, as an exported deck writes it): the dump is of another geometry, so only the atoms it loses count as escaped",
            path.display(),
            spec.replica
        ));
    }
    Ok(RunOutcome { summary, samples, columns: Vec::new(), files: Vec::new() })
}

/// The replica a dump's path names: the number after a `replicas` folder in it (as
/// `crater run` and `crater export lammps` write replica sets, `replicas/NN/`), if any.
pub fn replica_in_path(path: &Path) -> Option<u32> {
    let parts: Vec<_> = path.components().map(|c| c.as_os_str().to_string_lossy().into_owned()).collect();
    let at = parts.iter().rposition(|p| p == "replicas")?;
    parts.get(at + 1)?.parse().ok()
}

/// Several dumps of one scene's replicas (in replica order), analyzed and combined as
/// `crater run` combines replicas.
pub fn analyze_replicas(scene: &Scene, dumps: &[std::path::PathBuf], spec: &AnalyzeSpec) -> Result<ReplicaSet> {
    let mut runs = Vec::new();
    for (k, path) in dumps.iter().enumerate() {
        let spec = AnalyzeSpec { replica: k as u32, ..*spec };
        let out = analyze_frames(scene, crate::interop::lammps::run_frames(path)?, &spec, path)?;
        runs.push(ReplicaRun {
            index: k as u32,
            summary: out.summary.clone(),
            samples: out.samples.clone(),
            outcome: Some(out),
            reused: false,
        });
    }
    let seed = scene.run.seed.unwrap_or(crate::scene::schema::DEFAULT_SEED);
    Ok(crate::statistics::combine(runs, seed, &scene.warnings))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 60-particle copper scene run to 40 µs (`projectile_extra` added to its projectile's
    /// keys): the scene, its set-up and its atoms' LAMMPS types.
    fn small_scene(projectile_extra: &str) -> (Scene, Setup, Vec<u32>) {
        let text = format!(
            "[projectile]\nmetal = \"copper\"\nparticles = 60\nspeed_m_s = 1046\n{projectile_extra}[run]\nstop = \"end_time\"\nend_us = 40\n"
        );
        let scene = Scene::from_toml_str(&text, "<inline>", &[]).unwrap();
        let st = setup::build(&scene).unwrap();
        let (types, _) = crate::interop::lammps::atom_types(&st);
        (scene, st, types)
    }

    #[test]
    fn atoms_lost_at_a_fixed_boundary_count_as_escaped_and_extra_atoms_are_refused() {
        let (scene, st, types) = small_scene("");
        let n = st.system.pos.len();
        let frame = |t: f64, keep: usize| Frame {
            timestep: (t * 100.0) as u64,
            time: Some(t),
            ids: (1..=keep as u64).collect(),
            types: types[..keep].to_vec(),
            pos: st.system.pos[..keep].iter().map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]).collect(),
            vel: None,
        };
        let path = Path::new("synthetic.lammpstrj");
        let frames = vec![Ok(frame(0.0, n)), Ok(frame(0.5, n - 3)), Ok(frame(1.0, n - 5))];
        let out = analyze_frames(&scene, frames, &AnalyzeSpec::default(), path).unwrap();
        let escaped: Vec<u32> = out.samples.iter().map(|s| s.escaped).collect();
        assert_eq!(escaped, [0, 3, 5]);
        // A frame with an atom the first lacks is not a later state of the same run.
        let mut extra = frame(0.5, n);
        extra.ids[0] = n as u64 + 7;
        let e = analyze_frames(&scene, vec![Ok(frame(0.0, n)), Ok(extra)], &AnalyzeSpec::default(), path)
            .unwrap_err()
            .to_string();
        assert!(e.contains("holds atoms the first frame does not") && e.contains("synthetic.lammpstrj"), "{e}");
    }

    #[test]
    fn a_replica_set_s_path_names_its_replica() {
        assert_eq!(replica_in_path(Path::new("out/replicas/03/dumps")), Some(3));
        assert_eq!(replica_in_path(Path::new("deck/replicas/12/dump.lammpstrj")), Some(12));
        assert_eq!(replica_in_path(Path::new("replicas/a/dump.lammpstrj")), None);
        assert_eq!(replica_in_path(Path::new("out/dumps")), None);
    }

    #[test]
    fn a_dump_of_another_geometry_keeps_no_escape_rule_and_says_so() {
        let (scene, st, types) = small_scene("");
        let frame = |far: f64| Frame {
            timestep: 0,
            time: Some(0.0),
            ids: (1..=types.len() as u64 + 1).collect(),
            types: types.iter().copied().chain([1]).collect(),
            // One plate atom more, `far` a beyond the plate's side.
            pos: st.system.pos.iter().map(|p| [p[0], p[1], p[2]].map(f64::from)).chain([[far, 0.0, -1.0]]).collect(),
            vel: None,
        };
        let path = Path::new("wide.lammpstrj");
        let warned = |far: f64| {
            let out = analyze_frames(&scene, vec![Ok(frame(far))], &AnalyzeSpec::default(), path).unwrap();
            assert_eq!(out.samples[0].escaped, 0);
            out.summary.warnings.iter().any(|w| w.contains("wide.lammpstrj") && w.contains("another geometry"))
        };
        // Inside the grid (by a cell's margin beside the plate) it is the scene's geometry.
        let w = st.system.pos.iter().map(|p| p[0] as f64).fold(f64::MIN, f64::max);
        assert!(!warned(w + 1.0));
        assert!(warned(w + 100.0));
    }

    #[test]
    fn at_an_angle_the_ricochet_counts_ball_atoms_above_the_surface_and_lost_ones_moving_up() {
        let (scene, st, types) = small_scene("angle_deg = 30\n");
        let ball: Vec<usize> = (0..types.len()).filter(|i| types[*i] == TYPE_BALL).collect();
        let top = st.system.pos.iter().zip(&types).filter(|(_, t)| **t != TYPE_BALL).map(|(p, _)| p[2] as f64);
        let top = top.fold(f64::MIN, f64::max);
        // Frame 0 as set up. Frame 1: ball atoms a, b and c lifted 10 a above the plate and
        // moving up, d sunk 2 a into the plate and moving up. Frame 2: b and c lost (their
        // last velocities up), a still above and moving up, d as before, e lifted above but
        // moving down. (The rest of the ball, still above the plate, moves down.)
        let (a, b, c, d, e) = (ball[0], ball[1], ball[2], ball[3], ball[4]);
        let up = |i: usize| -> [f64; 3] {
            match i {
                _ if i == a => [0.5, 0.0, 2.0],
                _ if i == b => [0.0, 0.0, 1.0],
                _ if i == c => [0.0, 0.5, 1.0],
                _ if i == d => [0.0, 0.0, 3.0],
                _ => [0.0, 0.0, -1.0],
            }
        };
        let frame = |t: f64, lifted: &[usize], lost: &[usize], with_vel: bool| {
            let keep: Vec<usize> = (0..types.len()).filter(|i| !lost.contains(i)).collect();
            let pos = keep.iter().map(|&i| {
                let p = st.system.pos[i];
                let z = match i {
                    _ if lifted.contains(&i) => top + 10.0,
                    _ if i == d && t > 0.0 => top - 2.0,
                    _ => p[2] as f64,
                };
                [p[0] as f64, p[1] as f64, z]
            });
            let vel = keep.iter().map(|&i| {
                let v = st.system.vel[i];
                if t > 0.0 && [a, b, c, d, e].contains(&i) {
                    up(i)
                } else {
                    [v[0], v[1], v[2]].map(f64::from)
                }
            });
            Frame {
                timestep: (t * 100.0) as u64,
                time: Some(t),
                ids: keep.iter().map(|&i| i as u64 + 1).collect(),
                types: keep.iter().map(|&i| types[i]).collect(),
                pos: pos.collect(),
                vel: with_vel.then(|| vel.collect()),
            }
        };
        let frames = |with_vel: bool| {
            vec![
                Ok(frame(0.0, &[], &[], with_vel)),
                Ok(frame(0.5, &[a, b, c], &[], with_vel)),
                Ok(frame(1.0, &[a, e], &[b, c], with_vel)),
            ]
        };
        let path = Path::new("oblique.lammpstrj");
        let out = analyze_frames(&scene, frames(true), &AnalyzeSpec::default(), path).unwrap();
        let n = ball.len() as f64;
        let mass = out.summary.ricochet_mass_fraction.expect("a ricochet at an angle");
        assert!((mass - 3.0 / n).abs() < 1e-12, "a, b and c of {n}: {mass}");
        let p = (0.5f64 * 0.5 + 0.5 * 0.5 + 4.0 * 4.0).sqrt() / (n * st.info.speed);
        let momentum = out.summary.ricochet_momentum_fraction.unwrap();
        assert!((momentum - p).abs() < 1e-12 * p, "{momentum} against {p}");
        // Without velocities there is no ricochet, and the summary says why.
        let out = analyze_frames(&scene, frames(false), &AnalyzeSpec::default(), path).unwrap();
        assert!(out.summary.ricochet_mass_fraction.is_none() && out.summary.ricochet_momentum_fraction.is_none());
        assert!(out.summary.warnings.iter().any(|w| w.contains("oblique.lammpstrj") && w.contains("no velocities")));
    }
}
