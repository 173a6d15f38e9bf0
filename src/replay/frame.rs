//! One recorded frame read and put into crater's frame and units: positions (a, the flags in
//! w as the simulation keeps them), velocities (a/tau), start positions (the first frame's,
//! by atom id) and each particle's neighbour count within 1.5 nearest-neighbour distances
//! (counted here on the CPU, as the force kernels count them on the GPU, so the renderer culls
//! a recorded frame as it culls a live one). Atoms a frame lacks (LAMMPS deletes those that
//! leave a fixed boundary) are left out of it.

use std::collections::HashMap;
use std::io::{BufRead, Read};
use std::path::Path;
use std::sync::Arc;

use super::index::{self, Format, FrameInfo, Length};
use super::Recording;
use crate::error::{Error, Result};
use crate::interop::lammps::{DumpReader, TYPE_BALL, TYPE_PLATE};
use crate::sim::params::{flags, COORD_RADIUS_NN};

/// A frame as the renderer draws it (see the module's notes).
#[derive(Debug, Clone)]
pub struct FrameData {
    pub index: usize,
    pub steps: u64,
    pub time_tau: f64,
    pub pos: Vec<[f32; 4]>,
    pub vel: Vec<[f32; 4]>,
    pub pos0: Vec<[f32; 4]>,
    pub neighbours: Vec<[f32; 4]>,
    /// Atoms of the first frame this one lacks.
    pub lost: usize,
}

impl FrameData {
    /// Bytes the frame holds.
    pub fn bytes(&self) -> usize {
        64 * self.pos.len()
    }
}

/// A frame's atoms as the file gives them, in a and a/tau (shifted into crater's frame).
pub struct Atoms {
    pub steps: u64,
    pub time_tau: f64,
    pub ids: Vec<u64>,
    pub ball: Vec<bool>,
    pub pos: Vec<[f64; 3]>,
    pub vel: Option<Vec<[f64; 3]>>,
}

/// The first frame, that every other is matched against.
struct First {
    ids: Vec<u64>,
    pos: Vec<[f32; 4]>,
    of_id: Option<HashMap<u64, usize>>,
}

/// Reads frames of one recording (each reader thread has its own).
pub struct Reader {
    rec: Arc<Recording>,
    first: Option<First>,
    /// Added to every position so that the first frame is in crater's frame (ball axis at
    /// x = y = 0, the plate's top layer at z = 0), a. Zero for crater's own recordings.
    shift: [f64; 3],
}

/// Per dump unit: a, a/tau and tau.
fn scales(rec: &Recording, length: Length) -> (f64, f64, f64) {
    let u = &rec.setup.units;
    match length {
        Length::A => (1.0, 1.0, 1.0),
        Length::Mm => (1.0 / (u.a_m * 1e3), 1.0 / u.speed_unit_m_s(), u.from_us(1.0)),
    }
}

impl Reader {
    /// A reader of `rec`; its first frame is read now (every frame is matched against it).
    pub fn new(rec: Arc<Recording>) -> Result<Self> {
        let mut r = Self { rec, first: None, shift: [0.0; 3] };
        let a = r.atoms(0)?;
        if !r.rec.crater {
            r.shift = crater_frame_shift(&a, r.rec.setup.info.nn);
        }
        let pos = r.place(&a);
        let of_id = (!a.ids.iter().enumerate().all(|(i, id)| *id == i as u64 + 1))
            .then(|| a.ids.iter().enumerate().map(|(i, id)| (*id, i)).collect());
        r.first = Some(First { ids: a.ids, pos, of_id });
        Ok(r)
    }

    pub fn recording(&self) -> &Arc<Recording> {
        &self.rec
    }

