//! A floating-base kinematic tree read from URDF.
//!
//! Body 0 is the URDF's root link (the floating base, a free 6-DOF joint); every revolute or
//! continuous joint adds a body with one DOF; fixed joints merge the child's inertia into its
//! parent and are kept as named frames (e.g. the soles). Generalised coordinates:
//! q = (base position in world, base orientation quaternion (w, x, y, z), joint angles) and
//! ν = (base spatial velocity [ω; v] in base coordinates, joint rates).

use super::spatial::{Xform, axis_angle_trig, rpy, spatial_inertia};
use nalgebra::{Matrix3, Matrix6, Vector3};
use std::collections::HashMap;

/// One body of the tree (after merging fixed children).
#[derive(Debug, Clone)]
pub struct Body {
    /// URDF link name.
    pub name: String,
    /// Parent body index (`None` for the floating base).
    pub parent: Option<usize>,
    /// Name of the joint that moves it (the base: "floating_base").
    pub joint: String,
    /// Parent-frame → joint-frame transform at q = 0.
    pub tree: Xform,
    /// Joint axis in the joint frame (unit).
    pub axis: Vector3<f64>,
    /// A prismatic joint (translation along `axis`, q in m); otherwise revolute.
    pub prismatic: bool,
    /// `Some(k)` when the axis is the k-th coordinate axis: the algorithms then take column k
    /// instead of multiplying by the motion subspace, and the joint rotation is a plane rotation
    /// (as Pinocchio's RX/RY/RZ joints). `None` takes the general path.
    pub axis_index: Option<usize>,
    /// Whether `tree` is a pure translation (its rotation exactly the identity).
    pub tree_is_translation: bool,
    /// Spatial inertia in the body frame (merged fixed children included).
    pub inertia: Matrix6<f64>,
    /// Mass (merged fixed children included).
    pub mass: f64,
    /// Centre of mass in the body frame (merged fixed children included; the link's inertial
    /// origin when it has none).
    pub com: Vector3<f64>,
    /// Joint limits (lower, upper) in rad.
    pub limits: (f64, f64),
}

/// A named frame rigidly attached to a body (from a fixed joint).
#[derive(Debug, Clone)]
pub struct Frame {
    /// URDF link name.
    pub name: String,
    /// Body it is attached to.
    pub body: usize,
    /// Body frame → this frame.
    pub offset: Xform,
}

/// The model.
#[derive(Debug, Clone)]
pub struct Model {
    /// Bodies in topological order (parents before children); body 0 is the base.
    pub bodies: Vec<Body>,
    /// Fixed frames.
    pub frames: Vec<Frame>,
    /// Gravity in world coordinates (m/s²).
    pub gravity: Vector3<f64>,
}

/// A URDF that cannot be used, with what is wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct ModelError(pub String);

fn pose(p: &urdf_rs::Pose) -> Xform {
    // URDF gives the child's pose in the parent: position xyz, orientation R(rpy). Featherstone's
    // parent → child transform has E = Rᵀ and r = xyz.
    Xform {
        e: rpy(p.rpy[0], p.rpy[1], p.rpy[2]).transpose(),
        r: Vector3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
    }
}

/// The link's centre of mass in its own frame: its inertial origin.
fn link_com(l: &urdf_rs::Link) -> Vector3<f64> {
    let o = &l.inertial.origin.xyz;
    Vector3::new(o[0], o[1], o[2])
}

fn link_inertia(l: &urdf_rs::Link) -> Result<(f64, Matrix6<f64>), ModelError> {
    let inr = &l.inertial;
    let m = inr.mass.value;
    let i = &inr.inertia;
    let i_origin = Matrix3::new(
        i.ixx, i.ixy, i.ixz, i.ixy, i.iyy, i.iyz, i.ixz, i.iyz, i.izz,
    );
    if !m.is_finite() || m < 0.0 {
        return Err(ModelError(format!(
            "link `{}`: mass {m} is not a finite non-negative number",
            l.name
        )));
    }
    let eig = i_origin.symmetric_eigenvalues();
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if eig.iter().any(|v| *v < -1e-12) || a + b < c - 1e-9 || a + c < b - 1e-9 || b + c < a - 1e-9 {
        return Err(ModelError(format!(
            "link `{}`: inertia is not physically consistent (eigenvalues {a:.3e}, {b:.3e}, {c:.3e} violate the triangle inequality or are negative)",
            l.name
        )));
    }
    // Inertia given at the inertial origin frame; rotate into the link frame about the COM.
    let o = &inr.origin;
    let r = rpy(o.rpy[0], o.rpy[1], o.rpy[2]);
    let c = Vector3::new(o.xyz[0], o.xyz[1], o.xyz[2]);
    Ok((m, spatial_inertia(m, &c, &(r * i_origin * r.transpose()))))
}

