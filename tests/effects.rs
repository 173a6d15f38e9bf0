//! Effects on demand: each effect adds its passes and buffers only when the scene names it
//! (checked through the plan, CPU only), and each does what it claims, checked by a physical
//! assertion on a small impact (60-particle ball) on the GPU.

mod common;

use std::path::Path;

use common::{gpu, gpu_lock};
use crater::scene::{Effect, Scene};
use crater::sim::effects::{damage, displacement, ejecta, energy, fixed_base, phases, profile, temperature};
use crater::sim::params::flags;
use crater::sim::plan::{BufferSpec, Op, Plan};
use crater::sim::setup::{self, Setup};
use crater::sim::Simulation;

fn scene(sets: &[String]) -> Scene {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.toml");
    let mut all: Vec<String> = [
        "projectile.particles=60",
        "target.width_diameters=3",
        "target.thickness_diameters=1.5",
        "run.stop=end_time",
        "run.end_us=10",
        "measure.sample_every=25",
        "model.potential=shifted",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    all.extend_from_slice(sets);
    Scene::load(&path, &all).unwrap_or_else(|e| panic!("{e}"))
}

fn with_effects(names: &[&str], extra: &[&str]) -> Scene {
    let list: Vec<String> = names.iter().map(|n| format!("\"{n}\"")).collect();
    let mut sets = vec![format!("effects=[{}]", list.join(","))];
    sets.extend(extra.iter().map(|s| s.to_string()));
    scene(&sets)
}

fn plan_of(s: &Scene) -> Plan {
    Plan::new(&setup::build(s).unwrap_or_else(|e| panic!("{e}")).system)
}

/// The passes (labels) and buffers each effect owns.
fn owned(e: Effect) -> (&'static [&'static str], &'static [&'static str]) {
    match e.name() {
        "adaptive_step" => (&["motion_max", "step_size"], &["tau_log"]),
        "energy" => (&["energy_terms_list", "sum_partials (energy)"], &["energy_partials", "energy_total"]),
        "fixed_base" => {
            (&["fixed_base (drift)", "fixed_base (kick)"], &["fixed_base_params", "fixed_ids", "fixed_sites"])
        }
        "absorbing_boundary" => (&["absorbing_boundary"], &["absorbing_params"]),
        "displacement" => (&[], &["pos0"]),
        "damage" => {
            (&["damage_bonds", "damage_zone"], &["damage_params", "damage_bonds", "damage_mask", "damage_hist"])
        }
        "crater_profile" => (&["crater_profile"], &["profile_params", "profile_hist"]),
        "ejecta" => (&["ejecta", "sum_partials4 (ejecta)"], &["ejecta_params", "ejecta_partials", "ejecta_total"]),
        "phases" => (&["ball_momentum", "sum_partials (ball momentum)"], &["phase_partials", "phase_total"]),
        "temperature" => (
            &["plate_thermal", "sum_partials4 (temperature)", "sum_partials4 (temperature count)"],
            &["thermal_partials", "thermal_count_partials", "thermal_total", "thermal_count_total"],
        ),
        other => panic!("no expectations for effect {other:?}"),
    }
}

/// The plan's buffer of this name (the expectations above list names as the dry run prints
/// them).
fn named_buffer<'a>(plan: &'a Plan, name: &str) -> Option<&'a BufferSpec> {
    plan.buffers.iter().find(|b| b.name.name() == name)
}

