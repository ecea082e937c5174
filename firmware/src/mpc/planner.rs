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
//! down on contact, possibly early), so the COP the plan asks for at those instants is available.
//! Two more rows bound the step to the request's [`StepRegion`], a box: for a side step, in x
//! |p₂ − p₁| ≤ L and in y the swing foot lands on its own side, w_min ≤ ±(p₂ − p₁) ≤ w_max; for a
//! cross-over step it lands at least the clearance c in front of or behind the stance foot, and
//! in y anywhere from the cross-over reach past the stance foot to w_max on its own side. (The
//! legs' whole reach is the union of the three boxes, which is not convex: the controller solves
//! a plan per region.) In [`StepMode::NoStep`] every sample is phase 0 and p₂ is pinned to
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
/// The most footsteps of lookahead a planner is built for (M = 1 and M = 2 have tables).
pub const MAX_STEPS: usize = 2;
/// QP variables per axis with one footstep of lookahead: N COP increments + 1 footstep.
pub const N_VAR: usize = g::m1::N_VAR_AXIS;
/// QP rows per axis with one footstep: two COP bounds per sample and two reach bounds per
/// footstep.
pub const N_CON: usize = 2 * N_VAR;
/// QP variables per axis with two footsteps of lookahead.
pub const N_VAR2: usize = g::m2::N_VAR_AXIS;
/// QP rows per axis with two footsteps.
pub const N_CON2: usize = 2 * N_VAR2;
/// Row index of the first reach bound.
pub const ROW_REACH: usize = 2 * g::N_HORIZON;

const NS: usize = g::N_STATE;
/// Tolerance when classifying a sample time against a phase boundary (s).
const PHASE_EPS_S: f64 = 1e-6;

/// One axis' QP data as built for the last plan: (f, A, b) with A z ≤ b.
pub type AxisQp<'a, T, const V: usize = N_VAR, const C: usize = N_CON> =
    (&'a [T; V], &'a [[T; V]; C], &'a [T; C]);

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

/// Where a step's footstep may land relative to the stance foot p₁. Each region is a box in
/// (x, y), so each is a convex QP; the legs' reach is their union, which is not convex (the swing
/// foot passes the stance leg in front of it or behind it, never through it), so the controller
/// solves one plan per region and keeps the cheapest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepRegion {
    /// On the swing foot's own side (the paper's): |p₂x − p₁x| ≤ L and
    /// w_min ≤ ±(p₂y − p₁y) ≤ w_max.
    #[default]
    Side,
    /// A cross-over step in front of the stance foot: c ≤ p₂x − p₁x ≤ L, with c =
    /// [`g::CROSS_CLEARANCE_M`] (the soles never overlap, the swing leg passes in front), and
    /// laterally from [`g::MAX_CROSS_WIDTH_M`] past the stance foot, on its side, to w_max on
    /// the swing foot's own side.
    CrossFront,
    /// A cross-over step behind the stance foot: −L ≤ p₂x − p₁x ≤ −c, laterally as
    /// [`StepRegion::CrossFront`].
    CrossBehind,
}

impl StepRegion {
    /// Whether the footstep may land on the stance foot's side (a cross-over step).
    pub const fn crosses(self) -> bool {
        !matches!(self, StepRegion::Side)
    }
}

/// Phase of a horizon sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// Initial double support (weight shift).
    #[default]
    DoubleSupport,
    /// Single support on the stance foot.
    SingleSupport,
    /// Two-step plans: from the first touchdown to the second lift-off, the weight moving onto
    /// the landed foot p₂.
    StepDoubleSupport,
    /// Two-step plans: single support on p₂ while the other foot swings to p₃.
    SecondSingleSupport,
    /// Double support after the last planned touchdown.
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
    /// A two-step plan's second step: it begins at the first touchdown and takes the same weight
    /// shift and swing times as the first, (lift-off, touchdown) on the first step's clock (s).
    pub fn second_step(&self) -> (f64, f64) {
        let lift = self.touchdown_s + self.liftoff_s;
        (lift, lift + (self.touchdown_s - self.liftoff_s))
    }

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
    /// Where the footstep may land ([`StepMode::Step`] only; the second footstep of a two-step
    /// plan lands on its own side of the first).
    pub region: StepRegion,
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

/// Largest magnitude the planner takes for any request value (m, m/s, N, s): far beyond
/// anything a robot measures, and far below where the QP's products overflow (the fuzz target
/// `planner` found a finite 3e307 COP that made the linear term infinite).
pub const MAX_REQUEST_VALUE: f64 = 1e5;

/// A request the planner refuses to solve on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlanError {
    /// A value is NaN or infinite.
    NonFinite(Field),
    /// A finite value beyond ±[`MAX_REQUEST_VALUE`].
    TooLarge(Field),
    /// The left foot is not to the left of the right foot and the two are less than a foot
    /// length apart fore and aft: the soles would overlap (feet crossed fore and aft, after a
    /// cross-over step, are a stance).
    FeetCrossed,
    /// The feet are further apart than a step can reach, so the step limits cannot describe them.
    FeetOutOfReach,
    /// The footstep region (relative to the stance foot) lies beyond one swing's travel
    /// ([`g::MAX_SWING_TRAVEL_M`]) from where the swing foot stands: no footstep is both.
    RegionOutOfReach,
    /// `elapsed_s` is negative or past touchdown.
    ElapsedOutOfRange,
    /// A [`StepSchedule`] that is not increasing or does not end inside the horizon.
    BadSchedule,
    /// A two-step planner was asked for a [`StepMode::NoStep`] or [`StepMode::Landed`] plan:
    /// those have no footstep to look ahead to (pinning both footsteps leaves the f32 solve a
    /// full active set of nearly dependent rows); the one-step planner makes them.
    NothingToLookAhead,
}

/// A PR-MPC plan (`V` = N + M QP variables per axis).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plan<T, const V: usize = N_VAR> {
    /// Optimal if both axes solved to optimality, else the first axis' failure.
    pub status: Status,
    /// Per-axis solver status (x, y).
    pub axis_status: [Status; 2],
    /// The next footstep p₂ (x, y) (m).
    pub footstep_m: [T; 2],
    /// Two-step plans: the footstep after it, p₃ (x, y) (m), where the foot that is the stance
    /// foot now lands; `None` with one footstep of lookahead.
    pub second_footstep_m: Option<[T; 2]>,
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
    /// The QP solution in the paper's variables z = (u₀ … u_{N−1}, p₂ …), per axis.
    pub decision: [[T; V]; 2],
    /// Solver iterations, per axis.
    pub iterations: [usize; 2],
    /// Objective value per axis (without constant terms).
    pub objective: [T; 2],
    /// Eq. 15's value per axis, constant terms included, from the rollout: what a plan costs,
    /// comparable between plans whose stance foot, footstep region or schedule differ (the
    /// constant terms depend on the stance foot and the references).
    pub cost: [T; 2],
}

/// Eq. 15's value of one axis' rollout: Σ_k ½w₁(C_goal − C_k)² + ½w₂Ċ_k² + ½w₃u_k² over the
/// horizon, plus ½w₄,ⱼ(p_ref,j − p_j)² per footstep, with C_goal the midpoint of the last two
/// feet of (p₁, p₂ …).
fn rollout_cost<T: Real>(
    com: &[T; N_HORIZON],
    com_vel: &[T; N_HORIZON],
    u: &[T; N_HORIZON],
    stance: T,
    footsteps: &[T],
    reference: &[T; MAX_STEPS],
) -> T {
    let half = T::from_f64(0.5);
    let w = |v: f64| T::from_f64(0.5 * v);
    let last = footsteps.last().copied().unwrap_or(stance);
    let before = match footsteps.len() {
        0 | 1 => stance,
        n => footsteps[n - 2],
    };
    let goal = half * (before + last);
    let mut j = T::ZERO;
    for k in 0..N_HORIZON {
        let d = goal - com[k];
        j += w(g::W1) * d * d + w(g::W2) * com_vel[k] * com_vel[k] + w(g::W3) * u[k] * u[k];
    }
    for (i, (p, r)) in footsteps.iter().zip(reference).enumerate() {
        let weight = if i == 0 { g::W4 } else { g::W4_SECOND };
        let d = *r - *p;
        j += w(weight) * d * d;
    }
    j
}

