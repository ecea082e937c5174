//! Forward dynamics (ABA) specialised for the plant's kind of tree: every joint revolute about a
//! coordinate axis k of its own frame, every tree transform a pure translation r (every joint of
//! primus.urdf; [`Model::is_axis_tree`]). The algorithm is [`super::algorithms::aba_dense`]'s
//! (Featherstone's), with the structure written out instead of 6 × 6 products:
//!
//! - an articulated inertia is kept as its 3 × 3 blocks [A B; Bᵀ C] ([`super::blocks::Blocks`]), A and C
//!   symmetric to the bit (each off-diagonal entry computed once);
//! - S = eₖ, so U = Iᴬ S is column k, D = Aₖₖ, and the projected inertia Iᵃ = Iᴬ − U Uᵀ/D
//!   annihilates S exactly: row and column k of its A and row k of its B are set to zero, not
//!   computed;
//! - the joint's velocity product c = v ×ₘ S q̇ has no k components;
//! - Eᵀ(·)E is a plane rotation that mixes rows and columns u, v = k + 1, k + 2 (mod 3), which
//!   keeps those zeros; the translation's terms skip them too.
//!
//! Each axis is its own instance (const generic), so every index is a constant. The rounding
//! differs from the dense path's (whose articulated inertias are symmetric only to rounding);
//! `tests/dynamics.rs` holds the two equal to 1e-11 and the invariant tests run on both.

use super::blocks::{Blocks, M3};
use super::model::Model;
use super::spatial::{SVec, Xform, cross_force};
use super::workspace::{Workspace, gravity_base};
use nalgebra::{DVector, Matrix3, Matrix6, Vector3};

/// `f::<K>(args)` for the joint axis `k` (`Some(0..3)`; each axis its own instance, so its
/// indices are constants).
macro_rules! on_axis {
    ($k:expr, $f:ident($($a:expr),* $(,)?)) => {
        match $k {
            Some(0) => $f::<0>($($a),*),
            Some(1) => $f::<1>($($a),*),
            _ => $f::<2>($($a),*),
        }
    };
}

/// r × (column j of m), for every j: the matrix R·m with R = r×.
#[inline(always)]
fn cross_cols(r: &[f64; 3], m: &M3) -> M3 {
    std::array::from_fn(|x| {
        let (y, z) = ((x + 1) % 3, (x + 2) % 3);
        std::array::from_fn(|j| r[y] * m[z][j] - r[z] * m[y][j])
    })
}

/// What a body's backward step keeps for the forward pass: U, D and u.
struct Joint {
    u_vec: SVec,
    d: f64,
    inv_d: f64,
    u: f64,
}

