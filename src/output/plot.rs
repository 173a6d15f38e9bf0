//! Charts as PNG files: a title, two labelled axes (linear or logarithmic), line and marker
//! series with a legend, highlighted points and free text notes. Drawn with `plotters` into an
//! RGB buffer, encoded with `png` and written with [`crate::files::write_atomic`]. Text uses
//! the Ubuntu Light font that egui ships (`epaint_default_fonts`), registered from bytes, so no
//! system font is needed. This module knows nothing about craters: the campaign and studies
//! build their figures from it.

use std::path::Path;
use std::sync::Once;

use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::error::{Error, Result};
use crate::files::write_atomic;

/// Font family name the charts use; registered once from the bundled bytes.
const FONT: &str = "sans-serif";

/// An RGB colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rgb(pub u8, pub u8, pub u8);

/// The colours given to series in order when they name none (Tableau 10).
pub const PALETTE: [Rgb; 8] = [
    Rgb(31, 119, 180),
    Rgb(255, 127, 14),
    Rgb(44, 160, 44),
    Rgb(214, 39, 40),
    Rgb(148, 103, 189),
    Rgb(140, 86, 75),
    Rgb(227, 119, 194),
    Rgb(127, 127, 127),
];

/// How an axis maps values to the page.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Linear,
    /// Base 10; every value drawn on the axis must be positive.
    Log,
}

/// One axis: label, scale and an optional fixed range (otherwise fitted to the data with a
/// margin).
#[derive(Debug, Clone)]
pub struct Axis {
    pub label: String,
    pub scale: Scale,
    pub range: Option<(f64, f64)>,
}

impl Axis {
    pub fn new(label: impl Into<String>, scale: Scale) -> Self {
        Axis { label: label.into(), scale, range: None }
    }
}

/// Marker shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Square,
    Triangle,
    Cross,
}

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Style {
    /// A polyline through the points in the order given; `width` in pixels.
    Line { width: u32, dashed: bool },
    /// One marker per point; `size` is the marker's radius in pixels.
    Markers { shape: Marker, size: u32, filled: bool },
}

/// A named set of points drawn in one style; the name goes in the legend (an empty name is
/// left out of it).
#[derive(Debug, Clone)]
pub struct Series {
    pub name: String,
    pub points: Vec<(f64, f64)>,
    pub style: Style,
    /// `None`: the next palette colour.
    pub color: Option<Rgb>,
}

/// Where the legend goes: a corner of the plotting area, or beside it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Corner {
    UpperLeft,
    UpperRight,
    LowerLeft,
    LowerRight,
    /// Right of the plotting area, top-aligned with it, outside the axes: for a legend too
    /// long to leave the data alone. The chart's width holds both, so the plot narrows.
    Beside,
}

/// A chart: build it with the methods below, then [`Chart::png`] or [`Chart::write_png`].
#[derive(Debug, Clone)]
pub struct Chart {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub series: Vec<Series>,
    /// Points drawn as large rings over everything else, with their own legend entry.
    pub highlight: Option<Series>,
    /// Lines of text drawn in `notes_at`, by default the corner opposite the legend (fit
    /// results, provenance).
    pub notes: Vec<String>,
    pub notes_at: Option<Corner>,
    pub legend: Corner,
    /// Width and height in pixels.
    pub size: (u32, u32),
}

/// Pixel offsets of a polygonal marker's corners (square, triangle, and the outline of a
/// cross, which is how a hollow × is drawn).
fn outline(shape: Marker, size: u32) -> Vec<(i32, i32)> {
    let s = size as i32;
    match shape {
        Marker::Triangle => {
            let h = (size as f64 * 0.9) as i32;
            vec![(0, -s), (s, h), (-s, h)]
        }
        Marker::Cross => {
            // A plus of arm length `l` and half-width `w`, turned by 45°: its arms' ends
            // reach the corners of the filled ×'s square.
            let (l, w) = (size as f64 * std::f64::consts::SQRT_2, (size as f64 / 3.0).max(1.5));
            let plus = [
                (w, -l),
                (w, -w),
                (l, -w),
                (l, w),
                (w, w),
                (w, l),
                (-w, l),
                (-w, w),
                (-l, w),
                (-l, -w),
                (-w, -w),
                (-w, -l),
            ];
            let turn = std::f64::consts::FRAC_1_SQRT_2;
            plus.iter().map(|&(x, y)| (((x - y) * turn).round() as i32, ((x + y) * turn).round() as i32)).collect()
        }
        _ => vec![(-s, -s), (s, -s), (s, s), (-s, s)],
    }
}

