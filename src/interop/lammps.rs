//! LAMMPS: a scene as a data file and an input deck in `units lj` with crater's reduced units
//! (length a, energy E, mass m, time tau = a sqrt(m/E)), and LAMMPS text dumps read back.
//!
//! Atom types of an exported deck: 1 plate, 2 ball, 3 the fixed base (with `fixed_base`), then
//! one type per bin of the absorbing layer (with `absorbing_boundary`). The same types in a
//! hand-written deck (plate 1, ball 2) are what `crater analyze` expects by default.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::scene::{Effect, Potential, Scene, StopRule};
use crate::sim::effects::{absorbing, fixed_base};
use crate::sim::params::flags;
use crate::sim::setup::{Setup, StepPolicy};

pub const TYPE_PLATE: u32 = 1;
pub const TYPE_BALL: u32 = 2;
pub const TYPE_BASE: u32 = 3;
/// Bins of the absorbing layer (each a `fix viscous` of its own).
pub const LAYER_BINS: usize = 8;

/// The file names of an exported deck.
pub const DATA_FILE: &str = "data.lmp";
pub const DECK_FILE: &str = "in.crater.lmp";
pub const DUMP_FILE: &str = "dump.lammpstrj";

/// sigma of the 12-6 potential whose minimum is at 1 a: 2^(-1/6) a.
pub fn sigma() -> f64 {
    2f64.powf(-1.0 / 6.0)
}

/// One replica's deck: the data file and the input deck's text.
pub struct Deck {
    pub data: String,
    pub input: String,
}

/// Each particle's type and, for the layer's types, the drag rate (1/tau) of its `fix viscous`.
pub(crate) fn atom_types(setup: &Setup) -> (Vec<u32>, Vec<(u32, f64, usize)>) {
    let sys = &setup.system;
    let held: std::collections::HashSet<u32> = if sys.has_effect(Effect::FixedBase) {
        fixed_base::held(sys).into_iter().collect()
    } else {
        Default::default()
    };
    let absorb = sys.has_effect(Effect::AbsorbingBoundary).then(|| absorbing::params(sys));
    let first_layer = TYPE_BASE + 1;
    let mut types = Vec::with_capacity(sys.n());
    // Per layer bin: the sum of the rates of its particles and their count.
    let mut bins = [(0.0f64, 0usize); LAYER_BINS];
    for (i, p) in sys.pos.iter().enumerate() {
        let f = p[3] as u32;
        let t = if f & flags::BALL != 0 {
            TYPE_BALL
        } else if held.contains(&(i as u32)) {
            TYPE_BASE
        } else if let Some(a) = &absorb {
            let rate = absorbing::rate_at(a, p[0] as f64, p[1] as f64, p[2] as f64);
            if rate > 0.0 {
                // The bin of s, the depth into the layer (rate = max_rate s^power).
                let s = (rate / a.max_rate as f64).powf(1.0 / a.power as f64);
                let b = ((s * LAYER_BINS as f64).ceil() as usize).clamp(1, LAYER_BINS) - 1;
                bins[b].0 += rate;
                bins[b].1 += 1;
                first_layer + b as u32
            } else {
                TYPE_PLATE
            }
        } else {
            TYPE_PLATE
        };
        types.push(t);
    }
    let layers = bins
        .iter()
        .enumerate()
        .filter(|(_, (_, n))| *n > 0)
        .map(|(b, (sum, n))| (first_layer + b as u32, sum / *n as f64, *n))
        .collect();
    (types, layers)
}

/// Frames per settle window in an adaptive-step deck's dump: `crater analyze` applies the
/// settled rule (a running median over the frames, flat over a window) to the frames, so a
/// window needs several; more only costs LAMMPS time in text output.
pub const DUMP_FRAMES_PER_WINDOW: f64 = 16.0;

/// The dump interval of an adaptive-step deck, τ: the scene's settle window (its
/// `settle_window_us`, else [`crate::run::DEFAULT_SETTLE_TRANSITS`] ball transits) over
/// [`DUMP_FRAMES_PER_WINDOW`].
pub fn default_dump_every_tau(scene: &Scene, setup: &Setup) -> f64 {
    let transit = setup.info.ball_diameter / setup.info.speed;
    let window = match scene.run.stop {
        StopRule::Settled { window_us: Some(w), .. } => setup.units.from_us(w),
        _ => crate::run::DEFAULT_SETTLE_TRANSITS * transit,
    };
    window / DUMP_FRAMES_PER_WINDOW
}

/// The data file and the deck of one replica of `scene` (its set-up `setup`), to be run in the
/// folder they are written to. `dump_every_us`: the dump's interval (default: every
/// `measure.sample_every` steps with a fixed step, so that its frames fall on crater's samples;
/// [`default_dump_every_tau`] with the adaptive step).
pub fn deck(scene: &Scene, setup: &Setup, replica: u32, dump_every_us: Option<f64>) -> Deck {
    let (types, layers) = atom_types(setup);
    let data = data_file(scene, setup, replica, &types);
    let mut d = String::new();
    deck_header(&mut d, scene, setup, replica, layers.len());
    deck_commands(&mut d, scene, setup, &layers, dump_every_us);
    Deck { data, input: d }
}

