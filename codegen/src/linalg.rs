//! Dense row-major f64 matrices for the generator: the storage and the products, with the
//! factorisations taken from nalgebra (Cholesky, triangular solves, the matrix exponential and
//! its LU, symmetric eigenvalues). Offline code, so clarity over speed.
//!
//! The products stay plain loops in a fixed order: nalgebra hands dynamic matrices larger than
//! 5 × 5 to `matrixmultiply`, whose kernel (FMA or not) is chosen from the CPU at run time, and
//! the generated tables must come out bit for bit the same on every machine (their freshness
//! test regenerates them). nalgebra's Cholesky, triangular solves and the exponential of the
//! 5 × 5 augmented matrix run on its own column loops, which do not dispatch on the CPU.

use nalgebra::{Cholesky, DMatrix, SymmetricEigen};
use std::ops::{Index, IndexMut};

/// A dense row-major matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Mat {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

impl Mat {
    /// All zeros.
    pub fn zeros(rows: usize, cols: usize) -> Mat {
        Mat {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    /// The identity.
    pub fn identity(n: usize) -> Mat {
        let mut m = Mat::zeros(n, n);
        for i in 0..n {
            m[(i, i)] = 1.0;
        }
        m
    }

    /// From nested rows (all the same length).
    pub fn from_rows(rows: &[&[f64]]) -> Mat {
        let cols = rows.first().map_or(0, |r| r.len());
        let mut m = Mat::zeros(rows.len(), cols);
        for (i, r) in rows.iter().enumerate() {
            assert_eq!(r.len(), cols, "ragged rows");
            for (j, v) in r.iter().enumerate() {
                m[(i, j)] = *v;
            }
        }
        m
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// Row `i` as a slice.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    /// The transpose.
    pub fn t(&self) -> Mat {
        let mut m = Mat::zeros(self.cols, self.rows);
        for i in 0..self.rows {
            for j in 0..self.cols {
                m[(j, i)] = self[(i, j)];
            }
        }
        m
    }

    /// Matrix product.
    pub fn mul(&self, o: &Mat) -> Mat {
        assert_eq!(self.cols, o.rows, "shape mismatch in product");
        let mut m = Mat::zeros(self.rows, o.cols);
        for i in 0..self.rows {
            for k in 0..self.cols {
                let a = self[(i, k)];
                if a != 0.0 {
                    for j in 0..o.cols {
                        m[(i, j)] += a * o[(k, j)];
                    }
                }
            }
        }
        m
    }

    /// Matrix-vector product.
    pub fn mul_vec(&self, v: &[f64]) -> Vec<f64> {
        assert_eq!(self.cols, v.len(), "shape mismatch in product");
        (0..self.rows)
            .map(|i| self.row(i).iter().zip(v).map(|(a, b)| a * b).sum())
            .collect()
    }

    /// `self + s * o`.
    pub fn add_scaled(&self, s: f64, o: &Mat) -> Mat {
        assert_eq!(
            (self.rows, self.cols),
            (o.rows, o.cols),
            "shape mismatch in sum"
        );
        let mut m = self.clone();
        for (a, b) in m.data.iter_mut().zip(&o.data) {
            *a += s * b;
        }
        m
    }

    /// `s * self`.
    pub fn scale(&self, s: f64) -> Mat {
        let mut m = self.clone();
        m.data.iter_mut().for_each(|a| *a *= s);
        m
    }

    /// Rows `r0..r0+nr`, columns `c0..c0+nc`.
    pub fn block(&self, r0: usize, c0: usize, nr: usize, nc: usize) -> Mat {
        let mut m = Mat::zeros(nr, nc);
        for i in 0..nr {
            for j in 0..nc {
                m[(i, j)] = self[(r0 + i, c0 + j)];
            }
        }
        m
    }

    /// Writes `b` with its top-left corner at (r0, c0).
    pub fn set_block(&mut self, r0: usize, c0: usize, b: &Mat) {
        for i in 0..b.rows {
            for j in 0..b.cols {
                self[(r0 + i, c0 + j)] = b[(i, j)];
            }
        }
    }

    /// Max-abs norm.
    pub fn max_abs(&self) -> f64 {
        self.data.iter().fold(0.0, |m, v| m.max(v.abs()))
    }

    /// Infinity-norm (max absolute row sum).
    pub fn norm_inf(&self) -> f64 {
        (0..self.rows)
            .map(|i| self.row(i).iter().map(|v| v.abs()).sum::<f64>())
            .fold(0.0, f64::max)
    }

    /// This matrix as nalgebra's.
    pub fn to_nalgebra(&self) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.rows, self.cols, &self.data)
    }

    /// nalgebra's matrix as a `Mat`.
    pub fn from_nalgebra(m: &DMatrix<f64>) -> Mat {
        let mut out = Mat::zeros(m.nrows(), m.ncols());
        for i in 0..m.nrows() {
            for j in 0..m.ncols() {
                out[(i, j)] = m[(i, j)];
            }
        }
        out
    }

    /// Lower Cholesky factor L with `self = L Lᵀ` (nalgebra's, from the lower triangle), or
    /// `None` if not positive definite (or not finite).
    pub fn cholesky(&self) -> Option<Mat> {
        assert_eq!(self.rows, self.cols, "Cholesky of a non-square matrix");
        if !self.data.iter().all(|v| v.is_finite()) {
            return None;
        }
        Cholesky::new(self.to_nalgebra()).map(|c| Mat::from_nalgebra(&c.l()))
    }

    /// Inverse of a lower-triangular matrix (nalgebra's forward substitution on the identity);
    /// `None` if a diagonal entry is zero.
    pub fn lower_inverse(&self) -> Option<Mat> {
        let n = self.rows;
        self.to_nalgebra()
            .solve_lower_triangular(&DMatrix::identity(n, n))
            .map(|m| Mat::from_nalgebra(&m))
    }

    /// Matrix exponential (nalgebra's scaling and squaring with a Padé approximant).
    pub fn expm(&self) -> Mat {
        Mat::from_nalgebra(&self.to_nalgebra().exp())
    }

    /// Eigenvalues of a symmetric matrix (nalgebra's symmetric eigen-decomposition), ascending.
    pub fn symmetric_eigenvalues(&self) -> Vec<f64> {
        let mut e: Vec<f64> = SymmetricEigen::new(self.to_nalgebra())
            .eigenvalues
            .iter()
            .copied()
            .collect();
        e.sort_by(f64::total_cmp);
        e
    }
}

impl Index<(usize, usize)> for Mat {
    type Output = f64;
    fn index(&self, (i, j): (usize, usize)) -> &f64 {
        assert!(i < self.rows && j < self.cols, "index out of range");
        &self.data[i * self.cols + j]
    }
}

impl IndexMut<(usize, usize)> for Mat {
    fn index_mut(&mut self, (i, j): (usize, usize)) -> &mut f64 {
        assert!(i < self.rows && j < self.cols, "index out of range");
        &mut self.data[i * self.cols + j]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_and_inverse_reconstruct() {
        let h = Mat::from_rows(&[&[4.0, 2.0, 0.4], &[2.0, 5.0, 1.0], &[0.4, 1.0, 3.0]]);
        let l = h.cholesky().unwrap();
        assert!(l.mul(&l.t()).add_scaled(-1.0, &h).max_abs() < 1e-14);
        let li = l.lower_inverse().unwrap();
        assert!(li.mul(&l).add_scaled(-1.0, &Mat::identity(3)).max_abs() < 1e-14);
        assert!(
            Mat::from_rows(&[&[1.0, 2.0], &[2.0, 1.0]])
                .cholesky()
                .is_none()
        );
    }

    #[test]
    fn expm_of_rotation_generator_is_rotation() {
        let th = 1.3_f64;
        let a = Mat::from_rows(&[&[0.0, -th], &[th, 0.0]]);
        let e = a.expm();
        let want = Mat::from_rows(&[&[th.cos(), -th.sin()], &[th.sin(), th.cos()]]);
        assert!(e.add_scaled(-1.0, &want).max_abs() < 1e-14);
    }
}
