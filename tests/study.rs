//! `crater study` end to end on a tiny scene: every setting runs, the reference is the yardstick,
//! the files are complete and consistent (CSV rows, Markdown table and recommendation, a PNG
//! plot), and bad axis values are refused before anything runs.

use std::path::Path;
use std::process::Command;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn crater(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_crater")).args(args).current_dir(root()).output().expect("the crater binary runs")
}

/// Fields of one CSV line, with RFC 4180 quoting (labels contain commas).
fn split_csv(line: &str) -> Vec<String> {
    let (mut fields, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => fields.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    fields.push(cur);
    fields
}

#[test]
fn a_tiny_study_writes_a_consistent_table_and_plot() {
    let out_dir = std::env::temp_dir().join(format!("crater-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out_dir);
    let od = out_dir.to_str().unwrap();
    // Base: 60 ball particles, adaptive 0.04 a, to 150 µs. Settings: the base, 30 particles,
    // adaptive 0.08 a, shifted 2.1a, and the f64 state (which is also the reference: the
    // finest resolution and step are the base's).
    let args = vec![
        "study",
        "scenes/quick.toml",
        "--set",
        "projectile.particles=60",
        "--set",
        "model.kappa=0.07",
        "--set",
        "run.end_us=150",
        // The free plate: with the absorbing layer energy is not conserved, and the energy
        // error column would be empty.
        "--set",
        "effects=[]",
        "--resolutions",
        "30",
        "--adaptive",
        "0.08",
        "--fixed-steps",
        "none",
        "--potentials",
        "shifted-2.1",
        "--precisions",
        "f64",
        "--out",
        od,
        "-q",
    ];
    let out = crater(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "study failed:\n{stderr}");

    let csv = std::fs::read_to_string(out_dir.join("study.csv")).expect("study.csv");
    let mut lines = csv.lines();
    let header: Vec<String> = split_csv(lines.next().unwrap());
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let rows: Vec<Vec<String>> = lines.map(split_csv).collect();
    assert!(rows.iter().all(|r| r.len() == header.len()), "ragged CSV:\n{csv}");
    assert_eq!(rows.len(), 5, "expected base, resolution, adaptive, potential, f64 = reference:\n{csv}");
    let axes: Vec<&str> = rows.iter().map(|r| r[col("axis")].as_str()).collect();
    assert_eq!(axes, ["base", "resolution", "adaptive step", "potential", "reference"], "{csv}");
    let reference: Vec<&Vec<String>> = rows.iter().filter(|r| r[col("axis")] == "reference").collect();
    assert_eq!(reference.len(), 1, "one reference:\n{csv}");
    assert_eq!(reference[0][col("precision")], "f64");
    let ref_hd: f64 = reference[0][col("h_over_d")].parse().unwrap();
    // Errors are relative to the reference's h/d; with no crater there (h/d = 0) they are
    // undefined and left empty.
    let error_of = |r: &Vec<String>| r[col("error_vs_reference")].parse::<f64>().ok();
    if ref_hd > 0.0 {
        assert_eq!(error_of(reference[0]), Some(0.0));
    } else {
        assert!(rows.iter().all(|r| error_of(r).is_none()), "errors against a zero reference:\n{csv}");
    }
    for r in &rows {
        let hd: f64 = r[col("h_over_d")].parse().unwrap_or_else(|_| panic!("no h/d in {r:?}"));

        let wall: f64 = r[col("wall_s")].parse().unwrap();
        let energy: f64 = r[col("energy_error")].parse().unwrap();
        let steps: u64 = r[col("steps")].parse().unwrap();
        assert!(hd.is_finite() && hd >= 0.0 && wall > 0.0 && steps > 0, "{r:?}");
        assert!(energy.is_finite() && energy < 0.2, "energy error {energy} in {r:?}");
        if let (true, Some(err)) = (ref_hd > 0.0, error_of(r)) {
            assert!((err - (hd - ref_hd).abs() / ref_hd).abs() < 1e-5, "error column inconsistent in {r:?}");
        }
    }
    // The 30-particle ball is carved with fewer particles than the base.
    let n = |axis: &str| -> u64 {
        rows.iter().find(|r| r[col("axis")] == axis).unwrap()[col("particles")].parse().unwrap()
    };
    assert!(n("resolution") < n("base"));

    let md = std::fs::read_to_string(out_dir.join("study.md")).expect("study.md");
    assert!(md.contains("| setting |") && md.contains("(reference)") && md.contains("- 5%:"), "{md}");
    assert!(stdout.contains("Cheapest setting"), "the table is printed:\n{stdout}");

    let png = std::fs::read(out_dir.join("pareto.png")).expect("pareto.png");
    let dec = png::Decoder::new(std::io::Cursor::new(png));
    let info = dec.read_info().expect("a valid PNG").info().clone();
    assert!(info.width >= 400 && info.height >= 300, "plot is {}x{}", info.width, info.height);

    // Run again: every run is reused from OUT/runs/ (same scene, setting and adapter), so the
    // table is the same; --fresh would run them again.
    let again = crater(&args);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let log = String::from_utf8_lossy(&again.stderr);
    assert_eq!(log.matches("reusing the earlier run").count(), 5, "{log}");
    assert_eq!(std::fs::read_to_string(out_dir.join("study.csv")).unwrap(), csv, "a resumed study changed the table");
    std::fs::remove_dir_all(&out_dir).ok();
}

#[test]
fn bad_axis_values_are_refused_before_anything_runs() {
    let out = crater(&["study", "scenes/quick.toml", "--adaptive", "0.9", "--out", "/nonexistent/never"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--adaptive") && err.contains("integrator.max_displacement") && err.contains("(0, 0.5]"),
        "{err}"
    );
    let out = crater(&["study", "scenes/quick.toml", "--preset", "huge"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0));
    assert!(err.contains("unknown study preset `huge`") && err.contains("quick, full"), "{err}");
    let out = crater(&["study", "scenes/quick.toml", "--potentials", "cut-2.1"]);
    assert_eq!(out.status.code(), Some(2), "clap usage errors exit 2");
}