/// Elements a URDF may carry that host-sim does not simulate: the bodies are their inertias,
/// the contacts come from `plant.toml`.
const IGNORED_ELEMENTS: [&[u8]; 3] = [b"visual", b"collision", b"texture"];

/// `text` without its [`IGNORED_ELEMENTS`] (each with everything inside it), and how many there
/// were. An error names the byte offset where the text stops being well-formed XML.
fn without_geometry(text: &str) -> Result<(String, usize), ModelError> {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(text);
    let mut writer = quick_xml::Writer::new(Vec::with_capacity(text.len()));
    let (mut depth, mut dropped) = (0usize, 0usize);
    loop {
        let event = reader.read_event().map_err(|e| {
            ModelError(format!(
                "URDF is not well-formed XML (near byte {}): {e}",
                reader.buffer_position()
            ))
        })?;
        let ignored = |name: &[u8]| IGNORED_ELEMENTS.contains(&name);
        match &event {
            Event::Eof => break,
            // Inside an ignored element: count nesting only.
            Event::Start(_) if depth > 0 => depth += 1,
            Event::End(_) if depth > 0 => depth -= 1,
            _ if depth > 0 => {}
            Event::Start(e) if ignored(e.name().as_ref()) => {
                depth = 1;
                dropped += 1;
            }
            Event::Empty(e) if ignored(e.name().as_ref()) => dropped += 1,
            _ => writer
                .write_event(event)
                .map_err(|e| ModelError(format!("URDF: {e}")))?,
        }
    }
    let kept = String::from_utf8(writer.into_inner())
        .map_err(|e| ModelError(format!("URDF is not UTF-8: {e}")))?;
    Ok((kept, dropped))
}

impl Model {
    /// Loads a URDF string.
    pub fn from_urdf_str(text: &str) -> Result<Model, ModelError> {
        Model::from_urdf_str_noted(text).map(|(m, _)| m)
    }

    /// [`Model::from_urdf_str`], with what loading left out ([`Model::notes`], and the visual,
    /// collision and texture elements it did not read), one line each.
    pub fn from_urdf_str_noted(text: &str) -> Result<(Model, Vec<String>), ModelError> {
        let (kept, dropped) = without_geometry(text)?;
        let robot = urdf_rs::read_from_string(&kept)
            .map_err(|e| ModelError(format!("URDF does not parse: {e}")))?;
        let model = Model::from_urdf(&robot)?;
        let mut notes = Vec::new();
        if dropped > 0 {
            notes.push(format!(
                "ignored {dropped} <visual>, <collision> and <texture> elements (with their meshes and package:// paths): host-sim simulates each link's <inertial>, and its contacts come from plant.toml"
            ));
        }
        notes.extend(model.notes());
        Ok((model, notes))
    }

