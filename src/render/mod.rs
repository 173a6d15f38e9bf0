//! The renderer: instanced sphere impostors drawn from the simulation's buffers on the same
//! device (nothing goes through the CPU), into an off-screen target with 4x MSAA, then the
//! egui overlay, then an optional read-back to RGBA8. A compute pass first copies the
//! particles that can show (surface layers, the cut face, ejecta; `sphere_cull.wgsl`) into
//! compact instance buffers and counts them for an indirect draw. Knows nothing of windows:
//! the interactive explorer wraps it.

pub mod camera;
pub mod job;
pub mod output;
pub mod overlay;

use bytemuck::{Pod, Zeroable};
use glam::{Mat4, Vec3};

use crate::error::{Error, Result};
use crate::gpu::{shaders, GpuContext};
use crate::sim::buffers as buf;
use crate::sim::plan::Drawn;
use crate::sim::Simulation;
pub use camera::{Bounds, Camera, Preset};
pub use overlay::{Overlay, OverlayContent, OverlayLine};

/// The renderer's uniforms (`RenderParams` in shaders/common/render.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct RenderParams {
    pub view: [[f32; 4]; 4],
    pub proj: [[f32; 4]; 4],
    pub plane: [f32; 4],
    pub light: [f32; 4],
    pub ball_color: [f32; 4],
    pub plate_color: [f32; 4],
    pub mode: u32,
    pub radius: f32,
    pub range_min: f32,
    pub range_max: f32,
    pub cut: u32,
    /// The plate's drift along z (recoil), a; displacement is measured in the plate's frame.
    pub drift_z: f32,
    /// A ball particle's mass, m (1 with one metal), for the kinetic-energy colours.
    pub ball_mass: f32,
    pub _pad: u32,
}

/// How particles are coloured.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum ColorMode {
    /// Ball and plate in two colours.
    Body,
    /// |v|, with the viridis map.
    Speed,
    /// m v^2 / 2, with the viridis map.
    Kinetic,
    /// Distance from the initial site, with the viridis map (needs the `displacement` effect).
    Displacement,
    /// Broken nearest-neighbour bonds per particle, with the viridis map (needs the `damage`
    /// effect).
    Damage,
}

impl std::str::FromStr for ColorMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "body" => Ok(ColorMode::Body),
            "speed" => Ok(ColorMode::Speed),
            "kinetic" => Ok(ColorMode::Kinetic),
            "displacement" => Ok(ColorMode::Displacement),
            "damage" => Ok(ColorMode::Damage),
            _ => Err(format!("unknown colour mode `{s}` (allowed: body, speed, kinetic, displacement, damage)")),
        }
    }
}

/// One frame's view: camera, colours, cut-away.
#[derive(Debug, Clone, Copy)]
pub struct View {
    pub camera: Camera,
    pub color: ColorMode,
    /// Colour-map range in reduced units (a/tau for speed, E for kinetic energy).
    pub range: (f32, f32),
    /// Cut-away plane n . p = d, hiding n . p > d; `None` shows everything.
    pub cut: Option<(Vec3, f32)>,
    /// Sphere radius, a.
    pub radius: f32,
    /// The plate's drift along z since the start (from the depth probe's surface), a.
    pub drift_z: f32,
}

pub const TARGET_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// What the multisampled spheres' pass writes where the adapter can view the frame in another
/// format (`DownlevelFlags::VIEW_FORMATS`; Vulkan, not GL): the frame's bytes through a non-sRGB view,
/// the fragment stage encoding sRGB itself (its `srgb_out` section), once a fragment. A
/// multisampled sRGB target is encoded sample by sample on lavapipe, which took 29 of the
/// 83 ms of a 4x frame of the quick scene; the resolve then averages encoded samples.
const SPHERE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
pub const MSAA: u32 = 4;
const BACKGROUND: wgpu::Color = wgpu::Color { r: 0.035, g: 0.04, b: 0.05, a: 1.0 };