#[test]
fn each_effect_builds_its_passes_and_buffers_only_when_named() {
    for &e in Effect::ALL {
        let (passes, buffers) = owned(e);
        // Every other effect named, this one not (the adaptive step is left out by the fixed
        // integrator).
        let others: Vec<&str> =
            Effect::ALL.iter().filter(|&&o| o != e && o != Effect::AdaptiveStep).map(|o| o.name()).collect();
        let without = plan_of(&with_effects(&others, &["integrator.kind=fixed"]));
        assert!(!without.has_effect(e.name()), "{}: present without being named", e.name());
        for p in passes {
            assert!(!without.has_pass(p), "{}: pass {p} built without the effect", e.name());
        }
        for b in buffers {
            assert!(named_buffer(&without, b).is_none(), "{}: buffer {b} allocated without the effect", e.name());
        }
        let named = if e == Effect::AdaptiveStep {
            with_effects(&[e.name()], &[])
        } else {
            with_effects(&[e.name()], &["integrator.kind=fixed"])
        };
        let with = plan_of(&named);
        assert!(with.has_effect(e.name()), "{}: missing when named", e.name());
        for p in passes {
            assert!(with.has_pass(p), "{}: pass {p} missing", e.name());
        }
        for b in buffers {
            let spec = named_buffer(&with, b).unwrap_or_else(|| panic!("{}: buffer {b} missing", e.name()));
            assert_eq!(spec.effect, Some(e.name()), "{b} is tagged with its effect");
        }
        // A pass the plan compiles is always scheduled somewhere.
        let scheduled = |i: usize| {
            let op = Op::Pass(i);
            with.setup.contains(&op)
                || with.step.contains(&op)
                || with.sample.contains(&op)
                || with.on_demand.iter().any(|d| d.ops.contains(&op))
        };
        assert!((0..with.passes.len()).all(scheduled), "{}: a compiled pass is never dispatched", e.name());
    }
    // Nothing named, fixed step: the core alone, no effect-owned pass or buffer.
    let bare = plan_of(&with_effects(&[], &["integrator.kind=fixed"]));
    assert!(bare.passes.iter().all(|p| p.effect.is_none()) && bare.buffers.iter().all(|b| b.effect.is_none()));
}

#[test]
fn effects_run_at_their_stages() {
    let all: Vec<&str> = Effect::ALL.iter().map(|e| e.name()).collect();
    let plan = plan_of(&with_effects(&all, &[]));
    // A pass with the passes fused into it (verlet_kick + absorbing_boundary) counts as its
    // label followed by theirs, in order.
    let labels = |ops: &[Op]| -> Vec<&str> {
        ops.iter()
            .filter_map(|op| if let Op::Pass(i) = op { Some(&plan.passes[*i]) } else { None })
            .flat_map(|p| std::iter::once(p.label).chain(p.parts.iter().map(|f| f.label)))
            .collect()
    };
    let step = labels(&plan.step);
    let pos = |l: &str| step.iter().position(|x| *x == l).unwrap_or_else(|| panic!("{l} not in the step: {step:?}"));
    assert_eq!(step[0], "step_size");
    assert_eq!(pos("fixed_base (drift)"), pos("verlet_kick_drift") + 1, "held positions are reset before binning");
    assert!(pos("fixed_base (kick)") > pos("verlet_kick") && pos("absorbing_boundary") > pos("verlet_kick"));
    assert!(pos("damage_bonds") > pos("verlet_kick"));
    assert_eq!(*step.last().unwrap(), "motion_max", "the adaptive step sees every correction");
    let sample = labels(&plan.sample);
    for l in ["energy_terms_list", "damage_zone", "ejecta", "ball_momentum"] {
        assert!(sample.contains(&l) && !step.contains(&l), "{l} runs on sample steps only");
    }
    assert!(sample.iter().position(|l| *l == "sum_partials (surface)") < sample.iter().position(|l| *l == "ejecta"));
    let d = plan.demand(profile::DEMAND).expect("profile on request");
    assert!(
        !sample.contains(&"crater_profile") && !step.contains(&"crater_profile") && d.reads == [profile::PROFILE_HIST]
    );
}

#[test]
fn integrator_kind_adaptive_names_the_adaptive_step() {
    let s = scene(&[]);
    assert!(s.effects.is_empty() && s.active_effects() == vec![Effect::AdaptiveStep]);
    assert!(plan_of(&s).has_effect("adaptive_step"));
    // Listing it as well is the same plan.
    assert_eq!(plan_of(&with_effects(&["adaptive_step"], &[])), plan_of(&s));
}