    /// Loads a URDF file.
    pub fn from_urdf_file(path: &std::path::Path) -> Result<Model, ModelError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| ModelError(format!("{}: {e}", path.display())))?;
        Model::from_urdf_str(&text).map_err(|e| ModelError(format!("{}: {e}", path.display())))
    }

    /// Builds the tree from a parsed URDF.
    pub fn from_urdf(robot: &urdf_rs::Robot) -> Result<Model, ModelError> {
        let links: HashMap<&str, &urdf_rs::Link> =
            robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        let mut children: HashMap<&str, Vec<&urdf_rs::Joint>> = HashMap::new();
        let mut has_parent = std::collections::HashSet::new();
        for j in &robot.joints {
            for end in [&j.parent.link, &j.child.link] {
                if !links.contains_key(end.as_str()) {
                    return Err(ModelError(format!(
                        "joint `{}` names unknown link `{end}`",
                        j.name
                    )));
                }
            }
            if !has_parent.insert(j.child.link.as_str()) {
                return Err(ModelError(format!(
                    "link `{}` has two parent joints",
                    j.child.link
                )));
            }
            children.entry(j.parent.link.as_str()).or_default().push(j);
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !has_parent.contains(n))
            .collect();
        let [root] = roots.as_slice() else {
            return Err(ModelError(format!(
                "expected one root link, found {}: {roots:?}",
                roots.len()
            )));
        };
        let (m0, i0) = link_inertia(links[root])?;
        let mut model = Model {
            bodies: vec![Body {
                name: root.to_string(),
                parent: None,
                joint: "floating_base".into(),
                tree: Xform::identity(),
                axis: Vector3::zeros(),
                prismatic: false,
                axis_index: None,
                tree_is_translation: true,
                inertia: i0,
                mass: m0,
                com: link_com(links[root]),
                limits: (f64::NEG_INFINITY, f64::INFINITY),
            }],
            frames: Vec::new(),
            gravity: Vector3::new(0.0, 0.0, -9.80665),
        };
        // Depth-first over links: (link, body it belongs to, link frame → body frame offset).
        let mut stack: Vec<(&str, usize, Xform)> = vec![(root, 0, Xform::identity())];
        while let Some((link, body, offset)) = stack.pop() {
            for j in children.get(link).map(Vec::as_slice).unwrap_or(&[]) {
                let child = j.child.link.as_str();
                let (m, inertia) = link_inertia(links[child])?;
                // Body frame → child link frame (at q = 0).
                let to_child = pose(&j.origin).compose(&offset);
                match j.joint_type {
                    urdf_rs::JointType::Fixed => {
                        let b = &mut model.bodies[body];
                        b.inertia += to_child.inertia_back(&inertia);
                        if m > 0.0 {
                            // The child's COM in the body frame, weighed in.
                            let c = to_child.e.transpose() * link_com(links[child]) + to_child.r;
                            b.com = (b.com * b.mass + c * m) / (b.mass + m);
                        }
                        b.mass += m;
                        model.frames.push(Frame {
                            name: child.to_string(),
                            body,
                            offset: to_child,
                        });
                        stack.push((child, body, to_child));
                    }
                    urdf_rs::JointType::Revolute
                    | urdf_rs::JointType::Continuous
                    | urdf_rs::JointType::Prismatic => {
                        let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                        let norm = a.norm();
                        if norm.is_nan() || norm <= 1e-9 {
                            return Err(ModelError(format!("joint `{}`: zero axis", j.name)));
                        }
                        let limits = if j.joint_type == urdf_rs::JointType::Continuous {
                            (f64::NEG_INFINITY, f64::INFINITY)
                        } else {
                            (j.limit.lower, j.limit.upper)
                        };
                        let axis = a / norm;
                        let prismatic = j.joint_type == urdf_rs::JointType::Prismatic;
                        model.bodies.push(Body {
                            name: child.to_string(),
                            parent: Some(body),
                            joint: j.name.clone(),
                            tree: to_child,
                            axis,
                            prismatic,
                            // The column-pick and plane-rotation fast paths are for rotations
                            // about a coordinate axis.
                            axis_index: (0..3)
                                .find(|&k| axis == Vector3::ith(k, 1.0))
                                .filter(|_| !prismatic),
                            tree_is_translation: to_child.e == Matrix3::identity(),
                            inertia,
                            mass: m,
                            com: link_com(links[child]),
                            limits,
                        });
                        stack.push((child, model.bodies.len() - 1, Xform::identity()));
                    }
                    ref other => {
                        return Err(ModelError(format!(
                            "joint `{}`: type {other:?} is not supported (revolute, continuous, prismatic, fixed)",
                            j.name
                        )));
                    }
                }
            }
        }
        Ok(model)
    }

    /// What loading the model left out or could not give full dynamics for, one line each:
    /// massless leaves of moving joints (kept as bodies without inertia, as Pinocchio does: the
    /// mass matrix is singular there and forward dynamics refuses the model).
    pub fn notes(&self) -> Vec<String> {
        (1..self.bodies.len())
            .filter(|&i| self.bodies[i].mass <= 0.0 && !self.bodies.iter().any(|c| c.parent == Some(i)))
            .map(|i| {
                format!(
                    "link `{}` is a massless leaf of moving joint `{}`: a body without inertia (as Pinocchio loads it); the mass matrix is singular there, so forward dynamics (ABA) refuses this model",
                    self.bodies[i].name, self.bodies[i].joint
                )
            })
            .collect()
    }

    /// Number of actuated joints.
    pub fn n_joints(&self) -> usize {
        self.bodies.len() - 1
    }

    /// Velocity dimension (6 + joints).
    pub fn nv(&self) -> usize {
        6 + self.n_joints()
    }

    /// Total mass.
    pub fn total_mass(&self) -> f64 {
        self.bodies.iter().map(|b| b.mass).sum()
    }

    /// Joint names in order (DOF 6 + i is joint i).
    pub fn joint_names(&self) -> Vec<&str> {
        self.bodies
            .iter()
            .skip(1)
            .map(|b| b.joint.as_str())
            .collect()
    }

    /// Index of the body named `link`, or of the body a fixed frame named `link` is attached to.
    pub fn body_of(&self, link: &str) -> Option<usize> {
        self.bodies
            .iter()
            .position(|b| b.name == link)
            .or_else(|| self.frames.iter().find(|f| f.name == link).map(|f| f.body))
    }

    /// Parent → body transform for joint angle `q` (body i ≥ 1; for a prismatic joint its
    /// travel in m).
    pub fn joint_xform(&self, i: usize, q: f64) -> Xform {
        if self.bodies[i].prismatic {
            self.joint_xform_prismatic(i, q)
        } else {
            self.joint_xform_trig(i, q.sin_cos())
        }
    }

    /// [`Model::joint_xform`] of a prismatic joint: the tree's transform, then a translation by
    /// `q` along the axis (Xⱼ has no rotation).
    pub fn joint_xform_prismatic(&self, i: usize, q: f64) -> Xform {
        let b = &self.bodies[i];
        Xform {
            e: Matrix3::identity(),
            r: q * b.axis,
        }
        .compose(&b.tree)
    }

    /// [`Model::joint_xform`] from the joint angle's (sin q, cos q).
    pub fn joint_xform_trig(&self, i: usize, (s, c): (f64, f64)) -> Xform {
        let b = &self.bodies[i];
        // The joint's rotation Eⱼ = R(axis, q)ᵀ, then the tree's: X = Xⱼ ∘ X_tree (Xⱼ has no
        // translation, so the origin stays the tree's).
        let ej = match b.axis_index {
            Some(k) => {
                let (u, v) = ((k + 1) % 3, (k + 2) % 3);
                let mut e = Matrix3::identity();
                e[(u, u)] = c;
                e[(v, v)] = c;
                e[(u, v)] = s;
                e[(v, u)] = -s;
                e
            }
            None => axis_angle_trig(&b.axis, s, c).transpose(),
        };
        Xform {
            e: if b.tree_is_translation {
                ej
            } else {
                ej * b.tree.e
            },
            r: b.tree.r,
        }
    }

    /// Whether every joint is revolute about a coordinate axis of its frame on a translation-only
    /// tree transform: the block-structured ABA ([`super::axes`]) applies.
    pub fn is_axis_tree(&self) -> bool {
        self.bodies
            .iter()
            .skip(1)
            .all(|b| !b.prismatic && b.axis_index.is_some() && b.tree_is_translation)
    }

    /// This model with every body on the general path (`axis_index = None`, the tree's
    /// rotation always applied): the reference the fast paths are tested against.
    pub fn without_fast_paths(&self) -> Model {
        let mut m = self.clone();
        for b in &mut m.bodies {
            b.axis_index = None;
            b.tree_is_translation = false;
        }
        m
    }
}