    /// Frame `k`'s atoms, in a and a/tau and crater's frame.
    pub fn atoms(&self, k: usize) -> Result<Atoms> {
        let rec = &self.rec;
        let info = rec.frames.get(k).ok_or_else(|| {
            Error::Input(format!("frame {k} is out of range: the recording has frames 0 to {}", rec.frames.len() - 1))
        })?;
        let path = &rec.files[info.file];
        let mut a = match rec.format {
            Format::Lammps => lammps_atoms(rec, info, path)?,
            Format::Xyz => xyz_atoms(rec, info, path)?,
        };
        if a.ids.len() != info.atoms {
            return Err(Error::Input(format!(
                "{}: the frame at step {} changed since it was indexed ({} atoms, then {}): is a run still writing it?",
                path.display(),
                info.steps,
                a.ids.len(),
                info.atoms
            )));
        }
        for p in &mut a.pos {
            for (x, s) in p.iter_mut().zip(self.shift) {
                *x += s;
            }
        }
        Ok(a)
    }

    fn place(&self, a: &Atoms) -> Vec<[f32; 4]> {
        a.pos
            .iter()
            .zip(&a.ball)
            .map(|(p, b)| [p[0] as f32, p[1] as f32, p[2] as f32, if *b { flags::BALL as f32 } else { 0.0 }])
            .collect()
    }

    /// Frame `k`, ready to draw.
    pub fn read(&self, k: usize) -> Result<FrameData> {
        let a = self.atoms(k)?;
        let first = self.first.as_ref().expect("made in new");
        let path = &self.rec.files[self.rec.frames[k].file];
        let pos0 = if a.ids == first.ids {
            first.pos.clone()
        } else {
            let mut out = Vec::with_capacity(a.ids.len());
            for id in &a.ids {
                let i = match &first.of_id {
                    Some(m) => m.get(id).copied(),
                    None => (*id as usize).checked_sub(1).filter(|i| *i < first.ids.len()),
                };
                let i = i.ok_or_else(|| {
                    Error::Input(format!(
                        "{}: the frame at step {} holds atom {id}, which the first frame lacks: the frames of one run hold the same atoms, from which some may be lost",
                        path.display(),
                        a.steps
                    ))
                })?;
                out.push(first.pos[i]);
            }
            out
        };
        let pos = self.place(&a);
        let vel = match &a.vel {
            Some(v) => v.iter().map(|w| [w[0] as f32, w[1] as f32, w[2] as f32, 0.0]).collect(),
            None => vec![[0.0; 4]; pos.len()],
        };
        let neighbours = neighbour_counts(&pos, (COORD_RADIUS_NN * self.rec.setup.info.nn) as f32);
        let lost = first.ids.len().saturating_sub(pos.len());
        Ok(FrameData { index: k, steps: a.steps, time_tau: a.time_tau, pos, vel, pos0, neighbours, lost })
    }
}

/// The shift that puts a dump's first frame into crater's frame, as `crater analyze` places
/// it (the ball's centre on the axis, the plate's top at z = 0); none when it is within a
/// quarter of `nn` of it already.
fn crater_frame_shift(a: &Atoms, nn: f64) -> [f64; 3] {
    let (mut cx, mut cy, mut nb) = (0.0, 0.0, 0usize);
    let mut top = f64::MIN;
    for (p, b) in a.pos.iter().zip(&a.ball) {
        if *b {
            cx += p[0];
            cy += p[1];
            nb += 1;
        } else {
            top = top.max(p[2]);
        }
    }
    if nb == 0 || top == f64::MIN {
        return [0.0; 3];
    }
    let s = [-cx / nb as f64, -cy / nb as f64, -top];
    if s.iter().all(|v| v.abs() < 0.25 * nn) {
        [0.0; 3]
    } else {
        s
    }
}

fn time_of(rec: &Recording, path: &Path, steps: u64, time: Option<f64>, tscale: f64) -> Result<f64> {
    match (time, rec.dt_tau) {
        (Some(t), _) => Ok(t * tscale),
        (None, Some(dt)) => Ok(steps as f64 * dt),
        (None, None) => Err(Error::Input(format!(
            "{}: the frame at step {steps} has no time (LAMMPS: `dump_modify time yes`): give the time step with --dt",
            path.display()
        ))),
    }
}