/// The backward step of a body whose joint turns about axis `K` by the angle of (s, c), with
/// tree offset `r`: from its articulated inertia `ia`, bias force `pa`, velocity product `cv`
/// and joint torque `tau`, adds Xᵀ Iᵃ X and Xᵀ pᵃ to its parent's (`parent`, `parent_f`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn backward<const K: usize>(
    ia: &Blocks,
    pa: &SVec,
    cv: &SVec,
    tau: f64,
    (s, c): (f64, f64),
    r: &[f64; 3],
    parent: &mut Blocks,
    parent_f: &mut SVec,
) -> Joint {
    let (k, u, v) = (K, (K + 1) % 3, (K + 2) % 3);
    let (a, b, cc) = (&ia.a, &ia.b, &ia.c);
    // U = Iᴬ S (column k), D = Sᵀ U, u = τ − Sᵀ pᴬ.
    let uv = SVec::new(a[0][k], a[1][k], a[2][k], b[k][0], b[k][1], b[k][2]);
    let d = a[k][k];
    let uu = tau - pa[k];
    // One division per joint (a division costs about as much as the rank-one update's products).
    let inv_d = 1.0 / d;
    let w = uv * inv_d;
    // Iᵃ = Iᴬ − U Uᵀ/D: A's (u, v) block, B's rows u and v, all of C.
    let (a_uu, a_uv, a_vv) = (
        a[u][u] - uv[u] * w[u],
        a[u][v] - uv[u] * w[v],
        a[v][v] - uv[v] * w[v],
    );
    let brow = |x: usize| -> [f64; 3] { std::array::from_fn(|y| b[x][y] - uv[x] * w[3 + y]) };
    let (bu, bv) = (brow(u), brow(v));
    let mut cp = [[0.0; 3]; 3];
    for x in 0..3 {
        for y in x..3 {
            cp[x][y] = cc[x][y] - uv[3 + x] * w[3 + y];
            cp[y][x] = cp[x][y];
        }
    }
    // pᵃ = pᴬ + Iᵃ c + U u/D, with c's k entries zero.
    let (ca_u, ca_v, cl_u, cl_v) = (cv[u], cv[v], cv[3 + u], cv[3 + v]);
    let mut pp = *pa + uv * (uu * inv_d);
    pp[u] += a_uu * ca_u + a_uv * ca_v + bu[u] * cl_u + bu[v] * cl_v;
    pp[v] += a_uv * ca_u + a_vv * ca_v + bv[u] * cl_u + bv[v] * cl_v;
    for y in 0..3 {
        pp[3 + y] += bu[y] * ca_u + bv[y] * ca_v + cp[y][u] * cl_u + cp[y][v] * cl_v;
    }
    // Eᵀ M E for a symmetric 2 × 2 (u, v) block [α β; β γ].
    let rot2 = |al: f64, be: f64, ga: f64| -> (f64, f64, f64) {
        let (r0u, r0v) = (al * c - be * s, al * s + be * c);
        let (r1u, r1v) = (be * c - ga * s, be * s + ga * c);
        (c * r0u - s * r1u, c * r0v - s * r1v, s * r0v + c * r1v)
    };
    // Ā: only its (u, v) block is nonzero.
    let (x_uu, x_uv, x_vv) = rot2(a_uu, a_uv, a_vv);
    // B̄ = Eᵀ B E: columns mix, then rows; row k stays zero.
    let col = |row: [f64; 3]| -> [f64; 3] {
        let mut out = row;
        out[u] = row[u] * c - row[v] * s;
        out[v] = row[u] * s + row[v] * c;
        out
    };
    let (bu, bv) = (col(bu), col(bv));
    let mut bbar = [[0.0; 3]; 3];
    for y in 0..3 {
        bbar[u][y] = c * bu[y] - s * bv[y];
        bbar[v][y] = s * bu[y] + c * bv[y];
    }
    // C̄ = Eᵀ C E.
    let mut cbar = [[0.0; 3]; 3];
    cbar[k][k] = cp[k][k];
    cbar[k][u] = c * cp[k][u] - s * cp[k][v];
    cbar[k][v] = s * cp[k][u] + c * cp[k][v];
    cbar[u][k] = cbar[k][u];
    cbar[v][k] = cbar[k][v];
    let (y_uu, y_uv, y_vv) = rot2(cp[u][u], cp[u][v], cp[v][v]);
    cbar[u][u] = y_uu;
    cbar[u][v] = y_uv;
    cbar[v][u] = y_uv;
    cbar[v][v] = y_vv;
    // Xᵀ pᵃ: f = Eᵀ f, n = Eᵀ n (+ r × f below).
    let back = |x: [f64; 3]| -> [f64; 3] {
        let mut y = x;
        y[u] = c * x[u] - s * x[v];
        y[v] = s * x[u] + c * x[v];
        y
    };
    let f = back([pp[3], pp[4], pp[5]]);
    let nn = back([pp[0], pp[1], pp[2]]);
    add_to_parent::<K>(
        &Transformed {
            a_uv: (x_uu, x_uv, x_vv),
            b: bbar,
            c: cbar,
            f,
            n: nn,
        },
        r,
        parent,
        parent_f,
    );
    Joint {
        u_vec: uv,
        d,
        inv_d,
        u: uu,
    }
}

/// A body's articulated inertia and bias force after the joint's projection, rotated into the
/// parent's axes (Eᵀ(·)E): the (u, v) block of Ā, B̄, C̄, and the bias force's f and n.
struct Transformed {
    a_uv: (f64, f64, f64),
    b: M3,
    c: M3,
    f: [f64; 3],
    n: [f64; 3],
}

