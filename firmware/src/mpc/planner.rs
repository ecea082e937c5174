//! PR-MPC: Push Recovery Model Predictive Control with the footstep as a decision variable
//! (paper Sec. III), on the statically allocated dual active-set solver.
//!
//! Per tick, from the current LIPM state of both axes, the feet and the phase schedule, the
//! planner fills the gradient f and the constraint rows/bounds of each axis' QP from the generated
//! constants ([`crate::generated`]), solves the two axes (they are independent: same H, separate
//! f, A, b), and rolls the plan out through Ā and B̄.
//!
//! Per axis the QP variable is z = (u₀ … u_{N−1}, p₂) and the rows are, for each sample k = 1..N
//! of the horizon, an upper and a lower bound on the predicted COP (eqs. 18-19), chosen by the
//! phase the sample falls in:
//!
//! | phase | when (time since the step started) | COP region |
//! |---|---|---|
//! | 0, initial double support | up to liftoff | [min(p₀,p₁) − Δ, max(p₀,p₁) + Δ] |
//! | 1, single support | after liftoff, before touchdown | [p₁ − Δ, p₁ + Δ] |
//! | 2, final double support | from touchdown | λ·p₁ + (1 − λ)·p₂ ± Δ, λ per sample ([`StepPlanner::stance_weights`]) |
//!
//! A sample exactly at liftoff still belongs to double support and a sample exactly at touchdown
//! already to the final double support, as in the paper: execution keeps single support inside
//! the planned interval (the state machine lifts off only once the weight has shifted and touches
//! down on contact, possibly early), so the COP the plan asks for at those instants is available. Two more rows bound the step: in x
//! |p₂ − p₁| ≤ L; in y the swing foot lands on its own side, w_min ≤ ±(p₂ − p₁) ≤ w_max, so the
//! plan never cross-steps. In [`StepMode::NoStep`] every sample is phase 0 and p₂ is pinned to
//! the swing foot's current position, which makes C_goal the centre of the current support; in
//! [`StepMode::Landed`] every sample is phase 2 with p₂ pinned where the foot landed.
//!
//! The final region departs from the paper's Z₂ (the λ = ½ box around the feet's midpoint): a
//! Δ-box on the segment between the two feet is inside their convex hull for any λ ∈ [0, 1]
//! whatever p₂ turns out to be, so it stays conservative (also for diagonal steps, unlike a
//! per-axis hull of the feet), and λ = 0 — the COP on the landed foot — is what a step that
//! catches a push needs. The phase times come from a [`StepSchedule`] per plan (not multiples of
//! T), and the model's external force decays with τ = `FORCE_DECAY_S` (generated tables).

//!
//! # Why the QP is solved in capture-point variables (f32 accuracy)
//!
//! Condensed in the paper's variables z = (u₀ … u_{N−1}, p₂) the Hessian has cond(H) ≈ 1.7e8
//! (ZOH; 1.5e6 Euler). The cause is the LIPM's unstable mode: with ξ = c + ċ/ω the capture
//! point, ξ̇ = ω(ξ − c_p + f/(mω²)), so a COP change at step j moves ξ at step k by a factor
//! ~e^{ω(k−j)T} — up to e^{ωNT} ≈ 1.5e4 over the 3 s horizon — and the COM cost w₁‖C_goal − C‖²
//! weights that one direction by ~2e8 while every other direction sees O(1). In f32 (ε ≈ 6e-8)
//! a solve then carries no correct digit in that direction: measured on 1000 random instances the
//! paper-form f32 plan misses the f64 footstep by up to 0.45 m.
//!
//! The cure is a change of variables that puts the unstable mode in one coordinate. Let
//! w_k = c_p,k − c_p,0 = Σ_{j<k} u_j (u = D w, D the difference matrix) and let
//! ξ̃_N = κᵀw be the input-driven part of the terminal capture point (κ = row N of the
//! capture-point rows of B̄, times D; |κ₁| ≈ 5.4e3 ≫ |κ_N| ≈ 0.4). Take
//!
//! ```text
//! y = (ξ̃_N, w₂, …, w_N, p₂),     w₁ = (ξ̃_N − Σ_{j≥2} κ_j w_j) / κ₁ = tᵀy,     z = P y
//! ```
//!
//! i.e. eliminate w₁, the COP whose coefficient in ξ̃_N is the largest (a division by the largest
//! pivot: the coefficients of t are ≤ 0.53, the one on ξ̃_N is 1.9e-4). P is invertible, so
//! H_y = PᵀHP, f_y = Pᵀf describe the same QP; cond(H_y) ≈ 26 (`codegen`'s test checks < 100
//! for both discretisations). The constraints get simpler, not harder: w_k = y_k for k ≥ 2 are
//! bounds (minus ½p₂ after touchdown), and only w₁ = tᵀy is a dense row. The multipliers, the
//! active set and the objective are unchanged by the change of variables, so solutions compare
//! one to one with the paper form (and with clarabel on it).
//!
//! Measured (`tests/f32_accuracy.rs`, `tests/qp_vs_clarabel.rs`): on the 240-instance benchmark
//! set the f32 plan's footstep and COP trajectory are within 0.18 mm of f64 with identical active
//! sets (0.42 mm warm-started); on 1000 random instances within 0.2 mm, all Optimal. Scaling alone
//! does not do it: Jacobi scaling of the paper form leaves cond ≈ 4e8 (the columns of the early
//! COPs are nearly parallel, not just large).

use super::qp::{Constraints, DualActiveSet, Problem, Settings, Solution, Status};
use crate::generated as g;
use crate::num::{Real, all_finite, dot};
use hal::Side;

/// Horizon length N.
pub const N_HORIZON: usize = g::N_HORIZON;
/// QP variables per axis: N COP increments + M footsteps.
pub const N_VAR: usize = g::N_VAR_AXIS;
/// QP rows per axis: two COP bounds per sample and two reach bounds per footstep.
pub const N_CON: usize = 2 * g::N_HORIZON + 2 * g::N_STEPS_AHEAD;
/// Row index of the first reach bound.
pub const ROW_REACH: usize = 2 * g::N_HORIZON;

const NS: usize = g::N_STATE;
/// Tolerance when classifying a sample time against a phase boundary (s).
const PHASE_EPS_S: f64 = 1e-6;

/// One axis' QP data as built for the last plan: (f, A, b) with A z ≤ b.
pub type AxisQp<'a, T> = (&'a [T; N_VAR], &'a [[T; N_VAR]; N_CON], &'a [T; N_CON]);

/// One horizontal axis of the LIPM state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisState<T> {
    /// COM position (m).
    pub com_m: T,
    /// COM velocity (m/s).
    pub com_vel_mps: T,
    /// Centre of pressure (m).
    pub cop_m: T,
    /// External force (N).
    pub force_n: T,
}

impl<T: Real> AxisState<T> {
    fn as_array(&self) -> [T; NS] {
        [self.com_m, self.com_vel_mps, self.cop_m, self.force_n]
    }
}

/// The LIPM state of both axes (the paper's X_t of eq. 9).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LipmState<T> {
    /// Forward axis.
    pub x: AxisState<T>,
    /// Lateral axis (+y to the robot's left).
    pub y: AxisState<T>,
}

/// Whether the plan steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StepMode {
    /// Both feet stay: one double-support region over the whole horizon.
    NoStep,
    /// One step with the configured double/single support schedule.
    Step,
    /// The step has landed: the swing foot's position is where it now stands (p₂ is pinned
    /// there), every sample is final double support, and `elapsed_s` is the time since
    /// touchdown, which continues the stance-weight schedule ([`StepPlanner::stance_weights`]).
    /// Replanning in this mode brings the COM to rest from the estimated state after the catch.
    Landed,
}

