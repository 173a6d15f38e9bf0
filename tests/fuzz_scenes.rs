//! A seeded fuzz test of the scene loader and the `--set` parser: mutated copies of every
//! bundled, good and bad scene (lines deleted, duplicated, swapped or cut; values swapped or
//! replaced by huge, tiny, non-finite, wrongly typed or deeply nested ones; random bytes and
//! table headers inserted), each with random overrides. Every case must end in a loaded scene
//! or an error that names its origin and a key or a line, and none may panic, take more than a
//! second or allocate more than 100 MB. A loaded scene is also sized (`setup::estimate`),
//! which every command does before building it.
//!
//! A small share of the cases also runs through the binary (`crater run --dry-run`): exit 0
//! or 2, never a panic.
//!
//! The allocator of this test binary counts the bytes in use, so the test is the binary's only
//! test: nothing else allocates while a case is measured.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use crater::scene::Scene;

/// Bytes in use, and the most in use since the last reset.
static IN_USE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = IN_USE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        IN_USE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let p = unsafe { System.realloc(ptr, layout, new_size) };
        if !p.is_null() {
            if new_size >= layout.size() {
                let now = IN_USE.fetch_add(new_size - layout.size(), Ordering::Relaxed) + new_size - layout.size();
                PEAK.fetch_max(now, Ordering::Relaxed);
            } else {
                IN_USE.fetch_sub(layout.size() - new_size, Ordering::Relaxed);
            }
        }
        p
    }
}

#[global_allocator]
static ALLOC: Counting = Counting;

/// Cases through the library.
const CASES: usize = 40_000;
/// Of which this many also run through the binary.
const BINARY_CASES: usize = 40;
const MAX_CASE_TIME: Duration = Duration::from_secs(1);
const MAX_CASE_BYTES: usize = 100 << 20;

/// splitmix64: the same cases on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn pick<'a, T>(&mut self, v: &'a [T]) -> &'a T {
        &v[self.below(v.len())]
    }
}

/// Values a user (or a broken script) might write.
const NASTY: &[&str] = &[
    "0",
    "-0",
    "-1",
    "1",
    "2",
    "13",
    "12",
    "0.5",
    "1e308",
    "-1e308",
    "1e309",
    "1e-300",
    "5e-324",
    "nan",
    "+nan",
    "inf",
    "-inf",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "-9223372036854775808",
    "1e19",
    "5e7",
    "50000000",
    "1e9",
    "1e10",
    "2.5",
    "0.1",
    "100",
    "20000",
    "20001",
    "true",
    "false",
    "\"\"",
    "\"copper\"",
    "\"steel\"",
    "\"nope\"",
    "\"end_time\"",
    "\"settled\"",
    "\"fixed\"",
    "\"adaptive\"",
    "\"shifted\"",
    "\"f64\"",
    "[]",
    "{}",
    "[1, 2]",
    "[0, 0, 0]",
    "[1e308, -1e308]",
    "[\"energy\"]",
    "[\"absorbing_boundary\", \"temperature\"]",
    "[\"damage\", \"damage\"]",
    "{ a = 1 }",
    "1979-05-27T07:32:00Z",
    "0x10",
    "1_000",
    "'single'",
    "\"\"\"multi\nline\"\"\"",
    "\"\\u0000\"",
    "\"ü∂ƒ©\"",
];

