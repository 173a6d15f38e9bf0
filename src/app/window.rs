//! The explorer's window: winit events, the wgpu surface, egui-winit input, and presenting.
//! Each frame the [`Explorer`] advances and its renderer draws the particles and overlay
//! into the renderer's own target (the same path as `crater render`); the `present_*` stages
//! copy that target into the view's rectangle of the surface, and egui paints the panel on
//! top. A screenshot composes the same frame into an off-screen texture and reads it back.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use winit::application::ApplicationHandler;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::window::{Window, WindowId};

use super::panel;
use super::state::{Action, Explorer};
use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::gpu::{self, shaders, GpuContext};
use crate::render::output::{encode_png, FrameReader};
use crate::render::Preset;

/// What `crater view` was asked for.
#[derive(Debug, Clone)]
pub struct ViewArgs {
    pub scene: PathBuf,
    pub set: Vec<String>,
    /// Where stills and recordings go.
    pub out_dir: PathBuf,
    /// Inner size of the window, physical pixels.
    pub size: [u32; 2],
    /// Start paused.
    pub paused: bool,
    /// Resolution of the drawn view relative to the window's pixels, [0.25, 1].
    pub resolution: f32,
    /// Exit after this many frames (for tests and scripts).
    pub frames: Option<u64>,
    /// Save the window's image to this PNG after the last of `frames`.
    pub screenshot: Option<PathBuf>,
    /// Play this recording back instead of running `scene` (which is then the recording's).
    pub replay: Option<Arc<crate::replay::Recording>>,
    /// The recorded frame to open on (a replay; default the first).
    pub frame: Option<usize>,
    /// Start a replay playing (it opens paused).
    pub play: bool,
    /// A replay's playback rate, recorded frames per second.
    pub rate: Option<f64>,
}

/// Opens the window and runs until it is closed (or `frames` have been drawn).
pub fn run(args: ViewArgs) -> Result<()> {
    let origin = args.scene.display().to_string();
    let text = match &args.replay {
        Some(_) => String::new(),
        None => crate::scene::read_scene_text(&args.scene)?,
    };
    let event_loop = EventLoop::new().map_err(|e| Error::NoDisplay { reason: display_reason(&e) })?;
    let mut app = App { args, text, origin, win: None, result: Ok(()), frames: 0, first_frame: None };
    event_loop.run_app(&mut app).map_err(|e| Error::Window(e.to_string()))?;
    app.result
}

/// Why the event loop could not start, in the user's terms: winit's message without the
/// source location it carries (a path in the build machine's crate registry).
fn display_reason(e: &winit::error::EventLoopError) -> String {
    let text = e.to_string();
    // winit writes "os error at FILE:LINE: MESSAGE".
    let reason = match text.split_once(".rs:") {
        Some((_, rest)) => rest.split_once(": ").map(|(_, m)| m).unwrap_or(rest),
        None => &text,
    };
    reason.trim_end_matches('.').to_string()
}

struct App {
    args: ViewArgs,
    text: String,
    origin: String,
    win: Option<Win>,
    result: Result<()>,
    frames: u64,
    /// When the first frame was drawn (for the mean frame rate of a `--frames` run).
    first_frame: Option<Instant>,
}

#[derive(Default)]
struct Pointer {
    pos: Option<(f32, f32)>,
    /// Which drag is going on: orbit (left) or pan (right / middle); only drags that began
    /// over the view.
    orbit: bool,
    pan: bool,
    last_click: Option<(Instant, (f32, f32))>,
}

struct Win {
    window: Arc<Window>,
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    explorer: Explorer,
    egui_ctx: egui::Context,
    egui_state: egui_winit::State,
    egui_renderer: egui_wgpu::Renderer,
    present: wgpu::RenderPipeline,
    present_layout: wgpu::BindGroupLayout,
    pointer: Pointer,
    /// The view's rectangle, physical pixels: x, y, width, height.
    view_rect: [u32; 4],
    render_s: f64,
    /// Wall time of a frame's panel, composition and presentation (smoothed), s.
    panel_s: f64,
    repaint_at: Option<Instant>,
}

fn module(ctx: &GpuContext, name: &str) -> Result<wgpu::ShaderModule> {
    shaders::module(&ctx.device, name, &[])
}