/// The data file: the box, the masses, each atom's type, start position and velocity.
fn data_file(scene: &Scene, setup: &Setup, replica: u32, types: &[u32]) -> String {
    let sys = &setup.system;
    let n_types = TYPE_BASE + LAYER_BINS as u32;
    let g = &sys.grid;
    // The box is crater's grid interior: a particle that reaches the grid's outer shell is
    // escaped in crater (it flies free and takes part in no force); LAMMPS loses an atom that
    // leaves a fixed boundary (`boundary f f f`, `thermo_modify lost ignore`), and crater
    // analyze counts a lost atom as escaped.
    let lo = |k: usize| g.origin[k] + g.cell;
    let hi = |k: usize| g.origin[k] + (g.dims[k] as f64 - 1.0) * g.cell;
    let mut data = String::new();
    let _ = writeln!(
        data,
        "LAMMPS data file: crater scene `{}`, replica {replica} (crater's reduced units: length a, energy E, mass m)\n",
        scene.name
    );
    let _ = writeln!(data, "{} atoms\n{n_types} atom types\n", sys.n());
    let _ = writeln!(data, "{} {} xlo xhi\n{} {} ylo yhi\n{} {} zlo zhi\n", lo(0), hi(0), lo(1), hi(1), lo(2), hi(2));
    let _ = writeln!(data, "Masses\n");
    for t in 1..=n_types {
        match sys.ball_material {
            Some(b) if t == TYPE_BALL => {
                let _ = writeln!(data, "{t} {:?}", b.mass);
            }
            _ => {
                let _ = writeln!(data, "{t} 1.0");
            }
        }
    }
    let _ = writeln!(data, "\nAtoms # atomic\n");
    for (i, p) in sys.pos.iter().enumerate() {
        // f32 values printed as the f64 they are: LAMMPS reads crater's exact start.
        let _ = writeln!(data, "{} {} {} {} {}", i + 1, types[i], p[0] as f64, p[1] as f64, p[2] as f64);
    }
    let _ = writeln!(data, "\nVelocities\n");
    for (i, v) in sys.vel.iter().enumerate() {
        let _ = writeln!(data, "{} {} {} {}", i + 1, v[0] as f64, v[1] as f64, v[2] as f64);
    }
    data
}

