//! Spatial (6-D) vector algebra in Featherstone's convention: motion vectors [ω; v] and force
//! vectors [n; f], angular part first; Plücker transforms X = rot(E)·xlt(r) taking coordinates
//! from a frame A to a frame B whose origin is at r (in A) and whose axes are E·(A's axes).

use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// A spatial motion or force vector.
pub type SVec = Vector6<f64>;

/// The skew matrix with `skew(a)·b = a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Angular part of a spatial vector.
pub fn ang(v: &SVec) -> Vector3<f64> {
    Vector3::new(v[0], v[1], v[2])
}

/// Linear part of a spatial vector.
pub fn lin(v: &SVec) -> Vector3<f64> {
    Vector3::new(v[3], v[4], v[5])
}

/// [a; b] as a spatial vector.
pub fn svec(a: &Vector3<f64>, b: &Vector3<f64>) -> SVec {
    Vector6::new(a.x, a.y, a.z, b.x, b.y, b.z)
}

/// Motion cross product v ×ₘ m.
pub fn cross_motion(v: &SVec, m: &SVec) -> SVec {
    let (w, u) = (ang(v), lin(v));
    let (mw, mu) = (ang(m), lin(m));
    svec(&w.cross(&mw), &(w.cross(&mu) + u.cross(&mw)))
}

/// Force cross product v ×_f f.
pub fn cross_force(v: &SVec, f: &SVec) -> SVec {
    let (w, u) = (ang(v), lin(v));
    let (n, fl) = (ang(f), lin(f));
    svec(&(w.cross(&n) + u.cross(&fl)), &w.cross(&fl))
}

/// A Plücker transform from frame A to frame B: `e` rotates A-coordinates into B-coordinates,
/// `r` is B's origin in A-coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Xform {
    /// Rotation, A → B coordinates.
    pub e: Matrix3<f64>,
    /// Origin of B in A.
    pub r: Vector3<f64>,
}

impl Xform {
    /// The identity.
    pub fn identity() -> Xform {
        Xform {
            e: Matrix3::identity(),
            r: Vector3::zeros(),
        }
    }

    /// Transforms a motion vector from A to B coordinates.
    pub fn motion(&self, m: &SVec) -> SVec {
        let (w, v) = (ang(m), lin(m));
        svec(&(self.e * w), &(self.e * (v - self.r.cross(&w))))
    }

    /// Transforms a force vector from A to B coordinates.
    pub fn force(&self, f: &SVec) -> SVec {
        let (n, fl) = (ang(f), lin(f));
        svec(&(self.e * (n - self.r.cross(&fl))), &(self.e * fl))
    }

    /// Xᵀ applied to a force in B coordinates: the same force in A coordinates.
    pub fn force_back(&self, f: &SVec) -> SVec {
        let (n, fl) = (ang(f), lin(f));
        let (n_a, f_a) = (self.e.transpose() * n, self.e.transpose() * fl);
        svec(&(n_a + self.r.cross(&f_a)), &f_a)
    }

    /// X⁻¹ applied to a motion in B coordinates: the same motion in A coordinates.
    pub fn motion_back(&self, m: &SVec) -> SVec {
        let (w, v) = (ang(m), lin(m));
        let (w_a, v_a) = (self.e.transpose() * w, self.e.transpose() * v);
        svec(&w_a, &(v_a + self.r.cross(&w_a)))
    }

    /// `self ∘ first`: first A → B (`first`), then B → C (`self`).
    pub fn compose(&self, first: &Xform) -> Xform {
        Xform {
            e: self.e * first.e,
            r: first.r + first.e.transpose() * self.r,
        }
    }