const KEYS: &[&str] = &[
    "name",
    "description",
    "effects",
    "projectile.metal",
    "projectile.diameter_mm",
    "projectile.particles",
    "projectile.speed_m_s",
    "projectile.gap_a",
    "target.metal",
    "target.width_mm",
    "target.width_diameters",
    "target.thickness_mm",
    "target.thickness_diameters",
    "model.cutoff",
    "model.gamma",
    "model.beta",
    "model.kappa",
    "model.energy_j",
    "model.potential",
    "integrator.kind",
    "integrator.max_displacement",
    "integrator.max_step_fraction",
    "integrator.step_fraction",
    "integrator.precision",
    "run.stop",
    "run.end_us",
    "run.settle_tolerance",
    "run.settle_window_us",
    "run.max_steps",
    "run.replicas",
    "run.seed",
    "measure.sample_every",
    "measure.column_radius",
    "measure.fill_fraction",
    "measure.front_quantile",
    "output.dir",
    "render.camera",
    "render.color",
    "render.range",
    "render.size",
    "render.every_us",
    "render.cut",
    "render.cut_normal",
    "render.cut_offset_mm",
    "render.fov_deg",
    "metals.x.density_kg_m3",
    "metals.x.hardness_pa",
    "effect_params.absorbing_boundary.thickness_a",
    "effect_params.absorbing_boundary.max_rate",
    "effect_params.damage.stretch",
    "projectile",
    "a.b.c.d.e.f.g.h",
    "",
    ".",
    "..",
    "projectile.",
    ".speed",
    "x y",
    "ü",
];

fn corpus() -> Vec<(PathBuf, String)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in ["scenes", "tests/scenes/good", "tests/scenes/bad"] {
        let mut v: Vec<PathBuf> = std::fs::read_dir(root.join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        v.sort();
        files.extend(v);
    }
    files.into_iter().map(|p| (p.clone(), std::fs::read_to_string(&p).unwrap())).collect()
}

/// The value part of a `key = value` line.
fn split_kv(line: &str) -> Option<(&str, &str)> {
    let (k, v) = line.split_once('=')?;
    (!k.trim_start().starts_with('#') && !k.trim_start().starts_with('[')).then_some((k, v))
}

fn mutate(rng: &mut Rng, text: &str, others: &[(PathBuf, String)]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for _ in 0..1 + rng.below(3) {
        let n = lines.len();
        match rng.below(11) {
            0 if !lines.is_empty() => {
                let i = rng.below(n);
                lines.remove(i);
            }
            1 if !lines.is_empty() => {
                let i = rng.below(n);
                let l = lines[i].clone();
                lines.insert(rng.below(n + 1), l);
            }
            2 if lines.len() >= 2 => {
                // Swap the values of two key lines (a string where a number was, ...).
                let (i, j) = (rng.below(n), rng.below(n));
                if let (Some((ki, vi)), Some((kj, vj))) = (split_kv(&lines[i]), split_kv(&lines[j])) {
                    let (a, b) = (format!("{ki}={vj}"), format!("{kj}={vi}"));
                    lines[i] = a;
                    lines[j] = b;
                }
            }
            3 | 4 if !lines.is_empty() => {
                let i = rng.below(n);
                if let Some((k, _)) = split_kv(&lines[i]) {
                    lines[i] = format!("{k}= {}", rng.pick(NASTY));
                }
            }
            5 => {
                // Random bytes (valid UTF-8: the loader takes text) somewhere in a line.
                let i = rng.below(n.max(1));
                let junk: String = (0..1 + rng.below(12))
                    .map(|_| {
                        let c = rng.pick(&[
                            '"', '\'', '[', ']', '{', '}', '=', '.', ',', '#', '\\', '\n', '\t', ' ', 'a', '1', 'e',
                            '-', 'é', '\u{0}', '\u{7f}', '\u{feff}', '𝄞',
                        ]);
                        *c
                    })
                    .collect();
                if let Some(l) = lines.get_mut(i) {
                    let cut = l.char_indices().map(|(k, _)| k).nth(rng.below(l.chars().count() + 1)).unwrap_or(l.len());
                    l.insert_str(cut, &junk);
                } else {
                    lines.push(junk);
                }
            }
            6 => {
                // Cut the file short.
                let keep = rng.below(n + 1);
                lines.truncate(keep);
            }
            7 => {
                let header = rng.pick(&[
                    "[projectile]",
                    "[target]",
                    "[model]",
                    "[run]",
                    "[metals.x]",
                    "[[run]]",
                    "[effect_params.damage]",
                    "[a.b.c.d.e.f.g.h.i.j]",
                    "[render]",
                    "[]",
                    "[projectile.metal]",
                ]);
                lines.insert(rng.below(n + 1), header.to_string());
            }
            8 => {
                // Deep nesting: an array or inline table hundreds of levels deep.
                let depth = 1 + rng.below(600);
                let (open, close) = if rng.below(2) == 0 { ("[", "]") } else { ("{a=", "}") };
                let v = format!("{}1{}", open.repeat(depth), close.repeat(depth));
                let key = rng.pick(KEYS).rsplit('.').next().unwrap_or("x").to_string();
                lines.insert(rng.below(n + 1), format!("{} = {v}", if key.is_empty() { "x" } else { &key }));
            }
            9 => {
                // A line from another scene file.
                let (_, other) = rng.pick(others);
                let ol: Vec<&str> = other.lines().collect();
                if !ol.is_empty() {
                    let l = ol[rng.below(ol.len())].to_string();
                    lines.insert(rng.below(n + 1), l);
                }
            }
            _ => {
                // A long line.
                let i = rng.below(n + 1);
                lines.insert(i, format!("description = \"{}\"", "x".repeat(rng.below(100_000))));
            }
        }
    }
    lines.join("\n")
}

