//! The condensed PR-MPC QP of one axis (paper eqs. 15-21): what is constant.
//!
//! Decision vector per axis z = (u₀ … u_{N−1}, p₂): N COP increments and the next footstep
//! (M = 1 step of lookahead). With S̄ = Ā s₀ + B̄ Ū, write the COM rows as C = P_c s₀ + U_c Ū,
//! the COM-velocity rows as Ċ = P_v s₀ + U_v Ū and the COP rows as Z = P_z s₀ + U_z Ū. The goal
//! is C_goal = ½(p₁ + p₂)·1 (eq. 16), so with E = [−U_c, ½·1] the position residual is
//! C_goal − C = E z + (½p₁·1 − P_c s₀). Eq. 15 per axis is then ½zᵀHz + fᵀz + const with
//!
//! ```text
//! H = w₁ EᵀE + w₂ VᵀV + w₃ diag(1,…,1,0) + w₄ e_p e_pᵀ,     V = [U_v, 0]
//! f = (−w₁ EᵀP_c + w₂ VᵀP_v) s₀ + (½w₁ Eᵀ1) p₁ − (w₄ e_p) p_ref
//! ```
//!
//! H does not depend on the state, the feet or the phase schedule, so it and its inverse Cholesky
//! factor are generated; per tick only f (three generated maps) and the bounds change.

use crate::config::Config;
use crate::linalg::Mat;
use crate::model::{self, AxisModel, NS};

/// Row offsets of each state inside one block of Ā / B̄.
pub const ROW_COM: usize = 0;
/// COM velocity row.
pub const ROW_VEL: usize = 1;
/// COP row.
pub const ROW_COP: usize = 2;

/// Footsteps of lookahead (M of the paper).
pub const STEPS_AHEAD: usize = 1;

/// Everything constant about the per-axis QP.
#[derive(Debug, Clone)]
pub struct Condensed {
    /// The per-axis discrete model.
    pub model: AxisModel,
    /// Ā (4N×4).
    pub abar: Mat,
    /// B̄ (4N×N).
    pub bbar: Mat,
    /// H ((N+M)×(N+M)), symmetric positive definite.
    pub hessian: Mat,
    /// J₀ = L⁻ᵀ with H = L Lᵀ: upper triangular, J₀ J₀ᵀ = H⁻¹ (the Goldfarb-Idnani start).
    pub inv_chol: Mat,
    /// ∂f/∂s₀ ((N+M)×4).
    pub grad_state: Mat,
    /// ∂f/∂p₁ ((N+M)×1).
    pub grad_stance: Mat,
    /// ∂f/∂p_ref ((N+M)×1).
    pub grad_ref: Mat,
    /// P_z: COP rows of Ā (N×4).
    pub cop_state: Mat,
    /// U_z: COP rows of B̄ (N×N).
    pub cop_input: Mat,
}

/// Picks the rows `ROW + 4k` of a prediction matrix.
fn rows_of(m: &Mat, row: usize, n: usize) -> Mat {
    let mut out = Mat::zeros(n, m.cols());
    for k in 0..n {
        for j in 0..m.cols() {
            out[(k, j)] = m[(NS * k + row, j)];
        }
    }
    out
}

