//! Output files: summary.json, depth.csv, the effects' files, and the summary table printed by the
//! CLI. Every file is written atomically (a temporary file in the same folder, then a rename),
//! so a failed run never leaves a half-written file.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::files::write_atomic;
use crate::run::{RunOutcome, Summary};

/// Removes a cached run's `inputs.txt` before its other files are rewritten: the folder then
/// counts as unfinished until the new inputs.txt is written last, so a run killed between its
/// files is never mistaken for the old one (or the old inputs for the new files).
pub fn forget_inputs(dir: &Path) -> Result<()> {
    let path = dir.join("inputs.txt");
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::Write { path, source: e }),
        _ => Ok(()),
    }
}

/// `depth.csv`: one row per sample, the probe's columns and then the effects' own
/// ([`RunOutcome::columns`]).
pub fn depth_csv(out: &RunOutcome) -> String {
    let mut s =
        String::from("time_us,depth_mm,h_over_d,depth_raw_mm,front_depth_mm,front_over_d,surface_z_mm,escaped,steps");
    for c in &out.columns {
        s += &format!(",{}", c.header());
    }
    s.push('\n');
    for d in &out.samples {
        s += &format!(
            "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{}",
            d.time_us,
            d.depth_mm,
            d.h_over_d,
            d.depth_raw_mm,
            d.front_mm,
            d.front_over_d,
            d.surface_z_mm,
            d.escaped,
            d.steps
        );
        for v in &d.columns {
            s += &format!(",{v:.9e}");
        }
        s.push('\n');
    }
    s
}

/// Writes summary.json, depth.csv and each effect's own files (energy.csv, damage.csv, ...)
/// to `dir`; returns the paths written.
pub fn write_run(dir: &Path, out: &RunOutcome) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let json = serde_json::to_string_pretty(&out.summary).map_err(|e| Error::Gpu(e.to_string()))?;
    let mut put = |name: &str, text: String| -> Result<()> {
        let p = dir.join(name);
        write_atomic(&p, text.as_bytes())?;
        written.push(p);
        Ok(())
    };
    put("depth.csv", depth_csv(out))?;
    for (name, text) in &out.files {
        put(name, text.clone())?;
    }
    put("summary.json", json + "\n")?;
    Ok(written)
}

/// Parses a depth.csv written by [`depth_csv`] back into samples (the depth.csv columns only);
/// None if it is malformed.
pub fn read_depth_csv(text: &str) -> Option<Vec<crate::run::DepthSample>> {
    let mut out = Vec::new();
    for line in text.lines().skip(1) {
        let f: Vec<f64> = line.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
        if f.len() < 9 || f.iter().any(|v| !v.is_finite()) {
            return None;
        }
        out.push(crate::run::DepthSample {
            time_us: f[0],
            depth_mm: f[1],
            h_over_d: f[2],
            depth_raw_mm: f[3],
            front_mm: f[4],
            front_over_d: f[5],
            surface_z_mm: f[6],
            escaped: f[7] as u32,
            steps: f[8] as u64,
            ..Default::default()
        });
    }
    (!out.is_empty()).then_some(out)
}

/// `depth.csv` of a replica set: the replicas' mean at each time of the band, in the columns
/// of a single run's depth.csv (escaped and steps rounded).
pub fn mean_depth_csv(set: &crate::statistics::ReplicaSet) -> String {
    let d = set.summary.ball_diameter_mm;
    let mut s =
        String::from("time_us,depth_mm,h_over_d,depth_raw_mm,front_depth_mm,front_over_d,surface_z_mm,escaped,steps\n");
    for b in &set.band {
        s += &format!(
            "{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{}\n",
            b.time_us,
            b.h_over_d.mean * d,
            b.h_over_d.mean,
            b.depth_raw_mm,
            b.front_over_d.mean * d,
            b.front_over_d.mean,
            b.surface_z_mm,
            b.escaped.round() as u64,
            b.steps.round() as u64
        );
    }
    s
}