/// The culling pass's uniforms (`CullParams` in shaders/sphere_cull.wgsl).
#[repr(C)]
#[derive(Clone, Copy, Debug, Pod, Zeroable)]
pub struct CullParams {
    pub plane: [f32; 4],
    pub cut: u32,
    pub n_particles: u32,
    pub min_count: u32,
    pub layer: f32,
}

/// Neighbours within 1.5 nearest-neighbour distances of a particle in the bulk of an FCC
/// lattice (12 + 6); fewer means one of the top two layers of a free surface.
const BULK_COUNT: u32 = 18;
/// Depth of the cut face that is drawn, a (two layers of the lattice and then some).
const CUT_LAYER: f32 = 2.0;

/// The compact instance buffers of the culled draw, sized for `capacity` particles.
struct Instances {
    capacity: usize,
    pos: wgpu::Buffer,
    vel: wgpu::Buffer,
    pos0: wgpu::Buffer,
    damage: wgpu::Buffer,
}

pub struct Renderer {
    pipeline: wgpu::RenderPipeline,
    cull: wgpu::ComputePipeline,
    cull_uniform: wgpu::Buffer,
    args: wgpu::Buffer,
    instances: Option<Instances>,
    /// Whether hidden particles are skipped (on by default).
    pub culling: bool,
    /// Whether the last frame was culled, and its instance count once read back
    /// (`last_drawn`).
    last_culled: bool,
    drawn: Option<u32>,
    uniform: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// The multisampled colour target (none with one sample: the spheres go to `target`).
    msaa: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
    target: wgpu::Texture,
    target_view: wgpu::TextureView,
    /// The view of `target` the spheres' pass writes (or resolves) to: in SPHERE_FORMAT where
    /// the adapter allows, else `target_view`'s format. Its clear colour matches.
    sphere_view: wgpu::TextureView,
    background: wgpu::Color,
    overlay: Overlay,
    pub size: [u32; 2],
    /// The body colours of [`ColorMode::Body`] ([`Palette::for_scene`]; the one-metal
    /// colours by default).
    pub palette: Palette,
}

/// The colours of ball and plate in [`ColorMode::Body`], linear RGBA, and the ball's mass for
/// [`ColorMode::Kinetic`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Palette {
    pub ball: [f32; 4],
    pub plate: [f32; 4],
    /// A ball particle's mass in the plate's units, m, for the kinetic-energy colours (1 with
    /// one metal).
    pub ball_mass: f32,
}

impl Default for Palette {
    /// One metal: the bodies apart, an orange ball and a blue plate.
    fn default() -> Self {
        Palette { ball: [0.93, 0.55, 0.18, 1.0], plate: [0.45, 0.62, 0.80, 1.0], ball_mass: 1.0 }
    }
}

/// The colour of a built-in metal when ball and plate are different metals (copper keeps the
/// ball's orange; steel blue-grey, aluminium silver, duralumin pale green).
fn metal_color(name: &str) -> Option<[f32; 4]> {
    Some(match name {
        "copper" => [0.93, 0.55, 0.18, 1.0],
        "steel" => [0.36, 0.42, 0.52, 1.0],
        "aluminium" => [0.82, 0.84, 0.87, 1.0],
        "duralumin" => [0.62, 0.76, 0.58, 1.0],
        _ => return None,
    })
}

impl Palette {
    /// A scene's colours: with one metal the default (the bodies apart); with two, each body
    /// its metal's colour, a user metal keeping its body's default.
    pub fn for_scene(scene: &crate::scene::Scene) -> Self {
        let d = Palette::default();
        if !scene.two_metals() {
            return d;
        }
        Palette {
            ball: metal_color(&scene.projectile.metal.name).unwrap_or(d.ball),
            plate: metal_color(&scene.target.metal.name).unwrap_or(d.plate),
            ball_mass: scene.ball_material().map_or(1.0, |m| m.mass as f32),
        }
    }
}

