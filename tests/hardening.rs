//! Hostile inputs and shared folders, through the binary:
//! - /dev/zero, a FIFO nobody writes to, /dev/urandom and a 100 MB file given to `run` and
//!   `analyze` exit 2 within 5 s and 200 MB of resident memory (measured with wait4);
//! - every command's bad input exits 2 (the table in docs/outputs.md, "Exit codes");
//! - two runs into one folder at once: the second is refused, naming the first, in both
//!   orders; a rerun without an effect leaves no CSV of the old run's effect;
//! - SIGINT ends a run with 130, removing the folders it created and keeping what was there;
//! - a full filesystem (a small tmpfs mounted here, as root) refuses dumps that cannot fit
//!   before the run, and a run that meets ENOSPC leaves no folder it created.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("crater-hardening-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn crater(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_crater"));
    c.args(args).current_dir(root());
    c
}

use common::TINY;

/// Runs `cmd` to its end (killed after `limit`): exit code, stderr, wall time and peak
/// resident memory in bytes (from wait4's rusage of this child alone).
#[allow(clippy::zombie_processes)] // reaped by wait4 below, which std's Child does not see
fn measured(mut cmd: Command, limit: Duration) -> (Option<i32>, String, Duration, u64) {
    let err = std::env::temp_dir().join(format!(
        "crater-hardening-{}-stderr-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let child = cmd.stdout(Stdio::null()).stderr(std::fs::File::create(&err).unwrap()).spawn().unwrap();
    let pid = child.id() as libc::pid_t;
    let t = Instant::now();
    let mut status = 0;
    // SAFETY: a zeroed rusage is valid; wait4 fills it for this child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    loop {
        // SAFETY: waits (without blocking) for the child this function spawned.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break;
        }
        if t.elapsed() > limit {
            // SAFETY: the child is ours and not yet reaped.
            unsafe {
                libc::kill(pid, libc::SIGKILL);
                libc::wait4(pid, &mut status, 0, &mut usage);
            }
            let text = std::fs::read_to_string(&err).unwrap_or_default();
            let _ = std::fs::remove_file(&err);
            return (None, text, t.elapsed(), usage.ru_maxrss as u64 * 1024);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    let wall = t.elapsed();
    let text = std::fs::read_to_string(&err).unwrap_or_default();
    let _ = std::fs::remove_file(&err);
    let code = if libc::WIFEXITED(status) { Some(libc::WEXITSTATUS(status)) } else { None };
    (code, text, wall, usage.ru_maxrss as u64 * 1024)
}

#[test]
fn devices_fifos_and_huge_files_are_refused_fast_and_small() {
    let dir = scratch("inputs");
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let big = dir.join("big.lammpstrj");
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&big).unwrap();
        let block = vec![b'7'; 1 << 20];
        for _ in 0..100 {
            f.write_all(&block).unwrap();
        }
    }
    let out = dir.join("out");
    let scene = root().join("scenes/quick.toml");
    let (fifo, big, out, scene) =
        (fifo.to_str().unwrap(), big.to_str().unwrap(), out.to_str().unwrap(), scene.to_str().unwrap());
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["run", "/dev/zero", "--dry-run"], "character device"),
        (vec!["run", "/dev/urandom"], "character device"),
        (vec!["run", fifo, "--dry-run"], "FIFO"),
        (vec!["run", big, "--dry-run"], "104857600 bytes"),
        (vec!["analyze", "/dev/zero", "--scene", scene, "--out", out], "character device"),
        (vec!["analyze", "/dev/urandom", "--scene", scene, "--out", out], "character device"),
        (vec!["analyze", fifo, "--scene", scene, "--out", out], "FIFO"),
        (vec!["analyze", big, "--scene", scene, "--out", out], "a line longer than"),
        (vec!["analyze", env!("CARGO_BIN_EXE_crater"), "--scene", scene, "--out", out], "not a LAMMPS text dump"),
    ];
    for (args, want) in cases {
        let (code, err, wall, rss) = measured(crater(&args), Duration::from_secs(20));
        eprintln!(
            "{args:?}: exit {code:?} in {:.3} s, {:.1} MB resident: {}",
            wall.as_secs_f64(),
            rss as f64 / 1e6,
            err.trim()
        );
        assert_eq!(code, Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(wall < Duration::from_secs(5), "{args:?} took {wall:?}");
        assert!(rss < 200_000_000, "{args:?} held {rss} bytes");
        assert!(!Path::new(out).exists(), "{args:?} left its output folder");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn every_command_s_bad_input_exits_2() {
    let dir = scratch("codes");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let cases: &[&[&str]] = &[
        &["run", "scenes/no-such-scene.toml"],
        &["run", "scenes/quick.toml", "--set", "projectile.speed_m_s=-1", "--dry-run"],
        &["run", "scenes/quick.toml", "--dump-every-us", "0", "--out", out],
        &["run", "--resume", out],
        &["render", "/dev/zero"],
        &["view", "scenes/no-such-scene.toml"],
        &["bench", "--sizes", "abc"],
        &["study", "scenes/quick.toml", "--preset", "nope", "--out", out],
        &["calibrate", "scenes/quick.toml", "--at-b", "1e9", "--out", out],
        &["calibrate", "scenes/quick.toml", "--at-b", "0", "--out", out],
        &["sweep", "scenes/quick.toml", "--speeds", "500:600:0", "--out", out],
        &["sweep", "scenes/quick.toml", "--calibration", "/dev/zero", "--out", out],
        &["ladder", "scenes/quick.toml", "--rung", "3x", "--out", out],
        &["export", "lammps", "/dev/zero", out],
        &["analyze", "Cargo.toml", "--scene", "scenes/quick.toml", "--out", out],
        &["analyze", "Cargo.toml", "--scene", "scenes/quick.toml", "--replica", "1", "--out", out],
        &["absorber", "--no-such-option"],
    ];
    for args in cases {
        let o = crater(args).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let last = err.lines().rfind(|l| l.starts_with("error")).unwrap_or("");
        eprintln!("{args:?}: exit {:?}: {last}", o.status.code());
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(!last.is_empty(), "{args:?} exits without an error line: {err}");
        assert!(!err.contains(".cargo/registry"), "{args:?}: {err}");
        assert!(!Path::new(out).exists(), "{args:?} left its output folder");
    }
}

fn run_cmd(out: &Path, extra: &[&str]) -> Command {
    let mut args = vec!["run", "scenes/quick.toml", "-q", "--out", out.to_str().unwrap()];
    args.extend_from_slice(TINY);
    args.extend_from_slice(extra);
    crater(&args)
}

/// Starts `first`, waits for its lock file, then runs `second` into the same folder.
fn race(out: &Path, first: &[&str], second: &[&str]) -> (bool, std::process::Output) {
    let mut a = run_cmd(out, first).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let t = Instant::now();
    while !out.join(".crater.lock").exists() {
        assert!(t.elapsed() < Duration::from_secs(60), "no lock file within a minute");
        std::thread::sleep(Duration::from_millis(2));
    }
    let b = run_cmd(out, second).output().unwrap();
    let ok = a.wait().unwrap().success();
    (ok, b)
}

#[test]
fn one_run_at_a_time_per_folder_and_no_stale_file_survives() {
    let energy: &[&str] = &["--set", "effects=[\"energy\"]"];
    let fast: &[&str] = &["--set", "projectile.speed_m_s=1500"];
    for (name, first, second) in [("energy-first", energy, fast), ("fast-first", fast, energy)] {
        let out = scratch(name);
        let (ok, b) = race(&out, first, second);
        let err = String::from_utf8_lossy(&b.stderr);
        eprintln!("{name}: second run exit {:?}: {}", b.status.code(), err.lines().last().unwrap_or(""));
        assert!(ok, "the first run failed");
        assert_eq!(b.status.code(), Some(2), "{err}");
        assert!(err.contains("in use by another crater process") && err.contains("pid "), "{err}");
        let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
        let speed: serde_json::Value = serde_json::from_str(&summary).unwrap();
        assert_eq!(speed["speed_m_s"].as_f64().unwrap() == 1500.0, first == fast, "the summary is the first run's");
        assert_eq!(out.join("energy.csv").exists(), first == energy);
        assert!(!out.join(".crater.lock").exists(), "the lock file outlived its run");
        // The other run, afterwards: its own outputs, none of the first's.
        let o = run_cmd(&out, second).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(out.join("energy.csv").exists(), second == energy, "a stale effect CSV survived");
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
        let effects = summary["effects"].to_string();
        assert_eq!(effects.contains("energy"), second == energy, "{effects}");
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// Sends SIGINT once the run's folder holds its lock file, and returns the exit code.
fn interrupt(mut cmd: Command, out: &Path) -> Option<i32> {
    let mut child = cmd.stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let t = Instant::now();
    while !out.join(".crater.lock").exists() {
        assert!(t.elapsed() < Duration::from_secs(60), "no lock file within a minute");
        std::thread::sleep(Duration::from_millis(2));
    }
    std::thread::sleep(Duration::from_millis(500));
    assert!(child.try_wait().unwrap().is_none(), "the run ended before it could be interrupted");
    // SAFETY: the child is ours and running.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let t = Instant::now();
    let status = child.wait().unwrap();
    eprintln!("SIGINT: exit {:?} after {:.2} s", status.code(), t.elapsed().as_secs_f64());
    status.code()
}

#[test]
fn sigint_removes_the_folders_the_run_created_and_keeps_what_was_there() {
    let long: &[&str] = &["--set", "run.end_us=2000"];
    let base = scratch("sigint");
    let fresh = base.join("new/deeper");
    assert_eq!(interrupt(run_cmd(&fresh, long), &fresh), Some(130));
    assert!(!base.exists(), "the interrupted run left {}", base.display());
    // A folder that held a finished run keeps it whole.
    let kept = scratch("sigint-kept");
    assert!(run_cmd(&kept, &[]).output().unwrap().status.success());
    let before: Vec<(PathBuf, Vec<u8>)> = std::fs::read_dir(&kept)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file())
        .map(|p| (p.clone(), std::fs::read(&p).unwrap()))
        .collect();
    assert_eq!(interrupt(run_cmd(&kept, &["--set", "run.end_us=2000", "--dump-every-us", "1000"]), &kept), Some(130));
    for (p, bytes) in &before {
        assert_eq!(&std::fs::read(p).unwrap(), bytes, "{} changed", p.display());
    }
    assert!(!kept.join(".crater.lock").exists());
    let _ = std::fs::remove_dir_all(&kept);
}

/// Mounts a tmpfs at `dir` with these options; false (with a message) where this process may
/// not mount, as in an unprivileged container.
fn mount_tmpfs(dir: &Path, options: &str) -> bool {
    std::fs::create_dir_all(dir).unwrap();
    let st = Command::new("mount").args(["-t", "tmpfs", "-o", options, "tmpfs", dir.to_str().unwrap()]).status();
    if st.is_ok_and(|s| s.success()) {
        return true;
    }
    eprintln!("NOT CHECKED: cannot mount a tmpfs here (needs root with CAP_SYS_ADMIN)");
    false
}

fn umount(dir: &Path) {
    let _ = Command::new("umount").arg(dir).status();
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn a_full_filesystem_refuses_dumps_up_front_and_enospc_leaves_no_folder() {
    // 3 MiB: the dumps of the tiny run (about 0.7 MB a frame) cannot fit.
    let small = scratch("tmpfs-small");
    if mount_tmpfs(&small, "size=3m") {
        let out = small.join("run");
        let o = run_cmd(&out, &["--dump-every-us", "1"]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        eprintln!("3 MiB tmpfs: exit {:?}: {}", o.status.code(), err.lines().last().unwrap_or(""));
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("cannot fit") && err.contains("frames"), "{err}");
        assert!(!out.exists());
        umount(&small);
    }
    // Room enough, but 4 inodes: the folder, its lock and dumps/ take three, and the first
    // frame meets ENOSPC.
    let few = scratch("tmpfs-inodes");
    if mount_tmpfs(&few, "size=64m,nr_inodes=4") {
        let out = few.join("run");
        let o = run_cmd(&out, &["--dump-every-us", "5"]).output().unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        eprintln!("4-inode tmpfs: exit {:?}: {}", o.status.code(), err.lines().last().unwrap_or(""));
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(err.contains("No space left"), "{err}");
        assert!(!out.exists(), "the failed run left {}", out.display());
        umount(&few);
    }
}