/// `depth_band.csv` of a replica set: per time, the replicas still running and the mean,
/// standard deviation, standard error, minimum and maximum of h/d and front/d.
pub fn depth_band_csv(set: &crate::statistics::ReplicaSet) -> String {
    let mut s = String::from(
        "time_us,running,h_over_d_mean,h_over_d_std,h_over_d_stderr,h_over_d_min,h_over_d_max,front_over_d_mean,front_over_d_std,front_over_d_stderr,front_over_d_min,front_over_d_max\n",
    );
    for b in &set.band {
        let (h, f) = (&b.h_over_d, &b.front_over_d);
        s += &format!(
            "{:.6},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}\n",
            b.time_us, b.running, h.mean, h.std, h.stderr, h.min, h.max, f.mean, f.std, f.stderr, f.min, f.max
        );
    }
    s
}

/// `depth.png` of a replica set: each replica's h/d against time (thin), the mean (thick) and
/// the band of ± one standard deviation, and the projectile front's mean (dashed).
pub fn depth_chart(set: &crate::statistics::ReplicaSet) -> crate::plot::Chart {
    use crate::plot::{Axis, Chart, Corner, Rgb, Scale, Series, Style};
    let s = &set.summary;
    let st = set.stats();
    let mut c = Chart::new(
        format!("Crater depth against time: {} replicas of {}", st.replicas, s.scene),
        Axis::new("time, µs", Scale::Linear),
        Axis::new("h/d", Scale::Linear),
    )
    .legend_at(Corner::UpperRight)
    .notes_at(Corner::LowerRight);
    for (k, r) in set.runs.iter().enumerate() {
        c = c.with(Series {
            name: if k == 0 { "each replica".into() } else { String::new() },
            points: r.samples.iter().map(|d| (d.time_us, d.h_over_d)).collect(),
            style: Style::Line { width: 1, dashed: false },
            color: Some(Rgb(190, 190, 205)),
        });
    }
    for sign in [-1.0, 1.0] {
        c = c.with(Series {
            name: if sign > 0.0 { "mean ± 1 std".into() } else { String::new() },
            points: set.band.iter().map(|b| (b.time_us, b.h_over_d.mean + sign * b.h_over_d.std)).collect(),
            style: Style::Line { width: 1, dashed: true },
            color: Some(Rgb(31, 119, 180)),
        });
    }
    c = c.with(Series {
        name: "mean h/d".into(),
        points: set.band.iter().map(|b| (b.time_us, b.h_over_d.mean)).collect(),
        style: Style::Line { width: 3, dashed: false },
        color: Some(Rgb(31, 119, 180)),
    });
    c = c.with(Series {
        name: "mean projectile front / d".into(),
        points: set
            .band
            .iter()
            .filter(|b| b.front_over_d.mean >= 0.0)
            .map(|b| (b.time_us, b.front_over_d.mean))
            .collect(),
        style: Style::Line { width: 2, dashed: true },
        color: Some(Rgb(214, 39, 40)),
    });
    c = c.note(format!(
        "final h/d {:.4} ± {:.4} (SE), {} of {} settled",
        st.h_over_d_mean,
        st.h_over_d_stderr.unwrap_or(0.0),
        st.replicas_settled,
        st.replicas
    ));
    c.note(format!("B = {:.2}, {} ball + {} plate particles", s.b, s.ball_particles, s.plate_particles))
}

/// Writes a replica set's results to `dir`. One replica: the run's files, as
/// [`write_run`], with the statistics in summary.json. Several: summary.json (the set's),
/// depth.csv (the mean curve), depth_band.csv and depth.png at the top; each replica's own
/// files are already in `replicas/NN/` (written as it finished).
pub fn write_replica_set(dir: &Path, set: &crate::statistics::ReplicaSet) -> Result<Vec<PathBuf>> {
    let json = serde_json::to_string_pretty(&set.summary).map_err(|e| Error::Gpu(e.to_string()))?;
    if set.runs.len() == 1 {
        if let Some(out) = &set.runs[0].outcome {
            let out = RunOutcome { summary: set.summary.clone(), ..out.clone() };
            return write_run(dir, &out);
        }
    }
    let mut written = Vec::new();
    let png = depth_chart(set).png()?;
    for (name, bytes) in [
        ("depth.csv", mean_depth_csv(set).into_bytes()),
        ("depth_band.csv", depth_band_csv(set).into_bytes()),
        ("depth.png", png),
        ("summary.json", (json + "\n").into_bytes()),
    ] {
        let p = dir.join(name);
        write_atomic(&p, &bytes)?;
        written.push(p);
    }
    Ok(written)
}

