//! Shared helpers for the cross-crate verification tests: a clarabel reference solve, KKT
//! residuals, and generators of PR-MPC and random QP instances.

pub mod audit;
pub mod bench_set;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus};
use firmware::mpc::{AxisState, LipmState, PlanRequest, StepMode, StepRegion};
use hal::Side;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The outcome of a reference solve.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Primal solution.
    pub x: Vec<f64>,
    /// Multipliers (≥ 0) per row.
    pub z: Vec<f64>,
    /// ½xᵀHx + fᵀx.
    pub objective: f64,
}

/// Solves min ½xᵀHx + fᵀx s.t. Ax ≤ b with clarabel at tight tolerances, then polishes.
///
/// The PR-MPC QPs are badly scaled (H entries up to ~1e8, f up to ~1e6, because the LIPM's
/// unstable mode grows as cosh(ωt) over the 3 s horizon), so clarabel is given the equivalent
/// Jacobi-scaled problem x = D y, D = diag(H)^(-1/2), with the objective divided by max|D f|.
pub fn clarabel_solve(h: &[Vec<f64>], f: &[f64], a: &[Vec<f64>], b: &[f64]) -> Reference {
    let n = f.len();
    let d: Vec<f64> = (0..n).map(|i| 1.0 / h[i][i].sqrt()).collect();
    let fs: Vec<f64> = (0..n).map(|i| d[i] * f[i]).collect();
    let sigma = 1.0 / fs.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    let hs: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| sigma * d[i] * h[i][j] * d[j]).collect())
        .collect();
    let fs: Vec<f64> = fs.iter().map(|v| sigma * v).collect();
    let as_: Vec<Vec<f64>> = a
        .iter()
        .map(|r| r.iter().zip(&d).map(|(p, q)| p * q).collect())
        .collect();
    // Tight tolerance first; an instance where the interior point stalls there (insufficient
    // progress on a badly scaled saturated plan) is re-solved looser: the polish below restores
    // full accuracy on clarabel's own active set either way.
    let mut raw = clarabel_raw(&hs, &fs, &as_, b, 1e-11);
    for tol in [1e-9, 1e-7] {
        if matches!(raw.2, SolverStatus::Solved | SolverStatus::AlmostSolved) {
            break;
        }
        raw = clarabel_raw(&hs, &fs, &as_, b, tol);
    }
    let mut x: Vec<f64> = raw.0.iter().zip(&d).map(|(y, di)| y * di).collect();
    let mut z: Vec<f64> = raw.1.iter().map(|v| v / sigma).collect();
    let status = raw.2;
    if matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved)
        && let Some((xp, zp)) = polish(h, f, a, b, &x, &z)
    {
        x = xp;
        z = zp;
    }
    Reference {
        status,
        objective: objective(h, f, &x),
        x,
        z,
    }
}

/// One plain clarabel solve of min ½xᵀHx + fᵀx s.t. Ax ≤ b (no scaling, no polish) at
/// tolerance `tol`: (x, z, status, iterations).
pub fn clarabel_raw(
    h: &[Vec<f64>],
    f: &[f64],
    a: &[Vec<f64>],
    b: &[f64],
    tol: f64,
) -> (Vec<f64>, Vec<f64>, SolverStatus, u32) {
    let n = f.len();
    let m = b.len();
    // P upper triangle, A as triplets.
    let triplets = |rows: &[Vec<f64>], upper: bool| {
        let (mut ti, mut tj, mut tv) = (Vec::new(), Vec::new(), Vec::new());
        for (i, row) in rows.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                if (!upper || j >= i) && *v != 0.0 {
                    ti.push(i);
                    tj.push(j);
                    tv.push(*v);
                }
            }
        }
        (ti, tj, tv)
    };
    let (pi, pj, pv) = triplets(h, true);
    let (ai, aj, av) = triplets(a, false);
    let p = CscMatrix::new_from_triplets(n, n, pi, pj, pv);
    let amat = CscMatrix::new_from_triplets(m, n, ai, aj, av);
    let settings = DefaultSettings::<f64> {
        verbose: false,
        max_iter: 500,
        tol_gap_abs: tol,
        tol_gap_rel: tol,
        tol_feas: tol,
        tol_ktratio: 1e-10,
        presolve_enable: false,
        ..DefaultSettings::default()
    };
    let cones = [NonnegativeConeT(m)];
    let mut solver = DefaultSolver::new(&p, f, &amat, b, &cones, settings)
        .expect("clarabel accepts the problem");
    solver.solve();
    let sol = &solver.solution;
    (sol.x.clone(), sol.z.clone(), sol.status, sol.iterations)
}

