//! `crater study` end to end on a tiny scene: every setting runs as a replica set, the
//! reference is the yardstick, the tables agree with the replicas they are formed from (means,
//! SEs, paired differences), the ladder comparison, the Markdown and the plot are written, a
//! second run reuses every replica, and bad axis values are refused before anything runs.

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

/// A ladder table whose largest resolution brackets the tiny study's B/κ (15.28 / 0.030 = 509).
const LADDER: &str = "particles_requested,ball_particles,plate_particles,plate_width_d,plate_thickness_d,plate_check,B,x_B_over_kappa,kappa,speed_m_s,replicas,replicas_settled,h_over_d_settled,h_over_d_stderr,h_over_d_std,max_h_over_d,front_over_d,energy_over_cohesive,steps_per_replica,wall_s_per_replica,usable
100,87,8550,4,2.5,false,13.5,450,0.03,1000,4,4,0.05,0.01,0.02,0.06,0.1,0.1,1000,20,true
300,321,23814,4,2.5,false,13.5,450,0.03,1000,4,4,0.2,0.01,0.02,0.21,0.3,0.1,1000,60,true
300,321,23814,4,2.5,false,16.5,550,0.03,1100,4,4,0.3,0.01,0.02,0.31,0.4,0.1,1000,60,true
";

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

fn stderr(v: &[f64]) -> f64 {
    let m = mean(v);
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt() / (v.len() as f64).sqrt()
}

