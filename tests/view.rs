//! The interactive explorer (`crater view`). Its state without a window: play / pause /
//! step, rebuild with new values, reset, the automatic steps per frame, the stop rule, saving
//! the view and recording. Then the real window under a virtual X server (Xvfb, which
//! these tests start themselves): a screenshot after a few dozen frames must show the panel
//! and the particles. And without a display, a clear error that points to `crater render`.

#![cfg(feature = "gui")]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{gpu, gpu_lock, Xvfb};
use crater::app::state::MAX_STEPS_PER_FRAME;
use crater::app::{Action, Explorer, StepsMode};
use crater::render::output::decode_png;
use crater::run::StopReason;

const SCENE: &str = "scenes/quick.toml";
/// A coarse ball (about 40 particles) keeps the runs short.
const SMALL: &str = "projectile.particles=40";

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/output").join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn explorer(extra: &[&str], out: PathBuf) -> Explorer {
    let text = std::fs::read_to_string(SCENE).expect("scene readable");
    let mut set = vec![SMALL.to_string()];
    set.extend(extra.iter().map(|s| s.to_string()));
    Explorer::new(gpu(), text, SCENE.into(), set, out).expect("explorer starts")
}

#[test]
fn pause_stops_the_step_counter_and_step_takes_one() {
    let _g = gpu_lock();
    let mut ex = explorer(&[], out_dir("view-pause"));
    assert!(ex.playing, "the explorer starts playing");
    assert_eq!((ex.steps(), ex.samples.len()), (0, 1), "a sample at t = 0");
    ex.steps_mode = StepsMode::Fixed(10);
    assert_eq!(ex.tick(0.0), 10);
    assert_eq!(ex.steps(), 10);
    ex.apply(Action::Pause);
    let t = ex.time_us();
    for _ in 0..3 {
        assert_eq!(ex.tick(0.0), 0);
    }
    assert_eq!((ex.steps(), ex.time_us()), (10, t), "paused: no steps, no time");
    ex.apply(Action::Step);
    assert_eq!(ex.steps(), 11);
    assert!(!ex.playing && ex.time_us() > t);
    ex.apply(Action::TogglePlay);
    ex.steps_mode = StepsMode::Fixed(39);
    ex.tick(0.0);
    // quick.toml samples every 25 steps, as `crater run` does: at 0, 25 and 50.
    assert_eq!(ex.steps(), 50);
    assert_eq!(ex.samples.iter().map(|s| s.steps).collect::<Vec<_>>(), vec![0, 25, 50]);
    assert!(ex.error.is_none(), "{:?}", ex.error);
}

#[test]
fn rebuild_applies_a_new_speed_and_restarts_and_bad_values_are_refused() {
    let _g = gpu_lock();
    let mut ex = explorer(&[], out_dir("view-rebuild"));
    ex.steps_mode = StepsMode::Fixed(30);
    ex.tick(0.0);
    let b0 = ex.b();
    ex.params.speed_m_s = 1500.0;
    assert!(ex.params_changed());
    ex.apply(Action::Rebuild);
    assert!(ex.error.is_none(), "{:?}", ex.error);
    assert_eq!((ex.steps(), ex.time_us(), ex.samples.len()), (0, 0.0, 1), "a rebuild starts at t = 0");
    assert_eq!(ex.scene.projectile.speed_m_s, 1500.0);
    assert!(!ex.params_changed());
    let ratio = ex.b() / b0;
    assert!((ratio - (1500.0f64 / 1046.0).powi(2)).abs() < 1e-9, "B scales with v^2: {ratio}");
    // The new speed is in the particles: the ball moves at 1500 m/s.
    let vel = ex.simulation().expect("a live run").read_velocities().expect("velocities");
    let vmax = vel.iter().map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt() as f64).fold(0.0, f64::max);
    let vmax_m_s = ex.setup.units.speed_m_s(vmax);
    assert!((vmax_m_s / 1500.0 - 1.0).abs() < 1e-3, "fastest particle {vmax_m_s} m/s");

    // A value out of range is refused with its key; the run goes on as it was.
    ex.tick(0.0);
    let steps = ex.steps();
    ex.params.speed_m_s = 0.0;
    ex.apply(Action::Rebuild);
    let err = ex.error.clone().expect("speed 0 is refused");
    assert!(err.contains("projectile.speed_m_s"), "{err}");
    assert_eq!((ex.steps(), ex.scene.projectile.speed_m_s), (steps, 1500.0));

    // Reset restarts the same scene.
    ex.params.speed_m_s = 1500.0;
    ex.apply(Action::Reset);
    assert!(ex.error.is_none(), "{:?}", ex.error);
    assert_eq!((ex.steps(), ex.scene.projectile.speed_m_s), (0, 1500.0));
    // A steel ball into an aluminium plate (two metals), and the energy effect adds energy
    // samples (its two-metal stage).
    ex.params.metal = "steel".into();
    ex.params.target_metal = "aluminium".into();
    ex.params.energy = true;
    ex.apply(Action::Rebuild);
    assert!(ex.error.is_none(), "{:?}", ex.error);
    assert_eq!((ex.scene.projectile.metal.name.as_str(), ex.scene.target.metal.name.as_str()), ("steel", "aluminium"));
    assert!(ex.setup.system.ball_material.is_some());
    assert!(ex.latest().kinetic_j.is_some_and(|k| k > 0.0) && ex.latest().potential_j.is_some());
}