/// Polishes an interior-point solution (as OSQP's polish does): takes the rows clarabel found
/// active (multiplier clearly positive), solves the equality-constrained KKT system
/// [H A_Aᵀ; A_A 0] by Gaussian elimination with partial pivoting, and accepts the result only if
/// it is primal feasible, dual feasible and at least as good in KKT terms. Interior-point
/// solutions of the ill-conditioned PR-MPC QP (cond(H) ~ 1e8) are only accurate to ~1e-5 in x;
/// the polished ones to ~cond·ε.
fn polish(
    h: &[Vec<f64>],
    f: &[f64],
    a: &[Vec<f64>],
    b: &[f64],
    x: &[f64],
    z: &[f64],
) -> Option<(Vec<f64>, Vec<f64>)> {
    // Interior-point active-set identification: a row is active when its multiplier exceeds its
    // slack.
    let slack = |i: usize| b[i] - a[i].iter().zip(x).map(|(p, q)| p * q).sum::<f64>();
    let mut active: Vec<usize> = (0..b.len()).filter(|&i| z[i] > slack(i)).collect();
    let before = kkt(h, f, a, b, x, z).max();
    // A few corrections of the guessed active set: drop a negative multiplier, add a violated row.
    for _ in 0..2 * b.len() {
        let Some((xp, zp)) = equality_kkt(h, f, a, b, &active) else {
            // Dependent rows (e.g. a pinned footstep's two bounds): drop the weakest and retry.
            let weakest = active
                .iter()
                .copied()
                .min_by(|&p, &q| z[p].total_cmp(&z[q]))?;
            active.retain(|&j| j != weakest);
            continue;
        };
        let worst_neg = active
            .iter()
            .copied()
            .filter(|&i| zp[i] < -1e-12)
            .min_by(|&p, &q| zp[p].total_cmp(&zp[q]));
        if let Some(i) = worst_neg {
            active.retain(|&j| j != i);
            continue;
        }
        let viol = |i: usize| a[i].iter().zip(&xp).map(|(p, q)| p * q).sum::<f64>() - b[i];
        let worst_viol = (0..b.len())
            .filter(|i| !active.contains(i) && viol(*i) > 1e-12)
            .max_by(|&p, &q| viol(p).total_cmp(&viol(q)));
        if let Some(i) = worst_viol {
            active.push(i);
            continue;
        }
        let after = kkt(h, f, a, b, &xp, &zp).max();
        return (after <= before.max(1e-12)).then_some((xp, zp));
    }
    None
}

/// Solves min ½xᵀHx + fᵀx s.t. a_iᵀx = b_i (i ∈ active) from the dense KKT system by Gaussian
/// elimination with partial pivoting; returns x and the multipliers (zero off the active rows).
fn equality_kkt(
    h: &[Vec<f64>],
    f: &[f64],
    a: &[Vec<f64>],
    b: &[f64],
    active: &[usize],
) -> Option<(Vec<f64>, Vec<f64>)> {
    let n = f.len();
    let k = n + active.len();
    // K [x; λ] = r with K = [H A_Aᵀ; A_A 0], r = [−f; b_A].
    let mut kk = vec![vec![0.0; k]; k];
    let mut rhs = vec![0.0; k];
    for i in 0..n {
        kk[i][..n].copy_from_slice(&h[i]);
        rhs[i] = -f[i];
    }
    for (r, &i) in active.iter().enumerate() {
        for j in 0..n {
            kk[n + r][j] = a[i][j];
            kk[j][n + r] = a[i][j];
        }
        rhs[n + r] = b[i];
    }
    let lu = Lu::factor(&kk)?;
    let mut sol = lu.solve(&rhs);
    // Two steps of iterative refinement: K is as ill-conditioned as H (~1e8 on the paper form).
    for _ in 0..2 {
        let res: Vec<f64> = (0..k)
            .map(|i| rhs[i] - kk[i].iter().zip(&sol).map(|(p, q)| p * q).sum::<f64>())
            .collect();
        let corr = lu.solve(&res);
        sol.iter_mut().zip(&corr).for_each(|(s, c)| *s += c);
    }
    if !sol.iter().all(|v| v.is_finite()) {
        return None;
    }
    let mut zp = vec![0.0; b.len()];
    for (r, &i) in active.iter().enumerate() {
        zp[i] = sol[n + r];
    }
    Some((sol[..n].to_vec(), zp))
}

