//! Floating-base rigid-body algorithms (Featherstone, *Rigid Body Dynamics Algorithms*, 2008):
//! forward kinematics, RNEA (inverse dynamics), CRBA (mass matrix) and ABA (forward dynamics),
//! with energy and momentum for checks. All work happens in a [`Workspace`] allocated once per
//! model: no heap allocation per call.
//!
//! Gravity enters as a fictitious acceleration of the base, a₀′ = a₀ − a_g (Featherstone §5.3),
//! so every algorithm includes it without per-body gravity forces.

use super::model::Model;
use super::spatial::{SVec, Xform, ang, cross_force, cross_motion, lin, svec};
use super::workspace::gravity_base;
pub use super::workspace::{State, Workspace};
use nalgebra::{DMatrix, DVector, Matrix6, UnitQuaternion, Vector3, Vector6};

/// Motion subspace of body i ≥ 1: a rotation about its axis, or a translation along it.
fn s_of(model: &Model, i: usize) -> SVec {
    let b = &model.bodies[i];
    if b.prismatic {
        svec(&Vector3::zeros(), &b.axis)
    } else {
        svec(&b.axis, &Vector3::zeros())
    }
}

/// `m · S` for body i's motion subspace S: column k of `m` for a coordinate axis.
fn times_s(model: &Model, i: usize, m: &Matrix6<f64>) -> SVec {
    match model.bodies[i].axis_index {
        Some(k) => m.column(k).into_owned(),
        None => m * s_of(model, i),
    }
}

/// `Sᵀ · f` for body i's motion subspace S: entry k of `f` for a coordinate axis.
fn s_dot(model: &Model, i: usize, f: &SVec) -> f64 {
    match model.bodies[i].axis_index {
        Some(k) => f[k],
        None => s_of(model, i).dot(f),
    }
}

/// `S · q̇` for body i: the joint's spatial velocity (or acceleration) in body coordinates.
fn s_times(model: &Model, i: usize, qd: f64) -> SVec {
    match model.bodies[i].axis_index {
        Some(k) => SVec::ith(k, qd),
        None => s_of(model, i) * qd,
    }
}

/// Forward kinematics: transforms and (if `with_velocity`) body velocities.
pub fn kinematics(model: &Model, s: &State, ws: &mut Workspace, with_velocity: bool) {
    kinematics_with(model, s, ws, with_velocity, f64::sin_cos);
}

/// [`kinematics`] with the joint angles' sines and cosines from `sin_cos`.
pub fn kinematics_with(
    model: &Model,
    s: &State,
    ws: &mut Workspace,
    with_velocity: bool,
    sin_cos: fn(f64) -> (f64, f64),
) {
    let rot = s.base_rot.to_rotation_matrix().into_inner();
    ws.x_world[0] = Xform {
        e: rot.transpose(),
        r: s.base_pos,
    };
    ws.x_parent[0] = ws.x_world[0];
    if with_velocity {
        ws.vel[0] = s.v.fixed_rows::<6>(0).into_owned();
    }
    for i in 1..model.bodies.len() {
        let b = &model.bodies[i];
        let p = b.parent.unwrap_or(0);
        ws.joint_trig[i] = sin_cos(s.q[i - 1]);
        if let (Some(k), true) = (b.axis_index, b.tree_is_translation) {
            super::axes::kinematics_body(ws, i, p, k, &b.tree.r, with_velocity.then(|| s.v[5 + i]));
            continue;
        }
        ws.x_parent[i] = if b.prismatic {
            model.joint_xform_prismatic(i, s.q[i - 1])
        } else {
            model.joint_xform_trig(i, ws.joint_trig[i])
        };
        ws.x_world[i] = ws.x_parent[i].compose(&ws.x_world[p]);
        if with_velocity {
            ws.vel[i] = ws.x_parent[i].motion(&ws.vel[p]) + s_times(model, i, s.v[5 + i]);
        }
    }
}

