//! Kill safety: `crater run` (with replicas), `crater sweep` and `crater study` are killed with
//! SIGKILL at seeded random moments over several tries, each try in the folder the earlier
//! ones left. After every kill each output file must be complete (the old version or the new
//! one; absent is fine): JSON parses, CSV rows have the header's fields and end in a newline,
//! PNG decodes, a cached run's inputs.txt is whole. Only temporary files (`.NAME.PID.tmp`,
//! never read back) may be partial. Finally the command runs to its end in the same folder,
//! and its result equals that of an uninterrupted run in a fresh folder: what the kills left
//! behind was either reused correctly or done again.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

mod common;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crater-kill-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

use common::TINY;

fn command(args: &[&str], out: &Path) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_crater"));
    c.args(args).arg("--out").arg(out).args(TINY).current_dir(root()).stdout(Stdio::null()).stderr(Stdio::null());
    c
}

/// Runs to the end; the wall time.
fn run_to_end(args: &[&str], out: &Path) -> Duration {
    let t = Instant::now();
    let status = command(args, out).status().unwrap();
    assert!(status.success(), "{args:?} into {} failed", out.display());
    t.elapsed()
}

/// splitmix64.
struct Rng(u64);
impl Rng {
    fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else { return out };
    for e in rd {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(files(&p));
        } else {
            out.push(p);
        }
    }
    out
}

/// Fields of a CSV row (commas inside double quotes do not count).
fn csv_fields(row: &str) -> usize {
    let mut quoted = false;
    1 + row
        .chars()
        .filter(|c| {
            if *c == '"' {
                quoted = !quoted;
            }
            *c == ',' && !quoted
        })
        .count()
}

/// Every output file under `dir` is complete. Returns how many were checked.
fn check_complete(dir: &Path, when: &str) -> usize {
    let mut checked = 0;
    for f in files(dir) {
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with('.') && name.ends_with(".tmp") {
            continue; // a temporary file, renamed into place only once whole
        }
        if name == ".crater.lock" {
            continue; // the folder's lock, left by the kill; never read as an output
        }
        let bytes = std::fs::read(&f).unwrap();
        let what = format!("{when}: {}", f.display());
        let ext = if name == ".crater-outputs" { Some("txt") } else { f.extension().and_then(|e| e.to_str()) };
        match ext {
            Some("json") => {
                let v: serde_json::Value =
                    serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("{what}: not whole JSON: {e}"));
                assert!(v.is_object(), "{what}");
            }
            Some("csv") => {
                let text = String::from_utf8(bytes).unwrap();
                assert!(text.ends_with('\n'), "{what}: the last row is cut");
                let mut lines = text.lines();
                let fields = csv_fields(lines.next().unwrap_or_else(|| panic!("{what}: empty")));
                for (k, l) in lines.enumerate() {
                    assert_eq!(
                        csv_fields(l),
                        fields,
                        "{what}: row {} has {} fields, the header {fields}",
                        k + 1,
                        csv_fields(l)
                    );
                }
            }
            Some("png") => {
                let mut reader = png::Decoder::new(std::io::Cursor::new(bytes))
                    .read_info()
                    .unwrap_or_else(|e| panic!("{what}: not a whole PNG: {e}"));
                let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
                reader.next_frame(&mut buf).unwrap_or_else(|e| panic!("{what}: not a whole PNG: {e}"));
            }
            Some("txt") | Some("md") => {
                let text = String::from_utf8(bytes).unwrap_or_else(|_| panic!("{what}: not text"));
                assert!(text.ends_with('\n'), "{what}: cut short");
                if name == ".crater-outputs" {
                    assert!(text.starts_with("# written by"), "{what}");
                }
                if name == "inputs.txt" {
                    assert!(text.starts_with("# the inputs"), "{what}");
                    assert!(f.with_file_name("summary.json").is_file(), "{what}: inputs.txt without its summary.json");
                }
            }
            _ => panic!("{what}: an output file of an unexpected kind"),
        }
        checked += 1;
    }
    checked
}