/// Adds Xᵀ Iᵃ X and Xᵀ pᵃ of a body on axis `K` with tree offset `r` to its parent's, from its
/// rotated blocks `t`: a pure rotation when `r` is zero, else with the translation's terms.
#[inline(always)]
fn add_to_parent<const K: usize>(
    t: &Transformed,
    r: &[f64; 3],
    parent: &mut Blocks,
    parent_f: &mut SVec,
) {
    let (u, v) = ((K + 1) % 3, (K + 2) % 3);
    let (x_uu, x_uv, x_vv) = t.a_uv;
    let pc = &mut parent.c;
    for x in 0..3 {
        for y in 0..3 {
            pc[x][y] += t.c[x][y];
        }
    }
    if *r == [0.0; 3] {
        // No translation (co-located joints, as a hip's three).
        parent.a[u][u] += x_uu;
        parent.a[u][v] += x_uv;
        parent.a[v][u] += x_uv;
        parent.a[v][v] += x_vv;
        for y in 0..3 {
            parent.b[u][y] += t.b[u][y];
            parent.b[v][y] += t.b[v][y];
        }
        for x in 0..3 {
            parent_f[x] += t.n[x];
            parent_f[3 + x] += t.f[x];
        }
    } else {
        // [Ā + M + Mᵀ − R C̄ R, B̄ + R C̄; ·, C̄] with R = r×, M = R B̄ᵀ (zero column k).
        let rc = cross_cols(r, &t.c);
        let cross = |x: &[f64; 3]| -> [f64; 3] {
            std::array::from_fn(|i| {
                let (y, z) = ((i + 1) % 3, (i + 2) % 3);
                r[y] * x[z] - r[z] * x[y]
            })
        };
        // Columns u, v of M: r × (rows u, v of B̄); column y of −R C̄ R = R (R C̄)ᵀ: r × row
        // y of R C̄.
        let (mu, mv) = (cross(&t.b[u]), cross(&t.b[v]));
        let mut m = [[0.0; 3]; 3];
        for x in 0..3 {
            m[x][u] = mu[x];
            m[x][v] = mv[x];
        }
        let n: [[f64; 3]; 3] = std::array::from_fn(|y| cross(&rc[y]));
        let mut abar = [[0.0; 3]; 3];
        abar[u][u] = x_uu;
        abar[u][v] = x_uv;
        abar[v][u] = x_uv;
        abar[v][v] = x_vv;
        for x in 0..3 {
            for y in 0..3 {
                parent.b[x][y] += t.b[x][y] + rc[x][y];
            }
            for y in x..3 {
                // n is built by columns (n[y] = column y); take the entry (x, y) as n[y][x].
                let e = abar[x][y] + m[x][y] + m[y][x] + n[y][x];
                parent.a[x][y] += e;
                if y != x {
                    parent.a[y][x] += e;
                }
            }
        }
        let rf = cross(&t.f);
        for x in 0..3 {
            parent_f[x] += t.n[x] + rf[x];
            parent_f[3 + x] += t.f[x];
        }
    }
}

/// The forward step of a body on axis `K`: its acceleration from its parent's, a = X aₚ + c +
/// S q̈, and q̈.
#[inline(always)]
fn forward<const K: usize>(
    ap: &SVec,
    cv: &SVec,
    (s, c): (f64, f64),
    r: &[f64; 3],
    uv: &SVec,
    inv_d: f64,
    uu: f64,
) -> (SVec, f64) {
    let (u, v) = ((K + 1) % 3, (K + 2) % 3);
    let rot = |x: [f64; 3]| -> [f64; 3] {
        let mut y = x;
        y[u] = c * x[u] + s * x[v];
        y[v] = -s * x[u] + c * x[v];
        y
    };
    let w = [ap[0], ap[1], ap[2]];
    let lin = [
        ap[3] - (r[1] * w[2] - r[2] * w[1]),
        ap[4] - (r[2] * w[0] - r[0] * w[2]),
        ap[5] - (r[0] * w[1] - r[1] * w[0]),
    ];
    let (w, lin) = (rot(w), rot(lin));
    let mut a = SVec::new(w[0], w[1], w[2], lin[0], lin[1], lin[2]) + cv;
    let qdd = (uu - uv.dot(&a)) * inv_d;
    a[K] += qdd;
    (a, qdd)
}

/// One body's kinematics on a coordinate-axis joint `k` with a translation-only tree offset `r`
/// (from [`super::algorithms::kinematics`], which has put its (sin q, cos q) in `joint_trig`):
/// the parent → body and world → body transforms and, with `qd`, the velocity. The same
/// products as the general `compose` and `motion` with the joint rotation's zeros left out, so
/// the same values to the bit (tested).
pub(super) fn kinematics_body(
    ws: &mut Workspace,
    i: usize,
    p: usize,
    k: usize,
    r: &Vector3<f64>,
    qd: Option<f64>,
) {
    on_axis!(Some(k), kinematics_axis(ws, i, p, r, qd))
}