/// Dense LU with partial pivoting (for the reference polish only).
struct Lu {
    m: Vec<Vec<f64>>,
    perm: Vec<usize>,
}

impl Lu {
    fn factor(k: &[Vec<f64>]) -> Option<Lu> {
        let n = k.len();
        let mut m = k.to_vec();
        let mut perm: Vec<usize> = (0..n).collect();
        let scale = m.iter().flatten().fold(0.0f64, |acc, v| acc.max(v.abs()));
        for c in 0..n {
            let piv = (c..n).max_by(|&p, &q| m[p][c].abs().total_cmp(&m[q][c].abs()))?;
            if m[piv][c].abs() <= 1e-14 * scale || m[piv][c].is_nan() {
                return None;
            }
            m.swap(c, piv);
            perm.swap(c, piv);
            for r in c + 1..n {
                let fac = m[r][c] / m[c][c];
                m[r][c] = fac;
                if fac != 0.0 {
                    for j in c + 1..n {
                        m[r][j] -= fac * m[c][j];
                    }
                }
            }
        }
        Some(Lu { m, perm })
    }

    fn solve(&self, b: &[f64]) -> Vec<f64> {
        let n = self.m.len();
        let mut y: Vec<f64> = self.perm.iter().map(|&p| b[p]).collect();
        for r in 0..n {
            for j in 0..r {
                y[r] -= self.m[r][j] * y[j];
            }
        }
        for r in (0..n).rev() {
            for j in r + 1..n {
                y[r] -= self.m[r][j] * y[j];
            }
            y[r] /= self.m[r][r];
        }
        y
    }
}

/// ½xᵀHx + fᵀx.
pub fn objective(h: &[Vec<f64>], f: &[f64], x: &[f64]) -> f64 {
    let hx: Vec<f64> = h
        .iter()
        .map(|r| r.iter().zip(x).map(|(a, b)| a * b).sum())
        .collect();
    0.5 * hx.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
        + f.iter().zip(x).map(|(a, b)| a * b).sum::<f64>()
}

/// KKT residuals of (x, λ) for min ½xᵀHx + fᵀx s.t. Ax ≤ b.
#[derive(Debug, Clone, Copy)]
pub struct Kkt {
    /// ‖Hx + f + Aᵀλ‖∞.
    pub stationarity: f64,
    /// max(Ax − b)⁺.
    pub primal: f64,
    /// max(−λ)⁺.
    pub dual: f64,
    /// max |λᵢ (bᵢ − aᵢx)|.
    pub complementarity: f64,
}

impl Kkt {
    /// The largest residual.
    pub fn max(&self) -> f64 {
        self.stationarity
            .max(self.primal)
            .max(self.dual)
            .max(self.complementarity)
    }
}

/// Evaluates the KKT residuals.
pub fn kkt(h: &[Vec<f64>], f: &[f64], a: &[Vec<f64>], b: &[f64], x: &[f64], lambda: &[f64]) -> Kkt {
    let n = f.len();
    let mut g: Vec<f64> = (0..n)
        .map(|i| h[i].iter().zip(x).map(|(p, q)| p * q).sum::<f64>() + f[i])
        .collect();
    let mut primal: f64 = 0.0;
    let mut comp: f64 = 0.0;
    let mut dual: f64 = 0.0;
    for (i, row) in a.iter().enumerate() {
        let ax: f64 = row.iter().zip(x).map(|(p, q)| p * q).sum();
        primal = primal.max(ax - b[i]);
        comp = comp.max((lambda[i] * (b[i] - ax)).abs());
        dual = dual.max(-lambda[i]);
        for j in 0..n {
            g[j] += row[j] * lambda[i];
        }
    }
    Kkt {
        stationarity: g.iter().fold(0.0, |m, v| m.max(v.abs())),
        primal,
        dual,
        complementarity: comp,
    }
}