/// Starts the command, kills it after `after`, and checks the folder.
fn kill_and_check(args: &[&str], out: &Path, after: Duration, tag: &str) -> (bool, usize) {
    let mut child = command(args, out).spawn().unwrap();
    let t = Instant::now();
    let finished = loop {
        if let Some(_status) = child.try_wait().unwrap() {
            break true;
        }
        if t.elapsed() >= after {
            child.kill().unwrap(); // SIGKILL
            child.wait().unwrap();
            break false;
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    let n = check_complete(out, &format!("{tag}, killed after {:.2} s", after.as_secs_f64()));
    (finished, n)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Kills the command `kills` times at random moments over its duration, each time in the
/// folder the earlier kills left (a try that finishes before its moment starts the folder
/// afresh), then completes it there; returns that folder and a reference folder run without
/// interruption.
fn exercise(args: &[&str], name: &str, kills: usize, seed: u64) -> (PathBuf, PathBuf) {
    let reference = scratch(&format!("{name}-ref"));
    let t_ref = run_to_end(args, &reference);
    check_complete(&reference, "uninterrupted");
    let out = scratch(name);
    let mut rng = Rng(seed);
    let (mut killed, mut tries) = (0, 0);
    while killed < kills {
        tries += 1;
        assert!(tries <= 4 * kills, "{name}: only {killed} of {tries} tries were killed before the end");
        // Over the whole run, its start and its last writes included.
        let after = t_ref.mul_f64(0.05 + 1.0 * rng.unit());
        let (finished, n) = kill_and_check(args, &out, after, &format!("{name} try {tries}"));
        eprintln!(
            "{name} try {tries}: {} after {:.2} s of {:.2} s, {n} files whole",
            if finished { "finished" } else { "killed" },
            after.as_secs_f64(),
            t_ref.as_secs_f64()
        );
        if finished {
            std::fs::remove_dir_all(&out).unwrap();
        } else {
            killed += 1;
        }
    }
    run_to_end(args, &out);
    check_complete(&out, &format!("{name} completed"));
    (out, reference)
}

#[test]
fn a_killed_run_never_leaves_a_half_written_file_and_resumes_to_the_same_result() {
    let args = ["run", "scenes/quick.toml", "-q", "--set", "run.replicas=3"];
    let (out, reference) = exercise(&args, "run", 6, 0xC0FF_EE00_0000_0001);
    let (a, b) = (json(&out.join("summary.json")), json(&reference.join("summary.json")));
    for key in ["replica_h_over_d", "h_over_d_mean", "h_over_d_stderr", "replica_settled", "steps"] {
        assert_eq!(a[key], b[key], "{key}: the resumed run differs from the uninterrupted one");
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&reference);
}

#[test]
fn a_killed_sweep_never_leaves_a_half_written_cache_and_resumes_to_the_same_rows() {
    let args = ["sweep", "scenes/quick.toml", "--metals", "copper", "--speeds", "800,1200,1600"];
    let (out, reference) = exercise(&args, "sweep", 5, 0xC0FF_EE00_0000_0002);
    for run in ["copper-800", "copper-1200", "copper-1600"] {
        let (a, b) = (
            json(&out.join("runs").join(run).join("summary.json")),
            json(&reference.join("runs").join(run).join("summary.json")),
        );
        assert_eq!(a["h_over_d"], b["h_over_d"], "{run}");
        assert_eq!(a["steps"], b["steps"], "{run}");
    }
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&reference);
}

#[test]
fn a_killed_study_never_leaves_a_half_written_cache() {
    // Three settings of two replicas: the base, 40 ball particles, and the f64 reference.
    let args = [
        "study",
        "scenes/quick.toml",
        "-q",
        "--replicas",
        "2",
        "--resolutions",
        "40",
        "--adaptive",
        "none",
        "--stops",
        "none",
    ];
    let (out, reference) = exercise(&args, "study", 4, 0xC0FF_EE00_0000_0003);
    // The same replicas are in both folders (wall times differ; the depths do not).
    let depths = |dir: &Path| {
        let mut v: Vec<(String, String)> = files(&dir.join("runs"))
            .into_iter()
            .filter(|p| p.file_name().is_some_and(|n| n == "summary.json"))
            .map(|p| {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                (rel, json(&p)["h_over_d"].to_string())
            })
            .collect();
        v.sort();
        v
    };
    let (a, b) = (depths(&out), depths(&reference));
    assert_eq!(a.len(), 9, "three sets, each a summary and two replicas': {a:?}");
    assert_eq!(a, b);
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&reference);
}
