//! Ā/B̄ against an explicit rollout of eq. 9, and the ZOH model against the analytic LIPM.

use codegen::model::{self, AxisModel, Lipm};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const M: f64 = 95.0;
const W2: f64 = 9.80665 / 0.95;
const T: f64 = 0.2;
const N: usize = 15;

/// The LIPM of the checked-in robot at T, the external force decaying at `rate` (1/s).
fn lipm(rate: f64) -> Lipm {
    Lipm {
        omega_sq: W2,
        mass_kg: M,
        timestep_s: T,
        force_decay_rate: rate,
    }
}

fn random_state(rng: &mut ChaCha8Rng) -> Vec<f64> {
    // (x, ẋ, x_c, f_x, y, ẏ, y_c, f_y) in physically sized ranges.
    let mut s = Vec::new();
    for _ in 0..2 {
        s.push(rng.random_range(-0.2..0.2));
        s.push(rng.random_range(-1.0..1.0));
        s.push(rng.random_range(-0.1..0.1));
        s.push(rng.random_range(-60.0..60.0));
    }
    s
}

fn check_rollout(axis: &AxisModel) {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let (abar, bbar) = model::prediction(axis, N);
    let (a8, b8) = model::eight_state(axis);
    for _ in 0..200 {
        let x0 = random_state(&mut rng);
        let ux: Vec<f64> = (0..N).map(|_| rng.random_range(-0.05..0.05)).collect();
        let uy: Vec<f64> = (0..N).map(|_| rng.random_range(-0.05..0.05)).collect();
        // Explicit step-by-step rollout of eq. 9 with the 8-state A, B.
        let mut x = x0.clone();
        let mut traj = Vec::new();
        for k in 0..N {
            let ax = a8.mul_vec(&x);
            let bu = b8.mul_vec(&[ux[k], uy[k]]);
            x = ax.iter().zip(&bu).map(|(a, b)| a + b).collect();
            traj.push(x.clone());
        }
        // Eq. 12 per axis.
        for (axis_i, u) in [(0usize, &ux), (1, &uy)] {
            let s0 = &x0[4 * axis_i..4 * axis_i + 4];
            let pred_a = abar.mul_vec(s0);
            let pred_b = bbar.mul_vec(u);
            for k in 0..N {
                for i in 0..4 {
                    let want = traj[k][4 * axis_i + i];
                    let got = pred_a[4 * k + i] + pred_b[4 * k + i];
                    let scale = 1.0f64.max(want.abs());
                    assert!(
                        (got - want).abs() <= 1e-12 * scale,
                        "k={k} i={i}: {got} vs {want}"
                    );
                }
            }
        }
    }
}

#[test]
fn euler_prediction_matches_rollout_of_eq_9() {
    check_rollout(&lipm(0.0).euler());
}

#[test]
fn zoh_prediction_matches_rollout_of_eq_9() {
    check_rollout(&lipm(0.0).zoh());
}

/// Closed-form LIPM with the COP moving at constant rate r and a constant force f:
/// c̈ = ω²(c − c_p + b), b = f/(mω²), c_p(t) = c_p0 + r t. With α = c₀ − c_p0 + b, β = ċ₀ − r:
/// c(t) = c_p0 − b + r t + α cosh ωt + β sinh(ωt)/ω, ċ(t) = r + αω sinh ωt + β cosh ωt.
fn analytic(s0: [f64; 4], r: f64, t: f64) -> [f64; 4] {
    let w = W2.sqrt();
    let b = s0[3] / (M * W2);
    let alpha = s0[0] - s0[2] + b;
    let beta = s0[1] - r;
    let (ch, sh) = ((w * t).cosh(), (w * t).sinh());
    [
        s0[2] - b + r * t + alpha * ch + beta * sh / w,
        r + alpha * w * sh + beta * ch,
        s0[2] + r * t,
        s0[3],
    ]
}

