//! The GPU interface checked by reflection: every pass's bindings against its WGSL stage's own
//! declarations as naga reads them, and every struct that Rust shares with WGSL against the
//! WGSL struct's layout as naga computes it. No GPU.

mod common;

use crater::sim::buffers::{self as buf, Buf};
use crater::sim::effects::{self, ejecta};
use crater::sim::plan::{BufferKind, Plan};

/// A stage parsed and laid out.
struct Stage {
    module: naga::Module,
    layouter: naga::proc::Layouter,
}

fn stage(name: &str, defines: &[&str]) -> Stage {
    let src = effects::stage_source(name, defines).unwrap_or_else(|| panic!("no stage `{name}`"));
    let module = naga::front::wgsl::parse_str(&src).unwrap_or_else(|e| panic!("{name}: {}", e.emit_to_string(&src)));
    let mut layouter = naga::proc::Layouter::default();
    layouter.update(module.to_ctx()).unwrap_or_else(|e| panic!("{name}: layout: {e}"));
    Stage { module, layouter }
}

/// What a binding's WGSL type asks of the buffer bound there: a fixed part, and the stride of
/// a runtime-sized array at its end (0 for none).
fn extent(st: &Stage, ty: naga::Handle<naga::Type>) -> (u64, u64) {
    match &st.module.types[ty].inner {
        naga::TypeInner::Array { size: naga::ArraySize::Dynamic, stride, .. } => (0, *stride as u64),
        naga::TypeInner::Struct { members, .. } => match members.last() {
            Some(last) => match &st.module.types[last.ty].inner {
                naga::TypeInner::Array { size: naga::ArraySize::Dynamic, stride, .. } => {
                    (last.offset as u64, *stride as u64)
                }
                _ => (st.layouter[ty].size as u64, 0),
            },
            None => (0, 0),
        },
        _ => (st.layouter[ty].size as u64, 0),
    }
}

/// One declared binding of a stage: its variable's name, and whether it is a uniform, a
/// read-only or a read-write storage buffer.
#[derive(Debug)]
struct Declared {
    group: u32,
    binding: u32,
    name: String,
    kind: BufferKind,
    writes: bool,
    fixed: u64,
    stride: u64,
}

/// The bindings a stage's entry point uses (wgpu's automatic layout drops declared but unused
/// ones), in binding order.
fn declared(st: &Stage) -> Vec<Declared> {
    let m = &st.module;
    let mut out: Vec<Declared> = m
        .global_variables
        .iter()
        .filter(|(h, _)| common::uses_global(m, *h))
        .filter_map(|(_, g)| {
            let rb = g.binding.as_ref()?;
            let (kind, writes) = match g.space {
                naga::AddressSpace::Uniform => (BufferKind::Uniform, false),
                naga::AddressSpace::Storage { access } => {
                    (BufferKind::Storage, access.contains(naga::StorageAccess::STORE))
                }
                other => panic!("binding {} is in address space {other:?}", rb.binding),
            };
            let (fixed, stride) = extent(st, g.ty);
            Some(Declared {
                group: rb.group,
                binding: rb.binding,
                name: g.name.clone().unwrap_or_default(),
                kind,
                writes,
                fixed,
                stride,
            })
        })
        .collect();
    out.sort_by_key(|d| (d.group, d.binding));
    out
}

/// The plans that between them hold every pass (`common::plans_with_every_pass`).
fn plans() -> Vec<(String, Plan)> {
    common::plans_with_every_pass().into_iter().map(|(what, _, plan)| (what, plan)).collect()
}

/// How a binding's buffer is named after the stage's variable: the same name, or the role
/// with its user's prefix (the reductions' `partials` and `total` bound to `energy_partials`
/// and `energy_total`), or one of these bindings of a stage that serves two users under
/// names of their own (the fixed step's guard takes the motion maxima into `guard`).
const ROLE_BINDINGS: &[(&str, &str, &str)] = &[("motion_max", "step", "guard")];

fn named_alike(stage: &str, var: &str, buffer: &str) -> bool {
    var == buffer
        || buffer.strip_suffix(var).is_some_and(|prefix| prefix.ends_with('_'))
        || ROLE_BINDINGS.contains(&(stage, var, buffer))
}

/// The core buffers an effect's pass may write, as `src/sim/effects/mod.rs` documents:
/// `fixed_base` resets positions and velocities of the held layers, `absorbing_boundary`
/// damps velocities, and `adaptive_step` owns the step's state.
const EFFECT_WRITES_TO_CORE: &[(&str, Buf)] = &[
    ("fixed_base", buf::POS),
    ("fixed_base", buf::VEL),
    ("absorbing_boundary", buf::VEL),
    ("adaptive_step", buf::STEP),
];

