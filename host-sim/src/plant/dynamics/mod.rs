//! Rigid-body dynamics of the plant, written here (f64): spatial algebra, a floating-base tree
//! from URDF, and Featherstone's algorithms (RNEA, CRBA, ABA). The controller never uses this
//! code: the plant is not the controller's model.

pub mod algorithms;
pub mod axes;
pub mod blocks;
pub mod model;
pub mod spatial;
pub mod workspace;

pub use algorithms::{State, Workspace};
pub use model::{Model, ModelError};

/// The project's robot description (one source of truth, shared with codegen).
pub const PRIMUS_URDF: &str = include_str!("../../../../codegen/robot/primus.urdf");