/// Runs `$body` with `$m` bound to a function from a position (in any coordinate) to the
/// marker element there. A macro because each shape is a different element type.
macro_rules! with_marker {
    ($shape:expr, $size:expr, $color:expr, $filled:expr, |$m:ident| $body:expr) => {{
        let (shape, size, color, filled): (Marker, u32, RGBColor, bool) = ($shape, $size, $color, $filled);
        let style = if filled { color.filled() } else { color.stroke_width(2) };
        match shape {
            Marker::Circle => {
                let $m = |p| EmptyElement::at(p) + Circle::new((0, 0), size, style);
                $body
            }
            // A filled × is two strokes; a hollow one, the outline of a cross (`outline`).
            Marker::Cross if filled => {
                let s = size as i32;
                let st = color.stroke_width(2);
                let $m = |p| {
                    EmptyElement::at(p)
                        + PathElement::new(vec![(-s, -s), (s, s)], st)
                        + PathElement::new(vec![(-s, s), (s, -s)], st)
                };
                $body
            }
            _ if filled => {
                let corners = outline(shape, size);
                let $m = |p| EmptyElement::at(p) + Polygon::new(corners.clone(), style);
                $body
            }
            _ => {
                let mut corners = outline(shape, size);
                corners.push(corners[0]);
                let $m = |p| EmptyElement::at(p) + PathElement::new(corners.clone(), style);
                $body
            }
        }
    }};
}

impl Chart {
    pub fn new(title: impl Into<String>, x: Axis, y: Axis) -> Self {
        Chart {
            title: title.into(),
            x,
            y,
            series: Vec::new(),
            highlight: None,
            notes: Vec::new(),
            notes_at: None,
            legend: Corner::UpperLeft,
            size: (1000, 700),
        }
    }

    /// Adds a solid line series.
    pub fn line(self, name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.with(Series { name: name.into(), points, style: Style::Line { width: 2, dashed: false }, color: None })
    }

    /// Adds a marker series (filled circles).
    pub fn markers(self, name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.with(Series {
            name: name.into(),
            points,
            style: Style::Markers { shape: Marker::Circle, size: 4, filled: true },
            color: None,
        })
    }

    /// Adds a series drawn as the caller describes.
    pub fn with(mut self, series: Series) -> Self {
        self.series.push(series);
        self
    }

    /// Rings these points (drawn last, in black, with `name` in the legend).
    pub fn highlight(mut self, name: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        self.highlight = Some(Series {
            name: name.into(),
            points,
            style: Style::Markers { shape: Marker::Circle, size: 8, filled: false },
            color: Some(Rgb(0, 0, 0)),
        });
        self
    }

    pub fn note(mut self, text: impl Into<String>) -> Self {
        self.notes.push(text.into());
        self
    }

    pub fn notes_at(mut self, corner: Corner) -> Self {
        self.notes_at = Some(corner);
        self
    }

    pub fn legend_at(mut self, corner: Corner) -> Self {
        self.legend = corner;
        self
    }

    pub fn size(mut self, width: u32, height: u32) -> Self {
        self.size = (width, height);
        self
    }

