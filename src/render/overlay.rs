//! The text and legend drawn over each frame, painted by egui into the off-screen target
//! through egui-wgpu (so the interactive window can reuse it).

use crate::gpu::GpuContext;

/// What the overlay shows.
#[derive(Debug, Clone, Default)]
pub struct OverlayContent {
    /// Lines at the top left (scene, time, depth), top to bottom.
    pub lines: Vec<OverlayLine>,
    /// A colour legend: label with units, and the range's ends.
    pub legend: Option<(String, f32, f32)>,
    /// Scale bar: pixels per mm.
    pub px_per_mm: Option<f32>,
}

/// One line of overlay text: its full and its short form, and its rank when space runs out
/// (0 is kept longest).
#[derive(Debug, Clone, Default)]
pub struct OverlayLine {
    pub full: String,
    pub short: String,
    pub rank: u8,
}

impl OverlayLine {
    pub fn new(full: impl Into<String>, short: impl Into<String>, rank: u8) -> Self {
        Self { full: full.into(), short: short.into(), rank }
    }
}

/// The smallest text the overlay draws, in pixels: below it, lines are dropped, not shrunk.
pub const MIN_FONT_PX: f32 = 9.0;
/// The overlay's text size at 720 pixels of frame height, points (= pixels at 720).
const FONT_PT: f32 = 15.0;
const LINE_PT: f32 = 19.0;
const MARGIN_PT: f32 = 10.0;
/// The share of the frame's height the text block (and a stacked legend) may cover.
const MAX_HEIGHT_SHARE: f32 = 0.55;

/// Where each part of the overlay goes, in points; what did not fit is left out.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    /// Points per pixel.
    pub ppp: f32,
    /// The text lines drawn: position and text.
    pub lines: Vec<(egui::Pos2, String)>,
    /// The legend's bar, if drawn.
    pub legend_bar: Option<egui::Rect>,
    /// The scale bar's left end and its longest length, if drawn.
    pub scale_at: Option<(egui::Pos2, f32)>,
    /// Size of the legend's and the scale bar's text, points (13, or more where that would
    /// fall below [`MIN_FONT_PX`]).
    pub small_pt: f32,
}

/// The legend's end values as drawn.
pub fn legend_values(lo: f32, hi: f32) -> (String, String) {
    (format!("{lo:.3}"), format!("{hi:.3}"))
}