/// Phase of a horizon sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// Initial double support (weight shift).
    #[default]
    DoubleSupport,
    /// Single support on the stance foot.
    SingleSupport,
    /// Double support after touchdown.
    FinalDoubleSupport,
}

/// When a step's single support begins and ends, on the step clock (s since the step began). The
/// QP's Hessian does not depend on it (only which COP bound each sample gets does), so the
/// controller may change it per plan, e.g. to try candidate swing durations in one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSchedule {
    /// End of the initial double support (weight shift) (s).
    pub liftoff_s: f64,
    /// Touchdown: start of the final double support (s).
    pub touchdown_s: f64,
}

impl StepSchedule {
    /// The schedule of `controller.toml` (`mpc.shift_s`, `mpc.swing_s`).
    pub const CONFIGURED: StepSchedule = StepSchedule {
        liftoff_s: g::SHIFT_S,
        touchdown_s: g::SHIFT_S + g::SWING_S,
    };

    /// A schedule is usable if 0 ≤ liftoff < touchdown and touchdown lies inside the horizon
    /// (at least one sample of final double support).
    pub fn validate(&self) -> Result<(), PlanError> {
        let horizon = (N_HORIZON - 1) as f64 * g::TIMESTEP_S;
        let ok = self.liftoff_s.is_finite()
            && self.touchdown_s.is_finite()
            && self.liftoff_s >= 0.0
            && self.touchdown_s > self.liftoff_s + PHASE_EPS_S
            && self.touchdown_s <= horizon;
        if ok {
            Ok(())
        } else {
            Err(PlanError::BadSchedule)
        }
    }
}

impl Default for StepSchedule {
    fn default() -> Self {
        Self::CONFIGURED
    }
}

/// The inputs of one plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanRequest<T> {
    /// Current LIPM state (COM, COM velocity, COP, external force per axis).
    pub state: LipmState<T>,
    /// Left foot centre (x, y) (m).
    pub left_foot_m: [T; 2],
    /// Right foot centre (x, y) (m).
    pub right_foot_m: [T; 2],
    /// The foot that steps (p₀); the other is the stance foot (p₁).
    pub swing: Side,
    /// Reference footstep p_ref (x, y) (m) of eq. 15.
    pub step_ref_m: [T; 2],
    /// Step or stand.
    pub mode: StepMode,
    /// Time already elapsed since the step began (start of phase 0) (s); 0 for a fresh plan. Lets
    /// the controller replan mid-step. Ignored in [`StepMode::NoStep`].
    pub elapsed_s: T,
}

/// Which input was unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// `state`.
    State,
    /// `left_foot_m`.
    LeftFoot,
    /// `right_foot_m`.
    RightFoot,
    /// `step_ref_m`.
    StepRef,
    /// `elapsed_s`.
    Elapsed,
}

/// A request the planner refuses to solve on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanError {
    /// A value is NaN or infinite.
    NonFinite(Field),
    /// The left foot is not to the left of the right foot (crossed legs).
    FeetCrossed,
    /// The feet are further apart than a step can reach, so the step limits cannot describe them.
    FeetOutOfReach,
    /// `elapsed_s` is negative or past touchdown.
    ElapsedOutOfRange,
    /// A [`StepSchedule`] that is not increasing or does not end inside the horizon.
    BadSchedule,
}

/// A PR-MPC plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan<T> {
    /// Optimal if both axes solved to optimality, else the first axis' failure.
    pub status: Status,
    /// Per-axis solver status (x, y).
    pub axis_status: [Status; 2],
    /// The next footstep p₂ (x, y) (m).
    pub footstep_m: [T; 2],
    /// Planned COP at samples 1..N, per axis (m).
    pub cop_m: [[T; N_HORIZON]; 2],
    /// Planned COM at samples 1..N, per axis (m).
    pub com_m: [[T; N_HORIZON]; 2],
    /// Planned COM velocity at samples 1..N, per axis (m/s).
    pub com_vel_mps: [[T; N_HORIZON]; 2],
    /// The phase each sample falls in.
    pub phases: [Phase; N_HORIZON],
    /// The COP increments (QP inputs u), per axis (m).
    pub cop_increment_m: [[T; N_HORIZON]; 2],
    /// The QP solution in the paper's variables z = (u₀ … u_{N−1}, p₂), per axis.
    pub decision: [[T; N_VAR]; 2],
    /// Solver iterations, per axis.
    pub iterations: [usize; 2],
    /// Objective value per axis (without constant terms).
    pub objective: [T; 2],
}

/// The planner's constant tables in one precision: codegen's matrices, cast and derived (H⁻¹, its
/// first row, transposed factors) at compile time into the `static`s [`TABLES_F64`] and
/// [`TABLES_F32`], so they live in flash and cost the planner no RAM and no start-up work.
#[derive(Debug)]
pub struct Tables<T> {
    hessian: [[T; N_VAR]; N_VAR],
    inv_chol_cols: [[T; N_VAR]; N_VAR],
    grad_state: [[T; NS]; N_VAR],
    grad_stance: [T; N_VAR],
    grad_ref: [T; N_VAR],
    abar: [[T; NS]; NS * N_HORIZON],
    bbar: [[T; N_HORIZON]; NS * N_HORIZON],
    cap_hessian: [[T; N_VAR]; N_VAR],
    cap_inv_chol_cols: [[T; N_VAR]; N_VAR],
    cap_grad_state: [[T; NS]; N_VAR],
    cap_grad_stance: [T; N_VAR],
    cap_grad_ref: [T; N_VAR],
    cap_first_row: [T; N_VAR],
    /// H_y⁻¹ (symmetric) and H_y⁻¹t, for the solver's short step directions.
    cap_inv: [[T; N_VAR]; N_VAR],
    cap_inv_first_row: [T; N_VAR],
    /// Capture form's unconstrained-minimiser maps: −H_y⁻¹f_y = M_s s₀ + m_p p₁ + m_r p_ref.
    cap_unc: ([[T; NS]; N_VAR], [T; N_VAR], [T; N_VAR]),
}

/// The step planner: a reference to the constant [`Tables`] in its float type, and one QP
/// workspace per axis. Statically sized; construct once (e.g. in a `static`) and call
/// [`StepPlanner::plan`].
#[derive(Debug, Clone)]
pub struct StepPlanner<T: Real> {
    /// The constant tables (in flash: a `static` built at compile time).
    t: &'static Tables<T>,
    formulation: Formulation,
    settings: Settings<T>,
    schedule: StepSchedule,
    solver: [DualActiveSet<T, N_VAR, N_CON>; 2],
    /// The QP of each axis as solved: gradient (in the active formulation's variables), the
    /// right-hand sides and the p₂ coefficient of each sample's COP rows (the only part of the
    /// rows that changes per tick).
    f: [[T; N_VAR]; 2],
    x_unc: [[T; N_VAR]; 2],
    b: [[T; N_CON]; 2],
    p2_coef: [[T; ROW_REACH]; 2],
    /// The inputs of the last plan, to rebuild its paper-form QP on demand.
    last_inputs: Option<([AxisInput<T>; 2], SampleRegions)>,
    last: [Option<Solution<T, N_VAR, N_CON>>; 2],
}

/// Whether the solver gets H⁻¹ for its short step directions (H⁻¹n − J₁d₁): in the capture form
/// and in double precision only. In f32 the difference loses enough digits to misjudge nearly
/// dependent rows (measured: 31 of 1000 random PR-MPC instances wrongly Infeasible), while J₂d₂
/// keeps every instance Optimal and within 0.2 mm of f64.
fn short_directions<T: Real>(formulation: Formulation) -> bool {
    formulation == Formulation::Capture && T::EPSILON.to_f64() < 1e-10
}