fn lammps_atoms(rec: &Recording, info: &FrameInfo, path: &Path) -> Result<Atoms> {
    let input = index::open_at(path, info.offset)?;
    let mut r = DumpReader::new(Box::new(input), path);
    let f = r
        .next_frame()?
        .ok_or_else(|| Error::Input(format!("{}: the frame at step {} is gone", path.display(), info.steps)))?;
    let length = if r.units() == Some("crater_mm") { Length::Mm } else { Length::A };
    let (l, v, t) = scales(rec, length);
    let l = l * rec.length_a;
    let time_tau = time_of(rec, path, f.timestep, f.time, t * rec.time_tau)?;
    Ok(Atoms {
        steps: f.timestep,
        time_tau,
        ball: f.types.iter().map(|t| *t == rec.ball_type).collect(),
        ids: f.ids,
        pos: f.pos.iter().map(|p| [p[0] * l, p[1] * l, p[2] * l]).collect(),
        vel: f.vel.map(|vs| vs.iter().map(|w| [w[0] * v, w[1] * v, w[2] * v]).collect()),
    })
}

/// The columns of an extended XYZ `Properties=` value: what tells the ball from the plate
/// (crater's `body` column, else the species: `Ball`/`Plate` in crater's earlier dumps or a
/// type number), position and velocity.
fn xyz_columns(comment: &str) -> Option<(BodyColumn, usize, Option<usize>)> {
    let props = comment.split_whitespace().find_map(|w| w.strip_prefix("Properties="))?;
    let parts: Vec<&str> = props.split(':').collect();
    let (mut col, mut species, mut body, mut pos, mut velo) = (0usize, None, None, None, None);
    for t in parts.chunks(3) {
        let [name, _, count] = t else { return None };
        let count: usize = count.parse().ok()?;
        match *name {
            "species" | "type" => species = Some(col),
            "body" => body = Some(col),
            "pos" => pos = Some(col),
            "velo" | "vel" | "velocities" => velo = Some(col),
            _ => {}
        }
        col += count;
    }
    let which = match (body, species) {
        (Some(b), _) => BodyColumn::Body(b),
        (None, Some(s)) => BodyColumn::Species(s),
        (None, None) => return None,
    };
    Some((which, pos?, velo))
}

/// Where an extended XYZ line says which body its particle belongs to.
#[derive(Debug, Clone, Copy)]
enum BodyColumn {
    /// crater's `body` column: `ball` or `plate`.
    Body(usize),
    /// The species: `Ball` (crater's dumps before the `body` column) or the ball's type number.
    Species(usize),
}

fn xyz_atoms(rec: &Recording, info: &FrameInfo, path: &Path) -> Result<Atoms> {
    let mut input = index::open_at(path, info.offset)?;
    let bad = |m: String| Error::Input(format!("{}: the frame at step {}: {m}", path.display(), info.steps));
    let mut line = String::new();
    let mut next = |line: &mut String| -> Result<bool> {
        line.clear();
        let n = (&mut input)
            .take(crate::files::DUMP_LINE_MAX_BYTES as u64 + 1)
            .read_line(line)
            .map_err(|e| Error::Input(format!("{}: cannot read the recording: {e}", path.display())))?;
        Ok(n > 0)
    };
    next(&mut line)?;
    next(&mut line)?;
    let comment = line.clone();
    let (which, pos_c, vel_c) =
        xyz_columns(&comment).ok_or_else(|| bad("`Properties=` lacks species:S:1 (or body:S:1) or pos:R:3".into()))?;
    let (time, _, _) = index::xyz_comment(&comment);
    let (l, v, t) = scales(rec, info.length);
    let time_tau = time_of(rec, path, info.steps, time, t)?;
    let n = info.atoms;
    let mut a = Atoms {
        steps: info.steps,
        time_tau,
        ids: (1..=n as u64).collect(),
        ball: Vec::with_capacity(n.min(1 << 16)),
        pos: Vec::with_capacity(n.min(1 << 16)),
        vel: vel_c.map(|_| Vec::with_capacity(n.min(1 << 16))),
    };
    for k in 0..n {
        if !next(&mut line)? {
            return Err(bad(format!("{k} of its {n} atom lines")));
        }
        let w: Vec<&str> = line.split_whitespace().collect();
        let num = |c: usize| w.get(c).and_then(|s| s.parse::<f64>().ok()).filter(|x| x.is_finite());
        let ball = match which {
            BodyColumn::Body(c) => w.get(c).is_some_and(|s| *s == "ball"),
            BodyColumn::Species(c) => {
                let s = w.get(c).copied().unwrap_or("");
                s == "Ball" || s.parse::<u32>().is_ok_and(|t| t == rec.ball_type)
            }
        };
        let mut p = [0.0; 3];
        for (c, x) in p.iter_mut().enumerate() {
            *x = num(pos_c + c).ok_or_else(|| bad(format!("atom line {}: bad coordinate", k + 1)))? * l;
        }
        a.ball.push(ball);
        a.pos.push(p);
        if let (Some(vc), Some(vs)) = (vel_c, a.vel.as_mut()) {
            let mut q = [0.0; 3];
            for (c, x) in q.iter_mut().enumerate() {
                *x = num(vc + c).ok_or_else(|| bad(format!("atom line {}: bad velocity", k + 1)))? * v;
            }
            vs.push(q);
        }
    }
    Ok(a)
}