#[test]
fn a_tiny_study_writes_a_consistent_table_and_plot() {
    let out_dir = std::env::temp_dir().join(format!("crater-study-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out_dir);
    std::fs::create_dir_all(&out_dir).unwrap();
    let ladder = out_dir.join("ladder.csv");
    std::fs::write(&ladder, LADDER).unwrap();
    let od = out_dir.join("study");
    let od = od.to_str().unwrap();
    // Base: 60 ball particles, adaptive 0.04 a, to 150 µs, 3 replicas. Settings: the base,
    // adaptive 0.08 a, the cell gather, 30 particles, and the reference (0.04 a, f64).
    let args = vec![
        "study",
        "scenes/quick.toml",
        "--set",
        "projectile.particles=60",
        "--set",
        "run.end_us=150",
        // The free plate: with the absorbing layer energy is not conserved, and the energy
        // error column would be empty.
        "--set",
        "effects=[]",
        "--replicas",
        "3",
        "--adaptive",
        "0.08",
        "--stops",
        "none",
        "--skins",
        "0",
        "--resolutions",
        "30",
        "--ladder",
        ladder.to_str().unwrap(),
        "--out",
        od,
        "-q",
    ];
    let out = crater(&args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr_text = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "study failed:\n{stderr_text}");
    let od = Path::new(od);

    let table = |name: &str| -> (Vec<String>, Vec<Vec<String>>) {
        let csv = std::fs::read_to_string(od.join(name)).unwrap_or_else(|_| panic!("{name}"));
        let mut lines = csv.lines();
        let header = split_csv(lines.next().unwrap());
        let rows: Vec<Vec<String>> = lines.map(split_csv).collect();
        assert!(rows.iter().all(|r| r.len() == header.len()), "ragged {name}:\n{csv}");
        (header, rows)
    };
    let (header, rows) = table("study.csv");
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    let axes: Vec<&str> = rows.iter().map(|r| r[col("axis")].as_str()).collect();
    assert_eq!(axes, ["base", "adaptive step", "skin", "resolution", "reference"], "{rows:?}");
    let (rh, reps) = table("study-replicas.csv");
    let rcol = |name: &str| rh.iter().position(|h| h == name).unwrap();
    let hd_of = |setting: &str| -> Vec<f64> {
        let mut v: Vec<(u32, f64)> = reps
            .iter()
            .filter(|r| r[rcol("setting")] == setting)
            .map(|r| (r[rcol("replica")].parse().unwrap(), r[rcol("h_over_d")].parse().unwrap()))
            .collect();
        v.sort_by_key(|x| x.0);
        assert_eq!(v.iter().map(|x| x.0).collect::<Vec<_>>(), [0, 1, 2], "{setting}: replicas 0, 1, 2");
        v.into_iter().map(|x| x.1).collect()
    };
    let reference = rows.iter().find(|r| r[col("axis")] == "reference").unwrap();
    assert!(reference[col("setting")].contains("adaptive 0.04 a, f64"), "{reference:?}");
    let ref_hd = hd_of(&reference[col("setting")]);
    for r in &rows {
        let label = &r[col("setting")];
        let hd = hd_of(label);
        let num = |c: &str| r[col(c)].parse::<f64>().unwrap_or_else(|_| panic!("{c} of {label}: {:?}", r[col(c)]));
        assert_eq!(r[col("replicas")], "3");
        // The set's mean and SE are those of its replicas.
        assert!((num("h_over_d") - mean(&hd)).abs() < 2e-6, "{label}");
        assert!((num("h_over_d_stderr") - stderr(&hd)).abs() < 2e-6, "{label}");
        assert!(num("wall_s_per_replica") > 0.0 && num("steps_per_replica") > 0.0, "{label}");
        let energy = num("energy_error");
        assert!(energy.is_finite() && energy < 0.2, "energy error {energy} of {label}");
        // The paired difference is the mean of replica k minus reference replica k, its SE
        // from their scatter; the relative error is over the reference's mean.
        if mean(&ref_hd) > 0.0 {
            let d: Vec<f64> = hd.iter().zip(&ref_hd).map(|(a, b)| a - b).collect();
            assert!((num("diff_vs_reference") - mean(&d)).abs() < 2e-6, "{label}");
            assert!((num("diff_vs_reference_se_paired") - stderr(&d)).abs() < 2e-6, "{label}");
            let tol = 2e-6 / mean(&ref_hd) + 1e-5; // the replicas' table has six decimals
            assert!((num("relative_error") - mean(&d) / mean(&ref_hd)).abs() < tol, "{label}");
        }
    }
    let n = |axis: &str| -> u64 {
        rows.iter().find(|r| r[col("axis")] == axis).unwrap()[col("particles")].parse().unwrap()
    };
    assert!(n("resolution") < n("base"), "the 30-particle ball is carved with fewer particles");

    let md = std::fs::read_to_string(od.join("study.md")).expect("study.md");
    for part in ["| setting |", "(reference)", "Pairing:", "Cost model", "- 5%:", "Convergence along the adaptive step"]
    {
        assert!(md.contains(part), "no `{part}` in study.md:\n{md}");
    }
    // The ladder's largest resolution (321) brackets B/κ = 509 between its points at 450 and 550.
    assert!(md.contains("321 ball particles, at the base's B/κ = 509"), "{md}");
    assert!(md.contains("vs ladder"), "{md}");
    assert!(stdout.contains("Cheapest setting"), "the report is printed:\n{stdout}");

    let png = std::fs::read(od.join("pareto.png")).expect("pareto.png");
    let dec = png::Decoder::new(std::io::Cursor::new(png));
    let info = dec.read_info().expect("a valid PNG").info().clone();
    assert!(info.width >= 400 && info.height >= 300, "plot is {}x{}", info.width, info.height);

    // Run again: every replica is reused from OUT/runs/ (same scene, setting and adapter), so
    // the tables are the same.
    let csv = std::fs::read_to_string(od.join("study.csv")).unwrap();
    let again = crater(&args);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    let log = String::from_utf8_lossy(&again.stderr);
    assert_eq!(log.matches(", reused").count(), 15, "{log}");
    assert_eq!(std::fs::read_to_string(od.join("study.csv")).unwrap(), csv, "a resumed study changed the table");
    // The dry run estimates from the replicas in the folder.
    let dry = crater(&[&args[..args.len() - 1], &["--dry-run"]].concat());
    let text = String::from_utf8_lossy(&dry.stdout);
    assert!(dry.status.success() && text.contains("| 3/3 |") && text.contains("measured"), "{text}");
    std::fs::remove_dir_all(&out_dir).ok();
}

#[test]
fn bad_axis_values_are_refused_before_anything_runs() {
    let out = crater(&["study", "scenes/quick.toml", "--adaptive", "0.9", "--out", "/nonexistent/never"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("integrator.max_displacement") && err.contains("(0, 0.5]") && err.contains("adaptive step 0.9"),
        "{err}"
    );
    let out = crater(&["study", "scenes/quick.toml", "--plates", "4x0.5", "--out", "/nonexistent/never"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("thinner than the ball") && err.contains("plate 4×0.5 d"), "{err}");
    let out = crater(&["study", "scenes/quick.toml", "--replicas", "1", "--out", "/nonexistent/never"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--replicas") && err.contains("[2, 64]"), "{err}");
    let out = crater(&["study", "scenes/quick.toml", "--ladder", "scenes/quick.toml", "--out", "/nonexistent/never"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("not a ladder table") && err.contains("scenes/quick.toml"), "{err}");
    let out = crater(&["study", "scenes/quick.toml", "--preset", "huge"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("unknown study preset `huge`") && err.contains("quick, full"), "{err}");
    for bad in [["--potentials", "cut-2.1"], ["--stops", "settled"], ["--absorbers", "thick"], ["--plates", "4"]] {
        let out = crater(&["study", "scenes/quick.toml", bad[0], bad[1]]);
        assert_eq!(out.status.code(), Some(2), "clap usage errors exit 2: {bad:?}");
    }
}
