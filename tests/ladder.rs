//! The master-curve ladder at a size CI can afford (40- and 60-particle balls, two replicas,
//! 30 µs runs):
//! its points, the plate-size check on the same impact points, resuming from the store, the
//! table and figures, and the CLI's refusals and dry run.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{gpu, gpu_lock};
use crater::campaign::{ladder, ReferenceCurve};

fn quick() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/quick.toml")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("crater-ladder-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Short runs: the mechanics of the ladder, not settled depths (tests/campaign.rs settles).
fn user() -> Vec<String> {
    ["run.stop=\"end_time\"", "run.end_us=30"].iter().map(|s| s.to_string()).collect()
}

fn spec(out: &Path) -> ladder::LadderSpec {
    ladder::LadderSpec {
        metal: "copper".into(),
        rungs: vec![ladder::parse_rung("40:15,40:2").unwrap(), ladder::parse_rung("60:40:2").unwrap()],
        // The scene's κ (0.03), as the CLI uses it.
        kappa: None,
        plate_check: Some(1.5),
        calibrate_b: 15.0,
        slope_range: (5.0, 40.0),
        chord: (15.0, 40.0),
        out: out.to_path_buf(),
        checkpoint_every_us: None,
    }
}

#[test]
fn a_small_ladder_runs_checks_its_plate_and_resumes_from_its_store() {
    let _g = gpu_lock();
    let out = scratch("run");
    let spec = spec(&out);
    let jobs = ladder::plan(&quick(), &user(), &spec).unwrap();
    // Two rungs, each with its plate-size check at its highest B.
    assert_eq!(jobs.len(), 4);
    assert_eq!(jobs.iter().filter(|j| j.check).count(), 2);
    let (base, check) = (&jobs[0], &jobs[1]);
    assert_eq!(check.b, vec![40.0]);
    assert!((check.plate[0] / base.plate[0] - 1.5).abs() < 1e-9 && (check.plate[1] / base.plate[1] - 1.5).abs() < 1e-9);
    assert!(
        check.particles_total > 2 * base.particles_total,
        "a 1.5x wider and thicker plate holds about 3.4x the particles"
    );
    assert_eq!(check.ball_particles, base.ball_particles);

    let points = ladder::run_ladder(gpu(), &quick(), &spec, &jobs, |_, _, _| {}).unwrap();
    assert_eq!(points.len(), 2 + 1 + 1 + 1);
    for p in &points {
        let s = &p.row.summary;
        eprintln!(
            "n={} plate {:?} B={} h/d={:.4} ± {:.4} settled {} E/Ecoh {:.3}",
            p.particles_requested,
            p.plate,
            p.b,
            p.h(),
            p.se(),
            s.settled,
            p.energy_fraction
        );
        assert_eq!(p.row.replicas().0, 2);
        assert!((p.x - p.b / 0.03).abs() < 1e-9 * p.x);
        assert!(p.h().is_finite() && p.h() >= 0.0);
        // B/(2κ) E per ball particle, spread over the plate's cohesive energy: the number
        // scales with B and inversely with the plate's size.
        assert!(p.energy_fraction > 0.0 && p.energy_fraction.is_finite());
        assert!(!p.row.reused);
    }
    // The impact energy per plate particle: 40/15 times as much at B = 40 as at 15, and the
    // bigger plate gets about 1/3.4 of it.
    let (b15, b40) = (&points[0], &points[1]);
    assert!((b40.energy_fraction / b15.energy_fraction - 40.0 / 15.0).abs() < 1e-6);
    let big = &points[2];
    assert!(big.check && big.row.summary.plate_particles > 2 * b40.row.summary.plate_particles);
    assert!(big.energy_fraction < 0.5 * b40.energy_fraction);
    // The check hits the plate at the same impact points as its base point (a paired
    // comparison).
    let offsets = |p: &ladder::Point| p.row.summary.replicas.as_ref().unwrap().replica_offsets_a.clone();
    assert_eq!(offsets(big), offsets(b40));
    let check = ladder::plate_check(&points, 0).unwrap();
    assert!((check.diff.value - (big.h() - b40.h())).abs() < 1e-12);
    // These short runs stop at their end time, unsettled: no replica enters the statistics'
    // pairs. Marked settled, replica k of the check pairs with replica k of its base.
    assert!(check.paired.is_none());
    let mut settled = points.clone();
    for p in settled.iter_mut() {
        if let Some(r) = p.row.summary.replicas.as_mut() {
            r.replica_settled = vec![true; r.replica_settled.len()];
        }
    }
    let c = ladder::plate_check(&settled, 0).unwrap();
    let (a, b) = (settled[1].settled_h(), settled[2].settled_h());
    let want = ((b[0] - a[0]) + (b[1] - a[1])) / 2.0;
    let paired = c.paired.expect("two settled pairs");
    assert!((paired.value - want).abs() < 1e-12 && paired.se >= 0.0);
    assert!((c.diff.value - (settled[2].h() - settled[1].h())).abs() < 1e-12 && c.diff.se > 0.0);
    assert_eq!(c.passes(), c.diff.value.abs() <= 2.0 * c.diff.se);
    // The deepest point (max h/d) over every replica, and its slope: the log ratio of its means.
    let (m15, m40) = (settled[0].max_h(), settled[1].max_h());
    let stats = |p: &ladder::Point| p.row.summary.replicas.clone().unwrap();
    assert_eq!(
        (m15.value, Some(m15.se)),
        (stats(&settled[0]).max_h_over_d_mean, stats(&settled[0]).max_h_over_d_stderr)
    );
    assert!(m15.value > 0.0 && m40.value > m15.value, "max h/d {m15:?} at B = 15, {m40:?} at 40");
    let s = ladder::local_slope(&settled[0].max_obs(), &settled[1].max_obs()).unwrap();
    assert!((s.value - (m40.value / m15.value).ln() / (40.0f64 / 15.0).ln()).abs() < 1e-12 && s.se > 0.0);
    // The chord over B = 15–40: here the rung's one neighbour slope, of both depths, and
    // said in the table.
    let reference = ReferenceCurve::standin();
    // (Without the check's point, which stands in for B = 40 where the check fails.)
    let own: Vec<ladder::Point> = settled.iter().filter(|p| !p.check).cloned().collect();
    let r = ladder::analyse_rung(&own, 0, &spec, &reference).unwrap();
    assert!(r.curve.iter().all(|p| p.usable()), "settled points with a crater are used");
    assert_eq!(r.chord, r.slopes.first().copied());
    assert_eq!(r.max_chord.map(|c| c.2), Some(s));
    let md = ladder::markdown(&own, &[r], &spec, &reference, "test");
    assert!(md.contains("Chord slope over B = 15–40 (across the points between): "), "{md}");
    // κ read off max h/d: with max h/d 0.7 at B = 15 and 1.2 at B = 40 the two points bracket
    // the stand-in's h/d at B = 15, and κ is their log–log inversion; the table gives it, and
    // the curve's deviations from the stand-in at that κ.
    let mut deep = own.clone();
    for (p, m) in deep.iter_mut().zip([0.7, 1.2]) {
        p.row.summary.replicas.as_mut().unwrap().max_h_over_d_mean = m;
    }
    let r = ladder::analyse_rung(&deep, 0, &spec, &reference).unwrap();
    let target = reference.h_over_d(15.0).unwrap();
    let (k, lo, hi) = r.max_kappa.expect("bracketed by max h/d");
    assert_eq!((lo, hi), (15.0, 40.0));
    let x = (500.0f64.ln() + (target / 0.7).ln() * (40.0f64 / 15.0).ln() / (1.2f64 / 0.7).ln()).exp();
    assert!((k.value - 15.0 / x).abs() < 1e-12 * k.value && k.se > 0.0, "{k:?} against {}", 15.0 / x);
    let (worst, within, of) = ladder::calibrated_deviation(&r, ladder::Depth::Max, &reference, (5.0, 60.0)).unwrap();
    assert_eq!(of, 2, "B' = {} and {}", 15.0 * k.value / 0.03, 40.0 * k.value / 0.03);
    let dev = |b: f64, h: f64| h / reference.h_over_d(b * k.value / 0.03).unwrap() - 1.0;
    let devs = [dev(15.0, 0.7), dev(40.0, 1.2)];
    assert_eq!(worst, devs.into_iter().max_by(|a, b| a.abs().total_cmp(&b.abs())).unwrap());
    assert_eq!(within, devs.iter().filter(|d| d.abs() <= 0.1).count());
    let md = ladder::markdown(&deep, &[r], &spec, &reference, "test");
    assert!(md.contains("### Read in max h/d"), "{md}");
    assert!(md.contains(&format!("κ = {:.4} ± {:.4} (between B = 15 and 40)", k.value, k.se)), "{md}");
    // A check that passes leaves the rung's point in the curve and says so of its own; one that
    // fails puts the bigger plate's point in its place and says so of the rung's.
    let with_check = |shift: f64| -> String {
        let mut pts: Vec<ladder::Point> = settled.iter().filter(|p| p.rung == 0).cloned().collect();
        let base: Vec<f64> = pts[1].row.replica_h_over_d().to_vec();
        let big = pts[2].row.summary.replicas.as_mut().unwrap();
        big.replica_h_over_d = base.iter().map(|h| h * (1.0 + shift)).collect();
        let r = ladder::analyse_rung(&pts, 0, &spec, &reference).unwrap();
        assert_eq!(r.check.as_ref().unwrap().passes(), shift == 0.0, "shift {shift}");
        ladder::markdown(&pts, &[r], &spec, &reference, "test")
    };
    let rows = |md: &str| -> (String, String) {
        let at_40: Vec<&str> = md.lines().filter(|l| l.starts_with("| 40 | 1333 | ")).collect();
        let check = at_40.iter().find(|l| l.contains("plate-size check")).unwrap_or_else(|| panic!("{md}"));
        let own = at_40.iter().find(|l| !l.contains("plate-size check")).unwrap_or_else(|| panic!("{md}"));
        (own.to_string(), check.to_string())
    };
    // The summary's wall time per replica is the rung's own plate's; a bigger plate's point in
    // the curve gets its own figure beside it, not a share of one mean.
    let summary_wall = |md: &str| -> String {
        let summary =
            md.split("## Summary").nth(1).and_then(|t| t.split("\n## ").next()).unwrap_or_else(|| panic!("{md}"));
        let row = summary.lines().find(|l| l.starts_with("| 40 | ")).unwrap_or_else(|| panic!("{md}"));
        row.split(" | ").nth(7).unwrap().to_string()
    };
    let md = with_check(0.0);
    let (own, check) = rows(&md);
    assert!(check.contains("not in the curve: the check passes") && !check.contains("replaced"), "{check}");
    assert!(!own.contains("in the curve"), "{own}");
    assert!(!summary_wall(&md).contains("plate"), "{}", summary_wall(&md));
    let md = with_check(-0.9);
    let (own, check) = rows(&md);
    assert!(own.contains("replaced in the curve by the bigger plate"), "{own}");
    assert!(!check.contains("in the curve"), "{check}");
    let wall = summary_wall(&md);
    let big_wall = settled[2].wall_per_replica();
    assert_eq!(wall, format!("{:.0} ({big_wall:.0} at B = 40 on the 6×3.75 d plate)", settled[0].wall_per_replica()));
    // A rung of its top B alone whose check fails has no point on its own plate to time.
    let mut alone: Vec<ladder::Point> = settled.iter().filter(|p| p.rung == 0 && p.b == 40.0).cloned().collect();
    let base: Vec<f64> = alone[0].row.replica_h_over_d().to_vec();
    alone[1].row.summary.replicas.as_mut().unwrap().replica_h_over_d = base.iter().map(|h| h * 0.1).collect();
    let r = ladder::analyse_rung(&alone, 0, &spec, &reference).unwrap();
    let md = ladder::markdown(&alone, &[r], &spec, &reference, "test");
    assert_eq!(summary_wall(&md), format!("({big_wall:.0} at B = 40 on the 6×3.75 d plate)"));

    // The analysis, table and figures.
    let rungs: Vec<ladder::RungAnalysis> =
        (0..2).filter_map(|i| ladder::analyse_rung(&points, i, &spec, &reference)).collect();
    assert_eq!(rungs.len(), 2);
    assert_eq!(rungs[0].curve.len(), 2);
    let csv = ladder::csv(&points);
    assert_eq!(csv.lines().count(), 1 + points.len());
    let md = ladder::markdown(&points, &rungs, &spec, &reference, "test");
    assert!(md.contains("Plate-size check at B = 40"), "{md}");
    let figs = ladder::write_figures(&out, &rungs, &spec, &reference).unwrap();
    for f in figs {
        assert!(std::fs::metadata(&f).unwrap().len() > 1000, "{} is empty", f.display());
    }

    // Resume: everything comes from the store, bit for bit.
    let again = ladder::run_ladder(gpu(), &quick(), &spec, &jobs, |_, _, _| {}).unwrap();
    assert!(again.iter().all(|p| p.row.reused));
    for (a, b) in points.iter().zip(&again) {
        assert_eq!(a.h(), b.h());
        assert_eq!(a.row.replica_h_over_d(), b.row.replica_h_over_d());
    }
    // The dry run counts the finished replicas and estimates nothing left to run.
    let dry = Command::new(env!("CARGO_BIN_EXE_crater"))
        .args([
            "ladder",
            quick().to_str().unwrap(),
            "--dry-run",
            "--out",
            out.to_str().unwrap(),
            "--rung",
            "40:15,40:2",
            "--rung",
            "60:40:2",
        ])
        .args(user().iter().flat_map(|s| ["--set".to_string(), s.clone()]))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&dry.stdout);
    assert!(dry.status.success(), "{text}{}", String::from_utf8_lossy(&dry.stderr));
    assert!(text.contains("n0040-plate6x3.75"), "{text}");
    assert!(text.contains("estimated wall time of what is left: 0 s"), "{text}");
    assert!(!text.contains("no estimate"), "{text}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_ladder_options_exit_2_and_name_the_option() {
    for (args, needle) in [
        (vec!["--rung", "300:5"], "--rung"),
        (vec!["--rung", "300:5:0"], "replica count"),
        (vec!["--rung", "300:5:8:6"], "plate"),
        (vec!["--plate-check", "0.5"], "--plate-check"),
        (vec!["--calibrate-b=-1"], "--calibrate-b"),
        (vec!["--rate", "0"], "--rate"),
        (vec!["--slope-range", "40:5"], "LOW < HIGH"),
        (vec!["--chord", "40:15"], "--chord"),
        (vec!["--metal", "unobtainium"], "unobtainium"),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_crater"))
            .args(["ladder", quick().to_str().unwrap(), "--dry-run"])
            .args(&args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A point of one replica is one run (no `replicas/` folder, keyed by the point's inputs alone,
/// as the paper-resolution point is run): the dry run finds it in the store, the report reads it
/// back, and a fresh rung beside a filled store is priced from the store's replicas.
#[test]
fn a_point_of_one_replica_is_found_in_the_store() {
    let _g = gpu_lock();
    let out = scratch("one");
    let ladder_output = |extra: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_crater"))
            .args(["ladder", quick().to_str().unwrap(), "--out", out.to_str().unwrap(), "--plate-check", "0"])
            .args(user().iter().flat_map(|s| ["--set".to_string(), s.clone()]))
            .args(extra)
            .output()
            .unwrap()
    };
    let ladder = |extra: &[&str]| {
        let o = ladder_output(extra);
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(o.status.success(), "{extra:?}: {text}");
        text
    };
    ladder(&["--rung", "40:40:1"]);
    let run = out.join("n0040/runs").join(crater::campaign::sweep::run_name("copper", 1692.590926639931));
    assert!(run.join("summary.json").is_file() && !run.join("replicas").exists(), "{}", run.display());
    let dry = ladder(&["--rung", "40:40:1", "--dry-run"]);
    assert!(dry.contains("| n0040 | ") && dry.contains(" | 1 | 1 | "), "{dry}");
    assert!(dry.contains("estimated wall time of what is left: 0 s"), "{dry}");
    let report = ladder(&["--rung", "40:40:1", "--report-only"]);
    assert!(report.contains("## 40 requested (43 ball particles)"), "{report}");
    // One run has no standard error: its h/d is shown bare, and the point is not used.
    let row = report.lines().find(|l| l.starts_with("| 40 | 1333 | ")).unwrap_or_else(|| panic!("{report}"));
    assert!(!row.contains(" ± ") && row.contains("not used: fewer than two settled replicas"), "{row}");
    // --report-only reads back what the store holds: a planned rung that never ran, here on a
    // plate of 3.1e6 particles whose neighbour list (about 480 MiB) no binding of lavapipe
    // holds, neither blocks the report nor enters it.
    let huge = ["--rung", "40:40:1", "--rung", "40:40:1:40x25"];
    let report = ladder(&[&huge[..], &["--report-only"]].concat());
    assert!(report.contains("## 40 requested (43 ball particles)") && !report.contains("40×25"), "{report}");
    // Where the adapter cannot hold that plate (as lavapipe cannot), running the plan is
    // refused before anything runs, naming the size.
    let fits = Command::new(env!("CARGO_BIN_EXE_crater"))
        .args(["run", quick().to_str().unwrap(), "--dry-run"])
        .args(["--set", "projectile.particles=40", "--set", "target.width_diameters=40"])
        .args(["--set", "target.thickness_diameters=25"])
        .output()
        .unwrap();
    if !fits.status.success() {
        let o = ladder_output(&huge);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{err}");
        assert!(err.contains("cannot fit"), "{err}");
    }
    // A rung the store has never run, on a plate of its own: priced from what the store holds.
    let fresh = ladder(&["--rung", "40:15:2:5x3", "--dry-run"]);
    assert!(fresh.contains("n0040-plate5x3") && !fresh.contains("no estimate"), "{fresh}");
    let _ = std::fs::remove_dir_all(&out);
}

/// `--report-only` reads back a set that has not finished over its first replicas that have
/// (at least two), as the set of that size it is, and says so; the table of a set read back
/// that way is the table of the smaller set, number for number.
#[test]
fn a_report_reads_back_a_set_that_has_not_finished() {
    let _g = gpu_lock();
    let out = scratch("part");
    let run = |check: &str, extra: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_crater"))
            .args(["ladder", quick().to_str().unwrap(), "--out", out.to_str().unwrap(), "--plate-check", check])
            .args(user().iter().flat_map(|s| ["--set".to_string(), s.clone()]))
            .args(extra)
            .output()
            .unwrap();
        let text = format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
        assert!(o.status.success(), "{extra:?}: {text}");
        text
    };
    let ladder = |extra: &[&str]| run("0", extra);
    let csv = || std::fs::read_to_string(out.join("ladder.csv")).unwrap();
    // A point's row: B and x = B/κ (κ = 0.03).
    let prefix = |b: &str| if b == "15" { "| 15 | 500 | " } else { "| 40 | 1333 | " };
    let row = |md: &str, b: &str| -> String {
        md.lines().find(|l| l.starts_with(prefix(b))).unwrap_or_else(|| panic!("no B = {b}: {md}")).to_string()
    };
    ladder(&["--rung", "40:15,40:2"]);
    let two = ladder(&["--rung", "40:15,40:2", "--report-only"]);
    let two_csv = csv();
    assert!(!two.contains("planned replicas"), "{two}");
    // Planned as three: both points read back over their two finished replicas.
    let part = ladder(&["--rung", "40:15,40:3", "--report-only"]);
    assert_eq!(csv(), two_csv, "the set read back is the two-replica set");
    for b in ["15", "40"] {
        assert!(row(&part, b).contains("2 of 3 planned replicas in the store"), "{part}");
    }
    // The third replica at B = 40 only: the job splits by count and the table keeps B order.
    ladder(&["--rung", "40:40:3"]);
    let mixed = ladder(&["--rung", "40:15,40:3", "--report-only"]);
    assert!(row(&mixed, "15").contains("2 of 3 planned") && !row(&mixed, "40").contains("planned"), "{mixed}");
    let lines: Vec<&str> = mixed.lines().collect();
    let at = |b: &str| lines.iter().position(|l| l.starts_with(prefix(b))).unwrap();
    assert!(at("15") < at("40"), "{mixed}");
    // A set whose replica 0 is missing has no first replicas: left out, the other point kept.
    let b15 = out.join("n0040/runs").join(crater::campaign::sweep::run_name("copper", 1036.4960283830965));
    std::fs::remove_dir_all(b15.join("replicas/00")).unwrap();
    let gap = ladder(&["--rung", "40:15,40:3", "--report-only"]);
    assert!(
        !gap.lines().any(|l| l.starts_with(prefix("15"))) && gap.lines().any(|l| l.starts_with(prefix("40"))),
        "{gap}"
    );
    // A plate-size check read back part-way: its key names the plate after the set's size,
    // which the cut-down set keeps in place, so the report finds its two replicas and runs
    // nothing.
    run("1.5", &["--rung", "40:40:2"]);
    let checked = run("1.5", &["--rung", "40:15,40:3", "--report-only"]);
    assert!(checked.contains("[n=40 6×3.75 d] B = 40 ... done earlier"), "{checked}");
    let check_row = checked
        .lines()
        .find(|l| l.starts_with(prefix("40")) && l.contains("plate-size check"))
        .unwrap_or_else(|| panic!("{checked}"));
    assert!(check_row.contains("2 of 3 planned replicas in the store"), "{check_row}");
    let _ = std::fs::remove_dir_all(&out);
}
