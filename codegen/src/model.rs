//! The discrete LIPM with external force (paper eqs. 5-11), per horizontal axis.
//!
//! Per axis the state is s = (c, ċ, c_p, f): COM position, COM velocity, COP, external force; the
//! input u is the COP increment over one timestep T (the paper's U = (u̇_x, u̇_y)). The two axes
//! are decoupled, so the paper's 8-state A of eq. 10 is `blockdiag(A_axis, A_axis)`.

use crate::config::{Config, Discretisation};
use crate::linalg::Mat;

/// States per axis.
pub const NS: usize = 4;

/// One axis of the discrete model: s⁺ = A s + B u.
#[derive(Debug, Clone)]
pub struct AxisModel {
    /// 4×4 state transition.
    pub a: Mat,
    /// 4×1 input column (u = COP increment per step).
    pub b: Mat,
}

/// Continuous-time per-axis dynamics (eqs. 5 and 7): ṡ = A_c s + B_c r with r = ċ_p the COP rate.
pub fn continuous(omega_sq: f64, mass_kg: f64) -> (Mat, Mat) {
    let ac = Mat::from_rows(&[
        &[0.0, 1.0, 0.0, 0.0],
        &[omega_sq, 0.0, -omega_sq, 1.0 / mass_kg],
        &[0.0, 0.0, 0.0, 0.0],
        &[0.0, 0.0, 0.0, 0.0],
    ]);
    let bc = Mat::from_rows(&[&[0.0], &[0.0], &[1.0], &[0.0]]);
    (ac, bc)
}

/// The paper's forward-Euler model, eqs. 10-11 (one axis).
pub fn euler(omega_sq: f64, mass_kg: f64, t: f64) -> AxisModel {
    let a = Mat::from_rows(&[
        &[1.0, t, 0.0, 0.0],
        &[omega_sq * t, 1.0, -omega_sq * t, t / mass_kg],
        &[0.0, 0.0, 1.0, 0.0],
        &[0.0, 0.0, 0.0, 1.0],
    ]);
    let b = Mat::from_rows(&[&[0.0], &[0.0], &[1.0], &[0.0]]);
    AxisModel { a, b }
}

/// Exact discretisation of eqs. 5 and 7 with the COP rate r = u/T held over the step, by the
/// matrix exponential of the augmented matrix [[A_c, B_c/T], [0, 0]] (Van Loan).
pub fn zoh(omega_sq: f64, mass_kg: f64, t: f64) -> AxisModel {
    zoh_decaying(omega_sq, mass_kg, t, 0.0)
}

/// [`zoh`] with the external force decaying at `rate` (1/s): ḟ = −rate·f, so a push the
/// estimator sees is planned as an impulse that fades, not as a force that lasts the horizon.
pub fn zoh_decaying(omega_sq: f64, mass_kg: f64, t: f64, rate: f64) -> AxisModel {
    let (mut ac, bc) = continuous(omega_sq, mass_kg);
    ac[(3, 3)] = -rate;
    let mut aug = Mat::zeros(NS + 1, NS + 1);
    aug.set_block(0, 0, &ac);
    aug.set_block(0, NS, &bc.scale(1.0 / t));
    let e = aug.scale(t).expm();
    AxisModel {
        a: e.block(0, 0, NS, NS),
        b: e.block(0, NS, NS, 1),
    }
}

/// The model the configuration selects.
pub fn axis_model(cfg: &Config) -> AxisModel {
    let (w2, m, t) = (cfg.omega_sq(), cfg.robot.mass_kg, cfg.mpc.timestep_s);
    let rate = cfg.force_decay_rate();
    match cfg.mpc.discretisation {
        Discretisation::Euler => {
            // The paper's eq. 10 with the force's exact per-step decay in place of its 1.
            let mut m = euler(w2, m, t);
            m.a[(3, 3)] = (-rate * t).exp();
            m
        }
        Discretisation::Zoh => zoh_decaying(w2, m, t, rate),
    }
}

/// The paper's full 8-state form (eq. 9-11): X = (x, ẋ, x_c, f_x, y, ẏ, y_c, f_y), U = (u_x, u_y).
pub fn eight_state(axis: &AxisModel) -> (Mat, Mat) {
    let mut a = Mat::zeros(2 * NS, 2 * NS);
    a.set_block(0, 0, &axis.a);
    a.set_block(NS, NS, &axis.a);
    let mut b = Mat::zeros(2 * NS, 2);
    b.set_block(0, 0, &axis.b);
    b.set_block(NS, 1, &axis.b);
    (a, b)
}

/// Prediction matrices of eq. 12 for one axis: S̄ = Ā s₀ + B̄ Ū with S̄ = (s₁ … s_N).
/// Ā is 4N×4 (block k = A^{k+1}), B̄ is 4N×N (block (k, j) = A^{k-j} B for j ≤ k).
pub fn prediction(axis: &AxisModel, n: usize) -> (Mat, Mat) {
    let mut abar = Mat::zeros(NS * n, NS);
    let mut bbar = Mat::zeros(NS * n, n);
    // powers[k] = A^k
    let mut powers = vec![Mat::identity(NS)];
    for k in 1..=n {
        let next = powers[k - 1].mul(&axis.a);
        powers.push(next);
    }
    for k in 0..n {
        abar.set_block(NS * k, 0, &powers[k + 1]);
        for j in 0..=k {
            bbar.set_block(NS * k, j, &powers[k - j].mul(&axis.b));
        }
    }
    (abar, bbar)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_matches_equation_10_entries() {
        let m = euler(10.0, 95.0, 0.2);
        assert_eq!(m.a[(1, 0)], 2.0);
        assert_eq!(m.a[(1, 2)], -2.0);
        assert_eq!(m.a[(1, 3)], 0.2 / 95.0);
        assert_eq!(m.b[(2, 0)], 1.0);
    }

    #[test]
    fn zoh_tends_to_euler_for_small_steps() {
        // First-order agreement: the difference shrinks like T².
        let d = |t: f64| {
            zoh(10.0, 95.0, t)
                .a
                .add_scaled(-1.0, &euler(10.0, 95.0, t).a)
                .max_abs()
        };
        let ratio = d(1e-3) / d(2e-3);
        assert!((ratio - 0.25).abs() < 0.01, "ratio {ratio}");
    }
}