/// [`crate::num::dot`] at compile time, with the same four partial sums (so the tables hold the
/// values a run-time computation would).
const fn const_dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut s = [0.0f64; 4];
    let chunks = N / 4;
    let mut c = 0;
    while c < chunks {
        let mut l = 0;
        while l < 4 {
            s[l] += a[4 * c + l] * b[4 * c + l];
            l += 1;
        }
        c += 1;
    }
    let mut tail = 0.0;
    let mut i = 4 * chunks;
    while i < N {
        tail += a[i] * b[i];
        i += 1;
    }
    (s[0] + s[1]) + (s[2] + s[3]) + tail
}

/// H_y⁻¹ = J₀J₀ᵀ from the generated factor (f64, at compile time).
const fn capture_inverse() -> [[f64; N_VAR]; N_VAR] {
    let j = &g::CAPTURE_INV_CHOL;
    let mut w = [[0.0; N_VAR]; N_VAR];
    let mut i = 0;
    while i < N_VAR {
        let mut k = 0;
        while k < N_VAR {
            w[i][k] = const_dot(&j[i], &j[k]);
            k += 1;
        }
        i += 1;
    }
    w
}

const fn const_transpose(m: &[[f64; N_VAR]; N_VAR]) -> [[f64; N_VAR]; N_VAR] {
    let mut out = [[0.0; N_VAR]; N_VAR];
    let mut i = 0;
    while i < N_VAR {
        let mut j = 0;
        while j < N_VAR {
            out[j][i] = m[i][j];
            j += 1;
        }
        i += 1;
    }
    out
}

/// The f64 tables, in flash.
pub static TABLES_F64: Tables<f64> = {
    let w = capture_inverse();
    let mut first = [0.0; N_VAR];
    let mut i = 0;
    while i < N_VAR {
        first[i] = const_dot(&w[i], &g::CAPTURE_FIRST_COP_ROW);
        i += 1;
    }
    Tables {
        hessian: g::HESSIAN,
        inv_chol_cols: const_transpose(&g::HESSIAN_INV_CHOL),
        grad_state: g::GRAD_STATE,
        grad_stance: g::GRAD_STANCE,
        grad_ref: g::GRAD_REF,
        abar: g::A_BAR,
        bbar: g::B_BAR,
        cap_hessian: g::CAPTURE_HESSIAN,
        cap_inv_chol_cols: const_transpose(&g::CAPTURE_INV_CHOL),
        cap_grad_state: g::CAPTURE_GRAD_STATE,
        cap_grad_stance: g::CAPTURE_GRAD_STANCE,
        cap_grad_ref: g::CAPTURE_GRAD_REF,
        cap_first_row: g::CAPTURE_FIRST_COP_ROW,
        cap_inv: w,
        cap_inv_first_row: first,
        cap_unc: (
            g::CAPTURE_UNC_STATE,
            g::CAPTURE_UNC_STANCE,
            g::CAPTURE_UNC_REF,
        ),
    }
};

const fn f32_vector<const N: usize>(v: &[f64; N]) -> [f32; N] {
    let mut out = [0.0f32; N];
    let mut i = 0;
    while i < N {
        out[i] = v[i] as f32;
        i += 1;
    }
    out
}

const fn f32_matrix<const R: usize, const C: usize>(m: &[[f64; C]; R]) -> [[f32; C]; R] {
    let mut out = [[0.0f32; C]; R];
    let mut i = 0;
    while i < R {
        out[i] = f32_vector(&m[i]);
        i += 1;
    }
    out
}

/// The f32 tables (each value the f64 table's rounded once), in flash.
pub static TABLES_F32: Tables<f32> = {
    let t = &TABLES_F64;
    Tables {
        hessian: f32_matrix(&t.hessian),
        inv_chol_cols: f32_matrix(&t.inv_chol_cols),
        grad_state: f32_matrix(&t.grad_state),
        grad_stance: f32_vector(&t.grad_stance),
        grad_ref: f32_vector(&t.grad_ref),
        abar: f32_matrix(&t.abar),
        bbar: f32_matrix(&t.bbar),
        cap_hessian: f32_matrix(&t.cap_hessian),
        cap_inv_chol_cols: f32_matrix(&t.cap_inv_chol_cols),
        cap_grad_state: f32_matrix(&t.cap_grad_state),
        cap_grad_stance: f32_vector(&t.cap_grad_stance),
        cap_grad_ref: f32_vector(&t.cap_grad_ref),
        cap_first_row: f32_vector(&t.cap_first_row),
        cap_inv: f32_matrix(&t.cap_inv),
        cap_inv_first_row: f32_vector(&t.cap_inv_first_row),
        cap_unc: (
            f32_matrix(&t.cap_unc.0),
            f32_vector(&t.cap_unc.1),
            f32_vector(&t.cap_unc.2),
        ),
    }
};

/// +1 for the upper-bound row of a pair (even index), −1 for the lower one.
fn row_sign<T: Real>(i: usize) -> T {
    if i.is_multiple_of(2) { T::ONE } else { -T::ONE }
}

/// One axis' QP rows, structured: row 2k is w_k − c_2k p₂ ≤ b_2k and row 2k+1 is
/// −(w_k − c_2k+1 p₂) ≤ b_2k+1 (w_k the COP displacement at sample k+1, c_i the row's p₂
/// coefficient: 1 on the bound that the landed foot sets after touchdown, else 0), rows 2N and
/// 2N+1 bound p₂. In the paper form w_k = Σ_{j≤k} u_j; in the capture form
/// w₀ = tᵀy and w_k = y_k. A violation scan is O(N) and a normal in the J basis O(N) (O(N²) for
/// the capture form's first row and for the paper form's cumulative sums).
#[derive(Debug, Clone, Copy)]
pub struct AxisRows<'a, T> {
    /// The variables the rows are written in.
    pub formulation: Formulation,
    /// Capture form: w₀ = tᵀy.
    pub first_row: &'a [T; N_VAR],
    /// Capture form: H_y⁻¹t, so that [`Constraints::minus_inv_times`] on the dense first row is
    /// O(N) (it must then be called with H_y⁻¹, as the solver does).
    pub first_row_times_inv: &'a [T; N_VAR],
    /// c_i per COP row.
    pub p2_coef: &'a [T; ROW_REACH],
    /// Right-hand sides.
    pub b: &'a [T; N_CON],
}

impl<T: Real> AxisRows<'_, T> {
    /// w_k(x) for every sample.
    fn cop_displacements(&self, x: &[T; N_VAR]) -> [T; N_HORIZON] {
        let mut w = [T::ZERO; N_HORIZON];
        match self.formulation {
            Formulation::Paper => {
                let mut acc = T::ZERO;
                for (wk, xk) in w.iter_mut().zip(x.iter()) {
                    acc += *xk;
                    *wk = acc;
                }
            }
            Formulation::Capture => {
                w.copy_from_slice(&x[..N_HORIZON]);
                w[0] = dot(self.first_row, x);
            }
        }
        w
    }
}

