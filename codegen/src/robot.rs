//! The robot's kinematic, inertial and actuator tables for the firmware's whole-body code (IK,
//! COM, inverse dynamics, the hydraulic torque loop's Φ and Ψ), read from the same URDF and
//! `plant.toml` the simulator loads, and written to `firmware/src/generated_robot.rs`.
//!
//! Bodies are numbered in `hal::JOINT_NAMES` order (body k is moved by HAL joint k); that order
//! must be topological (a parent before its children) and every parent must be the pelvis or
//! another actuated body. Fixed joints are allowed only to massless leaf frames (the soles).

use crate::Error;
use crate::emit::HEADER;
use std::collections::HashMap;
use std::fmt::Write as _;

/// Where the generated robot tables live, relative to the workspace root.
pub const ROBOT_OUTPUT_PATH: &str = "firmware/src/generated_robot.rs";

/// One actuated body.
#[derive(Debug, Clone, PartialEq)]
pub struct Body {
    /// Joint name (HAL order).
    pub joint: String,
    /// Parent body (None = pelvis).
    pub parent: Option<usize>,
    /// Joint origin in the parent frame.
    pub origin_xyz: [f64; 3],
    /// Rotation parent → child at q = 0 (child axes in parent coordinates).
    pub origin_rot: [[f64; 3]; 3],
    /// Joint axis in the child frame (unit).
    pub axis: [f64; 3],
    /// Joint limits (rad).
    pub limits: [f64; 2],
    /// Mass (kg).
    pub mass: f64,
    /// COM in the body frame.
    pub com: [f64; 3],
    /// Rotational inertia about the COM, body frame.
    pub inertia: [[f64; 3]; 3],
}

/// The whole tree.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotTables {
    /// Pelvis (floating base) mass, COM, inertia about its COM.
    pub pelvis: (f64, [f64; 3], [[f64; 3]; 3]),
    /// Actuated bodies in HAL order.
    pub bodies: Vec<Body>,
    /// (body index, sole offset in that body's frame) for the left and right foot.
    pub soles: [(usize, [f64; 3]); 2],
    /// Actuator constants (name, value) from plant.toml `[hydraulics]`.
    pub actuator: Vec<(&'static str, f64)>,
}

fn rpy(r: f64, p: f64, y: f64) -> [[f64; 3]; 3] {
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    // R = Rz(y) Ry(p) Rx(r)
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = a[j][i];
        }
    }
    t
}

fn inertial(l: &urdf_rs::Link) -> (f64, [f64; 3], [[f64; 3]; 3]) {
    let i = &l.inertial.inertia;
    let io = [
        [i.ixx, i.ixy, i.ixz],
        [i.ixy, i.iyy, i.iyz],
        [i.ixz, i.iyz, i.izz],
    ];
    let o = &l.inertial.origin;
    let r = rpy(o.rpy[0], o.rpy[1], o.rpy[2]);
    (
        l.inertial.mass.value,
        [o.xyz[0], o.xyz[1], o.xyz[2]],
        mat_mul(&mat_mul(&r, &io), &transpose(&r)),
    )
}