#[inline(always)]
fn kinematics_axis<const K: usize>(
    ws: &mut Workspace,
    i: usize,
    p: usize,
    r: &Vector3<f64>,
    qd: Option<f64>,
) {
    let (u, v) = ((K + 1) % 3, (K + 2) % 3);
    let (s, c) = ws.joint_trig[i];
    // E x: rows u, v mix (E[u][u] = E[v][v] = c, E[u][v] = s, E[v][u] = −s).
    let rot = |x: [f64; 3]| -> [f64; 3] {
        let mut y = x;
        y[u] = c * x[u] + s * x[v];
        y[v] = -s * x[u] + c * x[v];
        y
    };
    let mut e = Matrix3::identity();
    e[(u, u)] = c;
    e[(v, v)] = c;
    e[(u, v)] = s;
    e[(v, u)] = -s;
    ws.x_parent[i] = Xform { e, r: *r };
    let wp = ws.x_world[p];
    // E · E_world(parent), column by column; r_world = r_world(parent) + E_world(parent)ᵀ r.
    let mut ew = wp.e;
    for j in 0..3 {
        let col = rot([wp.e[(0, j)], wp.e[(1, j)], wp.e[(2, j)]]);
        ew[(u, j)] = col[u];
        ew[(v, j)] = col[v];
    }
    let rw = if *r == Vector3::zeros() {
        wp.r
    } else {
        wp.r + wp.e.transpose() * r
    };
    ws.x_world[i] = Xform { e: ew, r: rw };
    if let Some(qd) = qd {
        let vp = ws.vel[p];
        let w = [vp[0], vp[1], vp[2]];
        let lin = if *r == Vector3::zeros() {
            [vp[3], vp[4], vp[5]]
        } else {
            let rw = r.cross(&Vector3::new(w[0], w[1], w[2]));
            [vp[3] - rw.x, vp[4] - rw.y, vp[5] - rw.z]
        };
        let (mut w, lin) = (rot(w), rot(lin));
        w[K] += qd;
        ws.vel[i] = SVec::new(w[0], w[1], w[2], lin[0], lin[1], lin[2]);
    }
}

/// Solves I x = b for a symmetric positive-definite 6 × 6 I by Cholesky; `None` if I is not
/// positive definite to working precision.
fn solve_spd(m: &Matrix6<f64>, b: &SVec) -> Option<SVec> {
    let mut l = [[0.0f64; 6]; 6];
    let mut inv = [0.0f64; 6];
    for j in 0..6 {
        let mut dj = m[(j, j)];
        for k in 0..j {
            dj -= l[j][k] * l[j][k];
        }
        if dj.is_nan() || dj <= 0.0 {
            return None;
        }
        let ljj = dj.sqrt();
        l[j][j] = ljj;
        inv[j] = 1.0 / ljj;
        for i in j + 1..6 {
            let mut t = m[(i, j)];
            for k in 0..j {
                t -= l[i][k] * l[j][k];
            }
            l[i][j] = t * inv[j];
        }
    }
    let mut y = [0.0f64; 6];
    for i in 0..6 {
        let mut t = b[i];
        for k in 0..i {
            t -= l[i][k] * y[k];
        }
        y[i] = t * inv[i];
    }
    let mut x = SVec::zeros();
    for i in (0..6).rev() {
        let mut t = y[i];
        for k in i + 1..6 {
            t -= l[k][i] * x[k];
        }
        x[i] = t * inv[i];
    }
    Some(x)
}