impl<T: Real> Constraints<T, N_VAR, N_CON> for AxisRows<'_, T> {
    fn violations(&self, x: &[T; N_VAR], out: &mut [T; N_CON]) {
        let w = self.cop_displacements(x);
        let p2 = x[N_HORIZON];
        for k in 0..N_HORIZON {
            out[2 * k] = w[k] - self.p2_coef[2 * k] * p2 - self.b[2 * k];
            out[2 * k + 1] = self.p2_coef[2 * k + 1] * p2 - w[k] - self.b[2 * k + 1];
        }
        out[ROW_REACH] = p2 - self.b[ROW_REACH];
        out[ROW_REACH + 1] = -p2 - self.b[ROW_REACH + 1];
    }

    fn most_violated(
        &self,
        x: &[T; N_VAR],
        active: &[bool; N_CON],
        tol: T,
        _scratch: &mut [T; N_CON],
    ) -> Option<(usize, T)> {
        // One pass: per sample w_k against both of its bounds, then the reach rows.
        let w = self.cop_displacements(x);
        let p2 = x[N_HORIZON];
        let mut worst = None;
        let mut worst_v = tol;
        let mut consider = |i: usize, v: T| {
            if v > worst_v && !active[i] {
                worst_v = v;
                worst = Some(i);
            }
        };
        for k in 0..N_HORIZON {
            consider(2 * k, w[k] - self.p2_coef[2 * k] * p2 - self.b[2 * k]);
            consider(
                2 * k + 1,
                self.p2_coef[2 * k + 1] * p2 - w[k] - self.b[2 * k + 1],
            );
        }
        consider(ROW_REACH, p2 - self.b[ROW_REACH]);
        consider(ROW_REACH + 1, -p2 - self.b[ROW_REACH + 1]);
        worst.map(|i| (i, worst_v))
    }

    fn row_dot(&self, i: usize, x: &[T; N_VAR]) -> T {
        let sign = row_sign::<T>(i);
        if i >= ROW_REACH {
            return sign * x[N_HORIZON];
        }
        let k = (i / 2).min(N_HORIZON - 1);
        let wk = match self.formulation {
            Formulation::Paper => x.iter().take(k + 1).fold(T::ZERO, |a, v| a + *v),
            Formulation::Capture if k == 0 => dot(self.first_row, x),
            Formulation::Capture => x[k],
        };
        sign * (wk - self.p2_coef[i] * x[N_HORIZON])
    }

    fn normal_in_basis(&self, i: usize, cols: &[[T; N_VAR]], d: &mut [T]) {
        // The row's shape is decided once, not per column.
        let neg = -row_sign::<T>(i);
        let pairs = d.iter_mut().zip(cols.iter());
        if i >= ROW_REACH {
            pairs.for_each(|(dk, col)| *dk = neg * col[N_HORIZON]);
            return;
        }
        let k = (i / 2).min(N_HORIZON - 1);
        let c = self.p2_coef.get(i).copied().unwrap_or(T::ZERO);
        match self.formulation {
            Formulation::Capture if k == 0 => {
                pairs.for_each(|(dk, col)| {
                    *dk = neg * (dot(self.first_row, col) - c * col[N_HORIZON])
                });
            }
            Formulation::Capture => {
                pairs.for_each(|(dk, col)| *dk = neg * (col[k] - c * col[N_HORIZON]))
            }
            Formulation::Paper => pairs.for_each(|(dk, col)| {
                let wk = col.iter().take(k + 1).fold(T::ZERO, |a, v| a + *v);
                *dk = neg * (wk - c * col[N_HORIZON]);
            }),
        }
    }

    fn minus_inv_times(&self, i: usize, cols: &[[T; N_VAR]; N_VAR], out: &mut [T; N_VAR]) {
        fn add<T: Real>(acc: &mut [T; N_VAR], v: &[T; N_VAR], c: T) {
            for (a, x) in acc.iter_mut().zip(v.iter()) {
                *a += c * *x;
            }
        }
        let sign = row_sign::<T>(i);
        let mut acc = [T::ZERO; N_VAR];
        if i >= ROW_REACH {
            add(&mut acc, &cols[N_HORIZON], T::ONE);
        } else {
            let k = (i / 2).min(N_HORIZON - 1);
            match self.formulation {
                Formulation::Paper => cols
                    .iter()
                    .take(k + 1)
                    .for_each(|c| add(&mut acc, c, T::ONE)),
                Formulation::Capture if k == 0 => add(&mut acc, self.first_row_times_inv, T::ONE),
                Formulation::Capture => add(&mut acc, &cols[k], T::ONE),
            }
            let c = self.p2_coef.get(i).copied().unwrap_or(T::ZERO);
            if c != T::ZERO {
                add(&mut acc, &cols[N_HORIZON], -c);
            }
        }
        for (o, a) in out.iter_mut().zip(acc.iter()) {
            *o = -sign * *a;
        }
    }

    fn rhs(&self, i: usize) -> T {
        self.b.get(i).copied().unwrap_or(T::ZERO)
    }

    fn is_finite(&self) -> bool {
        all_finite(self.b) && all_finite(self.p2_coef)
    }
}

/// One axis' QP in the paper's variables, dense: minimise ½zᵀHz + fᵀz s.t. A z ≤ b.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperQp<T> {
    /// Linear term.
    pub f: [T; N_VAR],
    /// Constraint matrix.
    pub a: [[T; N_VAR]; N_CON],
    /// Right-hand side.
    pub b: [T; N_CON],
}

/// The variables the planner's QP is solved in. Both describe the same QP (same minimiser, same
/// constraint rows in the same order, same multipliers); they differ in conditioning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulation {
    /// The paper's z = (u₀ … u_{N−1}, p₂). cond(H) ≈ 1.7e8 (ZOH): fine in f64, not in f32.
    Paper,
    /// The capture-point variables y = (ξ̃_N, w₂ … w_N, p₂) of `codegen::condense::CaptureForm`:
    /// the LIPM's unstable mode isolated in one coordinate, cond(H_y) ≈ 26, and the COP rows
    /// sparse (bounds on w₂ … w_N, one dense row for w₁).
    #[default]
    Capture,
}

impl<T: Real> Default for StepPlanner<T> {
    fn default() -> Self {
        Self::new()
    }
}

/// The per-axis quantities that enter the rows and gradient.
#[derive(Debug, Clone, Copy)]
struct AxisInput<T> {
    s0: [T; NS],
    swing: T,
    stance: T,
    reference: T,
    /// Reach bounds on p₂: (lower, upper).
    reach: (T, T),
    half: T,
}

/// Per sample: its phase and, after touchdown, the stance foot's weight λ of the COP region
/// λ·p₁ + (1 − λ)·p₂ ± Δ (see [`StepPlanner::stance_weights`]).
type SampleRegions = ([Phase; N_HORIZON], [f64; N_HORIZON]);

/// The capture-point offset b of an external force `force_n` as the plan's model sees it: a
/// force decaying with time constant τ = [`g::FORCE_DECAY_S`] holds the COM at rest with the COP
/// b = f/(mω²)·ωτ/(1 + ωτ) ahead of the capture point c + ċ/ω (τ = 0: a constant force, f/(mω²)).
pub fn force_offset_m(force_n: f64) -> f64 {
    let omega = libm::sqrt(g::OMEGA_SQ);
    let tau = g::FORCE_DECAY_S;
    let fade = if tau > 0.0 {
        omega * tau / (1.0 + omega * tau)
    } else {
        1.0
    };
    force_n / (g::MASS_KG * g::OMEGA_SQ) * fade
}

impl<T: Real> StepPlanner<T> {
    /// A planner over the generated constants, with the configured iteration cap.
    pub fn new() -> Self {
        let settings = Settings {
            max_iterations: g::QP_MAX_ITERATIONS,
            ..Settings::default()
        };
        StepPlanner {
            t: T::planner_tables(),
            formulation: Formulation::default(),
            settings,
            schedule: StepSchedule::CONFIGURED,
            solver: [DualActiveSet::new(), DualActiveSet::new()],
            f: [[T::ZERO; N_VAR]; 2],
            x_unc: [[T::ZERO; N_VAR]; 2],
            b: [[T::ZERO; N_CON]; 2],
            p2_coef: [[T::ZERO; ROW_REACH]; 2],
            last_inputs: None,
            last: [None, None],
        }
    }

