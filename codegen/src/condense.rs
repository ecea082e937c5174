//! The condensed PR-MPC QP of one axis (paper eqs. 15-21): what is constant.
//!
//! Decision vector per axis z = (u₀ … u_{N−1}, p₂ … p_{M+1}): N COP increments and the next M
//! footsteps (M = 1 or 2 steps of lookahead, [`LOOKAHEADS`]). With S̄ = Ā s₀ + B̄ Ū, write the
//! COM rows as C = P_c s₀ + U_c Ū, the COM-velocity rows as Ċ = P_v s₀ + U_v Ū and the COP rows
//! as Z = P_z s₀ + U_z Ū. The goal is the midpoint of the final two feet (eq. 16):
//! C_goal = ½(p_M + p_{M+1})·1 with p₁ the stance foot, a constant. With E = [−U_c, e] (e the
//! goal's ½·1 columns on the footsteps that enter it) the position residual is
//! C_goal − C = E z + (g₁ p₁·1 − P_c s₀), g₁ = ½ for M = 1 and 0 for M = 2. Eq. 15 per axis is
//! then ½zᵀHz + fᵀz + const with
//!
//! ```text
//! H = w₁ EᵀE + w₂ VᵀV + w₃ diag(1,…,1,0…0) + w₄ Σ_j e_j e_jᵀ,     V = [U_v, 0]
//! f = (−w₁ EᵀP_c + w₂ VᵀP_v) s₀ + (g₁w₁ Eᵀ1) p₁ − Σ_j (w₄ e_j) p_ref,j
//! ```
//!
//! H does not depend on the state, the feet or the phase schedule, so it and its inverse Cholesky
//! factor are generated; per tick only f (generated maps, one reference column per footstep)
//! and the bounds change.

use crate::config::{Config, Weights};
use crate::linalg::Mat;
use crate::model::{self, AxisModel, NS};

/// Row offsets of each state inside one block of Ā / B̄.
pub const ROW_COM: usize = 0;
/// COM velocity row.
pub const ROW_VEL: usize = 1;
/// COP row.
pub const ROW_COP: usize = 2;

/// The footstep lookaheads M the firmware is built with (paper Sec. III; a table set for each).
pub const LOOKAHEADS: [usize; 2] = [1, 2];

/// Everything constant about the per-axis QP.
#[derive(Debug, Clone)]
pub struct Condensed {
    /// Footsteps of lookahead M.
    pub steps: usize,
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
    /// ∂f/∂p_ref,j ((N+M)×M): column j for footstep j's reference.
    pub grad_ref: Mat,
    /// P_z: COP rows of Ā (N×4).
    pub cop_state: Mat,
    /// U_z: COP rows of B̄ (N×N).
    pub cop_input: Mat,
    /// The capture-point form of the same QP (see [`capture_form`]).
    pub capture: CaptureForm,
}

/// The QP in the well-conditioned *capture-point variables* y = (ξ̃_N, w₂, …, w_N, p₂ …).
///
/// With w_k = c_p,k − c_p,0 the COP displacement (w = cumsum u, so u = D w), the terminal capture
/// point's input-driven part is ξ̃_N = κᵀw, κ = (U_c + U_v/ω)_N D (last row of the capture-point rows
/// of B̄). The entries of κ grow like e^{ω(N−j)T} (κ₁ ≈ −5.4e3 for the default config): the LIPM's
/// unstable mode, and the reason cond(H) ≈ 1e8 in the paper's variables. Taking ξ̃_N itself as a
/// variable and eliminating w₁ = (ξ̃_N − Σ_{j≥2} κ_j w_j)/κ₁ (division by the largest pivot)
/// isolates that mode in one coordinate: z = P y with P invertible, H_y = PᵀHP has cond ≈ 26
/// (checked by a test), f_y = Pᵀf, and the COP constraints stay sparse: w_k = y_k for k ≥ 2 (bounds)
/// and w₁ = tᵀy (one dense row, with a ~1e-4 coefficient on ξ̃_N).
#[derive(Debug, Clone)]
pub struct CaptureForm {
    /// P: z = P y.
    pub var_map: Mat,
    /// tᵀ: w₁ = tᵀy (1×(N+M)).
    pub first_cop_row: Mat,
    /// H_y = PᵀHP.
    pub hessian: Mat,
    /// Inverse Cholesky factor of H_y (upper triangular).
    pub inv_chol: Mat,
    /// Pᵀ G_s.
    pub grad_state: Mat,
    /// Pᵀ g_p.
    pub grad_stance: Mat,
    /// Pᵀ G_r.
    pub grad_ref: Mat,
    /// −H_y⁻¹ f_y as maps of (s₀, p₁, p_ref,j).
    pub unconstrained: [Mat; 3],
}