fn present_pipeline(
    ctx: &GpuContext,
    format: wgpu::TextureFormat,
) -> Result<(wgpu::RenderPipeline, wgpu::BindGroupLayout)> {
    let d = &ctx.device;
    let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
        label: Some("present"),
        entries: &[wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::FRAGMENT,
            ty: wgpu::BindingType::Texture {
                sample_type: wgpu::TextureSampleType::Float { filterable: false },
                view_dimension: wgpu::TextureViewDimension::D2,
                multisampled: false,
            },
            count: None,
        }],
    });
    let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("present"),
        bind_group_layouts: &[Some(&layout)],
        immediate_size: 0,
    });
    let vs = module(ctx, "present_vertex")?;
    let fs = module(ctx, "present_fragment")?;
    let pipeline = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
        label: Some("present"),
        layout: Some(&pl),
        vertex: wgpu::VertexState {
            module: &vs,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            buffers: &[],
        },
        primitive: wgpu::PrimitiveState::default(),
        depth_stencil: None,
        multisample: wgpu::MultisampleState::default(),
        fragment: Some(wgpu::FragmentState {
            module: &fs,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            targets: &[Some(wgpu::ColorTargetState { format, blend: None, write_mask: wgpu::ColorWrites::ALL })],
        }),
        multiview_mask: None,
        cache: None,
    });
    Ok((pipeline, layout))
}

impl App {
    fn open(&mut self, event_loop: &ActiveEventLoop) -> Result<Win> {
        let [w, h] = self.args.size;
        let attrs = Window::default_attributes()
            .with_title(format!("crater view · {}", self.origin))
            .with_inner_size(winit::dpi::PhysicalSize::new(w, h));
        let window = Arc::new(event_loop.create_window(attrs).map_err(|e| Error::Window(e.to_string()))?);
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_with_display_handle_from_env(Box::new(
            event_loop.owned_display_handle(),
        )));
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| Error::Window(format!("cannot create a drawing surface: {e}")))?;
        // The one device of the run must be able to draw to this window.
        let adapter = gpu::list_adapters(&instance)
            .into_iter()
            .find(|a| a.is_surface_supported(&surface))
            .ok_or_else(|| Error::NoAdapter { detail: format!(" that can draw to the window{}", gpu::env_detail()) })?;
        let ctx = Arc::new(GpuContext::from_adapter(instance, adapter)?);
        let caps = surface.get_capabilities(&ctx.adapter);
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| f.is_srgb())
            .or_else(|| caps.formats.first().copied())
            .ok_or_else(|| Error::Window("the surface offers no pixel format".into()))?;
        let size = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT,
            format,
            width: size.width.max(1),
            height: size.height.max(1),
            present_mode: wgpu::PresentMode::AutoVsync,
            desired_maximum_frame_latency: 2,
            alpha_mode: caps.alpha_modes.first().copied().unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&ctx.device, &config);
        let mut explorer = self.explorer(&ctx)?;
        explorer.render_scale = self.args.resolution.clamp(0.25, 1.0);
        let egui_ctx = egui::Context::default();
        let egui_state = egui_winit::State::new(
            egui_ctx.clone(),
            egui::ViewportId::ROOT,
            &window,
            Some(window.scale_factor() as f32),
            None,
            Some(ctx.limits.max_texture_dimension_2d as usize),
        );
        let egui_renderer = egui_wgpu::Renderer::new(&ctx.device, format, egui_wgpu::RendererOptions::default());
        let (present, present_layout) = present_pipeline(&ctx, format)?;
        eprintln!("adapter: {} · surface {:?} {}x{}", ctx.adapter_name(), format, config.width, config.height);
        Ok(Win {
            window,
            surface,
            config,
            explorer,
            egui_ctx,
            egui_state,
            egui_renderer,
            present,
            present_layout,
            pointer: Pointer::default(),
            view_rect: [0, 0, 0, 0],
            render_s: 0.0,
            panel_s: 0.0,
            repaint_at: None,
        })
    }

    /// The explorer of the window: a live run of the scene, or a replay of the recording.
    fn explorer(&self, ctx: &Arc<GpuContext>) -> Result<Explorer> {
        let ex = match &self.args.replay {
            Some(rec) => {
                let mut ex = Explorer::replay(ctx.clone(), rec.clone(), self.args.out_dir.clone())?;
                // A scripted run draws the finished depth curve (and its seek is timed alone).
                if self.args.frames.is_some() {
                    ex.wait_for_depth();
                }
                if let Some(p) = ex.player_mut() {
                    // A scripted run draws each frame it asks for: the reader is waited for.
                    p.blocking = self.args.frames.is_some();
                    p.seek(self.args.frame.unwrap_or(0));
                    if let Some(r) = self.args.rate {
                        p.rate = r;
                    }
                }
                ex.playing = self.args.play;
                ex
            }
            None => {
                let mut ex = Explorer::new(
                    ctx.clone(),
                    self.text.clone(),
                    self.origin.clone(),
                    self.args.set.clone(),
                    self.args.out_dir.clone(),
                )?;
                ex.playing = !self.args.paused;
                ex
            }
        };
        Ok(ex)
    }

    fn finish(&mut self, event_loop: &ActiveEventLoop, result: Result<()>) {
        if let Some(win) = self.win.as_mut() {
            if let Err(e) = win.explorer.stop_recording() {
                eprintln!("error: finishing the recording: {e}");
            }
            if let Some(s) = &win.explorer.status {
                eprintln!("{s}");
            }
        }
        if self.result.is_ok() {
            self.result = result;
        }
        event_loop.exit();
    }
}