#[test]
fn auto_steps_stay_in_bounds_and_the_stop_rule_pauses() {
    let _g = gpu_lock();
    let mut ex = explorer(&["run.max_steps=60"], out_dir("view-auto"));
    assert_eq!(ex.steps_mode, StepsMode::Auto);
    ex.tick(0.0);
    let auto = ex.stats.auto_steps;
    assert!((1..=MAX_STEPS_PER_FRAME).contains(&auto), "{auto}");
    // A renderer slower than the frame budget leaves the simulation as much time as it takes.
    ex.tick(0.2);
    assert!(ex.stats.auto_steps >= 1);
    ex.steps_mode = StepsMode::Fixed(1000);
    while ex.playing {
        ex.tick(0.0);
    }
    // The step limit is checked at samples (every 25 steps), as in `crater run`.
    assert_eq!(ex.stopped.map(|s| s.0), Some(StopReason::MaxSteps));
    assert_eq!(ex.steps(), 75);
    assert!(ex.status.as_deref().is_some_and(|s| s.contains("max_steps")), "{:?}", ex.status);
    // Play goes on past it.
    ex.apply(Action::Play);
    ex.tick(0.0);
    assert_eq!(ex.steps(), 1075);
}

#[test]
fn saving_the_view_and_recording_write_pngs() {
    let _g = gpu_lock();
    let out = out_dir("view-capture");
    let mut ex = explorer(&[], out.clone());
    ex.draw([160, 100]).expect("draw");
    ex.apply(Action::SaveView);
    assert!(ex.error.is_none(), "{:?}", ex.error);
    let (rgba, size) = decode_png(&out.join("view_0001.png")).expect("the still is a PNG");
    assert_eq!(size, [160, 100]);
    assert!(rgba.chunks(4).any(|p| p[2] as i32 > p[0] as i32 + 30), "the plate (blue) is in the still");

    ex.record_every_us = 0.5;
    ex.apply(Action::ToggleRecord);
    assert!(ex.is_recording());
    let dir = ex.recording_dir().expect("recording").to_path_buf();
    ex.steps_mode = StepsMode::Fixed(100);
    ex.tick(0.0);
    let t = ex.time_us();
    ex.apply(Action::ToggleRecord);
    assert!(!ex.is_recording() && ex.error.is_none(), "{:?}", ex.error);
    let frames = std::fs::read_dir(&dir)
        .expect("recording folder")
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("frame_"))
        .count();
    // One frame at the start, then one at the first step past each 0.5 µs of simulated time.
    let want = (t / 0.5).floor() as usize + 1;
    assert!(frames >= 2 && frames.abs_diff(want) <= 1, "{frames} frames over {t:.3} µs (want about {want})");
    assert!(dir.join("crater.apng").is_file());
    assert!(!std::fs::read_dir(&dir).unwrap().any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp")));
}

fn crater_view(args: &[&str], display: Option<&str>) -> std::process::Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_crater"));
    cmd.arg("view").args(args).env_remove("WAYLAND_DISPLAY").env_remove("DISPLAY");
    if let Some(d) = display {
        cmd.env("DISPLAY", d);
    }
    cmd.output().expect("crater runs")
}