/// The planner's constant tables for one lookahead (`V` = N + M variables per axis) in one
/// precision: codegen's matrices, cast and derived (H⁻¹, its first row, transposed factors) at
/// compile time into `static`s ([`TABLES_F64`], [`TABLES2_F64`], [`TABLES_F32`],
/// [`TABLES2_F32`]), so they live in flash and cost the planner no RAM and no start-up work.
/// Reference maps have a column per footstep ([`MAX_STEPS`]; unused columns are zero).
#[derive(Debug)]
pub struct Tables<T, const V: usize> {
    hessian: [[T; V]; V],
    inv_chol_cols: [[T; V]; V],
    grad_state: [[T; NS]; V],
    grad_stance: [T; V],
    grad_ref: [[T; MAX_STEPS]; V],
    cap_hessian: [[T; V]; V],
    cap_inv_chol_cols: [[T; V]; V],
    cap_grad_state: [[T; NS]; V],
    cap_grad_stance: [T; V],
    cap_grad_ref: [[T; MAX_STEPS]; V],
    cap_first_row: [T; V],
    /// H_y⁻¹ (symmetric) and H_y⁻¹t, for the solver's short step directions.
    cap_inv: [[T; V]; V],
    cap_inv_first_row: [T; V],
    /// Capture form's unconstrained-minimiser maps: −H_y⁻¹f_y = M_s s₀ + m_p p₁ + M_r p_ref.
    cap_unc: ([[T; NS]; V], [T; V], [[T; MAX_STEPS]; V]),
}

/// The prediction matrices Ā, B̄ (eq. 12) in one precision, shared by every lookahead.
#[derive(Debug)]
pub struct Prediction<T> {
    abar: [[T; NS]; NS * N_HORIZON],
    bbar: [[T; N_HORIZON]; NS * N_HORIZON],
}

/// A float type the planner runs in: its [`Prediction`] and a [`Tables`] set per lookahead, all
/// `static`s.
pub trait PlannerFloat: Real + Lookahead<N_VAR> + Lookahead<N_VAR2> {
    /// Ā and B̄ in this precision.
    fn prediction() -> &'static Prediction<Self>;
}

/// The tables of the lookahead with `V` variables per axis, in this precision.
pub trait Lookahead<const V: usize>: Real {
    /// The `static` tables.
    fn tables() -> &'static Tables<Self, V>;
}

impl PlannerFloat for f64 {
    fn prediction() -> &'static Prediction<f64> {
        &PREDICTION_F64
    }
}
impl PlannerFloat for f32 {
    fn prediction() -> &'static Prediction<f32> {
        &PREDICTION_F32
    }
}
impl Lookahead<N_VAR> for f64 {
    fn tables() -> &'static Tables<f64, N_VAR> {
        &TABLES_F64
    }
}
impl Lookahead<N_VAR2> for f64 {
    fn tables() -> &'static Tables<f64, N_VAR2> {
        &TABLES2_F64
    }
}
impl Lookahead<N_VAR> for f32 {
    fn tables() -> &'static Tables<f32, N_VAR> {
        &TABLES_F32
    }
}
impl Lookahead<N_VAR2> for f32 {
    fn tables() -> &'static Tables<f32, N_VAR2> {
        &TABLES2_F32
    }
}

/// The step planner with `V` = N + M QP variables per axis (`C` = 2V rows): a reference to its
/// constant [`Tables`], and one QP workspace per axis. Statically sized; construct once (e.g. in
/// a `static`) and call [`StepPlanner::plan`]. `StepPlanner<T>` plans one footstep ahead (the
/// paper's M = 1); [`StepPlanner2`] two.
#[derive(Debug, Clone)]
pub struct StepPlanner<T: Real, const V: usize = N_VAR, const C: usize = N_CON> {
    /// The constant tables (in flash: `static`s built at compile time).
    t: &'static Tables<T, V>,
    pred: &'static Prediction<T>,
    formulation: Formulation,
    settings: Settings<T>,
    schedule: StepSchedule,
    solver: [DualActiveSet<T, V, C>; 2],
    /// The QP of each axis as solved: gradient (in the active formulation's variables), the
    /// right-hand sides and the footstep coefficients of each sample's COP rows (the only part
    /// of the rows that changes per tick).
    f: [[T; V]; 2],
    x_unc: [[T; V]; 2],
    b: [[T; C]; 2],
    step_coef: [StepCoefficients<T>; 2],
    /// The inputs of the last plan, to rebuild its paper-form QP on demand.
    last_inputs: Option<([AxisInput<T>; 2], SampleRegions)>,
    last: [Option<Solution<T, V, C>>; 2],
}

/// A planner with two footsteps of lookahead (M = 2).
pub type StepPlanner2<T> = StepPlanner<T, N_VAR2, N_CON2>;

/// Per COP row, the coefficient of each footstep in the row's region centre.
pub type StepCoefficients<T> = [[T; MAX_STEPS]; ROW_REACH];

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
const fn capture_inverse<const V: usize>(j: &[[f64; V]; V]) -> [[f64; V]; V] {
    let mut w = [[0.0; V]; V];
    let mut i = 0;
    while i < V {
        let mut k = 0;
        while k < V {
            w[i][k] = const_dot(&j[i], &j[k]);
            k += 1;
        }
        i += 1;
    }
    w
}

const fn const_transpose<const V: usize>(m: &[[f64; V]; V]) -> [[f64; V]; V] {
    let mut out = [[0.0; V]; V];
    let mut i = 0;
    while i < V {
        let mut j = 0;
        while j < V {
            out[j][i] = m[i][j];
            j += 1;
        }
        i += 1;
    }
    out
}

/// A generated reference map (one column per footstep of its lookahead) widened to
/// [`MAX_STEPS`] columns, the missing ones zero.
const fn ref_columns<const V: usize, const M: usize>(m: &[[f64; M]; V]) -> [[f64; MAX_STEPS]; V] {
    let mut out = [[0.0; MAX_STEPS]; V];
    let mut i = 0;
    while i < V {
        let mut j = 0;
        while j < M {
            out[i][j] = m[i][j];
            j += 1;
        }
        i += 1;
    }
    out
}

/// The f64 [`Tables`] of one generated lookahead module.
macro_rules! f64_tables {
    ($m:ident) => {{
        let w = capture_inverse(&g::$m::CAPTURE_INV_CHOL);
        let mut first = [0.0; g::$m::N_VAR_AXIS];
        let mut i = 0;
        while i < g::$m::N_VAR_AXIS {
            first[i] = const_dot(&w[i], &g::$m::CAPTURE_FIRST_COP_ROW);
            i += 1;
        }
        Tables {
            hessian: g::$m::HESSIAN,
            inv_chol_cols: const_transpose(&g::$m::HESSIAN_INV_CHOL),
            grad_state: g::$m::GRAD_STATE,
            grad_stance: g::$m::GRAD_STANCE,
            grad_ref: ref_columns(&g::$m::GRAD_REF),
            cap_hessian: g::$m::CAPTURE_HESSIAN,
            cap_inv_chol_cols: const_transpose(&g::$m::CAPTURE_INV_CHOL),
            cap_grad_state: g::$m::CAPTURE_GRAD_STATE,
            cap_grad_stance: g::$m::CAPTURE_GRAD_STANCE,
            cap_grad_ref: ref_columns(&g::$m::CAPTURE_GRAD_REF),
            cap_first_row: g::$m::CAPTURE_FIRST_COP_ROW,
            cap_inv: w,
            cap_inv_first_row: first,
            cap_unc: (
                g::$m::CAPTURE_UNC_STATE,
                g::$m::CAPTURE_UNC_STANCE,
                ref_columns(&g::$m::CAPTURE_UNC_REF),
            ),
        }
    }};
}