// ---- GPU: each effect does what it says ----------------------------------------------------

fn build(s: &Scene) -> (Setup, Simulation) {
    let st = setup::build(s).unwrap_or_else(|e| panic!("{e}"));
    let sim = Simulation::new(gpu(), &st.system).unwrap_or_else(|e| panic!("{e}"));
    (st, sim)
}

fn surface(s: &crater::sim::Sample) -> f64 {
    let p = s.probe.as_ref().unwrap();
    p.surface_sum / p.surface_count
}

#[test]
fn energy_is_conserved_as_the_energy_effect_measures_it() {
    let _g = gpu_lock();
    let (_, mut sim) = build(&with_effects(&["energy"], &[]));
    let (k0, u0) = energy::read(&sim.sample().unwrap()).expect("energy read back");
    sim.advance(600).unwrap();
    let (k1, u1) = energy::read(&sim.sample().unwrap()).unwrap();
    let drift = ((k1 + u1) - (k0 + u0)).abs() / k0;
    eprintln!("energy: KE {k0:.3} -> {k1:.3}, PE {u0:.3} -> {u1:.3} E; total drift {drift:.2e} of the impact's KE");
    assert!(k1 < 0.8 * k0, "the impact converts kinetic energy ({k0} -> {k1})");
    assert!(drift < 0.01, "total energy drifted by {drift:.3e} of the impact's kinetic energy");
}

#[test]
fn a_fixed_base_does_not_move() {
    let _g = gpu_lock();
    let run = |names: &[&str]| {
        let extra: &[&str] = if names.is_empty() { &[] } else { &["effect_params.fixed_base.layers=2"] };
        let (st, mut sim) = build(&with_effects(names, extra));
        sim.advance(900).unwrap();
        (st, sim.read_positions().unwrap(), sim.read_velocities().unwrap())
    };
    let (st, pos, vel) = run(&["fixed_base"]);
    let held = fixed_base::held(&st.system);
    assert!(!held.is_empty());
    let moved = |p: &[[f32; 4]], i: usize| {
        let (a, b) = (p[i], st.system.pos[i]);
        ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
    };
    for &i in &held {
        assert_eq!(moved(&pos, i as usize), 0.0, "held particle {i} moved");
        assert_eq!(vel[i as usize][..3], [0.0; 3], "held particle {i} has a velocity");
    }
    // The layers just above the held ones do move, and without the effect the bottom moves.
    let plate = |i: usize| (st.system.pos[i][3] as u32 & flags::BALL) == 0;
    let above = (0..st.system.n())
        .filter(|&i| plate(i) && !held.contains(&(i as u32)))
        .map(|i| moved(&pos, i))
        .fold(0.0, f32::max);
    let (_, free, _) = run(&[]);
    let bottom = held.iter().map(|&i| moved(&free, i as usize)).fold(0.0, f32::max);
    eprintln!(
        "fixed base: {} held; free plate moves up to {above:.3e} a; without the effect the bottom moves {bottom:.3e} a",
        held.len()
    );
    assert!(above > 1e-3 && bottom > 1e-4, "above {above}, free bottom {bottom}");
}