    /// A planner solving in the given variables.
    pub fn with_formulation(formulation: Formulation) -> Self {
        StepPlanner {
            formulation,
            ..Self::new()
        }
    }

    /// The formulation in use.
    pub fn formulation(&self) -> Formulation {
        self.formulation
    }

    /// The solver settings in use.
    pub fn settings(&self) -> &Settings<T> {
        &self.settings
    }

    /// Replaces the solver settings (rejected if invalid).
    pub fn set_settings(&mut self, s: Settings<T>) -> Result<(), super::qp::SettingsError> {
        s.validate()?;
        self.settings = s;
        Ok(())
    }

    /// The paper-form condensed Hessian H (both axes).
    pub fn hessian(&self) -> &[[T; N_VAR]; N_VAR] {
        &self.t.hessian
    }

    /// The last plan's QP for `axis` (0 = x, 1 = y) in the paper's variables z = (u, p₂), dense,
    /// with Hessian [`Self::hessian`]; `None` before the first plan. Rebuilt on demand (the
    /// planner solves it in structured form, possibly in other variables).
    pub fn paper_qp(&self, axis: usize) -> Option<PaperQp<T>> {
        let (inputs, phases) = self.last_inputs?;
        let inp = inputs.get(axis)?;
        let mut out = PaperQp {
            f: [T::ZERO; N_VAR],
            a: [[T::ZERO; N_VAR]; N_CON],
            b: [T::ZERO; N_CON],
        };
        let mut coef = [T::ZERO; ROW_REACH];
        Self::fill_rows(inp, &phases, &mut out.b, &mut coef);
        Self::fill_gradient(
            &self.t.grad_state,
            &self.t.grad_stance,
            &self.t.grad_ref,
            inp,
            &mut out.f,
        );
        for k in 0..N_HORIZON {
            for j in 0..=k {
                out.a[2 * k][j] = T::ONE;
                out.a[2 * k + 1][j] = -T::ONE;
            }
            out.a[2 * k][N_HORIZON] = -coef[2 * k];
            out.a[2 * k + 1][N_HORIZON] = coef[2 * k + 1];
        }
        out.a[ROW_REACH][N_HORIZON] = T::ONE;
        out.a[ROW_REACH + 1][N_HORIZON] = -T::ONE;
        Some(out)
    }

    /// The two per-axis QPs of the last plan exactly as the solver saw them (active formulation).
    pub fn problems(&self) -> [Problem<'_, T, N_VAR, AxisRows<'_, T>>; 2] {
        [0, 1].map(|axis| self.problem(axis))
    }

    fn problem(&self, axis: usize) -> Problem<'_, T, N_VAR, AxisRows<'_, T>> {
        let axis = axis.min(1);
        let (hessian, inv_chol_cols) = match self.formulation {
            Formulation::Paper => (&self.t.hessian, &self.t.inv_chol_cols),
            Formulation::Capture => (&self.t.cap_hessian, &self.t.cap_inv_chol_cols),
        };
        Problem {
            hessian,
            inv_chol_cols,
            f: &self.f[axis],
            unconstrained: (self.formulation == Formulation::Capture).then_some(&self.x_unc[axis]),
            hessian_inv: short_directions::<T>(self.formulation).then_some(&self.t.cap_inv),
            rows: AxisRows {
                formulation: self.formulation,
                first_row: &self.t.cap_first_row,
                first_row_times_inv: &self.t.cap_inv_first_row,
                p2_coef: &self.p2_coef[axis],
                b: &self.b[axis],
            },
        }
    }

    /// The last solution for `axis` (0 = x, 1 = y), in the active formulation's variables (its
    /// multipliers and active set are the same in every formulation).
    pub fn last_solution(&self, axis: usize) -> Option<&Solution<T, N_VAR, N_CON>> {
        self.last.get(axis)?.as_ref()
    }

    /// The phase schedule in use.
    pub fn schedule(&self) -> StepSchedule {
        self.schedule
    }

    /// Replaces the phase schedule of the following plans (rejected if invalid).
    pub fn set_schedule(&mut self, s: StepSchedule) -> Result<(), PlanError> {
        s.validate()?;
        self.schedule = s;
        Ok(())
    }

    /// The phase of each horizon sample k = 1..N for a step that began `elapsed_s` ago.
    pub fn phases(&self, mode: StepMode, elapsed_s: T) -> [Phase; N_HORIZON] {
        let mut out = [Phase::DoubleSupport; N_HORIZON];
        match mode {
            StepMode::NoStep => return out,
            StepMode::Landed => return [Phase::FinalDoubleSupport; N_HORIZON],
            StepMode::Step => {}
        }
        let t = g::TIMESTEP_S;
        let (lift, touch) = (self.schedule.liftoff_s, self.schedule.touchdown_s);
        let e = elapsed_s.to_f64();
        for (k, ph) in out.iter_mut().enumerate() {
            let tau = e + (k + 1) as f64 * t;
            *ph = if tau <= lift + PHASE_EPS_S {
                Phase::DoubleSupport
            } else if tau < touch - PHASE_EPS_S {
                Phase::SingleSupport
            } else {
                Phase::FinalDoubleSupport
            };
        }
        out
    }

    fn check(&self, req: &PlanRequest<T>) -> Result<(), PlanError> {
        let fin = |v: &[T]| v.iter().all(|x| x.is_finite());
        let sx = req.state.x.as_array();
        let sy = req.state.y.as_array();
        if !fin(&sx) || !fin(&sy) {
            return Err(PlanError::NonFinite(Field::State));
        }
        if !fin(&req.left_foot_m) {
            return Err(PlanError::NonFinite(Field::LeftFoot));
        }
        if !fin(&req.right_foot_m) {
            return Err(PlanError::NonFinite(Field::RightFoot));
        }
        if !fin(&req.step_ref_m) {
            return Err(PlanError::NonFinite(Field::StepRef));
        }
        if !req.elapsed_s.is_finite() {
            return Err(PlanError::NonFinite(Field::Elapsed));
        }
        let gap_y = (req.left_foot_m[1] - req.right_foot_m[1]).to_f64();
        let gap_x = (req.left_foot_m[0] - req.right_foot_m[0]).to_f64();
        if gap_y <= 0.0 {
            return Err(PlanError::FeetCrossed);
        }
        if gap_y > g::MAX_STEP_WIDTH_M || gap_x.abs() > g::MAX_STEP_LENGTH_M {
            return Err(PlanError::FeetOutOfReach);
        }
        let e = req.elapsed_s.to_f64();
        let last = match req.mode {
            StepMode::NoStep => f64::INFINITY,
            StepMode::Step => self.schedule.touchdown_s + PHASE_EPS_S,
            StepMode::Landed => N_HORIZON as f64 * g::TIMESTEP_S,
        };
        if req.mode != StepMode::NoStep && !(0.0..=last).contains(&e) {
            return Err(PlanError::ElapsedOutOfRange);
        }
        Ok(())
    }

    /// Plans from scratch (cold-started QPs).
    pub fn plan(&mut self, req: &PlanRequest<T>) -> Result<Plan<T>, PlanError> {
        self.plan_inner(req, false)
    }

    /// Plans, warm-starting each axis' QP from the active set of the previous plan.
    pub fn replan(&mut self, req: &PlanRequest<T>) -> Result<Plan<T>, PlanError> {
        self.plan_inner(req, true)
    }

