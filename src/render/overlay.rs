//! The text and legend drawn over each frame, painted by egui into the off-screen target
//! through egui-wgpu (so the interactive window can reuse it).

use crate::gpu::GpuContext;

/// What the overlay shows.
#[derive(Debug, Clone, Default)]
pub struct OverlayContent {
    /// Lines at the top left (scene, time, depth).
    pub lines: Vec<String>,
    /// A colour legend: label with units, and the range's ends.
    pub legend: Option<(String, f32, f32)>,
    /// Scale bar: pixels per mm.
    pub px_per_mm: Option<f32>,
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
        let ppp = (h / 720.0).max(0.5);
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(w / ppp, h / ppp))),
            ..Default::default()
        };
        self.egui.set_pixels_per_point(ppp);
        let out = self.egui.run_pass(input, |c| {
            let painter = c.layer_painter(egui::LayerId::new(egui::Order::Foreground, egui::Id::unique("overlay")));
            let font = egui::FontId::monospace(15.0);
            let text = egui::Color32::from_gray(235);
            let shadow = egui::Color32::from_black_alpha(200);
            let mut y = 10.0;
            for line in &content.lines {
                painter.text(egui::pos2(11.0, y + 1.0), egui::Align2::LEFT_TOP, line, font.clone(), shadow);
                painter.text(egui::pos2(10.0, y), egui::Align2::LEFT_TOP, line, font.clone(), text);
                y += 19.0;
            }
            let sw = w / ppp;
            let sh = h / ppp;
            if let Some((label, lo, hi)) = &content.legend {
                let bar = egui::Rect::from_min_size(egui::pos2(sw - 250.0, 14.0), egui::vec2(220.0, 14.0));
                let n = 64;
                for k in 0..n {
                    let x0 = bar.left() + bar.width() * k as f32 / n as f32;
                    let x1 = bar.left() + bar.width() * (k + 1) as f32 / n as f32;
                    let r = egui::Rect::from_min_max(egui::pos2(x0, bar.top()), egui::pos2(x1 + 0.5, bar.bottom()));
                    painter.rect_filled(r, 0.0, viridis((k as f32 + 0.5) / n as f32));
                }
                let small = egui::FontId::monospace(13.0);
                painter.text(bar.left_bottom() + egui::vec2(0.0, 3.0), egui::Align2::LEFT_TOP, format!("{lo:.3}"), small.clone(), text);
                painter.text(bar.right_bottom() + egui::vec2(0.0, 3.0), egui::Align2::RIGHT_TOP, format!("{hi:.3}"), small.clone(), text);
                painter.text(bar.center_top() - egui::vec2(0.0, 2.0), egui::Align2::CENTER_BOTTOM, label, small, text);
            }
            if let Some(ppmm) = content.px_per_mm {
                // A round length near 120 px.
                let target_mm = 120.0 * ppp / ppmm;
                let nice = [0.1f32, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0];
                let mm = nice.iter().copied().min_by(|a, b| (a - target_mm).abs().total_cmp(&(b - target_mm).abs())).unwrap_or(1.0);
                let len = mm * ppmm / ppp;
                let y = sh - 24.0;
                let x = 14.0;
                painter.line_segment([egui::pos2(x, y), egui::pos2(x + len, y)], egui::Stroke::new(3.0, text));
                for xe in [x, x + len] {
                    painter.line_segment([egui::pos2(xe, y - 5.0), egui::pos2(xe, y + 5.0)], egui::Stroke::new(2.0, text));
                }
                painter.text(egui::pos2(x + len + 8.0, y), egui::Align2::LEFT_CENTER, format!("{mm} mm"), egui::FontId::monospace(14.0), text);
            }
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
