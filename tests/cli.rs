//! The `crater` binary end to end: exit codes and messages for bad scenes, the pass list of
//! `run --dry-run`, the files of a tiny run, and `info`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn crater(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_crater")).args(args).current_dir(root()).output().expect("the crater binary runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A fresh, empty scratch folder for one test (removed by the test when it passes).
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crater-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn a_bad_scene_exits_2_naming_file_line_column_and_key() {
    let out = crater(&["run", "tests/scenes/bad/speed_out_of_range.toml", "--dry-run"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "exit status {:?}, stderr:\n{err}", out.status);
    assert!(err.contains("tests/scenes/bad/speed_out_of_range.toml:5:13:"), "no file:line:col in:\n{err}");
    assert!(err.contains("`projectile.speed_m_s`"), "no key in:\n{err}");
    assert!(err.contains("(0, 20000]"), "no allowed range in:\n{err}");
    assert!(out.stdout.is_empty(), "a failed run printed to stdout: {}", text(&out.stdout));

    // A bad --set override: also exit 2, naming `--set` and the key.
    let out = crater(&["run", "scenes/quick.toml", "--dry-run", "--set", "projectile.speed_m_s=50000"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr:\n{err}");
    assert!(err.contains("--set") && err.contains("`projectile.speed_m_s`"), "stderr:\n{err}");

    // A missing file is bad input too.
    let out = crater(&["run", "tests/scenes/no_such_scene.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("no_such_scene.toml"));
}

#[test]
fn a_scene_error_is_printed_once() {
    // BUG (src/error.rs, `Error::Scene(#[from] SceneError)` with `#[error("{0}")]`): `#[from]`
    // also makes the SceneError the variant's `source()`, so main.rs's `{e:#}` prints the
    // message, then ": ", then the same message again as its cause:
    //   error: <file>:5:13: `projectile.speed_m_s`: ... m/s: <file>:5:13: `projectile.speed_m_s`: ... m/s
    // (`#[error(transparent)]` would print it once.)
    let out = crater(&["run", "tests/scenes/bad/speed_out_of_range.toml", "--dry-run"]);
    let err = text(&out.stderr);
    let times = err.matches("50000 is out of range").count();
    assert_eq!(times, 1, "the error message appears {times} times:\n{err}");
}

fn dry_run(scene: &str, sets: &[&str]) -> String {
    let mut args = vec!["run", scene, "--dry-run"];
    for s in sets {
        args.extend(["--set", s]);
    }
    let out = crater(&args);
    assert!(out.status.success(), "dry run {args:?} failed:\n{}", text(&out.stderr));
    text(&out.stdout)
}

/// The pass labels listed under one heading of a printed plan.
fn section(plan: &str, heading: &str) -> Vec<String> {
    plan.lines()
        .skip_while(|l| l.trim() != heading)
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.trim().split_once(". ").map(|(_, rest)| label(rest)))
        .collect()
}

/// A printed pass without its owner tag (`step_size  [adaptive_step]` -> `step_size`).
fn label(line: &str) -> String {
    line.split("  [").next().unwrap_or(line).to_string()
}

/// The pass labels of a printed plan (lines `  N. label`), buffers excluded.
fn passes(plan: &str) -> Vec<String> {
    plan.lines()
        .take_while(|l| !l.starts_with("buffers:"))
        .filter_map(|l| {
            let (num, rest) = l.trim().split_once(". ")?;
            num.parse::<u32>().ok().map(|_| label(rest))
        })
        .collect()
}

#[test]
fn dry_run_prints_the_plan_the_scene_asks_for() {
    let out_dir = scratch("dry");
    let od = out_dir.to_str().unwrap();
    // quick.toml: the adaptive step (default) -> its reduction passes; no energy passes.
    let plan = dry_run("scenes/quick.toml", &[]);
    let p = passes(&plan);
    assert!(plan.contains("particles"), "no particle count in:\n{plan}");
    for want in ["lj_force_list", "verlet_kick_drift", "bin_order", "motion_max", "step_size", "depth_histogram"] {
        assert!(p.iter().any(|x| x == want), "adaptive plan lacks `{want}`:\n{plan}");
    }
    // The layer's damping and the adaptive step's maxima follow the second kick directly, so
    // they run inside it every step; the maxima also run alone once at set-up.
    let every = section(&plan, "passes every step:");
    assert!(
        every.iter().any(|x| x == "verlet_kick + absorbing_boundary + motion_max"),
        "the kick is not fused:\n{plan}"
    );
    assert!(
        !every.iter().any(|x| x == "motion_max" || x == "absorbing_boundary"),
        "fused passes also run alone:\n{plan}"
    );
    assert!(section(&plan, "passes once at start:").iter().any(|x| x == "motion_max"), "no maxima at set-up:\n{plan}");
    // The neighbour list (the default skin): binning and the build only on rebuilds; the
    // build's positions are saved by bin_count, and no pass clears the counts.
    for want in ["nlist_check", "nlist_decide", "nlist_build  (on rebuilds)", "bin_count + nlist_ref  (on rebuilds)"] {
        assert!(plan.contains(want), "the list's plan lacks `{want}`:\n{plan}");
    }
    assert!(
        !p.iter().any(|x| x == "nlist_ref" || x == "nlist_ref  (on rebuilds)" || x.starts_with("bin_clear")),
        "{plan}"
    );
    let cells = passes(&dry_run("scenes/quick.toml", &["integrator.skin=0"]));
    assert!(
        cells.iter().any(|x| x == "lj_force") && !cells.iter().any(|x| x.starts_with("nlist")),
        "skin 0: {cells:?}"
    );
    assert!(!plan.contains("energy_terms"), "energy passes without the energy effect:\n{plan}");
    // A dry run creates nothing.
    let out = crater(&["run", "scenes/quick.toml", "--dry-run", "--out", od]);
    assert!(out.status.success());
    assert!(!out_dir.exists(), "a dry run created {}", out_dir.display());

    // A fixed step: no adaptive reduction. (quick.toml sets adaptive-only keys, which a fixed
    // integrator rejects, so the override goes on the minimal scene.)
    let plan = dry_run("tests/scenes/good/minimal.toml", &["integrator.kind=fixed"]);
    let p = passes(&plan);
    assert!(p.iter().any(|x| x == "lj_force_list"), "fixed plan lacks lj_force_list:\n{plan}");
    let every = section(&plan, "passes every step:");
    assert!(
        !every.iter().any(|x| x == "motion_max" || x == "step_size"),
        "fixed plan has adaptive passes every step:\n{plan}"
    );
    assert!(!plan.contains("step_size"), "fixed plan has the step-size pass:\n{plan}");
    // The fixed step keeps its displacement guard, on sample steps only.
    let sample = section(&plan, "passes on sample steps:");
    assert!(sample.iter().any(|x| x == "motion_max (guard)"), "fixed plan lacks the guard:\n{plan}");
    assert!(!plan.contains("tau_log"), "fixed plan allocates the adaptive log:\n{plan}");
    let plan = dry_run("tests/scenes/good/minimal.toml", &[]);
    assert!(plan.contains("motion_max") && plan.contains("step_size"), "the default step is adaptive:\n{plan}");

    // The energy effect adds its passes (and only then).
    let plan = dry_run("scenes/quick.toml", &["effects=[\"energy\"]"]);
    assert!(
        passes(&plan).iter().any(|x| x == "energy_terms_list"),
        "no energy_terms_list with effects = [\"energy\"]:\n{plan}"
    );
    assert!(plan.contains("energy_total"));
    // Each pass and buffer of an effect names its owner.
    assert!(plan.contains("energy_terms_list  [energy]") && plan.contains("step_size  [adaptive_step]"), "{plan}");
    // Without the neighbour list the energy pass walks the cells.
    let plan = dry_run("scenes/quick.toml", &["effects=[\"energy\"]", "integrator.skin=0"]);
    assert!(plan.contains("energy_terms  [energy]") && !plan.contains("energy_terms_list"), "{plan}");
    let plan = dry_run("scenes/quick.toml", &["effects=[\"crater_profile\"]"]);
    assert_eq!(
        section(&plan, "passes on request (crater_profile):"),
        ["clear profile_hist", "crater_profile"],
        "{plan}"
    );
}

#[test]
fn a_tiny_run_writes_summary_and_depth_files() {
    let _g = common::gpu_lock();
    let out_dir = scratch("run");
    let od = out_dir.to_str().unwrap();
    let t = std::time::Instant::now();
    let out = crater(&[
        "run",
        "scenes/quick.toml",
        "--quiet",
        "--out",
        od,
        "--set",
        "projectile.particles=60",
        "--set",
        "run.stop=end_time",
        "--set",
        "run.end_us=3",
    ]);
    let (so, se) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "run failed ({:?}):\n{se}", out.status);
    eprintln!("tiny run: {:.2} s", t.elapsed().as_secs_f64());
    assert!(so.contains("h/d") && so.contains("wrote"), "no summary table / file list:\n{so}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).expect("summary.json written"))
            .expect("summary.json is JSON");
    let hd = summary["h_over_d"].as_f64().expect("h_over_d is a number");
    assert!(hd.is_finite() && hd >= 0.0, "h_over_d = {hd}");
    let adapter = summary["adapter"].as_str().expect("adapter is a string");
    assert!(!adapter.is_empty());
    assert_eq!(summary["ball_particles_requested"].as_u64(), Some(60));
    assert_eq!(summary["stop_reason"].as_str(), Some("EndTime"));
    let simulated = summary["simulated_us"].as_f64().unwrap();
    assert!((3.0..3.0 + 2.0 * summary["tau_us"].as_f64().unwrap()).contains(&simulated), "simulated {simulated} us");

    let csv = std::fs::read_to_string(out_dir.join("depth.csv")).expect("depth.csv written");
    let mut lines = csv.lines();
    let header = lines.next().expect("a header");
    assert!(header.starts_with("time_us,depth_mm,h_over_d,"), "header: {header}");
    let cols = header.split(',').count();
    let rows: Vec<Vec<f64>> = lines
        .map(|l| {
            l.split(',').map(|x| x.parse::<f64>().unwrap_or_else(|_| panic!("bad field {x:?} in {l:?}"))).collect()
        })
        .collect();
    assert!(rows.len() >= 2, "only {} samples", rows.len());
    assert!(rows.iter().all(|r| r.len() == cols), "a row has the wrong number of fields");
    assert_eq!(rows[0][0], 0.0, "the first sample is at t = 0");
    assert!(rows.windows(2).all(|w| w[1][0] > w[0][0]), "time not increasing");
    assert!((rows.last().unwrap()[0] - simulated).abs() < 1e-3, "last sample vs summary time");

    // Written atomically: no temporary files left.
    for e in std::fs::read_dir(&out_dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        // The manifest of what the run wrote is the one hidden file that stays.
        assert!(
            name == ".crater-outputs" || (!name.starts_with('.') && !name.ends_with(".tmp")),
            "left a temporary file {name}"
        );
    }
    let _ = std::fs::remove_dir_all(&out_dir);
}

#[test]
fn info_lists_the_adapter() {
    let _g = common::gpu_lock();
    let out = crater(&["info"]);
    let so = text(&out.stdout);
    assert!(out.status.success(), "info failed:\n{}", text(&out.stderr));
    // The chosen adapter is starred: `* NAME (Backend, DeviceType)`.
    let line = so.lines().find(|l| l.starts_with("* ")).unwrap_or_else(|| panic!("no chosen adapter in:\n{so}"));
    let name = line[2..].split(" (").next().unwrap_or("");
    assert!(!name.trim().is_empty(), "no adapter name in {line:?}");
    assert!(so.contains("llvmpipe") || ["Vulkan", "Metal", "Dx12", "Gl"].iter().any(|b| line.contains(b)), "{so}");
    assert!(so.contains("max storage buffer binding"));
}

#[test]
fn a_tiny_render_writes_frames_and_an_animation() {
    let _g = common::gpu_lock();
    let out_dir = scratch("render");
    let od = out_dir.to_str().unwrap();
    let base = [
        "render",
        "scenes/quick.toml",
        "--quiet",
        "--out",
        od,
        "--size",
        "160x120",
        "--set",
        "projectile.particles=60",
        "--set",
        "run.stop=end_time",
        "--set",
        "run.end_us=3",
    ];
    let out = crater(&[&base[..], &["--every-us", "1"]].concat());
    assert!(out.status.success(), "render failed:\n{}", text(&out.stderr));
    let mut frames: Vec<String> =
        std::fs::read_dir(&out_dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    frames.sort();
    // t = 0, 1, 2 µs and the end (3 µs and a little), and the animation; nothing temporary.
    assert!(frames.iter().all(|f| !f.starts_with('.') || f == ".crater-outputs"), "temporary files left: {frames:?}");
    let pngs: Vec<_> = frames.iter().filter(|f| f.starts_with("frame_") && f.ends_with(".png")).collect();
    assert!((4..=5).contains(&pngs.len()), "frames: {frames:?}");
    assert!(frames.contains(&"crater.apng".to_string()), "no animation: {frames:?}");
    let (rgba, size) = crater::render::output::decode_png(&out_dir.join(pngs[0])).unwrap();
    assert_eq!(size, [160, 120]);
    // Not a blank frame: the plate (blue) and the ball (orange) are both on it.
    let px: Vec<&[u8]> = rgba.chunks(4).collect();
    assert!(px.iter().any(|p| p[2] > p[0] + 40), "no blue plate pixels");
    assert!(px.iter().any(|p| p[0] > p[2] + 60), "no orange ball pixels");

    // A bad size is refused with exit 2 before anything runs.
    let bad = crater(&["render", "scenes/quick.toml", "--size", "10x10", "--out", od]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad.stderr));
    assert!(text(&bad.stderr).contains("16..=8192"));
    // So is a sample count other than 1 or 4.
    let bad = crater(&["render", "scenes/quick.toml", "--samples", "2", "--out", od]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad.stderr));
    assert!(text(&bad.stderr).contains("expected 1 (no multisampling) or 4"), "{}", text(&bad.stderr));
    let _ = std::fs::remove_dir_all(&out_dir);

    // Without multisampling: the same frames, and the summary says so.
    let out = crater(&[&base[..], &["--final", "--samples", "1"]].concat());
    assert!(out.status.success(), "render failed:\n{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("(160x120, no MSAA)"), "{}", text(&out.stdout));
    let (rgba, size) = crater::render::output::decode_png(&out_dir.join("frame_00000.png")).unwrap();
    assert_eq!(size, [160, 120]);
    assert!(rgba.chunks(4).any(|p| p[2] > p[0] + 40), "no blue plate pixels");
    let _ = std::fs::remove_dir_all(&out_dir);
}

#[test]
fn f64_precision_on_an_adapter_without_f64_is_a_clear_error() {
    // Mesa's GL llvmpipe has no 64-bit floats in shaders (CI installs it beside lavapipe).
    let out_dir = scratch("f64-gl");
    let out = Command::new(env!("CARGO_BIN_EXE_crater"))
        .args(["run", "tests/scenes/good/minimal.toml", "--set", "integrator.precision=\"f64\"", "-q", "--out"])
        .arg(&out_dir)
        .env("WGPU_BACKEND", "gl")
        .current_dir(root())
        .output()
        .expect("the crater binary runs");
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "exit status {:?}, stderr:\n{err}", out.status);
    assert!(err.contains("(Gl, Cpu)"), "not run on the GL adapter:\n{err}");
    assert!(err.contains("integrator.precision = \"f64\"") && err.contains("SHADER_F64"), "unclear error:\n{err}");
    assert!(!out_dir.exists(), "a refused run created {}", out_dir.display());
}

#[test]
fn a_scene_that_cannot_fit_is_refused_from_its_counts_without_building_it() {
    // 5e7 requested ball particles is inside the key's range, but the plate around it would
    // hold about 3.8e9 particles: refused at once (counted, not built), exit 2.
    for extra in [&["--dry-run"][..], &["--out", "/tmp/crater-never-written"][..]] {
        let started = std::time::Instant::now();
        let mut args = vec!["run", "scenes/quick.toml", "--set", "projectile.particles=5e7"];
        args.extend_from_slice(extra);
        let out = crater(&args);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "stderr:\n{err}");
        assert!(err.contains("`projectile.particles`") && err.contains("cannot fit"), "{err}");
        assert!(err.contains("particles (") && err.contains("B per particle"), "no count or bytes in: {err}");
        assert!(err.contains("this machine allows"), "no limit in: {err}");
        assert!(started.elapsed().as_secs_f64() < 10.0, "the refusal took {:?}", started.elapsed());
    }
    // One that fits the machine but not the adapter's storage-buffer limit (128 MiB on
    // lavapipe; the estimate names the buffer): about 1.6e7 particles. With the neighbour list
    // (the default) its list is the largest buffer, and the refusal says how to do without.
    // (Without the list `pos` and `pos_sorted`, 16 B per particle each, are the largest.)
    for (skin, buffer) in [("0.3", "nl_list"), ("0", "pos")] {
        let set_skin = format!("integrator.skin={skin}");
        let out =
            crater(&["run", "scenes/quick.toml", "--dry-run", "--set", "projectile.particles=2e5", "--set", &set_skin]);
        let err = text(&out.stderr);
        if err.contains("exceeds the") {
            assert_eq!(out.status.code(), Some(2), "stderr:\n{err}");
            assert!(err.contains(&format!("largest buffer (`{buffer}")) && err.contains("per storage buffer"), "{err}");
            assert_eq!(err.contains("integrator.skin = 0"), buffer == "nl_list", "{err}");
        } else {
            // An adapter with larger buffers: the dry run describes the plan.
            assert!(out.status.success(), "stderr:\n{err}");
        }
    }
}

#[test]
fn every_writing_command_refuses_an_unwritable_folder_before_it_starts() {
    let bad = "/proc/crater-cannot-write";
    let tiny = ["--set", "projectile.particles=60", "--set", "run.end_us=5", "--set", "run.stop=end_time"];
    let cases: Vec<Vec<&str>> = vec![
        vec!["render", "scenes/quick.toml", "--final", "--out", bad],
        vec!["view", "scenes/quick.toml", "--frames", "1", "--out", bad],
        vec!["sweep", "scenes/quick.toml", "--metals", "copper", "--speeds", "1000", "--out", bad],
        vec!["calibrate", "scenes/quick.toml", "--max-trials", "1", "--out", "/proc/crater-cannot-write/cal.json"],
        vec![
            "study",
            "scenes/quick.toml",
            "--resolutions",
            "60",
            "--fixed-steps",
            "none",
            "--adaptive",
            "none",
            "--potentials",
            "none",
            "--precisions",
            "none",
            "--out",
            bad,
        ],
    ];
    for case in cases {
        let mut args = case.clone();
        args.extend_from_slice(&tiny);
        let out = crater(&args);
        let err = text(&out.stderr);
        assert!(!out.status.success(), "{case:?} succeeded");
        assert!(err.contains("cannot write /proc/crater-cannot-write"), "{case:?}: {err}");
        assert!(!err.contains("adapter:"), "{case:?} started before checking its folder: {err}");
    }
}
