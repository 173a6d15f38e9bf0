//! Replays of recorded runs (`crater view DIR`, `crater render --replay DIR`): a short run is
//! recorded with `crater run --dump-every-us`; the explorer opened on it under a virtual X
//! server (Xvfb, started here) at the first, the middle and the last frame must show three
//! different pictures; a recorded frame drawn by `render --replay` must match the live render
//! of the same step within the golden images' bounds (tests/render_golden.rs), and so must
//! the same run recorded in mm, in extended XYZ, or as one LAMMPS-style file that loses atoms;
//! and bad input (no frames, frames of differing particle counts, a truncated last frame)
//! gets its message.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::{gpu_lock, Xvfb};
use crater::render::output::decode_png;

const SCENE: &str = "scenes/quick.toml";
/// A coarse ball (about 40 particles) and 40 µs keep the runs short: contact, then the
/// ball well into the plate.
const SETS: [&str; 4] = ["--set", "projectile.particles=40", "--set", "run.end_us=40"];

fn out_dir(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/output").join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn crater(args: &[&str], display: Option<&str>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_crater"));
    cmd.args(args).env_remove("WAYLAND_DISPLAY").env_remove("DISPLAY");
    if let Some(d) = display {
        cmd.env("DISPLAY", d);
    }
    cmd.output().expect("crater runs")
}

fn ok(out: &Output, what: &str) -> String {
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "{what} failed ({:?}):\n{err}\n{}", out.status, String::from_utf8_lossy(&out.stdout));
    err
}

/// A recorded run of the small scene, frames every 5 µs (9 frames).
fn record(name: &str) -> PathBuf {
    let dir = out_dir(name);
    let d = dir.to_str().unwrap();
    let mut args = vec!["run", SCENE, "--out", d, "--dump-every-us", "5", "-q"];
    args.extend(SETS);
    ok(&crater(&args, None), "crater run");
    dir
}

/// The middle of the view (right of the 340 px panel), where the ball and the crater are and
/// the overlay's text is not: RGB rows.
fn middle(rgba: &[u8], size: [u32; 2]) -> Vec<[u8; 3]> {
    let (x0, x1) = (340 + (size[0] - 340) / 4, 340 + 3 * (size[0] - 340) / 4);
    let (y0, y1) = (size[1] / 4, 3 * size[1] / 4);
    let mut out = Vec::new();
    for y in y0..y1 {
        for x in x0..x1 {
            let i = 4 * (y * size[0] + x) as usize;
            out.push([rgba[i], rgba[i + 1], rgba[i + 2]]);
        }
    }
    out
}

/// Share of pixels that differ by more than 48 in a channel.
fn differing(a: &[[u8; 3]], b: &[[u8; 3]]) -> f64 {
    let n = a.iter().zip(b).filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > 48)).count();
    n as f64 / a.len() as f64
}

#[test]
fn the_explorer_replays_a_run_and_seeks_to_the_middle_and_the_end() {
    let _g = gpu_lock();
    let run = record("replay-view");
    let x = Xvfb::start();
    let shots: Vec<(Vec<[u8; 3]>, String)> = ["0", "4", "last"]
        .iter()
        .map(|frame| {
            let shot = run.join(format!("shot-{frame}.png"));
            let view_out = run.join("view");
            let args = [
                "view",
                run.to_str().unwrap(),
                "--scene",
                SCENE,
                SETS[0],
                SETS[1],
                SETS[2],
                SETS[3],
                "--frame",
                frame,
                "--size",
                "900x560",
                "--frames",
                "3",
                "--screenshot",
                shot.to_str().unwrap(),
                "--out",
                view_out.to_str().unwrap(),
            ];
            let err = ok(&crater(&args, Some(&x.display)), "crater view (replay)");
            assert!(err.contains("replay: 9 frames"), "{err}");
            let (rgba, size) = decode_png(&shot).expect("the screenshot is a PNG");
            assert_eq!(size, [900, 560]);
            (middle(&rgba, size), err)
        })
        .collect();
    assert!(shots[2].1.contains("at frame 8 (0 to 8)"), "{}", shots[2].1);
    assert!(shots[1].1.contains("at frame 4 (0 to 8)"), "{}", shots[1].1);
    let (d_mid, d_end, d_mid_end) =
        (differing(&shots[0].0, &shots[1].0), differing(&shots[0].0, &shots[2].0), differing(&shots[1].0, &shots[2].0));
    eprintln!("middle of the view differing: first-middle {d_mid:.4}, first-end {d_end:.4}, middle-end {d_mid_end:.4}");
    // The ball moves about a diameter and a half between the frames: thousands of pixels.
    assert!(d_mid > 0.01 && d_end > 0.01 && d_mid_end > 0.002, "{d_mid} {d_end} {d_mid_end}");
}