/// The deck's comment header: units, the scene, how to run it, what differs from crater.
fn deck_header(d: &mut String, scene: &Scene, setup: &Setup, replica: u32, n_layers: usize) {
    let u = &setup.units;
    let n_types = TYPE_BASE + LAYER_BINS as u32;
    let _ = writeln!(
        d,
        "# crater scene `{}` ({}), replica {replica}, exported for LAMMPS by crater {}.",
        scene.name,
        scene.description,
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(d, "#");
    let _ = writeln!(
        d,
        "# Units: `units lj` with crater's reduced units. Length a = {:.6e} mm (the LJ minimum;",
        u.a_m * 1e3
    );
    let _ = writeln!(
        d,
        "#   sigma = 2^(-1/6) a), energy E = {:.6e} J (epsilon), mass m = {:.6e} kg (one particle),",
        u.energy_j, u.mass_kg
    );
    let _ = writeln!(
        d,
        "#   time tau = a sqrt(m/E) = {:.6e} us, speed a/tau = {:.6e} m/s.",
        u.tau_s * 1e6,
        u.speed_unit_m_s()
    );
    let _ = writeln!(
        d,
        "# {}: {} particles, d = {:.4} a, {} m/s = {:.6} a/tau; plate: {} particles.",
        match scene.projectile.shape {
            crate::scene::Shape::Sphere => "Ball".to_string(),
            crate::scene::Shape::Cylinder { length_diameters } => {
                format!("Rod (cylinder, L = {length_diameters} d = {:.4} a)", setup.info.projectile_length)
            }
        },
        setup.info.ball_particles,
        setup.info.ball_diameter,
        scene.projectile.speed_m_s,
        setup.info.speed,
        setup.info.plate_particles
    );
    let _ = writeln!(d, "# Atom types: 1 plate, 2 ball, 3 fixed base, 4-{} the absorbing layer's bins.", n_types);
    if let Some(b) = setup.system.ball_material {
        let _ = writeln!(
            d,
            "# Two metals: ball {} into plate {}. The units are the plate's; the ball's type has mass",
            scene.projectile.metal.name, scene.target.metal.name
        );
        let _ = writeln!(
            d,
            "#   {:.6} m and bond energy {:.6} E, ball-plate pairs {:.6} E ({} mixing).",
            b.mass,
            b.energy,
            b.cross_energy,
            scene.model.mixing_rule().name()
        );
    }
    let _ = writeln!(d, "#");
    let _ = writeln!(d, "# Run it in this folder, on one machine or many; with LAMMPS's OPENMP package, on 2 cores:");
    let _ = writeln!(d, "#   lmp -sf omp -pk omp 2 -in {DECK_FILE}");
    let _ = writeln!(d, "#   mpirun -np 4 lmp -in {DECK_FILE}");
    let _ = writeln!(d, "# and read its dump back with crater's depth probe:");
    let _ = writeln!(d, "#   crater analyze {DUMP_FILE} --scene SCENE.toml --out DIR");
    let _ = writeln!(d, "#");
    let _ = writeln!(
        d,
        "# Differences from crater's own run: the absorbing layer is {} `fix viscous` groups assigned",
        n_layers
    );
    let _ = writeln!(d, "# from the start positions (crater damps by the current position, exp(-rate tau) per step);");
    let _ = writeln!(d, "# `fix dt/reset` sets the next step from this one's motion (crater from the step's start);");
    let _ = writeln!(d, "# the box is crater's grid interior, and an atom that leaves it is dropped (crater marks it");
    let _ = writeln!(d, "# escaped: it flies free, takes part in no force and no longer bounds the step);");
    let _ =
        writeln!(d, "# the run ends at end_us (crater's stop = \"settled\" is applied afterwards by crater analyze).");
    let _ = writeln!(d);
}

/// The deck's commands: the model, the groups and fixes, the step, thermo, the dump, the end.
fn deck_commands(
    d: &mut String,
    scene: &Scene,
    setup: &Setup,
    layers: &[(u32, f64, usize)],
    dump_every_us: Option<f64>,
) {
    let sys = &setup.system;
    let u = &setup.units;
    let (tau, adaptive) = match sys.step {
        StepPolicy::Fixed { tau } => (tau, None),
        StepPolicy::Adaptive { max_displacement, tau_cap } => (tau_cap, Some(max_displacement)),
    };
    let end_tau = scene.run.end_us.map(|us| u.from_us(us));
    let _ = writeln!(d, "units        lj\natom_style   atomic\nboundary     f f f\natom_modify  map array");
    let _ = writeln!(d, "read_data    {DATA_FILE}");
    let _ = writeln!(d, "pair_style   lj/cut {}", sys.cutoff);
    let _ = writeln!(d, "pair_coeff   * * 1.0 {:.16}", sigma());
    if let Some(b) = sys.ball_material {
        // Two metals: every pair with the ball's type has the cross energy, ball-ball its own.
        let _ = writeln!(d, "pair_coeff   1 {TYPE_BALL} {:?} {:.16}", b.cross_energy, sigma());
        let _ = writeln!(d, "pair_coeff   {TYPE_BALL} * {:?} {:.16}", b.cross_energy, sigma());
        let _ = writeln!(d, "pair_coeff   {TYPE_BALL} {TYPE_BALL} {:?} {:.16}", b.energy, sigma());
    }
    let _ =
        writeln!(d, "pair_modify  shift {}", if matches!(sys.potential, Potential::Shifted) { "yes" } else { "no" });
    let _ = writeln!(d, "neighbor     0.3 bin\nneigh_modify every 1 delay 0 check yes");
    let _ = writeln!(d, "group        ball type {TYPE_BALL}");
    let _ = writeln!(d, "group        base type {TYPE_BASE}");
    let _ = writeln!(d, "group        mobile subtract all base");
    let _ = writeln!(d, "fix          integrate mobile nve");
    for (t, rate, n) in layers {
        let _ = writeln!(d, "group        layer{t} type {t}");
        let _ = writeln!(d, "fix          drag{t} layer{t} viscous {rate:.9e}    # {n} particles, mean rate of crater's profile over the bin");
    }
    let _ = writeln!(d, "timestep     {tau:.9e}");
    if let Some(x) = adaptive {
        let _ = writeln!(d, "fix          adapt all dt/reset 1 NULL {tau:.9e} {x} units box");
    }
    let every = sys.sample_every.max(1);
    let _ = writeln!(d, "thermo_style custom step time dt pe ke etotal\nthermo       {}", every * 10);
    let _ = writeln!(d, "thermo_modify lost ignore    # an atom leaving crater's grid is escaped: LAMMPS drops it");
    // Positions (what crater analyze reads) and each type's chemical symbol, for OVITO and ASE;
    // velocities too where the scene measures the ricochet (at an angle, or with the floor map).
    if crate::run::measures_ricochet(scene, setup) {
        let _ = writeln!(
            d,
            "dump         frames all custom {every} {DUMP_FILE} id type element x y z vx vy vz    # velocities: for the ricochet"
        );
    } else {
        let _ = writeln!(d, "dump         frames all custom {every} {DUMP_FILE} id type element x y z");
    }
    let elements: Vec<&str> = (1..=TYPE_BASE + LAYER_BINS as u32)
        .map(|t| if t == TYPE_BALL { setup.info.species[1] } else { setup.info.species[0] })
        .collect();
    let _ = writeln!(d, "dump_modify  frames sort id time yes format float %.9g element {}", elements.join(" "));
    let dump_tau = match (dump_every_us, adaptive) {
        (Some(us), _) => Some(u.from_us(us)),
        (None, Some(_)) => Some(default_dump_every_tau(scene, setup)),
        (None, None) => None,
    };
    if let Some(t) = dump_tau {
        let _ = writeln!(
            d,
            "dump_modify  frames every/time {t:.9e}    # {:.4} us: what crater analyze needs of the settle window",
            u.time_us(t)
        );
    }
    if let Some(t) = end_tau {
        let _ = writeln!(d, "variable     t equal time");
        let _ = writeln!(
            d,
            "fix          stop all halt {every} v_t >= {t:.9e} error continue    # end_us = {}",
            scene.run.end_us.unwrap_or(0.0)
        );
    }
    if matches!(scene.run.stop, StopRule::Settled { .. }) {
        let _ = writeln!(
            d,
            "# stop = \"settled\": this deck runs to end_us or max_steps; crater analyze finds the plateau."
        );
    }
    let _ = writeln!(d, "run          {}", scene.run.max_steps);
}

/// Writes the decks of every replica of `scene` under `dir` (the folder itself for one
/// replica, `replicas/NN/` for several); returns the folders.
pub fn export(scene: &Scene, dir: &Path, dump_every_us: Option<f64>) -> Result<Vec<PathBuf>> {
    let n = scene.run.replicas.max(1);
    let mut out = Vec::new();
    for k in 0..n {
        let setup = crate::sim::setup::build_replica(scene, k)?;
        let d = if n > 1 { crate::statistics::replica_dir(dir, k) } else { dir.to_path_buf() };
        let deck = deck(scene, &setup, k, dump_every_us);
        crate::files::write_atomic(&d.join(DATA_FILE), deck.data.as_bytes())?;
        crate::files::write_atomic(&d.join(DECK_FILE), deck.input.as_bytes())?;
        out.push(d);
    }
    Ok(out)
}

/// The plate's and the ball's masses and bond energies an exported deck gives its types 1 and
/// `ball_type` (data.lmp's `Masses`, in.crater.lmp's `pair_coeff` lines), in the deck's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DeckMaterials {
    /// Plate, ball.
    pub mass: [f64; 2],
    /// Plate-plate, plate-ball, ball-ball, each as the deck's `pair_coeff` lines leave it
    /// (`None` where they set none, all `None` without a deck file beside the data file or
    /// with a `pair_coeff` line whose types or energy are not plain numbers, such as a
    /// hand-written deck's variables).
    pub energy: [Option<f64>; 3],
}

