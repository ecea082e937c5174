//! Inverse kinematics (paper eqs. 28-30): joint velocities from feature velocities by damped
//! least squares on the full-body (floating-base) Jacobian, integrated into an internal
//! configuration whose feature error is fed back to prevent drift (eq. 30), with joint limits and
//! a fixed number of Gauss-Newton passes per tick.
//!
//! Features (18): the stance sole's position and orientation (held), the swing sole's position and
//! orientation (its trajectory), the COM position, and the pelvis orientation (upright, heading
//! between the feet). A small weight keeps the torso joints near zero ("torso vertical").

use super::math3::*;
use super::model::{Kinematics, Model, NJ, NV, Pose, Rows3};
use hal::Side;

/// Feature rows.
pub const NF: usize = 3 * NFEAT;
/// Features of three rows each: left sole position and orientation, right sole position and
/// orientation, COM position, pelvis orientation.
pub const NFEAT: usize = 6;

/// What the IK tracks this tick (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkTarget {
    /// Sole poses wanted (left, right).
    pub soles: [Pose; 2],
    /// Sole linear velocities wanted (left, right).
    pub sole_vel: [V3; 2],
    /// COM position wanted.
    pub com: V3,
    /// COM velocity wanted.
    pub com_vel: V3,
    /// Pelvis orientation wanted.
    pub pelvis_rot: M3,
}

/// IK settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSettings {
    /// Drift-correction gain K_pf of eq. 30 (1/s).
    pub feature_gain: f32,
    /// Damping λ of the least squares.
    pub damping: f32,
    /// Weight of the torso joints' pull to zero.
    pub torso_weight: f32,
    /// Feature weights: sole position, sole orientation, COM, pelvis orientation.
    pub weights: [f32; 4],
    /// Gauss-Newton passes per tick (capped at 4).
    pub passes: usize,
    /// Margin kept from the joint limits (rad).
    pub limit_margin: f32,
}

impl Default for IkSettings {
    fn default() -> Self {
        IkSettings {
            feature_gain: 20.0,
            damping: 1e-4,
            torso_weight: 0.05,
            weights: [10.0, 1.0, 10.0, 1.0],
            passes: 2,
            limit_margin: 0.02,
        }
    }
}

/// The IK's internal configuration (the paper's X_f^int comes from it).
#[derive(Debug, Clone, Copy)]
pub struct Ik {
    /// Internal pelvis pose.
    pub pelvis: Pose,
    /// Internal joint angles: the desired joint angles.
    pub q: [f32; NJ],
    /// Joint velocities of the last solve: the desired joint velocities.
    pub qd: [f32; NJ],
    /// Settings.
    pub settings: IkSettings,
}

/// Solves the SPD system A x = b in place by Cholesky (A is overwritten); false if A is not
/// positive definite to working precision.
pub fn cholesky_solve<const N: usize>(a: &mut [[f32; N]; N], b: &mut [f32; N]) -> bool {
    if !crate::num::cholesky_in_place(a) {
        return false;
    }
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * b[k];
        }
        b[i] = s / a[i][i];
    }
    for i in (0..N).rev() {
        let mut s = b[i];
        for k in i + 1..N {
            s -= a[k][i] * b[k];
        }
        b[i] = s / a[i][i];
    }
    true
}

impl Ik {
    /// Starts from a configuration (normally the estimate).
    pub fn new(pelvis: Pose, q: [f32; NJ], settings: IkSettings) -> Ik {
        Ik {
            pelvis,
            q,
            qd: [0.0; NJ],
            settings,
        }
    }

    /// One tick of `dt`: feature velocities from the target plus drift correction, damped least
    /// squares, integration with joint limits. Returns false (and keeps the last configuration)
    /// if the system could not be solved.
    pub fn step(&mut self, model: &Model, target: &IkTarget, dt: f32) -> bool {
        let st = self.settings;
        let passes = st.passes.clamp(1, 4);
        let mut ok = true;
        let mut qd_total = [0.0f32; NJ];
        // Work arrays, set up once per tick: `features` and the normal equations overwrite what
        // they read in every pass.
        let mut jac = [[[0.0f32; NV]; 3]; NFEAT];
        let mut xd = [0.0f32; NF];
        let mut a = [[0.0f32; NV]; NV];
        let mut nz = [0usize; NV];
        // Weights per feature row: sole position, sole orientation (× 2 soles), COM, pelvis.
        let w: [f32; NFEAT] = [0, 1, 0, 1, 2, 3].map(|k| st.weights[k]);
        for pass in 0..passes {
            let kin = model.kinematics(&self.pelvis, &self.q);
            features(model, &kin, target, st.feature_gain, &mut jac, &mut xd);
            if pass > 0 {
                // Later passes only remove the remaining error (no feed-forward again).
                for s in 0..2 {
                    for a in 0..3 {
                        xd[6 * s + a] -= target.sole_vel[s][a];
                    }
                }
                for a in 0..3 {
                    xd[12 + a] -= target.com_vel[a];
                }
            }
            // Normal equations (JᵀWJ + λI + torso) ν = JᵀW ẋ, lower triangle only (all the
            // Cholesky reads). Each row adds over its nonzero columns only (a sole's row has the
            // base and its leg, the pelvis rows the base's rotation): the sums are those of the
            // dense loop, which added zeros.
            for (i, row) in a.iter_mut().enumerate() {
                row.iter_mut().take(i + 1).for_each(|v| *v = 0.0);
            }
            let mut b = [0.0f32; NV];
            for ((block, &wr), xd3) in jac.iter().zip(w.iter()).zip(xd.chunks_exact(3)) {
                for (row, &x) in block.iter().zip(xd3) {
                    // Indices clamped to the array (always in range; no panic path on the MCU).
                    let mut n = 0;
                    for (i, v) in row.iter().enumerate() {
                        if *v != 0.0
                            && let Some(slot) = nz.get_mut(n)
                        {
                            *slot = i;
                            n += 1;
                        }
                    }
                    let nz = nz.get(..n).unwrap_or(&[]);
                    for (p, &i) in nz.iter().enumerate() {
                        let i = i.min(NV - 1);
                        let wi = wr * row[i];
                        if wi == 0.0 {
                            continue;
                        }
                        b[i] += wi * x;
                        for &j in nz.get(..=p).unwrap_or(&[]) {
                            let j = j.min(NV - 1);
                            a[i][j] += wi * row[j];
                        }
                    }
                }
            }
            for i in 0..NV {
                a[i][i] += st.damping;
            }
            for j in 12..NJ {
                // Torso joints: pull to zero at the drift gain.
                a[6 + j][6 + j] += st.torso_weight;
                b[6 + j] -= st.torso_weight * st.feature_gain * self.q[j];
            }
            if !cholesky_solve(&mut a, &mut b) || !b.iter().all(|v| v.is_finite()) {
                ok = false;
                break;
            }
            let step = if pass == 0 {
                dt
            } else {
                1.0 / st.feature_gain.max(1.0)
            };
            self.integrate(model, &b, step);
            for j in 0..NJ {
                qd_total[j] += if pass == 0 { b[6 + j] } else { 0.0 };
            }
        }
        self.qd = qd_total;
        ok
    }

