//! Trajectory dumps (`--dump-every-us`): a written frame parses back to the state it was
//! written from, in both formats and both units, and `crater run` writes the frames it
//! promises, which `crater analyze` reads back to the run's own front depth.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{gpu, gpu_lock};
use crater::interop::dump::{DumpFormat, DumpUnits, Dumper};
use crater::interop::lammps;
use crater::scene::Scene;
use crater::sim::{setup, Simulation};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("crater-dumps-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Runs `crater` with `args` in the repository's root; fails the test, with its stderr, if
/// it fails.
fn crater(args: &[&str]) {
    let o = Command::new(env!("CARGO_BIN_EXE_crater")).args(args).current_dir(root()).output().unwrap();
    assert!(o.status.success(), "crater {args:?}: {}", String::from_utf8_lossy(&o.stderr));
}

/// A run's summary.json in `dir`.
fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Extended XYZ: (species, position, velocity, body) per line after the two header lines.
#[allow(clippy::type_complexity)]
fn read_xyz(path: &Path) -> (String, Vec<(String, [f64; 3], [f64; 3], String)>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let n: usize = lines.next().unwrap().trim().parse().unwrap();
    let header = lines.next().unwrap().to_string();
    let rows: Vec<_> = lines
        .map(|l| {
            let w: Vec<&str> = l.split_whitespace().collect();
            let f = |k: usize| w[k].parse::<f64>().unwrap();
            (w[0].to_string(), [f(1), f(2), f(3)], [f(4), f(5), f(6)], w[7].to_string())
        })
        .collect();
    assert_eq!(rows.len(), n);
    (header, rows)
}

#[test]
fn a_written_frame_parses_back_to_the_positions_it_was_written_from() {
    let _g = gpu_lock();
    let scene = Scene::load(&root().join("scenes/quick.toml"), &["projectile.particles=60".to_string()]).unwrap();
    let st = setup::build(&scene).unwrap();
    let mut sim = Simulation::new(gpu(), &st.system).unwrap();
    sim.advance(40).unwrap();
    let pos = sim.read_positions().unwrap();
    let vel = sim.read_velocities().unwrap();
    let ball = |p: &[f32; 4]| (p[3] as u32 & crater::sim::params::flags::BALL) != 0;
    for (format, units) in [
        (DumpFormat::Lammps, DumpUnits::A),
        (DumpFormat::Lammps, DumpUnits::Mm),
        (DumpFormat::Xyz, DumpUnits::A),
        (DumpFormat::Xyz, DumpUnits::Mm),
    ] {
        let dir = scratch(&format!("{format:?}-{units:?}"));
        let mut d = Dumper::new(&dir, 1.0, format, units, &st);
        d.watch(&sim, 0.0, true).unwrap();
        let files = d.finish().unwrap();
        assert_eq!(files.len(), 1);
        let scale = if units == DumpUnits::Mm { st.units.a_m * 1e3 } else { 1.0 };
        let vscale = if units == DumpUnits::Mm { st.units.speed_unit_m_s() } else { 1.0 };
        // a: the f32 state exactly; mm: to the last bit of an f64 product.
        let close = |x: f64, want: f64| {
            if units == DumpUnits::A {
                x == want
            } else {
                (x - want).abs() <= 1e-12 * want.abs().max(1.0)
            }
        };
        match format {
            DumpFormat::Lammps => {
                let f = lammps::read_dump(&files[0]).unwrap();
                assert_eq!(f.len(), 1);
                let f = &f[0];
                assert_eq!(f.timestep, sim.steps());
                let want_t = if units == DumpUnits::A { sim.time() } else { st.units.time_us(sim.time()) };
                assert!(
                    (f.time.unwrap() - want_t).abs() <= 1e-12 * want_t,
                    "time {} against {want_t}",
                    f.time.unwrap()
                );
                let v = f.vel.as_ref().unwrap();
                let text = std::fs::read_to_string(&files[0]).unwrap();
                assert!(text.contains("ITEM: ATOMS id type element x y z vx vy vz\n"), "the element column");
                let atoms = text.split("ITEM: ATOMS").nth(1).unwrap().lines().skip(1);
                assert!(atoms.take(pos.len()).all(|l| l.split_whitespace().nth(2) == Some("Cu")));
                for i in 0..pos.len() {
                    assert_eq!(f.types[i], if ball(&pos[i]) { lammps::TYPE_BALL } else { lammps::TYPE_PLATE });
                    for k in 0..3 {
                        assert!(
                            close(f.pos[i][k], pos[i][k] as f64 * scale),
                            "{format:?} {units:?} atom {i}: {:?} against {:?}",
                            f.pos[i],
                            pos[i]
                        );
                        assert!(close(v[i][k], vel[i][k] as f64 * vscale));
                    }
                }
            }
            DumpFormat::Xyz => {
                let (header, rows) = read_xyz(&files[0]);
                assert!(header.starts_with("Properties=species:S:1:pos:R:3:velo:R:3:body:S:1 Time="), "{header}");
                assert!(header.contains(if units == DumpUnits::Mm { "length mm" } else { "length a" }), "{header}");
                for (i, (sp, p, v, body)) in rows.iter().enumerate() {
                    // Species is the chemical symbol (copper), the body a column of its own.
                    assert_eq!(sp, "Cu");
                    assert_eq!(body, if ball(&pos[i]) { "ball" } else { "plate" });
                    for k in 0..3 {
                        assert!(close(p[k], pos[i][k] as f64 * scale) && close(v[k], vel[i][k] as f64 * vscale));
                    }
                }
            }
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn crater_run_dumps_its_frames_and_analyze_reads_back_the_front() {
    let out = scratch("run");
    let an = scratch("analyzed");
    let set = common::TINY;
    let mut args = vec!["run", "scenes/quick.toml", "-q", "--dump-every-us", "2", "--out", out.to_str().unwrap()];
    args.extend_from_slice(set);
    crater(&args);
    let mut files: Vec<PathBuf> = std::fs::read_dir(out.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
    files.sort();
    // 0, 2, ..., 30 µs (samples fall a little after each mark) and the end.
    assert!((15..=17).contains(&files.len()), "{} dumps", files.len());
    let bytes: u64 = files.iter().map(|f| std::fs::metadata(f).unwrap().len()).sum();
    let n = lammps::read_dump(&files[0]).unwrap()[0].ids.len() as u64;
    eprintln!(
        "{} frames of {n} particles, {:.0} B per particle and frame",
        files.len(),
        bytes as f64 / (n * files.len() as u64) as f64
    );
    let dumps = out.join("dumps");
    let mut args =
        vec!["analyze", dumps.to_str().unwrap(), "--scene", "scenes/quick.toml", "--out", an.to_str().unwrap()];
    args.extend_from_slice(set);
    crater(&args);
    let (a, b) = (summary(&an), summary(&out));
    // The last dump is the run's last sample: the same front on the CPU as on the GPU (which
    // sums the surface heights in f32: measured 4e-6 d apart).
    let (fa, fb) = (a["front_over_d"].as_f64().unwrap(), b["front_over_d"].as_f64().unwrap());
    assert!((fa - fb).abs() < 1e-4, "front/d {fa} from the dumps against {fb} from the run");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&an);
}

#[test]
fn an_oblique_run_s_dumps_give_back_its_escaped_particles_and_its_ricochet() {
    // 60° at 87 ball particles to 100 µs: some 50 particles leave the grid. crater's own dumps
    // keep them where they fly; `analyze` finds them outside the grid's interior, as the run
    // marked them, so the last frame (the run's end) gives the run's escaped count, front and
    // ricochet.
    let out = scratch("oblique-run");
    let an = scratch("oblique-analyzed");
    let set = [
        "--set",
        "projectile.particles=100",
        "--set",
        "projectile.angle_deg=60",
        "--set",
        "run.stop=end_time",
        "--set",
        "run.end_us=100",
    ];
    let mut args = vec!["run", "scenes/quick.toml", "-q", "--dump-every-us", "25", "--out", out.to_str().unwrap()];
    args.extend_from_slice(&set);
    crater(&args);
    let dumps = out.join("dumps");
    let mut args =
        vec!["analyze", dumps.to_str().unwrap(), "--scene", "scenes/quick.toml", "--out", an.to_str().unwrap()];
    args.extend_from_slice(&set);
    crater(&args);
    let (a, b) = (summary(&an), summary(&out));
    let num = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or_else(|| panic!("no {k}: {v}"));
    let escaped = num(&b, "escaped");
    assert!(escaped >= 10.0, "the run should eject particles: {escaped}");
    assert_eq!(num(&a, "escaped"), escaped, "escaped particles from the dumps against the run");
    let (fa, fb) = (num(&a, "front_over_d"), num(&b, "front_over_d"));
    assert!((fa - fb).abs() < 1e-4, "front/d {fa} from the dumps against {fb} from the run");
    // The same particles away from the plate (the surface differs only by the GPU's f32 sum).
    let (ma, mb) = (num(&a, "ricochet_mass_fraction"), num(&b, "ricochet_mass_fraction"));
    assert!((ma - mb).abs() < 1e-12 && mb > 0.1, "ricochet mass {ma} from the dumps against {mb}");
    let (pa, pb) = (num(&a, "ricochet_momentum_fraction"), num(&b, "ricochet_momentum_fraction"));
    assert!((pa - pb).abs() < 1e-6 * pb, "ricochet momentum {pa} from the dumps against {pb}");
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&an);
}

#[test]
fn the_effects_add_displacement_and_broken_bonds_to_the_frames() {
    for format in ["lammps", "xyz"] {
        let out = scratch(&format!("effects-{format}"));
        let args = [
            "run",
            "scenes/quick.toml",
            "-q",
            "--dump-every-us",
            "10",
            "--dump-format",
            format,
            "--out",
            out.to_str().unwrap(),
            "--set",
            "projectile.particles=60",
            "--set",
            "run.stop=end_time",
            "--set",
            "run.end_us=30",
            "--set",
            "effects=[\"displacement\",\"damage\"]",
        ];
        crater(&args);
        let mut files: Vec<PathBuf> =
            std::fs::read_dir(out.join("dumps")).unwrap().map(|e| e.unwrap().path()).collect();
        files.sort();
        // (max |displacement|, broken bonds in all) of the first and the last frame.
        let read = |f: &Path| -> (f64, u64) {
            let text = std::fs::read_to_string(f).unwrap();
            let (head, rows): (&str, Vec<&str>) = if format == "xyz" {
                let mut l = text.lines();
                l.next();
                (l.next().unwrap(), l.collect())
            } else {
                let k = text.find("ITEM: ATOMS").unwrap();
                let rest = &text[k..];
                let mut l = rest.lines();
                (l.next().unwrap(), l.collect())
            };
            if format == "xyz" {
                assert!(head.contains("velo:R:3:body:S:1:displacement:R:3:broken_bonds:I:1"), "{head}");
            } else {
                assert!(head.ends_with("vx vy vz dx dy dz broken_bonds"), "{head}");
            }
            let (mut dmax, mut broken) = (0.0f64, 0u64);
            for r in rows {
                let w: Vec<&str> = r.split_whitespace().collect();
                let n = w.len();
                let d: Vec<f64> = w[n - 4..n - 1].iter().map(|x| x.parse().unwrap()).collect();
                dmax = dmax.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
                broken += w[n - 1].parse::<u64>().unwrap();
            }
            (dmax, broken)
        };
        let first = read(&files[0]);
        let last = read(files.last().unwrap());
        // The first frame comes a few steps in (the watcher runs between steps): the ball has
        // moved a fraction of a lattice spacing and nothing has broken yet.
        assert!(first.0 < 0.5 && first.1 == 0, "{format}: the first frame has moved or broken too much: {first:?}");
        assert!(last.0 > 1.0 && last.1 > 0, "{format}: after 30 µs nothing moved or broke: {last:?}");
        let _ = std::fs::remove_dir_all(&out);
    }
}
