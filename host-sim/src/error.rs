//! The host library's errors: what went wrong, with the file, option or key it concerns.
//!
//! Each message includes its cause (the parser's or the operating system's error), so `{}` prints
//! all of it (campaign records keep `to_string()`); the cause is also `source()` for callers
//! that walk the chain (anyhow's `{:#}` would print it twice).

use std::path::{Path, PathBuf};

/// A boxed error from a parser (TOML, JSON, URDF) kept as the cause.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// What a host-sim library call can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file or folder could not be read, written or created.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// Text that does not parse (or does not serialise): what it is and the parser's error.
    #[error("{what}: {source}")]
    Parse {
        /// The file, or the kind of text ("plant config", "campaign spec").
        what: String,
        /// The parser's error.
        #[source]
        source: BoxError,
    },
    /// A value outside its range or inconsistent with the others.
    #[error("{what}: {why}")]
    Invalid {
        /// The option, file or key.
        what: String,
        /// What is wrong with it.
        why: String,
    },
    /// The robot model cannot be built from its description.
    #[error(transparent)]
    Model(#[from] crate::plant::dynamics::ModelError),
    /// The plant's integration failed.
    #[error("the simulation became singular at t = {t_s:.4} s")]
    Singular {
        /// Simulated time (s).
        t_s: f64,
    },
    /// Drawing a plot failed.
    #[error("plot {}: {message}", path.display())]
    Plot {
        /// The plot's file.
        path: PathBuf,
        /// The drawing backend's error.
        message: String,
    },
    /// The controller's side of the closed loop failed (for one, the processor-in-the-loop link
    /// or its emulator: `pil::PilError`).
    #[error("{0}")]
    Brain(BoxError),
    /// Writing an MCAP log.
    #[error("{}: {source}", path.display())]
    Mcap {
        /// The log's file.
        path: PathBuf,
        /// The MCAP writer's error.
        #[source]
        source: mcap::McapError,
    },
    /// Encoding JSON.
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A worker thread panicked.
    #[error("{0} panicked")]
    Panicked(&'static str),
}

/// A host-sim result.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// `map_err` for an I/O error on `path`.
    pub fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
        move |source| Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// `map_err` for a parser's error on the text `what` names.
    pub fn parse<E: Into<BoxError>>(what: impl Into<String>) -> impl FnOnce(E) -> Error {
        let what = what.into();
        move |e| Error::Parse {
            what,
            source: e.into(),
        }
    }

    /// A value `what` that is wrong because `why`.
    pub fn invalid(what: impl Into<String>, why: impl Into<String>) -> Error {
        Error::Invalid {
            what: what.into(),
            why: why.into(),
        }
    }
}