    fn plan_inner(&mut self, req: &PlanRequest<T>, warm: bool) -> Result<Plan<T>, PlanError> {
        self.check(req)?;
        let phases = self.phases(req.mode, req.elapsed_s);
        let sched: SampleRegions = (phases, self.stance_weights(req));
        let (swing, stance) = match req.swing {
            Side::Left => (req.left_foot_m, req.right_foot_m),
            Side::Right => (req.right_foot_m, req.left_foot_m),
        };
        let c = |v: f64| T::from_f64(v);
        let reach_x = (
            stance[0] - c(g::MAX_STEP_LENGTH_M),
            stance[0] + c(g::MAX_STEP_LENGTH_M),
        );
        let reach_y = match req.swing {
            Side::Left => (
                stance[1] + c(g::MIN_STEP_WIDTH_M),
                stance[1] + c(g::MAX_STEP_WIDTH_M),
            ),
            Side::Right => (
                stance[1] - c(g::MAX_STEP_WIDTH_M),
                stance[1] - c(g::MIN_STEP_WIDTH_M),
            ),
        };
        let states = [req.state.x.as_array(), req.state.y.as_array()];
        let reaches = [reach_x, reach_y];
        let halves = [c(g::COP_HALF_LENGTH_M), c(g::COP_HALF_WIDTH_M)];
        let inputs: [AxisInput<T>; 2] = core::array::from_fn(|a| AxisInput {
            s0: states[a],
            swing: swing[a],
            stance: stance[a],
            reference: req.step_ref_m[a],
            // Not stepping: p₂ is pinned to where the swing foot already is.
            reach: if req.mode != StepMode::Step {
                (swing[a], swing[a])
            } else {
                reaches[a]
            },
            half: halves[a],
        });
        let mut plan = Plan {
            status: Status::Optimal,
            axis_status: [Status::Optimal; 2],
            footstep_m: [T::ZERO; 2],
            cop_m: [[T::ZERO; N_HORIZON]; 2],
            com_m: [[T::ZERO; N_HORIZON]; 2],
            com_vel_mps: [[T::ZERO; N_HORIZON]; 2],
            phases,
            cop_increment_m: [[T::ZERO; N_HORIZON]; 2],
            decision: [[T::ZERO; N_VAR]; 2],
            iterations: [0; 2],
            objective: [T::ZERO; 2],
        };
        self.last_inputs = Some((inputs, sched));
        for (axis, inp) in inputs.iter().enumerate() {
            let sol = self.solve_axis(axis, inp, &sched, warm);
            let x = match self.formulation {
                Formulation::Paper => sol.x,
                Formulation::Capture => self.capture_to_paper(&sol.x),
            };
            plan.axis_status[axis] = sol.status;
            plan.iterations[axis] = sol.iterations;
            plan.objective[axis] = sol.objective;
            plan.footstep_m[axis] = x[N_HORIZON];
            plan.decision[axis] = x;
            let mut u = [T::ZERO; N_HORIZON];
            u.copy_from_slice(&x[..N_HORIZON]);
            plan.cop_increment_m[axis] = u;
            for k in 0..N_HORIZON {
                // Rows NS·k + (0, 1, 2) of X = Ā s₀ + B̄ u: COM, COM velocity, COP.
                let mut s = [T::ZERO; 3];
                for (r, v) in s.iter_mut().enumerate() {
                    if let (Some(a), Some(b)) =
                        (self.t.abar.get(NS * k + r), self.t.bbar.get(NS * k + r))
                    {
                        *v = dot(a, &inp.s0) + dot(b, &u);
                    }
                }
                plan.com_m[axis][k] = s[0];
                plan.com_vel_mps[axis][k] = s[1];
                plan.cop_m[axis][k] = s[2];
            }
            self.last[axis] = Some(sol);
        }
        plan.status = if plan.axis_status[0] != Status::Optimal {
            plan.axis_status[0]
        } else {
            plan.axis_status[1]
        };
        Ok(plan)
    }

    /// z = P y for the capture form, using P's structure: w₁ = tᵀy, w_k = y_k (k ≥ 2),
    /// u₀ = w₁, u_k = w_{k+1} − w_k, p₂ = y_N.
    fn capture_to_paper(&self, y: &[T; N_VAR]) -> [T; N_VAR] {
        let mut z = [T::ZERO; N_VAR];
        let mut prev = T::ZERO;
        for k in 0..N_HORIZON {
            let w = if k == 0 {
                dot(&self.t.cap_first_row, y)
            } else {
                y[k]
            };
            z[k] = w - prev;
            prev = w;
        }
        z[N_HORIZON] = y[N_HORIZON];
        z
    }

    /// COP bounds of a sample for a phase: (lo, hi, p₂ coefficient), meaning
    /// lo + c·p₂ ≤ c_p ≤ hi + c·p₂. After touchdown the region is λ·p₁ + (1 − λ)·p₂ ± Δ with the
    /// sample's stance weight λ: a Δ-box on the segment between the two feet, inside their
    /// convex hull whatever p₂ turns out to be (conservative like the paper's Z₂, which is the
    /// case λ = ½), and with λ = 0 on the landed foot itself, so a long step buys what the LIPM
    /// says it does.
    fn cop_bounds(inp: &AxisInput<T>, ph: Phase, stance_weight: f64) -> (T, T, T) {
        match ph {
            Phase::DoubleSupport => (
                inp.swing.min(inp.stance) - inp.half,
                inp.swing.max(inp.stance) + inp.half,
                T::ZERO,
            ),
            Phase::SingleSupport => (inp.stance - inp.half, inp.stance + inp.half, T::ZERO),
            Phase::FinalDoubleSupport => {
                let l = T::from_f64(stance_weight);
                (
                    l * inp.stance - inp.half,
                    l * inp.stance + inp.half,
                    T::ONE - l,
                )
            }
        }
    }

    /// The right-hand sides and the p₂ coefficient of every row (the same in both
    /// formulations): c_p,k − c_p,0 ∈ [lo − c_p,0, hi − c_p,0] (plus the rows' p₂ terms) and p₂
    /// within reach.
    fn fill_rows(
        inp: &AxisInput<T>,
        sched: &SampleRegions,
        b: &mut [T; N_CON],
        coef: &mut [T; ROW_REACH],
    ) {
        let cp0 = inp.s0[2];
        let (phases, weights) = sched;
        for (k, (ph, w)) in phases.iter().zip(weights.iter()).enumerate() {
            let (lo, hi, c) = Self::cop_bounds(inp, *ph, *w);
            b[2 * k] = hi - cp0;
            b[2 * k + 1] = cp0 - lo;
            coef[2 * k] = c;
            coef[2 * k + 1] = c;
        }
        b[ROW_REACH] = inp.reach.1;
        b[ROW_REACH + 1] = -inp.reach.0;
    }

    /// The stance foot's weight λ in the COP region of each sample after touchdown. At
    /// touchdown λ₀: for a step being planned 0 (the COP on the landed foot, which catches the
    /// push; the plan places the foot to make that consistent); for a step that has landed
    /// ([`StepMode::Landed`]) the point of the segment p₁p₂ nearest the capture point (the COP
    /// can hold the COM where it is going). λ₀ holds for [`g::LANDING_HOLD_S`] after
    /// touchdown, then moves linearly to ½ (the paper's region, centred between the feet, where
    /// the COM comes to rest) over [`g::SETTLE_S`]. Samples before touchdown get ½ (unused).
    pub fn stance_weights(&self, req: &PlanRequest<T>) -> [f64; N_HORIZON] {
        let mut out = [0.5; N_HORIZON];
        let (since_touchdown, l0) = match req.mode {
            StepMode::NoStep => return out,
            StepMode::Step => (req.elapsed_s.to_f64() - self.schedule.touchdown_s, 0.0),
            StepMode::Landed => (req.elapsed_s.to_f64(), Self::landed_weight(req)),
        };
        for (k, w) in out.iter_mut().enumerate() {
            let after = since_touchdown + (k + 1) as f64 * g::TIMESTEP_S;
            if after >= -PHASE_EPS_S {
                let ramp = if g::SETTLE_S > 0.0 {
                    ((after - g::LANDING_HOLD_S) / g::SETTLE_S).clamp(0.0, 1.0)
                } else if after > g::LANDING_HOLD_S {
                    1.0
                } else {
                    0.0
                };
                *w = l0 + (0.5 - l0) * ramp;
            }
        }
        out
    }