#[test]
fn the_window_shows_the_panel_and_the_particles() {
    let _g = gpu_lock();
    let x = Xvfb::start();
    let shot = out_dir("view-window").join("window.png");
    let out = crater_view(
        &[SCENE, "--set", SMALL, "--size", "900x560", "--frames", "30", "--screenshot", shot.to_str().unwrap()],
        Some(&x.display),
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "crater view failed ({:?}):\n{err}", out.status);
    let (rgba, size) = decode_png(&shot).expect("the screenshot is a PNG");
    assert_eq!(size, [900, 560], "the window's image, panel included");
    let px = |x: u32, y: u32| {
        let i = 4 * (y * size[0] + x) as usize;
        [rgba[i] as i32, rgba[i + 1] as i32, rgba[i + 2] as i32]
    };
    let count = |xs: std::ops::Range<u32>, f: &dyn Fn([i32; 3]) -> bool| {
        let mut n = 0usize;
        for y in 0..size[1] {
            for x in xs.clone() {
                n += f(px(x, y)) as usize;
            }
        }
        n as f64 / (xs.len() as f64 * size[1] as f64)
    };
    let grey = |p: [i32; 3]| (p[0] - p[1]).abs() < 12 && (p[1] - p[2]).abs() < 12;
    let text = |p: [i32; 3]| grey(p) && p[0] > 140;
    // egui's dark panel is grey 27; the view's background is (53, 56, 63).
    let panel_bg = |p: [i32; 3]| grey(p) && (20..=34).contains(&p[0]);
    let view_bg = |p: [i32; 3]| (p[0] - 53).abs() <= 6 && (p[1] - 56).abs() <= 6 && (p[2] - 63).abs() <= 6;
    let plate = |p: [i32; 3]| p[2] > p[0] + 25 && p[2] > 70;
    let ball = |p: [i32; 3]| p[0] > 150 && p[0] > p[1] + 30 && p[1] > p[2] + 30;
    // The panel: 340 px of egui's grey with light text, and no particles drawn over it.
    let panel = 0..330;
    let (bg, txt, on_panel) = (count(panel.clone(), &panel_bg), count(panel.clone(), &text), count(panel, &plate));
    // The view: the blue plate and the orange ball.
    let view = 350..size[0];
    let (pl, bl, vbg) = (count(view.clone(), &plate), count(view.clone(), &ball), count(view, &view_bg));
    let report = format!(
        "panel: background {bg:.3}, text {txt:.4}, blue {on_panel:.4}; view: plate {pl:.3}, ball {bl:.4}, background {vbg:.3}"
    );
    eprintln!("{report}\n{err}");
    assert!(bg > 0.5 && txt > 0.003 && on_panel < 0.01, "no panel: {report}");
    assert!(pl > 0.05 && bl > 0.0005 && vbg > 0.1, "no particles in the view: {report}");

    // With a display but no adapter that can draw to it: the CLI's no-adapter error.
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_crater"));
    cmd.args(["view", SCENE, "--set", SMALL, "--frames", "1"])
        .env("DISPLAY", &x.display)
        .env("WGPU_ADAPTER_NAME", "no-such-adapter");
    let out = cmd.env_remove("WAYLAND_DISPLAY").output().expect("crater runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no usable GPU adapter found that can draw to the window with WGPU_ADAPTER_NAME=no-such-adapter"),
        "{err}"
    );
    assert!(err.contains("apt-get install mesa-vulkan-drivers"), "{err}");
}

#[test]
fn without_a_display_the_error_points_to_crater_render() {
    let out = crater_view(&[SCENE, "--set", SMALL, "--frames", "1"], None);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot open a window") && err.contains("crater render"), "{err}");
    // A scene error still comes first, with exit code 2.
    let out = crater_view(&[SCENE, "--set", "projectile.speed_m_s=0"], None);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}

/// Frame pacing: a drawing of the particle view is made when the view has changed, at once
/// if drawings are cheap, else no sooner than VIEW_INTERVAL_S after the last one (the frames
/// between show that one); the simulation's budget leaves out a drawing only when one is due.
#[test]
fn the_particle_view_is_redrawn_only_when_due() {
    use crater::app::state::{CHEAP_DRAW_SHARE, PANEL_FRAME_S, VIEW_INTERVAL_S};
    let _g = gpu_lock();
    let mut ex = explorer(&[], out_dir("view-pacing"));
    let size = [160, 120];
    assert!(ex.draw_due(size), "never drawn");
    ex.draw(size).unwrap();
    assert!(!ex.draw_due(size), "nothing changed since the drawing");
    assert!(ex.draw_due([200, 120]), "another size");
    ex.steps_mode = StepsMode::Fixed(2);
    ex.tick(0.0);
    // This adapter's drawing cost decides which rule applies.
    let cheap = ex.stats.draw_s <= CHEAP_DRAW_SHARE * PANEL_FRAME_S;
    let since = ex.stats.draw_s; // at least the drawing itself has passed since its start
    eprintln!("one drawing {:.1} ms (cheap: {cheap})", ex.stats.draw_s * 1e3);
    if cheap {
        assert!(ex.draw_due(size), "a cheap drawing is made whenever the view changed");
    } else if since < VIEW_INTERVAL_S {
        assert!(!ex.draw_due(size) || ex.stats.draw_s >= VIEW_INTERVAL_S);
        std::thread::sleep(std::time::Duration::from_secs_f64(VIEW_INTERVAL_S));
        assert!(ex.draw_due(size), "due again after the interval");
    }
    let due = ex.draw_due(size);
    let budget = ex.frame_budget(Some(size), 0.01);
    let expect = PANEL_FRAME_S - 0.01 - if due { ex.stats.draw_s } else { 0.0 };
    assert!((budget - expect).abs() < 1e-12, "budget {budget} vs {expect}");
    assert!(ex.last_drawing(size).is_some(), "the last drawing stays available");
    assert!(ex.error.is_none(), "{:?}", ex.error);
}