/// An output folder claimed by one command: created and checked for writing, locked against
/// other crater processes ([`crate::files::FolderLock`]), with what it held before, so that a
/// command that fails removes what it created and left empty ([`remove_created`]).
pub struct Claim {
    /// The folders this claim created, outermost first.
    pub created: Vec<PathBuf>,
    /// The folder's subfolders (at any depth) before the command started.
    before: std::collections::HashSet<PathBuf>,
    dir: PathBuf,
    lock: Option<crate::files::FolderLock>,
}

fn subfolders(dir: &Path, out: &mut Vec<PathBuf>) {
    if let Ok(rd) = std::fs::read_dir(dir) {
        for e in rd.flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                let p = e.path();
                subfolders(&p, out);
                out.push(p);
            }
        }
    }
}

/// Creates the output folder (and its parents) if needed, writes and removes a probe file,
/// and takes the folder's lock: a folder another crater process is writing is refused (exit
/// 2, naming its PID and command). The error names the folder and says "cannot write".
/// The returned claim holds the lock until it is dropped (the command's end).
pub fn check_writable(dir: &Path) -> Result<Claim> {
    let err = |source| Error::Write { path: dir.to_path_buf(), source };
    let mut created = Vec::new();
    let mut p = Some(dir);
    while let Some(d) = p.filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
        created.insert(0, d.to_path_buf());
        p = d.parent();
    }
    std::fs::create_dir_all(dir).map_err(err)?;
    let probe = dir.join(format!(".crater-write-check.{}.tmp", std::process::id()));
    std::fs::write(&probe, b"").map_err(err)?;
    let _ = std::fs::remove_file(&probe);
    let command = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .map(|a| if a.contains(' ') { format!("{a:?}") } else { a })
        .collect::<Vec<_>>()
        .join(" ");
    let lock = match crate::files::FolderLock::take(dir, &command) {
        Ok(l) => l,
        Err(e) => {
            for d in created.iter().rev() {
                let _ = std::fs::remove_dir(d);
            }
            return Err(e);
        }
    };
    let mut before = Vec::new();
    subfolders(dir, &mut before);
    Ok(Claim { created, before: before.into_iter().collect(), dir: dir.to_path_buf(), lock: Some(lock) })
}

/// After a failed or interrupted command: releases the folder's lock and removes every folder
/// the command created and left empty (innermost first), inside the output folder and above
/// it. What the folder held before the command, and every file it wrote, stay.
pub fn remove_created(claim: &Claim) {
    if let Some(lock) = &claim.lock {
        lock.remove_file();
    }
    let mut now = Vec::new();
    subfolders(&claim.dir, &mut now);
    // `subfolders` lists a folder after everything inside it.
    for d in now.iter().filter(|d| !claim.before.contains(*d)) {
        let _ = std::fs::remove_dir(d);
    }
    for d in claim.created.iter().rev() {
        let _ = std::fs::remove_dir(d);
    }
}

/// The list, in an output folder, of the files and folders the last command to finish there
/// wrote (paths relative to the folder; a folder ends in `/`).
pub const MANIFEST: &str = ".crater-outputs";

