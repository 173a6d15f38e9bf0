//! The shader registry: the core's and the renderer's WGSL stages, embedded at build time
//! (an effect's stages come with it, `sim::effects::Descriptor::stages`; `sim::stage_source`
//! finds a stage in either), and the expansion every stage goes through. A stage file pulls shared
//! declarations from `shaders/common/` with `//#include common/NAME.wgsl` lines, resolved
//! here (WGSL has no include of its own). A stage that a plan builds in variants keeps the
//! optional parts between `//#if NAME`, `//#else` and `//#endif` lines (they nest); NAME is
//! one of the defines the plan passes (the `define` of each fused part: an effect's name, or
//! a core pass's label such as `nlist_ref`; see `PassSpec::parts`).

const COMMON: &[(&str, &str)] = &[
    ("common/params.wgsl", include_str!("../../shaders/common/params.wgsl")),
    ("common/step.wgsl", include_str!("../../shaders/common/step.wgsl")),
    ("common/render.wgsl", include_str!("../../shaders/common/render.wgsl")),
    ("common/shade.wgsl", include_str!("../../shaders/common/shade.wgsl")),
    ("common/absorb.wgsl", include_str!("../../shaders/common/absorb.wgsl")),
    ("common/nlist.wgsl", include_str!("../../shaders/common/nlist.wgsl")),
];

/// The core's and the renderer's stages: (label = file stem, source). One entry point
/// (`main`) per file.
pub const STAGES: &[(&str, &str)] = &[
    ("bin_count", include_str!("../../shaders/bin_count.wgsl")),
    ("scan_blocks", include_str!("../../shaders/scan_blocks.wgsl")),
    ("scan_block_sums", include_str!("../../shaders/scan_block_sums.wgsl")),
    ("scan_add", include_str!("../../shaders/scan_add.wgsl")),
    ("bin_scatter", include_str!("../../shaders/bin_scatter.wgsl")),
    ("bin_order", include_str!("../../shaders/bin_order.wgsl")),
    ("lj_force", include_str!("../../shaders/lj_force.wgsl")),
    ("lj_force_list", include_str!("../../shaders/lj_force_list.wgsl")),
    ("nlist_ref", include_str!("../../shaders/nlist_ref.wgsl")),
    ("nlist_pad", include_str!("../../shaders/nlist_pad.wgsl")),
    ("nlist_expand", include_str!("../../shaders/nlist_expand.wgsl")),
    ("nlist_build", include_str!("../../shaders/nlist_build.wgsl")),
    ("nlist_check", include_str!("../../shaders/nlist_check.wgsl")),
    ("nlist_decide", include_str!("../../shaders/nlist_decide.wgsl")),
    ("verlet_kick_drift", include_str!("../../shaders/verlet_kick_drift.wgsl")),
    ("verlet_kick", include_str!("../../shaders/verlet_kick.wgsl")),
    ("verlet_kick_drift_f64", include_str!("../../shaders/verlet_kick_drift_f64.wgsl")),
    ("verlet_kick_f64", include_str!("../../shaders/verlet_kick_f64.wgsl")),
    ("motion_max", include_str!("../../shaders/motion_max.wgsl")),
    ("depth_histogram", include_str!("../../shaders/depth_histogram.wgsl")),
    ("sum_partials", include_str!("../../shaders/sum_partials.wgsl")),
    ("sum_partials4", include_str!("../../shaders/sum_partials4.wgsl")),
    ("sphere_cull", include_str!("../../shaders/sphere_cull.wgsl")),
    ("sphere_vertex", include_str!("../../shaders/sphere_vertex.wgsl")),
    ("sphere_fragment", include_str!("../../shaders/sphere_fragment.wgsl")),
    ("present_vertex", include_str!("../../shaders/present_vertex.wgsl")),
    ("present_fragment", include_str!("../../shaders/present_fragment.wgsl")),
];

/// The shader module of the registry's stage `name` with `defines` set ([`source_with`]).
pub fn module(device: &wgpu::Device, name: &str, defines: &[&str]) -> crate::error::Result<wgpu::ShaderModule> {
    let src = source_with(name, defines)
        .ok_or_else(|| crate::error::Error::Gpu(format!("no shader named `{name}` (or an unbalanced //#if in it)")))?;
    Ok(compile(device, name, src))
}

/// The shader module of a stage's expanded source ([`expand`]), labelled with its name: the
/// one place a module is created.
pub fn compile(device: &wgpu::Device, name: &str, src: String) -> wgpu::ShaderModule {
    device.create_shader_module(wgpu::ShaderModuleDescriptor {
        label: Some(name),
        source: wgpu::ShaderSource::Wgsl(src.into()),
    })
}

/// The complete WGSL of a registry's stage with its includes expanded, or `None` for an
/// unknown name.
pub fn source(name: &str) -> Option<String> {
    source_with(name, &[])
}

/// The WGSL of a registry's stage with `defines` set ([`expand`]); `None` for a name not in
/// [`STAGES`].
pub fn source_with(name: &str, defines: &[&str]) -> Option<String> {
    let (_, text) = STAGES.iter().find(|(n, _)| *n == name)?;
    expand(text, defines)
}

/// A stage's WGSL with `defines` set: its includes expanded, and of each `//#if NAME` section
/// the part that applies. `None` for an unknown include or an unbalanced `//#if`.
pub fn expand(text: &str, defines: &[&str]) -> Option<String> {
    let mut out = String::with_capacity(text.len() + 4096);
    // One entry per open `//#if`: whether its current branch is kept, and whether the
    // enclosing ones are.
    let mut open: Vec<(bool, bool)> = Vec::new();
    let keeping = |open: &[(bool, bool)]| open.last().map(|&(here, outer)| here && outer).unwrap_or(true);
    for line in text.lines() {
        let t = line.trim();
        if let Some(def) = t.strip_prefix("//#if ") {
            let outer = keeping(&open);
            open.push((defines.contains(&def.trim()), outer));
            continue;
        }
        if t == "//#else" {
            let top = open.last_mut()?;
            top.0 = !top.0;
            continue;
        }
        if t == "//#endif" {
            open.pop()?;
            continue;
        }
        if !keeping(&open) {
            continue;
        }
        if let Some(inc) = t.strip_prefix("//#include ") {
            let inc = inc.trim();
            let (_, body) = COMMON.iter().find(|(n, _)| *n == inc)?;
            out.push_str(body);
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    if !open.is_empty() {
        return None;
    }
    Some(out)
}
