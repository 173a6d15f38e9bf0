//! Effects on demand: optional physics and diagnostics, each a self-contained unit (its WGSL
//! stages, its buffers, the stage it runs at and how often) that adds itself to the plan only
//! when the scene names it. An effect nobody named allocates nothing and dispatches nothing.
//!
//! Each unit is a [`Descriptor`]: its name and `[effect_params.NAME]` keys, a `register`
//! (buffers, passes, stages, read-backs, through [`plan::Builder`]), where its buffers start
//! with data an `init`, and where it records results a per-run [`Recorder`] that decodes its
//! read-backs into the depth samples, writes its own files and adds its summary keys. The one
//! table of built-in effects is [`Effect::ALL`]; its order is the plan's pass order. An effect
//! defined outside the crate joins with [`add`] before scenes are read.
//! This module owns no core buffer; it may read `pos`, `vel` and the probe's `surface_total`
//! and write only what its passes are documented to correct (`fixed_base`: `pos` and `vel` of
//! the held layers; `absorbing_boundary`: `vel` in the layer).

pub mod absorbing;
pub mod adaptive;
pub mod damage;
pub mod displacement;
pub mod ejecta;
pub mod energy;
pub mod fixed_base;
pub mod phases;
pub mod profile;
pub mod temperature;

use std::sync::RwLock;

use serde_json::value::RawValue;

use crate::error::{Error, Result};
pub use crate::record::Column;
use crate::record::{DepthSample, RunOutcome, Summary};
use crate::scene::Scene;
use crate::sim::buffers::Buf;
use crate::sim::depth::Depths;
use crate::sim::plan::Builder;
use crate::sim::setup::{Setup, System};
use crate::sim::{Sample, Simulation};

/// Effect parameters in reduced units (a, tau), resolved at set-up from the scene's
/// `[effect_params]` and the plate's geometry.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Config {
    /// Bottom layers of the plate held by `fixed_base`.
    pub fixed_layers: u32,
    /// The plate as carved: half width, bottom and top heights, a.
    pub plate_half_width: f64,
    pub plate_bottom: f64,
    pub plate_top: f64,
    /// Nearest-neighbour distance, a.
    pub nn: f64,
    /// Ball diameter, a.
    pub ball_diameter: f64,
    /// Absorbing layer: thickness, a, and the damping rate at the plate's faces, 1/tau.
    pub absorb_thickness: f64,
    pub absorb_rate: f64,
    /// Absorbing layer: the power of its profile (rate s^power).
    pub absorb_power: f64,
    /// A bond is broken beyond `damage_stretch` x its initial length.
    pub damage_stretch: f64,
    /// Crater profile: ring width and outer radius, a.
    pub ring_width: f64,
    pub profile_radius: f64,
    /// Ejecta: height above the surface, a.
    pub ejecta_height: f64,
    /// The parameters of effects added from outside the crate, by `NAME.key`, as the scene
    /// gave them (`scene::EffectParams::added`; their units are the effect's own).
    #[serde(skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub added: std::collections::BTreeMap<String, f64>,
}

impl Default for Config {
    /// For bare systems: the scene defaults with no plate geometry.
    fn default() -> Self {
        let p = crate::scene::EffectParams::default();
        Self {
            fixed_layers: p.fixed_base_layers,
            plate_half_width: 0.0,
            plate_bottom: 0.0,
            plate_top: 0.0,
            nn: crate::scene::schema::DEFAULT_GAMMA,
            ball_diameter: 0.0,
            absorb_thickness: 0.0,
            absorb_rate: 0.0,
            absorb_power: p.absorbing_power,
            damage_stretch: p.damage_stretch,
            ring_width: p.profile_ring_width_a,
            profile_radius: 0.0,
            ejecta_height: p.ejecta_height_a,
            added: p.added,
        }
    }
}