/// After a command has written its outputs in `dir`: removes what the previous command's
/// manifest lists and this one did not write (an effect's CSV the new run has no effect for,
/// the dumps of a run that dumped, the replicas of a set), then writes the new manifest. So
/// the folder holds one run's outputs, never a mix; and since this happens only after the new
/// outputs are whole, a command that fails leaves the old outputs as they were. `written`
/// are paths inside `dir`; `folders` are subfolders the command owns whole.
pub fn retire_stale(dir: &Path, written: &[PathBuf], folders: &[&str]) -> Result<Vec<PathBuf>> {
    let mut now: Vec<String> = written
        .iter()
        .filter_map(|p| p.strip_prefix(dir).ok())
        .map(|p| p.to_string_lossy().into_owned())
        .chain(folders.iter().map(|f| format!("{}/", f.trim_end_matches('/'))))
        .collect();
    now.sort();
    now.dedup();
    let path = dir.join(MANIFEST);
    let old = std::fs::read_to_string(&path).unwrap_or_default();
    let mut removed = Vec::new();
    for entry in old.lines().map(str::trim).filter(|l| !l.is_empty() && !l.starts_with('#')) {
        // Only plain relative paths inside the folder are ever removed.
        let rel = Path::new(entry.trim_end_matches('/'));
        if rel.is_absolute() || rel.components().any(|c| !matches!(c, std::path::Component::Normal(_))) {
            continue;
        }
        if now.iter().any(|n| n == entry || n.starts_with(&format!("{}/", entry.trim_end_matches('/')))) {
            continue;
        }
        let p = dir.join(rel);
        let gone = if entry.ends_with('/') { std::fs::remove_dir_all(&p) } else { std::fs::remove_file(&p) };
        match gone {
            Ok(()) => removed.push(p),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(Error::Write { path: p, source: e }),
        }
    }
    let text = format!("# written by the last crater command to finish in this folder; the next one removes what it does not write\n{}\n", now.join("\n"));
    write_atomic(&path, text.as_bytes())?;
    Ok(removed)
}

/// The summary as an aligned two-column table.
pub fn summary_table(s: &Summary) -> String {
    let mut rows: Vec<(&str, String)> = vec![
        ("scene", s.scene.clone()),
        ("metal", s.metal.clone()),
        ("speed", format!("{} m/s", s.speed_m_s)),
        ("B = rho v^2 / H", format!("{:.3}", s.b)),
        ("ball particles", format!("{} (requested {})", s.ball_particles, s.ball_particles_requested)),
        ("plate particles", format!("{}", s.plate_particles)),
        ("ball diameter d", format!("{} mm", s.ball_diameter_mm)),
        ("a (bond length)", format!("{:.5} mm", s.a_mm)),
        (
            "E (binding energy)",
            match s.kappa {
                Some(k) => format!("{:.4e} J (kappa = {k})", s.energy_j),
                None => format!("{:.4e} J", s.energy_j),
            },
        ),
        ("m (particle mass)", format!("{:.4e} kg", s.mass_kg)),
        ("tau = a sqrt(m/E)", format!("{:.4} µs", s.tau_us)),
    ];
    if let Some(t) = &s.two_metals {
        // Two metals: the plate's E and m above are the units; the ball's in them.
        let at = rows.iter().position(|r| r.0 == "metal").map_or(0, |i| i + 1);
        rows[at - 1].0 = "ball metal";
        rows.insert(at, ("plate metal", t.target_metal.clone()));
        rows.insert(
            at + 3,
            (
                "B_t = rho_t v^2 / H_t",
                format!("{:.3} (the plate's; B is the ball's rho over the plate's H)", t.b_target),
            ),
        );
        let pos = rows.iter().position(|r| r.0 == "tau = a sqrt(m/E)").map_or(rows.len(), |i| i + 1);
        rows.insert(
            pos,
            (
                "ball / plate",
                format!(
                    "rho {:.4}, H {:.4}; ball particle {:.4e} kg, E {:.4e} J; ball-plate E {:.4e} J ({} mixing, {:.4} E)",
                    t.density_ratio,
                    t.hardness_ratio,
                    t.ball_mass_kg,
                    t.ball_energy_j,
                    t.cross_energy_j,
                    t.mixing,
                    t.cross_energy_ratio
                ),
            ),
        );
    }
    rows.extend([
        ("potential", format!("LJ 12-6, {}, cutoff {} a", s.potential, s.cutoff_a)),
        ("time step", format!("{} ({} integrator state)", s.time_step, s.precision)),
        ("steps", format!("{}", s.steps)),
        ("simulated time", format!("{:.3} µs", s.simulated_us)),
        ("stopped by", format!("{:?}{}", s.stop_reason, if s.settled { " (depth settled)" } else { "" })),
        ("final depth h", format!("{:.3} mm", s.depth_mm)),
        (
            "h/d",
            match &s.replicas {
                Some(r) if r.replicas > 1 => format!(
                    "{:.4} ± {:.4} (mean ± standard error of {} replicas; std {:.4}; {} settled)",
                    r.h_over_d_mean,
                    r.h_over_d_stderr.unwrap_or(0.0),
                    r.replicas,
                    r.h_over_d_std.unwrap_or(0.0),
                    r.replicas_settled
                ),
                _ => format!("{:.4}", s.h_over_d),
            },
        ),
        (
            "projectile front",
            match &s.replicas {
                Some(r) if r.replicas > 1 => {
                    format!(
                        "{:.3} mm ({:.4} ± {:.4} d)",
                        s.front_mm,
                        r.front_over_d_mean,
                        r.front_over_d_stderr.unwrap_or(0.0)
                    )
                }
                _ => format!("{:.3} mm ({:.4} d)", s.front_mm, s.front_over_d),
            },
        ),
        (
            "deepest (transient)",
            format!("{:.3} mm (h/d {:.4}) at {:.1} µs", s.max_depth_mm, s.max_h_over_d, s.max_depth_us),
        ),
        ("escaped particles", format!("{}", s.escaped)),
        ("wall time", format!("{:.2} s", s.wall_s)),
        ("particle-steps/s", format!("{:.3e}", s.particle_steps_per_s)),
        ("GPU memory", crate::sim::plan::human_bytes(s.gpu_bytes)),
        ("adapter", s.adapter.clone()),
        ("effects", if s.effects.is_empty() { "none".into() } else { s.effects.join(", ") }),
    ]);
    if let (Some(shape), Some(l)) = (&s.shape, s.length_diameters) {
        let at = rows.iter().position(|(k, _)| *k == "ball diameter d").map_or(rows.len(), |i| i + 1);
        rows.insert(at, ("projectile shape", format!("{shape}, length L = {} d", l)));
    }
    if let Some(hl) = s.h_over_l {
        let at = rows.iter().position(|(k, _)| *k == "h/d").map_or(rows.len(), |i| i + 1);
        rows.insert(at, ("h/L", format!("{hl:.4}")));
    }
    rows.extend(oblique_rows(s));
    for e in s.effects.iter().filter_map(|name| crate::sim::effects::named(name)) {
        rows.extend(e.descriptor().summary_rows(s));
    }
    let w = rows.iter().map(|r| r.0.len()).max().unwrap_or(0);
    let mut t = String::new();
    for (k, v) in rows {
        t += &format!("  {k:<w$}  {v}\n");
    }
    t
}