/// A random PR-MPC request: a push up to 1 m/s in any horizontal direction, a constant force up
/// to 60 N in any direction, either swing foot, and an elapsed time anywhere in the step.
pub fn random_request(rng: &mut ChaCha8Rng) -> PlanRequest<f64> {
    use firmware::generated as g;
    let speed = rng.random_range(0.0..1.0);
    let dir = rng.random_range(0.0..std::f64::consts::TAU);
    let force = rng.random_range(0.0..60.0);
    let fdir = rng.random_range(0.0..std::f64::consts::TAU);
    let half = 0.5 * g::STANCE_WIDTH_M + rng.random_range(-0.02..0.04);
    let dx = rng.random_range(-0.1..0.1);
    let left = [dx * 0.5, half];
    let right = [-dx * 0.5, -half];
    let swing = if rng.random_bool(0.5) {
        Side::Left
    } else {
        Side::Right
    };
    let touch = firmware::mpc::planner::StepSchedule::CONFIGURED.touchdown_s;
    let elapsed = if rng.random_bool(0.3) {
        0.0
    } else {
        rng.random_range(0.0..touch)
    };
    let com = [rng.random_range(-0.03..0.03), rng.random_range(-0.03..0.03)];
    let cop = [
        com[0] + rng.random_range(-0.02..0.02),
        com[1] + rng.random_range(-0.02..0.02),
    ];
    let swing_pos = if swing == Side::Left { left } else { right };
    let axis = |i: usize, v: f64, f: f64| AxisState {
        com_m: com[i],
        com_vel_mps: v,
        cop_m: cop[i],
        force_n: f,
    };
    PlanRequest {
        state: LipmState {
            x: axis(0, speed * dir.cos(), force * fdir.cos()),
            y: axis(1, speed * dir.sin(), force * fdir.sin()),
        },
        left_foot_m: left,
        right_foot_m: right,
        swing,
        step_ref_m: swing_pos,
        mode: if rng.random_bool(0.1) {
            StepMode::NoStep
        } else {
            StepMode::Step
        },
        region: StepRegion::Side,
        elapsed_s: elapsed,
    }
}

/// A seeded generator.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Fixed-size array to nested Vec.
pub fn to_vecs<const R: usize, const C: usize>(m: &[[f64; C]; R]) -> Vec<Vec<f64>> {
    m.iter().map(|r| r.to_vec()).collect()
}

/// The same request in f32.
pub fn to_f32(r: &PlanRequest<f64>) -> PlanRequest<f32> {
    let ax = |a: &AxisState<f64>| AxisState {
        com_m: a.com_m as f32,
        com_vel_mps: a.com_vel_mps as f32,
        cop_m: a.cop_m as f32,
        force_n: a.force_n as f32,
    };
    let v2 = |v: [f64; 2]| [v[0] as f32, v[1] as f32];
    PlanRequest {
        state: LipmState {
            x: ax(&r.state.x),
            y: ax(&r.state.y),
        },
        left_foot_m: v2(r.left_foot_m),
        right_foot_m: v2(r.right_foot_m),
        swing: r.swing,
        step_ref_m: v2(r.step_ref_m),
        mode: r.mode,
        region: r.region,
        elapsed_s: r.elapsed_s as f32,
    }
}

/// The same request `dt` seconds earlier: each axis' COM state rolled back along the LIPM with
/// the COP and force held (exact for that motion), the elapsed time reduced (floored at 0).
pub fn previous_tick(r: &PlanRequest<f64>, dt: f64) -> PlanRequest<f64> {
    use firmware::generated as g;
    let w = g::OMEGA_SQ.sqrt();
    let back = |a: &AxisState<f64>| {
        // c − c_p + f/(mω²) evolves as cosh/sinh; run it for −dt.
        let off = a.force_n / (g::MASS_KG * g::OMEGA_SQ);
        let e = a.com_m - a.cop_m + off;
        let (ch, sh) = ((w * dt).cosh(), (-(w * dt)).sinh());
        AxisState {
            com_m: a.cop_m - off + e * ch + a.com_vel_mps * sh / w,
            com_vel_mps: e * w * sh + a.com_vel_mps * ch,
            ..*a
        }
    };
    PlanRequest {
        state: LipmState {
            x: back(&r.state.x),
            y: back(&r.state.y),
        },
        elapsed_s: (r.elapsed_s - dt).max(0.0),
        ..*r
    }
}