/// Lays the overlay out on a `size` frame so that nothing overlaps and no text is smaller
/// than [`MIN_FONT_PX`]: each line takes its full form if it fits the width, else its short
/// form, else its short form cut with an ellipsis; the legend goes at the top right beside the
/// text, or under it when the width is short, or is left out when even that does not fit; lines
/// are dropped by rank until the block fits [`MAX_HEIGHT_SHARE`] of the height; the scale bar
/// is drawn only where it clears the block. `width_of(text, points)` measures a line.
pub fn layout(size: [u32; 2], content: &OverlayContent, width_of: &dyn Fn(&str, f32) -> f32) -> Layout {
    let (w, h) = (size[0] as f32, size[1] as f32);
    let ppp = (h / 720.0).max(MIN_FONT_PX / FONT_PT);
    let (sw, sh) = (w / ppp, h / ppp);
    let avail = (sw - 2.0 * MARGIN_PT).max(0.0);
    let fit = |l: &OverlayLine| -> Option<String> {
        if width_of(&l.full, FONT_PT) <= avail {
            return Some(l.full.clone());
        }
        if width_of(&l.short, FONT_PT) <= avail {
            return Some(l.short.clone());
        }
        let chars: Vec<char> = l.short.chars().collect();
        (1..chars.len())
            .rev()
            .map(|k| chars[..k].iter().collect::<String>() + "…")
            .find(|t| width_of(t, FONT_PT) <= avail)
    };
    // Lines in order, each with its fitted text; dropped by rank (highest first) until the
    // block fits.
    let mut kept: Vec<(u8, String)> = content.lines.iter().filter_map(|l| fit(l).map(|t| (l.rank, t))).collect();
    let legend_w = 220.0f32.min(avail);
    let block_w = |kept: &[(u8, String)]| kept.iter().map(|(_, t)| width_of(t, FONT_PT)).fold(0.0, f32::max);
    let small_pt = 13f32.max(MIN_FONT_PX / ppp);
    // The legend needs room for its label and both end values side by side.
    let legend_need = content.legend.as_ref().map_or(0.0, |(label, lo, hi)| {
        let (a, b) = legend_values(*lo, *hi);
        width_of(label, small_pt).max(width_of(&a, small_pt) + width_of(&b, small_pt) + 12.0).max(100.0)
    });
    let has_legend = content.legend.is_some() && legend_w >= legend_need;
    // Label, bar and values, each text row a little taller than its font.
    let text_row = small_pt + 5.0;
    let legend_h = 14.0 + 2.0 * text_row;
    // One line always may show, where the frame is tall enough for it.
    let max_h = (MAX_HEIGHT_SHARE * sh).max((LINE_PT + MARGIN_PT).min(sh));
    loop {
        let text_h = MARGIN_PT + kept.len() as f32 * LINE_PT;
        let beside = has_legend && block_w(&kept) + 2.0 * MARGIN_PT + legend_w + MARGIN_PT <= sw;
        let stacked = has_legend && !beside;
        let total_h =
            if stacked { text_h + legend_h } else { text_h.max(if has_legend { MARGIN_PT + legend_h } else { 0.0 }) };
        if total_h <= max_h || kept.is_empty() {
            break;
        }
        // Drop the lowest-priority line (the last of those with the highest rank).
        let worst = kept.iter().map(|(r, _)| *r).max().unwrap_or(0);
        let at = kept.iter().rposition(|(r, _)| *r == worst).unwrap_or(kept.len() - 1);
        kept.remove(at);
    }
    let lines: Vec<(egui::Pos2, String)> = kept
        .iter()
        .enumerate()
        .map(|(k, (_, t))| (egui::pos2(MARGIN_PT, MARGIN_PT + k as f32 * LINE_PT), t.clone()))
        .collect();
    let text_bottom = if lines.is_empty() { 0.0 } else { MARGIN_PT + lines.len() as f32 * LINE_PT };
    let legend_bar = if has_legend {
        let beside = block_w(&kept) + 2.0 * MARGIN_PT + legend_w + MARGIN_PT <= sw;
        // The bar sits under its label and over its end values.
        let top = if beside { MARGIN_PT + text_row } else { text_bottom + text_row };
        let left = if beside { sw - MARGIN_PT - legend_w } else { MARGIN_PT };
        (top + 14.0 + text_row <= sh)
            .then(|| egui::Rect::from_min_size(egui::pos2(left, top), egui::vec2(legend_w, 14.0)))
    } else {
        None
    };
    let covered = legend_bar.map_or(text_bottom, |b| text_bottom.max(b.bottom() + text_row));
    let scale_y = sh - 24.0;
    let scale_at = (content.px_per_mm.is_some() && scale_y - 8.0 > covered && sw >= 80.0)
        .then(|| (egui::pos2(14.0, scale_y), (sw - 28.0 - 70.0).min(160.0)));
    Layout { ppp, lines, legend_bar, scale_at, small_pt }
}
pub struct Overlay {
    egui: egui::Context,
    renderer: egui_wgpu::Renderer,
}

const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 45, 123],
    [59, 82, 139],
    [44, 114, 142],
    [33, 145, 140],
    [40, 174, 128],
    [94, 201, 98],
    [173, 220, 48],
    [253, 231, 37],
];

fn viridis(t: f32) -> egui::Color32 {
    let t = t.clamp(0.0, 1.0) * 8.0;
    let i = (t.floor() as usize).min(7);
    let f = t - i as f32;
    let c = |k: usize| VIRIDIS[i][k] as f32 * (1.0 - f) + VIRIDIS[i + 1][k] as f32 * f;
    egui::Color32::from_rgb(c(0) as u8, c(1) as u8, c(2) as u8)
}

impl Overlay {
    pub fn new(ctx: &GpuContext, format: wgpu::TextureFormat) -> Self {
        let renderer = egui_wgpu::Renderer::new(&ctx.device, format, egui_wgpu::RendererOptions::default());
        Self { egui: egui::Context::default(), renderer }
    }

