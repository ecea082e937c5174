//! `host-sim model [--json]`: what a user checks a robot description by.

use crate::plant::dynamics::Model;
use crate::plant::dynamics::algorithms::{self, State, Workspace};
use crate::plant::dynamics::spatial::SVec;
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

/// The same facts as [`to_json`] as text: DOF names with their gravity torques, total mass and
/// COM (the mass matrix only in JSON).
pub fn to_text(model: &Model) -> String {
    let v = to_json(model);
    let num = |x: &Value| x.as_f64().unwrap_or(f64::NAN);
    let mut out = String::new();
    let com: Vec<f64> = v["com_m"]
        .as_array()
        .map(|a| a.iter().map(num).collect())
        .unwrap_or_default();
    out.push_str(&format!(
        "total mass {:.3} kg; COM ({:.4}, {:.4}, {:.4}) m ({})\n",
        num(&v["total_mass_kg"]),
        com.first().copied().unwrap_or(f64::NAN),
        com.get(1).copied().unwrap_or(f64::NAN),
        com.get(2).copied().unwrap_or(f64::NAN),
        v["com_frame"].as_str().unwrap_or("")
    ));
    out.push_str(&format!(
        "{} DOF ({}); gravity torques at the neutral pose (N·m, N for the base's linear rows):\n",
        v["dof_names"].as_array().map_or(0, Vec::len),
        v["velocity_convention"].as_str().unwrap_or("")
    ));
    let names = v["dof_names"].as_array().cloned().unwrap_or_default();
    let g = v["gravity_torques"].as_array().cloned().unwrap_or_default();
    for (n, t) in names.iter().zip(&g) {
        out.push_str(&format!(
            "  {:<24} {:>12.4}\n",
            n.as_str().unwrap_or("?"),
            num(t)
        ));
    }
    out.push_str("(--json adds the joint-space mass matrix)\n");
    out
}