    /// Moves the internal pelvis to `pelvis`'s position and turns it `rot_fraction` of the way
    /// to `pelvis`'s orientation (0: keeps its own).
    pub fn anchor(&mut self, pelvis: &Pose, rot_fraction: f32) {
        self.pelvis.pos = pelvis.pos;
        if rot_fraction <= 0.0 {
            return;
        }
        let w = rotation_error(&mm(&pelvis.rot, &transpose(&self.pelvis.rot)));
        let n = norm(w);
        if n > 1e-7 && n.is_finite() {
            self.turn(scale(1.0 / n, w), rot_fraction * n);
        }
    }

    /// Turns the internal pelvis by `angle` about the unit vector `axis` (world frame).
    fn turn(&mut self, axis: V3, angle: f32) {
        let r = axis_angle(axis, angle);
        self.pelvis.rot = orthonormalise(&mm(&r, &self.pelvis.rot));
    }

    fn integrate(&mut self, model: &Model, nu: &[f32; NV], dt: f32) {
        self.pelvis.pos = add(self.pelvis.pos, scale(dt, [nu[0], nu[1], nu[2]]));
        let w = [nu[3], nu[4], nu[5]];
        let n = norm(w);
        if n * dt > 1e-9 {
            self.turn(scale(1.0 / n, w), n * dt);
        }
        for j in 0..NJ {
            let [lo, hi] = model.limits[j];
            let m = self.settings.limit_margin;
            self.q[j] = crate::num::clamp_f32(self.q[j] + dt * nu[6 + j], lo + m, hi - m);
        }
    }
}

/// Re-orthonormalises a rotation (Gram-Schmidt on its columns).
pub fn orthonormalise(r: &M3) -> M3 {
    let t = transpose(r);
    let x = t[0];
    let nx = norm(x).max(1e-9);
    let x = scale(1.0 / nx, x);
    let y = sub(t[1], scale(dot(x, t[1]), x));
    let ny = norm(y).max(1e-9);
    let y = scale(1.0 / ny, y);
    let z = cross(x, y);
    transpose(&[x, y, z])
}

/// The feature Jacobian (18 × NV, as [`NFEAT`] blocks of three rows) and the desired feature
/// velocities of eq. 30 at `kin`, written into `jac` and `xd` (every entry).
pub fn features(
    model: &Model,
    kin: &Kinematics,
    t: &IkTarget,
    gain: f32,
    jac: &mut [Rows3; NFEAT],
    xd: &mut [f32; NF],
) {
    for side in Side::BOTH {
        let s = side.index();
        let sole = model.sole(kin, side);
        let body = model.sole_body(side);
        model.point_jacobian_into(kin, Some(body), sole.pos, &mut jac[2 * s]);
        model.rotation_jacobian_into(kin, Some(body), &mut jac[2 * s + 1]);
        let ep = sub(t.soles[s].pos, sole.pos);
        let er = rotation_error(&mm(&t.soles[s].rot, &transpose(&sole.rot)));
        for a in 0..3 {
            xd[6 * s + a] = t.sole_vel[s][a] + gain * ep[a];
            xd[6 * s + 3 + a] = gain * er[a];
        }
    }
    model.com_jacobian_into(kin, &mut jac[4]);
    model.rotation_jacobian_into(kin, None, &mut jac[5]);
    let ec = sub(t.com, kin.com);
    let er = rotation_error(&mm(&t.pelvis_rot, &transpose(&kin.pelvis.rot)));
    for a in 0..3 {
        xd[12 + a] = t.com_vel[a] + gain * ec[a];
        xd[15 + a] = gain * er[a];
    }
}
