//! Reference curves h/d(B): a `B,h_over_d` CSV (comment lines start with `#`, an optional
//! `B,h_over_d` header), checked on load and interpolated in log–log. The shipped default is
//! the stand-in curve of `assets/reference/` (see REFERENCE-CURVE.md there): it is not the
//! Zlatin (1974) curve the paper used, and every output that shows it says "stand-in".

use std::path::Path;

use crate::error::{Error, Result, SceneError};

/// The shipped stand-in curve, h/d = 0.34 B^(1/3).
pub const STANDIN_CSV: &str = include_str!("../../assets/reference/hd_vs_B_standin.csv");
/// How the stand-in is labelled wherever it appears.
pub const STANDIN_LABEL: &str = "stand-in reference h/d = 0.34 B^(1/3) (not the Zlatin 1974 data)";

/// A reference curve: points with B and h/d both strictly increasing and positive.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceCurve {
    /// How plots and reports name the curve.
    pub label: String,
    /// (B, h/d), B strictly increasing.
    pub points: Vec<(f64, f64)>,
}

impl ReferenceCurve {
    /// The shipped stand-in.
    pub fn standin() -> Self {
        let mut c =
            Self::parse(STANDIN_CSV, "assets/reference/hd_vs_B_standin.csv").expect("the shipped curve is valid");
        c.label = STANDIN_LABEL.to_string();
        c
    }

    /// Reads a curve file; its label is the file name.
    pub fn load(path: &Path) -> Result<Self> {
        let text = crate::files::read_text(path, "reference curve", crate::files::TABLE_MAX_BYTES)?;
        let mut c = Self::parse(&text, &path.display().to_string())?;
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        c.label = if name.contains("standin") {
            format!("stand-in reference ({name})")
        } else {
            format!("reference ({name})")
        };
        Ok(c)
    }

    /// Parses `B,h_over_d` rows. `origin` names the source in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, SceneError> {
        let err = |line: usize, message: String| SceneError {
            origin: origin.to_string(),
            line_col: Some((line, 1)),
            key: None,
            message,
        };
        let mut points: Vec<(f64, f64)> = Vec::new();
        let mut header_seen = false;
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 2 {
                return Err(err(
                    line_no,
                    format!("expected two fields `B,h_over_d`, found {}: `{line}`", fields.len()),
                ));
            }
            if !header_seen
                && points.is_empty()
                && fields[0].eq_ignore_ascii_case("b")
                && fields[1].eq_ignore_ascii_case("h_over_d")
            {
                header_seen = true;
                continue;
            }
            let num = |s: &str, what: &str| -> Result<f64, SceneError> {
                match s.parse::<f64>() {
                    Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
                    _ => Err(err(line_no, format!("{what} must be a positive finite number, found `{s}`"))),
                }
            };
            let (b, h) = (num(fields[0], "B")?, num(fields[1], "h/d")?);
            if let Some(&(pb, ph)) = points.last() {
                if b <= pb {
                    return Err(err(line_no, format!("B must increase from row to row: {b} follows {pb}")));
                }
                if h <= ph {
                    return Err(err(
                        line_no,
                        format!("h/d must increase with B (the curve must be monotonic): {h} at B = {b} follows {ph} at B = {pb}"),
                    ));
                }
            }
            points.push((b, h));
        }
        if points.len() < 2 {
            return Err(SceneError {
                origin: origin.to_string(),
                line_col: None,
                key: None,
                message: format!("a reference curve needs at least 2 `B,h_over_d` rows, found {}", points.len()),
            });
        }
        Ok(ReferenceCurve { label: format!("reference ({origin})"), points })
    }

    /// The B range the curve covers.
    pub fn range(&self) -> (f64, f64) {
        (self.points[0].0, self.points[self.points.len() - 1].0)
    }

    /// h/d at `b`, interpolated linearly in (ln B, ln h/d); `None` outside the curve's range.
    pub fn h_over_d(&self, b: f64) -> Option<f64> {
        let (lo, hi) = self.range();
        if !(b >= lo && b <= hi) {
            return None;
        }
        let k = self.points.partition_point(|p| p.0 < b).max(1);
        let (b0, h0) = self.points[k - 1];
        let (b1, h1) = self.points[k];
        let t = (b / b0).ln() / (b1 / b0).ln();
        Some((h0.ln() + t * (h1 / h0).ln()).exp())
    }

    /// h/d at `b` or an error naming the curve and its range.
    pub fn require(&self, b: f64) -> Result<f64> {
        self.h_over_d(b).ok_or_else(|| {
            let (lo, hi) = self.range();
            Error::Campaign(format!("B = {b:.4} is outside the {} (B from {lo} to {hi})", self.label))
        })
    }

    /// Points for a plot: the rows, with `per_segment` log-spaced points between each pair.
    pub fn dense(&self, per_segment: usize) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        for w in self.points.windows(2) {
            for j in 0..per_segment.max(1) {
                let b = w[0].0 * (w[1].0 / w[0].0).powf(j as f64 / per_segment.max(1) as f64);
                out.push((b, self.h_over_d(b).expect("inside the range")));
            }
        }
        out.push(*self.points.last().expect("at least 2 points"));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standin_interpolates_its_power_law() {
        let c = ReferenceCurve::standin();
        assert!(c.label.contains("stand-in"));
        // The rows are rounded to 4 decimals of 0.34 B^(1/3); log-log interpolation of a
        // power law is exact up to that rounding.
        for b in [1.0, 2.5, 15.0, 33.3, 90.0] {
            let want = 0.34 * f64::powf(b, 1.0 / 3.0);
            let got = c.h_over_d(b).unwrap();
            assert!((got / want - 1.0).abs() < 2e-4, "B = {b}: {got} vs {want}");
        }
        assert_eq!(c.h_over_d(0.5), None);
        assert_eq!(c.h_over_d(91.0), None);
        assert!(c.require(200.0).unwrap_err().to_string().contains("stand-in"));
    }

    #[test]
    fn header_comments_and_blank_lines_are_accepted() {
        let c =
            ReferenceCurve::parse("# a comment\nB,h_over_d\n\n1,0.5\n # indented comment\n4, 1.0\n", "t.csv").unwrap();
        assert_eq!(c.points, vec![(1.0, 0.5), (4.0, 1.0)]);
        assert!((c.h_over_d(2.0).unwrap() - 0.5f64 * 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn malformed_files_are_refused_with_line_numbers() {
        let cases = [
            ("1,0.5\n2\n", 2, "two fields"),
            ("1,0.5\n2,abc\n", 2, "positive finite"),
            ("1,0.5\n2,-1\n", 2, "positive finite"),
            ("1,0.5\n1,0.6\n", 2, "B must increase"),
            ("1,0.5\n2,0.7\n3,0.6\n", 3, "monotonic"),
            ("1,0.5,7\n", 1, "two fields"),
        ];
        for (text, line, msg) in cases {
            let e = ReferenceCurve::parse(text, "r.csv").unwrap_err();
            assert_eq!(e.line_col, Some((line, 1)), "{text:?}: {e}");
            assert!(e.to_string().contains(msg) && e.to_string().starts_with("r.csv:"), "{text:?}: {e}");
        }
        let e = ReferenceCurve::parse("# only a comment\n1,0.5\n", "r.csv").unwrap_err();
        assert!(e.to_string().contains("at least 2"), "{e}");
    }
}