/// Reads the tables from a URDF, the names of the foot links and sole frames, and plant.toml's
/// `[hydraulics]` table.
pub fn read(
    urdf: &str,
    sole_frames: [&str; 2],
    hydraulics: &toml::Table,
) -> Result<RobotTables, Error> {
    let robot = urdf_rs::read_from_string(urdf).map_err(Error::parse("URDF"))?;
    let links: HashMap<&str, &urdf_rs::Link> =
        robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
    let joints: HashMap<&str, &urdf_rs::Joint> =
        robot.joints.iter().map(|j| (j.name.as_str(), j)).collect();
    let children: std::collections::HashSet<&str> =
        robot.joints.iter().map(|j| j.child.link.as_str()).collect();
    let root = robot
        .links
        .iter()
        .find(|l| !children.contains(l.name.as_str()))
        .ok_or_else(|| Error::Robot("URDF has no root link".into()))?;
    // Body of each link: the pelvis (None) or the index of the HAL joint that moves it.
    let mut body_of: HashMap<&str, Option<usize>> = HashMap::new();
    body_of.insert(root.name.as_str(), None);
    let mut bodies = Vec::new();
    for (k, name) in hal::JOINT_NAMES.iter().enumerate() {
        let j = joints.get(name).ok_or_else(|| {
            Error::Robot(format!("URDF has no joint `{name}` (hal::JOINT_NAMES)"))
        })?;
        if !matches!(j.joint_type, urdf_rs::JointType::Revolute) {
            return Err(Error::Robot(format!("joint `{name}` is not revolute")));
        }
        let parent = *body_of.get(j.parent.link.as_str()).ok_or_else(|| {
            Error::Robot(format!(
                "joint `{name}`: parent link `{}` is not the root or moved by an earlier HAL joint",
                j.parent.link
            ))
        })?;
        let link = links
            .get(j.child.link.as_str())
            .ok_or_else(|| Error::Robot(format!("joint `{name}`: no link `{}`", j.child.link)))?;
        let (mass, com, inertia) = inertial(link);
        let a = j.axis.xyz;
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        if n.is_nan() || n < 1e-9 {
            return Err(Error::Robot(format!("joint `{name}`: zero axis")));
        }
        bodies.push(Body {
            joint: name.to_string(),
            parent,
            origin_xyz: [j.origin.xyz[0], j.origin.xyz[1], j.origin.xyz[2]],
            origin_rot: rpy(j.origin.rpy[0], j.origin.rpy[1], j.origin.rpy[2]),
            axis: [a[0] / n, a[1] / n, a[2] / n],
            limits: [j.limit.lower, j.limit.upper],
            mass,
            com,
            inertia,
        });
        body_of.insert(j.child.link.as_str(), Some(k));
    }
    for j in &robot.joints {
        if hal::JOINT_NAMES.contains(&j.name.as_str()) {
            continue;
        }
        let massless = links
            .get(j.child.link.as_str())
            .is_some_and(|l| l.inertial.mass.value == 0.0);
        let leaf = robot.joints.iter().all(|c| c.parent.link != j.child.link);
        if !(matches!(j.joint_type, urdf_rs::JointType::Fixed) && massless && leaf) {
            return Err(Error::Robot(format!(
                "joint `{}` is neither a HAL joint nor a fixed joint to a massless leaf frame",
                j.name
            )));
        }
    }
    let mut soles = [(0usize, [0.0; 3]); 2];
    for (s, frame) in soles.iter_mut().zip(sole_frames) {
        let j = robot
            .joints
            .iter()
            .find(|j| j.child.link == frame)
            .ok_or_else(|| Error::Robot(format!("URDF has no frame `{frame}`")))?;
        let body = body_of
            .get(j.parent.link.as_str())
            .copied()
            .flatten()
            .ok_or_else(|| {
                Error::Robot(format!("sole frame `{frame}` is not on an actuated body"))
            })?;
        *s = (body, [j.origin.xyz[0], j.origin.xyz[1], j.origin.xyz[2]]);
    }
    let key = |k: &'static str| -> Result<(&'static str, f64), Error> {
        hydraulics
            .get(k)
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
            .map(|v| (k, v))
            .ok_or_else(|| Error::Robot(format!("plant.toml [hydraulics] has no number `{k}`")))
    };
    let actuator = [
        "supply_pa",
        "return_pa",
        "valve_rated_flow_m3ps",
        "valve_rated_drop_pa",
        "area_cap_m2",
        "area_rod_m2",
        "mount_parent_m",
        "mount_child_m",
    ]
    .into_iter()
    .map(key)
    .collect::<Result<Vec<_>, _>>()?;
    Ok(RobotTables {
        pelvis: inertial(root),
        bodies,
        soles,
        actuator,
    })
}

/// The tables checked into the repository (`codegen/robot/`).
pub fn checked_in() -> Result<RobotTables, Error> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robot");
    let read_file = |name: &str| {
        let path = dir.join(name);
        std::fs::read_to_string(&path).map_err(|source| Error::Io { path, source })
    };
    let urdf = read_file("primus.urdf")?;
    let plant: toml::Table = read_file("plant.toml")?
        .parse()
        .map_err(Error::parse("plant.toml"))?;
    let hyd = plant
        .get("hydraulics")
        .and_then(|v| v.as_table())
        .ok_or_else(|| Error::Robot("plant.toml has no [hydraulics]".into()))?;
    read(&urdf, ["l_sole", "r_sole"], hyd)
}

fn f(v: f64) -> String {
    format!("{v:?}")
}

fn v3(v: &[f64; 3]) -> String {
    format!("[{}, {}, {}]", f(v[0]), f(v[1]), f(v[2]))
}

fn m3(m: &[[f64; 3]; 3]) -> String {
    format!("[{}, {}, {}]", v3(&m[0]), v3(&m[1]), v3(&m[2]))
}

