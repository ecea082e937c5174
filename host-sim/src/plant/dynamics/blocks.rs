//! A symmetric 6 × 6 spatial inertia kept as its 3 × 3 blocks, for the block-structured ABA
//! ([`super::axes`]) and the workspace that holds one per body.

use super::spatial::SVec;
use nalgebra::Matrix6;

/// A 3 × 3 block, row-major: `m[row][col]`.
pub type M3 = [[f64; 3]; 3];

/// A symmetric 6 × 6 spatial inertia [A B; Bᵀ C] by blocks, A and C symmetric.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Blocks {
    /// Angular-angular block (symmetric).
    pub a: M3,
    /// Angular-linear block.
    pub b: M3,
    /// Linear-linear block (symmetric).
    pub c: M3,
}

impl Blocks {
    /// The blocks of `m`, A and C from its upper triangle.
    pub fn from_matrix(m: &Matrix6<f64>) -> Blocks {
        let sym = |r0: usize| -> M3 {
            std::array::from_fn(|x| std::array::from_fn(|y| m[(r0 + x.min(y), r0 + x.max(y))]))
        };
        Blocks {
            a: sym(0),
            b: std::array::from_fn(|x| std::array::from_fn(|y| m[(x, 3 + y)])),
            c: sym(3),
        }
    }

    /// The full 6 × 6 matrix.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        Matrix6::from_fn(|r, c| match (r < 3, c < 3) {
            (true, true) => self.a[r][c],
            (true, false) => self.b[r][c - 3],
            (false, true) => self.b[c][r - 3],
            (false, false) => self.c[r - 3][c - 3],
        })
    }

    /// (m, m c) when this is a rigid body's inertia to the bit: C = m·1 and B = (m c)×.
    pub fn rigid_form(&self) -> Option<(f64, [f64; 3])> {
        let m = self.c[0][0];
        let mc = [self.b[2][1], self.b[0][2], self.b[1][0]];
        let skew = [
            [0.0, -mc[2], mc[1]],
            [mc[2], 0.0, -mc[0]],
            [-mc[1], mc[0], 0.0],
        ];
        let diag = [[m, 0.0, 0.0], [0.0, m, 0.0], [0.0, 0.0, m]];
        (self.c == diag && self.b == skew).then_some((m, mc))
    }

    /// I·v for a spatial vector v = [ω; v].
    pub(super) fn times(&self, v: &SVec) -> SVec {
        let (a, b, c) = (&self.a, &self.b, &self.c);
        let mut out = SVec::zeros();
        for x in 0..3 {
            out[x] = a[x][0] * v[0]
                + a[x][1] * v[1]
                + a[x][2] * v[2]
                + b[x][0] * v[3]
                + b[x][1] * v[4]
                + b[x][2] * v[5];
            out[3 + x] = b[0][x] * v[0]
                + b[1][x] * v[1]
                + b[2][x] * v[2]
                + c[x][0] * v[3]
                + c[x][1] * v[4]
                + c[x][2] * v[5];
        }
        out
    }
}
