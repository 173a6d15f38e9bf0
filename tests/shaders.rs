//! Every WGSL stage, with its includes expanded, parses and validates with naga (the same
//! front end wgpu uses), has exactly one entry point `main` (compute for simulation stages;
//! vertex or fragment for the renderer's `sphere_*` and the explorer's `present_*` stages, as their names say), and every
//! stage file in shaders/ is registered: with the core (`gpu::shaders::STAGES`) or with the
//! effect that brings it (`Descriptor::stages`). No GPU.

mod common;

use std::collections::BTreeSet;
use std::path::Path;

use crater::gpu::shaders::{self, STAGES};
use crater::sim::effects::{all_stages, stage, stage_source};
use naga::valid::{Capabilities, ValidationFlags, Validator};

#[test]
fn every_stage_parses_and_validates() {
    let stages = all_stages();
    assert!(stages.len() > STAGES.len(), "the effects bring stages of their own");
    let mut failures = Vec::new();
    // Each stage alone, and the renderer's variants that are built with a define (the plan's
    // fused variants are checked below).
    let variants = stages.iter().map(|(name, _)| (*name, &[][..])).chain([("sphere_fragment", &["srgb_out"][..])]);
    for (name, defines) in variants {
        let src = stage_source(name, defines).unwrap_or_else(|| panic!("stage `{name}` has an unresolvable include"));
        assert!(!src.contains("//#include"), "`{name}`: an include was left unexpanded");
        let module = match naga::front::wgsl::parse_str(&src) {
            Ok(m) => m,
            Err(e) => {
                failures.push(format!("{name}: parse error:\n{}", e.emit_to_string(&src)));
                continue;
            }
        };
        if let Err(e) = Validator::new(ValidationFlags::all(), Capabilities::all()).validate(&module) {
            failures.push(format!("{name}: validation error:\n{}", e.emit_to_string(&src)));
            continue;
        }
        let eps: Vec<_> = module.entry_points.iter().map(|e| (e.name.clone(), e.stage)).collect();
        let want = if name.contains("_vertex") {
            naga::ShaderStage::Vertex
        } else if name.contains("_fragment") {
            naga::ShaderStage::Fragment
        } else {
            naga::ShaderStage::Compute
        };
        if eps.len() != 1 || eps[0].0 != "main" || eps[0].1 != want {
            failures.push(format!("{name}: expected one {want:?} entry point `main`, found {eps:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn stage_names_are_unique_and_unknown_names_are_none() {
    let stages = all_stages();
    let names: BTreeSet<_> = stages.iter().map(|s| s.0).collect();
    assert_eq!(names.len(), stages.len(), "a stage is registered twice");
    assert!(shaders::source("no_such_stage").is_none() && stage("no_such_stage").is_none());
    // An effect's stage is found through its descriptor, not the core's registry.
    assert!(shaders::source("damage_zone").is_none() && stage_source("damage_zone", &[]).is_some());
}

#[test]
fn every_shader_file_is_a_registered_stage() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut on_disk = BTreeSet::new();
    for entry in std::fs::read_dir(&dir).expect("shaders/ readable") {
        let path = entry.expect("dir entry").path();
        if path.is_file() && path.extension().is_some_and(|x| x == "wgsl") {
            on_disk.insert(path.file_stem().unwrap().to_string_lossy().into_owned());
        }
    }
    let registered: BTreeSet<String> = all_stages().iter().map(|s| s.0.to_string()).collect();
    let missing: Vec<_> = on_disk.difference(&registered).collect();
    let stale: Vec<_> = registered.difference(&on_disk).collect();
    assert!(missing.is_empty(), "shader files no registry or effect brings: {missing:?}");
    assert!(stale.is_empty(), "stages without a file in shaders/: {stale:?}");
}

#[test]
fn every_pass_of_every_plan_names_a_stage() {
    // The passes a plan can contain: the adaptive step, the probe, every effect, the fixed
    // step's guard, the fused kicks, the f64 state and the cell gather.
    use crater::scene::Effect;
    for (_, scene, plan) in common::plans_with_every_pass() {
        for p in &plan.passes {
            let src = stage_source(p.shader, &p.defines())
                .unwrap_or_else(|| panic!("pass `{}` uses unknown stage `{}`", p.label, p.shader));
            // The pass binds exactly the stage's resources, in binding order, each a buffer
            // of the plan (a binding the shader does not use would fail at set-up).
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{}: {}", p.full_label(), e.emit_to_string(&src)));
            if let Err(e) = Validator::new(ValidationFlags::all(), Capabilities::all()).validate(&module) {
                panic!("{}: validation error:\n{}", p.full_label(), e.emit_to_string(&src));
            }
            // Bindings the stage uses (wgpu's automatic layout drops declared but unused ones).
            let mut used: Vec<u32> = module
                .global_variables
                .iter()
                .filter(|(h, _)| common::uses_global(&module, *h))
                .filter_map(|(_, g)| g.binding.as_ref().map(|b| b.binding))
                .collect();
            used.sort_unstable();
            let want: Vec<u32> = (0..p.bindings.len() as u32).collect();
            assert_eq!(used, want, "pass `{}`: the stage's bindings vs the plan's {:?}", p.label, p.bindings);
            for b in &p.bindings {
                assert!(plan.buffer(*b).is_some(), "pass `{}` binds `{b}`, which the plan lacks", p.label);
            }
            // A pass fused in must have its section in the stage, or its work would vanish.
            let raw = stage(p.shader).unwrap_or_default();
            for part in &p.parts {
                assert!(
                    raw.contains(&format!("//#if {}", part.define)),
                    "{}: no //#if {} section in {}",
                    p.full_label(),
                    part.define,
                    p.shader
                );
            }
        }
        assert!(Effect::ALL.iter().filter(|e| scene.has_effect(**e)).all(|e| plan.has_effect(e.name())));
    }
}

#[test]
fn per_thread_constants_match_the_dispatch() {
    // The host sizes the force and motion dispatches from these constants; a mismatch would
    // silently skip particles.
    use crater::sim::params::{FORCE_SLOTS, MOTION_CHUNK};
    let force = crater::gpu::shaders::source("lj_force").unwrap();
    assert!(force.contains(&format!("const PER_THREAD: u32 = {FORCE_SLOTS}u;")), "lj_force PER_THREAD != FORCE_SLOTS");
    let motion = crater::gpu::shaders::source("motion_max").unwrap();
    assert!(motion.contains(&format!("const CHUNK: u32 = {MOTION_CHUNK}u;")), "motion_max CHUNK != MOTION_CHUNK");
    // The list's check walks slots in chunks of the same size; the kick, with the adaptive
    // step's maxima fused in, walks particles in them (and one per thread without).
    let check = crater::gpu::shaders::source("nlist_check").unwrap();
    assert!(check.contains(&format!("const CHUNK: u32 = {MOTION_CHUNK}u;")), "nlist_check CHUNK != MOTION_CHUNK");
    let kick = crater::gpu::shaders::source_with("verlet_kick", &["adaptive_step"]).unwrap();
    assert!(
        kick.contains(&format!("const CHUNK: u32 = {MOTION_CHUNK}u;")) && !kick.contains("const CHUNK: u32 = 1u;"),
        "{kick}"
    );
    let plain = crater::gpu::shaders::source("verlet_kick").unwrap();
    assert!(plain.contains("const CHUNK: u32 = 1u;") && !plain.contains("atomicMax(&"), "{plain}");
}

#[test]
fn conditional_sections_follow_the_defines() {
    use crater::gpu::shaders::source_with;
    let both = source_with("verlet_kick", &["absorbing_boundary", "adaptive_step"]).unwrap();
    assert!(both.contains("fn absorb_factor") && both.contains("var<uniform> absorb") && both.contains("atomicMax(&"));
    assert!(both.contains("read_write> step: StepAtomics") && !both.contains("read> step: StepState"));
    let none = source_with("verlet_kick", &[]).unwrap();
    assert!(
        !none.contains("fn absorb_factor") && !none.contains("var<uniform> absorb") && !none.contains("atomicMax(&")
    );
    assert!(none.contains("read> step: StepState"));
    // No directive survives expansion.
    assert!(!both.contains("//#") && !none.contains("//#"));
}

/// The value of `const NAME: u32 = Vu;` in a WGSL source.
fn wgsl_u32(src: &str, name: &str) -> u32 {
    let key = format!("const {name}: u32 = ");
    let at = src.find(&key).unwrap_or_else(|| panic!("no `{key}` in the source")) + key.len();
    let digits: String = src[at..].chars().take_while(|c| c.is_ascii_digit()).collect();
    digits.parse().unwrap_or_else(|_| panic!("`{name}` is not a literal"))
}

#[test]
fn the_list_layout_constants_match_the_host() {
    // The host sizes the list's buffers with these; a mismatch would leave the shaders
    // addressing past their ends.
    use crater::sim::{params, plan};
    let src = shaders::source("nlist_expand").unwrap();
    assert_eq!(wgsl_u32(&src, "CLUSTER"), params::CLUSTER);
    assert_eq!(wgsl_u32(&src, "NL_WORDS") as u64, plan::NL_WORDS);
    assert_eq!(wgsl_u32(&src, "NL_ROWS") as u64, plan::NL_ROWS);
    assert_eq!(wgsl_u32(&src, "NL_BLOCK") as u64, plan::NL_BLOCK);
    assert_eq!(wgsl_u32(&src, "N_ARGS"), params::NL_ARGS);
    // The list holds whole groups: its cap is a multiple of the group size.
    assert_eq!(crater::sim::plan::LIST_CAP % wgsl_u32(&src, "NL_GROUP"), 0);
}