/// The f64 tables, one footstep of lookahead, in flash.
pub static TABLES_F64: Tables<f64, N_VAR> = f64_tables!(m1);
/// The f64 tables, two footsteps of lookahead, in flash.
pub static TABLES2_F64: Tables<f64, N_VAR2> = f64_tables!(m2);
/// Ā and B̄ in f64, in flash.
pub static PREDICTION_F64: Prediction<f64> = Prediction {
    abar: g::A_BAR,
    bbar: g::B_BAR,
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

/// The f32 tables of an f64 set: each value the f64 table's, rounded once.
const fn f32_tables<const V: usize>(t: &Tables<f64, V>) -> Tables<f32, V> {
    Tables {
        hessian: f32_matrix(&t.hessian),
        inv_chol_cols: f32_matrix(&t.inv_chol_cols),
        grad_state: f32_matrix(&t.grad_state),
        grad_stance: f32_vector(&t.grad_stance),
        grad_ref: f32_matrix(&t.grad_ref),
        cap_hessian: f32_matrix(&t.cap_hessian),
        cap_inv_chol_cols: f32_matrix(&t.cap_inv_chol_cols),
        cap_grad_state: f32_matrix(&t.cap_grad_state),
        cap_grad_stance: f32_vector(&t.cap_grad_stance),
        cap_grad_ref: f32_matrix(&t.cap_grad_ref),
        cap_first_row: f32_vector(&t.cap_first_row),
        cap_inv: f32_matrix(&t.cap_inv),
        cap_inv_first_row: f32_vector(&t.cap_inv_first_row),
        cap_unc: (
            f32_matrix(&t.cap_unc.0),
            f32_vector(&t.cap_unc.1),
            f32_matrix(&t.cap_unc.2),
        ),
    }
}

/// The f32 tables, one footstep of lookahead, in flash.
pub static TABLES_F32: Tables<f32, N_VAR> = f32_tables(&TABLES_F64);
/// The f32 tables, two footsteps of lookahead, in flash.
pub static TABLES2_F32: Tables<f32, N_VAR2> = f32_tables(&TABLES2_F64);
/// Ā and B̄ in f32, in flash.
pub static PREDICTION_F32: Prediction<f32> = Prediction {
    abar: f32_matrix(&PREDICTION_F64.abar),
    bbar: f32_matrix(&PREDICTION_F64.bbar),
};

/// +1 for the upper-bound row of a pair (even index), −1 for the lower one.
fn row_sign<T: Real>(i: usize) -> T {
    if i.is_multiple_of(2) { T::ONE } else { -T::ONE }
}

/// One axis' QP rows, structured. With w_k the COP displacement at sample k+1 and p_j the
/// footsteps (variable N + j), COP row 2k is w_k − Σ_j c_2k,j p_j ≤ b_2k and row 2k+1 is
/// −(w_k − Σ_j c_2k+1,j p_j) ≤ b_2k+1 (c the rows' footstep coefficients: the weight of a
/// planned foot in the centre of the sample's region); reach rows 2N + 2j and 2N + 2j + 1 bound
/// ±d_j, the step d₀ = p₂ (the stance foot's position is in b) and d_j = p_{j+2} − p_{j+1} for the
/// steps after it. In the paper form w_k = Σ_{j≤k} u_j; in the capture form w₀ = tᵀy and
/// w_k = y_k. A violation scan is O(N·M) and a normal in the J basis O(N) (O(N²) for the
/// capture form's first row and for the paper form's cumulative sums).
#[derive(Debug, Clone, Copy)]
pub struct AxisRows<'a, T, const V: usize = N_VAR, const C: usize = N_CON> {
    /// The variables the rows are written in.
    pub formulation: Formulation,
    /// Capture form: w₀ = tᵀy.
    pub first_row: &'a [T; V],
    /// Capture form: H_y⁻¹t, so that [`Constraints::minus_inv_times`] on the dense first row is
    /// O(N) (it must then be called with H_y⁻¹, as the solver does).
    pub first_row_times_inv: &'a [T; V],
    /// c_i,j per COP row i and footstep j.
    pub step_coef: &'a StepCoefficients<T>,
    /// Right-hand sides.
    pub b: &'a [T; C],
}

/// What one constraint row constrains (before its sign).
#[derive(Debug, Clone, Copy)]
enum RowKind {
    /// w_k − Σ_j c_j p_j, for sample index k.
    Cop(usize),
    /// d_j: footstep j minus the one before it (the stance foot, a constant, for j = 0).
    Reach(usize),
}

impl<T: Real, const V: usize, const C: usize> AxisRows<'_, T, V, C> {
    /// Footsteps M.
    const STEPS: usize = V - N_HORIZON;

    fn kind(i: usize) -> RowKind {
        if i >= ROW_REACH {
            RowKind::Reach(((i - ROW_REACH) / 2).min(Self::STEPS - 1))
        } else {
            RowKind::Cop((i / 2).min(N_HORIZON - 1))
        }
    }

    /// w_k(x) for every sample.
    fn cop_displacements(&self, x: &[T; V]) -> [T; N_HORIZON] {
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

    /// Row i's footstep coefficients (zero for a reach row).
    #[inline(always)]
    fn coefs(&self, i: usize) -> [T; MAX_STEPS] {
        self.step_coef
            .get(i)
            .copied()
            .unwrap_or([T::ZERO; MAX_STEPS])
    }

    /// Σ_j c_j p_j (the lookahead is a constant: one or two products).
    #[inline(always)]
    fn step_sum(c: &[T; MAX_STEPS], x: &[T; V]) -> T {
        let mut s = c[0] * x[N_HORIZON];
        if Self::STEPS >= 2 {
            s += c[1] * x[N_HORIZON + 1];
        }
        s
    }

    /// Σ_j c_i,j p_j for COP row i.
    #[inline(always)]
    fn step_part(&self, i: usize, x: &[T; V]) -> T {
        Self::step_sum(&self.coefs(i), x)
    }

    /// d_j(x).
    fn step_length(x: &[T; V], j: usize) -> T {
        if j == 0 {
            x[N_HORIZON]
        } else {
            x[N_HORIZON + j] - x[N_HORIZON + j - 1]
        }
    }

    /// Row i's unsigned functional of x (w_k − Σ c p, or d_j).
    fn functional(&self, i: usize, x: &[T; V]) -> T {
        match Self::kind(i) {
            RowKind::Reach(j) => Self::step_length(x, j),
            RowKind::Cop(k) => {
                let wk = match self.formulation {
                    Formulation::Paper => x.iter().take(k + 1).fold(T::ZERO, |a, v| a + *v),
                    Formulation::Capture if k == 0 => dot(self.first_row, x),
                    Formulation::Capture => x[k],
                };
                wk - self.step_part(i, x)
            }
        }
    }
}