/// Inverse dynamics (RNEA): the generalised forces τ (base wrench in base coordinates, then joint
/// torques) that produce accelerations `a` (same layout as ν) at state `s`, with external
/// wrenches `f_ext[i]` on body i (body coordinates). Writes τ into `tau`.
pub fn rnea(
    model: &Model,
    s: &State,
    a: &DVector<f64>,
    f_ext: &[SVec],
    ws: &mut Workspace,
    tau: &mut DVector<f64>,
) {
    kinematics(model, s, ws, true);
    let ag = gravity_base(model, ws);
    ws.acc[0] = a.fixed_rows::<6>(0).into_owned() - ag;
    for i in 0..model.bodies.len() {
        if i > 0 {
            let p = model.bodies[i].parent.unwrap_or(0);
            let si = s_of(model, i);
            ws.acc[i] = ws.x_parent[i].motion(&ws.acc[p])
                + si * a[5 + i]
                + cross_motion(&ws.vel[i], &si) * s.v[5 + i];
        }
        let inr = &model.bodies[i].inertia;
        ws.force[i] = inr * ws.acc[i] + cross_force(&ws.vel[i], &(inr * ws.vel[i]))
            - f_ext.get(i).copied().unwrap_or_else(SVec::zeros);
    }
    for i in (1..model.bodies.len()).rev() {
        tau[5 + i] = s_of(model, i).dot(&ws.force[i]);
        let p = model.bodies[i].parent.unwrap_or(0);
        let back = ws.x_parent[i].force_back(&ws.force[i]);
        ws.force[p] += back;
    }
    tau.fixed_rows_mut::<6>(0).copy_from(&ws.force[0]);
}

/// Joint-space mass matrix (CRBA) into `m` (nv × nv).
pub fn crba(model: &Model, s: &State, ws: &mut Workspace, m: &mut DMatrix<f64>) {
    kinematics(model, s, ws, false);
    let n = model.bodies.len();
    for i in 0..n {
        ws.ic[i] = model.bodies[i].inertia;
    }
    for i in (1..n).rev() {
        let p = model.bodies[i].parent.unwrap_or(0);
        let back = ws.x_parent[i].inertia_back(&ws.ic[i]);
        ws.ic[p] += back;
    }
    m.fill(0.0);
    m.fixed_view_mut::<6, 6>(0, 0).copy_from(&ws.ic[0]);
    for i in 1..n {
        let si = s_of(model, i);
        let mut f = ws.ic[i] * si;
        m[(5 + i, 5 + i)] = si.dot(&f);
        let mut j = i;
        while let Some(p) = model.bodies[j].parent {
            f = ws.x_parent[j].force_back(&f);
            if p == 0 {
                for k in 0..6 {
                    m[(5 + i, k)] = f[k];
                    m[(k, 5 + i)] = f[k];
                }
            } else {
                let v = s_of(model, p).dot(&f);
                m[(5 + i, 5 + p)] = v;
                m[(5 + p, 5 + i)] = v;
            }
            j = p;
        }
    }
}

/// Forward dynamics (floating-base ABA): accelerations ν̇ for generalised forces `tau` (the base
/// entries are an external wrench on the base, normally zero) and external wrenches `f_ext`.
/// Writes ν̇ into `acc`. Returns false if the base's articulated inertia is singular.
pub fn aba(
    model: &Model,
    s: &State,
    tau: &DVector<f64>,
    f_ext: &[SVec],
    ws: &mut Workspace,
    acc: &mut DVector<f64>,
) -> bool {
    kinematics(model, s, ws, true);
    aba_prepared(model, s, tau, f_ext, ws, acc)
}

/// [`aba`] for a workspace whose kinematics (with velocities) are already those of `s`, as after
/// [`kinematics`]`(model, s, ws, true)`: saves the second pass when the caller needed the
/// kinematics first (e.g. for contact forces). An axis tree ([`Model::is_axis_tree`], the
/// robot) takes the block-structured ABA of [`super::axes`]; any other tree [`aba_dense`].
pub fn aba_prepared(
    model: &Model,
    s: &State,
    tau: &DVector<f64>,
    f_ext: &[SVec],
    ws: &mut Workspace,
    acc: &mut DVector<f64>,
) -> bool {
    if model.is_axis_tree() {
        super::axes::aba(model, &s.v, tau, f_ext, ws, acc)
    } else {
        aba_dense(model, s, tau, f_ext, ws, acc)
    }
}