/// How much of a data file is read for its `Masses` (they come before `Atoms`).
const DATA_HEAD_BYTES: u64 = 1 << 20;

/// The materials of the exported deck in `dir`, if it holds a data file ([`DATA_FILE`]);
/// `None` without one. A data file without masses for both types is an input error naming
/// the file (and the line of a malformed `Masses` entry).
pub fn read_deck_materials(dir: &Path, ball_type: u32) -> Result<Option<DeckMaterials>> {
    use std::io::Read as _;
    let data = dir.join(DATA_FILE);
    if !data.is_file() {
        return Ok(None);
    }
    let (file, _) = crate::files::open_input(&data, "LAMMPS data file")?;
    let mut head = Vec::new();
    file.take(DATA_HEAD_BYTES)
        .read_to_end(&mut head)
        .map_err(|e| Error::Input(format!("{}: cannot read the LAMMPS data file: {e}", data.display())))?;
    let head = String::from_utf8_lossy(&head);
    let mut masses = std::collections::HashMap::new();
    let mut in_masses = false;
    for (k, line) in head.lines().enumerate() {
        let t = line.split('#').next().unwrap_or("").trim();
        if t.is_empty() {
            continue;
        }
        if t == "Masses" {
            in_masses = true;
            continue;
        }
        if in_masses {
            let w: Vec<&str> = t.split_whitespace().collect();
            match (w.len(), w.first().and_then(|x| x.parse::<u32>().ok()), w.get(1).and_then(|x| x.parse::<f64>().ok()))
            {
                (2, Some(ty), Some(m)) if m.is_finite() && m > 0.0 => {
                    masses.insert(ty, m);
                }
                _ if t.chars().next().is_some_and(|c| c.is_ascii_alphabetic()) => break,
                _ => return Err(bad(&data, k + 1, format!("expected `TYPE MASS` in the Masses section, found {t:?}"))),
            }
        }
    }
    let mass = |ty: u32| {
        masses.get(&ty).copied().ok_or_else(|| {
            Error::Input(format!("{}: no mass for atom type {ty} in its Masses section", data.display()))
        })
    };
    let mass = [mass(TYPE_PLATE)?, mass(ball_type)?];
    let deck = dir.join(DECK_FILE);
    let energy = if deck.is_file() { deck_energies(&deck, ball_type)? } else { [None; 3] };
    Ok(Some(DeckMaterials { mass, energy }))
}