fn module(ctx: &GpuContext, name: &str) -> Result<wgpu::ShaderModule> {
    module_with(ctx, name, &[])
}

/// A stage built with `defines` set (its `//#if` sections, `gpu::shaders::source_with`).
fn module_with(ctx: &GpuContext, name: &str, defines: &[&str]) -> Result<wgpu::ShaderModule> {
    shaders::module(&ctx.device, name, defines)
}

/// The particles a frame is drawn from: buffers on the renderer's device, one entry per
/// particle, as the simulation lays them out (`vec4<f32>` positions with the flags in w,
/// velocities, start positions; a `u32` broken-bond mask). A live run gives its own buffers
/// ([`Particles::of`]); a replay uploads recorded frames into buffers of the same layout.
#[derive(Clone, Copy)]
pub struct Particles<'a> {
    pub pos: &'a wgpu::Buffer,
    pub vel: &'a wgpu::Buffer,
    /// Start positions (the `displacement` colour mode), if any.
    pub pos0: Option<&'a wgpu::Buffer>,
    /// Broken-bond masks (the `damage` colour mode), if any.
    pub damage: Option<&'a wgpu::Buffer>,
    /// Neighbour counts within 1.5 nearest-neighbour distances in each `vec4`'s w (the force
    /// kernels' `force` buffer); without them every particle is drawn (no culling).
    pub neighbours: Option<&'a wgpu::Buffer>,
    pub n: usize,
}

impl<'a> Particles<'a> {
    /// The live simulation's buffers.
    pub fn of(sim: &'a Simulation) -> Result<Self> {
        let (Some(pos), Some(vel)) = (sim.drawn(Drawn::Position), sim.drawn(Drawn::Velocity)) else {
            return Err(Error::Gpu("the simulation has no pos/vel buffers".into()));
        };
        Ok(Self {
            pos,
            vel,
            pos0: sim.drawn(Drawn::StartSite),
            damage: sim.drawn(Drawn::DamageMask),
            neighbours: sim.buffer(buf::FORCE),
            n: sim.n_particles(),
        })
    }

    /// The buffers the spheres are drawn from: position, velocity, start position and damage
    /// mask (the last two where the colour mode needs them; otherwise any buffer of at least 4
    /// bytes per particle stands in).
    fn sources(&self, view: &View) -> Result<[&'a wgpu::Buffer; 4]> {
        let pos0 = match (view.color, self.pos0) {
            (_, Some(b)) => b,
            (ColorMode::Displacement, None) => {
                return Err(Error::Gpu(
                    "colour mode `displacement` needs the scene's `displacement` effect (initial sites)".into(),
                ))
            }
            (_, None) => self.pos,
        };
        let damage = match (view.color, self.damage) {
            (_, Some(b)) => b,
            (ColorMode::Damage, None) => {
                return Err(Error::Gpu("colour mode `damage` needs the scene's `damage` effect (bond masks)".into()))
            }
            // Unused outside the damage mode; any buffer of at least 4 bytes per particle.
            (_, None) => self.pos,
        };
        Ok([self.pos, self.vel, pos0, damage])
    }
}

