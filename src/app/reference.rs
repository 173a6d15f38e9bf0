//! The reference crater depth h/d(B) drawn in the explorer's depth plot: the bundled
//! **stand-in** curve `assets/reference/hd_vs_B_standin.csv` (h/d = 0.34 B^(1/3), from the
//! Cour-Palais crater-depth correlation; not the paper's experimental curve, which is not
//! available), embedded at build time and interpolated log-log.
//!
//! Kept small and local on purpose: a general loader for reference curves (any CSV of
//! `B,h_over_d` rows) belongs with the calibration code; this module only needs the one
//! bundled curve.

/// The bundled stand-in curve, as shipped in `assets/reference/`.
const STANDIN_CSV: &str = include_str!("../../assets/reference/hd_vs_B_standin.csv");

/// Legend label: says plainly that the curve is a stand-in.
pub const STANDIN_LABEL: &str = "stand-in reference h/d = 0.34 B^(1/3)";

/// A reference curve: (B, h/d) points, B increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceCurve {
    points: Vec<(f64, f64)>,
}

impl ReferenceCurve {
    /// The bundled stand-in curve.
    pub fn standin() -> Self {
        // The file is part of the build; a malformed row is a build-time mistake that the
        // tests catch, so it is skipped rather than reported at run time.
        Self::parse(STANDIN_CSV).unwrap_or(Self { points: Vec::new() })
    }

    /// Parses `B,h_over_d` rows; lines starting with `#` and blank lines are skipped. B and
    /// h/d must be positive and B strictly increasing.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut points: Vec<(f64, f64)> = Vec::new();
        for (k, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let mut cols = line.split(',').map(|c| c.trim().parse::<f64>());
            let (Some(Ok(b)), Some(Ok(hd)), None) = (cols.next(), cols.next(), cols.next()) else {
                return Err(format!("line {}: expected two numbers B,h_over_d", k + 1));
            };
            if !(b > 0.0 && hd > 0.0 && b.is_finite() && hd.is_finite()) {
                return Err(format!("line {}: B and h/d must be positive", k + 1));
            }
            if points.last().is_some_and(|&(b0, _)| b <= b0) {
                return Err(format!("line {}: B must increase", k + 1));
            }
            points.push((b, hd));
        }
        if points.len() < 2 {
            return Err("a reference curve needs at least two points".into());
        }
        Ok(Self { points })
    }

    /// The tabulated range of B.
    pub fn b_range(&self) -> Option<(f64, f64)> {
        Some((self.points.first()?.0, self.points.last()?.0))
    }

    /// h/d at `b`, interpolated linearly in log B – log h/d; `None` outside the tabulated
    /// range (no extrapolation).
    pub fn h_over_d(&self, b: f64) -> Option<f64> {
        let (lo, hi) = self.b_range()?;
        if !(b >= lo && b <= hi) {
            return None;
        }
        let k = self.points.partition_point(|&(bk, _)| bk <= b).clamp(1, self.points.len() - 1);
        let ((b0, h0), (b1, h1)) = (self.points[k - 1], self.points[k]);
        let t = (b.ln() - b0.ln()) / (b1.ln() - b0.ln());
        Some((h0.ln() + t * (h1.ln() - h0.ln())).exp())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standin_matches_its_formula_between_and_at_the_points() {
        let c = ReferenceCurve::standin();
        assert_eq!(c.b_range(), Some((1.0, 90.0)));
        // The curve is a power law, so log-log interpolation reproduces it between points
        // up to the table's 4-digit rounding.
        for b in [1.0, 1.2, 2.0, 6.3, 15.0, 15.9, 44.0, 89.9, 90.0] {
            let want = 0.34 * f64::cbrt(b);
            let got = c.h_over_d(b).expect("inside the range");
            assert!((got / want - 1.0).abs() < 5e-4, "B = {b}: {got} vs {want}");
        }
        assert_eq!(c.h_over_d(0.5), None);
        assert_eq!(c.h_over_d(120.0), None);
        assert_eq!(c.h_over_d(f64::NAN), None);
    }

    #[test]
    fn parse_rejects_bad_rows() {
        assert!(ReferenceCurve::parse("1,0.3\n2").is_err());
        assert!(ReferenceCurve::parse("1,0.3\n1,0.4").is_err());
        assert!(ReferenceCurve::parse("1,-0.3\n2,0.4").is_err());
        assert!(ReferenceCurve::parse("# only a comment\n1,0.3").is_err());
        assert!(ReferenceCurve::parse("# c\n\n1,0.3\n2,0.4\n").is_ok());
    }
}
