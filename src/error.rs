//! The library's one error type. Each variant says what to fix; `main.rs` maps them to exit
//! codes (2 for bad input, 1 for everything else).

use std::path::PathBuf;

/// A problem with a scene file or a `--set` override: where it is and what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneError {
    /// The scene file (or `--set` for an override, `<inline>` for a string).
    pub origin: String,
    /// 1-based line and column of the offending key or value, where known.
    pub line_col: Option<(usize, usize)>,
    /// Dotted key path, e.g. `projectile.speed_m_s`, where known.
    pub key: Option<String>,
    /// What is wrong and what is allowed.
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.origin)?;
        if let Some((l, c)) = self.line_col {
            write!(f, ":{l}:{c}")?;
        }
        write!(f, ": ")?;
        if let Some(k) = &self.key {
            write!(f, "`{k}`: ")?;
        }
        write!(f, "{}", self.message)
    }
}

impl std::error::Error for SceneError {}

#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error(transparent)]
    Scene(#[from] SceneError),

    #[error("cannot read {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },

    #[error(
        "no usable GPU adapter found{detail}.\n  On Debian/Ubuntu without a GPU, install the software Vulkan driver:\n    apt-get install mesa-vulkan-drivers libvulkan1\n  (or the GL fallback: libegl1 libgl1-mesa-dri). WGPU_BACKEND and WGPU_ADAPTER_NAME select an adapter."
    )]
    NoAdapter { detail: String },

    #[error("could not open a device on adapter `{adapter}`: {reason}")]
    Device { adapter: String, reason: String },

    #[error(
        "the run does not fit the adapter `{adapter}`: {what} needs {needed} but the adapter allows {allowed}.\n  Lower projectile.particles or the plate size (target.width_*, target.thickness_*)."
    )]
    TooLarge { adapter: String, what: String, needed: String, allowed: String },

    /// An input file other than a scene (a LAMMPS dump, ...) is malformed: file, line, what.
    #[error("{0}")]
    Input(String),

    /// The scene asks for something this adapter cannot do.
    #[error("{0}")]
    Unsupported(String),

    #[error("cannot draw the chart `{chart}`: {message}")]
    Plot { chart: String, message: String },

    #[error("{0}")]
    Campaign(String),

    #[error(
        "cannot open a window: {reason}.\n  Without a display, `crater render SCENE` writes frames of the run to PNG files instead;\n  or run the explorer under a virtual X server: xvfb-run crater view SCENE"
    )]
    NoDisplay { reason: String },

    #[error("window error: {0}")]
    Window(String),

    #[error("GPU error: {0}")]
    Gpu(String),

    #[error("stopped by signal {signal} ({}) before the run's end; the folders it created and left empty are removed", signal_name(*signal))]
    Interrupted { signal: i32 },

    #[error("the run became unstable at step {step} (t = {time_us:.4} µs): {reason}")]
    Unstable { step: u64, time_us: f64, reason: String },
}

fn signal_name(signal: i32) -> &'static str {
    match signal {
        2 => "SIGINT",
        15 => "SIGTERM",
        _ => "a signal",
    }
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