    /// λ of the point of the segment from the stance foot (λ = 1) to the landed foot (λ = 0)
    /// nearest the capture point c + ċ/ω + b(f).
    fn landed_weight(req: &PlanRequest<T>) -> f64 {
        let (landed, stance) = match req.swing {
            Side::Left => (req.left_foot_m, req.right_foot_m),
            Side::Right => (req.right_foot_m, req.left_foot_m),
        };
        let omega = libm::sqrt(g::OMEGA_SQ);
        let xi = |a: &AxisState<T>| {
            a.com_m.to_f64() + a.com_vel_mps.to_f64() / omega + force_offset_m(a.force_n.to_f64())
        };
        let d = [
            landed[0].to_f64() - stance[0].to_f64(),
            landed[1].to_f64() - stance[1].to_f64(),
        ];
        let q = [
            xi(&req.state.x) - stance[0].to_f64(),
            xi(&req.state.y) - stance[1].to_f64(),
        ];
        let len2 = d[0] * d[0] + d[1] * d[1];
        if len2.is_nan() || len2 <= 1e-9 {
            return 0.5;
        }
        let s = ((q[0] * d[0] + q[1] * d[1]) / len2).clamp(0.0, 1.0);
        1.0 - s
    }

    /// f = G_s s₀ + g_p p₁ + g_r p_ref with the given maps.
    fn fill_gradient(
        gs: &[[T; NS]; N_VAR],
        gp: &[T; N_VAR],
        gr: &[T; N_VAR],
        inp: &AxisInput<T>,
        f: &mut [T; N_VAR],
    ) {
        for (i, fi) in f.iter_mut().enumerate() {
            *fi = dot(&gs[i], &inp.s0) + gp[i] * inp.stance + gr[i] * inp.reference;
        }
    }

