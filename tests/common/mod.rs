//! Shared helpers of the integration tests.
#![allow(dead_code)]

use std::sync::{Arc, Mutex, OnceLock};

use crater::gpu::GpuContext;
use glam::DVec3;

/// The overrides of the tiny run the CLI tests use: a 60-particle ball for 30 µs, stopped at
/// the end time, sampled every 10 steps (a few seconds on lavapipe).
pub const TINY: &[&str] = &[
    "--set",
    "projectile.particles=60",
    "--set",
    "run.stop=end_time",
    "--set",
    "run.end_us=30",
    "--set",
    "measure.sample_every=10",
];

/// The test device. A test that finds no adapter fails (it never skips): CI has lavapipe.
pub fn gpu() -> Arc<GpuContext> {
    static CTX: OnceLock<Arc<GpuContext>> = OnceLock::new();
    CTX.get_or_init(|| match GpuContext::new() {
        Ok(c) => {
            eprintln!("test adapter: {}", c.adapter_name());
            Arc::new(c)
        }
        Err(e) => panic!("GPU tests need an adapter (install mesa-vulkan-drivers): {e}"),
    })
    .clone()
}

/// GPU tests share one device; running them one at a time keeps lavapipe's threads from
/// fighting over the 2 cores and keeps per-test memory low.
pub fn gpu_lock() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|e| e.into_inner())
}

/// A small deterministic pseudo-random generator (xorshift64*), so tests need no crate.
pub struct Rng(u64);
impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E3779B97F4A7C15) | 1)
    }
    pub fn next_f64(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-1, 1).
    pub fn sym(&mut self) -> f64 {
        2.0 * self.next_f64() - 1.0
    }
    pub fn vec(&mut self, amp: f64) -> DVec3 {
        DVec3::new(self.sym(), self.sym(), self.sym()) * amp
    }
}

/// A block of FCC lattice (nearest-neighbour distance `nn`) with `k` half-cells per side.
pub fn fcc_block(k: i64, nn: f64) -> Vec<DVec3> {
    let h = nn / std::f64::consts::SQRT_2;
    let mut out = Vec::new();
    for z in 0..k {
        for y in 0..k {
            for x in 0..k {
                if (x + y + z) % 2 == 0 {
                    out.push(DVec3::new(x as f64, y as f64, z as f64) * h);
                }
            }
        }
    }
    out
}

/// A perturbed FCC block (`k` half-cells a side, nearest neighbours `nn`) with uniform random
/// velocities of amplitude `vamp` per component and zero total momentum.
pub fn thermal_block(k: i64, nn: f64, amp: f64, vamp: f64, seed: u64) -> (Vec<DVec3>, Vec<DVec3>) {
    let mut rng = Rng::new(seed);
    let pos: Vec<DVec3> = fcc_block(k, nn).into_iter().map(|p| p + rng.vec(amp)).collect();
    let mut vel: Vec<DVec3> = (0..pos.len()).map(|_| rng.vec(vamp)).collect();
    let mean = vel.iter().copied().sum::<DVec3>() / vel.len() as f64;
    for v in &mut vel {
        *v -= mean;
    }
    (pos, vel)
}

/// Kinetic and potential energy of a simulation's current state from the f64 reference
/// (potential shifted by `shift` per pair), E.
pub fn cpu_energy(sim: &crater::sim::Simulation, rc: f64, shift: f64) -> (f64, f64) {
    use crater::sim::reference;
    let p = to_f64(&sim.read_positions().unwrap());
    let v = to_f64(&sim.read_velocities().unwrap());
    (reference::kinetic_energy(&v), reference::potential_energy(&p, rc, shift))
}

pub fn to_f64(v: &[[f32; 4]]) -> Vec<DVec3> {
    v.iter().map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).collect()
}

/// Plans that between them hold every pass a scene can schedule, each with its overrides and
/// scene: every effect with the adaptive step, every effect with a fixed step (the guard), the
/// absorbing layer fused into the kick and unfused, the f64 state, and the cell gather
/// without a neighbour list; and two metals (the `two_materials` variants: every effect but
/// ejecta, which two metals refuse, with the list, the cell gather and the f64 state); a
/// 100-particle ball on `tests/scenes/good/minimal.toml`.
pub fn plans_with_every_pass() -> Vec<(String, crater::scene::Scene, crater::sim::plan::Plan)> {
    use crater::scene::{Effect, Scene};
    let all: Vec<String> = Effect::ALL.iter().map(|e| format!("\"{}\"", e.name())).collect();
    let others: Vec<String> =
        Effect::ALL.iter().filter(|e| **e != Effect::AdaptiveStep).map(|e| format!("\"{}\"", e.name())).collect();
    let two: Vec<String> =
        Effect::ALL.iter().filter(|e| **e != Effect::Ejecta).map(|e| format!("\"{}\"", e.name())).collect();
    let variants: Vec<Vec<String>> = vec![
        vec![format!("effects=[{}]", all.join(","))],
        vec![format!("effects=[{}]", others.join(",")), "integrator.kind=fixed".into()],
        vec!["effects=[\"absorbing_boundary\"]".into()],
        vec!["effects=[\"absorbing_boundary\"]".into(), "integrator.kind=fixed".into()],
        vec!["integrator.precision=\"f64\"".into()],
        vec!["integrator.skin=0".into()],
        vec![format!("effects=[{}]", two.join(",")), "target.metal=\"aluminium\"".into()],
        vec!["effects=[\"energy\"]".into(), "integrator.skin=0".into(), "target.metal=\"aluminium\"".into()],
        vec!["integrator.precision=\"f64\"".into(), "target.metal=\"aluminium\"".into()],
    ];
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/scenes/good/minimal.toml");
    variants
        .into_iter()
        .map(|mut sets| {
            sets.push("projectile.particles=100".into());
            let scene = Scene::load(&path, &sets).unwrap_or_else(|e| panic!("{sets:?}: {e}"));
            let st = crater::sim::setup::build(&scene).expect("build");
            let plan = crater::sim::plan::Plan::new(&st.system);
            (sets.join(" "), scene, plan)
        })
        .collect()
}

/// Whether a function or entry point of `module` uses the global `h` (wgpu's automatic layout
/// drops bindings that are declared but unused).
pub fn uses_global(module: &naga::Module, h: naga::Handle<naga::GlobalVariable>) -> bool {
    let uses = |f: &naga::Function| {
        f.expressions.iter().any(|(_, e)| matches!(e, naga::Expression::GlobalVariable(g) if *g == h))
    };
    module.entry_points.iter().any(|ep| uses(&ep.function)) || module.functions.iter().any(|(_, f)| uses(f))
}

/// A virtual X server for the window test, stopped when dropped.
pub struct Xvfb {
    child: std::process::Child,
    pub display: String,
}

impl Xvfb {
    pub fn start() -> Self {
        use std::io::BufRead;
        let mut child = std::process::Command::new("Xvfb")
            .args(["-displayfd", "1", "-screen", "0", "1280x800x24", "-nolisten", "tcp"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("the window test needs Xvfb (apt-get install xvfb): {e}"));
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().expect("stdout"))
            .read_line(&mut line)
            .expect("Xvfb prints its display");
        let n: u32 = line.trim().parse().unwrap_or_else(|_| panic!("Xvfb did not start (printed {line:?})"));
        Self { child, display: format!(":{n}") }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