    /// Draws the chart into an RGB buffer (row-major, 3 bytes per pixel, `size` pixels).
    pub fn rgb(&self) -> Result<Vec<u8>> {
        let (w, h) = self.size;
        if !(64..=16384).contains(&w) || !(64..=16384).contains(&h) {
            return Err(plot_error(&self.title, format!("size {w}x{h} is outside 64..=16384 pixels")));
        }
        let points = || self.series.iter().chain(self.highlight.iter()).flat_map(|s| s.points.iter());
        for s in self.series.iter().chain(self.highlight.iter()) {
            if let Some(p) = s.points.iter().find(|p| !p.0.is_finite() || !p.1.is_finite()) {
                return Err(plot_error(&self.title, format!("series `{}` has a non-finite point {p:?}", s.name)));
            }
        }
        let x = axis_range(&self.title, &self.x, points().map(|p| p.0))?;
        let y = axis_range(&self.title, &self.y, points().map(|p| p.1))?;
        register_font();
        let mut buf = vec![255u8; w as usize * h as usize * 3];
        {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let drawn = match (self.x.scale, self.y.scale) {
                (Scale::Linear, Scale::Linear) => self.draw(&root, x.0..x.1, y.0..y.1),
                (Scale::Linear, Scale::Log) => self.draw(&root, x.0..x.1, (y.0..y.1).log_scale()),
                (Scale::Log, Scale::Linear) => self.draw(&root, (x.0..x.1).log_scale(), y.0..y.1),
                (Scale::Log, Scale::Log) => self.draw(&root, (x.0..x.1).log_scale(), (y.0..y.1).log_scale()),
            };
            drawn.and_then(|_| root.present().map_err(|e| e.to_string())).map_err(|e| plot_error(&self.title, e))?;
        }
        Ok(buf)
    }

