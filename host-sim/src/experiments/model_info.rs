//! `host-sim model [--json]`: what a user checks a robot description by; `host-sim model
//! --parameters`: every configuration key (docs/parameters.md).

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

/// docs/parameters.md: every key of `controller.toml` and `plant.toml`, from their tables
/// (`codegen::param_table!`), with the checked-in values.
pub fn parameters_markdown() -> crate::error::Result<String> {
    use std::fmt::Write as _;
    let controller = codegen::Config::checked_in().map_err(|e| crate::error::Error::Invalid {
        what: "codegen/robot/controller.toml".into(),
        why: e.to_string(),
    })?;
    let plant = crate::plant::config::PlantConfig::checked_in()?;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "# Parameters\n\n\
         Every key of the two configuration files, with its checked-in value, unit, allowed range,\n\
         source and, for the controller, the firmware constant codegen emits for it. Each row is\n\
         one line of the file's `param_table!` (`codegen/src/config.rs`,\n\
         `host-sim/src/plant/`), which also makes the serde field and the range check; the\n\
         reasoning behind each value is the comment beside it in the TOML file. Printed by\n\
         `cargo run --release -p host-sim -- model --parameters` (a test keeps this page equal to\n\
         it).\n\n\
         Sources: *paper* Stephens & Atkeson 2010; *exact* by definition; *literature* named in\n\
         the TOML comment; *measured* a property of the robot; *estimate* our choice for a\n\
         Sarcos-Primus-class robot; *tuned* chosen by closed-loop measurements on tuning trials.\n"
    );
    let _ = writeln!(
        o,
        "## controller.toml\n\n\
         `codegen/robot/controller.toml`, read by codegen. Not keys of the file, so never copied\n\
         into it: the total mass (`MASS_KG`, {} kg, the URDF's link masses) and the sole\n\
         (`FOOT_LENGTH_M` × `FOOT_WIDTH_M`, {} × {} m, the extent of plant.toml's\n\
         `[feet.corners]`).\n",
        controller.robot.mass_kg, controller.robot.foot_length_m, controller.robot.foot_width_m
    );
    o.push_str(&codegen::params::markdown(&controller.params()));
    let _ = writeln!(
        o,
        "\n## plant.toml\n\n\
         `codegen/robot/plant.toml`, read by host-sim (and by codegen for the actuator constants\n\
         of the firmware's torque loop, `ACT_*`). Also checked: `[feet.corners]` (at least three,\n\
         each within 1 m of the foot link) and `[nominal_pose]` (finite angles, |q| ≤ 7 rad).\n"
    );
    o.push_str(&codegen::params::markdown(&plant.params()));
    Ok(o)
}
