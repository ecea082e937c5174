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

/// One axis of the LIPM with external force (eqs. 5-8) and the timestep it is discretised at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lipm {
    /// ω² = g/z₀ (1/s²).
    pub omega_sq: f64,
    /// Mass (kg).
    pub mass_kg: f64,
    /// Timestep T (s).
    pub timestep_s: f64,
    /// Decay rate of the external force (1/s): ḟ = −rate·f, so a push the estimator sees is
    /// planned as an impulse that fades, not as a force that lasts the horizon; 0 = constant.
    pub force_decay_rate: f64,
}

impl Lipm {
    /// The configuration's model.
    pub fn of(cfg: &Config) -> Lipm {
        Lipm {
            omega_sq: cfg.omega_sq(),
            mass_kg: cfg.robot.mass_kg,
            timestep_s: cfg.mpc.timestep_s,
            force_decay_rate: cfg.force_decay_rate(),
        }
    }

    /// Continuous-time dynamics (eqs. 5 and 7): ṡ = A_c s + B_c r with r = ċ_p the COP rate.
    pub fn continuous(&self) -> (Mat, Mat) {
        let (w2, m) = (self.omega_sq, self.mass_kg);
        let ac = Mat::from_rows(&[
            &[0.0, 1.0, 0.0, 0.0],
            &[w2, 0.0, -w2, 1.0 / m],
            &[0.0, 0.0, 0.0, 0.0],
            &[0.0, 0.0, 0.0, -self.force_decay_rate],
        ]);
        let bc = Mat::from_rows(&[&[0.0], &[0.0], &[1.0], &[0.0]]);
        (ac, bc)
    }

    /// The paper's forward-Euler model, eqs. 10-11, with the force's exact per-step decay in
    /// place of eq. 10's 1 (the same for a constant force).
    pub fn euler(&self) -> AxisModel {
        let (w2, m, t) = (self.omega_sq, self.mass_kg, self.timestep_s);
        let a = Mat::from_rows(&[
            &[1.0, t, 0.0, 0.0],
            &[w2 * t, 1.0, -w2 * t, t / m],
            &[0.0, 0.0, 1.0, 0.0],
            &[0.0, 0.0, 0.0, (-self.force_decay_rate * t).exp()],
        ]);
        let b = Mat::from_rows(&[&[0.0], &[0.0], &[1.0], &[0.0]]);
        AxisModel { a, b }
    }

    /// Exact discretisation of eqs. 5 and 7 with the COP rate r = u/T held over the step, by the
    /// matrix exponential of the augmented matrix [[A_c, B_c/T], [0, 0]] (Van Loan).
    pub fn zoh(&self) -> AxisModel {
        let t = self.timestep_s;
        let (ac, bc) = self.continuous();
        let mut aug = Mat::zeros(NS + 1, NS + 1);
        aug.set_block(0, 0, &ac);
        aug.set_block(0, NS, &bc.scale(1.0 / t));
        let e = aug.scale(t).expm();
        AxisModel {
            a: e.block(0, 0, NS, NS),
            b: e.block(0, NS, NS, 1),
        }
    }
}

/// The model the configuration selects.
pub fn axis_model(cfg: &Config) -> AxisModel {
    let lipm = Lipm::of(cfg);
    match cfg.mpc.discretisation {
        Discretisation::Euler => lipm.euler(),
        Discretisation::Zoh => lipm.zoh(),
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

    fn lipm(t: f64) -> Lipm {
        Lipm {
            omega_sq: 10.0,
            mass_kg: 95.0,
            timestep_s: t,
            force_decay_rate: 0.0,
        }
    }

    #[test]
    fn euler_matches_equation_10_entries() {
        let m = lipm(0.2).euler();
        assert_eq!(m.a[(1, 0)], 2.0);
        assert_eq!(m.a[(1, 2)], -2.0);
        assert_eq!(m.a[(1, 3)], 0.2 / 95.0);
        assert_eq!(m.a[(3, 3)], 1.0);
        assert_eq!(m.b[(2, 0)], 1.0);
    }

    #[test]
    fn zoh_tends_to_euler_for_small_steps() {
        // First-order agreement: the difference shrinks like T².
        let d = |t: f64| {
            lipm(t)
                .zoh()
                .a
                .add_scaled(-1.0, &lipm(t).euler().a)
                .max_abs()
        };
        let ratio = d(1e-3) / d(2e-3);
        assert!((ratio - 0.25).abs() < 0.01, "ratio {ratio}");
    }
}
