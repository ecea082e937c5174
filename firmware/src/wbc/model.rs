//! The whole-body model from the generated robot tables: forward kinematics, the COM, point and
//! orientation Jacobians of the floating base, and Newton-Euler inverse dynamics with contact
//! wrenches. All in the world frame, `f32`, fixed size.
//!
//! Generalised velocity ν = (v_pelvis (world, 3), ω_pelvis (world, 3), q̇ (HAL order, 15)).
//! Body k is moved by HAL joint k; its parent is the pelvis or an earlier body.

use super::math3::*;
use crate::generated_robot as gr;
use hal::Side;
use nalgebra::SMatrix;

/// Actuated joints, the HAL's count: one body besides the pelvis per joint, HAL order.
pub use hal::N_JOINTS;
const _: () = assert!(
    gr::N_BODIES == N_JOINTS,
    "the generated robot has one body per HAL joint"
);
/// Generalised velocities: 6 for the floating base + N_JOINTS.
pub const NV: usize = 6 + N_JOINTS;

/// A rigid pose: world ← body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Origin in the world (m).
    pub pos: V3,
    /// Orientation: body axes in world coordinates.
    pub rot: Rot3,
}

impl Default for Pose {
    fn default() -> Self {
        Pose {
            pos: ZERO,
            rot: IDENTITY,
        }
    }
}

/// A 3 × NV Jacobian (nalgebra, column-major: each generalised velocity's column of three is
/// contiguous): a point's velocity or a body's angular velocity.
pub type Jac3 = SMatrix<f32, 3, NV>;

/// Writes the floating-base columns of a point's Jacobian at offset `r` from the pelvis origin,
/// v = v_pelvis + ω × r, i.e. [I, −[r]×], and zeroes the joint columns.
fn base_columns(r: V3, jac: &mut Jac3) {
    *jac = Jac3::zeros();
    for c in 0..3 {
        jac[(c, c)] = 1.0;
    }
    // Column 3 + c is e_c × r: v = v₀ + ω × r.
    jac.set_column(3, &V3::new(0.0, -r[2], r[1]));
    jac.set_column(4, &V3::new(r[2], 0.0, -r[0]));
    jac.set_column(5, &V3::new(-r[1], r[0], 0.0));
}

/// The robot's constant tables in `f32` (built once from [`crate::generated_robot`]).
#[derive(Debug, Clone)]
pub struct Model {
    parent: [Option<usize>; N_JOINTS],
    origin: [V3; N_JOINTS],
    origin_rot: [Rot3; N_JOINTS],
    axis: [V3; N_JOINTS],
    /// `Some(k)` when joint j's axis is the k-th coordinate axis and its origin has no rotation:
    /// the kinematics then turns two columns of the parent's rotation (a plane rotation) instead
    /// of two 3×3 products. `None`: the general path (Rodrigues).
    plane_axis: [Option<u8>; N_JOINTS],
    /// Joint limits (lower, upper) (rad).
    pub limits: [[f32; 2]; N_JOINTS],
    mass: [f32; N_JOINTS],
    com: [V3; N_JOINTS],
    inertia: [M3; N_JOINTS],
    pelvis_mass: f32,
    pelvis_com: V3,
    pelvis_inertia: M3,
    /// Total mass (kg).
    pub total_mass: f32,
    /// `ancestor[j][k]`: joint j moves body k (j = k or j is an ancestor of k).
    ancestor: [[bool; N_JOINTS]; N_JOINTS],
    sole_body: [usize; 2],
    sole_offset: [V3; 2],
}

/// Forward kinematics at one configuration.
#[derive(Debug, Clone, Copy)]
pub struct Kinematics {
    /// The pelvis pose.
    pub pelvis: Pose,
    /// Each body's pose (its joint frame).
    pub body: [Pose; N_JOINTS],
    /// Each joint's axis in the world.
    pub axis_w: [V3; N_JOINTS],
    /// Each body's COM in the world.
    pub com_w: [V3; N_JOINTS],
    /// Pelvis COM in the world.
    pub pelvis_com_w: V3,
    /// Whole-body COM.
    pub com: V3,
}

