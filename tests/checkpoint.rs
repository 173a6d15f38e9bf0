//! Checkpoint and resume: `crater run --checkpoint-every-us T` killed (SIGKILL) after a
//! checkpoint, then `crater run --resume DIR`, gives outputs bitwise equal to an uninterrupted
//! run on the same adapter: every CSV byte for byte, and summary.json but for its wall times.
//! The scene carries every effect with host-side state (phases, energy, damage, ejecta,
//! temperature, the absorbing layer) and the adaptive step's clock.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("crater-checkpoint-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

const SET: &[&str] = &[
    "--set",
    "projectile.particles=60",
    "--set",
    "run.stop=end_time",
    "--set",
    "run.end_us=60",
    "--set",
    "measure.sample_every=10",
    "--set",
    "effects=[\"absorbing_boundary\",\"temperature\",\"phases\",\"energy\",\"damage\",\"ejecta\"]",
];

fn crater(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_crater"));
    c.args(args).current_dir(root());
    c
}

/// Starts `cmd` and kills it (SIGKILL) a little after its first checkpoint `ck` appears
/// (about 4 come before the end).
fn kill_after_first_checkpoint(mut cmd: Command, ck: &Path) {
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let t = Instant::now();
    while !ck.exists() {
        assert!(child.try_wait().unwrap().is_none(), "the command ended before its first checkpoint");
        assert!(t.elapsed() < Duration::from_secs(120), "no checkpoint within 2 minutes");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(300));
    let killed = child.try_wait().unwrap().is_none();
    let _ = child.kill();
    let _ = child.wait();
    assert!(killed, "the command finished before it could be killed: make it longer");
}