    /// The chart as PNG bytes.
    pub fn png(&self) -> Result<Vec<u8>> {
        let rgb = self.rgb()?;
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, self.size.0, self.size.1);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let fail = |e: png::EncodingError| plot_error(&self.title, e.to_string());
        let mut writer = enc.write_header().map_err(fail)?;
        writer.write_image_data(&rgb).map_err(fail)?;
        writer.finish().map_err(fail)?;
        Ok(out)
    }

    /// Writes the chart as a PNG file (atomically).
    pub fn write_png(&self, path: &Path) -> Result<()> {
        write_atomic(path, &self.png()?)
    }

    fn draw<X, Y>(&self, root: &DrawingArea<BitMapBackend<'_>, Shift>, x: X, y: Y) -> Result<(), String>
    where
        X: AsRangedCoord<Value = f64>,
        Y: AsRangedCoord<Value = f64>,
        X::CoordDescType: ValueFormatter<f64>,
        Y::CoordDescType: ValueFormatter<f64>,
    {
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        // A legend beside the plot takes its width off the right of the page.
        let (plot, side) = if self.legend == Corner::Beside && self.series.iter().any(|s| !s.name.is_empty()) {
            let w = self.legend_size(root)?.0 + 16;
            let (pw, _) = root.dim_in_pixel();
            let (a, b) = root.split_horizontally((pw as i32 - w).max(pw as i32 / 3));
            (a, Some(b))
        } else {
            (root.clone(), None)
        };
        let mut chart = ChartBuilder::on(&plot)
            .caption(&self.title, (FONT, 26).into_font())
            .margin(16)
            .x_label_area_size(56)
            .y_label_area_size(76)
            .build_cartesian_2d(x, y)
            .map_err(e)?;
        chart
            .configure_mesh()
            .x_desc(&self.x.label)
            .y_desc(&self.y.label)
            .label_style((FONT, 16).into_font())
            .axis_desc_style((FONT, 19).into_font())
            .x_label_formatter(&|v| tick(*v))
            .y_label_formatter(&|v| tick(*v))
            .max_light_lines(3)
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(e)?;

        let mut palette = PALETTE.iter().cycle();
        let mut entries: Vec<(&str, Style, RGBColor)> = Vec::new();
        for s in self.series.iter().chain(self.highlight.iter()) {
            let c = s.color.unwrap_or_else(|| *palette.next().expect("the palette cycles"));
            let color = RGBColor(c.0, c.1, c.2);
            let pts = s.points.iter().copied();
            match s.style {
                Style::Line { width, dashed: false } => {
                    chart.draw_series(LineSeries::new(pts, color.stroke_width(width))).map_err(e)?;
                }
                Style::Line { width, dashed: true } => {
                    chart.draw_series(DashedLineSeries::new(pts, 10, 6, color.stroke_width(width))).map_err(e)?;
                }
                Style::Markers { shape, size, filled } => {
                    with_marker!(shape, size, color, filled, |m| chart.draw_series(pts.map(m)).map_err(e)?);
                }
            }
            if !s.name.is_empty() {
                entries.push((&s.name, s.style, color));
            }
        }

        // Legend and notes are drawn in pixels on the plotting area (the legend beside it
        // in its own strip, its top level with the plotting area's).
        let area = chart.plotting_area().strip_coord_spec();
        if let Some(side) = &side {
            let top = area.get_base_pixel().1 - side.get_base_pixel().1;
            self.legend(side, (0, top.max(0)), &entries)?;
        }
        self.legend_and_notes(&area, &entries)
    }

    /// The legend's line height and the width of an entry's glyph, in pixels.
    const LEGEND_LINE: i32 = 22;
    const LEGEND_GLYPH: i32 = 30;

    /// The legend box's width and height in pixels for this chart's named series.
    fn legend_size(&self, area: &DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(i32, i32), String> {
        let names: Vec<&str> = self
            .series
            .iter()
            .chain(self.highlight.iter())
            .map(|s| s.name.as_str())
            .filter(|n| !n.is_empty())
            .collect();
        Ok((Self::LEGEND_GLYPH + widest(area, &names)? + 16, Self::LEGEND_LINE * names.len() as i32 + 8))
    }

    /// The legend box with its top-left corner at `at` (pixels of `area`).
    fn legend(
        &self,
        area: &DrawingArea<BitMapBackend<'_>, Shift>,
        at: (i32, i32),
        entries: &[(&str, Style, RGBColor)],
    ) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        let text = TextStyle::from((FONT, 16).into_font()).color(&BLACK);
        let (w, h) = self.legend_size(area)?;
        let (x0, y0) = at;
        area.draw(&Rectangle::new([(x0, y0), (x0 + w, y0 + h)], WHITE.mix(0.9).filled())).map_err(e)?;
        area.draw(&Rectangle::new([(x0, y0), (x0 + w, y0 + h)], RGBColor(160, 160, 160).stroke_width(1))).map_err(e)?;
        let line_h = Self::LEGEND_LINE;
        for (i, (name, style, color)) in entries.iter().enumerate() {
            let cy = y0 + 4 + line_h * i as i32 + line_h / 2;
            let gx = x0 + 6;
            match *style {
                Style::Line { width, .. } => {
                    area.draw(&PathElement::new(vec![(gx, cy), (gx + 20, cy)], color.stroke_width(width)))
                        .map_err(e)?;
                }
                Style::Markers { shape, size, filled } => {
                    with_marker!(shape, size.min(8), *color, filled, |m| area.draw(&m((gx + 10, cy))).map_err(e)?);
                }
            }
            area.draw_text(name, &text, (gx + Self::LEGEND_GLYPH, cy - 8)).map_err(e)?;
        }
        Ok(())
    }

    /// The legend (one entry per named series) and the notes, in opposite corners of `area`.
    fn legend_and_notes(
        &self,
        area: &DrawingArea<BitMapBackend<'_>, Shift>,
        entries: &[(&str, Style, RGBColor)],
    ) -> Result<(), String> {
        let e = |e: DrawingAreaErrorKind<_>| e.to_string();
        let (pw, ph) = area.dim_in_pixel();
        let (pw, ph) = (pw as i32, ph as i32);
        let text = TextStyle::from((FONT, 16).into_font()).color(&BLACK);
        let line_h = Self::LEGEND_LINE;
        let place = |corner: Corner, w: i32, h: i32| -> (i32, i32) {
            let x = match corner {
                Corner::UpperLeft | Corner::LowerLeft => 10,
                Corner::UpperRight | Corner::LowerRight | Corner::Beside => pw - w - 10,
            };
            let y = match corner {
                Corner::UpperLeft | Corner::UpperRight => 10,
                Corner::LowerLeft | Corner::LowerRight | Corner::Beside => ph - h - 10,
            };
            (x.max(0), y.max(0))
        };
        if !entries.is_empty() && self.legend != Corner::Beside {
            let (w, h) = self.legend_size(area)?;
            self.legend(area, place(self.legend, w, h), entries)?;
        }
        if !self.notes.is_empty() {
            let opposite = self.notes_at.unwrap_or(match self.legend {
                Corner::UpperLeft => Corner::LowerRight,
                Corner::UpperRight => Corner::LowerLeft,
                Corner::LowerLeft => Corner::UpperRight,
                Corner::LowerRight => Corner::UpperLeft,
                Corner::Beside => Corner::LowerRight,
            });
            let notes: Vec<&str> = self.notes.iter().map(|n| n.as_str()).collect();
            let w = widest(area, &notes)? + 12;
            let h = line_h * self.notes.len() as i32 + 8;
            let (x0, y0) = place(opposite, w, h);
            area.draw(&Rectangle::new([(x0, y0), (x0 + w, y0 + h)], WHITE.mix(0.9).filled())).map_err(e)?;
            for (i, note) in self.notes.iter().enumerate() {
                area.draw_text(note, &text, (x0 + 6, y0 + 4 + line_h * i as i32 + 3)).map_err(e)?;
            }
        }
        Ok(())
    }
}

