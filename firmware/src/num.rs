//! The float types the numeric code is generic over (`f32` and `f64`).
//!
//! A deliberately small trait: exactly the operations the controller uses, each mapped to `core`
//! or `libm`, so the same code runs in `no_std` on the MCU and in tests on the host.

use core::fmt::Debug;
use core::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// A real number type: `f32` or `f64`. The nalgebra and num-traits bounds (which both types
/// meet) let the QP run its matrix-vector products through nalgebra's `gemv`.
pub trait Real:
    'static
    + nalgebra::Scalar
    + num_traits::Zero
    + num_traits::One
    + nalgebra::ClosedAddAssign
    + nalgebra::ClosedMulAssign
    + Copy
    + Debug
    + Default
    + PartialOrd
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// 0.
    const ZERO: Self;
    /// 1.
    const ONE: Self;
    /// Machine epsilon.
    const EPSILON: Self;
    /// +∞.
    const INFINITY: Self;
    /// Nearest value of this type to `v`.
    fn from_f64(v: f64) -> Self;
    /// Widening to f64 (exact).
    fn to_f64(self) -> f64;
    /// Square root (NaN for negative input).
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// Neither NaN nor ±∞.
    fn is_finite(self) -> bool;
    /// The larger of two values (the non-NaN one if one is NaN).
    fn max(self, o: Self) -> Self;
    /// The smaller of two values (the non-NaN one if one is NaN).
    fn min(self, o: Self) -> Self;
    /// `sqrt(a² + b²)` without undue overflow.
    fn hypot(self, o: Self) -> Self;
}

impl Real for f64 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const EPSILON: Self = f64::EPSILON;
    const INFINITY: Self = f64::INFINITY;
    fn from_f64(v: f64) -> Self {
        v
    }
    fn to_f64(self) -> f64 {
        self
    }
    fn sqrt(self) -> Self {
        libm::sqrt(self)
    }
    fn abs(self) -> Self {
        libm::fabs(self)
    }
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    fn max(self, o: Self) -> Self {
        libm::fmax(self, o)
    }
    fn min(self, o: Self) -> Self {
        libm::fmin(self, o)
    }
    fn hypot(self, o: Self) -> Self {
        libm::hypot(self, o)
    }
}

impl Real for f32 {
    const ZERO: Self = 0.0;
    const ONE: Self = 1.0;
    const EPSILON: Self = f32::EPSILON;
    const INFINITY: Self = f32::INFINITY;
    fn from_f64(v: f64) -> Self {
        v as f32
    }
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn sqrt(self) -> Self {
        libm::sqrtf(self)
    }
    fn abs(self) -> Self {
        libm::fabsf(self)
    }
    fn is_finite(self) -> bool {
        f32::is_finite(self)
    }
    fn max(self, o: Self) -> Self {
        libm::fmaxf(self, o)
    }
    fn min(self, o: Self) -> Self {
        libm::fminf(self, o)
    }
    fn hypot(self, o: Self) -> Self {
        libm::hypotf(self, o)
    }
}