/// Each particle's neighbours within `r`, in w (x, y, z are 0), through a grid of cells of
/// side `r`.
pub fn neighbour_counts(pos: &[[f32; 4]], r: f32) -> Vec<[f32; 4]> {
    let cell = |p: &[f32; 4]| -> (i32, i32, i32) {
        let c = |x: f32| (x / r).floor().clamp(-1e9, 1e9) as i32;
        (c(p[0]), c(p[1]), c(p[2]))
    };
    let mut grid: HashMap<(i32, i32, i32), Vec<u32>> = HashMap::with_capacity(pos.len() / 2 + 1);
    for (i, p) in pos.iter().enumerate() {
        grid.entry(cell(p)).or_default().push(i as u32);
    }
    let r2 = r * r;
    pos.iter()
        .enumerate()
        .map(|(i, p)| {
            let (x, y, z) = cell(p);
            let mut n = 0u32;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(list) = grid.get(&(x + dx, y + dy, z + dz)) else { continue };
                        for &j in list {
                            let q = &pos[j as usize];
                            let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                            if d2 < r2 && j as usize != i {
                                n += 1;
                            }
                        }
                    }
                }
            }
            [0.0, 0.0, 0.0, n as f32]
        })
        .collect()
}

/// The atom types a recording's frames give the analysis: the ball's and the plate's.
pub fn analysis_types(ball: &[bool]) -> Vec<u32> {
    ball.iter().map(|b| if *b { TYPE_BALL } else { TYPE_PLATE }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn xyz_headers_old_and_new_say_where_the_body_is() {
        // Today's dumps: species the chemical symbol, the body a column of its own after velo.
        let new = "Properties=species:S:1:pos:R:3:velo:R:3:body:S:1:displacement:R:3 Time=0";
        let (which, pos, velo) = xyz_columns(new).unwrap();
        assert!(matches!(which, BodyColumn::Body(7)), "{which:?}");
        assert_eq!((pos, velo), (1, Some(4)));
        // crater's dumps before the body column: species Ball/Plate.
        let old = "Properties=species:S:1:pos:R:3:velo:R:3 Time=0";
        assert!(matches!(xyz_columns(old).unwrap().0, BodyColumn::Species(0)));
        assert!(xyz_columns("Properties=pos:R:3 Time=0").is_none());
    }

    #[test]
    fn neighbour_counts_match_a_direct_count() {
        let mut pos = Vec::new();
        for i in 0..6 {
            for j in 0..5 {
                for k in 0..4 {
                    let jitter = ((i * 7 + j * 3 + k) % 5) as f32 * 0.05;
                    pos.push([i as f32 + jitter, j as f32 * 1.1, k as f32 * 0.9 - 3.0, 0.0]);
                }
            }
        }
        let r = 1.5;
        let got = neighbour_counts(&pos, r);
        for (i, p) in pos.iter().enumerate() {
            let want = pos
                .iter()
                .enumerate()
                .filter(|(j, q)| *j != i && (0..3).map(|c| (p[c] - q[c]).powi(2)).sum::<f32>() < r * r)
                .count();
            assert_eq!(got[i][3] as usize, want, "particle {i}");
        }
        assert!(got.iter().any(|c| c[3] >= 10.0) && got.iter().any(|c| c[3] <= 6.0));
    }
}