/// The widest of `lines` in the charts' 16 px text, in pixels.
fn widest(area: &DrawingArea<BitMapBackend<'_>, Shift>, lines: &[&str]) -> Result<i32, String> {
    let text = TextStyle::from((FONT, 16).into_font());
    let mut w = 0;
    for l in lines {
        w = w.max(area.estimate_text_size(l, &text).map_err(|e| e.to_string())?.0 as i32);
    }
    Ok(w)
}

/// Tick labels: plain decimals for ordinary magnitudes, scientific otherwise.
fn tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

/// The axis range: the fixed one, or the data's span with a 5% margin (in log space for a log
/// axis). Refuses non-positive values on a log axis and an empty or inverted range.
fn axis_range(title: &str, axis: &Axis, values: impl Iterator<Item = f64>) -> Result<(f64, f64)> {
    let log = axis.scale == Scale::Log;
    let (lo, hi) = match axis.range {
        Some(r) => r,
        None => {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for v in values {
                if log && v <= 0.0 {
                    return Err(plot_error(
                        title,
                        format!("axis `{}` is logarithmic but has the value {v}", axis.label),
                    ));
                }
                lo = lo.min(v);
                hi = hi.max(v);
            }
            if !lo.is_finite() {
                (lo, hi) = if log { (1.0, 10.0) } else { (0.0, 1.0) };
            }
            if log {
                let (l, h) = (lo.log10(), hi.log10());
                let m = ((h - l) * 0.05).max(0.05);
                (10f64.powf(l - m), 10f64.powf(h + m))
            } else {
                let m = ((hi - lo) * 0.05).max(hi.abs().max(1e-12) * 0.05);
                (lo - m, hi + m)
            }
        }
    };
    if !(lo < hi) || !lo.is_finite() || !hi.is_finite() || (log && lo <= 0.0) {
        return Err(plot_error(
            title,
            format!(
                "axis `{}` has the range [{lo}, {hi}]; it must be finite, increasing and positive on a log axis",
                axis.label
            ),
        ));
    }
    Ok((lo, hi))
}