    /// Paints `content` over `target` (already holding the particles).
    pub fn paint(
        &mut self,
        ctx: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        size: [u32; 2],
        content: &OverlayContent,
    ) {
        let (w, h) = (size[0] as f32, size[1] as f32);
        // Lay out with the fonts' own measures (egui loads them in the first pass).
        let measure_ctx = self.egui.clone();
        let width_of = move |t: &str, pt: f32| {
            measure_ctx.fonts_mut(|f| {
                f.layout_no_wrap(t.to_string(), egui::FontId::monospace(pt), egui::Color32::WHITE).size().x
            })
        };
        let ppp = (h / 720.0).max(MIN_FONT_PX / FONT_PT);
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(w / ppp, h / ppp))),
            ..Default::default()
        };
        self.egui.set_pixels_per_point(ppp);
        let out = self.egui.run_pass(input, |c| {
            let lay = layout(size, content, &width_of);
            let painter = c.layer_painter(egui::LayerId::new(egui::Order::Foreground, egui::Id::unique("overlay")));
            let font = egui::FontId::monospace(FONT_PT);
            let text = egui::Color32::from_gray(235);
            let shadow = egui::Color32::from_black_alpha(200);
            for (pos, line) in &lay.lines {
                painter.text(*pos + egui::vec2(1.0, 1.0), egui::Align2::LEFT_TOP, line, font.clone(), shadow);
                painter.text(*pos, egui::Align2::LEFT_TOP, line, font.clone(), text);
            }
            paint_legend(&painter, &lay, content, text);
            paint_scale_bar(&painter, &lay, content, ppp, text);
        });
        let prims = self.egui.tessellate(out.shapes, ppp);
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas.iter() {
                self.renderer.update_texture(&ctx.device, &ctx.queue, *id, delta);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor { size_in_pixels: size, pixels_per_point: ppp };
        let extra = self.renderer.update_buffers(&ctx.device, &ctx.queue, enc, &prims, &screen);
        if !extra.is_empty() {
            ctx.queue.submit(extra);
        }
        {
            let mut pass = enc
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("overlay"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: target,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations { load: wgpu::LoadOp::Load, store: wgpu::StoreOp::Store },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            self.renderer.render(&mut pass, &prims, &screen);
        }
        for id in &out.textures_delta.free {
            self.renderer.free_texture(id);
        }
    }
}

/// The colour legend: a viridis bar with its range and label.
fn paint_legend(painter: &egui::Painter, lay: &Layout, content: &OverlayContent, text: egui::Color32) {
    if let (Some((label, lo, hi)), Some(bar)) = (&content.legend, lay.legend_bar) {
        let n = 64;
        for k in 0..n {
            let x0 = bar.left() + bar.width() * k as f32 / n as f32;
            let x1 = bar.left() + bar.width() * (k + 1) as f32 / n as f32;
            let r = egui::Rect::from_min_max(egui::pos2(x0, bar.top()), egui::pos2(x1 + 0.5, bar.bottom()));
            painter.rect_filled(r, 0.0, viridis((k as f32 + 0.5) / n as f32));
        }
        let small = egui::FontId::monospace(lay.small_pt);
        let (a, b) = legend_values(*lo, *hi);
        painter.text(bar.left_bottom() + egui::vec2(0.0, 3.0), egui::Align2::LEFT_TOP, a, small.clone(), text);
        painter.text(bar.right_bottom() + egui::vec2(0.0, 3.0), egui::Align2::RIGHT_TOP, b, small.clone(), text);
        painter.text(bar.center_top() - egui::vec2(0.0, 2.0), egui::Align2::CENTER_BOTTOM, label, small, text);
    }
}