    /// The 6×6 motion transform matrix.
    pub fn matrix(&self) -> Matrix6<f64> {
        let mut x = Matrix6::zeros();
        let erx = -self.e * skew(&self.r);
        x.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.e);
        x.fixed_view_mut::<3, 3>(3, 0).copy_from(&erx);
        x
    }

    /// A symmetric 6×6 inertia I (rigid or articulated) given in B coordinates, expressed in A
    /// coordinates: Xᵀ I X, by 3×3 blocks. With I = [A B; Bᵀ C], the rotated blocks
    /// Ā = EᵀAE, B̄ = EᵀBE, C̄ = EᵀCE and R = r×:
    /// Xᵀ I X = [Ā + R B̄ᵀ − B̄ R − R C̄ R, B̄ + R C̄; (B̄ + R C̄)ᵀ, C̄]
    /// (about 40 % of the products of the dense form, which [`Xform::inertia_back_dense`] keeps
    /// as the reference).
    pub fn inertia_back(&self, i: &Matrix6<f64>) -> Matrix6<f64> {
        // Plain arrays: the 3×3 products unroll completely (nalgebra's generic ones did not).
        let e: [[f64; 3]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| self.e[(r, c)]));
        // Eᵀ M E.
        let rotate = |m: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
            let me: [[f64; 3]; 3] = std::array::from_fn(|r| {
                std::array::from_fn(|c| m[r][0] * e[0][c] + m[r][1] * e[1][c] + m[r][2] * e[2][c])
            });
            std::array::from_fn(|r| {
                std::array::from_fn(|c| {
                    e[0][r] * me[0][c] + e[1][r] * me[1][c] + e[2][r] * me[2][c]
                })
            })
        };
        let mut out = [[0.0; 6]; 6];
        self.inertia_back_rotated(i, rotate, &mut out, |o, v| *o = v);
        Matrix6::from_data(nalgebra::ArrayStorage(out))
    }

    /// `to +=` [`Xform::inertia_back`]`(i)` for a transform whose rotation is a plane rotation
    /// about coordinate axis `k` by the angle of `(s, c)` = (sin, cos) (as `Model::joint_xform`
    /// builds for a coordinate-axis joint on a translation-only tree): each rotated block mixes
    /// two rows and two columns only, and each entry is added as it is computed (the same values
    /// as adding the product, without the 6 × 6 in between). `self.e` must be that rotation.
    pub fn add_inertia_back_plane(
        &self,
        i: &Matrix6<f64>,
        k: usize,
        (s, c): (f64, f64),
        to: &mut Matrix6<f64>,
    ) {
        let (out, put) = (&mut to.data.0, |o: &mut f64, v: f64| *o += v);
        // Each axis its own instance: the rows and columns are constants, so the rotation
        // unrolls into registers (a run-time index kept it in memory).
        #[inline(always)]
        fn plane<const U: usize, const V: usize>(
            mut m: [[f64; 3]; 3],
            s: f64,
            c: f64,
        ) -> [[f64; 3]; 3] {
            // M E: columns U, V mix (E[U][U] = E[V][V] = c, E[U][V] = s, E[V][U] = −s).
            for row in &mut m {
                let (a, b) = (row[U], row[V]);
                row[U] = a * c - b * s;
                row[V] = a * s + b * c;
            }
            // Eᵀ (M E): rows U, V mix the same way.
            for col in 0..3 {
                let (a, b) = (m[U][col], m[V][col]);
                m[U][col] = a * c - b * s;
                m[V][col] = a * s + b * c;
            }
            m
        }
        match k {
            0 => self.inertia_back_rotated(i, |m| plane::<1, 2>(m, s, c), out, put),
            1 => self.inertia_back_rotated(i, |m| plane::<2, 0>(m, s, c), out, put),
            2 => self.inertia_back_rotated(i, |m| plane::<0, 1>(m, s, c), out, put),
            // Not a coordinate axis: the general product (same result).
            _ => *to += self.inertia_back(i),
        }
    }

    /// Xᵀ I X given the block rotation M ↦ Eᵀ M E, each entry handed to `put` with its place in
    /// `out` (column-major, nalgebra's storage).
    #[inline(always)]
    fn inertia_back_rotated(
        &self,
        i: &Matrix6<f64>,
        rotate: impl Fn([[f64; 3]; 3]) -> [[f64; 3]; 3],
        out: &mut [[f64; 6]; 6],
        put: impl Fn(&mut f64, f64),
    ) {
        // nalgebra's storage is column-major: cols[c][r] = I(r, c).
        let cols = &i.data.0;
        let block = |r0: usize, c0: usize| -> [[f64; 3]; 3] {
            std::array::from_fn(|r| std::array::from_fn(|c| cols[c0 + c][r0 + r]))
        };
        let (a, b, c) = (
            rotate(block(0, 0)),
            rotate(block(0, 3)),
            rotate(block(3, 3)),
        );
        let r = [self.r.x, self.r.y, self.r.z];
        if r == [0.0; 3] {
            // A co-located frame (a hip's three joints, the torso's last two): every R term is
            // a zero, so the blocks are the rotated ones (adding those zeros changes at most a
            // zero's sign).
            for x in 0..3 {
                for y in 0..3 {
                    put(&mut out[y][x], a[x][y]);
                    put(&mut out[3 + y][x], b[x][y]);
                    put(&mut out[x][3 + y], b[x][y]);
                    put(&mut out[3 + y][3 + x], c[x][y]);
                }
            }
            return;
        }
        // r × (column j of m), for every j: the matrix R·m.
        let cross_cols = |m: &[[f64; 3]; 3]| -> [[f64; 3]; 3] {
            let mut out = [[0.0; 3]; 3];
            for j in 0..3 {
                out[0][j] = r[1] * m[2][j] - r[2] * m[1][j];
                out[1][j] = r[2] * m[0][j] - r[0] * m[2][j];
                out[2][j] = r[0] * m[1][j] - r[1] * m[0][j];
            }
            out
        };
        let rc = cross_cols(&c);
        let bt: [[f64; 3]; 3] = std::array::from_fn(|x| std::array::from_fn(|y| b[y][x]));
        let rbt = cross_cols(&bt);
        // −R C̄ R = R (R C̄)ᵀ, as C̄ is symmetric and Rᵀ = −R.
        let rct: [[f64; 3]; 3] = std::array::from_fn(|x| std::array::from_fn(|y| rc[y][x]));
        let rcr = cross_cols(&rct);
        for x in 0..3 {
            for y in 0..3 {
                let tr = b[x][y] + rc[x][y];
                // out[col][row]
                put(&mut out[y][x], a[x][y] + rbt[x][y] + rbt[y][x] + rcr[x][y]);
                put(&mut out[3 + y][x], tr);
                put(&mut out[x][3 + y], tr);
                put(&mut out[3 + y][3 + x], c[x][y]);
            }
        }
    }

    /// [`Xform::inertia_back`] as the dense product Xᵀ I X (the reference for its test).
    pub fn inertia_back_dense(&self, i: &Matrix6<f64>) -> Matrix6<f64> {
        let x = self.matrix();
        x.transpose() * i * x
    }
}