#[test]
fn an_absorbing_layer_drains_the_impact_energy_from_the_plate() {
    let _g = gpu_lock();
    // A plate 5 d wide, 2.5 d thick. Without the layer the impact's energy stays in the
    // plate, bouncing between its free faces; the layer takes it out as the waves reach the
    // sides and bottom. The plate's kinetic energy in its own frame (every plate particle) after the waves
    // have crossed to the farthest face and back five times (at the sound speed, 9.30 a/tau),
    // with the layer against without it. (The pulse test in tests/absorber.rs measures the
    // layer's reflection itself.)
    let sets = ["target.width_diameters=5", "target.thickness_diameters=2.5", "integrator.max_displacement=0.05"];
    let run = |names: &[&str]| {
        let (st, mut sim) = build(&with_effects(names, &sets));
        let far = st.info.plate_half_width.max(st.info.plate_thickness);
        let t_end = st.info.gap / st.info.speed + 10.0 * far / 9.30;
        while sim.time() < t_end {
            sim.advance(25).unwrap();
        }
        let (pos, vel) = (sim.read_positions().unwrap(), sim.read_velocities().unwrap());
        // In the plate's own frame: the free plate's recoil is not wave energy.
        let plate: Vec<[f64; 3]> = (0..st.system.n())
            .filter(|&i| (pos[i][3] as u32 & (flags::BALL | flags::ESCAPED)) == 0)
            .map(|i| [vel[i][0] as f64, vel[i][1] as f64, vel[i][2] as f64])
            .collect();
        let n = plate.len() as f64;
        let mean: Vec<f64> = (0..3).map(|k| plate.iter().map(|v| v[k]).sum::<f64>() / n).collect();
        let ke: f64 = plate.iter().map(|v| 0.5 * (0..3).map(|k| (v[k] - mean[k]).powi(2)).sum::<f64>()).sum();
        (ke, sim.time())
    };
    let (free, t) = run(&[]);
    let (damped, _) = run(&["absorbing_boundary"]);
    eprintln!(
        "absorbing layer: plate KE at t = {t:.3} tau: {free:.4} E free, {damped:.4} E with the layer ({:.2})",
        damped / free
    );
    assert!(damped < 0.5 * free, "free faces {free} E, absorbing layer {damped} E");
}

#[test]
fn damage_is_zero_before_contact_and_grows_after() {
    let _g = gpu_lock();
    let (st, mut sim) = build(&with_effects(&["damage"], &[]));
    let read = |s: &crater::sim::Sample| {
        damage::read(&st.system, &bytemuck::pod_collect_to_vec(s.effect_read(damage::DAMAGE_HIST).unwrap()))
    };
    // Every interior particle starts with its 12 bonds.
    let bonds = damage::bonds(&st.system);
    let full = (0..st.system.n()).filter(|&i| bonds[12 * i..12 * i + 12].iter().all(|&j| j != u32::MAX)).count();
    assert!(full > st.system.n() / 3, "{full} of {} particles have 12 bonds", st.system.n());
    sim.advance(50).unwrap();
    let before = read(&sim.sample().unwrap());
    assert_eq!(before, damage::DamageReading::default(), "damage before contact");
    sim.advance(550).unwrap();
    let after = read(&sim.sample().unwrap());
    eprintln!("damage after impact: {after:?}");
    assert!(
        after.damaged > 10 && after.broken_bonds > 10 && after.zone_depth > 1.0 && after.zone_radius > 1.0,
        "{after:?}"
    );
}

