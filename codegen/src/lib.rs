//! Offline generator of the firmware's constant tables.
//!
//! Reads `robot/controller.toml` (the one source of truth for the controller's parameters),
//! computes the discrete LIPM with external force (paper eqs. 9-11, Euler or exact ZOH), the
//! prediction matrices Ā and B̄ (eq. 12), the condensed PR-MPC Hessian with its inverse Cholesky
//! factor and the constant parts of the gradient and constraint rows, and writes them to
//! `firmware/src/generated.rs`. Everything here is std and f64; nothing here reaches the target.

pub mod condense;
pub mod config;
pub mod emit;
pub mod linalg;
pub mod model;
pub mod params;
pub mod robot;

pub use config::{Config, ConfigError, Discretisation};

/// A parser's error kept as the cause.
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// What generating the tables can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// `controller.toml` does not parse or is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// A file of the robot description could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// A file that does not parse.
    #[error("{what} does not parse: {source}")]
    Parse {
        /// The file.
        what: &'static str,
        /// The parser's error.
        #[source]
        source: BoxError,
    },
    /// The robot description lacks what the firmware's tables need (a HAL joint, a sole frame,
    /// an actuator constant).
    #[error("robot description: {0}")]
    Robot(String),
    /// The generated tables would not have the structure the firmware relies on.
    #[error("generated tables: {0}")]
    Tables(String),
    /// `rustfmt` could not format the generated source.
    #[error("rustfmt: {0}")]
    Rustfmt(String),
}

impl Error {
    /// `map_err` for a parser's error on the file `what`.
    pub fn parse<E: Into<BoxError>>(what: &'static str) -> impl FnOnce(E) -> Error {
        move |e| Error::Parse {
            what,
            source: e.into(),
        }
    }
}

/// The formatted generated module for a configuration.
pub fn generate(cfg: &Config) -> Result<String, Error> {
    let cs: Vec<condense::Condensed> = condense::LOOKAHEADS
        .iter()
        .map(|m| condense::condense(cfg, *m))
        .collect();
    if cs
        .iter()
        .any(|c| c.hessian.cholesky().is_none() || c.capture.hessian.cholesky().is_none())
    {
        return Err(Error::Tables(
            "the condensed Hessian is not positive definite".into(),
        ));
    }
    let c = &cs[0];
    // The firmware's constraint rows rely on c_p,k = c_p,0 + Σ_{j<k} u_j (true for both
    // discretisations: the input integrates into the COP exactly).
    let n = cfg.mpc.horizon_steps;
    for k in 0..n {
        for j in 0..n {
            let want = if j <= k { 1.0 } else { 0.0 };
            if c.cop_input[(k, j)] != want {
                return Err(Error::Tables(format!(
                    "COP row {k} of B̄ is not a cumulative sum"
                )));
            }
        }
        for j in 0..4 {
            if c.cop_state[(k, j)] != if j == 2 { 1.0 } else { 0.0 } {
                return Err(Error::Tables(format!(
                    "COP row {k} of Ā does not just carry the COP"
                )));
            }
        }
    }
    emit::rustfmt(&emit::render(cfg, &cs))
}

/// Absolute path of the workspace root (this crate's parent).
pub fn workspace_root() -> std::path::PathBuf {
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here).to_path_buf()
}
