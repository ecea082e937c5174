//! `host-sim model --json`: what a user checks a robot description by.

use crate::dynamics::Model;
use crate::dynamics::algorithms::{self, State, Workspace};
use crate::dynamics::spatial::SVec;
use nalgebra::{DMatrix, DVector, Vector3};
use serde_json::{Value, json};

/// DOF names, total mass, COM, joint-space mass matrix and gravity torques at the neutral pose
/// (joints 0, base at the origin with identity orientation, at rest).
pub fn to_json(model: &Model) -> Value {
    let mut ws = Workspace::new(model);
    let s = State::zero(model, Vector3::zeros());
    let nv = model.nv();
    let mut m = DMatrix::zeros(nv, nv);
    algorithms::crba(model, &s, &mut ws, &mut m);
    let mut g = DVector::zeros(nv);
    algorithms::rnea(
        model,
        &s,
        &DVector::zeros(nv),
        &vec![SVec::zeros(); model.bodies.len()],
        &mut ws,
        &mut g,
    );
    let com = algorithms::center_of_mass(model, &s, &mut ws);
    let mut dofs: Vec<String> = [
        "base_wx", "base_wy", "base_wz", "base_vx", "base_vy", "base_vz",
    ]
    .map(String::from)
    .to_vec();
    dofs.extend(model.joint_names().iter().map(|n| n.to_string()));
    json!({
        "dof_names": dofs,
        "velocity_convention": "base spatial velocity [angular; linear] in the base frame, then joint rates",
        "total_mass_kg": model.total_mass(),
        "com_m": [com.x, com.y, com.z],
        "com_frame": "world, base origin at (0, 0, 0), joints at 0",
        "mass_matrix": (0..nv).map(|i| (0..nv).map(|j| m[(i, j)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
        "gravity_torques": g.iter().copied().collect::<Vec<_>>(),
        "gravity_convention": "generalised forces that hold the neutral pose against gravity (base wrench first)",
    })
}