/// What an effect is, apart from any run: the scene's name for it, its parameter keys, what it
/// adds to the plan and how its buffers start, and what it records in a run.
pub trait Descriptor: Sync {
    /// The name used in scene files (`effects = ["NAME"]`, `[effect_params.NAME]`).
    fn name(&self) -> &'static str;
    /// The WGSL stages it brings: (name, source), each one stage with one entry point `main`
    /// (`include_str!` of its file in shaders/; the shared declarations of `shaders/common/`
    /// may be included). Its passes name them as their shader. None by default: an effect may
    /// also run the core's stages with its own buffers.
    fn stages(&self) -> &'static [(&'static str, &'static str)] {
        &[]
    }
    /// The keys its `[effect_params.NAME]` table may hold (their ranges and defaults are
    /// documented on [`crate::scene::EffectParams`]); none by default.
    fn param_keys(&self) -> &'static [&'static str] {
        &[]
    }
    /// Reads its `[effect_params.NAME]` table into the scene's parameters (nothing by default).
    fn read_params(
        &self,
        _table: &crate::scene::ParamTable<'_>,
        _p: &mut crate::scene::EffectParams,
    ) -> std::result::Result<(), crate::SceneError> {
        Ok(())
    }
    /// Adds its buffers, passes and read-backs to the plan. `partials` is the number of
    /// per-workgroup partial sums of a per-particle reduction.
    fn register(&self, b: &mut Builder<'_>, partials: u64);
    /// The initial contents of one of its buffers, or `None` (not its buffer, or zeroed).
    fn init(&self, _buffer: Buf, _sys: &System) -> Option<Vec<u8>> {
        None
    }
    /// What it records in a run of `scene` from `setup`, or `None` if it records nothing there.
    fn recorder(&self, _scene: &Scene, _setup: &Setup) -> Option<Box<dyn Recorder>> {
        None
    }
    /// The host state a checkpoint holds for it when it is not in the run: its recorder's
    /// keys with their values before any sample (none by default). A checkpoint's header holds
    /// every effect's keys, in table order, whichever effects the run has, so that the format
    /// stays one.
    fn idle_state(&self) -> State {
        Vec::new()
    }
    /// Its lines in the summary table printed after a run (label, value), from the summary
    /// of a run it was in (none by default).
    fn summary_rows(&self, _s: &Summary) -> Vec<(&'static str, String)> {
        Vec::new()
    }
    /// The per-particle columns it adds to dump frames, or `None` (the default).
    fn dump_columns(&self) -> Option<DumpColumns> {
        None
    }
    /// Its summary keys over replicas: `into` holds the first replica's summary, to be
    /// given the mean (or other rule) over `replicas`, every replica in order (the first
    /// replica's values are kept by default).
    fn over_replicas(&self, _replicas: &[&Summary], _into: &mut Summary) {}
}

/// Per-particle columns an effect adds to each dump frame (`interop::dump`): one of its
/// per-particle buffers, copied on the GPU with the frame's positions, and how a particle's
/// bytes of it print, after `x y z vx vy vz`.
#[derive(Debug, Clone, Copy)]
pub struct DumpColumns {
    /// The buffer copied with each frame, and its bytes per particle.
    pub buffer: Buf,
    pub stride: u64,
    /// The columns' names in a LAMMPS dump's `ITEM: ATOMS` line (` dx dy dz`) and in an
    /// extended XYZ's `Properties` (`:displacement:R:3`), each with its leading separator.
    pub lammps: &'static str,
    pub xyz: &'static str,
    /// About how many characters they add to a line (the dumps' size estimate).
    pub chars: f64,
    /// Appends one particle's columns to `out`, each after a space: from its position and
    /// flags (reduced units), its `stride` bytes of the buffer, and the dump's length unit in
    /// a (lengths print as `x * length`).
    pub write: fn(pos: &[f32; 4], bytes: &[u8], length: f64, out: &mut String),
}