/// Dot product of two equal-length arrays.
///
/// Four interleaved partial sums: the loop is bound by the floating-point add latency otherwise,
/// and the result differs from a left-to-right sum only by reassociation rounding.
#[inline]
pub fn dot<T: Real, const N: usize>(a: &[T; N], b: &[T; N]) -> T {
    let mut s = [T::ZERO; 4];
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    for (x, y) in ca.iter().zip(cb.iter()) {
        s[0] += x[0] * y[0];
        s[1] += x[1] * y[1];
        s[2] += x[2] * y[2];
        s[3] += x[3] * y[3];
    }
    let mut tail = T::ZERO;
    for (x, y) in ra.iter().zip(rb.iter()) {
        tail += *x * *y;
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// True if every value is finite, branch-free: x·0 is 0 for finite x and NaN for ±∞ or NaN, so
/// the sum of the products is 0 exactly when all are finite.
#[inline]
pub fn all_finite<T: Real>(v: &[T]) -> bool {
    let mut s = T::ZERO;
    for x in v {
        s += *x * T::ZERO;
    }
    s == T::ZERO
}

/// Converts an f64 matrix to `T`.
pub fn cast_matrix<T: Real, const R: usize, const C: usize>(m: &[[f64; C]; R]) -> [[T; C]; R] {
    let mut out = [[T::ZERO; C]; R];
    for (o, r) in out.iter_mut().zip(m.iter()) {
        for (ov, v) in o.iter_mut().zip(r.iter()) {
            *ov = T::from_f64(*v);
        }
    }
    out
}

/// Converts an f64 vector to `T`.
pub fn cast_vector<T: Real, const N: usize>(v: &[f64; N]) -> [T; N] {
    let mut out = [T::ZERO; N];
    for (o, x) in out.iter_mut().zip(v.iter()) {
        *o = T::from_f64(*x);
    }
    out
}

/// `v` limited to `[lo, hi]` without `f32::clamp`'s panic on `lo > hi` or NaN bounds: NaN `v`
/// gives `lo`, and `lo > hi` gives `hi`. For bounds computed at run time (limits minus margins,
/// durations).
pub fn clamp_f32(v: f32, lo: f32, hi: f32) -> f32 {
    v.max(lo).min(hi)
}

/// Cholesky factor A = LLᵀ in place: L in the lower triangle and diagonal of `a` (the strict upper
/// triangle is left as it was); false if A is not positive definite or not finite. O(N³/6).
///
/// Left-looking: column j of L from the rows above, L_ij = (A_ij − Σ_k<j L_ik L_jk) / L_jj with
/// the sum taken in k order. Four rows i at a time share each load of row j (the loop is bound
/// by loads and its short trip counts otherwise); every entry gets the same operations in the
/// same order as one row at a time, so the factor is the same to the bit. The rows left over go
/// two, then one at a time.
pub fn cholesky_in_place<T: Real, const N: usize>(a: &mut [[T; N]; N]) -> bool {
    for j in 0..N {
        let (head, below) = a.split_at_mut(j + 1);
        let Some(rj) = head.last_mut() else {
            return false;
        };
        let (lj, diag) = rj.split_at_mut(j);
        let Some(djj) = diag.first_mut() else {
            return false;
        };
        let mut d = *djj;
        for l in lj.iter() {
            d -= *l * *l;
        }
        if !(d > T::ZERO && d.is_finite()) {
            return false;
        }
        let d = d.sqrt();
        *djj = d;
        let lj = &*lj;
        let mut quads = below.chunks_exact_mut(4);
        for quad in &mut quads {
            let [r0, r1, r2, r3] = quad else {
                continue;
            };
            let mut s = [r0[j], r1[j], r2[j], r3[j]];
            for ((((l, x0), x1), x2), x3) in lj.iter().zip(&*r0).zip(&*r1).zip(&*r2).zip(&*r3) {
                s[0] -= *x0 * *l;
                s[1] -= *x1 * *l;
                s[2] -= *x2 * *l;
                s[3] -= *x3 * *l;
            }
            r0[j] = s[0] / d;
            r1[j] = s[1] / d;
            r2[j] = s[2] / d;
            r3[j] = s[3] / d;
        }
        let mut pairs = quads.into_remainder().chunks_exact_mut(2);
        for pair in &mut pairs {
            let [r0, r1] = pair else {
                continue;
            };
            let mut s = [r0[j], r1[j]];
            for ((l, x0), x1) in lj.iter().zip(&*r0).zip(&*r1) {
                s[0] -= *x0 * *l;
                s[1] -= *x1 * *l;
            }
            r0[j] = s[0] / d;
            r1[j] = s[1] / d;
        }
        for ri in pairs.into_remainder() {
            let mut s = ri[j];
            for (l, x) in lj.iter().zip(ri.iter()) {
                s -= *x * *l;
            }
            ri[j] = s / d;
        }
    }
    true
}

/// (sin x, cos x) in f32 arithmetic only (libm's `sinf`/`cosf` compute in f64, which the M4F's
/// single-precision FPU runs in software): x is reduced to z ∈ [−π/4, π/4] by a multiple of π/2
/// (π/2 split in three parts, Cody-Waite), then odd and even minimax polynomials of degree 7 and
/// 8 (the single-precision coefficients of Moshier's Cephes `sinf`/`cosf`). Within 2 ulp of the
/// rounded true values for |x| ≤ 100 (tested below); libm's for |x| > 8192 and non-finite x.
pub fn sin_cos_f32(x: f32) -> (f32, f32) {
    let ax = libm::fabsf(x);
    if ax.is_nan() || ax > 8192.0 {
        return (libm::sinf(x), libm::cosf(x));
    }
    const FOUR_OVER_PI: f32 = 1.273_239_5;
    const DP1: f32 = 0.785_156_25;
    const DP2: f32 = 2.418_756_5e-4;
    const DP3: f32 = 3.774_895e-8;
    // j: ax/(π/4) rounded up to even, so z = ax − j·π/4 ∈ [−π/4, π/4].
    let j = ((ax * FOUR_OVER_PI) as u32 + 1) & !1;
    let y = j as f32;
    let z = ((ax - y * DP1) - y * DP2) - y * DP3;
    let z2 = z * z;
    let s = z + z * z2 * (-1.666_665_5e-1 + z2 * (8.332_161e-3 + z2 * -1.951_529_6e-4));
    let c =
        1.0 - 0.5 * z2 + z2 * z2 * (4.166_664_6e-2 + z2 * (-1.388_731_6e-3 + z2 * 2.443_315_7e-5));
    // ax = z + k·π/2 with k = j/2.
    let (sn, cs) = match (j >> 1) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    };
    (if x < 0.0 { -sn } else { sn }, cs)
}

#[cfg(test)]
mod trig_tests {
    use super::sin_cos_f32;

    /// Distance in units in the last place between `a` and the f32 rounding of `exact`.
    fn ulps(a: f32, exact: f64) -> f64 {
        let r = exact as f32;
        let ulp = (libm::nextafterf(libm::fabsf(r), f32::INFINITY) - libm::fabsf(r)) as f64;
        ((a as f64) - (r as f64)).abs() / ulp.max(f32::MIN_POSITIVE as f64)
    }

    #[test]
    fn f32_sine_and_cosine_are_within_two_ulp_or_1e_8_of_the_f64_ones() {
        let mut worst = (0.0f64, 0.0f32);
        for k in -2_000_000..=2_000_000 {
            let x = k as f32 * 5e-5;
            let (s, c) = sin_cos_f32(x);
            let (es, ec) = ((x as f64).sin(), (x as f64).cos());
            for (v, e) in [(s, es), (c, ec)] {
                // Near a zero the ulp vanishes: there the absolute error counts.
                let err = if e.abs() < 1e-4 {
                    (v as f64 - e).abs() / 1e-8
                } else {
                    ulps(v, e)
                };
                if err > worst.0 {
                    worst = (err, x);
                }
            }
        }
        assert!(
            worst.0 <= 2.0,
            "worst {} (ulp or ×1e-8 absolute) at x = {}",
            worst.0,
            worst.1
        );
        let (s, c) = sin_cos_f32(f32::NAN);
        assert!(s.is_nan() && c.is_nan());
        assert_eq!(sin_cos_f32(1e6), (libm::sinf(1e6), libm::cosf(1e6)));
    }
}
