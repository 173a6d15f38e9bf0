//! The frames of a recording, found without parsing their atoms: each file is read once, line
//! by line, and each frame's offset, step, time, unit style and atom count are kept (40 bytes
//! a frame). The atom lines are only counted, so a truncated frame is found here, and no count
//! a header claims is ever allocated.

use std::io::{BufRead, Read, Seek};
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::files::DUMP_LINE_MAX_BYTES;

/// The format of a recording's files.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// LAMMPS text dumps (`ITEM: ...` headers), crater's or LAMMPS's own.
    Lammps,
    /// Extended XYZ (crater's `--dump-format xyz`).
    Xyz,
}

/// The length unit of a recording's numbers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Length {
    /// crater's reduced units (LAMMPS `lj`): a, a/tau, tau.
    A,
    /// mm, m/s and µs (crater's `--dump-units mm`).
    Mm,
}

/// Where one frame is and what its header says.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameInfo {
    /// Index into the recording's files.
    pub file: usize,
    /// Byte offset of the frame's first line in its file.
    pub offset: u64,
    pub steps: u64,
    /// The frame's time in the dump's own unit (tau or µs), if the header gives one.
    pub time: Option<f64>,
    pub atoms: usize,
    pub length: Length,
}

/// A frame whose atom lines end early.
#[derive(Debug, Clone, PartialEq)]
pub struct Truncated {
    pub file: PathBuf,
    pub steps: u64,
    pub lines: usize,
    pub atoms: usize,
}

/// Reads lines within [`DUMP_LINE_MAX_BYTES`], keeping the byte offset.
struct Lines<R> {
    input: R,
    path: PathBuf,
    offset: u64,
    line: usize,
    buf: Vec<u8>,
}

impl<R: BufRead> Lines<R> {
    /// The next line (its offset and text, without the newline), or None at the end.
    fn next(&mut self) -> Result<Option<(u64, &str)>> {
        self.buf.clear();
        let n = (&mut self.input)
            .take(DUMP_LINE_MAX_BYTES as u64 + 1)
            .read_until(b'\n', &mut self.buf)
            .map_err(|e| Error::Input(format!("{}: cannot read the recording: {e}", self.path.display())))?;
        if n == 0 {
            return Ok(None);
        }
        let at = self.offset;
        self.offset += n as u64;
        self.line += 1;
        if self.buf.len() > DUMP_LINE_MAX_BYTES && self.buf.last() != Some(&b'\n') {
            return Err(self.bad(format!("a line longer than {DUMP_LINE_MAX_BYTES} bytes: not a dump")));
        }
        let text =
            std::str::from_utf8(&self.buf).map_err(|_| self.bad("the line is not UTF-8 text: not a dump".into()))?;
        Ok(Some((at, text.trim_end_matches(['\n', '\r']))))
    }

    fn bad(&self, m: String) -> Error {
        Error::Input(format!("{}:{}: {m}", self.path.display(), self.line))
    }

    fn number(&mut self, what: &str) -> Result<f64> {
        let v = match self.next()? {
            Some((_, l)) => l.split_whitespace().next().and_then(|w| w.parse::<f64>().ok()),
            None => None,
        };
        v.filter(|x| x.is_finite()).ok_or_else(|| self.bad(format!("expected {what}")))
    }

    /// Skips `n` lines; returns how many there were (fewer at the end of the file).
    fn skip(&mut self, n: usize) -> Result<usize> {
        for k in 0..n {
            if self.next()?.is_none() {
                return Ok(k);
            }
        }
        Ok(n)
    }
}

/// Atom counts above this are refused (LAMMPS's own 32-bit limit on one process's dump).
pub const MAX_ATOMS: f64 = 4.0e9;

fn atoms(v: f64, lines: &Lines<impl BufRead>) -> Result<usize> {
    if !(0.0..MAX_ATOMS).contains(&v) || v.fract() != 0.0 {
        return Err(lines.bad(format!("{v} atoms is out of range: allowed 1 to {MAX_ATOMS:.0}")));
    }
    Ok(v as usize)
}

fn open(path: &Path) -> Result<Lines<std::io::BufReader<std::fs::File>>> {
    let (file, _) = crate::files::open_input(path, "recorded frame file")?;
    Ok(Lines {
        input: std::io::BufReader::with_capacity(1 << 16, file),
        path: path.to_path_buf(),
        offset: 0,
        line: 0,
        buf: Vec::new(),
    })
}

/// Opens `path` at byte `offset` for reading one frame.
pub fn open_at(path: &Path, offset: u64) -> Result<std::io::BufReader<std::fs::File>> {
    let (mut file, _) = crate::files::open_input(path, "recorded frame file")?;
    file.seek(std::io::SeekFrom::Start(offset))
        .map_err(|e| Error::Input(format!("{}: cannot read the recording: {e}", path.display())))?;
    Ok(std::io::BufReader::with_capacity(1 << 16, file))
}