/// An effect's host state in a checkpoint: its keys in the header's run state, in order,
/// each with its value as JSON text.
pub type State = Vec<(&'static str, Box<RawValue>)>;

/// One key of a [`State`]: `value` as JSON, or `None` when the JSON does not read back as a
/// `T` (a non-finite number, which JSON cannot carry; that checkpoint is skipped).
pub fn carry<T: serde::de::DeserializeOwned>(
    key: &'static str,
    value: &(impl serde::Serialize + ?Sized),
) -> Option<(&'static str, Box<RawValue>)> {
    let raw = serde_json::value::to_raw_value(value).ok()?;
    serde_json::from_str::<T>(raw.get()).is_ok().then_some((key, raw))
}

/// The effects' host states in a checkpoint's run state: key and JSON value, in the header's
/// order (a JSON object, written as its entries are listed).
#[derive(Debug, Clone, Default)]
pub struct States(pub Vec<(String, Box<RawValue>)>);

impl States {
    /// The value of `key`, read as `T`; an error names the key when it is missing or does not
    /// read.
    pub fn get<T: serde::de::DeserializeOwned>(&self, key: &str) -> Result<T> {
        let bad = |why: String| Error::Input(format!("checkpoint: the run state's `{key}`: {why}"));
        let (_, raw) = self.0.iter().find(|(k, _)| k == key).ok_or_else(|| bad("missing".into()))?;
        serde_json::from_str(raw.get()).map_err(|e| bad(e.to_string()))
    }
}

impl serde::Serialize for States {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            m.serialize_entry(k, v)?;
        }
        m.end()
    }
}

impl<'de> serde::Deserialize<'de> for States {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct Entries;
        impl<'de> serde::de::Visitor<'de> for Entries {
            type Value = States;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("the effects' states, key by key")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut m: A) -> std::result::Result<States, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = m.next_entry::<String, serde_json::Value>()? {
                    out.push((k, serde_json::value::to_raw_value(&v).map_err(serde::de::Error::custom)?));
                }
                Ok(States(out))
            }
        }
        d.deserialize_map(Entries)
    }
}

/// What a recorder is shown of one sample: the sample's read-backs, the depth probe's reading
/// of it, and the simulation at that sample (for on-demand sequences).
pub struct Observed<'a> {
    pub sample: &'a Sample,
    /// The probe's depths (reduced units) and the running-median crater floor, a.
    pub depths: Depths,
    pub floor: f64,
    /// Whether this is the run's first sample.
    pub first: bool,
    pub sim: &'a mut Simulation,
}

/// An effect's part in one run: it decodes the effect's read-backs of each sample, keeps the
/// effect's host state (and carries it through checkpoints), writes the effect's own files
/// and its summary keys. `run` and `report` call it and never name an effect.
pub trait Recorder {
    /// The columns it adds to depth.csv, in order (none by default).
    fn columns(&self) -> &'static [Column] {
        &[]
    }
    /// Decodes one sample into the depth sample: its typed fields, and one value per
    /// [`Recorder::columns`] appended to `ds.columns`.
    fn observe(&mut self, at: &mut Observed<'_>, ds: &mut DepthSample) -> Result<()>;
    /// After the last sample, with the simulation at its state (nothing by default).
    fn finish(&mut self, _sim: &mut Simulation, _last: &DepthSample) -> Result<()> {
        Ok(())
    }
    /// Its host state for a checkpoint (its [`Descriptor::idle_state`]'s keys), or `None` when
    /// it cannot be carried now (see [`carry`]).
    fn state(&self) -> Option<State> {
        Some(Vec::new())
    }
    /// Takes up the host state of a checkpoint.
    fn set_state(&mut self, _states: &States) -> Result<()> {
        Ok(())
    }
    /// Adds its keys to the run's summary, from the last sample.
    fn summarise(&self, _last: &DepthSample, _summary: &mut Summary) {}
    /// Its own output files (name, text), from the finished run.
    fn files(&self, _out: &RunOutcome) -> Vec<(&'static str, String)> {
        Vec::new()
    }
}

/// An effect as the scene and the plan name it: a handle on its [`Descriptor`]. Two handles
/// are equal when they name the same effect.
#[derive(Clone, Copy)]
pub struct Effect(&'static dyn Descriptor);

impl Effect {
    /// The handle of an effect.
    pub const fn of(d: &'static dyn Descriptor) -> Effect {
        Effect(d)
    }

    /// The name used in scene files.
    pub fn name(self) -> &'static str {
        self.0.name()
    }

    /// What the effect is and does.
    pub fn descriptor(self) -> &'static dyn Descriptor {
        self.0
    }
}