/// The rotational inertia about the COM and the COM of a 6×6 spatial inertia (for reporting).
pub fn com_of(i: &Matrix6<f64>) -> (f64, Vector3<f64>) {
    let m = i[(5, 5)];
    let mc = skew_inverse(&i.fixed_view::<3, 3>(0, 3).into_owned());
    (m, if m > 0.0 { mc / m } else { Vector3::zeros() })
}

fn skew_inverse(s: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(s[(2, 1)], s[(0, 2)], s[(1, 0)])
}

#[cfg(test)]
mod tests {
    use super::*;

    const PRIMUS: &str = include_str!("../../../../codegen/robot/primus.urdf");

    #[test]
    fn primus_loads_with_its_joints_and_mass() {
        let m = Model::from_urdf_str(PRIMUS).unwrap();
        assert_eq!(m.n_joints(), 15);
        assert!((m.total_mass() - 95.0).abs() < 1e-9);
        // The controller's mass is this URDF's, through codegen, not a copy.
        assert_eq!(m.total_mass(), firmware::generated::MASS_KG);
        assert_eq!(m.bodies[0].name, "pelvis");
        let names = m.joint_names();
        for j in hal::JOINT_NAMES {
            assert!(names.contains(&j), "joint {j} missing");
        }
        assert!(m.body_of("l_sole").is_some());
    }

    #[test]
    fn bad_urdfs_are_rejected_with_the_reason() {
        let e = Model::from_urdf_str("<robot name='x'><link name='a'/><joint name='j' type='fixed'><parent link='a'/><child link='nope'/></joint></robot>").unwrap_err();
        assert!(e.0.contains("unknown link `nope`"), "{e}");
        let bad = PRIMUS.replace("ixx=\"0.173333\"", "ixx=\"-5\"");
        let e = Model::from_urdf_str(&bad).unwrap_err();
        assert!(
            e.0.contains("pelvis") && e.0.contains("physically consistent"),
            "{e}"
        );
        assert!(Model::from_urdf_str("not xml").is_err());
    }
}
