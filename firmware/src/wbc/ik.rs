//! Inverse kinematics (paper eqs. 28-30): joint velocities from feature velocities by damped
//! least squares on the full-body (floating-base) Jacobian, integrated into an internal
//! configuration whose feature error is fed back to prevent drift (eq. 30), with joint limits and
//! a fixed number of Gauss-Newton passes per tick.
//!
//! Features (18): the stance sole's position and orientation (held), the swing sole's position and
//! orientation (its trajectory), the COM position, and the pelvis orientation (upright, heading
//! between the feet). A small weight keeps the torso joints near zero ("torso vertical").

use super::math3::*;
use super::model::{Jac3, Kinematics, Model, N_JOINTS, NV, Pose};
use crate::generated as g;
use crate::settings::{InvalidSetting, non_negative, positive};
use hal::Side;
use nalgebra::{SMatrix, SVector};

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
    pub pelvis_rot: Rot3,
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
            feature_gain: g::IK_FEATURE_GAIN as f32,
            damping: g::IK_DAMPING as f32,
            torso_weight: g::IK_TORSO_WEIGHT as f32,
            weights: g::IK_WEIGHTS.map(|w| w as f32),
            passes: g::IK_PASSES,
            limit_margin: g::IK_LIMIT_MARGIN_RAD as f32,
        }
    }
}

impl IkSettings {
    /// Checks the settings: the feature gain, the torso weight and the joint-limit margin ≥ 0,
    /// the damping and the feature weights > 0, passes in 1..=4.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let st = [self.feature_gain, self.torso_weight, self.limit_margin];
        non_negative(&st, InvalidSetting::IkWeight)?;
        positive(&[self.damping], InvalidSetting::IkWeight)?;
        positive(&self.weights, InvalidSetting::IkWeight)?;
        if (1..=4).contains(&self.passes) {
            Ok(())
        } else {
            Err(InvalidSetting::IkPasses)
        }
    }
}

/// Diagonal weight that decouples a held joint's column in the normal equations (the others' are
/// O(1-100)).
const HELD_WEIGHT: f32 = 1e6;

/// The IK's internal configuration (the paper's X_f^int comes from it).
#[derive(Debug, Clone, Copy)]
pub struct Ik {
    /// Internal pelvis pose.
    pub pelvis: Pose,
    /// Internal joint angles: the desired joint angles.
    pub q: [f32; N_JOINTS],
    /// Joint velocities of the last solve: the desired joint velocities.
    pub qd: [f32; N_JOINTS],
    /// A joint held at an angle (joint, rad), e.g. one whose valve is isolated: the solve
    /// leaves it there and moves the others around it.
    pub held: Option<(usize, f32)>,
    /// Settings.
    pub settings: IkSettings,
}

/// The IK's normal-equation matrix (NV × NV, nalgebra's fixed-size type). A is symmetric and
/// only one triangle is formed and factored: column i (contiguous in nalgebra's column-major
/// storage) holds row i of the lower triangle, so the blocked factorisation below runs on
/// contiguous memory, and the factor it leaves is U = Lᵀ in the upper triangle (A = Uᵀ U).
pub type NormalMatrix = SMatrix<f32, NV, NV>;

/// Solves the normal equations A ν = b in place (A becomes its Cholesky factor, b the solution);
/// false if A is not positive definite to working precision. The factorisation is
/// [`crate::num::cholesky_in_place`], blocked four rows at a time, rather than nalgebra's
/// `Cholesky`: the audit measured nalgebra's on this 21 × 21 system at ≈ 25 800 more instructions
/// per balance tick on the M7 (docs/mcu.md, "nalgebra in the firmware"). The tests check the result
/// against nalgebra's `Cholesky` on the full matrix.
pub fn solve_normal_equations(a: &mut NormalMatrix, b: &mut SVector<f32, NV>) -> bool {
    let [b] = &mut b.data.0;
    cholesky_solve(&mut a.data.0, b)
}