/// The bond energies of types 1-1, 1-`ball`, `ball`-`ball` after a deck's `pair_coeff` lines,
/// in order (wildcards `*`, `n*`, `*n`, `n*m` as LAMMPS reads them); all `None` when a line's
/// types or energy are not plain numbers (the deck is then not checked).
fn deck_energies(deck: &Path, ball: u32) -> Result<[Option<f64>; 3]> {
    let text = crate::files::read_text(deck, "LAMMPS input deck", crate::files::SCENE_MAX_BYTES)?;
    let covers = |range: &str, t: u32| -> Option<bool> {
        let (lo, hi) = match range.split_once('*') {
            None => {
                let n = range.parse::<u32>().ok()?;
                (n, n)
            }
            Some((a, b)) => {
                (if a.is_empty() { 1 } else { a.parse().ok()? }, if b.is_empty() { u32::MAX } else { b.parse().ok()? })
            }
        };
        Some(lo <= t && t <= hi)
    };
    let mut e = [None; 3];
    for line in text.lines() {
        let w: Vec<&str> = line.split('#').next().unwrap_or("").split_whitespace().collect();
        if w.first() != Some(&"pair_coeff") {
            continue;
        }
        let Some(eps) = w.get(3).and_then(|x| x.parse::<f64>().ok()) else {
            return Ok([None; 3]);
        };
        for (slot, (i, j)) in [(TYPE_PLATE, TYPE_PLATE), (TYPE_PLATE, ball), (ball, ball)].into_iter().enumerate() {
            let hit = |a: u32, b: u32| Some(covers(w[1], a)? && covers(w[2], b)?);
            match (hit(i, j), hit(j, i)) {
                (Some(x), Some(y)) => {
                    if x || y {
                        e[slot] = Some(eps);
                    }
                }
                _ => return Ok([None; 3]),
            }
        }
    }
    Ok(e)
}

/// One frame of a LAMMPS text dump, atoms sorted by id.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    pub timestep: u64,
    /// `ITEM: TIME` when the dump has it (`dump_modify time yes`).
    pub time: Option<f64>,
    pub ids: Vec<u64>,
    pub types: Vec<u32>,
    pub pos: Vec<[f64; 3]>,
    pub vel: Option<Vec<[f64; 3]>>,
}

fn bad(path: &Path, line: usize, message: String) -> Error {
    Error::Input(format!("{}:{line}: {message}", path.display()))
}

/// Reads every frame of a LAMMPS text dump (`dump custom` with at least `id type x y z`, or
/// the scaled `xs ys zs`; `vx vy vz` if present). For long dumps, [`DumpReader`] gives one
/// frame at a time.
pub fn read_dump(path: &Path) -> Result<Vec<Frame>> {
    let mut r = DumpReader::open(path)?;
    let mut frames = Vec::new();
    while let Some(f) = r.next_frame()? {
        frames.push(f);
    }
    Ok(frames)
}

impl Iterator for DumpReader {
    type Item = Result<Frame>;
    /// The frames, then None; an error ends the iteration.
    fn next(&mut self) -> Option<Result<Frame>> {
        if self.frames == usize::MAX {
            return None;
        }
        match self.next_frame() {
            Ok(Some(f)) => Some(Ok(f)),
            Ok(None) => None,
            Err(e) => {
                self.frames = usize::MAX;
                Some(Err(e))
            }
        }
    }
}