impl Win {
    fn in_view(&self, (x, y): (f32, f32)) -> bool {
        let [vx, vy, vw, vh] = self.view_rect.map(|v| v as f32);
        x >= vx && y >= vy && x < vx + vw && y < vy + vh
    }

    fn key(&mut self, code: KeyCode) -> bool {
        let action = match code {
            KeyCode::Space => Action::TogglePlay,
            KeyCode::Period => Action::Step,
            KeyCode::Comma => Action::StepBack,
            KeyCode::KeyR => Action::Reset,
            KeyCode::Digit1 => Action::Preset(Preset::Section),
            KeyCode::Digit2 => Action::Preset(Preset::Oblique),
            KeyCode::Digit3 => Action::Preset(Preset::Top),
            KeyCode::KeyF => Action::Refit,
            KeyCode::KeyP => Action::SaveView,
            KeyCode::KeyV => Action::ToggleRecord,
            _ => return false,
        };
        self.explorer.apply(action);
        true
    }

    /// Camera control from the pointer; returns whether the view needs drawing again.
    fn pointer_event(&mut self, event: &WindowEvent, egui_has_it: bool) -> bool {
        match event {
            WindowEvent::CursorMoved { position, .. } => {
                let p = (position.x as f32, position.y as f32);
                let moved = if let Some(q) = self.pointer.pos { (p.0 - q.0, p.1 - q.1) } else { (0.0, 0.0) };
                self.pointer.pos = Some(p);
                if self.pointer.orbit {
                    self.explorer.camera.orbit(moved.0, moved.1);
                    return true;
                }
                if self.pointer.pan {
                    self.explorer.camera.pan(moved.0, moved.1, self.view_rect[3]);
                    return true;
                }
                false
            }
            WindowEvent::MouseInput { state, button, .. } => {
                let pressed = *state == ElementState::Pressed;
                if !pressed {
                    match button {
                        MouseButton::Left => self.pointer.orbit = false,
                        MouseButton::Right | MouseButton::Middle => self.pointer.pan = false,
                        _ => {}
                    }
                    return false;
                }
                let Some(p) = self.pointer.pos.filter(|p| !egui_has_it && self.in_view(*p)) else { return false };
                match button {
                    MouseButton::Left => {
                        let now = Instant::now();
                        let double = self.pointer.last_click.is_some_and(|(t, q)| {
                            now.duration_since(t) < Duration::from_millis(400)
                                && (p.0 - q.0).abs() < 6.0
                                && (p.1 - q.1).abs() < 6.0
                        });
                        if double {
                            self.explorer.apply(Action::Refit);
                            self.pointer.last_click = None;
                        } else {
                            self.pointer.last_click = Some((now, p));
                            self.pointer.orbit = true;
                        }
                        true
                    }
                    MouseButton::Right | MouseButton::Middle => {
                        self.pointer.pan = true;
                        false
                    }
                    _ => false,
                }
            }
            WindowEvent::MouseWheel { delta, .. } => {
                if egui_has_it || !self.pointer.pos.is_some_and(|p| self.in_view(p)) {
                    return false;
                }
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => *y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                self.explorer.camera.zoom(lines);
                true
            }
            _ => false,
        }
    }