impl PartialEq for Effect {
    fn eq(&self, other: &Effect) -> bool {
        self.name() == other.name()
    }
}

impl Eq for Effect {}

impl std::fmt::Debug for Effect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for Effect {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// The built-in effects by name, for the code that asks for one (the renderer's colour modes,
/// the study's variants, the tests).
#[allow(non_upper_case_globals)]
impl Effect {
    pub const AdaptiveStep: Effect = Effect(&adaptive::AdaptiveStep);
    pub const Energy: Effect = Effect(&energy::Energy);
    pub const FixedBase: Effect = Effect(&fixed_base::FixedBase);
    pub const AbsorbingBoundary: Effect = Effect(&absorbing::AbsorbingBoundary);
    pub const Displacement: Effect = Effect(&displacement::Displacement);
    pub const Damage: Effect = Effect(&damage::Damage);
    pub const CraterProfile: Effect = Effect(&profile::CraterProfile);
    pub const Ejecta: Effect = Effect(&ejecta::Ejecta);
    pub const Phases: Effect = Effect(&phases::Phases);
    pub const Temperature: Effect = Effect(&temperature::Temperature);

    /// The one table of built-in effects. Its order is the order the plan adds them in (the
    /// adaptive step aside, which always goes last), so it fixes the pass order.
    pub const ALL: &'static [Effect] = &[
        Effect::AdaptiveStep,
        Effect::Energy,
        Effect::FixedBase,
        Effect::AbsorbingBoundary,
        Effect::Displacement,
        Effect::Damage,
        Effect::CraterProfile,
        Effect::Ejecta,
        Effect::Phases,
        Effect::Temperature,
    ];
}

/// Effects added from outside the crate, after the built-in ones.
static ADDED: RwLock<Vec<Effect>> = RwLock::new(Vec::new());

/// Makes an effect defined outside the crate known to scene files (its name and its
/// `[effect_params.NAME]` keys) and to the plan, after the built-in ones. Call it before the
/// scenes that name it are read; adding a known name again does nothing.
pub fn add(d: &'static dyn Descriptor) {
    let mut added = ADDED.write().unwrap_or_else(|e| e.into_inner());
    if !Effect::ALL.iter().chain(added.iter()).any(|e| e.name() == d.name()) {
        added.push(Effect(d));
    }
}

/// Every effect a scene may name: the built-in ones in table order, then the added ones.
pub fn known() -> Vec<Effect> {
    let added = ADDED.read().unwrap_or_else(|e| e.into_inner());
    Effect::ALL.iter().chain(added.iter()).copied().collect()
}

/// The effect named `name`, if known.
pub fn named(name: &str) -> Option<Effect> {
    known().into_iter().find(|e| e.name() == name)
}

/// The source of a WGSL stage, by name: the core's and the renderer's (`gpu::shaders::STAGES`),
/// then every known effect's ([`Descriptor::stages`]).
pub fn stage(name: &str) -> Option<&'static str> {
    let core = crate::gpu::shaders::STAGES.iter();
    let effects = known();
    let found = core.chain(effects.iter().flat_map(|e| e.descriptor().stages())).find(|(n, _)| *n == name);
    found.map(|(_, text)| *text)
}

/// Every stage a plan may name: the core's and the renderer's, then each known effect's, in
/// table order.
pub fn all_stages() -> Vec<(&'static str, &'static str)> {
    let mut all = crate::gpu::shaders::STAGES.to_vec();
    for e in known() {
        all.extend_from_slice(e.descriptor().stages());
    }
    all
}

/// The WGSL of the stage `name` with `defines` set (`gpu::shaders::expand`); `None` for an
/// unknown stage, an unknown include or an unbalanced `//#if`.
pub fn stage_source(name: &str, defines: &[&str]) -> Option<String> {
    crate::gpu::shaders::expand(stage(name)?, defines)
}

/// The initial contents of an effect's buffer, or `None` to start zeroed.
pub fn initial_data(buffer: Buf, sys: &System) -> Option<Vec<u8>> {
    sys.effects.iter().find_map(|e| e.descriptor().init(buffer, sys))
}