/// Solves the SPD system A x = b in place by Cholesky (A is overwritten); false if A is not
/// positive definite to working precision.
pub fn cholesky_solve<const N: usize>(a: &mut [[f32; N]; N], b: &mut [f32; N]) -> bool {
    if !crate::num::cholesky_in_place(a) {
        return false;
    }
    // Forward: y_i = (b_i − Σ_k<i L_ik y_k) / L_ii, the sum in k order. Four rows at a time share
    // the loads of y_k for k below the first of them; the three later rows then add their terms
    // of the rows in the group, in order (the same operations as row by row).
    let mut i0 = 0;
    while i0 + 4 <= N {
        let mut s = [b[i0], b[i0 + 1], b[i0 + 2], b[i0 + 3]];
        for k in 0..i0 {
            let y = b[k];
            for r in 0..4 {
                s[r] -= a[i0 + r][k] * y;
            }
        }
        for r in 0..4 {
            let i = i0 + r;
            for k in i0..i {
                s[r] -= a[i][k] * b[k];
            }
            b[i] = s[r] / a[i][i];
        }
        i0 += 4;
    }
    for i in i0..N {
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

/// Adds one feature block (three Jacobian rows J_r of weight w, desired velocities ẋ_r) to the
/// normal equations: a[i][j] += Σ_r (w J_ri) J_rj for j ≤ i and b[i] += Σ_r (w J_ri) ẋ_r, over the
/// columns where one of the three rows is nonzero (a sole's rows have the base and its leg, the
/// pelvis rows the base's rotation: a few runs of adjacent columns), the rows added in order.
///
/// The sums are those of adding the rows one at a time over every column: each entry gets the
/// same products in the same order, and a product with a zero factor adds an exact zero. Each
/// entry of `a` is read and written once per block instead of once per row. `runs` is work room.
fn add_normal_block(
    a: &mut NormalMatrix,
    b: &mut SVector<f32, NV>,
    rows: &Jac3,
    w: f32,
    x: &[f32; 3],
    runs: &mut [(usize, usize); NV],
) {
    // The Jacobian's columns (3 entries each) and A's columns, each the row of the lower
    // triangle with the same index (A is symmetric): nalgebra's column-major storage as arrays.
    let cols = &rows.data.0;
    let a = &mut a.data.0;
    let nonzero = |c: usize| cols.get(c).is_some_and(|y| y.iter().any(|v| *v != 0.0));
    // The runs [start, end) of nonzero columns (each pass of the loop moves c on).
    let mut n = 0;
    let mut c = 0;
    while c < NV {
        if !nonzero(c) {
            c += 1;
            continue;
        }
        let start = c;
        while c < NV && nonzero(c) {
            c += 1;
        }
        if let Some(slot) = runs.get_mut(n) {
            *slot = (start, c);
            n += 1;
        }
    }
    let runs = runs.get(..n).unwrap_or(&[]);
    // a[i][lo..hi] += w0 J_0 + w1 J_1 + w2 J_2 (in that order), over the rows' columns lo..hi.
    let add_row = |ai: &mut [f32; NV], (lo, hi): (usize, usize), w: [f32; 3]| {
        if let (Some(ai), Some(y)) = (ai.get_mut(lo..hi), cols.get(lo..hi)) {
            for (aij, y) in ai.iter_mut().zip(y) {
                *aij = *aij + w[0] * y[0] + w[1] * y[1] + w[2] * y[2];
            }
        }
    };
    for (k, &(start, end)) in runs.iter().enumerate() {
        for i in start..end.min(NV) {
            let wi = cols[i].map(|y| w * y);
            b[i] = b[i] + wi[0] * x[0] + wi[1] * x[1] + wi[2] * x[2];
            let ai = &mut a[i];
            for &run in runs.get(..k).unwrap_or(&[]) {
                add_row(ai, run, wi);
            }
            add_row(ai, (start, i + 1), wi);
        }
    }
}

impl Ik {
    /// Starts from a configuration (normally the estimate).
    pub fn new(pelvis: Pose, q: [f32; N_JOINTS], settings: IkSettings) -> Ik {
        Ik {
            pelvis,
            q,
            qd: [0.0; N_JOINTS],
            held: None,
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
        let mut qd_total = [0.0f32; N_JOINTS];
        // Work arrays, set up once per tick: `features` and the normal equations overwrite what
        // they read in every pass.
        let mut jac = [Jac3::zeros(); NFEAT];
        let mut xd = [0.0f32; NF];
        let mut a = NormalMatrix::zeros();
        let mut runs = [(0usize, 0usize); NV];
        // Weights per feature row: sole position, sole orientation (× 2 soles), COM, pelvis.
        let w: [f32; NFEAT] = [0, 1, 0, 1, 2, 3].map(|k| st.weights[k]);
        let held = self.held.filter(|(j, q)| *j < N_JOINTS && q.is_finite());
        if let Some((j, q)) = held {
            set(&mut self.q, j, q);
        }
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
            // Normal equations (JᵀWJ + λI + torso) ν = JᵀW ẋ, one triangle only (all the
            // Cholesky reads), one feature block at a time.
            a.fill_upper_triangle(0.0, 0);
            let mut b = SVector::<f32, NV>::zeros();
            let (xd3, _) = xd.as_chunks::<3>();
            for ((block, &wr), x) in jac.iter().zip(w.iter()).zip(xd3) {
                add_normal_block(&mut a, &mut b, block, wr, x, &mut runs);
            }
            for i in 0..NV {
                a[(i, i)] += st.damping;
            }
            for j in hal::TORSO_JOINTS {
                // Torso joints: pull to zero at the drift gain.
                a[(6 + j, 6 + j)] += st.torso_weight;
                b[6 + j] -= st.torso_weight * st.feature_gain * self.q[j];
            }
            if let Some(d) = held.and_then(|(j, _)| a.get_mut((6 + j, 6 + j))) {
                // Its column decoupled: ν_j ≈ 0 (set exactly below).
                *d += HELD_WEIGHT;
            }
            if !solve_normal_equations(&mut a, &mut b) || !b.iter().all(|v| v.is_finite()) {
                ok = false;
                break;
            }
            let step = if pass == 0 {
                dt
            } else {
                1.0 / st.feature_gain.max(1.0)
            };
            if let Some(v) = held.and_then(|(j, _)| b.get_mut(6 + j)) {
                *v = 0.0;
            }
            self.integrate(model, &b, step);
            if let Some((j, q)) = held {
                set(&mut self.q, j, q);
            }
            for j in 0..N_JOINTS {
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
        let w = rotation_error(&(pelvis.rot * self.pelvis.rot.inverse()));
        let n = w.norm();
        if n > 1e-7 && n.is_finite() {
            self.turn((1.0 / n) * w, rot_fraction * n);
        }
    }

    /// Turns the internal pelvis by `angle` about the unit vector `axis` (world frame).
    fn turn(&mut self, axis: V3, angle: f32) {
        let r = axis_angle(&axis, angle);
        self.pelvis.rot = orthonormalise(&(r * self.pelvis.rot));
    }

    fn integrate(&mut self, model: &Model, nu: &SVector<f32, NV>, dt: f32) {
        self.pelvis.pos += dt * V3::new(nu[0], nu[1], nu[2]);
        let w = V3::new(nu[3], nu[4], nu[5]);
        let n = w.norm();
        if n * dt > 1e-9 {
            self.turn((1.0 / n) * w, n * dt);
        }
        for j in 0..N_JOINTS {
            let [lo, hi] = model.limits[j];
            let m = self.settings.limit_margin;
            self.q[j] = crate::num::clamp_f32(self.q[j] + dt * nu[6 + j], lo + m, hi - m);
        }
    }
}

/// `v[j] = x` if `j` is in range.
fn set(v: &mut [f32], j: usize, x: f32) {
    if let Some(e) = v.get_mut(j) {
        *e = x;
    }
}

/// Re-orthonormalises a rotation (Gram-Schmidt on its columns).
pub fn orthonormalise(r: &Rot3) -> Rot3 {
    let (x, c1) = (r.matrix().column(0), r.matrix().column(1));
    let x = (1.0 / x.norm().max(1e-9)) * x;
    let y = c1 - x.dot(&c1) * x;
    let y = (1.0 / y.norm().max(1e-9)) * y;
    let z = x.cross(&y);
    Rot3::from_matrix_unchecked(M3::from_columns(&[x, y, z]))
}

/// The feature Jacobian (18 × NV, as [`NFEAT`] blocks of three rows) and the desired feature
/// velocities of eq. 30 at `kin`, written into `jac` and `xd` (every entry).
pub fn features(
    model: &Model,
    kin: &Kinematics,
    t: &IkTarget,
    gain: f32,
    jac: &mut [Jac3; NFEAT],
    xd: &mut [f32; NF],
) {
    for side in Side::BOTH {
        let s = side.index();
        let sole = model.sole(kin, side);
        let body = model.sole_body(side);
        model.point_jacobian_into(kin, Some(body), sole.pos, &mut jac[2 * s]);
        model.rotation_jacobian_into(kin, Some(body), &mut jac[2 * s + 1]);
        let ep = t.soles[s].pos - sole.pos;
        let er = rotation_error(&(t.soles[s].rot * sole.rot.inverse()));
        for a in 0..3 {
            xd[6 * s + a] = t.sole_vel[s][a] + gain * ep[a];
            xd[6 * s + 3 + a] = gain * er[a];
        }
    }
    model.com_jacobian_into(kin, &mut jac[4]);
    model.rotation_jacobian_into(kin, None, &mut jac[5]);
    let ec = t.com - kin.com;
    let er = rotation_error(&(t.pelvis_rot * kin.pelvis.rot.inverse()));
    for a in 0..3 {
        xd[12 + a] = t.com_vel[a] + gain * ec[a];
        xd[15 + a] = gain * er[a];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Knees bent 0.6 rad, hips and ankles pitched back −0.3 rad, the pelvis 0.9 m up.
    fn crouched() -> (Pose, [f32; N_JOINTS]) {
        let mut q = [0.0f32; N_JOINTS];
        for leg in [0, hal::LEG_JOINTS] {
            q[leg + 2] = -0.3;
            q[leg + 3] = 0.6;
            q[leg + 4] = -0.3;
        }
        let pelvis = Pose {
            pos: V3::new(0.0, 0.0, 0.9),
            ..Pose::default()
        };
        (pelvis, q)
    }

    /// The IK from the crouched pose toward the COM 3 cm forward, the soles where they are, for
    /// one second of ticks; the final COM and sole errors and the joint angles.
    fn com_forward(held: Option<usize>) -> (f32, f32, [f32; N_JOINTS]) {
        let model = Model::new();
        let (pelvis, q0) = crouched();
        let k0 = model.kinematics(&pelvis, &q0);
        let soles = [Side::Left, Side::Right].map(|s| model.sole(&k0, s));
        let target = IkTarget {
            soles,
            sole_vel: [ZERO; 2],
            com: k0.com + V3::new(0.03, 0.0, 0.0),
            com_vel: ZERO,
            pelvis_rot: pelvis.rot,
        };
        let mut ik = Ik::new(pelvis, q0, IkSettings::default());
        ik.held = held.map(|j| (j, q0[j]));
        for _ in 0..400 {
            assert!(ik.step(&model, &target, 0.0025));
        }
        let k = model.kinematics(&ik.pelvis, &ik.q);
        let com_err = (k.com - target.com).norm();
        let sole_err = [Side::Left, Side::Right]
            .map(|s| (model.sole(&k, s).pos - soles[s.index()].pos).norm())
            .into_iter()
            .fold(0.0f32, f32::max);
        (com_err, sole_err, ik.q)
    }

    #[test]
    fn a_held_joint_stays_at_its_angle_and_the_others_reach_the_target_around_it() {
        // Free, the IK moves the COM forward by bending the knees among others; with the left
        // knee held (an isolated valve) it keeps that knee at its angle to the bit and still
        // reaches the COM and keeps the soles, with the other joints.
        let (com_free, sole_free, q_free) = com_forward(None);
        let knee = 3;
        assert!(
            com_free < 2e-3 && sole_free < 2e-3,
            "{com_free} {sole_free}"
        );
        let q0 = crouched().1;
        assert!(
            (q_free[knee] - q0[knee]).abs() > 1e-3,
            "the free knee moves"
        );
        let (com_held, sole_held, q_held) = com_forward(Some(knee));
        assert_eq!(q_held[knee].to_bits(), q0[knee].to_bits());
        assert!(
            com_held < 2e-3 && sole_held < 2e-3,
            "{com_held} {sole_held}"
        );
        let moved = (0..N_JOINTS).filter(|j| (q_held[*j] - q0[*j]).abs() > 1e-3);
        assert!(moved.count() >= 4, "the others move instead: {q_held:?}");
    }

    /// A small deterministic generator for test data (uniform in [−1, 1)).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        }
    }

    /// The model's kinematics at random joint angles (±0.5 rad) and a random pelvis pose.
    fn random_kinematics(model: &Model, rng: &mut Lcg) -> Kinematics {
        let q: [f32; N_JOINTS] = core::array::from_fn(|_| 0.5 * rng.next());
        let pelvis = Pose {
            pos: V3::new(0.1 * rng.next(), 0.1 * rng.next(), 0.9),
            rot: axis_angle(&V3::z(), rng.next()),
        };
        model.kinematics(&pelvis, &q)
    }

    /// JᵀWJ and JᵀWẋ added a feature block at a time, as the IK does.
    fn block_sums(
        jac: &[Jac3; NFEAT],
        w: &[f32; NFEAT],
        xd: &[f32; NF],
    ) -> (NormalMatrix, SVector<f32, NV>) {
        let (mut a, mut b) = (NormalMatrix::zeros(), SVector::<f32, NV>::zeros());
        let mut runs = [(0usize, 0usize); NV];
        for f in 0..NFEAT {
            let x = [xd[3 * f], xd[3 * f + 1], xd[3 * f + 2]];
            add_normal_block(&mut a, &mut b, &jac[f], w[f], &x, &mut runs);
        }
        (a, b)
    }

    /// The textbook loops, one row at a time: the reference the blocked code must equal.
    fn cholesky_solve_row_by_row<const N: usize>(a: &mut [[f32; N]; N], b: &mut [f32; N]) {
        for j in 0..N {
            let mut d = a[j][j];
            for k in 0..j {
                d -= a[j][k] * a[j][k];
            }
            let d = libm::sqrtf(d);
            a[j][j] = d;
            for i in j + 1..N {
                let mut s = a[i][j];
                for k in 0..j {
                    s -= a[i][k] * a[j][k];
                }
                a[i][j] = s / d;
            }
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
    }

    fn check_cholesky<const N: usize>(rng: &mut Lcg) {
        // A = M Mᵀ + 0.1 I, summed in f64 and rounded: symmetric positive definite.
        let m: [[f32; N]; N] = core::array::from_fn(|_| core::array::from_fn(|_| rng.next()));
        let a: [[f32; N]; N] = core::array::from_fn(|i| {
            core::array::from_fn(|j| {
                let s: f64 = (0..N).map(|k| m[i][k] as f64 * m[j][k] as f64).sum();
                (s + if i == j { 0.1 } else { 0.0 }) as f32
            })
        });
        let b: [f32; N] = core::array::from_fn(|_| rng.next());
        let (mut a1, mut b1) = (a, b);
        let (mut a2, mut b2) = (a, b);
        assert!(cholesky_solve(&mut a1, &mut b1));
        cholesky_solve_row_by_row(&mut a2, &mut b2);
        for i in 0..N {
            assert_eq!(b1[i].to_bits(), b2[i].to_bits(), "N = {N}: x[{i}]");
            for j in 0..=i {
                assert_eq!(
                    a1[i][j].to_bits(),
                    a2[i][j].to_bits(),
                    "N = {N}: L[{i}][{j}]"
                );
            }
        }
    }

    /// The blocked factor and forward solve (four, two and one rows at a time) give the textbook
    /// loops' results to the bit, for every size that exercises a different mix of the blocks.
    #[test]
    fn blocked_cholesky_solve_equals_the_row_by_row_loops_to_the_bit() {
        let mut rng = Lcg(7);
        for _ in 0..20 {
            check_cholesky::<1>(&mut rng);
            check_cholesky::<2>(&mut rng);
            check_cholesky::<3>(&mut rng);
            check_cholesky::<4>(&mut rng);
            check_cholesky::<5>(&mut rng);
            check_cholesky::<6>(&mut rng);
            check_cholesky::<7>(&mut rng);
            check_cholesky::<8>(&mut rng);
            check_cholesky::<9>(&mut rng);
            check_cholesky::<NV>(&mut rng);
        }
    }

    /// The IK's own normal equations (JᵀWJ + λI at random configurations, the weights and
    /// damping of `controller.toml`) solved by [`solve_normal_equations`] against nalgebra's
    /// `Cholesky` in f64 on the full symmetric matrix: the solution within κ(A) · ε of it (the
    /// bound of a backward-stable f32 solve), and a backward error below 10 f32 ulps.
    #[test]
    fn normal_equations_solve_matches_nalgebra_s_cholesky() {
        let model = Model::new();
        let st = IkSettings::default();
        let mut rng = Lcg(5);
        let mut worst = [0.0f64; 2];
        for _ in 0..50 {
            let kin = random_kinematics(&model, &mut rng);
            let mut jac = [Jac3::zeros(); NFEAT];
            let xd: [f32; NF] = core::array::from_fn(|_| rng.next());
            let target = IkTarget {
                soles: [Pose::default(); 2],
                sole_vel: [ZERO; 2],
                com: ZERO,
                com_vel: ZERO,
                pelvis_rot: IDENTITY,
            };
            features(&model, &kin, &target, 20.0, &mut jac, &mut [0.0; NF]);
            let w = [0, 1, 0, 1, 2, 3].map(|k| st.weights[k]);
            let (mut a, mut b) = block_sums(&jac, &w, &xd);
            for i in 0..NV {
                a[(i, i)] += st.damping;
            }
            // The full symmetric matrix from the triangle that was formed.
            let full = NormalMatrix::from_fn(|i, j| a[(i.min(j), i.max(j))]);
            let (full64, b64) = (full.cast::<f64>(), b.cast::<f64>());
            let reference = full64.cholesky().expect("positive definite").solve(&b64);
            assert!(solve_normal_equations(&mut a, &mut b));
            let x = b.cast::<f64>();
            // Forward error against its bound for a backward-stable solve: κ(A) · ε (f32).
            let eig = full64.symmetric_eigenvalues();
            let kappa = eig.max() / eig.min();
            let forward = (x - reference).norm() / reference.norm();
            let backward = (full64 * x - b64).norm() / (full64.norm() * x.norm());
            let bound = kappa * f32::EPSILON as f64;
            worst = [worst[0].max(forward / bound), worst[1].max(backward)];
        }
        println!(
            "IK normal equations vs nalgebra's Cholesky: forward error {:.1e} of κ ε, backward {:.1e}",
            worst[0], worst[1]
        );
        assert!(worst[0] < 1.0, "forward error {} of κ ε", worst[0]);
        assert!(worst[1] < 1e-6, "backward error {}", worst[1]);
    }

    /// The normal equations added a block at a time equal those added a row at a time over every
    /// column (the dense sum, zeros included), to the bit, on the IK's own feature Jacobians at
    /// random configurations.
    #[test]
    fn normal_equations_by_block_equal_the_dense_row_by_row_sums_to_the_bit() {
        let model = Model::new();
        let mut rng = Lcg(11);
        for _ in 0..50 {
            let kin = random_kinematics(&model, &mut rng);
            let target = IkTarget {
                soles: [0, 1].map(|_| Pose {
                    pos: V3::new(0.2 * rng.next(), 0.2 * rng.next(), 0.05 * rng.next()),
                    rot: axis_angle(&V3::z(), 0.3 * rng.next()),
                }),
                sole_vel: [V3::new(rng.next(), rng.next(), rng.next()); 2],
                com: V3::new(0.05 * rng.next(), 0.05 * rng.next(), 0.85),
                com_vel: V3::new(rng.next(), rng.next(), 0.0),
                pelvis_rot: IDENTITY,
            };
            let mut jac = [Jac3::zeros(); NFEAT];
            let mut xd = [0.0f32; NF];
            features(&model, &kin, &target, 20.0, &mut jac, &mut xd);
            let w = [10.0, 1.0, 10.0, 1.0, 10.0, 1.0];
            let (a1, b1) = block_sums(&jac, &w, &xd);
            let (mut a2, mut b2) = ([[0.0f32; NV]; NV], [0.0f32; NV]);
            for f in 0..NFEAT {
                for r in 0..3 {
                    let row = jac[f].row(r);
                    for i in 0..NV {
                        let wi = w[f] * row[i];
                        b2[i] += wi * xd[3 * f + r];
                        for j in 0..=i {
                            a2[i][j] += wi * row[j];
                        }
                    }
                }
            }
            for i in 0..NV {
                assert_eq!(b1[i].to_bits(), b2[i].to_bits(), "b[{i}]");
                for j in 0..=i {
                    // Row i of the lower triangle is the matrix's column i (its upper part).
                    assert_eq!(a1[(j, i)].to_bits(), a2[i][j].to_bits(), "a[{i}][{j}]");
                }
            }
        }
    }
}