impl Kinematics {
    /// The same configuration moved rigidly by `t` (x ↦ R x + p for every point and frame): what
    /// [`Model::kinematics`] gives with the pelvis at `t ∘ pelvis`, without recomputing the tree.
    pub fn transformed(&self, t: &Pose) -> Kinematics {
        let point = |x: V3| t.rot * x + t.pos;
        let pose = |p: &Pose| Pose {
            pos: point(p.pos),
            rot: t.rot * p.rot,
        };
        Kinematics {
            pelvis: pose(&self.pelvis),
            body: self.body.map(|b| pose(&b)),
            axis_w: self.axis_w.map(|a| t.rot * a),
            com_w: self.com_w.map(point),
            pelvis_com_w: point(self.pelvis_com_w),
            com: point(self.com),
        }
    }
}

impl Default for Model {
    fn default() -> Self {
        Self::new()
    }
}

impl Model {
    /// The model of the generated tables.
    pub fn new() -> Model {
        let mut m = Model {
            parent: gr::BODY_PARENT,
            origin: [ZERO; N_JOINTS],
            origin_rot: [IDENTITY; N_JOINTS],
            axis: [ZERO; N_JOINTS],
            plane_axis: [None; N_JOINTS],
            limits: [[0.0; 2]; N_JOINTS],
            mass: [0.0; N_JOINTS],
            com: [ZERO; N_JOINTS],
            inertia: [M3::identity(); N_JOINTS],
            pelvis_mass: gr::PELVIS_MASS_KG as f32,
            pelvis_com: v3_from(&gr::PELVIS_COM_M),
            pelvis_inertia: m3_from(&gr::PELVIS_INERTIA),
            total_mass: gr::PELVIS_MASS_KG as f32,
            ancestor: [[false; N_JOINTS]; N_JOINTS],
            sole_body: gr::SOLE_BODY,
            sole_offset: [
                v3_from(&gr::SOLE_OFFSET_M[0]),
                v3_from(&gr::SOLE_OFFSET_M[1]),
            ],
        };
        for k in 0..N_JOINTS {
            m.origin[k] = v3_from(&gr::JOINT_ORIGIN_M[k]);
            m.origin_rot[k] = rot3_from(&gr::JOINT_ORIGIN_ROT[k]);
            m.axis[k] = v3_from(&gr::JOINT_AXIS[k]);
            m.plane_axis[k] = if m.origin_rot[k] == IDENTITY {
                (0..3u8).find(|&c| m.axis[k] == V3::ith(c as usize, 1.0))
            } else {
                None
            };
            m.limits[k] = [
                gr::JOINT_LIMITS_RAD[k][0] as f32,
                gr::JOINT_LIMITS_RAD[k][1] as f32,
            ];
            m.mass[k] = gr::BODY_MASS_KG[k] as f32;
            m.com[k] = v3_from(&gr::BODY_COM_M[k]);
            m.inertia[k] = m3_from(&gr::BODY_INERTIA[k]);
            m.total_mass += m.mass[k];
            // Walk up from k (at most N_JOINTS hops: parents precede children).
            let mut b = Some(k);
            for _ in 0..N_JOINTS {
                match b {
                    Some(j) if j < N_JOINTS => {
                        m.ancestor[j][k] = true;
                        b = m.parent[j];
                    }
                    _ => break,
                }
            }
        }
        m
    }

    /// Scales every mass and inertia by `factor` (a model-error knob for tests).
    pub fn scale_masses(&mut self, factor: f32) {
        self.pelvis_mass *= factor;
        self.total_mass *= factor;
        for k in 0..N_JOINTS {
            self.mass[k] *= factor;
            self.inertia[k] *= factor;
        }
        self.pelvis_inertia *= factor;
    }

    /// Forward kinematics with the pelvis at `pelvis` and joint angles `q`.
    pub fn kinematics(&self, pelvis: &Pose, q: &[f32; N_JOINTS]) -> Kinematics {
        let mut k = Kinematics {
            pelvis: *pelvis,
            body: [Pose::default(); N_JOINTS],
            axis_w: [ZERO; N_JOINTS],
            com_w: [ZERO; N_JOINTS],
            pelvis_com_w: pelvis.pos + pelvis.rot * self.pelvis_com,
            com: ZERO,
        };
        let mut mc = self.pelvis_mass * k.pelvis_com_w;
        for j in 0..N_JOINTS {
            let p = match self.parent[j] {
                Some(i) if i < j => k.body[i],
                _ => *pelvis,
            };
            let (rot, axis_w) = match self.plane_axis[j] {
                Some(c) => {
                    // R · Rot_c(q): columns u, v of R turn; the axis is column c.
                    let c = (c as usize).min(2);
                    let (u, v) = ((c + 1) % 3, (c + 2) % 3);
                    let (sn, cs) = crate::num::sin_cos_f32(q[j]);
                    let mut r = p.rot.into_inner();
                    let (a, b) = (r.column(u).into_owned(), r.column(v).into_owned());
                    r.set_column(u, &(a * cs + b * sn));
                    r.set_column(v, &(b * cs - a * sn));
                    (Rot3::from_matrix_unchecked(r), r.column(c).into_owned())
                }
                None => {
                    let r = p.rot * self.origin_rot[j] * axis_angle(&self.axis[j], q[j]);
                    (r, r * self.axis[j])
                }
            };
            let pos = p.pos + p.rot * self.origin[j];
            k.body[j] = Pose { pos, rot };
            k.axis_w[j] = axis_w;
            k.com_w[j] = pos + rot * self.com[j];
            mc += self.mass[j] * k.com_w[j];
        }
        k.com = (1.0 / self.total_mass) * mc;
        k
    }