/// Every binding of every pass of every plan against its stage's declaration (group 0, the
/// binding's index, uniform or storage, the buffer large enough for the WGSL type and a whole
/// number of its runtime array's elements, the buffer named after the variable), and the
/// writes: an effect's pass writes only its own buffers and the core ones it is documented
/// to correct.
fn binding_errors(plans: &[(String, Plan)]) -> Vec<String> {
    let mut errors = Vec::new();
    for (what, plan) in plans {
        for p in &plan.passes {
            let st = stage(p.shader, &p.defines());
            let decl = declared(&st);
            let at = |i: usize| format!("[{what}] pass `{}`, binding {i}", p.full_label());
            if decl.len() != p.bindings.len() {
                errors.push(format!(
                    "[{what}] pass `{}`: the plan binds {} buffers, the stage uses {}",
                    p.full_label(),
                    p.bindings.len(),
                    decl.len()
                ));
                continue;
            }
            for (i, (name, d)) in p.bindings.iter().zip(&decl).enumerate() {
                let Some(b) = plan.buffer(*name) else {
                    errors.push(format!("{}: `{name}` is not a buffer of the plan", at(i)));
                    continue;
                };
                if (d.group, d.binding) != (0, i as u32) {
                    errors.push(format!("{}: the stage declares @group({}) @binding({})", at(i), d.group, d.binding));
                }
                if d.kind != b.kind {
                    errors.push(format!(
                        "{}: `{name}` is a {:?} buffer, the stage's `{}` a {:?} binding",
                        at(i),
                        b.kind,
                        d.name,
                        d.kind
                    ));
                }
                let fits = match d.kind {
                    BufferKind::Uniform => b.size == d.fixed.next_multiple_of(16),
                    BufferKind::Storage if d.stride > 0 => {
                        b.size >= d.fixed + d.stride && (b.size - d.fixed) % d.stride == 0
                    }
                    BufferKind::Storage => b.size >= d.fixed,
                };
                if !fits {
                    errors.push(format!(
                        "{}: `{name}` holds {} B; the stage's `{}` needs {} B{}",
                        at(i),
                        b.size,
                        d.name,
                        d.fixed,
                        if d.stride > 0 { format!(" and whole elements of {} B", d.stride) } else { String::new() }
                    ));
                }
                if !named_alike(p.shader, &d.name, name.name()) {
                    errors.push(format!("{}: `{name}` is bound to the stage's `{}`", at(i), d.name));
                }
                if let Some(effect) = p.effect {
                    let own = b.effect == Some(effect);
                    if d.writes && !own && !EFFECT_WRITES_TO_CORE.contains(&(effect, *name)) {
                        errors.push(format!("{}: the `{effect}` effect writes `{name}`, which it does not own", at(i)));
                    }
                }
            }
        }
    }
    errors
}