/// The golden images' metric (tests/render_golden.rs): mean RGB difference and the share of
/// pixels beyond 48.
fn metric(a: &[u8], b: &[u8]) -> (f64, f64) {
    let mut sum = 0u64;
    let mut outliers = 0usize;
    for (p, q) in a.chunks(4).zip(b.chunks(4)) {
        let worst = (0..3).map(|c| p[c].abs_diff(q[c])).max().unwrap();
        sum += (0..3).map(|c| p[c].abs_diff(q[c]) as u64).sum::<u64>();
        outliers += (worst > 48) as usize;
    }
    let px = (a.len() / 4) as f64;
    (sum as f64 / (3.0 * px), outliers as f64 / px)
}

#[test]
fn render_replay_of_the_last_frame_matches_the_live_render() {
    let _g = gpu_lock();
    let run = record("replay-render-run");
    let live = out_dir("replay-render-live");
    let replay = out_dir("replay-render-replay");
    let mut args = vec!["render", SCENE, "--final", "--size", "160x120", "-q", "--out", live.to_str().unwrap()];
    args.extend(SETS);
    ok(&crater(&args, None), "crater render (live)");
    let mut args = vec!["render", "--replay", run.to_str().unwrap(), "--scene", SCENE, "--final", "--size", "160x120"];
    args.extend(["-q", "--out", replay.to_str().unwrap()]);
    args.extend(SETS);
    let out = crater(&args, None);
    ok(&out, "crater render --replay");
    assert!(String::from_utf8_lossy(&out.stdout).contains("depth.csv"), "the run's depth.csv gives the overlay");
    let (a, sa) = decode_png(&live.join("frame_00000.png")).unwrap();
    let (b, sb) = decode_png(&replay.join("frame_00000.png")).unwrap();
    assert_eq!((sa, sb), ([160, 120], [160, 120]));
    let (mean, share) = metric(&a, &b);
    eprintln!(
        "render --replay against the live render: mean difference {mean:.3}, {:.2}% of pixels beyond 48",
        100.0 * share
    );
    assert!(mean <= 2.0 && share <= 0.01, "mean {mean}, share {share}");
    // Another camera from the same recording, without rerunning it: a different picture. The
    // scene is the one the run's summary.json names (scenes/quick.toml), with the run's --set.
    let other = out_dir("replay-render-oblique");
    let mut args = vec!["render", "--replay", run.to_str().unwrap(), "--final", "--size", "160x120"];
    args.extend(["--camera", "oblique", "-q", "--out", other.to_str().unwrap()]);
    args.extend(SETS);
    ok(&crater(&args, None), "crater render --replay --camera oblique");
    let (c, _) = decode_png(&other.join("frame_00000.png")).unwrap();
    assert!(metric(&a, &c).0 > 5.0, "the oblique camera shows another picture");
}

fn replay_error(dir: &Path) -> (Option<i32>, String) {
    let mut args = vec!["render", "--replay", dir.to_str().unwrap(), "--scene", SCENE, "--final", "--size", "64x48"];
    let out_path = dir.join("out");
    args.extend(["-q", "--out", out_path.to_str().unwrap()]);
    args.extend(SETS);
    let out = crater(&args, None);
    (out.status.code(), String::from_utf8_lossy(&out.stderr).to_string())
}