    /// Fills f, b and the p₂ coefficients of one axis in the active formulation and solves it.
    fn solve_axis(
        &mut self,
        axis: usize,
        inp: &AxisInput<T>,
        sched: &SampleRegions,
        warm: bool,
    ) -> Solution<T, N_VAR, N_CON> {
        let axis = axis.min(1);
        Self::fill_rows(inp, sched, &mut self.b[axis], &mut self.p2_coef[axis]);
        match self.formulation {
            Formulation::Paper => Self::fill_gradient(
                &self.t.grad_state,
                &self.t.grad_stance,
                &self.t.grad_ref,
                inp,
                &mut self.f[axis],
            ),
            Formulation::Capture => Self::fill_gradient(
                &self.t.cap_grad_state,
                &self.t.cap_grad_stance,
                &self.t.cap_grad_ref,
                inp,
                &mut self.f[axis],
            ),
        }
        // The capture form's unconstrained minimiser from its generated maps (O(N) instead of the
        // solver's O(N²)). Not for the paper form: there −H⁻¹f is a difference of numbers ~1e8
        // times larger than itself, and the solver's own J₀J₀ᵀf is the more accurate route.
        let (ms, mp, mr) = &self.t.cap_unc;
        Self::fill_gradient(ms, mp, mr, inp, &mut self.x_unc[axis]);
        let prev = match (&self.last[axis], warm) {
            (Some(s), true) => s.active.clone(),
            _ => Default::default(),
        };
        // Disjoint field borrows: the workspace mutably, the problem data immutably.
        let StepPlanner {
            t,
            solver,
            settings,
            f,
            x_unc,
            b,
            p2_coef,
            formulation,
            ..
        } = self;
        let t: &'static Tables<T> = t;
        let (hessian, inv_chol_cols) = match formulation {
            Formulation::Paper => (&t.hessian, &t.inv_chol_cols),
            Formulation::Capture => (&t.cap_hessian, &t.cap_inv_chol_cols),
        };
        let problem = Problem {
            hessian,
            inv_chol_cols,
            f: &f[axis],
            unconstrained: (*formulation == Formulation::Capture).then_some(&x_unc[axis]),
            hessian_inv: short_directions::<T>(*formulation).then_some(&t.cap_inv),
            rows: AxisRows {
                formulation: *formulation,
                first_row: &t.cap_first_row,
                first_row_times_inv: &t.cap_inv_first_row,
                p2_coef: &p2_coef[axis],
                b: &b[axis],
            },
        };
        solver[axis].solve_warm(&problem, settings, prev.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing() -> PlanRequest<f64> {
        PlanRequest {
            state: LipmState::default(),
            left_foot_m: [0.0, 0.1],
            right_foot_m: [0.0, -0.1],
            swing: Side::Left,
            step_ref_m: [0.0, 0.1],
            mode: StepMode::Step,
            elapsed_s: 0.0,
        }
    }

    #[test]
    fn a_landed_step_is_replanned_with_the_foot_where_it_is() {
        // Left foot landed 0.375 m ahead, 0.3 m to the left of the right foot; the COM between
        // them still moving forward. The plan keeps p₂ on the landed foot, starts with the COP
        // on it and brings the COM to rest at the midpoint.
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.left_foot_m = [0.375, 0.2];
        r.right_foot_m = [0.02, -0.1];
        r.step_ref_m = r.left_foot_m;
        r.state.x = AxisState {
            com_m: 0.19,
            com_vel_mps: 0.3,
            cop_m: 0.3,
            force_n: 0.0,
        };
        r.state.y = AxisState {
            com_m: 0.05,
            com_vel_mps: 0.2,
            cop_m: 0.15,
            force_n: 0.0,
        };
        r.mode = StepMode::Landed;
        let plan = p.plan(&r).unwrap();
        assert_eq!(plan.status, Status::Optimal, "{plan:?}");
        assert!(
            plan.phases
                .iter()
                .all(|ph| *ph == Phase::FinalDoubleSupport)
        );
        for a in 0..2 {
            assert!((plan.footstep_m[a] - r.left_foot_m[a]).abs() < 1e-9);
            let mid = 0.5 * (r.left_foot_m[a] + r.right_foot_m[a]);
            let end = plan.com_m[a][N_HORIZON - 1];
            assert!(
                (end - mid).abs() < 0.02,
                "axis {a}: ends at {end}, midpoint {mid}"
            );
            assert!(plan.com_vel_mps[a][N_HORIZON - 1].abs() < 0.01);
        }
        // Every sample's COP lies in its Δ-box on the segment between the feet, which starts at
        // the point nearest the capture point and ends at the midpoint.
        let w = p.stance_weights(&r);
        let xi = [
            0.19 + 0.3 / libm::sqrt(g::OMEGA_SQ),
            0.05 + 0.2 / libm::sqrt(g::OMEGA_SQ),
        ];
        let (p1, p2) = (r.right_foot_m, r.left_foot_m);
        let d = [p2[0] - p1[0], p2[1] - p1[1]];
        let s = ((xi[0] - p1[0]) * d[0] + (xi[1] - p1[1]) * d[1]) / (d[0] * d[0] + d[1] * d[1]);
        assert!((w[0] - (1.0 - s)).abs() < 1e-12, "{} vs {}", w[0], 1.0 - s);
        assert_eq!(w[N_HORIZON - 1], 0.5);
        let half = [g::COP_HALF_LENGTH_M, g::COP_HALF_WIDTH_M];
        for k in 0..N_HORIZON {
            for a in 0..2 {
                let centre = w[k] * p1[a] + (1.0 - w[k]) * p2[a];
                let cop = plan.cop_m[a][k];
                assert!(
                    (cop - centre).abs() <= half[a] + 1e-9,
                    "k {k} axis {a}: {cop}"
                );
            }
        }
        // Elapsed past the horizon is refused.
        r.elapsed_s = 10.0;
        assert_eq!(p.plan(&r), Err(PlanError::ElapsedOutOfRange));
    }

    #[test]
    fn non_finite_inputs_are_refused_by_field() {
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.state.x.com_vel_mps = f64::NAN;
        assert_eq!(p.plan(&r), Err(PlanError::NonFinite(Field::State)));
        let mut r = standing();
        r.state.y.force_n = f64::INFINITY;
        assert_eq!(p.plan(&r), Err(PlanError::NonFinite(Field::State)));
        let mut r = standing();
        r.left_foot_m[0] = f64::NAN;
        assert_eq!(p.plan(&r), Err(PlanError::NonFinite(Field::LeftFoot)));
        let mut r = standing();
        r.right_foot_m[1] = f64::NEG_INFINITY;
        assert_eq!(p.plan(&r), Err(PlanError::NonFinite(Field::RightFoot)));
        let mut r = standing();
        r.step_ref_m[1] = f64::NAN;
        assert_eq!(p.plan(&r), Err(PlanError::NonFinite(Field::StepRef)));
        let mut r = standing();
        r.elapsed_s = f64::NAN;
        assert_eq!(p.plan(&r), Err(PlanError::NonFinite(Field::Elapsed)));
        // A refused request leaves no solution behind.
        assert!(p.last_solution(0).is_none());
    }

    #[test]
    fn inconsistent_feet_and_times_are_refused() {
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.left_foot_m = [0.0, -0.1];
        r.right_foot_m = [0.0, 0.1];
        assert_eq!(p.plan(&r), Err(PlanError::FeetCrossed));
        let mut r = standing();
        r.left_foot_m = [0.0, 0.6];
        assert_eq!(p.plan(&r), Err(PlanError::FeetOutOfReach));
        let mut r = standing();
        r.left_foot_m = [g::MAX_STEP_LENGTH_M + 0.1, 0.1];
        assert_eq!(p.plan(&r), Err(PlanError::FeetOutOfReach));
        let mut r = standing();
        r.elapsed_s = -0.01;
        assert_eq!(p.plan(&r), Err(PlanError::ElapsedOutOfRange));
        let mut r = standing();
        r.elapsed_s = 10.0;
        assert_eq!(p.plan(&r), Err(PlanError::ElapsedOutOfRange));
        // Elapsed time is irrelevant when not stepping.
        r.mode = StepMode::NoStep;
        assert!(p.plan(&r).is_ok());
    }

    #[test]
    fn phase_schedule_follows_the_configured_step_and_shifts_with_elapsed_time() {
        let p = StepPlanner::<f64>::new();
        let ph = p.phases(StepMode::Step, 0.0);
        let s = StepSchedule::CONFIGURED;
        // Samples k = 1..N at t = kT: DS up to and including liftoff, SS strictly between, then
        // final DS from touchdown.
        for (i, got) in ph.iter().enumerate() {
            let t = (i + 1) as f64 * g::TIMESTEP_S;
            let want = if t <= s.liftoff_s + 1e-9 {
                Phase::DoubleSupport
            } else if t < s.touchdown_s - 1e-9 {
                Phase::SingleSupport
            } else {
                Phase::FinalDoubleSupport
            };
            assert_eq!(*got, want, "sample at {t} s");
        }
        // Replanning one timestep into the step shifts the schedule by one sample.
        let later = p.phases(StepMode::Step, g::TIMESTEP_S);
        assert_eq!(&later[..N_HORIZON - 1], &ph[1..]);
        // Another schedule: lift-off at 0.1 s, touchdown at 0.5 s: samples 0.2 and 0.4 s are
        // single support, 0.6 s onwards final double support.
        let mut q = StepPlanner::<f64>::new();
        q.set_schedule(StepSchedule {
            liftoff_s: 0.1,
            touchdown_s: 0.5,
        })
        .unwrap();
        let ph = q.phases(StepMode::Step, 0.0);
        assert_eq!(ph[0], Phase::SingleSupport);
        assert_eq!(ph[1], Phase::SingleSupport);
        assert_eq!(ph[2], Phase::FinalDoubleSupport);
        assert!(
            p.phases(StepMode::NoStep, 0.3)
                .iter()
                .all(|p| *p == Phase::DoubleSupport)
        );
        // Unusable schedules are refused.
        for (l, t) in [(0.3, 0.2), (-0.1, 0.4), (0.2, 10.0), (f64::NAN, 0.5)] {
            let bad = StepSchedule {
                liftoff_s: l,
                touchdown_s: t,
            };
            assert_eq!(q.set_schedule(bad), Err(PlanError::BadSchedule), "{l} {t}");
        }
    }

    #[test]
    fn replanning_mid_step_warm_starts_and_agrees_with_a_cold_plan() {
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.state.x.com_vel_mps = 0.2;
        let first = p.plan(&r).unwrap();
        assert_eq!(first.status, Status::Optimal);
        // One balance tick later the same request, warm-started, needs few iterations.
        let again = p.replan(&r).unwrap();
        assert_eq!(again.status, Status::Optimal);
        assert!(again.iterations[0] <= first.iterations[0]);
        for axis in 0..2 {
            assert!((again.footstep_m[axis] - first.footstep_m[axis]).abs() < 1e-9);
        }
        // Mid-step replanning from the planned state at t = 2T gives a consistent footstep.
        r.elapsed_s = 2.0 * g::TIMESTEP_S;
        r.state.x = AxisState {
            com_m: first.com_m[0][1],
            com_vel_mps: first.com_vel_mps[0][1],
            cop_m: first.cop_m[0][1],
            force_n: 0.0,
        };
        r.state.y = AxisState {
            com_m: first.com_m[1][1],
            com_vel_mps: first.com_vel_mps[1][1],
            cop_m: first.cop_m[1][1],
            force_n: 0.0,
        };
        let mid = p.replan(&r).unwrap();
        let cold = StepPlanner::<f64>::new().plan(&r).unwrap();
        assert_eq!(mid.status, Status::Optimal);
        for axis in 0..2 {
            assert!((mid.footstep_m[axis] - cold.footstep_m[axis]).abs() < 1e-9);
            // Re-solving from the planned state nearly reproduces the plan; not exactly, because the
            // receding horizon now ends 2T later (measured: 2.3 cm on a 15 cm step).
            assert!(
                (mid.footstep_m[axis] - first.footstep_m[axis]).abs() < 0.03,
                "axis {axis}: {} vs {}",
                mid.footstep_m[axis],
                first.footstep_m[axis]
            );
        }
    }

    #[test]
    fn plans_are_finite_in_f32_too() {
        let mut p = StepPlanner::<f32>::new();
        let r = PlanRequest {
            state: LipmState::default(),
            left_foot_m: [0.0f32, 0.1],
            right_foot_m: [0.0, -0.1],
            swing: Side::Right,
            step_ref_m: [0.0, -0.1],
            mode: StepMode::Step,
            elapsed_s: 0.0,
        };
        let plan = p.plan(&r).unwrap();
        assert!(plan.cop_m.iter().flatten().all(|v| v.is_finite()));
        assert!(
            plan.footstep_m[1] <= 0.1 - g::MIN_STEP_WIDTH_M as f32 + 1e-5,
            "right foot lands on the right: {}",
            plan.footstep_m[1]
        );
    }
}