/// Builds the constant QP data from a validated configuration.
pub fn condense(cfg: &Config) -> Condensed {
    let n = cfg.mpc.horizon_steps;
    let nv = n + STEPS_AHEAD;
    let w = &cfg.mpc.weights;
    let axis = model::axis_model(cfg);
    let (abar, bbar) = model::prediction(&axis, n);
    let (pc, uc) = (rows_of(&abar, ROW_COM, n), rows_of(&bbar, ROW_COM, n));
    let (pv, uv) = (rows_of(&abar, ROW_VEL, n), rows_of(&bbar, ROW_VEL, n));
    let (pz, uz) = (rows_of(&abar, ROW_COP, n), rows_of(&bbar, ROW_COP, n));

    let mut e = Mat::zeros(n, nv);
    e.set_block(0, 0, &uc.scale(-1.0));
    let mut v = Mat::zeros(n, nv);
    v.set_block(0, 0, &uv);
    let mut u_sel = Mat::zeros(nv, nv);
    for i in 0..n {
        u_sel[(i, i)] = 1.0;
    }
    let mut ep = Mat::zeros(nv, 1);
    ep[(n, 0)] = 1.0;
    for k in 0..n {
        e[(k, n)] = 0.5;
    }
    let et = e.t();
    let vt = v.t();
    let hessian = et
        .mul(&e)
        .scale(w.w1)
        .add_scaled(w.w2, &vt.mul(&v))
        .add_scaled(w.w3, &u_sel)
        .add_scaled(w.w4, &ep.mul(&ep.t()));
    // Exact symmetry (the products above are symmetric up to rounding).
    let mut h = hessian.clone();
    for i in 0..nv {
        for j in 0..i {
            let s = 0.5 * (hessian[(i, j)] + hessian[(j, i)]);
            h[(i, j)] = s;
            h[(j, i)] = s;
        }
    }
    let l = h.cholesky().unwrap_or_else(|| Mat::zeros(nv, nv));
    let inv_chol = l.lower_inverse().t();

    let grad_state = et.mul(&pc).scale(-w.w1).add_scaled(w.w2, &vt.mul(&pv));
    let ones = Mat::from_rows(&vec![&[1.0][..]; n]);
    let grad_stance = et.mul(&ones).scale(0.5 * w.w1);
    let grad_ref = ep.scale(-w.w4);

    Condensed {
        model: axis,
        abar,
        bbar,
        hessian: h,
        inv_chol,
        grad_state,
        grad_stance,
        grad_ref,
        cop_state: pz,
        cop_input: uz,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hessian_is_spd_and_factor_inverts_it() {
        let cfg = Config::checked_in().unwrap();
        let c = condense(&cfg);
        let h = &c.hessian;
        assert!(h.cholesky().is_some());
        // J Jᵀ H = I
        let jjt = c.inv_chol.mul(&c.inv_chol.t());
        let err = jjt
            .mul(h)
            .add_scaled(-1.0, &Mat::identity(h.rows()))
            .max_abs();
        assert!(err < 1e-6, "J Jᵀ H − I = {err}");
        // J upper triangular
        for i in 0..h.rows() {
            for j in 0..i {
                assert_eq!(c.inv_chol[(i, j)], 0.0);
            }
        }
    }

    #[test]
    fn gradient_maps_reproduce_the_objective_gradient() {
        // Finite-difference check: the cost (15) evaluated directly from the rollout has gradient
        // H z + f at any z.
        let cfg = Config::checked_in().unwrap();
        let c = condense(&cfg);
        let n = cfg.mpc.horizon_steps;
        let w = &cfg.mpc.weights;
        let s0 = [0.03, 0.4, -0.02, 20.0];
        let (p1, pref) = (0.05, 0.25);
        let cost = |z: &[f64]| -> f64 {
            let u = &z[..n];
            let p2 = z[n];
            let mut s = s0;
            let mut j = 0.5 * w.w4 * (pref - p2).powi(2);
            for uk in u {
                let mut nx = [0.0; 4];
                for i in 0..4 {
                    nx[i] = (0..4).map(|k| c.model.a[(i, k)] * s[k]).sum::<f64>()
                        + c.model.b[(i, 0)] * uk;
                }
                s = nx;
                let goal = 0.5 * (p1 + p2);
                j += 0.5 * w.w1 * (goal - s[0]).powi(2)
                    + 0.5 * w.w2 * s[1].powi(2)
                    + 0.5 * w.w3 * uk * uk;
            }
            j
        };
        let z: Vec<f64> = (0..=n).map(|i| 0.01 * (i as f64).sin()).collect();
        let f: Vec<f64> = (0..=n)
            .map(|i| {
                (0..4).map(|k| c.grad_state[(i, k)] * s0[k]).sum::<f64>()
                    + c.grad_stance[(i, 0)] * p1
                    + c.grad_ref[(i, 0)] * pref
            })
            .collect();
        let hz = c.hessian.mul_vec(&z);
        for i in 0..=n {
            let hstep = 1e-6;
            let mut zp = z.clone();
            zp[i] += hstep;
            let mut zm = z.clone();
            zm[i] -= hstep;
            let fd = (cost(&zp) - cost(&zm)) / (2.0 * hstep);
            let an = hz[i] + f[i];
            assert!(
                (fd - an).abs() < 1e-6 * (1.0 + an.abs()),
                "i={i}: fd {fd} vs {an}"
            );
        }
    }
}