#[test]
fn bad_recordings_get_clear_messages() {
    let _g = gpu_lock();
    let run = record("replay-bad-source");
    let dumps = run.join("dumps");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dumps).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    // A folder without frames.
    let empty = out_dir("replay-bad-empty");
    std::fs::create_dir_all(&empty).unwrap();
    std::fs::write(empty.join("notes.txt"), "no frames here\n").unwrap();
    let (code, err) = replay_error(&empty);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("a folder without recorded frames") && err.contains("replay-bad-empty"), "{err}");
    // Frames of differing particle counts: a frame with one atom line fewer.
    let mixed = out_dir("replay-bad-counts");
    std::fs::create_dir_all(&mixed).unwrap();
    for f in &files[..3] {
        std::fs::copy(f, mixed.join(f.file_name().unwrap())).unwrap();
    }
    let text = std::fs::read_to_string(&files[1]).unwrap();
    let n: usize = text.lines().skip_while(|l| *l != "ITEM: NUMBER OF ATOMS").nth(1).unwrap().parse().unwrap();
    let fewer = text.replacen(&format!("NUMBER OF ATOMS\n{n}\n"), &format!("NUMBER OF ATOMS\n{}\n", n - 1), 1);
    let fewer: String = fewer.lines().take(fewer.lines().count() - 1).map(|l| format!("{l}\n")).collect();
    std::fs::write(mixed.join(files[1].file_name().unwrap()), fewer).unwrap();
    let (code, err) = replay_error(&mixed);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&format!("has {} atoms and the first frame {n}", n - 1)) && err.contains("dump_00001"),
        "{err}"
    );
    // A truncated last frame: skipped with a warning; the others are drawn.
    let cut = out_dir("replay-bad-truncated");
    std::fs::create_dir_all(&cut).unwrap();
    for f in &files {
        std::fs::copy(f, cut.join(f.file_name().unwrap())).unwrap();
    }
    let last = cut.join(files.last().unwrap().file_name().unwrap());
    let text = std::fs::read_to_string(&last).unwrap();
    std::fs::write(&last, &text[..text.len() / 2]).unwrap();
    let (code, err) = replay_error(&cut);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.contains("the last frame")
            && err.contains("skipped")
            && err.contains(&format!("{} frames", files.len() - 1)),
        "{err}"
    );
}

#[test]
fn recordings_in_mm_and_in_extended_xyz_replay_as_the_reduced_lammps_one() {
    let _g = gpu_lock();
    let last_frame = |format: &str, units: &str| -> Vec<u8> {
        let name = format!("replay-format-{format}-{units}");
        let run = out_dir(&name);
        let mut args = vec!["run", SCENE, "--out", run.to_str().unwrap(), "--dump-every-us", "10", "-q"];
        args.extend(["--dump-format", format, "--dump-units", units]);
        args.extend(SETS);
        ok(&crater(&args, None), "crater run");
        let out = run.join("replay");
        let mut args = vec!["render", "--replay", run.to_str().unwrap(), "--scene", SCENE, "--final"];
        args.extend(["--size", "160x120", "--color", "speed", "-q", "--out", out.to_str().unwrap()]);
        args.extend(SETS);
        ok(&crater(&args, None), "crater render --replay");
        decode_png(&out.join("frame_00000.png")).unwrap().0
    };
    let reference = last_frame("lammps", "a");
    for (format, units) in [("lammps", "mm"), ("xyz", "a"), ("xyz", "mm")] {
        let (mean, share) = metric(&reference, &last_frame(format, units));
        eprintln!(
            "{format} in {units} against lammps in a: mean difference {mean:.4}, {:.3}% beyond 48",
            100.0 * share
        );
        assert!(mean <= 2.0 && share <= 0.01, "{format} {units}: mean {mean}, share {share}");
    }
}