/// The frames of one run, streamed: a dump file, or a folder of dumps (`*.lammpstrj`, as
/// `crater run --dump-every-us` writes them, one frame each) in name order.
pub fn run_frames(path: &Path) -> Result<Box<dyn Iterator<Item = Result<Frame>>>> {
    let meta =
        std::fs::metadata(path).map_err(|e| Error::Input(format!("{}: cannot read the dump: {e}", path.display())))?;
    if !meta.is_dir() {
        return Ok(Box::new(DumpReader::open(path)?));
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| Error::Input(format!("{}: cannot read the folder: {e}", path.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "lammpstrj"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::Input(format!("{}: a folder without .lammpstrj dumps", path.display())));
    }
    Ok(Box::new(files.into_iter().flat_map(|f| -> Box<dyn Iterator<Item = Result<Frame>>> {
        match DumpReader::open(&f) {
            Ok(r) => Box::new(r),
            Err(e) => Box::new(std::iter::once(Err(e))),
        }
    })))
}

/// [`read_dump`] for text in memory; `path` names it in errors.
pub fn parse_dump(text: &str, path: &Path) -> Result<Vec<Frame>> {
    let mut r = DumpReader::new(Box::new(std::io::Cursor::new(text.as_bytes().to_vec())), path);
    let mut frames = Vec::new();
    while let Some(f) = r.next_frame()? {
        frames.push(f);
    }
    Ok(frames)
}

/// A LAMMPS text dump read frame by frame: only the frame being parsed is in memory, and no
/// line longer than [`crate::files::DUMP_LINE_MAX_BYTES`] is read, so a file of any size (or
/// one that is not a dump at all) is refused or read within bounded memory. The file must be
/// a regular file ([`crate::files::open_input`]).
pub struct DumpReader {
    input: Box<dyn std::io::BufRead>,
    path: PathBuf,
    /// 1-based number of the last line read.
    line: usize,
    /// A line read ahead (its number and text).
    peeked: Option<(usize, String)>,
    frames: usize,
    buf: Vec<u8>,
    /// The value of the last `ITEM: UNITS` (`lj`, or `crater_mm` in crater's dumps in mm).
    units: Option<String>,
}

impl DumpReader {
    pub fn open(path: &Path) -> Result<Self> {
        let (file, _) = crate::files::open_input(path, "dump")?;
        Ok(Self::new(Box::new(std::io::BufReader::with_capacity(1 << 16, file)), path))
    }

    pub fn new(input: Box<dyn std::io::BufRead>, path: &Path) -> Self {
        DumpReader { input, path: path.to_path_buf(), line: 0, peeked: None, frames: 0, buf: Vec::new(), units: None }
    }

    fn bad(&self, line: usize, message: String) -> Error {
        bad(&self.path, line, message)
    }

    /// The unit style of the last frame read (`ITEM: UNITS`), if the dump gives one.
    pub fn units(&self) -> Option<&str> {
        self.units.as_deref()
    }

    /// The next line (its number and text, without the newline), or None at the end.
    fn next_line(&mut self) -> Result<Option<(usize, String)>> {
        if let Some(p) = self.peeked.take() {
            return Ok(Some(p));
        }
        use std::io::{BufRead, Read};
        self.buf.clear();
        let max = crate::files::DUMP_LINE_MAX_BYTES;
        let n = (&mut self.input)
            .take(max as u64 + 1)
            .read_until(b'\n', &mut self.buf)
            .map_err(|e| Error::Input(format!("{}: cannot read the dump: {e}", self.path.display())))?;
        if n == 0 {
            return Ok(None);
        }
        self.line += 1;
        if self.buf.len() > max && self.buf.last() != Some(&b'\n') {
            return Err(self.bad(self.line, format!("a line longer than {max} bytes: not a LAMMPS text dump")));
        }
        let text = std::str::from_utf8(&self.buf)
            .map_err(|_| self.bad(self.line, "the line is not UTF-8 text: not a LAMMPS text dump".into()))?;
        Ok(Some((self.line, text.trim_end_matches(['\n', '\r']).to_string())))
    }

    fn expect_line(&mut self, what: &str) -> Result<(usize, String)> {
        let at = self.line + 1;
        self.next_line()?.ok_or_else(|| bad(&self.path, at, format!("expected {what}")))
    }

    fn next_number(&mut self, what: &str) -> Result<f64> {
        let (n, l) = self.expect_line(what)?;
        l.split_whitespace()
            .next()
            .and_then(|w| w.parse::<f64>().ok())
            .ok_or_else(|| self.bad(n, format!("expected {what}")))
    }

    /// The next frame, or None after the last; a dump with no frame at all is refused.
    pub fn next_frame(&mut self) -> Result<Option<Frame>> {
        let (first_line, first) = loop {
            match self.next_line()? {
                None if self.frames == 0 => return Err(self.bad(1, "no frames".into())),
                None => return Ok(None),
                Some((_, l)) if l.trim().is_empty() => continue,
                Some(l) => break l,
            }
        };
        if !first.trim().starts_with("ITEM:") {
            return Err(self.bad(first_line, format!("expected `ITEM: TIMESTEP`, found `{}`", first.trim())));
        }
        self.peeked = Some((first_line, first));
        let mut timestep = None;
        let mut time = None;
        let mut box_lo = [0.0f64; 3];
        let mut box_len = [1.0f64; 3];
        let mut n = None;
        // Header items (TIME comes before TIMESTEP in LAMMPS's own dumps) up to ATOMS.
        let (atoms_line, atoms) = loop {
            let (ln, l) = self
                .next_line()?
                .ok_or_else(|| bad(&self.path, self.line + 1, "the frame ends before `ITEM: ATOMS`".into()))?;
            let l = l.trim().to_string();
            if l == "ITEM: TIMESTEP" {
                timestep = Some(self.next_number("the timestep")? as u64);
            } else if l == "ITEM: TIME" {
                time = Some(self.next_number("the time")?);
            } else if l == "ITEM: NUMBER OF ATOMS" {
                let v = self.next_number("the number of atoms")?;
                if !(0.0..4.0e9).contains(&v) {
                    return Err(self.bad(self.line, format!("{v} atoms is out of range")));
                }
                n = Some(v as usize);
            } else if l.starts_with("ITEM: BOX BOUNDS") {
                for k in 0..3 {
                    let (bn, bl) = self.expect_line("the box bounds `lo hi`")?;
                    let w: Vec<f64> = bl.split_whitespace().filter_map(|w| w.parse().ok()).collect();
                    if w.len() < 2 {
                        return Err(self.bad(bn, "expected the box bounds `lo hi`".into()));
                    }
                    box_lo[k] = w[0];
                    box_len[k] = w[1] - w[0];
                }
            } else if l.starts_with("ITEM: ATOMS") {
                break (ln, l);
            } else if l == "ITEM: UNITS" {
                let (_, v) = self.expect_line("the unit style")?;
                self.units = Some(v.trim().to_string());
            } else if l.starts_with("ITEM:") {
                // Another item: skip its value line.
                self.expect_line("the item's value")?;
            } else {
                return Err(self.bad(ln, format!("unexpected line `{l}`")));
            }
        };
        let n = n.ok_or_else(|| self.bad(atoms_line, "`ITEM: NUMBER OF ATOMS` missing before `ITEM: ATOMS`".into()))?;
        let timestep = timestep.ok_or_else(|| self.bad(first_line, "the frame has no `ITEM: TIMESTEP`".into()))?;
        let cols: Vec<&str> = atoms.split_whitespace().skip(2).collect();
        let col = |name: &str| cols.iter().position(|c| *c == name);
        let id_c = col("id").ok_or_else(|| self.bad(atoms_line, "the dump has no `id` column".into()))?;
        let type_c = col("type").ok_or_else(|| self.bad(atoms_line, "the dump has no `type` column".into()))?;
        let (xyz, scaled) = match (col("x"), col("y"), col("z"), col("xs"), col("ys"), col("zs")) {
            (Some(x), Some(y), Some(z), ..) => ([x, y, z], false),
            (.., Some(x), Some(y), Some(z)) => ([x, y, z], true),
            _ => return Err(self.bad(atoms_line, "the dump has no `x y z` (or `xs ys zs`) columns".into())),
        };
        let v_c = match (col("vx"), col("vy"), col("vz")) {
            (Some(a), Some(b), Some(c)) => Some([a, b, c]),
            _ => None,
        };
        // Grown as lines arrive, not reserved from the count a header claims.
        let mut rows: Vec<(u64, u32, [f64; 3], [f64; 3])> = Vec::with_capacity(n.min(1 << 16));
        for k in 0..n {
            let Some((line, text)) = self.next_line()? else {
                return Err(
                    self.bad(self.line, format!("the frame at timestep {timestep} has {k} of its {n} atom lines"))
                );
            };
            let w: Vec<&str> = text.split_whitespace().collect();
            let get = |c: usize| w.get(c).and_then(|s| s.parse::<f64>().ok()).filter(|x| x.is_finite());
            let id = get(id_c).ok_or_else(|| self.bad(line, "bad `id`".into()))? as u64;
            let ty = get(type_c).ok_or_else(|| self.bad(line, "bad `type`".into()))? as u32;
            let mut p = [0.0; 3];
            for a in 0..3 {
                let x = get(xyz[a]).ok_or_else(|| self.bad(line, "bad coordinate".into()))?;
                p[a] = if scaled { box_lo[a] + x * box_len[a] } else { x };
            }
            let mut v = [0.0; 3];
            if let Some(vc) = v_c {
                for a in 0..3 {
                    v[a] = get(vc[a]).ok_or_else(|| self.bad(line, "bad velocity".into()))?;
                }
            }
            rows.push((id, ty, p, v));
        }
        rows.sort_by_key(|r| r.0);
        self.frames += 1;
        Ok(Some(Frame {
            timestep,
            time,
            ids: rows.iter().map(|r| r.0).collect(),
            types: rows.iter().map(|r| r.1).collect(),
            pos: rows.iter().map(|r| r.2).collect(),
            vel: v_c.map(|_| rows.iter().map(|r| r.3).collect()),
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_deck_s_materials_are_read_back_and_hand_written_ones_tolerated() {
        let dir = std::env::temp_dir().join(format!("crater-deck-materials-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        assert_eq!(read_deck_materials(&dir, 2).unwrap(), None, "no data file: nothing to check");
        let data =
            "LAMMPS data file\n\n2 atom types\n\nMasses\n\n1 1.0\n2 2.5  # ball\n\nAtoms # atomic\n\n1 1 0 0 0\n";
        std::fs::write(dir.join(DATA_FILE), data).unwrap();
        let m = read_deck_materials(&dir, 2).unwrap().unwrap();
        assert_eq!((m.mass, m.energy), ([1.0, 2.5], [None; 3]));
        let deck =
            "pair_coeff   * * 1.0 0.89\npair_coeff 1 2 1.5 0.89\npair_coeff 2 * 1.5 0.89\npair_coeff 2 2 3.0 0.89\n";
        std::fs::write(dir.join(DECK_FILE), deck).unwrap();
        assert_eq!(read_deck_materials(&dir, 2).unwrap().unwrap().energy, [Some(1.0), Some(1.5), Some(3.0)]);
        // Variables (a hand-written deck): the energies are not checked.
        std::fs::write(dir.join(DECK_FILE), "pair_coeff * * ${eps} 1.0\n").unwrap();
        assert_eq!(read_deck_materials(&dir, 2).unwrap().unwrap().energy, [None; 3]);
        // A malformed mass, and a missing one, are refused naming the file.
        std::fs::write(dir.join(DATA_FILE), "Masses\n\n1 heavy\n").unwrap();
        let e = read_deck_materials(&dir, 2).unwrap_err().to_string();
        assert!(e.contains("data.lmp:3") && e.contains("TYPE MASS"), "{e}");
        std::fs::write(dir.join(DATA_FILE), "Masses\n\n1 1.0\n\nAtoms\n").unwrap();
        let e = read_deck_materials(&dir, 2).unwrap_err().to_string();
        assert!(e.contains("no mass for atom type 2"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_deck_drops_escaped_atoms_and_dumps_per_settle_window() {
        let text = "[projectile]\nmetal = \"copper\"\nparticles = 60\nspeed_m_s = 1046\n[run]\nend_us = 40\n";
        let scene = Scene::from_toml_str(text, "<inline>", &[]).unwrap();
        let st = crate::sim::setup::build(&scene).unwrap();
        let d = deck(&scene, &st, 0, None).input;
        assert!(d.contains("boundary     f f f") && d.contains("thermo_modify lost ignore"), "{d}");
        assert!(d.contains("fix          adapt all dt/reset 1 NULL"), "{d}");
        assert!(d.contains("custom 50 dump.lammpstrj id type element x y z\n"), "positions and elements: {d}");
        assert!(d.contains("element Cu Cu Cu Cu"), "each type's chemical symbol: {d}");
        // At an angle crater measures the ricochet, which needs the velocities.
        let angled = Scene::from_toml_str(&text.replace("1046\n", "1046\nangle_deg = 30\n"), "<inline>", &[]).unwrap();
        let a = deck(&angled, &crate::sim::setup::build(&angled).unwrap(), 0, None).input;
        assert!(a.contains(" id type element x y z vx vy vz "), "velocities for the ricochet: {a}");
        let every = default_dump_every_tau(&scene, &st);
        let window = crate::run::DEFAULT_SETTLE_TRANSITS * st.info.ball_diameter / st.info.speed;
        assert!((every * DUMP_FRAMES_PER_WINDOW - window).abs() < 1e-12 * window);
        assert!(d.contains(&format!("dump_modify  frames every/time {every:.9e}")), "{d}");
        // The box is the grid's interior: one cell in from the grid on every side.
        let g = &st.system.grid;
        let data = deck(&scene, &st, 0, None).data;
        let x = format!("{} {} xlo xhi", g.origin[0] + g.cell, g.origin[0] + (g.dims[0] as f64 - 1.0) * g.cell);
        assert!(data.contains(&x), "{x}");
        // A fixed step dumps every sample_every steps (on crater's samples); an interval given
        // in µs replaces either.
        let fixed = Scene::from_toml_str(text, "<inline>", &["integrator.kind=\"fixed\"".into()]).unwrap();
        let sf = crate::sim::setup::build(&fixed).unwrap();
        let d = deck(&fixed, &sf, 0, None).input;
        assert!(!d.contains("every/time") && !d.contains("fix          adapt"), "{d}");
        assert!(d.contains("fix          integrate mobile nve"), "{d}");
        let d = deck(&fixed, &sf, 0, Some(2.0)).input;
        assert!(d.contains(&format!("every/time {:.9e}", sf.units.from_us(2.0))), "{d}");
    }

    #[test]
    fn a_written_frame_parses_back_to_the_same_numbers() {
        use crate::interop::dump::{format_frame, DumpFormat, DumpUnits, Extra};
        // Flags in w: the first particle is ball, the second plate.
        let ball = crate::sim::params::flags::BALL as f32;
        let pos = vec![[0.1f32, -2.5, 3.0, ball], [1e-7, 4.25, -0.0625, 0.0]];
        let vel = vec![[0.0f32, 0.0, -22.5, 0.0], [1.5, -0.25, 0.0, 0.0]];
        let u = crate::units::Units { a_m: 1e-3, energy_j: 1.0, mass_kg: 1.0, tau_s: 1e-6, particle_volume_m3: 1e-9 };
        let sp = ["Cu", "Cu"];
        let mut text = format_frame(DumpFormat::Lammps, DumpUnits::A, &u, 0, 0.0, &pos, &vel, &Extra::default(), sp);
        text += &format_frame(DumpFormat::Lammps, DumpUnits::A, &u, 10, 0.37, &pos, &vel, &Extra::default(), sp);
        let f = parse_dump(&text, Path::new("t.lammpstrj")).unwrap();
        assert_eq!(f.len(), 2);
        assert_eq!((f[1].timestep, f[1].time), (10, Some(0.37)));
        let as64 = |v: &[[f32; 4]]| v.iter().map(|p| [p[0] as f64, p[1] as f64, p[2] as f64]).collect::<Vec<_>>();
        assert_eq!(f[0].pos, as64(&pos));
        assert_eq!(f[0].vel.as_ref().unwrap(), &as64(&vel));
        assert_eq!(f[0].types, vec![2, 1]);
    }

    #[test]
    fn lammps_own_order_scaled_coordinates_and_unsorted_ids_are_read() {
        let text = "ITEM: TIME\n0.5\nITEM: TIMESTEP\n7\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ss ss ss\n0 10\n0 10\n-5 5\nITEM: ATOMS id type xs ys zs\n2 1 0.5 0.5 0.5\n1 2 0.1 0.2 0.0\n";
        let f = parse_dump(text, Path::new("t")).unwrap();
        assert_eq!(f[0].ids, vec![1, 2]);
        assert_eq!(f[0].pos[0], [1.0, 2.0, -5.0]);
        assert_eq!(f[0].time, Some(0.5));
        assert!(f[0].vel.is_none());
    }

    #[test]
    fn a_malformed_dump_names_its_line() {
        for (text, want) in [
            ("", "no frames"),
            ("hello\n", ":1: expected `ITEM: TIMESTEP`"),
            (
                "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n2\nITEM: ATOMS id type x y z\n1 1 0 0 0\n",
                "has 1 of its 2 atom lines",
            ),
            ("ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id x y z\n1 0 0 0\n", "no `type` column"),
            (
                "ITEM: TIMESTEP\n1\nITEM: NUMBER OF ATOMS\n1\nITEM: ATOMS id type x y z\n1 1 0 nan 0\n",
                ":6: bad coordinate",
            ),
        ] {
            let e = parse_dump(text, Path::new("d.lammpstrj")).unwrap_err().to_string();
            assert!(e.contains(want) && e.starts_with("d.lammpstrj:"), "{e:?} lacks {want:?}");
        }
    }
}
