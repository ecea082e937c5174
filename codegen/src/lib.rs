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

pub use config::{Config, ConfigError, Discretisation};

/// The formatted generated module for a configuration.
pub fn generate(cfg: &Config) -> Result<String, String> {
    let c = condense::condense(cfg);
    if c.hessian.cholesky().is_none() {
        return Err("the condensed Hessian is not positive definite".into());
    }
    emit::rustfmt(&emit::render(cfg, &c))
}

/// Absolute path of the workspace root (this crate's parent).
pub fn workspace_root() -> std::path::PathBuf {
    let here = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here).to_path_buf()
}