/// Plausible values: inside or near the keys' ranges.
const PLAUSIBLE: &[&str] = &[
    "0.02", "0.04", "0.5", "1", "2", "3", "5", "13", "60", "100", "300", "800", "1046", "2500", "1e3", "2e4", "0.9",
    "1.1", "2.1", "2.5",
];

fn gentle(rng: &mut Rng, text: &str) -> (String, Vec<String>) {
    if rng.below(2) == 0 {
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        let candidates: Vec<usize> = (0..lines.len()).filter(|&i| split_kv(&lines[i]).is_some()).collect();
        if !candidates.is_empty() {
            let i = *rng.pick(&candidates);
            let (k, _) = split_kv(&lines[i]).unwrap();
            lines[i] = format!("{k}= {}", rng.pick(PLAUSIBLE));
        }
        (lines.join("\n"), Vec::new())
    } else {
        let key = rng.pick(&KEYS[..50]);
        (text.to_string(), vec![format!("{key}={}", rng.pick(PLAUSIBLE))])
    }
}

/// A case's text for a failure message: long lines and long files cut.
fn shorten(text: &str) -> String {
    let lines: Vec<String> =
        text.lines()
            .take(80)
            .map(|l| {
                if l.chars().count() > 160 {
                    l.chars().take(160).collect::<String>() + " [...]"
                } else {
                    l.to_string()
                }
            })
            .collect();
    lines.join("\n")
}

fn overrides(rng: &mut Rng) -> Vec<String> {
    (0..rng.below(4))
        .map(|_| match rng.below(9) {
            0 => rng.pick(KEYS).to_string(), // no `=`
            8 => {
                // A key thousands of tables deep, or a value nested as deep.
                let depth = 1 + rng.below(3000);
                if rng.below(2) == 0 {
                    format!("{}=1", vec!["a"; depth].join("."))
                } else {
                    format!("{}={}1{}", rng.pick(KEYS), "[".repeat(depth), "]".repeat(depth))
                }
            }
            1 => format!("={}", rng.pick(NASTY)),
            2 => format!("{}={}=", rng.pick(KEYS), rng.pick(NASTY)),
            _ => format!("{}={}", rng.pick(KEYS), rng.pick(NASTY)),
        })
        .collect()
}