#[test]
fn zoh_model_matches_analytic_lipm_solution() {
    let zoh = lipm(0.0).zoh();
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..500 {
        let s0 = [
            rng.random_range(-0.3..0.3),
            rng.random_range(-1.0..1.0),
            rng.random_range(-0.1..0.1),
            rng.random_range(-60.0..60.0),
        ];
        let u = rng.random_range(-0.1..0.1);
        let got = {
            let a = zoh.a.mul_vec(&s0);
            let mut v = [0.0; 4];
            for i in 0..4 {
                v[i] = a[i] + zoh.b[(i, 0)] * u;
            }
            v
        };
        let want = analytic(s0, u / T, T);
        for i in 0..4 {
            assert!(
                (got[i] - want[i]).abs() <= 1e-12 * 1f64.max(want[i].abs()),
                "{i}: {got:?} vs {want:?}"
            );
        }
    }
    // And over the whole horizon through Ā/B̄ with a piecewise-constant COP rate.
    let (abar, bbar) = model::prediction(&zoh, N);
    let s0 = [0.02, 0.5, 0.0, 30.0];
    let u: Vec<f64> = (0..N).map(|k| 0.01 * ((k as f64) * 0.7).cos()).collect();
    let pred: Vec<f64> = abar
        .mul_vec(&s0)
        .iter()
        .zip(bbar.mul_vec(&u))
        .map(|(a, b)| a + b)
        .collect();
    let mut s = s0;
    for k in 0..N {
        s = analytic(s, u[k] / T, T);
        for i in 0..4 {
            assert!(
                (pred[4 * k + i] - s[i]).abs() <= 1e-12 * 1f64.max(s[i].abs()),
                "k={k} i={i}"
            );
        }
    }
}

/// Closed-form LIPM with the COP moving at rate r and a force decaying as f₀e^{−λt}:
/// c̈ = ω²(c − c_p0 − r t) + f₀e^{−λt}/m. Particular part A e^{−λt} with A = f₀/(m(λ² − ω²));
/// c(t) = c_p0 + r t + α cosh ωt + β sinh(ωt)/ω + A e^{−λt}, α = c₀ − c_p0 − A, β = ċ₀ − r + λA.
fn analytic_decaying(s0: [f64; 4], r: f64, lambda: f64, t: f64) -> [f64; 4] {
    let w = W2.sqrt();
    let a = s0[3] / (M * (lambda * lambda - W2));
    let alpha = s0[0] - s0[2] - a;
    let beta = s0[1] - r + lambda * a;
    let (ch, sh, e) = ((w * t).cosh(), (w * t).sinh(), (-lambda * t).exp());
    [
        s0[2] + r * t + alpha * ch + beta * sh / w + a * e,
        r + alpha * w * sh + beta * ch - lambda * a * e,
        s0[2] + r * t,
        s0[3] * e,
    ]
}

#[test]
fn decaying_force_model_matches_analytic_lipm_solution() {
    // τ = 0.15 s (the configured decay) and a slower one; λ ≠ ω in both.
    for tau in [0.15, 0.6] {
        let lambda = 1.0 / tau;
        let m = lipm(lambda).zoh();
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for _ in 0..200 {
            let s0 = [
                rng.random_range(-0.3..0.3),
                rng.random_range(-1.0..1.0),
                rng.random_range(-0.1..0.1),
                rng.random_range(-200.0..200.0),
            ];
            let u = rng.random_range(-0.1..0.1);
            let a = m.a.mul_vec(&s0);
            let want = analytic_decaying(s0, u / T, lambda, T);
            for i in 0..4 {
                let got = a[i] + m.b[(i, 0)] * u;
                assert!(
                    (got - want[i]).abs() <= 1e-11 * 1f64.max(want[i].abs()),
                    "τ {tau} state {i}: {got} vs {}",
                    want[i]
                );
            }
        }
    }
    // Rate 0 is the constant-force model: the force is carried over unchanged.
    let z = lipm(0.0).zoh();
    assert_eq!(z.a.mul_vec(&[0.0, 0.0, 0.0, 50.0])[3], 50.0);
    assert_eq!(z.b[(3, 0)], 0.0);
}