/// −H⁻¹G for each gradient map G, with H⁻¹ = J₀J₀ᵀ.
fn unconstrained_maps(inv_chol: &Mat, maps: [&Mat; 3]) -> [Mat; 3] {
    let hinv = inv_chol.mul(&inv_chol.t());
    maps.map(|g| hinv.mul(g).scale(-1.0))
}

fn symmetric(m: &Mat) -> Mat {
    let mut h = m.clone();
    for i in 0..m.rows() {
        for j in 0..i {
            let s = 0.5 * (m[(i, j)] + m[(j, i)]);
            h[(i, j)] = s;
            h[(j, i)] = s;
        }
    }
    h
}

/// Builds the capture-point form from the paper-form data (see [`CaptureForm`]).
pub fn capture_form(
    cfg: &Config,
    steps: usize,
    bbar: &Mat,
    h: &Mat,
    g_s: &Mat,
    g_p: &Mat,
    g_r: &Mat,
) -> CaptureForm {
    let n = cfg.mpc.horizon_steps;
    let nv = n + steps;
    let omega = cfg.omega_sq().sqrt();
    // Capture-point row of B̄ at sample N, times D (u = D w).
    let last = NS * (n - 1);
    let mut kappa = vec![0.0; n];
    for j in 0..n {
        let xi_u = |col: usize| bbar[(last + ROW_COM, col)] + bbar[(last + ROW_VEL, col)] / omega;
        // (U D)_j = U_j − U_{j+1}
        kappa[j] = xi_u(j) - if j + 1 < n { xi_u(j + 1) } else { 0.0 };
    }
    // w = T y, T row 0 = (1/κ₁, −κ₂/κ₁, …, −κ_N/κ₁, 0), rows k ≥ 1 = e_k.
    let mut t = Mat::zeros(n, nv);
    t[(0, 0)] = 1.0 / kappa[0];
    for j in 1..n {
        t[(0, j)] = -kappa[j] / kappa[0];
        t[(j, j)] = 1.0;
    }
    // P = [[D T], [0 I]]: the footsteps are unchanged.
    let mut p = Mat::zeros(nv, nv);
    for k in 0..n {
        for c in 0..nv {
            p[(k, c)] = t[(k, c)] - if k > 0 { t[(k - 1, c)] } else { 0.0 };
        }
    }
    for j in n..nv {
        p[(j, j)] = 1.0;
    }
    let pt = p.t();
    let hy = symmetric(&pt.mul(h).mul(&p));
    let l = hy.cholesky().unwrap_or_else(|| Mat::zeros(nv, nv));
    let inv_chol = l.lower_inverse().unwrap_or_else(|| Mat::zeros(nv, nv)).t();
    let (grad_state, grad_stance, grad_ref) = (pt.mul(g_s), pt.mul(g_p), pt.mul(g_r));
    CaptureForm {
        first_cop_row: t.block(0, 0, 1, nv),
        unconstrained: unconstrained_maps(&inv_chol, [&grad_state, &grad_stance, &grad_ref]),
        inv_chol,
        hessian: hy,
        grad_state,
        grad_stance,
        grad_ref,
        var_map: p,
    }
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

/// Eq. 15's footstep weight of footstep `j`: w₄ for the first, `w4_second` for the second
/// footstep of a two-step plan (taken by the foot that is the stance foot of the first step).
pub fn footstep_weight(w: &Weights, j: usize) -> f64 {
    if j == 0 { w.w4 } else { w.w4_second }
}

/// Builds the constant QP data with `steps` footsteps of lookahead (1 or 2) from a validated
/// configuration.
pub fn condense(cfg: &Config, steps: usize) -> Condensed {
    let n = cfg.mpc.horizon_steps;
    let nv = n + steps;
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
    // e_j selects footstep j; the goal is the midpoint of the last two feet of p₁, p₂ … p_{M+1}.
    let mut ep = Mat::zeros(nv, steps);
    // The same selection scaled by each footstep's weight: w₄ for the first, w₄' after it.
    let mut ep_w = Mat::zeros(nv, steps);
    for j in 0..steps {
        ep[(n + j, j)] = 1.0;
        ep_w[(n + j, j)] = footstep_weight(w, j);
    }
    let goal_cols = if steps == 1 { n..n + 1 } else { nv - 2..nv };
    for k in 0..n {
        for c in goal_cols.clone() {
            e[(k, c)] = 0.5;
        }
    }
    let stance_in_goal = if steps == 1 { 0.5 } else { 0.0 };
    let et = e.t();
    let vt = v.t();
    let hessian = et
        .mul(&e)
        .scale(w.w1)
        .add_scaled(w.w2, &vt.mul(&v))
        .add_scaled(w.w3, &u_sel)
        .add_scaled(1.0, &ep_w.mul(&ep.t()));
    // Exact symmetry (the products above are symmetric up to rounding).
    let h = symmetric(&hessian);
    let l = h.cholesky().unwrap_or_else(|| Mat::zeros(nv, nv));
    let inv_chol = l.lower_inverse().unwrap_or_else(|| Mat::zeros(nv, nv)).t();

    let grad_state = et.mul(&pc).scale(-w.w1).add_scaled(w.w2, &vt.mul(&pv));
    let ones = Mat::from_rows(&vec![&[1.0][..]; n]);
    let grad_stance = et.mul(&ones).scale(stance_in_goal * w.w1);
    let grad_ref = ep_w.scale(-1.0);
    let capture = capture_form(cfg, steps, &bbar, &h, &grad_state, &grad_stance, &grad_ref);

    Condensed {
        steps,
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
        capture,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// cond₂ of a symmetric positive definite matrix: its largest eigenvalue over its smallest.
    fn spd_condition(m: &Mat) -> f64 {
        let eig = m.symmetric_eigenvalues();
        eig[eig.len() - 1] / eig[0]
    }

    #[test]
    fn capture_point_variables_condition_the_hessian() {
        for disc in ["zoh", "euler"] {
            let text = include_str!("../robot/controller.toml").replace(
                "discretisation = \"zoh\"",
                &format!("discretisation = \"{disc}\""),
            );
            let cfg = Config::from_toml(&text).unwrap();
            for m in LOOKAHEADS {
                let c = condense(&cfg, m);
                let paper = spd_condition(&c.hessian);
                let capture = spd_condition(&c.capture.hessian);
                println!("{disc}, M = {m}: cond(H) = {paper:.3e}, cond(H_y) = {capture:.3e}");
                assert!(
                    paper > 1e6,
                    "{disc}: the paper form is ill-conditioned: {paper:e}"
                );
                assert!(
                    capture < 100.0,
                    "{disc}, M = {m}: capture form cond {capture:e}"
                );
                // H_y = PᵀHP exactly describes the same objective: P invertible and consistent.
                let back = c
                    .capture
                    .var_map
                    .t()
                    .mul(&c.hessian)
                    .mul(&c.capture.var_map);
                assert!(
                    back.add_scaled(-1.0, &c.capture.hessian).max_abs()
                        <= 1e-9 * c.capture.hessian.max_abs()
                );
            }
        }
    }

    #[test]
    fn capture_variable_is_the_terminal_capture_point() {
        // For y with ξ̃_N = 0.3 and arbitrary w₂.., the COP increments z = P y drive the input part
        // of the terminal capture point (c + ċ/ω at sample N) to exactly 0.3.
        let cfg = Config::checked_in().unwrap();
        let c = condense(&cfg, 1);
        let n = cfg.mpc.horizon_steps;
        let omega = cfg.omega_sq().sqrt();
        let mut y = vec![0.0; n + 1];
        y[0] = 0.3;
        for (k, v) in y.iter_mut().enumerate().skip(1) {
            *v = 0.01 * (k as f64).cos();
        }
        let z = c.capture.var_map.mul_vec(&y);
        let u = &z[..n];
        let resp = c.bbar.mul_vec(u);
        let xi = resp[4 * (n - 1)] + resp[4 * (n - 1) + 1] / omega;
        assert!((xi - 0.3).abs() < 1e-12, "{xi}");
        // And the COP displacements are y₂.. (w_k = Σ_{j<k} u_j).
        let mut w = 0.0;
        for k in 0..n {
            w += u[k];
            if k > 0 {
                assert!((w - y[k]).abs() < 1e-12);
            } else {
                let t = c.capture.first_cop_row.row(0);
                let tw: f64 = t.iter().zip(&y).map(|(a, b)| a * b).sum();
                assert!((w - tw).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn hessian_is_spd_and_factor_inverts_it() {
        let cfg = Config::checked_in().unwrap();
        for m in LOOKAHEADS {
            let c = condense(&cfg, m);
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
    }

    #[test]
    fn gradient_maps_reproduce_the_objective_gradient() {
        // Finite-difference check: the cost (15) evaluated directly from the rollout, with the goal
        // at the midpoint of the final two feet (p₁, p₂ for M = 1; p₂, p₃ for M = 2) and the
        // footstep terms weighted w₄ (first) and w₄' (second), has gradient H z + f at any z.
        let cfg = Config::checked_in().unwrap();
        for m in LOOKAHEADS {
            let c = condense(&cfg, m);
            let n = cfg.mpc.horizon_steps;
            let nv = n + m;
            let w = &cfg.mpc.weights;
            let s0 = [0.03, 0.4, -0.02, 20.0];
            let p1 = 0.05;
            let pref = [0.25, 0.4];
            let cost = |z: &[f64]| -> f64 {
                let u = &z[..n];
                let feet: Vec<f64> = core::iter::once(p1).chain(z[n..].iter().copied()).collect();
                let goal = 0.5 * (feet[m - 1] + feet[m]);
                let mut s = s0;
                let mut j: f64 = (0..m)
                    .map(|i| 0.5 * [w.w4, w.w4_second][i] * (pref[i] - z[n + i]).powi(2))
                    .sum();
                for uk in u {
                    let mut nx = [0.0; 4];
                    for i in 0..4 {
                        nx[i] = (0..4).map(|k| c.model.a[(i, k)] * s[k]).sum::<f64>()
                            + c.model.b[(i, 0)] * uk;
                    }
                    s = nx;
                    j += 0.5 * w.w1 * (goal - s[0]).powi(2)
                        + 0.5 * w.w2 * s[1].powi(2)
                        + 0.5 * w.w3 * uk * uk;
                }
                j
            };
            let z: Vec<f64> = (0..nv).map(|i| 0.01 * (i as f64).sin()).collect();
            let f: Vec<f64> = (0..nv)
                .map(|i| {
                    (0..4).map(|k| c.grad_state[(i, k)] * s0[k]).sum::<f64>()
                        + c.grad_stance[(i, 0)] * p1
                        + (0..m).map(|j| c.grad_ref[(i, j)] * pref[j]).sum::<f64>()
                })
                .collect();
            let hz = c.hessian.mul_vec(&z);
            for i in 0..nv {
                let hstep = 1e-6;
                let mut zp = z.clone();
                zp[i] += hstep;
                let mut zm = z.clone();
                zm[i] -= hstep;
                let fd = (cost(&zp) - cost(&zm)) / (2.0 * hstep);
                let an = hz[i] + f[i];
                assert!(
                    (fd - an).abs() < 1e-6 * (1.0 + an.abs()),
                    "M = {m}, i = {i}: fd {fd} vs {an}"
                );
            }
        }
    }
}