impl<T: Real, const V: usize, const C: usize> Constraints<T, V, C> for AxisRows<'_, T, V, C> {
    fn violations(&self, x: &[T; V], out: &mut [T; C]) {
        let w = self.cop_displacements(x);
        for k in 0..N_HORIZON {
            out[2 * k] = w[k] - self.step_part(2 * k, x) - self.b[2 * k];
            out[2 * k + 1] = self.step_part(2 * k + 1, x) - w[k] - self.b[2 * k + 1];
        }
        for j in 0..Self::STEPS {
            let d = Self::step_length(x, j);
            out[ROW_REACH + 2 * j] = d - self.b[ROW_REACH + 2 * j];
            out[ROW_REACH + 2 * j + 1] = -d - self.b[ROW_REACH + 2 * j + 1];
        }
    }

    fn most_violated(
        &self,
        x: &[T; V],
        active: &[bool; C],
        tol: T,
        _scratch: &mut [T; C],
    ) -> Option<(usize, T)> {
        // One pass: per sample w_k against both of its bounds, then the reach rows.
        let w = self.cop_displacements(x);
        let mut worst = None;
        let mut worst_v = tol;
        let mut consider = |i: usize, v: T| {
            if v > worst_v && !active[i] {
                worst_v = v;
                worst = Some(i);
            }
        };
        for k in 0..N_HORIZON {
            consider(2 * k, w[k] - self.step_part(2 * k, x) - self.b[2 * k]);
            consider(
                2 * k + 1,
                self.step_part(2 * k + 1, x) - w[k] - self.b[2 * k + 1],
            );
        }
        for j in 0..Self::STEPS {
            let d = Self::step_length(x, j);
            consider(ROW_REACH + 2 * j, d - self.b[ROW_REACH + 2 * j]);
            consider(ROW_REACH + 2 * j + 1, -d - self.b[ROW_REACH + 2 * j + 1]);
        }
        worst.map(|i| (i, worst_v))
    }

    fn row_dot(&self, i: usize, x: &[T; V]) -> T {
        row_sign::<T>(i) * self.functional(i, x)
    }

    fn normal_in_basis(&self, i: usize, cols: &[[T; V]], d: &mut [T]) {
        // The row's shape is decided once, not per column.
        let neg = -row_sign::<T>(i);
        let pairs = d.iter_mut().zip(cols.iter());
        let k = match Self::kind(i) {
            RowKind::Reach(j) => {
                pairs.for_each(|(dk, col)| *dk = neg * Self::step_length(col, j));
                return;
            }
            RowKind::Cop(k) => k,
        };
        let c = self.coefs(i);
        match self.formulation {
            Formulation::Capture if k == 0 => pairs.for_each(|(dk, col)| {
                *dk = neg * (dot(self.first_row, col) - Self::step_sum(&c, col))
            }),
            Formulation::Capture => {
                pairs.for_each(|(dk, col)| *dk = neg * (col[k] - Self::step_sum(&c, col)))
            }
            Formulation::Paper => pairs.for_each(|(dk, col)| {
                let wk = col.iter().take(k + 1).fold(T::ZERO, |a, v| a + *v);
                *dk = neg * (wk - Self::step_sum(&c, col));
            }),
        }
    }

    fn minus_inv_times(&self, i: usize, cols: &[[T; V]; V], out: &mut [T; V]) {
        fn add<T: Real, const V: usize>(acc: &mut [T; V], v: &[T; V], c: T) {
            for (a, x) in acc.iter_mut().zip(v.iter()) {
                *a += c * *x;
            }
        }
        // H⁻¹n for the row's normal n (H⁻¹ symmetric: a combination of its rows).
        let sign = row_sign::<T>(i);
        let mut acc = [T::ZERO; V];
        match Self::kind(i) {
            RowKind::Reach(j) => {
                add(&mut acc, &cols[N_HORIZON + j], T::ONE);
                if j > 0 {
                    add(&mut acc, &cols[N_HORIZON + j - 1], -T::ONE);
                }
            }
            RowKind::Cop(k) => {
                match self.formulation {
                    Formulation::Paper => cols
                        .iter()
                        .take(k + 1)
                        .for_each(|c| add(&mut acc, c, T::ONE)),
                    Formulation::Capture if k == 0 => {
                        add(&mut acc, self.first_row_times_inv, T::ONE)
                    }
                    Formulation::Capture => add(&mut acc, &cols[k], T::ONE),
                }
                let c = self
                    .step_coef
                    .get(i)
                    .copied()
                    .unwrap_or([T::ZERO; MAX_STEPS]);
                for (j, cj) in c.iter().enumerate().take(Self::STEPS) {
                    if *cj != T::ZERO {
                        add(&mut acc, &cols[N_HORIZON + j], -*cj);
                    }
                }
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
        all_finite(self.b) && all_finite(self.step_coef.as_flattened())
    }
}

/// One axis' QP in the paper's variables, dense: minimise ½zᵀHz + fᵀz s.t. A z ≤ b.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperQp<T, const V: usize = N_VAR, const C: usize = N_CON> {
    /// Linear term.
    pub f: [T; V],
    /// Constraint matrix.
    pub a: [[T; V]; C],
    /// Right-hand side.
    pub b: [T; C],
}

/// The variables the planner's QP is solved in. Both describe the same QP (same minimiser, same
/// constraint rows in the same order, same multipliers); they differ in conditioning.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Formulation {
    /// The paper's z = (u₀ … u_{N−1}, p₂ …). cond(H) ≈ 1.7e8 (ZOH, M = 1; 1.2e9 for M = 2): fine
    /// in f64, not in f32.
    Paper,
    /// The capture-point variables y = (ξ̃_N, w₂ … w_N, p₂ …) of `codegen::condense::CaptureForm`:
    /// the LIPM's unstable mode isolated in one coordinate, cond(H_y) ≈ 26 (84 for M = 2), and
    /// the COP rows sparse (bounds on w₂ … w_N, one dense row for w₁).
    #[default]
    Capture,
}

impl<T: PlannerFloat + Lookahead<V>, const V: usize, const C: usize> Default
    for StepPlanner<T, V, C>
{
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
    /// Per footstep its reference (eq. 15's p_ref).
    reference: [T; MAX_STEPS],
    /// Per footstep bounds on its step d_j: (lower, upper).
    reach: [(T, T); MAX_STEPS],
    half: T,
    /// The final double support is between two planned footsteps (a two-step plan), not between
    /// the stance foot and the first footstep.
    final_between_footsteps: bool,
}

/// Per sample: its phase and, after the last touchdown, the weight λ of the foot that was
/// standing before it in the COP region λ·p_prev + (1 − λ)·p_last ± Δ (see
/// [`StepPlanner::stance_weights`]).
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

impl<T: PlannerFloat + Lookahead<V>, const V: usize, const C: usize> StepPlanner<T, V, C> {
    /// Footsteps of lookahead M.
    pub const STEPS: usize = V - N_HORIZON;
    /// The shape is one the rows describe: 1 ≤ M ≤ [`MAX_STEPS`], two rows per variable.
    const SHAPE_OK: () = assert!(V > N_HORIZON && V - N_HORIZON <= MAX_STEPS && C == 2 * V);