#[test]
fn mutated_scenes_and_overrides_load_or_fail_cleanly() {
    let files = corpus();
    assert!(files.len() > 50, "the corpus is missing");
    let loadable: Vec<(PathBuf, String)> =
        files.iter().filter(|(p, t)| Scene::from_toml_str(t, &p.display().to_string(), &[]).is_ok()).cloned().collect();
    assert!(loadable.len() > 5, "too few scenes load");
    let mut rng = Rng(0x5CE9_E5F0_0D00_0001);
    let started = Instant::now();
    let (mut loaded, mut refused) = (0usize, 0usize);
    let mut slowest = Duration::ZERO;
    let mut most_bytes = 0usize;
    let mut binary: Vec<(String, Vec<String>)> = Vec::new();
    for case in 0..CASES {
        let (path, text, mutated, sets) = if case % 4 == 0 {
            // A gentle case: a scene that loads, one value changed to a plausible one (in
            // the file or by an override), so that loaded scenes are sized too.
            let (path, text) = rng.pick(&loadable);
            let (mutated, sets) = gentle(&mut rng, text);
            (path, text, mutated, sets)
        } else {
            let (path, text) = rng.pick(&files);
            let mutated = mutate(&mut rng, text, &files);
            let sets = overrides(&mut rng);
            (path, text, mutated, sets)
        };
        let _ = text;
        let origin = "fuzz.toml";
        let base = IN_USE.load(Ordering::Relaxed);
        PEAK.store(base, Ordering::Relaxed);
        let t0 = Instant::now();
        let result = std::panic::catch_unwind(|| {
            Scene::from_toml_str(&mutated, origin, &sets).map(|s| {
                // What every command does before it builds: count the run's size.
                let est = crater::sim::setup::estimate(&s);
                (s.name.clone(), est.particles())
            })
        });
        let dt = t0.elapsed();
        let bytes = PEAK.load(Ordering::Relaxed).saturating_sub(base);
        let describe = || format!("case {case} (from {}), overrides {sets:?}:\n{}", path.display(), shorten(&mutated));
        let result = result.unwrap_or_else(|_| panic!("panicked on {}", describe()));
        assert!(dt <= MAX_CASE_TIME, "took {dt:?} on {}", describe());
        assert!(bytes <= MAX_CASE_BYTES, "allocated {bytes} B on {}", describe());
        slowest = slowest.max(dt);
        most_bytes = most_bytes.max(bytes);
        match result {
            Ok((_, n)) => {
                loaded += 1;
                assert!(n > 0, "a loaded scene with no particles: {}", describe());
            }
            Err(e) => {
                refused += 1;
                let shown = e.to_string();
                assert!(
                    shown.starts_with(origin) || shown.starts_with("--set"),
                    "the error does not name its file or --set: {shown}\n{}",
                    describe()
                );
                // An override's error quotes the override itself; a file's names a key or a line.
                assert!(
                    e.key.is_some() || e.line_col.is_some() || e.origin == "--set",
                    "the error names no key and no line: {shown}\n{}",
                    describe()
                );
                assert!(!e.message.trim().is_empty(), "an empty message: {}", describe());
            }
        }
        if binary.len() < BINARY_CASES && case % (CASES / BINARY_CASES) == 0 {
            binary.push((mutated, sets));
        }
    }
    eprintln!(
        "{CASES} cases in {:.2} s: {loaded} loaded, {refused} refused; slowest {:.1} ms, most allocated {:.1} MB",
        started.elapsed().as_secs_f64(),
        slowest.as_secs_f64() * 1e3,
        most_bytes as f64 / 1e6
    );
    assert!(
        loaded > CASES / 20 && refused > CASES / 2,
        "the mutations do not cover both outcomes: {loaded} loaded, {refused} refused"
    );

    // Through the binary: exit 0 (a dry run of a scene that loads and fits) or 2 (refused),
    // never a panic (101) or a signal.
    let dir = std::env::temp_dir().join(format!("crater-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("fuzz.toml");
    for (k, (text, sets)) in binary.iter().enumerate() {
        std::fs::write(&file, text).unwrap();
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_crater"));
        cmd.args(["run", file.to_str().unwrap(), "--dry-run"]);
        for s in sets {
            cmd.args(["--set", s]);
        }
        let out = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            matches!(out.status.code(), Some(0) | Some(2)),
            "binary case {k}: status {:?}\nstderr: {err}\noverrides {sets:?}\n{}",
            out.status,
            shorten(text)
        );
        if out.status.code() == Some(2) {
            assert!(err.contains("error: "), "binary case {k}: exit 2 without an error line: {err}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
