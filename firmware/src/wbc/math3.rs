//! The 3-D geometry of the whole-body code on nalgebra's fixed-size `f32` types: `V3`
//! (`Vector3`), `M3` (`Matrix3`, inertias) and `Rot3` (`Rotation3`, orientations), plus the few
//! functions nalgebra does not have in the form the controller needs (rotations from the
//! firmware's own sine and cosine, the yaw, an f32-accurate rotation logarithm). No allocation,
//! no panicking path.
//!
//! Products are nalgebra's: for 3 × 3 and 3-vectors they add their terms in index order, the
//! order the written-out sums had, so the closed loop is bit for bit what it was on arrays.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// A 3-vector.
pub type V3 = Vector3<f32>;
/// A 3 × 3 matrix (inertia tensors).
pub type M3 = Matrix3<f32>;
/// A rotation: a body's axes in its parent's coordinates.
pub type Rot3 = Rotation3<f32>;

/// The zero vector.
pub const ZERO: V3 = V3::new(0.0, 0.0, 0.0);
/// The identity rotation.
pub const IDENTITY: Rot3 = Rot3::from_matrix_unchecked(M3::new(
    1.0, 0.0, 0.0, //
    0.0, 1.0, 0.0, //
    0.0, 0.0, 1.0,
));

/// Rotation by `angle` about the unit `axis` (Rodrigues), with the firmware's `f32` sine and
/// cosine (nalgebra's `Rotation3::from_axis_angle` calls libm's `sinf`/`cosf`, f64 inside).
pub fn axis_angle(axis: &V3, angle: f32) -> Rot3 {
    let (s, c) = crate::num::sin_cos_f32(angle);
    let t = 1.0 - c;
    let (x, y, z) = (axis[0], axis[1], axis[2]);
    Rot3::from_matrix_unchecked(M3::new(
        t * x * x + c,
        t * x * y - s * z,
        t * x * z + s * y,
        t * x * y + s * z,
        t * y * y + c,
        t * y * z - s * x,
        t * x * z - s * y,
        t * y * z + s * x,
        t * z * z + c,
    ))
}
/// Rotation about z by `yaw`.
pub fn rot_z(yaw: f32) -> Rot3 {
    axis_angle(&V3::z(), yaw)
}
/// The yaw of a rotation (heading of its x axis in the world xy plane).
pub fn yaw_of(r: &Rot3) -> f32 {
    libm::atan2f(r[(1, 0)], r[(0, 0)])
}
/// The rotation of a unit quaternion (w, x, y, z); the quaternion is normalised first and the
/// identity returned for a zero or non-finite one.
pub fn quat_to_rot(q: [f32; 4]) -> Rot3 {
    let n = libm::sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if !(n.is_finite() && n > 1e-6) {
        return IDENTITY;
    }
    let [w, x, y, z] = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
    Rot3::from_matrix_unchecked(M3::new(
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ))
}
/// The rotation vector (axis × angle, the angle in [0, π]) of R: SO(3)'s logarithm, the error
/// the IK and the posture control feed back. The skew part of R is sin θ · axis and
/// (tr R − 1)/2 = cos θ, so θ = atan2(sin θ, cos θ) keeps its precision at small angles
/// (nalgebra's `Rotation3::scaled_axis` takes acos((tr R − 1)/2), which in f32 is 0 below
/// 3e-4 rad and coarse above). At θ = 0 (or a non-finite R) the skew part itself is returned.
pub fn rotation_error(r: &Rot3) -> V3 {
    let skew = V3::new(
        0.5 * (r[(2, 1)] - r[(1, 2)]),
        0.5 * (r[(0, 2)] - r[(2, 0)]),
        0.5 * (r[(1, 0)] - r[(0, 1)]),
    );
    let sin = skew.norm();
    let cos = 0.5 * (r[(0, 0)] + r[(1, 1)] + r[(2, 2)] - 1.0);
    if !(sin > 0.0 && sin.is_finite() && cos.is_finite()) {
        return skew;
    }
    (libm::atan2f(sin, cos) / sin) * skew
}
/// f64 table entry to f32.
pub fn v3_from(v: &[f64; 3]) -> V3 {
    V3::new(v[0] as f32, v[1] as f32, v[2] as f32)
}
/// f64 table entry (row-major, as the generated tables are written) to f32.
pub fn m3_from(m: &[[f64; 3]; 3]) -> M3 {
    M3::from_fn(|i, j| m[i][j] as f32)
}
/// A generated rotation table (row-major) to f32.
pub fn rot3_from(m: &[[f64; 3]; 3]) -> Rot3 {
    Rot3::from_matrix_unchecked(m3_from(m))
}
/// R I Rᵀ: an inertia tensor rotated into R's parent frame.
pub fn rotate_inertia(r: &Rot3, i: &M3) -> M3 {
    r.matrix() * i * r.matrix().transpose()
}
/// Every component finite.
pub fn finite(a: &V3) -> bool {
    a.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: V3, b: V3, tol: f32) -> bool {
        (a - b).norm() <= tol
    }

    fn close_rot(a: &Rot3, b: &Rot3, tol: f32) -> bool {
        (a.matrix() - b.matrix()).iter().all(|d| d.abs() <= tol)
    }

    #[test]
    fn rotation_error_is_the_exact_rotation_vector() {
        // θ · axis at every angle up to π (the skew part alone would be sin θ · axis: 1.5 %
        // short at 0.3 rad, 36 % at π/2), to f32 precision relative to θ.
        let axis = V3::new(0.3, -0.5, 0.81).normalize();
        for angle in [1e-6f32, 1e-4, 1e-2, 0.1, 0.3, 0.5, 1.5, 2.5, 3.0] {
            let got = rotation_error(&axis_angle(&axis, angle));
            assert!(
                close(got, angle * axis, 3e-7 * angle.max(1.0)),
                "{angle}: {got:?}"
            );
            // nalgebra's own logarithm where f32's acos still resolves the angle.
            if angle >= 0.1 {
                assert!(close(got, axis_angle(&axis, angle).scaled_axis(), 1e-5));
            }
        }
        // Both directions, and the inverse rotation's error is the negative.
        let r = axis_angle(&axis, 0.4);
        assert!(close(
            rotation_error(&r.inverse()),
            -rotation_error(&r),
            1e-7
        ));
        assert_eq!(rotation_error(&IDENTITY), ZERO);
        let bad = Rot3::from_matrix_unchecked(M3::from_element(f32::NAN));
        assert!(rotation_error(&bad).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn rotations_match_nalgebra_s_axis_angle_and_quaternion() {
        let axis = V3::new(0.0, 0.6, 0.8);
        let angle = 0.7f32;
        let unit = nalgebra::Unit::new_normalize(axis);
        let want = Rot3::from_axis_angle(&unit, angle);
        assert!(close_rot(&axis_angle(&axis, angle), &want, 1e-6));
        let (s, c) = (libm::sinf(0.5 * angle), libm::cosf(0.5 * angle));
        // Not normalised: scaled by 2.
        let q = [
            2.0 * c,
            2.0 * s * axis[0],
            2.0 * s * axis[1],
            2.0 * s * axis[2],
        ];
        assert!(close_rot(&quat_to_rot(q), &want, 1e-6));
        let uq = nalgebra::UnitQuaternion::from_axis_angle(&unit, angle).to_rotation_matrix();
        assert!(close_rot(&quat_to_rot(q), &uq, 1e-6));
        assert_eq!(quat_to_rot([0.0; 4]), IDENTITY);
        assert_eq!(quat_to_rot([f32::NAN, 0.0, 0.0, 0.0]), IDENTITY);
    }

    #[test]
    fn products_inverses_and_yaw_agree() {
        let r = rot_z(0.4) * axis_angle(&V3::new(1.0, 2.0, 0.5).normalize(), 0.9);
        let v = V3::new(0.3, -1.2, 2.0);
        // Rᵀ R = I, R⁻¹ v = Rᵀ v, R(a × b) = Ra × Rb.
        assert!(close_rot(&(r.inverse() * r), &IDENTITY, 1e-6));
        assert!(close(r.inverse() * v, r.matrix().transpose() * v, 1e-6));
        let b = V3::new(0.5, 0.1, -0.7);
        assert!(close(r * v.cross(&b), (r * v).cross(&(r * b)), 1e-5));
        assert!((yaw_of(&rot_z(0.4)) - 0.4).abs() < 1e-6);
        assert!(v.dot(&v.cross(&b)).abs() < 1e-6);
        // The generated tables are row-major.
        let m = m3_from(&[[1.0, 2.0, 3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.0]]);
        assert_eq!((m[(0, 1)], m[(1, 0)], m[(2, 2)]), (2.0, 4.0, 9.0));
    }
}