    /// A planner over the generated constants, with the configured iteration cap.
    pub fn new() -> Self {
        let () = Self::SHAPE_OK;
        let settings = Settings {
            max_iterations: g::QP_MAX_ITERATIONS,
            ..Settings::default()
        };
        StepPlanner {
            t: <T as Lookahead<V>>::tables(),
            pred: T::prediction(),
            formulation: Formulation::default(),
            settings,
            schedule: StepSchedule::CONFIGURED,
            solver: [DualActiveSet::new(), DualActiveSet::new()],
            f: [[T::ZERO; V]; 2],
            x_unc: [[T::ZERO; V]; 2],
            b: [[T::ZERO; C]; 2],
            step_coef: [[[T::ZERO; MAX_STEPS]; ROW_REACH]; 2],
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
    pub fn hessian(&self) -> &[[T; V]; V] {
        &self.t.hessian
    }

    /// The last plan's QP for `axis` (0 = x, 1 = y) in the paper's variables z = (u, p₂ …),
    /// dense, with Hessian [`Self::hessian`]; `None` before the first plan. Rebuilt on demand
    /// (the planner solves it in structured form, possibly in other variables).
    pub fn paper_qp(&self, axis: usize) -> Option<PaperQp<T, V, C>> {
        let (inputs, phases) = self.last_inputs?;
        let inp = inputs.get(axis)?;
        let mut out = PaperQp {
            f: [T::ZERO; V],
            a: [[T::ZERO; V]; C],
            b: [T::ZERO; C],
        };
        let mut coef = [[T::ZERO; MAX_STEPS]; ROW_REACH];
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
            for j in 0..Self::STEPS {
                out.a[2 * k][N_HORIZON + j] = -coef[2 * k][j];
                out.a[2 * k + 1][N_HORIZON + j] = coef[2 * k + 1][j];
            }
        }
        for j in 0..Self::STEPS {
            let (up, lo) = (ROW_REACH + 2 * j, ROW_REACH + 2 * j + 1);
            out.a[up][N_HORIZON + j] = T::ONE;
            out.a[lo][N_HORIZON + j] = -T::ONE;
            if j > 0 {
                out.a[up][N_HORIZON + j - 1] = -T::ONE;
                out.a[lo][N_HORIZON + j - 1] = T::ONE;
            }
        }
        Some(out)
    }

    /// The COP region (lo, hi) of every sample of `plan` (the last plan) per axis, with its
    /// footsteps filled in: what the rows asked of the planned COP. `None` before the first plan.
    pub fn cop_regions(&self, plan: &Plan<T, V>) -> Option<[[(T, T); N_HORIZON]; 2]> {
        let (inputs, (phases, weights)) = self.last_inputs?;
        let mut out = [[(T::ZERO, T::ZERO); N_HORIZON]; 2];
        for (axis, inp) in inputs.iter().enumerate() {
            let feet = &plan.decision[axis][N_HORIZON..];
            for k in 0..N_HORIZON {
                let (lo, hi, c) = Self::cop_bounds(inp, phases[k], weights[k]);
                let shift = c.iter().zip(feet).fold(T::ZERO, |a, (c, p)| a + *c * *p);
                out[axis][k] = (lo + shift, hi + shift);
            }
        }
        Some(out)
    }

    /// The two per-axis QPs of the last plan exactly as the solver saw them (active formulation).
    pub fn problems(&self) -> [Problem<'_, T, V, AxisRows<'_, T, V, C>>; 2] {
        [0, 1].map(|axis| self.problem(axis))
    }

    fn problem(&self, axis: usize) -> Problem<'_, T, V, AxisRows<'_, T, V, C>> {
        let axis = axis.min(1);
        Self::problem_of(
            self.t,
            self.formulation,
            &self.f[axis],
            &self.x_unc[axis],
            &self.step_coef[axis],
            &self.b[axis],
        )
    }

    /// One axis' problem from its parts (disjoint borrows of the planner's fields).
    fn problem_of<'a>(
        t: &'static Tables<T, V>,
        formulation: Formulation,
        f: &'a [T; V],
        x_unc: &'a [T; V],
        step_coef: &'a StepCoefficients<T>,
        b: &'a [T; C],
    ) -> Problem<'a, T, V, AxisRows<'a, T, V, C>> {
        let (hessian, inv_chol_cols) = match formulation {
            Formulation::Paper => (&t.hessian, &t.inv_chol_cols),
            Formulation::Capture => (&t.cap_hessian, &t.cap_inv_chol_cols),
        };
        Problem {
            hessian,
            inv_chol_cols,
            f,
            unconstrained: (formulation == Formulation::Capture).then_some(x_unc),
            hessian_inv: short_directions::<T>(formulation).then_some(&t.cap_inv),
            rows: AxisRows {
                formulation,
                first_row: &t.cap_first_row,
                first_row_times_inv: &t.cap_inv_first_row,
                step_coef,
                b,
            },
        }
    }