/// The frames of one LAMMPS dump file; a truncated frame ends the file's list.
pub fn scan_lammps(path: &Path, file: usize, out: &mut Vec<FrameInfo>) -> Result<Option<Truncated>> {
    let mut lines = open(path)?;
    let mut length = Length::A;
    loop {
        let mut start = None;
        let (mut steps, mut time, mut n) = (None, None, None);
        loop {
            let Some((at, l)) = lines.next()? else {
                return match start {
                    None => Ok(None),
                    Some(_) => Err(lines.bad("the frame ends before `ITEM: ATOMS`".into())),
                };
            };
            let l = l.trim().to_string();
            if l.is_empty() && start.is_none() {
                continue;
            }
            if !l.starts_with("ITEM:") {
                return Err(lines.bad(format!("expected a LAMMPS dump's `ITEM:` line, found `{l}`")));
            }
            start.get_or_insert(at);
            match l.as_str() {
                "ITEM: TIMESTEP" => steps = Some(lines.number("the timestep")?),
                "ITEM: TIME" => time = Some(lines.number("the time")?),
                "ITEM: NUMBER OF ATOMS" => n = Some(atoms(lines.number("the number of atoms")?, &lines)?),
                "ITEM: UNITS" => {
                    let v = lines.next()?.map(|(_, v)| v.trim().to_string()).unwrap_or_default();
                    length = if v == "crater_mm" { Length::Mm } else { Length::A };
                }
                _ if l.starts_with("ITEM: BOX BOUNDS") => {
                    lines.skip(3)?;
                }
                _ if l.starts_with("ITEM: ATOMS") => break,
                _ => {
                    lines.skip(1)?;
                }
            }
        }
        let n = n.ok_or_else(|| lines.bad("`ITEM: NUMBER OF ATOMS` missing before `ITEM: ATOMS`".into()))?;
        let steps = steps.ok_or_else(|| lines.bad("the frame has no `ITEM: TIMESTEP`".into()))?;
        if !(0.0..1.8e19).contains(&steps) {
            return Err(lines.bad(format!("timestep {steps} is out of range")));
        }
        let got = lines.skip(n)?;
        if got < n {
            return Ok(Some(Truncated { file: path.to_path_buf(), steps: steps as u64, lines: got, atoms: n }));
        }
        let offset = start.expect("an ITEM line was read");
        out.push(FrameInfo { file, offset, steps: steps as u64, time, atoms: n, length });
    }
}

/// What an extended XYZ comment line says: time, step, length unit.
pub fn xyz_comment(comment: &str) -> (Option<f64>, Option<u64>, Length) {
    let value = |key: &str| {
        comment
            .split_whitespace()
            .find_map(|w| w.strip_prefix(key).and_then(|v| v.trim_matches('"').parse::<f64>().ok()))
    };
    let length = if comment.contains("length mm") { Length::Mm } else { Length::A };
    (value("Time="), value("Step=").filter(|s| *s >= 0.0).map(|s| s as u64), length)
}

/// The frames of one extended XYZ file; a truncated frame ends the file's list.
pub fn scan_xyz(path: &Path, file: usize, out: &mut Vec<FrameInfo>) -> Result<Option<Truncated>> {
    let mut lines = open(path)?;
    loop {
        let Some((offset, first)) = lines.next()? else { return Ok(None) };
        let first = first.trim().to_string();
        if first.is_empty() {
            continue;
        }
        let v = first
            .parse::<f64>()
            .map_err(|_| lines.bad(format!("expected an extended XYZ frame's atom count, found `{first}`")))?;
        let n = atoms(v, &lines)?;
        let Some((_, comment)) = lines.next()? else {
            return Ok(Some(Truncated { file: path.to_path_buf(), steps: 0, lines: 0, atoms: n }));
        };
        let comment = comment.to_string();
        if !comment.contains("Properties=") {
            return Err(lines.bad("the comment line has no `Properties=`: not an extended XYZ frame".into()));
        }
        let (time, steps, length) = xyz_comment(&comment);
        let steps = steps.unwrap_or(out.len() as u64);
        let got = lines.skip(n)?;
        if got < n {
            return Ok(Some(Truncated { file: path.to_path_buf(), steps, lines: got, atoms: n }));
        }
        out.push(FrameInfo { file, offset, steps, time, atoms: n, length });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_truncated_last_frame_is_reported_and_the_whole_ones_kept() {
        let dir = std::env::temp_dir().join(format!("crater-index-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let frame = |t: u64| {
            format!("ITEM: UNITS\nlj\nITEM: TIME\n{t}.5\nITEM: TIMESTEP\n{t}\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ss ss ss\n0 1\n0 1\n0 1\nITEM: ATOMS id type x y z\n1 1 0 0 0\n2 2 1 1 1\n")
        };
        let p = dir.join("d.lammpstrj");
        let mut text = frame(0) + &frame(10);
        text.push_str(&frame(20)[..frame(20).len() - 10]);
        std::fs::write(&p, text).unwrap();
        let mut out = Vec::new();
        let t = scan_lammps(&p, 0, &mut out).unwrap().expect("the third frame is cut");
        assert_eq!(
            out.iter().map(|f| (f.steps, f.time, f.atoms)).collect::<Vec<_>>(),
            [(0, Some(0.5), 2), (10, Some(10.5), 2)]
        );
        assert_eq!((t.steps, t.lines, t.atoms), (20, 1, 2));
        assert!(out[1].offset > 0);
        let x = dir.join("d.xyz");
        std::fs::write(&x, "2\nProperties=species:S:1:pos:R:3 Time=1.5 Step=7 units=\"length mm, velocity m/s, time us\"\nBall 0 0 0\nPlate 1 1 1\n").unwrap();
        let mut out = Vec::new();
        assert!(scan_xyz(&x, 0, &mut out).unwrap().is_none());
        assert_eq!((out[0].steps, out[0].time, out[0].length), (7, Some(1.5), Length::Mm));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