/// [`aba_prepared`] by dense 6 × 6 articulated inertias on every tree: the general path, and on
/// an axis tree the reference the block-structured ABA is tested against (it was the plant's
/// ABA before; [`crate::plant::sim::Kernel::Reference`] runs it).
pub fn aba_dense(
    model: &Model,
    s: &State,
    tau: &DVector<f64>,
    f_ext: &[SVec],
    ws: &mut Workspace,
    acc: &mut DVector<f64>,
) -> bool {
    let n = model.bodies.len();
    ws.ia.copy_from_slice(&ws.rigid_dense);
    for i in 0..n {
        let inr = &ws.rigid_dense[i];
        let h = if ws.rigid_form[i].is_some() {
            rigid_times(inr, &ws.vel[i])
        } else {
            inr * ws.vel[i]
        };
        ws.pa[i] = cross_force(&ws.vel[i], &h) - f_ext.get(i).copied().unwrap_or_else(SVec::zeros);
        ws.c[i] = if i == 0 {
            SVec::zeros()
        } else {
            cross_motion(&ws.vel[i], &s_times(model, i, s.v[5 + i]))
        };
    }
    ws.pa[0] -= tau.fixed_rows::<6>(0).into_owned();
    for i in (1..n).rev() {
        ws.u_vec[i] = times_s(model, i, &ws.ia[i]);
        ws.d[i] = s_dot(model, i, &ws.u_vec[i]);
        ws.u[i] = tau[5 + i] - s_dot(model, i, &ws.pa[i]);
        let ui = ws.u_vec[i];
        let ia = ws.ia[i] - ui * (ui.transpose() / ws.d[i]);
        let b = &model.bodies[i];
        let ic = match b.axis_index {
            Some(k) => times_bias(&ia, &ws.c[i], k),
            None => ia * ws.c[i],
        };
        let pa = ws.pa[i] + ic + ui * (ws.u[i] / ws.d[i]);
        let p = b.parent.unwrap_or(0);
        let x = &ws.x_parent[i];
        match b.axis_index {
            Some(k) if b.tree_is_translation => {
                x.add_inertia_back_plane(&ia, k, ws.joint_trig[i], &mut ws.ia[p])
            }
            _ => ws.ia[p] += x.inertia_back(&ia),
        };
        let pa_back = x.force_back(&pa);
        ws.pa[p] += pa_back;
    }
    let Some(chol) = ws.ia[0].cholesky() else {
        return false;
    };
    ws.acc[0] = -chol.solve(&ws.pa[0]);
    for i in 1..n {
        let p = model.bodies[i].parent.unwrap_or(0);
        let a = ws.x_parent[i].motion(&ws.acc[p]) + ws.c[i];
        let qdd = (ws.u[i] - ws.u_vec[i].dot(&a)) / ws.d[i];
        ws.acc[i] = a + s_times(model, i, qdd);
        acc[5 + i] = qdd;
    }
    let ag = gravity_base(model, ws);
    acc.fixed_rows_mut::<6>(0).copy_from(&(ws.acc[0] + ag));
    true
}

/// `ia · c` for the velocity product c = v ×ₘ S q̇ of a revolute joint about coordinate axis
/// `k`, whose entries k and 3 + k are zeros: the other columns summed in nalgebra's order, so
/// the same values as `ia * c`.
#[inline(always)]
fn times_bias(ia: &Matrix6<f64>, c: &SVec, k: usize) -> SVec {
    #[inline(always)]
    fn cols<const A: usize, const B: usize, const C: usize, const D: usize>(
        ia: &Matrix6<f64>,
        c: &SVec,
    ) -> SVec {
        let m = &ia.data.0; // m[col][row]
        SVec::from_fn(|r, _| {
            let mut t = m[A][r] * c[A];
            t += m[B][r] * c[B];
            t += m[C][r] * c[C];
            t += m[D][r] * c[D];
            t
        })
    }
    match k {
        0 => cols::<1, 2, 4, 5>(ia, c),
        1 => cols::<0, 2, 3, 5>(ia, c),
        2 => cols::<0, 1, 3, 4>(ia, c),
        _ => ia * c,
    }
}

/// `inr · v` for a rigid inertia [A (mc)×; −(mc)× m·1] (to the bit: [`Blocks::rigid_form`]),
/// its structural zeros left out: each entry summed over the columns in nalgebra's order, so
/// the same values as `inr * v`.
#[inline(always)]
fn rigid_times(inr: &Matrix6<f64>, v: &SVec) -> SVec {
    let m = &inr.data.0; // m[col][row]
    let mut h = SVec::zeros();
    for r in 0..3 {
        // Row r: A's three columns, then B's two off the diagonal.
        let (y, z) = ((r + 1) % 3, (r + 2) % 3);
        let mut t = m[0][r] * v[0];
        t += m[1][r] * v[1];
        t += m[2][r] * v[2];
        let (j, k) = if y < z { (y, z) } else { (z, y) };
        t += m[3 + j][r] * v[3 + j];
        t += m[3 + k][r] * v[3 + k];
        h[r] = t;
        // Row 3 + r: Bᵀ's two off the diagonal, then m.
        let mut t = m[j][3 + r] * v[j];
        t += m[k][3 + r] * v[k];
        t += m[3 + r][3 + r] * v[3 + r];
        h[3 + r] = t;
    }
    h
}