fn plot_error(title: &str, message: impl Into<String>) -> Error {
    Error::Plot { chart: title.to_string(), message: message.into() }
}

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The bytes are a valid TrueType font shipped with egui; a failure here would be a
        // packaging bug, and text would then be missing rather than the chart failing.
        let _ = plotters::style::register_font(FONT, FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT);
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Centroid of the pixels of exactly this colour.
    fn centroid(rgb: &[u8], w: u32, c: Rgb) -> Option<(f64, f64)> {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
        for (i, px) in rgb.chunks_exact(3).enumerate() {
            if px == [c.0, c.1, c.2] {
                sx += (i as u32 % w) as f64;
                sy += (i as u32 / w) as f64;
                n += 1.0;
            }
        }
        (n > 0.0).then(|| (sx / n, sy / n))
    }

    fn three_points(scale: Scale) -> (Vec<(f64, f64)>, u32) {
        let colors = [Rgb(250, 0, 0), Rgb(0, 200, 0), Rgb(0, 0, 250)];
        let mut chart = Chart::new("test chart", Axis::new("x", scale), Axis::new("y", Scale::Linear)).size(600, 400);
        for (i, x) in [1.0, 10.0, 100.0].into_iter().enumerate() {
            chart = chart.with(Series {
                name: String::new(),
                points: vec![(x, 1.0 + i as f64)],
                style: Style::Markers { shape: Marker::Square, size: 5, filled: true },
                color: Some(colors[i]),
            });
        }
        let rgb = chart.rgb().unwrap();
        (colors.iter().map(|&c| centroid(&rgb, 600, c).expect("marker drawn")).collect(), 600)
    }

    #[test]
    fn log_axis_spaces_decades_evenly_and_linear_does_not() {
        let (log, _) = three_points(Scale::Log);
        let (d1, d2) = (log[1].0 - log[0].0, log[2].0 - log[1].0);
        assert!((d1 - d2).abs() < 1.5, "log decades {d1} and {d2} px apart");
        let (lin, _) = three_points(Scale::Linear);
        let (e1, e2) = (lin[1].0 - lin[0].0, lin[2].0 - lin[1].0);
        assert!((e2 / e1 - 10.0).abs() < 0.2, "linear gaps {e1}, {e2} should be in ratio 9:90 = 10");
        // y grows upwards on the page.
        assert!(log[0].1 > log[1].1 && log[1].1 > log[2].1);
    }

    #[test]
    fn png_has_text_lines_legend_and_highlight() {
        let chart = Chart::new("Pareto front", Axis::new("seconds", Scale::Log), Axis::new("error", Scale::Log))
            .line("fit", vec![(1.0, 1.0), (100.0, 0.01)])
            .markers("runs", vec![(2.0, 0.5), (20.0, 0.05), (50.0, 0.3)])
            .highlight("front", vec![(2.0, 0.5), (20.0, 0.05)])
            .note("R² = 0.99")
            .size(640, 480);
        let png_bytes = chart.png().unwrap();
        let decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (640, 480));
        let rgb = &buf[..info.buffer_size()];
        // Title text: dark pixels in the top band, above the plotting area.
        let dark_top = rgb[..640 * 40 * 3].chunks_exact(3).filter(|p| p.iter().all(|&v| v < 100)).count();
        assert!(dark_top > 50, "title text missing ({dark_top} dark pixels)");
        // Both palette colours are present (line and markers), and black rings.
        for c in [PALETTE[0], PALETTE[1], Rgb(0, 0, 0)] {
            assert!(centroid(rgb, 640, c).is_some(), "colour {c:?} not drawn");
        }
    }

    /// A legend beside the plot lies right of every data point; one in the upper right corner
    /// lies over the upper-right point.
    #[test]
    fn a_legend_beside_the_plot_covers_no_point() {
        let frame = [160u8, 160, 160];
        let spans = |corner: Corner| {
            let chart = Chart::new("t", Axis::new("x", Scale::Linear), Axis::new("y", Scale::Linear))
                .markers("a rather long name for the one series on this chart", vec![(0.0, 0.0), (10.0, 10.0)])
                .legend_at(corner)
                .size(700, 400);
            let rgb = chart.rgb().unwrap();
            let xs = |want: [u8; 3]| -> Vec<u32> {
                rgb.chunks_exact(3).enumerate().filter(|(_, p)| *p == want).map(|(i, _)| i as u32 % 700).collect()
            };
            // The frame's left side: the first column with a run of its grey (text may
            // blend to that grey here and there).
            let grey = xs(frame);
            let box_left = (0..700)
                .find(|&x| grey.iter().filter(|&&g| g == x).count() >= 20)
                .expect("the legend's frame is drawn");
            let c = PALETTE[0];
            let right_point = xs([c.0, c.1, c.2]).into_iter().filter(|&x| x < box_left).max();
            (box_left, right_point)
        };
        // Beside: both points lie left of the legend, the upper-right one just left of it.
        let (left, point) = spans(Corner::Beside);
        let point = point.expect("the points are drawn");
        assert!(point < left && left - point < 60 && left < 700, "legend from x = {left}, a point at {point}");
        // In the corner the legend covers the upper-right point: the rightmost point left of
        // it is the lower-left one, far from it.
        let (left, point) = spans(Corner::UpperRight);
        let point = point.expect("the lower-left point is drawn");
        assert!(left - point > 100, "legend from x = {left}, a point at {point}");
    }

    /// A hollow × is told from a filled one: it covers more pixels (its outline is wider
    /// than the two strokes) and leaves its centre unpainted.
    #[test]
    fn a_hollow_cross_differs_from_a_filled_one() {
        // Two markers (the axes need a span), the first in a colour of its own: its pixels'
        // centroid is its centre.
        let (c, other) = (Rgb(200, 0, 100), Rgb(0, 100, 200));
        let draw = |filled: bool| {
            let style = Style::Markers { shape: Marker::Cross, size: 8, filled };
            let chart = Chart::new("t", Axis::new("x", Scale::Linear), Axis::new("y", Scale::Linear))
                .with(Series { name: String::new(), points: vec![(0.0, 0.0)], style, color: Some(c) })
                .with(Series { name: String::new(), points: vec![(10.0, 10.0)], style, color: Some(other) })
                .size(300, 300);
            let rgb = chart.rgb().unwrap();
            let (x, y) = centroid(&rgb, 300, c).expect("marker drawn");
            let painted = |i: usize| rgb[3 * i..3 * i + 3] == [c.0, c.1, c.2];
            let count = (0..rgb.len() / 3).filter(|&i| painted(i)).count();
            (count, painted(y.round() as usize * 300 + x.round() as usize))
        };
        let (filled_px, filled_centre) = draw(true);
        let (hollow_px, hollow_centre) = draw(false);
        assert!(filled_centre, "a filled × paints its centre");
        assert!(!hollow_centre, "a hollow × leaves its centre unpainted");
        assert!(hollow_px > filled_px, "hollow {hollow_px} px, filled {filled_px} px");
    }

    #[test]
    fn bad_input_is_refused() {
        let c = Chart::new("t", Axis::new("x", Scale::Log), Axis::new("y", Scale::Linear));
        let err = c.clone().markers("m", vec![(0.0, 1.0)]).rgb().unwrap_err().to_string();
        assert!(err.contains("logarithmic") && err.contains("`x`"), "{err}");
        let err = c.clone().markers("m", vec![(1.0, f64::NAN)]).rgb().unwrap_err().to_string();
        assert!(err.contains("non-finite"), "{err}");
        let mut fixed = c.markers("m", vec![(1.0, 1.0)]);
        fixed.y.range = Some((2.0, 1.0));
        assert!(fixed.rgb().unwrap_err().to_string().contains("increasing"));
    }

    #[test]
    fn ticks_read_well() {
        assert_eq!(tick(0.0), "0");
        assert_eq!(tick(1.5), "1.5");
        assert_eq!(tick(100.0), "100");
        assert_eq!(tick(2.0e-5), "2.0e-5");
    }
}