    /// The last solution for `axis` (0 = x, 1 = y), in the active formulation's variables (its
    /// multipliers and active set are the same in every formulation).
    pub fn last_solution(&self, axis: usize) -> Option<&Solution<T, V, C>> {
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

    /// The phase of each horizon sample k = 1..N for a step that began `elapsed_s` ago. A
    /// two-step plan's second step follows the first's touchdown ([`StepSchedule::second_step`]).
    pub fn phases(&self, mode: StepMode, elapsed_s: T) -> [Phase; N_HORIZON] {
        let mut out = [Phase::DoubleSupport; N_HORIZON];
        match mode {
            StepMode::NoStep => return out,
            StepMode::Landed => return [Phase::FinalDoubleSupport; N_HORIZON],
            StepMode::Step => {}
        }
        let t = g::TIMESTEP_S;
        let (lift, touch) = (self.schedule.liftoff_s, self.schedule.touchdown_s);
        let (lift2, touch2) = self.schedule.second_step();
        let two = Self::STEPS >= 2;
        let e = elapsed_s.to_f64();
        for (k, ph) in out.iter_mut().enumerate() {
            let tau = e + (k + 1) as f64 * t;
            *ph = if tau <= lift + PHASE_EPS_S {
                Phase::DoubleSupport
            } else if tau < touch - PHASE_EPS_S {
                Phase::SingleSupport
            } else if two && tau <= lift2 + PHASE_EPS_S {
                Phase::StepDoubleSupport
            } else if two && tau < touch2 - PHASE_EPS_S {
                Phase::SecondSingleSupport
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
        let small = |v: &[T]| v.iter().all(|x| x.to_f64().abs() <= MAX_REQUEST_VALUE);
        for (ok, field) in [
            (small(&sx) && small(&sy), Field::State),
            (small(&req.left_foot_m), Field::LeftFoot),
            (small(&req.right_foot_m), Field::RightFoot),
            (small(&req.step_ref_m), Field::StepRef),
            (small(&[req.elapsed_s]), Field::Elapsed),
        ] {
            if !ok {
                return Err(PlanError::TooLarge(field));
            }
        }
        let gap_y = (req.left_foot_m[1] - req.right_foot_m[1]).to_f64();
        let gap_x = (req.left_foot_m[0] - req.right_foot_m[0]).to_f64();
        if gap_y <= 0.0 && gap_x.abs() < g::FOOT_LENGTH_M {
            return Err(PlanError::FeetCrossed);
        }
        // A step's footstep is bounded relative to the stance foot, whatever the gap is now
        // (the closing step after a step that landed beyond the reach box); only a plan that
        // pins p₂ where the swing foot stands needs the feet inside it.
        let pinned = req.mode != StepMode::Step;
        if pinned && (gap_y > g::MAX_STEP_WIDTH_M || gap_x.abs() > g::MAX_STEP_LENGTH_M) {
            return Err(PlanError::FeetOutOfReach);
        }
        if Self::STEPS >= 2 && req.mode != StepMode::Step {
            return Err(PlanError::NothingToLookAhead);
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
    pub fn plan(&mut self, req: &PlanRequest<T>) -> Result<Plan<T, V>, PlanError> {
        self.plan_inner(req, false)
    }

    /// Plans, warm-starting each axis' QP from the active set of the previous plan.
    pub fn replan(&mut self, req: &PlanRequest<T>) -> Result<Plan<T, V>, PlanError> {
        self.plan_inner(req, true)
    }

    /// The per-axis inputs of a checked request: the feet, the references and the reach bounds
    /// of every footstep. The second footstep (M = 2) is the stance foot's next position: its
    /// reference is the stance foot moved as the first footstep's reference moves the swing
    /// foot, and it lands on its own side of p₂. Not stepping (or landed; one footstep only), p₂
    /// is pinned where the swing foot is.
    fn axis_inputs(req: &PlanRequest<T>) -> [AxisInput<T>; 2] {
        let (swing, stance) = match req.swing {
            Side::Left => (req.left_foot_m, req.right_foot_m),
            Side::Right => (req.right_foot_m, req.left_foot_m),
        };
        let c = |v: f64| T::from_f64(v);
        let (len, wmin, wmax) = (
            c(g::MAX_STEP_LENGTH_M),
            c(g::MIN_STEP_WIDTH_M),
            c(g::MAX_STEP_WIDTH_M),
        );
        let (clear, cross) = (c(g::CROSS_CLEARANCE_M), c(g::MAX_CROSS_WIDTH_M));
        // Lateral step bounds (lower, upper) for a foot of side `s` landing beside `from`.
        let lateral = |s: Side, from: T| match s {
            Side::Left => (from + wmin, from + wmax),
            Side::Right => (from - wmax, from - wmin),
        };
        // The same for a cross-over step: up to `cross` past `from` on its far side.
        let crossing = |s: Side, from: T| match s {
            Side::Left => (from - cross, from + wmax),
            Side::Right => (from - wmax, from + cross),
        };
        let along = |from: T| match req.region {
            StepRegion::Side => (from - len, from + len),
            StepRegion::CrossFront => (from + clear, from + len),
            StepRegion::CrossBehind => (from - len, from - clear),
        };
        // Within one swing's travel of where the swing foot stands (the region's box is
        // relative to the stance foot; `check` refuses a request where the two do not meet).
        let travel = c(g::MAX_SWING_TRAVEL_M);
        let reachable = |(lo, hi): (T, T), from: T| (lo.max(from - travel), hi.min(from + travel));
        let stepping = req.mode == StepMode::Step;
        let halves = [c(g::COP_HALF_LENGTH_M), c(g::COP_HALF_WIDTH_M)];
        let states = [req.state.x.as_array(), req.state.y.as_array()];
        core::array::from_fn(|a| {
            let first = if !stepping {
                (swing[a], swing[a])
            } else if a == 0 {
                reachable(along(stance[0]), swing[0])
            } else if req.region.crosses() {
                reachable(crossing(req.swing, stance[1]), swing[1])
            } else {
                reachable(lateral(req.swing, stance[1]), swing[1])
            };
            let gap = stance[a] - swing[a];
            let second = if !stepping {
                (gap, gap)
            } else if a == 0 {
                (-len, len)
            } else {
                lateral(req.swing.other(), T::ZERO)
            };
            AxisInput {
                s0: states[a],
                swing: swing[a],
                stance: stance[a],
                reference: [req.step_ref_m[a], req.step_ref_m[a] + gap],
                reach: [first, second],
                half: halves[a],
                final_between_footsteps: stepping && Self::STEPS >= 2,
            }
        })
    }

    fn plan_inner(&mut self, req: &PlanRequest<T>, warm: bool) -> Result<Plan<T, V>, PlanError> {
        self.check(req)?;
        let phases = self.phases(req.mode, req.elapsed_s);
        let sched: SampleRegions = (phases, self.stance_weights(req));
        let inputs = Self::axis_inputs(req);
        // (The bounds are finite: `check` refused non-finite feet.)
        if inputs.iter().any(|i| i.reach[0].0 > i.reach[0].1) {
            return Err(PlanError::RegionOutOfReach);
        }
        let mut plan = Plan {
            status: Status::Optimal,
            axis_status: [Status::Optimal; 2],
            footstep_m: [T::ZERO; 2],
            second_footstep_m: None,
            cop_m: [[T::ZERO; N_HORIZON]; 2],
            com_m: [[T::ZERO; N_HORIZON]; 2],
            com_vel_mps: [[T::ZERO; N_HORIZON]; 2],
            phases,
            cop_increment_m: [[T::ZERO; N_HORIZON]; 2],
            decision: [[T::ZERO; V]; 2],
            iterations: [0; 2],
            objective: [T::ZERO; 2],
            cost: [T::ZERO; 2],
        };
        let mut second = [T::ZERO; 2];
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
            second[axis] = x[V - 1];
            plan.decision[axis] = x;
            let mut u = [T::ZERO; N_HORIZON];
            u.copy_from_slice(&x[..N_HORIZON]);
            plan.cop_increment_m[axis] = u;
            for k in 0..N_HORIZON {
                // Rows NS·k + (0, 1, 2) of X = Ā s₀ + B̄ u: COM, COM velocity, COP.
                let mut s = [T::ZERO; 3];
                for (r, v) in s.iter_mut().enumerate() {
                    if let (Some(a), Some(b)) = (
                        self.pred.abar.get(NS * k + r),
                        self.pred.bbar.get(NS * k + r),
                    ) {
                        *v = dot(a, &inp.s0) + dot(b, &u);
                    }
                }
                plan.com_m[axis][k] = s[0];
                plan.com_vel_mps[axis][k] = s[1];
                plan.cop_m[axis][k] = s[2];
            }
            plan.cost[axis] = rollout_cost(
                &plan.com_m[axis],
                &plan.com_vel_mps[axis],
                &u,
                inp.stance,
                &x[N_HORIZON..],
                &inp.reference,
            );
            self.last[axis] = Some(sol);
        }
        if Self::STEPS >= 2 {
            plan.second_footstep_m = Some(second);
        }
        plan.status = if plan.axis_status[0] != Status::Optimal {
            plan.axis_status[0]
        } else {
            plan.axis_status[1]
        };
        Ok(plan)
    }

    /// z = P y for the capture form, using P's structure: w₁ = tᵀy, w_k = y_k (k ≥ 2),
    /// u₀ = w₁, u_k = w_{k+1} − w_k, footsteps unchanged.
    fn capture_to_paper(&self, y: &[T; V]) -> [T; V] {
        let mut z = [T::ZERO; V];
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
        z[N_HORIZON..].copy_from_slice(&y[N_HORIZON..]);
        z
    }

    /// COP bounds of a sample for a phase: (lo, hi, footstep coefficients c), meaning
    /// lo + Σ_j c_j p_j ≤ c_p ≤ hi + Σ_j c_j p_j. Between a two-step plan's touchdowns the COP is
    /// on the landed foot p₂. After the last touchdown the region is λ·p_prev + (1 − λ)·p_last ± Δ
    /// with the sample's weight λ (p_prev the stance foot p₁ for M = 1 and for a landed step,
    /// p₂ for M = 2): a Δ-box on the segment between the two feet, inside their convex hull
    /// whatever the footsteps turn out to be (conservative like the paper's Z₂, which is the case
    /// λ = ½), and with λ = 0 on the landed foot itself, so a long step buys what the LIPM says
    /// it does.
    fn cop_bounds(inp: &AxisInput<T>, ph: Phase, weight: f64) -> (T, T, [T; MAX_STEPS]) {
        let none = [T::ZERO; MAX_STEPS];
        let mut first = none;
        first[0] = T::ONE;
        match ph {
            Phase::DoubleSupport => (
                inp.swing.min(inp.stance) - inp.half,
                inp.swing.max(inp.stance) + inp.half,
                none,
            ),
            Phase::SingleSupport => (inp.stance - inp.half, inp.stance + inp.half, none),
            Phase::StepDoubleSupport | Phase::SecondSingleSupport => (-inp.half, inp.half, first),
            Phase::FinalDoubleSupport => {
                let l = T::from_f64(weight);
                let mut c = none;
                if inp.final_between_footsteps {
                    c[0] = l;
                    c[MAX_STEPS - 1] = T::ONE - l;
                    (-inp.half, inp.half, c)
                } else {
                    c[0] = T::ONE - l;
                    (l * inp.stance - inp.half, l * inp.stance + inp.half, c)
                }
            }
        }
    }

    /// The right-hand sides and the footstep coefficients of every row (the same in both
    /// formulations): c_p,k − c_p,0 ∈ [lo − c_p,0, hi − c_p,0] (plus the rows' footstep terms)
    /// and each step d_j within reach.
    fn fill_rows(
        inp: &AxisInput<T>,
        sched: &SampleRegions,
        b: &mut [T; C],
        coef: &mut StepCoefficients<T>,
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
        for j in 0..Self::STEPS {
            b[ROW_REACH + 2 * j] = inp.reach[j].1;
            b[ROW_REACH + 2 * j + 1] = -inp.reach[j].0;
        }
    }

    /// The weight λ of the foot standing before the last touchdown in the COP region of each
    /// sample after it. At touchdown λ₀: for a step being planned 0 (the COP on the landed foot,
    /// which catches the push; the plan places the foot to make that consistent); for a step that
    /// has landed ([`StepMode::Landed`]) the point of the segment p₁p₂ nearest the capture point
    /// (the COP can hold the COM where it is going). λ₀ holds for [`g::LANDING_HOLD_S`] after
    /// touchdown, then moves linearly to ½ (the paper's region, centred between the feet, where
    /// the COM comes to rest) over [`g::SETTLE_S`]. Samples before touchdown get ½ (unused).
    pub fn stance_weights(&self, req: &PlanRequest<T>) -> [f64; N_HORIZON] {
        let mut out = [0.5; N_HORIZON];
        let last_touchdown = if Self::STEPS >= 2 {
            self.schedule.second_step().1
        } else {
            self.schedule.touchdown_s
        };
        let (since_touchdown, l0) = match req.mode {
            StepMode::NoStep => return out,
            StepMode::Step => (req.elapsed_s.to_f64() - last_touchdown, 0.0),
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

    /// f = G_s s₀ + g_p p₁ + Σ_j g_r,j p_ref,j with the given maps.
    fn fill_gradient(
        gs: &[[T; NS]; V],
        gp: &[T; V],
        gr: &[[T; MAX_STEPS]; V],
        inp: &AxisInput<T>,
        f: &mut [T; V],
    ) {
        for (i, fi) in f.iter_mut().enumerate() {
            *fi = dot(&gs[i], &inp.s0) + gp[i] * inp.stance + dot(&gr[i], &inp.reference);
        }
    }

    /// Fills f, b and the footstep coefficients of one axis in the active formulation and
    /// solves it.
    fn solve_axis(
        &mut self,
        axis: usize,
        inp: &AxisInput<T>,
        sched: &SampleRegions,
        warm: bool,
    ) -> Solution<T, V, C> {
        let axis = axis.min(1);
        Self::fill_rows(inp, sched, &mut self.b[axis], &mut self.step_coef[axis]);
        let t = self.t;
        match self.formulation {
            Formulation::Paper => Self::fill_gradient(
                &t.grad_state,
                &t.grad_stance,
                &t.grad_ref,
                inp,
                &mut self.f[axis],
            ),
            Formulation::Capture => Self::fill_gradient(
                &t.cap_grad_state,
                &t.cap_grad_stance,
                &t.cap_grad_ref,
                inp,
                &mut self.f[axis],
            ),
        }
        // The capture form's unconstrained minimiser from its generated maps (O(N) instead of the
        // solver's O(N²)). Not for the paper form: there −H⁻¹f is a difference of numbers ~1e8
        // times larger than itself, and the solver's own J₀J₀ᵀf is the more accurate route.
        let (ms, mp, mr) = &t.cap_unc;
        Self::fill_gradient(ms, mp, mr, inp, &mut self.x_unc[axis]);
        let prev = match (&self.last[axis], warm) {
            (Some(s), true) => s.active.clone(),
            _ => Default::default(),
        };
        let problem = Self::problem_of(
            t,
            self.formulation,
            &self.f[axis],
            &self.x_unc[axis],
            &self.step_coef[axis],
            &self.b[axis],
        );
        self.solver[axis].solve_warm(&problem, &self.settings, prev.as_slice())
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
            region: StepRegion::Side,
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
    fn huge_finite_inputs_are_refused_by_field() {
        // The planner fuzz target's find: a COP of −3.4e307 is finite, but the QP's linear term
        // overflowed and the plan came back with infinities in it.
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.state.y.cop_m = -3.4e307;
        assert_eq!(p.plan(&r), Err(PlanError::TooLarge(Field::State)));
        let mut r = standing();
        r.step_ref_m[0] = 2.0 * MAX_REQUEST_VALUE;
        assert_eq!(p.plan(&r), Err(PlanError::TooLarge(Field::StepRef)));
        let mut r = standing();
        r.left_foot_m[1] = MAX_REQUEST_VALUE * 1.5;
        assert_eq!(p.plan(&r), Err(PlanError::TooLarge(Field::LeftFoot)));
        // At the bound itself the request is taken (and refused only for what it says).
        let mut r = standing();
        r.state.x.force_n = MAX_REQUEST_VALUE;
        assert!(p.plan(&r).is_ok());
    }

    #[test]
    fn inconsistent_feet_and_times_are_refused() {
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.left_foot_m = [0.0, -0.1];
        r.right_foot_m = [0.0, 0.1];
        assert_eq!(p.plan(&r), Err(PlanError::FeetCrossed));
        // Feet beyond the reach box: a plan that pins p₂ at the swing foot is refused, a step
        // is planned (its footstep is bounded from the stance foot, not from where the swing
        // foot is: the closing step after a step that landed that far).
        for far in [[0.0, 0.6], [g::MAX_STEP_LENGTH_M + 0.1, 0.1]] {
            let mut r = standing();
            r.left_foot_m = far;
            r.mode = StepMode::NoStep;
            assert_eq!(p.plan(&r), Err(PlanError::FeetOutOfReach), "{far:?}");
            r.mode = StepMode::Step;
            let plan = p.plan(&r).unwrap();
            assert_eq!(plan.status, Status::Optimal, "{far:?}");
            let (step, stance) = (plan.footstep_m, r.right_foot_m);
            assert!(
                (step[0] - stance[0]).abs() <= g::MAX_STEP_LENGTH_M + 1e-9,
                "{step:?}"
            );
            let width = step[1] - stance[1];
            assert!(
                (g::MIN_STEP_WIDTH_M - 1e-9..=g::MAX_STEP_WIDTH_M + 1e-9).contains(&width),
                "{step:?}"
            );
        }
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
    fn crossed_feet_fore_and_aft_are_a_stance_and_overlapping_ones_are_refused() {
        // After a cross-over step: the left foot 0.3 m ahead of the right and 0.05 m to its right.
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.left_foot_m = [0.3, -0.15];
        r.right_foot_m = [0.0, -0.1];
        r.swing = Side::Right;
        r.step_ref_m = r.right_foot_m;
        let plan = p.plan(&r).unwrap();
        assert_eq!(plan.status, Status::Optimal);
        // The closing step of the right foot uncrosses: it lands on its own side of the left.
        let width = r.left_foot_m[1] - plan.footstep_m[1];
        assert!(
            (g::MIN_STEP_WIDTH_M - 1e-9..=g::MAX_STEP_WIDTH_M + 1e-9).contains(&width),
            "{:?}",
            plan.footstep_m
        );
        // Crossed less than a foot length apart, the soles would overlap.
        r.left_foot_m = [g::FOOT_LENGTH_M - 0.01, -0.15];
        assert_eq!(p.plan(&r), Err(PlanError::FeetCrossed));
    }

    #[test]
    fn a_cross_over_footstep_stays_in_its_box_across_the_stance_foot() {
        // A push to the right: the left (upwind) foot crosses in front of and behind the right.
        let omega = libm::sqrt(g::OMEGA_SQ);
        let mut r = standing();
        r.state.y = AxisState {
            com_m: -0.02,
            com_vel_mps: -0.5,
            cop_m: -0.1,
            force_n: 0.0,
        };
        r.state.x.com_vel_mps = 0.1;
        let (stance, clear, cross) = (r.right_foot_m, g::CROSS_CLEARANCE_M, g::MAX_CROSS_WIDTH_M);
        let mut costs = [0.0; 3];
        for (i, region) in [
            StepRegion::Side,
            StepRegion::CrossFront,
            StepRegion::CrossBehind,
        ]
        .into_iter()
        .enumerate()
        {
            r.region = region;
            let mut p = StepPlanner::<f64>::new();
            let plan = p.plan(&r).unwrap();
            assert_eq!(plan.status, Status::Optimal, "{region:?}");
            let [dx, dy] = [0, 1].map(|a| plan.footstep_m[a] - stance[a]);
            let tol = 1e-9;
            match region {
                StepRegion::Side => {
                    assert!(dx.abs() <= g::MAX_STEP_LENGTH_M + tol);
                    assert!(dy >= g::MIN_STEP_WIDTH_M - tol && dy <= g::MAX_STEP_WIDTH_M + tol);
                }
                StepRegion::CrossFront => {
                    assert!(
                        dx >= clear - tol && dx <= g::MAX_STEP_LENGTH_M + tol,
                        "{dx}"
                    );
                    assert!(
                        dy >= -cross - tol && dy <= g::MAX_STEP_WIDTH_M + tol,
                        "{dy}"
                    );
                }
                StepRegion::CrossBehind => {
                    assert!(
                        dx <= -clear + tol && dx >= -g::MAX_STEP_LENGTH_M - tol,
                        "{dx}"
                    );
                    assert!(
                        dy >= -cross - tol && dy <= g::MAX_STEP_WIDTH_M + tol,
                        "{dy}"
                    );
                }
            }
            if region.crosses() {
                // This push's capture point (−0.176 m) is right of the right foot: crossing,
                // the left foot lands right of it too, as far as its reach allows.
                assert!(r.state.y.com_m + r.state.y.com_vel_mps / omega < stance[1]);
                assert!(dy < 0.0, "{region:?}: {dy}");
            }
            costs[i] = plan.cost[0] + plan.cost[1];
        }
        // Laterally the cross-over costs less than the side step, which lands on the wrong side.
        assert!(costs[1] < costs[0] && costs[2] < costs[0], "{costs:?}");
    }

    #[test]
    fn a_footstep_stays_within_one_swing_s_travel_of_the_swing_foot() {
        // The right foot 0.6 m behind the left after a long step, the COM far ahead: the side
        // region alone would let the closing step land up to L ahead of the left foot (1.15 m
        // of travel); one swing carries it at most the travel bound.
        let mut p = StepPlanner::<f64>::new();
        let mut r = standing();
        r.left_foot_m = [0.6, 0.1];
        r.right_foot_m = [0.0, -0.1];
        r.swing = Side::Right;
        r.step_ref_m = [0.6, -0.1];
        r.state.x = AxisState {
            com_m: 0.55,
            com_vel_mps: 1.2,
            cop_m: 0.6,
            force_n: 0.0,
        };
        let plan = p.plan(&r).unwrap();
        assert_eq!(plan.status, Status::Optimal);
        let travel = plan.footstep_m[0] - r.right_foot_m[0];
        assert!(
            travel <= g::MAX_SWING_TRAVEL_M + 1e-9 && travel > 0.5,
            "{:?}",
            plan.footstep_m
        );
        // Crossing in front of the left foot is beyond that travel: no such footstep exists.
        r.region = StepRegion::CrossFront;
        assert_eq!(p.plan(&r), Err(PlanError::RegionOutOfReach));
    }

    #[test]
    fn a_plan_s_cost_is_its_objective_plus_the_free_rollout_s() {
        // Eq. 15 from the rollout equals the QP's objective ½zᵀHz + fᵀz plus the cost of z = 0
        // (the free response of the state with the footsteps at the origin): the two come from
        // different places (the rollout here, codegen's H and f there).
        let mut r = standing();
        r.state.x = AxisState {
            com_m: 0.03,
            com_vel_mps: 0.45,
            cop_m: 0.02,
            force_n: 15.0,
        };
        r.state.y.com_vel_mps = -0.1;
        r.step_ref_m = [0.05, 0.12];
        fn check<T: PlannerFloat + Lookahead<V>, const V: usize, const C: usize>(
            p: &mut StepPlanner<T, V, C>,
            r: &PlanRequest<T>,
        ) {
            let plan = p.plan(r).unwrap();
            let pred = T::prediction();
            let inputs = StepPlanner::<T, V, C>::axis_inputs(r);
            for (a, inp) in inputs.iter().enumerate() {
                let mut com = [T::ZERO; N_HORIZON];
                let mut vel = [T::ZERO; N_HORIZON];
                for k in 0..N_HORIZON {
                    com[k] = dot(&pred.abar[NS * k], &inp.s0);
                    vel[k] = dot(&pred.abar[NS * k + 1], &inp.s0);
                }
                let zero = rollout_cost(
                    &com,
                    &vel,
                    &[T::ZERO; N_HORIZON],
                    inp.stance,
                    &[T::ZERO; V][N_HORIZON..],
                    &inp.reference,
                );
                let (cost, obj) = (plan.cost[a].to_f64(), plan.objective[a].to_f64());
                let want = obj + zero.to_f64();
                assert!(
                    (cost - want).abs() <= 1e-6 * (1.0 + cost.abs()),
                    "axis {a}: {cost} vs {want}"
                );
            }
        }
        check(&mut StepPlanner::<f64>::new(), &r);
        check(&mut StepPlanner2::<f64>::new(), &r);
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
    fn a_two_step_schedule_has_its_second_step_after_the_first_touchdown() {
        let p = StepPlanner2::<f64>::new();
        let s = StepSchedule::CONFIGURED;
        let (lift2, touch2) = s.second_step();
        assert!((lift2 - (s.touchdown_s + s.liftoff_s)).abs() < 1e-12);
        assert!((touch2 - lift2 - (s.touchdown_s - s.liftoff_s)).abs() < 1e-12);
        for e in [0.0, 0.1, 0.3] {
            for (i, got) in p.phases(StepMode::Step, e).iter().enumerate() {
                let t = e + (i + 1) as f64 * g::TIMESTEP_S;
                let want = if t <= s.liftoff_s + 1e-9 {
                    Phase::DoubleSupport
                } else if t < s.touchdown_s - 1e-9 {
                    Phase::SingleSupport
                } else if t <= lift2 + 1e-9 {
                    Phase::StepDoubleSupport
                } else if t < touch2 - 1e-9 {
                    Phase::SecondSingleSupport
                } else {
                    Phase::FinalDoubleSupport
                };
                assert_eq!(*got, want, "elapsed {e}, sample at {t} s");
            }
        }
        // The one-step planner's schedule has no second step.
        assert!(
            StepPlanner::<f64>::new()
                .phases(StepMode::Step, 0.0)
                .iter()
                .all(|ph| !matches!(ph, Phase::StepDoubleSupport | Phase::SecondSingleSupport))
        );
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
            region: StepRegion::Side,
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