/// The sphere impostors' pipeline, its uniform buffer and bind group.
struct Spheres {
    pipeline: wgpu::RenderPipeline,
    uniform: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

impl Spheres {
    fn new(ctx: &GpuContext, samples: u32, sphere_format: wgpu::TextureFormat, own_srgb: bool) -> Result<Self> {
        let d = &ctx.device;
        let vs = module(ctx, "sphere_vertex")?;
        let fs = module_with(ctx, "sphere_fragment", if own_srgb { &["srgb_out"] } else { &[] })?;
        let uniform = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("render params"),
            size: std::mem::size_of::<RenderParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = d.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("render params"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let bind_group = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("render params"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry { binding: 0, resource: uniform.as_entire_binding() }],
        });
        let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("spheres"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = d.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("spheres"),
            layout: Some(&pl),
            vertex: wgpu::VertexState {
                module: &vs,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                buffers: &INSTANCE_LAYOUTS,
            },
            primitive: wgpu::PrimitiveState { topology: wgpu::PrimitiveTopology::TriangleStrip, ..Default::default() },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH_FORMAT,
                depth_write_enabled: Some(true),
                depth_compare: Some(wgpu::CompareFunction::Less),
                stencil: Default::default(),
                bias: Default::default(),
            }),
            multisample: wgpu::MultisampleState { count: samples, ..Default::default() },
            fragment: Some(wgpu::FragmentState {
                module: &fs,
                entry_point: Some("main"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: sphere_format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        Ok(Self { pipeline, uniform, bind_group })
    }
}

/// One vec4<f32> per particle at `location`.
const fn instance_vec4(location: u32) -> [wgpu::VertexAttribute; 1] {
    [wgpu::VertexAttribute { format: wgpu::VertexFormat::Float32x4, offset: 0, shader_location: location }]
}
const POS_ATTR: [wgpu::VertexAttribute; 1] = instance_vec4(0);
const VEL_ATTR: [wgpu::VertexAttribute; 1] = instance_vec4(1);
const POS0_ATTR: [wgpu::VertexAttribute; 1] = instance_vec4(2);
/// The damage effect's bit mask of broken bonds, one u32 per particle.
const DAMAGE_ATTR: [wgpu::VertexAttribute; 1] =
    [wgpu::VertexAttribute { format: wgpu::VertexFormat::Uint32, offset: 0, shader_location: 3 }];

/// The sphere stage's instance buffers: position, velocity, start position, damage mask.
const INSTANCE_LAYOUTS: [Option<wgpu::VertexBufferLayout<'static>>; 4] = [
    Some(wgpu::VertexBufferLayout {
        array_stride: 16,
        step_mode: wgpu::VertexStepMode::Instance,
        attributes: &POS_ATTR,
    }),
    Some(wgpu::VertexBufferLayout {
        array_stride: 16,
        step_mode: wgpu::VertexStepMode::Instance,
        attributes: &VEL_ATTR,
    }),
    Some(wgpu::VertexBufferLayout {
        array_stride: 16,
        step_mode: wgpu::VertexStepMode::Instance,
        attributes: &POS0_ATTR,
    }),
    Some(wgpu::VertexBufferLayout {
        array_stride: 4,
        step_mode: wgpu::VertexStepMode::Instance,
        attributes: &DAMAGE_ATTR,
    }),
];

/// The frame's textures: the multisampled colour target (none with one sample), depth, the
/// resolved frame and its two views.
struct Targets {
    msaa: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
    target: wgpu::Texture,
    target_view: wgpu::TextureView,
    sphere_view: wgpu::TextureView,
}

impl Targets {
    fn new(d: &wgpu::Device, size: [u32; 2], samples: u32, sphere_format: wgpu::TextureFormat, own_srgb: bool) -> Self {
        let views = [sphere_format];
        let tex = |label, format, samples, usage, view_formats: &[wgpu::TextureFormat]| {
            d.create_texture(&wgpu::TextureDescriptor {
                label: Some(label),
                size: wgpu::Extent3d { width: size[0], height: size[1], depth_or_array_layers: 1 },
                mip_level_count: 1,
                sample_count: samples,
                dimension: wgpu::TextureDimension::D2,
                format,
                usage,
                view_formats,
            })
        };
        let msaa = (samples > 1).then(|| {
            tex("msaa", sphere_format, samples, wgpu::TextureUsages::RENDER_ATTACHMENT, &[])
                .create_view(&Default::default())
        });
        let depth = tex("depth", DEPTH_FORMAT, samples, wgpu::TextureUsages::RENDER_ATTACHMENT, &[])
            .create_view(&Default::default());
        let target = tex(
            "frame",
            TARGET_FORMAT,
            1,
            wgpu::TextureUsages::RENDER_ATTACHMENT
                | wgpu::TextureUsages::COPY_SRC
                | wgpu::TextureUsages::TEXTURE_BINDING,
            if own_srgb { &views } else { &[] },
        );
        let target_view = target.create_view(&Default::default());
        let sphere_view =
            target.create_view(&wgpu::TextureViewDescriptor { format: Some(sphere_format), ..Default::default() });
        Self { msaa, depth, target, target_view, sphere_view }
    }
}

/// The culling pass: its pipeline, uniform buffer and the indirect draw's arguments.
struct Culler {
    pipeline: wgpu::ComputePipeline,
    uniform: wgpu::Buffer,
    args: wgpu::Buffer,
}

impl Culler {
    fn new(ctx: &GpuContext) -> Result<Self> {
        let d = &ctx.device;
        let cs = module(ctx, "sphere_cull")?;
        let pipeline = d.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("sphere_cull"),
            layout: None,
            module: &cs,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        let uniform = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("cull params"),
            size: std::mem::size_of::<CullParams>() as u64,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let args = d.create_buffer(&wgpu::BufferDescriptor {
            label: Some("draw args"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::INDIRECT
                | wgpu::BufferUsages::COPY_DST
                | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        Ok(Self { pipeline, uniform, args })
    }
}

impl Renderer {
    pub fn new(ctx: &GpuContext, size: [u32; 2]) -> Result<Self> {
        Self::with_samples(ctx, size, MSAA)
    }

    /// A renderer with `samples` per pixel: [`MSAA`] (4, what `crater render` and the goldens
    /// use) or 1 (no multisampling: the explorer's choice on a software adapter, where
    /// resolving four samples a pixel is most of a frame's fixed cost).
    pub fn with_samples(ctx: &GpuContext, size: [u32; 2], samples: u32) -> Result<Self> {
        let samples = if samples > 1 { MSAA } else { 1 };
        let max = ctx.limits.max_texture_dimension_2d;
        if size[0] == 0 || size[1] == 0 || size[0] > max || size[1] > max {
            return Err(Error::Gpu(format!("frame size {}x{} is outside 1..={max} pixels", size[0], size[1])));
        }
        let scope = ctx.device.push_error_scope(wgpu::ErrorFilter::Validation);
        // With one sample the target's own encoding measured cheaper than the stage's (34.6 ms
        // a frame of the quick scene on lavapipe against 38.3, separate runs), so it stays.
        let own_srgb =
            samples > 1 && ctx.adapter.get_downlevel_capabilities().flags.contains(wgpu::DownlevelFlags::VIEW_FORMATS);
        let sphere_format = if own_srgb { SPHERE_FORMAT } else { TARGET_FORMAT };
        let spheres = Spheres::new(ctx, samples, sphere_format, own_srgb)?;
        let targets = Targets::new(&ctx.device, size, samples, sphere_format, own_srgb);
        // The clear colour as the spheres' target stores it (encoded by hand when it is not sRGB).
        let background = if own_srgb {
            let e = |c: f64| if c <= 0.0031308 { 12.92 * c } else { 1.055 * c.powf(1.0 / 2.4) - 0.055 };
            wgpu::Color { r: e(BACKGROUND.r), g: e(BACKGROUND.g), b: e(BACKGROUND.b), a: BACKGROUND.a }
        } else {
            BACKGROUND
        };
        let overlay = Overlay::new(ctx, TARGET_FORMAT);
        let culler = Culler::new(ctx)?;
        if let Some(e) = pollster::block_on(scope.pop()) {
            return Err(Error::Gpu(format!("creating the renderer failed validation: {e}")));
        }
        Ok(Self {
            pipeline: spheres.pipeline,
            cull: culler.pipeline,
            cull_uniform: culler.uniform,
            args: culler.args,
            instances: None,
            culling: true,
            last_culled: false,
            drawn: None,
            uniform: spheres.uniform,
            bind_group: spheres.bind_group,
            msaa: targets.msaa,
            depth: targets.depth,
            target: targets.target,
            target_view: targets.target_view,
            sphere_view: targets.sphere_view,
            background,
            overlay,
            size,
            palette: Palette::default(),
        })
    }

    pub fn target(&self) -> &wgpu::Texture {
        &self.target
    }

    /// Draws the particles of `sim` and the overlay into the target.
    pub fn draw(&mut self, ctx: &GpuContext, sim: &Simulation, view: &View, overlay: &OverlayContent) -> Result<()> {
        self.draw_particles(ctx, &Particles::of(sim)?, view, overlay)
    }

    /// Draws `particles` (a live run's buffers or a recorded frame's) and the overlay into the
    /// target.
    pub fn draw_particles(
        &mut self,
        ctx: &GpuContext,
        particles: &Particles<'_>,
        view: &View,
        overlay: &OverlayContent,
    ) -> Result<()> {
        let [pos, vel, pos0, damage] = particles.sources(view)?;
        let params = self.params(view);
        ctx.queue.write_buffer(&self.uniform, 0, bytemuck::bytes_of(&params));
        let mut enc = ctx.device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        let n = particles.n;
        // The culled instances need the neighbour counts (the force kernels' `force`).
        let culled = match (self.culling, particles.neighbours) {
            (true, Some(force)) if n > 0 => {
                self.cull_into(ctx, &mut enc, [pos, vel, pos0, damage, force], n, params.plane, params.cut);
                true
            }
            _ => false,
        };
        self.spheres(&mut enc, culled, [pos, vel, pos0, damage], n);
        self.overlay.paint(ctx, &mut enc, &self.target_view, self.size, overlay);
        ctx.queue.submit([enc.finish()]);
        self.last_culled = culled;
        self.drawn = None;
        Ok(())
    }

    /// The uniforms of a frame of `view`.
    fn params(&self, view: &View) -> RenderParams {
        let aspect = self.size[0] as f32 / self.size[1] as f32;
        let v: Mat4 = view.camera.view();
        let light_world = Vec3::new(-0.4, -0.8, 0.9).normalize();
        let light = v.transform_vector3(light_world).normalize();
        let (plane, cut) = match view.cut {
            Some((n, d)) => ([n.x, n.y, n.z, d], 1),
            None => ([0.0; 4], 0),
        };
        RenderParams {
            view: v.to_cols_array_2d(),
            proj: view.camera.proj(aspect).to_cols_array_2d(),
            plane,
            light: [light.x, light.y, light.z, 0.0],
            ball_color: self.palette.ball,
            plate_color: self.palette.plate,
            mode: match view.color {
                ColorMode::Body => 0,
                ColorMode::Speed => 1,
                ColorMode::Kinetic => 2,
                ColorMode::Displacement => 3,
                ColorMode::Damage => 4,
            },
            radius: view.radius,
            range_min: view.range.0,
            range_max: view.range.1,
            cut,
            drift_z: view.drift_z,
            ball_mass: self.palette.ball_mass,
            _pad: 0,
        }
    }

    /// Records the spheres' pass: the culled instances (`culled`) or all `n` particles of
    /// `instances` (position, velocity, start position, damage mask).
    fn spheres(&self, enc: &mut wgpu::CommandEncoder, culled: bool, instances: [&wgpu::Buffer; 4], n: usize) {
        let [pos, vel, pos0, damage] = instances;
        let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("spheres"),
            color_attachments: &[Some(match &self.msaa {
                Some(msaa) => wgpu::RenderPassColorAttachment {
                    view: msaa,
                    depth_slice: None,
                    resolve_target: Some(&self.sphere_view),
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(self.background), store: wgpu::StoreOp::Discard },
                },
                None => wgpu::RenderPassColorAttachment {
                    view: &self.sphere_view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations { load: wgpu::LoadOp::Clear(self.background), store: wgpu::StoreOp::Store },
                },
            })],
            depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
                view: &self.depth,
                depth_ops: Some(wgpu::Operations { load: wgpu::LoadOp::Clear(1.0), store: wgpu::StoreOp::Discard }),
                stencil_ops: None,
            }),
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        match (culled, &self.instances) {
            (true, Some(inst)) => {
                pass.set_vertex_buffer(0, inst.pos.slice(..));
                pass.set_vertex_buffer(1, inst.vel.slice(..));
                pass.set_vertex_buffer(2, inst.pos0.slice(..));
                pass.set_vertex_buffer(3, inst.damage.slice(..));
                pass.draw_indirect(&self.args, 0);
            }
            _ => {
                pass.set_vertex_buffer(0, pos.slice(..));
                pass.set_vertex_buffer(1, vel.slice(..));
                pass.set_vertex_buffer(2, pos0.slice(..));
                pass.set_vertex_buffer(3, damage.slice(..));
                pass.draw(0..4, 0..n as u32);
            }
        }
    }

    /// Records the cull pass: the particles that can show, copied into the compact instance
    /// buffers, their count in the indirect draw's arguments.
    fn cull_into(
        &mut self,
        ctx: &GpuContext,
        enc: &mut wgpu::CommandEncoder,
        src: [&wgpu::Buffer; 5],
        n: usize,
        plane: [f32; 4],
        cut: u32,
    ) {
        let d = &ctx.device;
        if self.instances.as_ref().is_none_or(|i| i.capacity < n) {
            let buf = |label, bytes: usize| {
                d.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: (bytes * n.max(1)) as u64,
                    usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::VERTEX,
                    mapped_at_creation: false,
                })
            };
            self.instances = Some(Instances {
                capacity: n,
                pos: buf("instances pos", 16),
                vel: buf("instances vel", 16),
                pos0: buf("instances pos0", 16),
                damage: buf("instances damage", 4),
            });
        }
        let Some(inst) = &self.instances else { return };
        let params = CullParams { plane, cut, n_particles: n as u32, min_count: BULK_COUNT, layer: CUT_LAYER };
        ctx.queue.write_buffer(&self.cull_uniform, 0, bytemuck::bytes_of(&params));
        ctx.queue.write_buffer(&self.args, 0, bytemuck::cast_slice(&[4u32, 0, 0, 0]));
        let entries: Vec<wgpu::BindGroupEntry> = [
            &self.cull_uniform,
            src[0],
            src[1],
            src[2],
            src[3],
            src[4],
            &inst.pos,
            &inst.vel,
            &inst.pos0,
            &inst.damage,
            &self.args,
        ]
        .iter()
        .enumerate()
        .map(|(i, b)| wgpu::BindGroupEntry { binding: i as u32, resource: b.as_entire_binding() })
        .collect();
        let bind = d.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("sphere_cull"),
            layout: &self.cull.get_bind_group_layout(0),
            entries: &entries,
        });
        let groups = crate::sim::plan::dispatch_1d(
            n as u64,
            crate::sim::params::WG as u64,
            ctx.limits.max_compute_workgroups_per_dimension,
        );
        let mut pass =
            enc.begin_compute_pass(&wgpu::ComputePassDescriptor { label: Some("sphere_cull"), timestamp_writes: None });
        pass.set_pipeline(&self.cull);
        pass.set_bind_group(0, &bind, &[]);
        pass.dispatch_workgroups(groups[0], groups[1], groups[2]);
    }

    /// The number of particles the last culled frame drew (a read-back; for benchmarks and
    /// tests). `None` when the last frame was not culled.
    pub fn last_drawn(&mut self, ctx: &GpuContext) -> Result<Option<u32>> {
        if self.drawn.is_none() && self.last_culled {
            let v: Vec<u32> = crate::gpu::readback::read_vec(ctx, &self.args, 4)?;
            self.drawn = Some(v[1]);
        }
        Ok(self.drawn)
    }
}