/// The scale bar: a round length near 120 px, no longer than the room the layout left.
fn paint_scale_bar(painter: &egui::Painter, lay: &Layout, content: &OverlayContent, ppp: f32, text: egui::Color32) {
    if let (Some(ppmm), Some((at, max_len))) = (content.px_per_mm, lay.scale_at) {
        // A round length near 120 px, no longer than the room left for it.
        let target_mm = (120.0f32).min(max_len) * ppp / ppmm;
        let nice = [0.1f32, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];
        let mm = nice
            .iter()
            .copied()
            .filter(|m| m * ppmm / ppp <= max_len)
            .min_by(|a, b| (a - target_mm).abs().total_cmp(&(b - target_mm).abs()));
        if let Some(mm) = mm {
            let len = mm * ppmm / ppp;
            let (x, y) = (at.x, at.y);
            painter.line_segment([egui::pos2(x, y), egui::pos2(x + len, y)], egui::Stroke::new(3.0, text));
            for xe in [x, x + len] {
                painter.line_segment([egui::pos2(xe, y - 5.0), egui::pos2(xe, y + 5.0)], egui::Stroke::new(2.0, text));
            }
            painter.text(
                egui::pos2(x + len + 8.0, y),
                egui::Align2::LEFT_CENTER,
                format!("{mm} mm"),
                egui::FontId::monospace(lay.small_pt.max(14.0)),
                text,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A monospace measure: 0.6 em per character.
    fn mono(t: &str, pt: f32) -> f32 {
        0.6 * pt * t.chars().count() as f32
    }

    fn content(legend: bool) -> OverlayContent {
        OverlayContent {
            lines: vec![
                OverlayLine::new("quick: copper ball into copper, 1046 m/s, B = 15.3", "copper 1046 m/s B=15.3", 2),
                OverlayLine::new("t =    36.10 µs", "t=36.1 µs", 0),
                OverlayLine::new("crater depth 3.21 mm (h/d 0.342), projectile front 4.00 mm", "h/d 0.342", 1),
                OverlayLine::new("phase: IV oscillation", "IV oscillation", 3),
            ],
            legend: legend.then(|| ("speed, m/s".to_string(), 0.0, 1046.0)),
            px_per_mm: Some(8.0),
        }
    }

    /// The boxes each part covers, points: lines, legend (label, bar, values), scale bar.
    fn boxes(l: &Layout) -> Vec<(String, egui::Rect)> {
        let mut v: Vec<(String, egui::Rect)> = l
            .lines
            .iter()
            .map(|(p, t)| (t.clone(), egui::Rect::from_min_size(*p, egui::vec2(mono(t, FONT_PT), LINE_PT - 1.0))))
            .collect();
        if let Some(b) = l.legend_bar {
            let row = 1.15 * l.small_pt + 2.0;
            v.push((
                "legend".into(),
                egui::Rect::from_min_max(b.min - egui::vec2(0.0, row), b.max + egui::vec2(0.0, row + 3.0)),
            ));
        }
        if let Some((p, len)) = l.scale_at {
            v.push((
                "scale".into(),
                egui::Rect::from_min_max(p - egui::vec2(0.0, 8.0), p + egui::vec2(len + 70.0, 8.0)),
            ));
        }
        v
    }

    #[test]
    fn the_overlay_never_overlaps_and_stays_legible_at_any_size() {
        let sides = [16u32, 24, 40, 64, 100, 120, 160, 200, 240, 320, 480, 720, 1080, 1280, 1920, 4096, 8192];
        for &w in &sides {
            for &h in &sides {
                for legend in [false, true] {
                    let c = content(legend);
                    let l = layout([w, h], &c, &mono);
                    assert!(FONT_PT * l.ppp >= MIN_FONT_PX - 1e-3, "{w}x{h}: text of {} px", FONT_PT * l.ppp);
                    assert!(
                        l.small_pt * l.ppp >= MIN_FONT_PX - 1e-3,
                        "{w}x{h}: legend text of {} px",
                        l.small_pt * l.ppp
                    );
                    if let (Some(bar), Some((label, lo, hi))) = (l.legend_bar, &c.legend) {
                        let (a, b) = legend_values(*lo, *hi);
                        assert!(
                            mono(&a, l.small_pt) + mono(&b, l.small_pt) < bar.width(),
                            "{w}x{h}: the legend's values overlap"
                        );
                        assert!(
                            mono(label, l.small_pt) <= bar.width(),
                            "{w}x{h}: the legend's label is wider than its bar"
                        );
                    }
                    let (sw, sh) = (w as f32 / l.ppp, h as f32 / l.ppp);
                    let b = boxes(&l);
                    for (name, r) in &b {
                        assert!(
                            r.min.x >= 0.0 && r.max.x <= sw + 0.5,
                            "{w}x{h}: {name} leaves the frame sideways: {r:?} in {sw}"
                        );
                        assert!(
                            r.min.y >= 0.0 && r.max.y <= sh + 0.5,
                            "{w}x{h}: {name} leaves the frame: {r:?} in {sh}"
                        );
                    }
                    for i in 0..b.len() {
                        for j in i + 1..b.len() {
                            assert!(!b[i].1.intersects(b[j].1), "{w}x{h}: `{}` overlaps `{}`", b[i].0, b[j].0);
                        }
                    }
                    // Lines are dropped by rank: the time is the last to go.
                    if !l.lines.is_empty() {
                        assert!(
                            l.lines.iter().any(|(_, t)| t.starts_with("t")),
                            "{w}x{h}: lines kept without the time: {:?}",
                            l.lines
                        );
                    }
                }
            }
        }
        // At the default size everything shows in full, the legend beside the text.
        let l = layout([1280, 720], &content(true), &mono);
        assert_eq!(l.lines.len(), 4);
        assert!(l.lines[2].1.starts_with("crater depth"));
        assert!(l.legend_bar.is_some_and(|b| b.top() < 40.0) && l.scale_at.is_some());
        // The golden images' size keeps the time and the depth, in short form.
        let l = layout([160, 120], &content(true), &mono);
        let texts: Vec<&str> = l.lines.iter().map(|(_, t)| t.as_str()).collect();
        assert!(texts.contains(&"h/d 0.342") && texts.iter().any(|t| t.starts_with("t")), "{texts:?}");
    }
}