fn summary_without_wall_times(dir: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for k in ["wall_s", "particle_steps_per_s", "replica_wall_s"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

#[test]
fn a_run_killed_after_a_checkpoint_resumes_to_the_uninterrupted_outputs() {
    let (reference, resumed) = (scratch("reference"), scratch("resumed"));
    let mut args = vec!["run", "scenes/quick.toml", "-q", "--out", reference.to_str().unwrap()];
    args.extend_from_slice(SET);
    assert!(crater(&args).stdout(Stdio::null()).stderr(Stdio::null()).status().unwrap().success());

    let mut args =
        vec!["run", "scenes/quick.toml", "-q", "--checkpoint-every-us", "5", "--out", resumed.to_str().unwrap()];
    args.extend_from_slice(SET);
    let ck = resumed.join("checkpoint.bin");
    kill_after_first_checkpoint(crater(&args), &ck);
    assert!(!resumed.join("summary.json").exists(), "the killed run wrote its outputs");

    let out = crater(&["run", "--resume", resumed.to_str().unwrap(), "-q"]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    eprintln!("{}", err.lines().find(|l| l.starts_with("resuming")).unwrap_or("?"));
    assert!(!ck.exists(), "the checkpoint of a finished run is removed");

    let mut csvs = 0;
    for e in std::fs::read_dir(&reference).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "csv") {
            let name = p.file_name().unwrap();
            let (a, b) = (std::fs::read(&p).unwrap(), std::fs::read(resumed.join(name)).unwrap());
            assert!(a == b, "{name:?} differs after the resume");
            csvs += 1;
        }
    }
    assert!(csvs >= 5, "only {csvs} CSV files compared");
    assert_eq!(summary_without_wall_times(&resumed), summary_without_wall_times(&reference));
    let _ = std::fs::remove_dir_all(&reference);
    let _ = std::fs::remove_dir_all(&resumed);
}

#[test]
fn a_damaged_checkpoint_is_refused_with_its_path() {
    let dir = scratch("damaged");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("checkpoint.bin"), b"CRATER-CHECKPOINT 4\n00000000000000ff\n{").unwrap();
    let out = crater(&["run", "--resume", dir.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("checkpoint.bin: not a usable crater checkpoint (no header)"), "{err}");
    // A checkpoint of an earlier format (another buffer layout) is refused, not misread.
    std::fs::write(dir.join("checkpoint.bin"), b"CRATER-CHECKPOINT 2\n00000000000000ff\n{}").unwrap();
    let out = crater(&["run", "--resume", dir.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("checkpoint.bin: a checkpoint of format 2, written by another version of crater"), "{err}");
    assert!(err.contains("this version reads format 4"), "{err}");
    let out = crater(&[
        "run",
        "scenes/quick.toml",
        "--checkpoint-every-us",
        "5",
        "--set",
        "run.replicas=2",
        "--out",
        dir.to_str().unwrap(),
    ])
    .output()
    .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("checkpoints a single run"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// One flipped byte in the header, one in the state, and the edit of the speed in the
/// header's scene text: each refused with exit 2, naming the part that failed; the intact
/// checkpoint still resumes.
#[test]
fn an_edited_or_flipped_checkpoint_is_refused_naming_the_part() {
    let dir = scratch("flipped");
    let mut args = vec!["run", "scenes/quick.toml", "-q", "--checkpoint-every-us", "5", "--out", dir.to_str().unwrap()];
    args.extend_from_slice(SET);
    let ck = dir.join("checkpoint.bin");
    kill_after_first_checkpoint(crater(&args), &ck);
    let good = std::fs::read(&ck).unwrap();
    let header_len = usize::from_str_radix(std::str::from_utf8(&good[20..36]).unwrap(), 16).unwrap();
    let header_at = 20 + 17 + 34;
    let text = String::from_utf8_lossy(&good[header_at..header_at + header_len]).into_owned();
    let speed = header_at + text.find("speed_m_s = 1046").expect("the scene text in the header") + "speed_m_s = ".len();
    let mut cases = Vec::new();
    let mut b = good.clone();
    b[header_at + header_len / 2] ^= 0x01;
    cases.push((b, "the header's checksum does not match"));
    let mut b = good.clone();
    b[speed..speed + 4].copy_from_slice(b"1500");
    cases.push((b, "the header's checksum does not match"));
    let mut b = good.clone();
    let mid = header_at + header_len + (good.len() - header_at - header_len) / 2;
    b[mid] ^= 0x10;
    cases.push((b, "the state's checksum does not match"));
    for (bytes, want) in cases {
        std::fs::write(&ck, &bytes).unwrap();
        let t = Instant::now();
        let out = crater(&["run", "--resume", dir.to_str().unwrap(), "-q"]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        eprintln!("{want}: exit {:?} in {:.2} s: {}", out.status.code(), t.elapsed().as_secs_f64(), err.trim());
        assert_eq!(out.status.code(), Some(2), "{err}");
        assert!(err.contains(want) && err.contains("checkpoint.bin"), "{err}");
        assert!(!dir.join("summary.json").exists());
    }
    std::fs::write(&ck, &good).unwrap();
    let out = crater(&["run", "--resume", dir.to_str().unwrap(), "-q"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_sweep_killed_inside_a_run_resumes_from_that_run_s_checkpoint() {
    let (reference, resumed) = (scratch("sweep-reference"), scratch("sweep-resumed"));
    let sweep = |out: &Path, ck: bool| {
        let mut args = vec![
            "sweep",
            "scenes/quick.toml",
            "--metals",
            "copper",
            "--speeds",
            "1046",
            "--out",
            out.to_str().unwrap(),
        ];
        if ck {
            args.extend_from_slice(&["--checkpoint-every-us", "5"]);
        }
        args.extend_from_slice(SET);
        crater(&args)
    };
    assert!(sweep(&reference, false).stdout(Stdio::null()).stderr(Stdio::null()).status().unwrap().success());
    let run = resumed.join("runs/copper-1046");
    let ck = run.join("checkpoint.bin");
    kill_after_first_checkpoint(sweep(&resumed, true), &ck);
    let out = sweep(&resumed, true).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("copper-1046 (resuming from its checkpoint)"), "{err}");
    assert!(!ck.exists(), "the finished run's checkpoint is removed");
    for f in ["depth.csv", "temperature.csv", "phases.csv"] {
        let (a, b) =
            (std::fs::read(reference.join("runs/copper-1046").join(f)).unwrap(), std::fs::read(run.join(f)).unwrap());
        assert!(a == b, "{f} differs after the resume");
    }
    let _ = std::fs::remove_dir_all(&reference);
    let _ = std::fs::remove_dir_all(&resumed);
}