/// The summary table's lines for the angle, the floor map and the ricochet (with their
/// standard errors over replicas).
fn oblique_rows(s: &Summary) -> Vec<(&'static str, String)> {
    let r = s.replicas.as_ref();
    let pm = |v: f64, e: Option<f64>| match e {
        Some(e) => format!("{v:.3} ± {e:.3}"),
        None => format!("{v:.3}"),
    };
    let mut rows = Vec::new();
    if let Some(a) = s.angle_deg {
        rows.push(("angle of incidence", format!("{a}° from the normal")));
    }
    if s.depth_probe.is_some() {
        rows.push(("depth probe", "floor map (the deepest column on the plate)".to_string()));
    }
    if let (Some(l), Some(w)) = (s.crater_length_d, s.crater_width_d) {
        rows.push((
            "crater length x width",
            format!(
                "{} d x {} d",
                pm(l, r.and_then(|r| r.crater_length_d_stderr)),
                pm(w, r.and_then(|r| r.crater_width_d_stderr))
            ),
        ));
    }
    if let Some(a) = s.axis_h_over_d {
        rows.push((
            "axial column's h/d",
            format!("{} (the last sample's, raw)", pm(a, r.and_then(|r| r.axis_h_over_d_stderr))),
        ));
    }
    if let Some([x, y]) = s.deepest_at_d {
        rows.push(("deepest point at", format!("x {x:+.3} d, y {y:+.3} d from the centre")));
    }
    if let (Some(m), Some(p)) = (s.ricochet_mass_fraction, s.ricochet_momentum_fraction) {
        rows.push((
            "ricochet",
            format!(
                "{} of the mass, {} of the momentum",
                pm(m, r.and_then(|r| r.ricochet_mass_fraction_stderr)),
                pm(p, r.and_then(|r| r.ricochet_momentum_fraction_stderr))
            ),
        ));
    }
    rows
}