fn table<T>(
    o: &mut String,
    doc: &str,
    name: &str,
    ty: &str,
    rows: &[T],
    item: impl Fn(&T) -> String,
) {
    let items: Vec<String> = rows.iter().map(item).collect();
    let _ = writeln!(
        o,
        "/// {doc}\npub const {name}: [{ty}; {}] = [{}];",
        rows.len(),
        items.join(", ")
    );
}

/// The generated robot module's text before formatting.
pub fn render(t: &RobotTables) -> String {
    let mut o = String::new();
    let _ = writeln!(o, "{HEADER}");
    let _ = writeln!(
        o,
        "// Source: codegen/robot/primus.urdf and codegen/robot/plant.toml [hydraulics]."
    );
    let _ = writeln!(
        o,
        "//! The robot's kinematic, inertial and actuator tables, generated from the URDF the\n//! simulator loads. Body k is moved by HAL joint k (`hal::JOINT_NAMES`); `BODY_PARENT` is\n//! `None` for the pelvis. Rotations are row-major, child axes in parent coordinates."
    );
    let _ = writeln!(
        o,
        "#![allow(clippy::excessive_precision, clippy::unreadable_literal)]\n"
    );
    let b = &t.bodies;
    let _ = writeln!(
        o,
        "/// Actuated bodies (= HAL joints).\npub const N_BODIES: usize = {};",
        b.len()
    );
    table(
        &mut o,
        "Parent body of each body (None = pelvis).",
        "BODY_PARENT",
        "Option<usize>",
        b,
        |b| match b.parent {
            Some(p) => format!("Some({p})"),
            None => "None".into(),
        },
    );
    table(
        &mut o,
        "Joint origin in the parent frame (m).",
        "JOINT_ORIGIN_M",
        "[f64; 3]",
        b,
        |b| v3(&b.origin_xyz),
    );
    table(
        &mut o,
        "Joint frame rotation at q = 0 (parent ← child).",
        "JOINT_ORIGIN_ROT",
        "[[f64; 3]; 3]",
        b,
        |b| m3(&b.origin_rot),
    );
    table(
        &mut o,
        "Joint axis in the child frame (unit).",
        "JOINT_AXIS",
        "[f64; 3]",
        b,
        |b| v3(&b.axis),
    );
    table(
        &mut o,
        "Joint limits (lower, upper) (rad).",
        "JOINT_LIMITS_RAD",
        "[f64; 2]",
        b,
        |b| format!("[{}, {}]", f(b.limits[0]), f(b.limits[1])),
    );
    table(&mut o, "Body mass (kg).", "BODY_MASS_KG", "f64", b, |b| {
        f(b.mass)
    });
    table(
        &mut o,
        "Body COM in the body frame (m).",
        "BODY_COM_M",
        "[f64; 3]",
        b,
        |b| v3(&b.com),
    );
    table(
        &mut o,
        "Body rotational inertia about its COM, body frame (kg·m²).",
        "BODY_INERTIA",
        "[[f64; 3]; 3]",
        b,
        |b| m3(&b.inertia),
    );
    let (pm, pc, pi) = &t.pelvis;
    let _ = writeln!(
        o,
        "/// Pelvis mass (kg).\npub const PELVIS_MASS_KG: f64 = {};",
        f(*pm)
    );
    let _ = writeln!(
        o,
        "/// Pelvis COM in its frame (m).\npub const PELVIS_COM_M: [f64; 3] = {};",
        v3(pc)
    );
    let _ = writeln!(
        o,
        "/// Pelvis inertia about its COM (kg·m²).\npub const PELVIS_INERTIA: [[f64; 3]; 3] = {};",
        m3(pi)
    );
    let _ = writeln!(
        o,
        "/// Body carrying each sole (left, right).\npub const SOLE_BODY: [usize; 2] = [{}, {}];",
        t.soles[0].0, t.soles[1].0
    );
    let _ = writeln!(
        o,
        "/// Sole frame origin (the F/T sensor origin) in its body's frame (left, right) (m).\npub const SOLE_OFFSET_M: [[f64; 3]; 2] = [{}, {}];",
        v3(&t.soles[0].1),
        v3(&t.soles[1].1)
    );
    for (k, v) in &t.actuator {
        let _ = writeln!(
            o,
            "/// Actuator `{k}` (plant.toml `[hydraulics]`).\npub const ACT_{}: f64 = {};",
            k.to_uppercase(),
            f(*v)
        );
    }
    o
}

/// The formatted generated robot module.
pub fn generate(t: &RobotTables) -> Result<String, Error> {
    crate::emit::rustfmt(&render(t))
}