/// Rotation matrix of angle `q` about the unit axis `a` (Rodrigues).
pub fn axis_angle(a: &Vector3<f64>, q: f64) -> Matrix3<f64> {
    axis_angle_trig(a, q.sin(), q.cos())
}

/// [`axis_angle`] from (sin q, cos q).
pub fn axis_angle_trig(a: &Vector3<f64>, sin: f64, cos: f64) -> Matrix3<f64> {
    let k = skew(a);
    Matrix3::identity() + k * sin + k * k * (1.0 - cos)
}

/// Rotation matrix of URDF roll-pitch-yaw (fixed axes x, then y, then z): R = Rz·Ry·Rx.
pub fn rpy(r: f64, p: f64, y: f64) -> Matrix3<f64> {
    let rx = axis_angle(&Vector3::x(), r);
    let ry = axis_angle(&Vector3::y(), p);
    let rz = axis_angle(&Vector3::z(), y);
    rz * ry * rx
}

/// The 6×6 spatial inertia of a body of mass `m`, COM `c` and rotational inertia `i_com` about
/// the COM, all in the body frame.
pub fn spatial_inertia(m: f64, c: &Vector3<f64>, i_com: &Matrix3<f64>) -> Matrix6<f64> {
    let cx = skew(c);
    let mut out = Matrix6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&(i_com + m * cx * cx.transpose()));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&(m * cx));
    out.fixed_view_mut::<3, 3>(3, 0)
        .copy_from(&(m * cx.transpose()));
    out.fixed_view_mut::<3, 3>(3, 3)
        .copy_from(&(m * Matrix3::identity()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn some_xform() -> Xform {
        Xform {
            e: rpy(0.3, -0.7, 1.1),
            r: Vector3::new(0.2, -0.5, 0.9),
        }
    }

    #[test]
    fn transforms_match_their_matrices_and_invert() {
        let x = some_xform();
        let m = Vector6::new(0.1, -0.4, 0.3, 1.0, 2.0, -0.5);
        assert!((x.motion(&m) - x.matrix() * m).norm() < 1e-14);
        assert!((x.motion_back(&x.motion(&m)) - m).norm() < 1e-14);
        let f = Vector6::new(3.0, -1.0, 0.5, 10.0, 0.0, -2.0);
        // Power is frame invariant: (X m)·(X* f) = m·f.
        assert!((x.motion(&m).dot(&x.force(&f)) - m.dot(&f)).abs() < 1e-12);
        assert!((x.force_back(&x.force(&f)) - f).norm() < 1e-13);
        let y = Xform {
            e: rpy(-0.2, 0.4, 0.1),
            r: Vector3::new(-0.3, 0.1, 0.2),
        };
        assert!((y.compose(&x).motion(&m) - y.motion(&x.motion(&m))).norm() < 1e-13);
    }

    #[test]
    fn block_inertia_transform_matches_the_dense_product() {
        let x = some_xform();
        // A symmetric, non-rigid-body 6×6 (as ABA's articulated inertias are).
        let m = Matrix6::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 - 4.0 + (r * c) as f64 * 0.1);
        let sym = m + m.transpose() + Matrix6::identity() * 20.0;
        let d = x.inertia_back(&sym) - x.inertia_back_dense(&sym);
        assert!(d.norm() < 1e-12 * sym.norm(), "{d}");
        let rigid = spatial_inertia(3.0, &Vector3::new(0.1, -0.2, 0.05), &Matrix3::identity());
        let d = x.inertia_back(&rigid) - x.inertia_back_dense(&rigid);
        assert!(d.norm() < 1e-13 * rigid.norm(), "{d}");
        // Plane rotations about each coordinate axis (the joints' fast path).
        for k in 0..3 {
            let q: f64 = 0.7 - 0.4 * k as f64;
            // Xᵀ I X by the plane rotation, added into zeros.
            let plane = |x: &Xform, k: usize| {
                let mut m = Matrix6::zeros();
                x.add_inertia_back_plane(&sym, k, q.sin_cos(), &mut m);
                m
            };
            let e = axis_angle(&Vector3::ith(k, 1.0), q).transpose();
            let x = Xform {
                e,
                r: Vector3::new(0.1, -0.3, 0.25),
            };
            let d = plane(&x, k) - x.inertia_back_dense(&sym);
            assert!(d.norm() < 1e-12 * sym.norm(), "axis {k}: {d}");
            // A co-located joint (r = 0: the translation's terms are left out).
            let x = Xform {
                e,
                r: Vector3::zeros(),
            };
            let d = plane(&x, k) - x.inertia_back_dense(&sym);
            assert!(d.norm() < 1e-12 * sym.norm(), "axis {k}, co-located: {d}");
        }
        let x = Xform {
            r: Vector3::zeros(),
            ..some_xform()
        };
        let d = x.inertia_back(&sym) - x.inertia_back_dense(&sym);
        assert!(d.norm() < 1e-12 * sym.norm(), "co-located: {d}");
    }

    #[test]
    fn spatial_inertia_gives_kinetic_energy_of_a_point_mass() {
        // A 2 kg point mass at c, body spinning about z at ω with origin fixed: T = ½ m |ω × c|².
        let c = Vector3::new(0.3, 0.0, 0.0);
        let i = spatial_inertia(2.0, &c, &Matrix3::zeros());
        let v = Vector6::new(0.0, 0.0, 1.5, 0.0, 0.0, 0.0);
        let t = 0.5 * v.dot(&(i * v));
        assert!((t - 0.5 * 2.0 * (1.5f64 * 0.3).powi(2)).abs() < 1e-14);
        assert!(rpy(0.1, 0.2, 0.3).determinant() > 0.999_999);
    }
}