/// Kinetic and potential energy (T, U) at `s` (U = −Σ mᵢ g·cᵢ).
pub fn energy(model: &Model, s: &State, ws: &mut Workspace) -> (f64, f64) {
    kinematics(model, s, ws, true);
    let mut t = 0.0;
    let mut u = 0.0;
    for (i, b) in model.bodies.iter().enumerate() {
        t += 0.5 * ws.vel[i].dot(&(b.inertia * ws.vel[i]));
        let (m, c) = super::model::com_of(&b.inertia);
        let c_world = ws.x_world[i].e.transpose() * c + ws.x_world[i].r;
        u -= m * model.gravity.dot(&c_world);
    }
    (t, u)
}

/// Total spatial momentum [angular about the world origin; linear] in world coordinates.
pub fn momentum(model: &Model, s: &State, ws: &mut Workspace) -> Vector6<f64> {
    kinematics(model, s, ws, true);
    let mut h = Vector6::zeros();
    for (i, b) in model.bodies.iter().enumerate() {
        h += ws.x_world[i].force_back(&(b.inertia * ws.vel[i]));
    }
    h
}

/// Whole-body COM in world coordinates.
pub fn center_of_mass(model: &Model, s: &State, ws: &mut Workspace) -> Vector3<f64> {
    kinematics(model, s, ws, false);
    let mut mc = Vector3::zeros();
    for (i, b) in model.bodies.iter().enumerate() {
        let (m, c) = super::model::com_of(&b.inertia);
        mc += m * (ws.x_world[i].e.transpose() * c + ws.x_world[i].r);
    }
    mc / model.total_mass()
}

/// Time derivative of the configuration: (ṗ, base angular velocity in base coordinates, q̇).
pub fn config_rates(s: &State) -> (Vector3<f64>, Vector3<f64>, DVector<f64>) {
    let v6: Vector6<f64> = s.v.fixed_rows::<6>(0).into_owned();
    let pdot = s.base_rot * lin(&v6);
    let n = s.q.len();
    (pdot, ang(&v6), s.v.rows(6, n).into_owned())
}

/// Advances the configuration by `dt` with velocity-derived rates (p, R, q) and returns it.
pub fn integrate_config(
    s: &State,
    pdot: &Vector3<f64>,
    omega_body: &Vector3<f64>,
    qdot: &DVector<f64>,
    dt: f64,
) -> State {
    let dq = UnitQuaternion::from_scaled_axis(omega_body * dt);
    State {
        base_pos: s.base_pos + pdot * dt,
        base_rot: s.base_rot * dq,
        q: &s.q + qdot * dt,
        v: s.v.clone(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::dynamics::blocks::Blocks;
    use crate::plant::dynamics::spatial::spatial_inertia;
    use nalgebra::Matrix3;
    use rand::{RngExt, SeedableRng};

    fn bits(v: &SVec) -> [u64; 6] {
        std::array::from_fn(|i| v[i].to_bits())
    }

    /// The reference ABA's products with structural zeros left out give nalgebra's products to
    /// the bit: a rigid inertia times a velocity, and an articulated inertia times the velocity
    /// product of a joint about each coordinate axis (whose entries k and 3 + k are zeros).
    #[test]
    fn products_without_the_zeros_equal_nalgebras_to_the_bit() {
        let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for _ in 0..2000 {
            let mut x = || r.random_range(-2.0f64..2.0);
            let c = Vector3::new(x(), x(), x());
            let l = Matrix3::from_fn(|_, _| x());
            let inr = spatial_inertia(x().abs() + 0.1, &c, &(l * l.transpose()));
            assert!(Blocks::from_matrix(&inr).rigid_form().is_some());
            let v = SVec::from_fn(|_, _| x());
            assert_eq!(bits(&rigid_times(&inr, &v)), bits(&(inr * v)));
            let m = Matrix6::from_fn(|_, _| x());
            let ia = m * m.transpose();
            for k in 0..3 {
                let s = SVec::ith(k, x());
                let bias = cross_motion(&v, &s);
                assert_eq!(bias[k].abs() + bias[3 + k].abs(), 0.0);
                assert_eq!(bits(&times_bias(&ia, &bias, k)), bits(&(ia * bias)));
            }
        }
    }
}
