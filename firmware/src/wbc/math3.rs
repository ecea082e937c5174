//! 3-vectors and 3×3 matrices in `f32` as plain arrays: the small algebra the whole-body code
//! needs, with no allocation and no panicking path (all indices are constant).

/// A 3-vector.
pub type V3 = [f32; 3];
/// A 3×3 matrix, row-major.
pub type M3 = [[f32; 3]; 3];

/// The zero vector.
pub const ZERO: V3 = [0.0; 3];
/// The identity matrix.
pub const IDENTITY: M3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// a + b.
pub fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
/// a − b.
pub fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
/// s·a.
pub fn scale(s: f32, a: V3) -> V3 {
    [s * a[0], s * a[1], s * a[2]]
}
/// a·b.
pub fn dot(a: V3, b: V3) -> f32 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
/// a × b.
pub fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
/// |a|.
pub fn norm(a: V3) -> f32 {
    libm::sqrtf(dot(a, a))
}
/// M v.
pub fn mv(m: &M3, v: V3) -> V3 {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
/// Mᵀ v.
pub fn mtv(m: &M3, v: V3) -> V3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}
/// A B.
pub fn mm(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}
/// Aᵀ.
pub fn transpose(a: &M3) -> M3 {
    [
        [a[0][0], a[1][0], a[2][0]],
        [a[0][1], a[1][1], a[2][1]],
        [a[0][2], a[1][2], a[2][2]],
    ]
}
/// R I Rᵀ: an inertia tensor rotated into R's parent frame.
pub fn rotate_inertia(r: &M3, i: &M3) -> M3 {
    mm(&mm(r, i), &transpose(r))
}
/// Rotation by `angle` about the unit `axis` (Rodrigues).
pub fn axis_angle(axis: V3, angle: f32) -> M3 {
    let (s, c) = crate::num::sin_cos_f32(angle);
    let t = 1.0 - c;
    let [x, y, z] = axis;
    [
        [t * x * x + c, t * x * y - s * z, t * x * z + s * y],
        [t * x * y + s * z, t * y * y + c, t * y * z - s * x],
        [t * x * z - s * y, t * y * z + s * x, t * z * z + c],
    ]
}
/// Rotation about z by `yaw`.
pub fn rot_z(yaw: f32) -> M3 {
    axis_angle([0.0, 0.0, 1.0], yaw)
}
/// The yaw of a rotation (heading of its x axis in the world xy plane).
pub fn yaw_of(r: &M3) -> f32 {
    libm::atan2f(r[1][0], r[0][0])
}
/// The rotation of a unit quaternion (w, x, y, z); the quaternion is normalised first and the
/// identity returned for a zero or non-finite one.
pub fn quat_to_mat(q: [f32; 4]) -> M3 {
    let n = libm::sqrtf(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if !(n.is_finite() && n > 1e-6) {
        return IDENTITY;
    }
    let [w, x, y, z] = [q[0] / n, q[1] / n, q[2] / n, q[3] / n];
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}
/// The rotation vector (axis × angle) of a small rotation R, from its skew part: for
/// R = I + `[θ]×` + O(θ²) this is θ; exact in direction, and accurate in size to a few percent
/// below 0.5 rad.
pub fn rotation_error(r: &M3) -> V3 {
    [
        0.5 * (r[2][1] - r[1][2]),
        0.5 * (r[0][2] - r[2][0]),
        0.5 * (r[1][0] - r[0][1]),
    ]
}
/// f64 table entry to f32.
pub fn v3_from(v: &[f64; 3]) -> V3 {
    [v[0] as f32, v[1] as f32, v[2] as f32]
}
/// f64 table entry to f32.
pub fn m3_from(m: &[[f64; 3]; 3]) -> M3 {
    [v3_from(&m[0]), v3_from(&m[1]), v3_from(&m[2])]
}
/// Every component finite.
pub fn finite(a: V3) -> bool {
    a.iter().all(|v| v.is_finite())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: V3, b: V3, tol: f32) -> bool {
        norm(sub(a, b)) <= tol
    }

    fn unit(a: V3) -> V3 {
        scale(1.0 / norm(a), a)
    }

    #[test]
    fn rotation_error_is_sin_angle_along_the_exact_axis() {
        // The skew part of R(axis, θ) is sin θ · axis: exact in direction, short by
        // 1 − sin θ/θ in size (0.17 % at 0.1 rad, 1.5 % at 0.3 rad, 4 % at 0.5 rad).
        let axis = unit([0.3, -0.5, 0.81]);
        for angle in [1e-4f32, 1e-2, 0.1, 0.3, 0.5, 1.5] {
            let got = rotation_error(&axis_angle(axis, angle));
            assert!(
                close(got, scale(libm::sinf(angle), axis), 1e-6),
                "{angle}: {got:?}"
            );
        }
        assert_eq!(rotation_error(&IDENTITY), ZERO);
    }

    #[test]
    fn quaternion_rotation_matches_axis_angle_and_rejects_a_zero_quaternion() {
        let axis = [0.0f32, 0.6, 0.8];
        let angle = 0.7f32;
        let (s, c) = (libm::sinf(0.5 * angle), libm::cosf(0.5 * angle));
        // Not normalised: scaled by 2.
        let q = [
            2.0 * c,
            2.0 * s * axis[0],
            2.0 * s * axis[1],
            2.0 * s * axis[2],
        ];
        let (got, want) = (quat_to_mat(q), axis_angle(axis, angle));
        for i in 0..3 {
            assert!(close(got[i], want[i], 1e-6), "row {i}: {got:?} vs {want:?}");
        }
        assert_eq!(quat_to_mat([0.0; 4]), IDENTITY);
        assert_eq!(quat_to_mat([f32::NAN, 0.0, 0.0, 0.0]), IDENTITY);
    }

    #[test]
    fn products_transposes_and_yaw_agree() {
        let r = mm(&rot_z(0.4), &axis_angle(unit([1.0, 2.0, 0.5]), 0.9));
        let v = [0.3f32, -1.2, 2.0];
        // Rᵀ R = I, Mᵀv = (Mᵀ)v, R(a × b) = Ra × Rb.
        let rtr = mm(&transpose(&r), &r);
        for i in 0..3 {
            assert!(close(rtr[i], IDENTITY[i], 1e-6), "{rtr:?}");
        }
        assert!(close(mtv(&r, v), mv(&transpose(&r), v), 1e-6));
        let b = [0.5f32, 0.1, -0.7];
        assert!(close(
            mv(&r, cross(v, b)),
            cross(mv(&r, v), mv(&r, b)),
            1e-5
        ));
        assert!((yaw_of(&rot_z(0.4)) - 0.4).abs() < 1e-6);
        assert!((dot(v, cross(v, b))).abs() < 1e-6);
    }
}