/// Floating-base ABA for an axis tree ([`Model::is_axis_tree`]) whose kinematics (with
/// velocities) in `ws` are those of the state with joint rates `qd`: ν̇ into `acc`; false if
/// the base's articulated inertia is not positive definite.
pub(super) fn aba(
    model: &Model,
    v: &DVector<f64>,
    tau: &DVector<f64>,
    f_ext: &[SVec],
    ws: &mut Workspace,
    acc: &mut DVector<f64>,
) -> bool {
    let n = model.bodies.len();
    // One copy of every rigid inertia (a call per body cost more than the copying).
    ws.blocks.copy_from_slice(&ws.rigid);
    for i in 0..n {
        let inr = &ws.rigid[i];
        let vel = &ws.vel[i];
        // I v: for a rigid body [A ω + mc × v; m v − mc × ω].
        let h = match ws.rigid_form[i] {
            Some((m, mc)) => {
                let a = &inr.a;
                let (w, l) = ([vel[0], vel[1], vel[2]], [vel[3], vel[4], vel[5]]);
                let mut h = SVec::zeros();
                for x in 0..3 {
                    let (y, z) = ((x + 1) % 3, (x + 2) % 3);
                    h[x] = a[x][0] * w[0]
                        + a[x][1] * w[1]
                        + a[x][2] * w[2]
                        + (mc[y] * l[z] - mc[z] * l[y]);
                    h[3 + x] = m * l[x] - (mc[y] * w[z] - mc[z] * w[y]);
                }
                h
            }
            None => inr.times(vel),
        };
        ws.pa[i] = cross_force(vel, &h) - f_ext.get(i).copied().unwrap_or_default();
        ws.c[i] = match model.bodies[i].axis_index {
            // c = v ×ₘ eₖ q̇: (ω × eₖ)ᵤ = ω_v, (ω × eₖ)_v = −ωᵤ, likewise the linear part.
            Some(k) if i > 0 => {
                let (u, w) = ((k + 1) % 3, (k + 2) % 3);
                let qd = v[5 + i];
                let mut c = SVec::zeros();
                c[u] = vel[w] * qd;
                c[w] = -vel[u] * qd;
                c[3 + u] = vel[3 + w] * qd;
                c[3 + w] = -vel[3 + u] * qd;
                c
            }
            _ => SVec::zeros(),
        };
    }
    ws.pa[0] -= tau.fixed_rows::<6>(0).into_owned();
    for i in (1..n).rev() {
        let b = &model.bodies[i];
        let r = [b.tree.r.x, b.tree.r.y, b.tree.r.z];
        let p = b.parent.unwrap_or(0);
        let (lo, hi) = ws.blocks.split_at_mut(i);
        let (flo, fhi) = ws.pa.split_at_mut(i);
        let (parent, parent_f) = (&mut lo[p], &mut flo[p]);
        let (ia, pa, cv, trig) = (&hi[0], &fhi[0], &ws.c[i], ws.joint_trig[i]);
        let j = on_axis!(
            b.axis_index,
            backward(ia, pa, cv, tau[5 + i], trig, &r, parent, parent_f)
        );
        ws.u_vec[i] = j.u_vec;
        ws.d[i] = j.d;
        ws.inv_d[i] = j.inv_d;
        ws.u[i] = j.u;
    }
    let Some(a0) = solve_spd(&ws.blocks[0].to_matrix(), &ws.pa[0]) else {
        return false;
    };
    ws.acc[0] = -a0;
    for i in 1..n {
        let b = &model.bodies[i];
        let r = [b.tree.r.x, b.tree.r.y, b.tree.r.z];
        let p = b.parent.unwrap_or(0);
        let (ap, cv, trig, uv) = (&ws.acc[p], &ws.c[i], ws.joint_trig[i], &ws.u_vec[i]);
        let (a, qdd) = on_axis!(
            b.axis_index,
            forward(ap, cv, trig, &r, uv, ws.inv_d[i], ws.u[i])
        );
        ws.acc[i] = a;
        acc[5 + i] = qdd;
    }
    let ag = gravity_base(model, ws);
    acc.fixed_rows_mut::<6>(0).copy_from(&(ws.acc[0] + ag));
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::dynamics::spatial::{Xform, axis_angle};
    use nalgebra::Vector3;

    fn sym() -> Matrix6<f64> {
        let m = Matrix6::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 - 4.0 + (r * c) as f64 * 0.1);
        m + m.transpose() + Matrix6::identity() * 30.0
    }

    /// One backward step against the dense formulas: Iᵃ = Iᴬ − U Uᵀ/D, Xᵀ Iᵃ X, Xᵀ(pᴬ + Iᵃ c +
    /// U u/D), for each axis, with a general, a zero and a one-axis tree offset.
    #[test]
    fn a_backward_step_matches_the_dense_formulas() {
        let ia = sym();
        let pa = SVec::new(1.0, -2.0, 0.5, 3.0, 0.25, -1.5);
        let vel = SVec::new(0.3, -0.7, 1.1, -0.4, 0.9, 0.2);
        for (k, r) in
            (0..3).flat_map(|k| [[0.12, -0.31, 0.27], [0.0; 3], [0.0, 0.0, -0.42]].map(|r| (k, r)))
        {
            let q: f64 = 0.6 - 0.5 * k as f64;
            let (s, c) = q.sin_cos();
            let sk = SVec::ith(k, 1.0);
            let qd = 1.7;
            let cv = crate::plant::dynamics::spatial::cross_motion(&vel, &(sk * qd));
            let x = Xform {
                e: axis_angle(&Vector3::ith(k, 1.0), q).transpose(),
                r: Vector3::new(r[0], r[1], r[2]),
            };
            let tau = 4.0;
            let u = ia * sk;
            let d = sk.dot(&u);
            let uu = tau - sk.dot(&pa);
            let iap = ia - u * u.transpose() / d;
            let want_i = x.inertia_back_dense(&iap);
            let want_f = x.force_back(&(pa + iap * cv + u * (uu / d)));
            let blk = Blocks::from_matrix(&ia);
            // Into a parent that already holds an inertia and a force.
            let (p0, f0) = (Blocks::from_matrix(&sym()), SVec::repeat(0.5));
            let (mut parent, mut parent_f) = (p0, f0);
            let got = on_axis!(
                Some(k),
                backward(&blk, &pa, &cv, tau, (s, c), &r, &mut parent, &mut parent_f)
            );
            let gi = parent.to_matrix() - p0.to_matrix();
            assert!(
                (gi - want_i).amax() < 1e-12 * want_i.amax(),
                "axis {k}: {gi} {want_i}"
            );
            let pm = parent.to_matrix();
            assert_eq!(pm, pm.transpose(), "axis {k}: symmetric to the bit");
            assert!(
                (parent_f - f0 - want_f).amax() < 1e-12 * want_f.amax(),
                "axis {k}"
            );
            assert!((got.d - d).abs() < 1e-15 * d && got.u == uu && got.u_vec == u);
            assert!((got.inv_d * d - 1.0).abs() < 1e-15);
        }
    }

    /// The axis-tree kinematics give the general `joint_xform_trig`, `compose` and `motion`
    /// products to the bit, over random states of the robot.
    #[test]
    fn axis_kinematics_equal_the_general_products_to_the_bit() {
        use crate::plant::dynamics::algorithms::{State, kinematics};
        use crate::plant::dynamics::{Model, PRIMUS_URDF};
        let model = Model::from_urdf_str(PRIMUS_URDF).unwrap();
        assert!(model.is_axis_tree());
        let mut ws = Workspace::new(&model);
        let mut x = 0.37f64;
        let mut next = || {
            x = (x * 9301.0 + 0.49297).fract();
            2.0 * x - 1.0
        };
        for _ in 0..20 {
            let mut s = State::zero(&model, Vector3::new(next(), next(), 1.0 + next()));
            s.base_rot = nalgebra::UnitQuaternion::from_euler_angles(next(), next(), 3.0 * next());
            s.q.iter_mut().for_each(|q| *q = 2.0 * next());
            s.v.iter_mut().for_each(|v| *v = 5.0 * next());
            kinematics(&model, &s, &mut ws, true);
            for i in 1..model.bodies.len() {
                let p = model.bodies[i].parent.unwrap();
                let xp = model.joint_xform_trig(i, s.q[i - 1].sin_cos());
                let xw = xp.compose(&ws.x_world[p]);
                let k = model.bodies[i].axis_index.unwrap();
                let vel = xp.motion(&ws.vel[p]) + SVec::ith(k, s.v[5 + i]);
                assert_eq!(ws.x_parent[i], xp, "body {i}");
                assert_eq!(ws.x_world[i], xw, "body {i}");
                assert_eq!(ws.vel[i], vel, "body {i}");
            }
        }
    }

    #[test]
    fn the_6x6_solve_matches_nalgebra_s_cholesky_and_refuses_an_indefinite_matrix() {
        let m = sym();
        let b = SVec::new(1.0, 2.0, -3.0, 0.5, -0.25, 4.0);
        let x = solve_spd(&m, &b).unwrap();
        let want = m.cholesky().unwrap().solve(&b);
        assert!((x - want).amax() < 1e-14 * want.amax());
        let mut bad = m;
        bad[(4, 4)] = -1.0;
        assert!(solve_spd(&bad, &b).is_none());
        assert!(solve_spd(&(m * f64::NAN), &b).is_none());
    }
}