    /// The pose of a sole frame (the F/T sensor origin).
    pub fn sole(&self, k: &Kinematics, side: Side) -> Pose {
        let s = side.index();
        let b = k.body[self.sole_body(side)];
        Pose {
            pos: b.pos + b.rot * self.sole_offset[s],
            rot: b.rot,
        }
    }

    /// Body carrying sole `side`.
    pub fn sole_body(&self, side: Side) -> usize {
        self.sole_body[side.index()].min(N_JOINTS - 1)
    }

    /// Translational Jacobian (3 × NV) of the world point `p` fixed to `body` (None = pelvis).
    pub fn point_jacobian(&self, k: &Kinematics, body: Option<usize>, p: V3) -> Jac3 {
        let mut jac = Jac3::zeros();
        self.point_jacobian_into(k, body, p, &mut jac);
        jac
    }

    /// [`Model::point_jacobian`] written into `jac` (every entry: no zeroing needed before).
    pub fn point_jacobian_into(&self, k: &Kinematics, body: Option<usize>, p: V3, jac: &mut Jac3) {
        base_columns(p - k.pelvis.pos, jac);
        if let Some(b) = body {
            for j in 0..N_JOINTS {
                if b < N_JOINTS && self.ancestor[j][b] {
                    jac.set_column(6 + j, &k.axis_w[j].cross(&(p - k.body[j].pos)));
                }
            }
        }
    }

    /// Angular-velocity Jacobian (3 × NV) of `body` (None = pelvis), written into `jac` (every
    /// entry).
    pub fn rotation_jacobian_into(&self, k: &Kinematics, body: Option<usize>, jac: &mut Jac3) {
        *jac = Jac3::zeros();
        for a in 0..3 {
            jac[(a, 3 + a)] = 1.0;
        }
        if let Some(b) = body {
            for j in 0..N_JOINTS {
                if b < N_JOINTS && self.ancestor[j][b] {
                    jac.set_column(6 + j, &k.axis_w[j]);
                }
            }
        }
    }

    /// COM Jacobian (3 × NV): ċ = J ν.
    pub fn com_jacobian(&self, k: &Kinematics) -> Jac3 {
        let mut jac = Jac3::zeros();
        self.com_jacobian_into(k, &mut jac);
        jac
    }

    /// [`Model::com_jacobian`] written into `jac` (every entry).
    pub fn com_jacobian_into(&self, k: &Kinematics, jac: &mut Jac3) {
        base_columns(k.com - k.pelvis.pos, jac);
        let inv_m = 1.0 / self.total_mass;
        // Mass and mass-weighted COM of the subtree each joint moves, accumulated from the leaves
        // (parents precede children).
        let mut sub_mc = [ZERO; N_JOINTS];
        let mut sub_m = [0.0f32; N_JOINTS];
        for b in (0..N_JOINTS).rev() {
            sub_mc[b] += self.mass[b] * k.com_w[b];
            sub_m[b] += self.mass[b];
            if let Some(p) = self.parent[b]
                && p < b
            {
                let child = sub_mc[b];
                sub_mc[p] += child;
                sub_m[p] += sub_m[b];
            }
        }
        for j in 0..N_JOINTS {
            let (mc, m) = (sub_mc[j], sub_m[j]);
            if m > 0.0 {
                let col = k.axis_w[j].cross(&(mc - m * k.body[j].pos));
                jac.set_column(6 + j, &(col * inv_m));
            }
        }
    }