    /// Advances the explorer, runs the panel, draws the view and presents. With `shot`,
    /// the same frame is also composed off-screen and returned as RGBA8.
    fn frame(&mut self, shot: bool) -> Result<Option<(Vec<u8>, [u32; 2])>> {
        // Pacing: the simulation gets what the frame's target leaves after the panel and,
        // when it is due, the particle view's drawing (sized as in the last frame).
        let last_size = self.explorer.view_size();
        let budget = self.explorer.frame_budget(last_size, self.panel_s);
        self.explorer.tick(budget);
        let t0 = Instant::now();
        let (out, free) = self.run_panel();
        let ppp = out.pixels_per_point;
        let (sw, sh) = (self.config.width, self.config.height);
        let x0 = ((free.min.x * ppp).round().max(0.0) as u32).min(sw.saturating_sub(16));
        let view = [x0, 0, sw - x0, sh];
        self.view_rect = view;
        let (frame_view, draw_s) = self.draw_view(view)?;
        let ctx = self.explorer.context().clone();
        let bind = frame_view.as_ref().map(|v| {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("present"),
                layout: &self.present_layout,
                entries: &[wgpu::BindGroupEntry { binding: 0, resource: wgpu::BindingResource::TextureView(v) }],
            })
        });
        let prims = self.egui_ctx.tessellate(out.shapes, ppp);
        for (id, deltas) in &out.textures_delta.set {
            for delta in deltas.iter() {
                self.egui_renderer.update_texture(&ctx.device, &ctx.queue, *id, delta);
            }
        }
        let screen = egui_wgpu::ScreenDescriptor { size_in_pixels: [sw, sh], pixels_per_point: ppp };
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("window") });
        let extra = self.egui_renderer.update_buffers(&ctx.device, &ctx.queue, &mut enc, &prims, &screen);

        let surface_tex = self.surface_texture(&ctx);
        let compose = |enc: &mut wgpu::CommandEncoder, target: &wgpu::TextureView| {
            let mut pass = enc
                .begin_render_pass(&wgpu::RenderPassDescriptor {
                    label: Some("window"),
                    color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                        view: target,
                        depth_slice: None,
                        resolve_target: None,
                        ops: wgpu::Operations {
                            load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                            store: wgpu::StoreOp::Store,
                        },
                    })],
                    depth_stencil_attachment: None,
                    timestamp_writes: None,
                    occlusion_query_set: None,
                    multiview_mask: None,
                })
                .forget_lifetime();
            if let Some(bind) = &bind {
                pass.set_viewport(view[0] as f32, view[1] as f32, view[2] as f32, view[3] as f32, 0.0, 1.0);
                pass.set_pipeline(&self.present);
                pass.set_bind_group(0, bind, &[]);
                pass.draw(0..3, 0..1);
                pass.set_viewport(0.0, 0.0, sw as f32, sh as f32, 0.0, 1.0);
            }
            self.egui_renderer.render(&mut pass, &prims, &screen);
        };
        let surface_view = surface_tex.as_ref().map(|t| t.texture.create_view(&Default::default()));
        if let Some(v) = &surface_view {
            compose(&mut enc, v);
        }
        let shot_tex = shot.then(|| self.screenshot_texture(&ctx));
        if let Some(t) = &shot_tex {
            compose(&mut enc, &t.create_view(&Default::default()));
        }
        ctx.queue.submit(extra.into_iter().chain([enc.finish()]));
        if let Some(t) = surface_tex {
            self.window.pre_present_notify();
            ctx.queue.present(t);
        }
        for id in &out.textures_delta.free {
            self.egui_renderer.free_texture(id);
        }
        let image = match shot_tex {
            Some(t) => Some((self.read_screenshot(&ctx, &t)?, [sw, sh])),
            None => None,
        };
        ctx.wait()?;
        self.render_s = t0.elapsed().as_secs_f64();
        // The frame's work besides the simulation and the particle view (smoothed).
        let panel = (self.render_s - draw_s).max(0.0);
        self.panel_s = if self.panel_s > 0.0 { 0.7 * self.panel_s + 0.3 * panel } else { panel };
        let delay = out.viewport_output.get(&egui::ViewportId::ROOT).map(|v| v.repaint_delay).unwrap_or(Duration::MAX);
        self.repaint_at = Instant::now().checked_add(delay);
        Ok(image)
    }

    /// Runs the panel over the window's input and applies its actions; returns egui's output
    /// (with the textures of every pass) and the rectangle the panel leaves free.
    fn run_panel(&mut self) -> (egui::FullOutput, egui::Rect) {
        let mut raw = self.egui_state.take_egui_input(&self.window);
        // A frame can take a second on a software adapter, so a whole click (press and
        // release) may arrive in one batch, which egui's widgets do not take as a click. Such
        // a batch gets one pass up to the press, and the rest in the frame's own pass.
        let press = raw.events.iter().position(|e| matches!(e, egui::Event::PointerButton { pressed: true, .. }));
        let early = press
            .filter(|&k| {
                raw.events[k + 1..].iter().any(|e| matches!(e, egui::Event::PointerButton { pressed: false, .. }))
            })
            .map(|k| {
                let rest = raw.events.split_off(k + 1);

                egui::RawInput { events: std::mem::replace(&mut raw.events, rest), ..raw.clone() }
            });
        let mut textures = egui::TexturesDelta::default();
        let mut free = egui::Rect::NOTHING;
        let mut out = None;
        for input in early.into_iter().chain([raw]) {
            let explorer = &mut self.explorer;
            let mut actions = Vec::new();
            let o = self.egui_ctx.run_ui(input, |ui| {
                let (a, r) = panel::show(ui, explorer);
                actions = a;
                free = r;
            });
            for a in actions {
                self.explorer.apply(a);
            }
            let mut o = o;
            textures.append(std::mem::take(&mut o.textures_delta));
            self.egui_state.handle_platform_output(&self.window, std::mem::take(&mut o.platform_output));
            out = Some(o);
        }
        let mut out = out.expect("at least the frame's own pass");
        out.textures_delta = textures;
        (out, free)
    }

    /// The particle view for the window's `view` rectangle (none when it is too small), and
    /// the seconds spent drawing it (0 when the last drawing was reused).
    fn draw_view(&mut self, view: [u32; 4]) -> Result<(Option<wgpu::TextureView>, f64)> {
        if view[2] < 16 || view[3] < 16 {
            return Ok((None, 0.0));
        }
        self.explorer.set_aspect(view[2] as f32 / view[3] as f32);
        // The view may be drawn at a lower resolution (a software adapter's frame rate) and
        // scaled up by the present pass.
        let scale = self.explorer.render_scale.clamp(0.25, 1.0);
        let size = [view[2], view[3]].map(|v| ((v as f32 * scale).round() as u32).max(16));
        let mut draw_s = 0.0;
        let target = if self.explorer.draw_due(size) {
            let t = Instant::now();
            let target = self.explorer.draw(size)?;
            draw_s = t.elapsed().as_secs_f64();
            target
        } else {
            match self.explorer.last_drawing(size) {
                Some(t) => t,
                None => self.explorer.draw(size)?,
            }
        };
        Ok((Some(target.create_view(&Default::default())), draw_s))
    }

    /// The window's next texture, or none this frame (a lost or outdated surface is
    /// configured again for the next one).
    fn surface_texture(&self, ctx: &GpuContext) -> Option<wgpu::SurfaceTexture> {
        match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(t) | wgpu::CurrentSurfaceTexture::Suboptimal(t) => Some(t),
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&ctx.device, &self.config);
                None
            }
            _ => None,
        }
    }

    /// An off-screen texture the size and format of the window, for a screenshot.
    fn screenshot_texture(&self, ctx: &GpuContext) -> wgpu::Texture {
        ctx.device.create_texture(&wgpu::TextureDescriptor {
            label: Some("screenshot"),
            size: wgpu::Extent3d { width: self.config.width, height: self.config.height, depth_or_array_layers: 1 },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: self.config.format,
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        })
    }

    /// The composed window frame `t` as RGBA8.
    fn read_screenshot(&self, ctx: &GpuContext, t: &wgpu::Texture) -> Result<Vec<u8>> {
        let mut reader: FrameReader<()> = FrameReader::new(ctx, [self.config.width, self.config.height]);
        reader.push(ctx, t, ())?;
        let (mut rgba, _) =
            reader.take(ctx)?.ok_or_else(|| Error::Gpu("the screenshot read-back returned nothing".into()))?;
        if matches!(self.config.format, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb) {
            for px in rgba.chunks_exact_mut(4) {
                px.swap(0, 2);
            }
        }
        Ok(rgba)
    }
}