#[test]
fn the_crater_profile_is_flat_before_and_has_the_crater_near_the_axis_after() {
    let _g = gpu_lock();
    let (st, mut sim) = build(&with_effects(
        &["crater_profile"],
        &["projectile.particles=300", "target.thickness_diameters=2", "integrator.max_displacement=0.04"],
    ));
    let profile_now = |sim: &mut Simulation| {
        let z = surface(&sim.sample().unwrap());
        let reads = sim.on_demand(profile::DEMAND).unwrap().expect("on-demand profile");
        profile::read(&st.system, &bytemuck::pod_collect_to_vec(&reads[0].1), z)
    };
    // The intact plate: the floor rule puts it within half a window (0.75 a) above the top
    // layer (and never below it), give or take the histogram's 0.2 a bins (measured down to
    // -0.804 a on the neighbour list's grid, whose bins fall elsewhere on the layers); later
    // profiles are measured from this one.
    let flat = profile_now(&mut sim);
    assert!(flat.len() >= 4);
    assert!(flat.iter().all(|p| p.depth <= 0.05 && p.depth >= -0.85), "intact plate: {flat:?}");
    sim.advance(700).unwrap();
    let after = profile::relative(&profile_now(&mut sim), &flat);
    eprintln!(
        "profile after impact (radius a, depth a): {:?}",
        after.iter().map(|p| (p.radius, (p.depth * 100.0).round() / 100.0)).collect::<Vec<_>>()
    );
    // The crater lies within a ball diameter of the axis; rings beyond 1.2 d are still at the
    // surface.
    let d = st.info.ball_diameter;
    let inner = after.iter().filter(|p| p.radius < d).map(|p| p.depth).fold(f64::MIN, f64::max);
    let outer: Vec<f64> = after.iter().filter(|p| p.radius > 1.2 * d).map(|p| p.depth).collect();
    assert!(inner > 2.0, "deepest ring within d: {inner} a");
    assert!(!outer.is_empty() && outer.iter().all(|h| h.abs() < 1.5), "outer rings {outer:?}");
}

#[test]
fn ejecta_appear_only_after_the_impact_and_move_up() {
    let _g = gpu_lock();
    let (_, mut sim) =
        build(&with_effects(&["ejecta"], &["projectile.speed_m_s=2500", "effect_params.ejecta.height_a=1"]));
    let read = |s: &crater::sim::Sample| {
        ejecta::read(&bytemuck::pod_collect_to_vec(s.effect_read(ejecta::EJECTA_TOTAL).unwrap()))
    };
    let before = read(&sim.sample().unwrap());
    assert_eq!(before.count, 0, "the incoming ball is not ejecta");
    sim.advance(1200).unwrap();
    let after = read(&sim.sample().unwrap());
    eprintln!("ejecta after impact: {after:?}");
    assert!(after.count > 0 && after.momentum[2] > 0.0, "{after:?}");
    // Each counted particle moves up: the summed upward momentum is at least count x (a
    // small speed) and at most count x the impact speed's order.
    assert!(after.momentum[2] < after.count as f64 * 100.0);
}

#[test]
fn the_plate_temperature_is_its_thermal_energy_in_its_own_frame() {
    let _g = gpu_lock();
    let (st, mut sim) = build(&with_effects(&["temperature"], &[]));
    let read = |s: &crater::sim::Sample| {
        temperature::read(
            &bytemuck::pod_collect_to_vec(s.effect_read(temperature::THERMAL_TOTAL).unwrap()),
            &bytemuck::pod_collect_to_vec(s.effect_read(temperature::THERMAL_COUNT_TOTAL).unwrap()),
        )
        .unwrap()
    };
    // At rest before contact: no thermal energy (the ball moves, but it is not the plate).
    let before = read(&sim.sample().unwrap());
    assert!(before.abs() < 1e-9, "plate at rest: {before} E per particle");
    sim.advance(600).unwrap();
    let s = sim.sample().unwrap();
    let hot = read(&s);
    // Against the f64 sum over the read-back velocities of the plate's particles in their
    // centre-of-mass frame.
    let pos = sim.read_positions().unwrap();
    let vel = sim.read_velocities().unwrap();
    let plate: Vec<[f64; 3]> = pos
        .iter()
        .zip(&vel)
        .filter(|(p, _)| (p[3] as u32 & (flags::BALL | flags::ESCAPED | flags::NONFINITE)) == 0)
        .map(|(_, v)| [v[0] as f64, v[1] as f64, v[2] as f64])
        .collect();
    let n = plate.len() as f64;
    let mean: Vec<f64> = (0..3).map(|k| plate.iter().map(|v| v[k]).sum::<f64>() / n).collect();
    let thermal = plate.iter().map(|v| (0..3).map(|k| (v[k] - mean[k]).powi(2)).sum::<f64>()).sum::<f64>() / (2.0 * n);
    eprintln!("plate thermal KE after the impact: {hot:.5} E per particle (f64 from the state: {thermal:.5}); {} plate particles", st.info.plate_particles);
    assert!(hot > 1e-3, "the impact heats the plate: {hot}");
    assert!((hot / thermal - 1.0).abs() < 1e-3, "GPU {hot} against f64 {thermal}");
}

