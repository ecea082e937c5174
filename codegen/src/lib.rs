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
pub mod robot;

pub use config::{Config, ConfigError, Discretisation};

/// The formatted generated module for a configuration.
pub fn generate(cfg: &Config) -> Result<String, String> {
    let cs: Vec<condense::Condensed> = condense::LOOKAHEADS
        .iter()
        .map(|m| condense::condense(cfg, *m))
        .collect();
    if cs
        .iter()
        .any(|c| c.hessian.cholesky().is_none() || c.capture.hessian.cholesky().is_none())
    {
        return Err("the condensed Hessian is not positive definite".into());
    }
    let c = &cs[0];
    // The firmware's constraint rows rely on c_p,k = c_p,0 + Σ_{j<k} u_j (true for both
    // discretisations: the input integrates into the COP exactly).
    let n = cfg.mpc.horizon_steps;
    for k in 0..n {
        for j in 0..n {
            let want = if j <= k { 1.0 } else { 0.0 };
            if c.cop_input[(k, j)] != want {
                return Err(format!("COP row {k} of B̄ is not a cumulative sum"));
            }
        }
        for j in 0..4 {
            if c.cop_state[(k, j)] != if j == 2 { 1.0 } else { 0.0 } {
                return Err(format!("COP row {k} of Ā does not just carry the COP"));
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