#[test]
fn a_lammps_dump_of_many_frames_that_loses_atoms_replays() {
    let _g = gpu_lock();
    let run = record("replay-lammps-style");
    let mut files: Vec<PathBuf> = std::fs::read_dir(run.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    // LAMMPS's own layout: one file of every frame, no `ITEM: UNITS`; the last frame lacks its
    // last three atoms (deleted at a fixed boundary).
    let mut text = String::new();
    for (k, f) in files.iter().enumerate() {
        let t = std::fs::read_to_string(f).unwrap().replacen("ITEM: UNITS\nlj\n", "", 1);
        if k + 1 < files.len() {
            text += &t;
            continue;
        }
        let n: usize = t.lines().skip_while(|l| *l != "ITEM: NUMBER OF ATOMS").nth(1).unwrap().parse().unwrap();
        let t = t.replacen(&format!("NUMBER OF ATOMS\n{n}\n"), &format!("NUMBER OF ATOMS\n{}\n", n - 3), 1);
        let keep = t.lines().count() - 3;
        text += &t.lines().take(keep).map(|l| format!("{l}\n")).collect::<String>();
    }
    let dir = out_dir("replay-lammps-style-deck");
    std::fs::create_dir_all(&dir).unwrap();
    let dump = dir.join("dump.lammpstrj");
    std::fs::write(&dump, text).unwrap();
    let draw = |input: &Path, name: &str| -> (Vec<u8>, String) {
        let out = out_dir(name);
        let mut args = vec!["render", "--replay", input.to_str().unwrap(), "--scene", SCENE, "--size", "160x120"];
        args.extend(["-q", "--out", out.to_str().unwrap()]);
        args.extend(SETS);
        let err = ok(&crater(&args, None), "crater render --replay");
        let frames = std::fs::read_dir(&out)
            .unwrap()
            .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "png"))
            .count();
        assert_eq!(frames, files.len(), "{err}");
        (decode_png(&out.join(format!("frame_{:05}.png", files.len() - 1))).unwrap().0, err)
    };
    let (ours, _) = draw(&run.join("dumps"), "replay-lammps-style-ours");
    let (theirs, err) = draw(&dump, "replay-lammps-style-theirs");
    assert!(err.contains("up to 3 atoms") && err.contains("lost"), "{err}");
    let (mean, share) = metric(&ours, &theirs);
    eprintln!(
        "one-file LAMMPS dump, 3 atoms lost, against crater's dumps: mean {mean:.4}, {:.3}% beyond 48",
        100.0 * share
    );
    assert!(mean <= 2.0 && share <= 0.01, "mean {mean}, share {share}");
}

#[test]
fn the_explorer_plays_every_recorded_frame_in_the_background_and_records_them() {
    use crater::app::{Action, Explorer};
    use std::sync::Arc;
    let _g = gpu_lock();
    let run = record("replay-explorer");
    let set: Vec<String> = SETS.iter().skip(1).step_by(2).map(|s| s.to_string()).collect();
    let spec = crater::replay::OpenSpec {
        path: run.clone(),
        scene: Some(SCENE.into()),
        set,
        ball_type: crater::interop::lammps::TYPE_BALL,
        dt_tau: None,
    };
    let rec = Arc::new(crater::replay::open(&spec).expect("the recording opens"));
    let frames = rec.frames.len();
    let mut ex = Explorer::replay(common::gpu(), rec, run.join("view")).expect("the explorer opens on it");
    assert!(!ex.playing, "a replay opens paused");
    assert_eq!(ex.player().unwrap().shown(), Some(0), "on the first frame");
    assert!(ex.depth_source.as_deref().is_some_and(|s| s.ends_with("depth.csv")), "{:?}", ex.depth_source);
    assert!(ex.marks.iter().any(|m| m.name == "contact"), "{:?}", ex.marks);
    let size = [160, 100];
    ex.draw(size).unwrap();
    ex.apply(Action::ToggleRecord);
    ex.player_mut().unwrap().rate = 60.0;
    ex.apply(Action::Play);
    // The reader is not waited for: frames arrive from its thread while the loop goes on.
    let t0 = std::time::Instant::now();
    while ex.playing && t0.elapsed().as_secs() < 120 {
        ex.tick(0.0);
        ex.draw(size).unwrap();
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(ex.error.is_none(), "{:?}", ex.error);
    let p = ex.player().unwrap();
    assert_eq!(p.shown(), Some(frames - 1), "played to the end, then paused");
    assert_eq!(p.uploads as usize, frames, "every frame was shown once");
    let t_end = ex.time_us();
    assert!((ex.latest().time_us - t_end).abs() < 5.0 && ex.latest().h_over_d > 0.0, "{:?}", ex.latest());
    let dir = ex.recording_dir().unwrap().to_path_buf();
    ex.apply(Action::ToggleRecord);
    let pngs = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "png"))
        .count();
    assert_eq!(pngs, frames, "the recording took each frame shown");
    // A step back, and the scene's values are refused with the reason.
    ex.apply(Action::StepBack);
    while ex.player().unwrap().shown() != Some(frames - 2) && t0.elapsed().as_secs() < 150 {
        ex.tick(0.0);
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!(ex.player().unwrap().shown(), Some(frames - 2));
    assert!(ex.time_us() < t_end);
    ex.apply(Action::Rebuild);
    assert!(ex.error.as_deref().is_some_and(|e| e.contains("scene is fixed")), "{:?}", ex.error);
}