/// The figures of a scripted run (all `frames`, over `span` s; the first one's start-up too).
fn print_figures(win: &Win, frames: u64, span: f64) {
    let ex = &win.explorer;
    eprintln!(
        "{} frames in {span:.2} s ({:.2} fps; the particle view drawn {} times, {:.2} per s); t = {:.3} µs, step {}, N = {}, {:.3e} particle-steps/s; \
         last frame: {} steps at {:.1} ms each, drawing and presenting {:.0} ms; one drawing of the particle view {:.0} ms, the panel {:.0} ms",
        frames,
        frames as f64 / span,
        ex.stats.draws,
        ex.stats.draws as f64 / span,
        ex.time_us(),
        ex.steps(),
        ex.n_particles(),
        // A replay advances no simulation.
        if ex.is_replay() { 0.0 } else { ex.steps() as f64 * ex.n_particles() as f64 / span },
        ex.stats.last_steps,
        ex.stats.step_s * 1e3,
        win.render_s * 1e3,
        ex.stats.draw_s * 1e3,
        win.panel_s * 1e3
    );
    if let Some(p) = ex.player() {
        eprintln!(
            "replay: {} recorded frames shown ({:.2} per s), at frame {} (0 to {}); last seek {}; cache {} of {} frames",
            p.uploads,
            p.uploads as f64 / span,
            p.shown().unwrap_or(0),
            p.frames() - 1,
            p.last_seek_s.map_or("-".into(), |s| format!("{:.0} ms", s * 1e3)),
            p.cached(),
            p.cache_capacity()
        );
    }
}

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.win.is_some() {
            return;
        }
        match self.open(event_loop) {
            Ok(w) => {
                w.window.request_redraw();
                self.win = Some(w);
            }
            Err(e) => self.finish(event_loop, Err(e)),
        }
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(win) = self.win.as_mut() else { return };
        let response = win.egui_state.on_window_event(&win.window, &event);
        let egui_has_it =
            response.consumed || win.egui_ctx.is_pointer_over_egui() || win.egui_ctx.egui_is_using_pointer();
        let mut redraw = response.repaint;
        match &event {
            WindowEvent::CloseRequested => {
                self.finish(event_loop, Ok(()));
                return;
            }
            WindowEvent::Resized(size) => {
                if size.width > 0 && size.height > 0 {
                    win.config.width = size.width;
                    win.config.height = size.height;
                    win.surface.configure(&win.explorer.context().device, &win.config);
                }
                redraw = true;
            }
            WindowEvent::KeyboardInput { event: key, .. }
                if key.state == ElementState::Pressed
                    && !response.consumed
                    && !win.egui_ctx.egui_wants_keyboard_input() =>
            {
                if let PhysicalKey::Code(code) = key.physical_key {
                    redraw |= win.key(code);
                }
            }
            WindowEvent::RedrawRequested => {
                self.frames += 1;
                let first = *self.first_frame.get_or_insert_with(Instant::now);
                let last = self.args.frames.is_some_and(|n| self.frames >= n);
                let shot = last && self.args.screenshot.is_some();
                let result = win.frame(shot);
                if last {
                    print_figures(win, self.frames, first.elapsed().as_secs_f64().max(1e-9));
                }
                match result {
                    Ok(Some((rgba, size))) => {
                        let path = self.args.screenshot.clone().expect("shot implies a path");
                        let r = encode_png(&rgba, size).and_then(|png| write_atomic(&path, &png));
                        if r.is_ok() {
                            eprintln!(
                                "wrote {} ({}x{}) after {} frames",
                                path.display(),
                                size[0],
                                size[1],
                                self.frames
                            );
                        }
                        self.finish(event_loop, r);
                        return;
                    }
                    Ok(None) => {}
                    Err(e) => {
                        self.finish(event_loop, Err(e));
                        return;
                    }
                }
                if last {
                    self.finish(event_loop, Ok(()));
                    return;
                }
            }
            _ => {}
        }
        redraw |= win.pointer_event(&event, egui_has_it);
        if redraw {
            win.window.request_redraw();
        }
    }

    fn about_to_wait(&mut self, event_loop: &ActiveEventLoop) {
        let Some(win) = self.win.as_mut() else { return };
        let now = Instant::now();
        let busy = win.explorer.playing || self.args.frames.is_some() || win.pointer.orbit || win.pointer.pan;
        if busy || win.repaint_at.is_some_and(|t| t <= now) {
            win.window.request_redraw();
            event_loop.set_control_flow(ControlFlow::Poll);
        } else {
            // Paused and idle: nothing changes until input arrives or egui asks for a repaint
            // (an animation, a tooltip).
            event_loop.set_control_flow(match win.repaint_at {
                Some(t) => ControlFlow::WaitUntil(t),
                None => ControlFlow::Wait,
            });
        }
    }
}