    /// Floating-base inverse dynamics by Newton-Euler in world coordinates: the joint torques and
    /// the residual wrench on the pelvis (force, torque about the pelvis origin) that produce the
    /// accelerations `dnu` at velocity `nu` under gravity `g` (world, e.g. (0, 0, −9.81)) with
    /// the given external wrenches (force, torque about the sole origin) at the soles. A residual
    /// of zero means the contact wrenches are consistent with the base acceleration asked for.
    pub fn inverse_dynamics(
        &self,
        k: &Kinematics,
        nu: &[f32; NV],
        dnu: &[f32; NV],
        g: V3,
        soles: &[(V3, V3); 2],
    ) -> ([f32; N_JOINTS], (V3, V3)) {
        // Forward pass: angular velocity/acceleration and origin acceleration of each body.
        let w0 = V3::new(nu[3], nu[4], nu[5]);
        let dw0 = V3::new(dnu[3], dnu[4], dnu[5]);
        let a0 = V3::new(dnu[0], dnu[1], dnu[2]);
        let mut w = [ZERO; N_JOINTS];
        let mut dw = [ZERO; N_JOINTS];
        let mut ao = [ZERO; N_JOINTS];
        for j in 0..N_JOINTS {
            let (wp, dwp, ap, op) = match self.parent[j] {
                Some(i) if i < j => (w[i], dw[i], ao[i], k.body[i].pos),
                _ => (w0, dw0, a0, k.pelvis.pos),
            };
            let r = k.body[j].pos - op;
            ao[j] = ap + (dwp.cross(&r) + wp.cross(&wp.cross(&r)));
            let s = k.axis_w[j];
            w[j] = wp + nu[6 + j] * s;
            dw[j] = dwp + (dnu[6 + j] * s + wp.cross(&(nu[6 + j] * s)));
        }
        // Backward pass: force and torque (about the body origin) each body passes to its parent.
        let mut f = [ZERO; N_JOINTS];
        let mut n = [ZERO; N_JOINTS];
        let body_wrench =
            |m: f32, c: V3, o: V3, ao: V3, w: V3, dw: V3, i_local: &M3, rot: &Rot3| {
                let r = c - o;
                let ac = ao + (dw.cross(&r) + w.cross(&w.cross(&r)));
                let fi = m * (ac - g);
                let iw = rotate_inertia(rot, i_local);
                let ni = (iw * dw + w.cross(&(iw * w))) + r.cross(&fi);
                (fi, ni)
            };
        for j in 0..N_JOINTS {
            let (fi, ni) = body_wrench(
                self.mass[j],
                k.com_w[j],
                k.body[j].pos,
                ao[j],
                w[j],
                dw[j],
                &self.inertia[j],
                &k.body[j].rot,
            );
            f[j] = fi;
            n[j] = ni;
        }
        for (side, (fe, te)) in Side::BOTH.into_iter().zip(soles) {
            let b = self.sole_body(side);
            let p = self.sole(k, side).pos;
            f[b] -= *fe;
            n[b] -= *te + (p - k.body[b].pos).cross(fe);
        }
        let mut tau = [0.0; N_JOINTS];
        let (f0, n0) = body_wrench(
            self.pelvis_mass,
            k.pelvis_com_w,
            k.pelvis.pos,
            a0,
            w0,
            dw0,
            &self.pelvis_inertia,
            &k.pelvis.rot,
        );
        let (mut fb, mut nb) = (f0, n0);
        for j in (0..N_JOINTS).rev() {
            tau[j] = k.axis_w[j].dot(&n[j]);
            let (op, np) = match self.parent[j] {
                Some(i) if i < j => (k.body[i].pos, i),
                _ => (k.pelvis.pos, N_JOINTS),
            };
            let moment = n[j] + (k.body[j].pos - op).cross(&f[j]);
            let fj = f[j];
            if np < N_JOINTS {
                f[np] += fj;
                n[np] += moment;
            } else {
                fb += fj;
                nb += moment;
            }
        }
        (tau, (fb, nb))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moving_the_kinematics_rigidly_equals_recomputing_them() {
        let m = Model::new();
        let q = core::array::from_fn(|j| 0.1 * j as f32 - 0.5);
        let rot = rot_z(0.7) * axis_angle(&V3::x(), 0.2);
        let base = Pose {
            pos: ZERO,
            rot: axis_angle(&V3::y(), 0.1),
        };
        let t = Pose {
            pos: V3::new(0.3, -0.2, 0.9),
            rot,
        };
        let moved = m.kinematics(&base, &q).transformed(&t);
        let direct = m.kinematics(
            &Pose {
                pos: t.pos,
                rot: rot * base.rot,
            },
            &q,
        );
        let close = |a: V3, b: V3| (a - b).norm() < 1e-5;
        assert!(close(moved.com, direct.com));
        for j in 0..N_JOINTS {
            assert!(close(moved.body[j].pos, direct.body[j].pos));
            assert!(close(moved.com_w[j], direct.com_w[j]));
            assert!(close(moved.axis_w[j], direct.axis_w[j]));
            for r in 0..3 {
                let row = |p: &Pose| p.rot.matrix().row(r).transpose();
                assert!(close(row(&moved.body[j]), row(&direct.body[j])));
            }
        }
    }

    /// The plane-rotation path of coordinate-axis joints gives the general (Rodrigues) path's
    /// kinematics; the robot's joints all take it.
    #[test]
    fn plane_rotation_kinematics_match_the_general_path() {
        let fast = Model::new();
        assert!(fast.plane_axis.iter().all(|a| a.is_some()));
        let mut general = fast.clone();
        general.plane_axis = [None; N_JOINTS];
        let base = Pose {
            pos: V3::new(0.1, -0.2, 0.9),
            rot: rot_z(0.4) * axis_angle(&V3::x(), 0.15),
        };
        for t in 0..20 {
            let q: [f32; N_JOINTS] =
                core::array::from_fn(|j| 0.3 * libm::sinf(0.7 * (j + 3 * t) as f32));
            let (a, b) = (fast.kinematics(&base, &q), general.kinematics(&base, &q));
            let close = |x: V3, y: V3| (x - y).norm() < 2e-6;
            assert!(close(a.com, b.com));
            for j in 0..N_JOINTS {
                assert!(close(a.body[j].pos, b.body[j].pos) && close(a.axis_w[j], b.axis_w[j]));
                for r in 0..3 {
                    let row = |p: &Pose| p.rot.matrix().row(r).transpose();
                    assert!(close(row(&a.body[j]), row(&b.body[j])), "joint {j}");
                }
            }
        }
    }

    /// Every column of the sole-point and COM Jacobians (base translation, base rotation about
    /// world axes, each joint) against central differences of the forward kinematics.
    #[test]
    fn point_and_com_jacobians_match_finite_differences() {
        let m = Model::new();
        let q0: [f32; N_JOINTS] = core::array::from_fn(|j| 0.05 * j as f32 - 0.3);
        let rot0 = rot_z(0.4) * axis_angle(&V3::x(), 0.15);
        let base = Pose {
            pos: V3::new(0.1, -0.2, 0.9),
            rot: rot0,
        };
        let k0 = m.kinematics(&base, &q0);
        let side = Side::Right;
        let p0 = m.sole(&k0, side).pos;
        let jp = m.point_jacobian(&k0, Some(m.sole_body(side)), p0);
        let jc = m.com_jacobian(&k0);
        let h = 1e-3f32;
        for c in 0..NV {
            // The configuration moved by ±h along generalised velocity c.
            let at = |s: f32| {
                let mut pelvis = base;
                let mut q = q0;
                match c {
                    0..3 => pelvis.pos[c] += s,
                    3..6 => {
                        pelvis.rot = axis_angle(&V3::ith(c - 3, 1.0), s) * rot0;
                    }
                    _ => q[c - 6] += s,
                }
                let k = m.kinematics(&pelvis, &q);
                // The sole point fixed in its body, and the COM.
                let b = &k.body[m.sole_body(side)];
                let b0 = &k0.body[m.sole_body(side)];
                let local = b0.rot.inverse() * (p0 - b0.pos);
                (b.rot * local + b.pos, k.com)
            };
            let (pp, cp) = at(h);
            let (pm, cm) = at(-h);
            for a in 0..3 {
                let dp = (pp[a] - pm[a]) / (2.0 * h);
                let dc = (cp[a] - cm[a]) / (2.0 * h);
                assert!(
                    (dp - jp[(a, c)]).abs() < 2e-3,
                    "sole J[{a}][{c}] {} vs {dp}",
                    jp[(a, c)]
                );
                assert!(
                    (dc - jc[(a, c)]).abs() < 2e-3,
                    "COM J[{a}][{c}] {} vs {dc}",
                    jc[(a, c)]
                );
            }
        }
    }
}