#[test]
fn the_displacement_effect_keeps_the_initial_sites() {
    let _g = gpu_lock();
    let (st, mut sim) = build(&with_effects(&["displacement"], &[]));
    sim.advance(300).unwrap();
    let pos0: Vec<[f32; 4]> =
        crater::gpu::readback::read_vec(sim.context(), sim.buffer(displacement::POS0).unwrap(), st.system.n()).unwrap();
    assert_eq!(pos0, st.system.pos, "pos0 holds the initial sites");
    let pos = sim.read_positions().unwrap();
    let max = pos.iter().zip(&pos0).map(|(a, b)| (a[2] - b[2]).abs()).fold(0.0, f32::max);
    assert!(max > 0.1, "particles moved from their sites (max {max} a)");
}

/// A synthetic impact with known phase starts: contact at t = 1; the force on the ball
/// peaks 0.3 later and decays to a plateau; the ball (rear at speed 2, front at speed 1) is
/// used up at t = 5 when its rear meets its front; the crater grows more slowly until t = 8,
/// then oscillates with a decaying amplitude.
#[test]
fn the_phase_detector_finds_known_phase_starts() {
    let (d, nn, v, u) = (4.2, 0.05, 2.0, 1.0);
    let dt = 0.05;
    let mut s = Vec::new();
    let mut momentum = -100.0 * v;
    for k in 0..400 {
        let t = k as f64 * dt;
        let tc = t - 1.0;
        let front = if tc < 0.0 { v * tc } else { u * tc.min(4.0) + 0.5 * (tc - 4.0).clamp(0.0, 3.0) };
        let rear = if tc < 0.0 { d - front } else { (d - v * tc).max(-front + 0.2) };
        let f = if tc < 0.0 { 0.0 } else { 400.0 * std::f64::consts::E * (tc / 0.3) * (-tc / 0.3).exp() + 20.0 };
        let ring = if t > 8.0 { 0.3 * (7.0 * (t - 8.0)).sin() * (-(t - 8.0) / 3.0).exp() } else { 0.0 };
        let depth = front.max(0.0) + ring;
        s.push(phases::PhaseInput { time: t, front, rear, momentum_z: momentum, depth });
        momentum += f * dt;
    }
    let p = phases::detect(&s, d, nn, d / v);
    eprintln!("{p:?}");
    let near = |x: Option<f64>, want: f64, tol: f64| x.is_some_and(|x| (x - want).abs() <= tol);
    assert!(near(p.contact, 1.0 + dt, 1e-9), "contact {:?}", p.contact);
    // The contact pressure (force over the growing contact area) is highest just after
    // contact, and the front moves at the steady speed u from contact on: II follows as soon
    // as the smoothed front speed has settled.
    assert!(p.quasi_steady.is_some_and(|t| t > 1.0 + dt && t < 1.5), "II {:?}", p.quasi_steady);
    assert!(near(p.inertial, 5.0, 0.15), "III {:?}", p.inertial);
    // The first crest of the oscillation (period 0.9) at most one period after t = 8.
    assert!(p.oscillation.is_some_and(|t| (8.0..=8.9).contains(&t)), "IV {:?}", p.oscillation);
    assert_eq!(p.at(0.5), 0);
    assert_eq!(p.at(p.inertial.unwrap() + 1e-9), 3);
    // Online: with only the samples up to t = 4, phases III and IV are not yet known.
    let early = phases::detect(&s[..80], d, nn, d / v);
    assert!(early.contact.is_some() && early.inertial.is_none() && early.oscillation.is_none(), "{early:?}");
}