#[test]
fn every_binding_matches_its_stages_declaration() {
    let plans = plans();
    let errors = binding_errors(&plans);
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

#[test]
fn a_swapped_binding_is_caught() {
    // Positions and velocities are both arrays of vec4<f32>: only the names tell them apart.
    let mut plans = plans();
    let (_, plan) = &mut plans[0];
    let kick = plan.passes.iter_mut().find(|p| p.shader == "verlet_kick").expect("a kick");
    let (i, j) = (
        kick.bindings.iter().position(|b| *b == buf::POS).unwrap(),
        kick.bindings.iter().position(|b| *b == buf::VEL).unwrap(),
    );
    kick.bindings.swap(i, j);
    let errors = binding_errors(&plans);
    assert!(errors.iter().any(|e| e.contains("`vel` is bound to the stage's `pos`")), "{errors:?}");
    // A uniform where a storage buffer belongs, and a buffer too small for its type.
    let mut plans = self::plans();
    let (_, plan) = &mut plans[0];
    let ejecta = plan.passes.iter_mut().find(|p| p.shader == "ejecta").expect("the ejecta pass");
    ejecta.bindings.swap(0, 2);
    let errors = binding_errors(&plans);
    assert!(
        errors.iter().any(|e| e.contains("`pos` is a Storage buffer, the stage's `params` a Uniform")),
        "{errors:?}"
    );
    let mut plans = self::plans();
    let (_, plan) = &mut plans[0];
    plan.buffers.iter_mut().find(|b| b.name == ejecta::EJECTA_PARAMS).unwrap().size = 32;
    let errors = binding_errors(&plans);
    assert!(errors.iter().any(|e| e.contains("`ejecta_params` holds 32 B")), "{errors:?}");
}

/// A Rust struct's size and named fields with their offsets.
struct RustLayout {
    name: &'static str,
    size: usize,
    fields: Vec<(&'static str, usize)>,
}

macro_rules! rust_layout {
    ($t:ty { $($f:ident),* $(,)? }) => {
        RustLayout {
            name: stringify!($t),
            size: std::mem::size_of::<$t>(),
            fields: vec![$((stringify!($f), std::mem::offset_of!($t, $f))),*],
        }
    };
}

/// Each struct the host writes into a buffer that WGSL reads, with a stage that declares it.
/// Padding (fields whose names start with `_`) is not listed: the sizes cover it.
fn shared_structs() -> Vec<(RustLayout, &'static [&'static str])> {
    use crater::render::{CullParams, RenderParams};
    use crater::sim::effects::absorbing::AbsorbParams;
    use crater::sim::effects::damage::DamageParams;
    use crater::sim::effects::ejecta::EjectaParams;
    use crater::sim::effects::fixed_base::FixedParams;
    use crater::sim::effects::profile::ProfileParams;
    use crater::sim::params::{NlState, SimParams, StepState};
    vec![
        (
            rust_layout!(SimParams {
                n_particles,
                n_cells,
                dim_x,
                dim_y,
                dim_z,
                n_blocks,
                n_hist,
                n_log,
                origin_x,
                origin_y,
                origin_z,
                inv_cell,
                rc2,
                energy_shift,
                max_displacement,
                tau_cap,
                column_r2,
                hist_z0,
                hist_inv_dz,
                rl2,
                half_skin2,
                list_cap,
                n_clusters,
                sub_bins,
                coord_r2,
                map_nx,
                map_inv_cell,
                map_half,
                ball_mass,
                ball_inv_mass,
                ball_energy,
                cross_energy,
            }),
            &["bin_count", "lj_force", "verlet_kick"],
        ),
        (
            rust_layout!(NlState { disp2_bits, builds, max_count, overflows, last_pairs, last_clusters }),
            &["nlist_decide"],
        ),
        (rust_layout!(StepState { tau, vmax2_bits, amax2_bits, count }), &["verlet_kick", "step_size"]),
        (
            rust_layout!(RenderParams {
                view,
                proj,
                plane,
                light,
                ball_color,
                plate_color,
                mode,
                radius,
                range_min,
                range_max,
                cut,
                drift_z,
                ball_mass,
            }),
            &["sphere_vertex", "sphere_fragment"],
        ),
        (rust_layout!(CullParams { plane, cut, n_particles, min_count, layer }), &["sphere_cull"]),
        (rust_layout!(ProfileParams { inv_ring, n_rings }), &["crater_profile"]),
        (rust_layout!(FixedParams { count }), &["fixed_base"]),
        (
            rust_layout!(AbsorbParams { inner_half_width, inner_bottom, inv_thickness, max_rate, top_z, power }),
            &["absorbing_boundary", "absorbing_boundary_f64"],
        ),
        (rust_layout!(EjectaParams { height }), &["ejecta"]),
        (
            rust_layout!(DamageParams { max_len2, n_depth, n_radial, inv_bin, axis_r2, zone_depth }),
            &["damage_bonds", "damage_zone"],
        ),
    ]
}

/// Differences between a Rust struct and the WGSL struct of the same name in `stage`.
fn layout_errors(rust: &RustLayout, stage_name: &str) -> Vec<String> {
    let st = stage(stage_name, &[]);
    let Some((h, ty)) = st.module.types.iter().find(|(_, t)| t.name.as_deref() == Some(rust.name)) else {
        return vec![format!("{stage_name}: no struct {}", rust.name)];
    };
    let naga::TypeInner::Struct { members, span } = &ty.inner else {
        return vec![format!("{stage_name}: {} is not a struct", rust.name)];
    };
    let mut errors = Vec::new();
    let size = st.layouter[h].size;
    if rust.size != *span as usize || size != *span {
        errors.push(format!("{stage_name}: {} is {} B in Rust, {span} B in WGSL", rust.name, rust.size));
    }
    let wgsl: Vec<(&str, usize)> = members
        .iter()
        .filter_map(|m| m.name.as_deref().map(|n| (n, m.offset as usize)))
        .filter(|(n, _)| !n.starts_with('_'))
        .collect();
    if wgsl != rust.fields {
        errors.push(format!(
            "{stage_name}: {} fields (name, offset) in WGSL {wgsl:?}, in Rust {:?}",
            rust.name, rust.fields
        ));
    }
    errors
}

#[test]
fn every_shared_struct_has_the_wgsl_layout() {
    let mut errors = Vec::new();
    for (rust, stages) in shared_structs() {
        for s in stages {
            errors.extend(layout_errors(&rust, s));
        }
    }
    assert!(errors.is_empty(), "{}", errors.join("\n"));
}

#[test]
fn a_moved_field_is_caught() {
    // Two fields of the same size swapped in the Rust list, and one left out.
    use crater::sim::effects::damage::DamageParams;
    let mut rust = rust_layout!(DamageParams { max_len2, n_depth, n_radial, inv_bin, axis_r2, zone_depth });
    rust.fields.swap(1, 2);
    assert_eq!(rust.fields[1].0, "n_radial");
    assert!(!layout_errors(&rust, "damage_zone").is_empty());
    let mut rust = rust_layout!(DamageParams { max_len2, n_depth, n_radial, inv_bin, axis_r2, zone_depth });
    rust.size += 16;
    assert!(layout_errors(&rust, "damage_bonds").iter().any(|e| e.contains("48 B in Rust, 32 B in WGSL")));
}
