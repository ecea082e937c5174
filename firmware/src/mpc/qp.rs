//! A statically allocated dual active-set QP solver (Goldfarb & Idnani 1983, the method the
//! paper uses).
//!
//! Solves
//!
//! ```text
//! minimise ½ xᵀH x + fᵀx   subject to   aᵢᵀx ≤ bᵢ (i = 1..M),      x ∈ ℝᴺ, H ≻ 0
//! ```
//!
//! starting from the unconstrained minimiser −H⁻¹f and adding violated constraints one at a time
//! while keeping the iterate dual feasible (all multipliers ≥ 0), so every iterate is the optimum
//! of the QP restricted to its active set. The method needs H only through an inverse Cholesky
//! factor J₀ = L⁻ᵀ (H = LLᵀ), which for PR-MPC is constant and generated offline by `codegen`.
//! The active normals are kept factorised, Jᵀ N_A = [R; 0] with J = J₀Q: a constraint is added
//! with one Householder reflection of the free columns of J (whose first column becomes the
//! step direction) and dropped with Givens rotations that restore R's triangle, so no system is
//! ever refactorised.
//!
//! The rows are behind the [`Constraints`] trait so that structure is used, not multiplied out:
//! [`DenseRows`] is the general case; the PR-MPC planner supplies rows that are mostly single
//! bounds, for which a violation costs O(1) and a normal in the J basis O(N).
//!
//! # Bounds
//! * One *iteration* is one constraint added (a full step) or dropped (a partial step).
//!   [`Settings::max_iterations`] caps the total; at most N constraints are active at once, so
//!   between two additions there are at most N drops. An iteration costs one violation scan
//!   (O(M·N) dense, O(M + N) for the planner's rows) plus O(N²) factor work.
//! * A warm start adds at most N constraints and drops at most N (each O(N²)) before the cap
//!   applies.
//! * Worst case therefore `max_iterations · (M·N + 6N²)` multiply-adds plus an O(N³) warm
//!   start, whatever the data. Every loop in this file runs over a const range or is counted
//!   against one of these caps. With the PR-MPC sizes (N = 16, M = 32) and the configured cap of
//!   200 that is at most ≈ 0.4 M multiply-adds per axis; the observed maximum is far lower (see
//!   docs/performance.md).
//!
//! # Failure
//! Never panics and never returns a non-finite `x`: statuses are [`Status::Infeasible`] (a
//! violated constraint that no combination of the active ones can satisfy),
//! [`Status::IterationLimit`], [`Status::NumericalError`] (a step became non-finite; the last
//! finite iterate is returned) and [`Status::InvalidInput`] (non-finite f or rows, or invalid
//! settings; `x` is zero). In each case the best iterate the method reached is returned.

// `!(a > b)` is deliberate throughout: a NaN comparison must count as failure.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use crate::num::{Real, all_finite, dot};

/// Why a [`Settings`] is unusable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingsError {
    /// `max_iterations` is 0.
    NoIterations,
    /// A tolerance is negative or not finite.
    BadTolerance,
}

/// Solver settings. [`Settings::default`] suits both f32 and f64 (tolerances scale with ε).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings<T> {
    /// Cap on iterations (additions + drops). Default 200.
    pub max_iterations: usize,
    /// A constraint counts as violated when `aᵢᵀx − bᵢ > primal_tol`. Default: 1e-10 in f64,
    /// 1e-5 in f32 (√ε-ish, on the metre scale of PR-MPC data).
    pub primal_tol: T,
    /// A dual direction component counts as positive above this. Default 16ε.
    pub zero_tol: T,
    /// A new normal counts as linearly dependent on the active ones when the squared sine of its
    /// angle to their span (in the H⁻¹ metric) is below this. Default (1000ε)².
    pub dependency_tol: T,
    /// Warm starts with fewer rows than this are ignored (solved cold): the cold iterations reach
    /// a small active set for less than the warm start's O(N²) factorisation costs. Default 3.
    pub warm_start_min_rows: usize,
}

impl<T: Real> Default for Settings<T> {
    fn default() -> Self {
        let eps = T::EPSILON;
        let primal = if eps.to_f64() < 1e-10 { 1e-10 } else { 1e-5 };
        Settings {
            max_iterations: 200,
            primal_tol: T::from_f64(primal),
            zero_tol: T::from_f64(16.0) * eps,
            dependency_tol: (T::from_f64(1000.0) * eps) * (T::from_f64(1000.0) * eps),
            warm_start_min_rows: 3,
        }
    }
}

impl<T: Real> Settings<T> {
    /// Checks the settings.
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.max_iterations == 0 {
            return Err(SettingsError::NoIterations);
        }
        for t in [self.primal_tol, self.zero_tol, self.dependency_tol] {
            if !t.is_finite() || t < T::ZERO {
                return Err(SettingsError::BadTolerance);
            }
        }
        Ok(())
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// KKT conditions hold to the tolerances.
    Optimal,
    /// The constraints have no common point (proven by a violated constraint whose normal is a
    /// non-negative combination of the active ones).
    Infeasible,
    /// `max_iterations` reached; `x` is the last (dual feasible, primal infeasible) iterate.
    IterationLimit,
    /// A step became non-finite; `x` is the last finite iterate.
    NumericalError,
    /// The data (f, b, A, H or J₀) contain a non-finite value, or the settings are invalid.
    InvalidInput,
}

/// The constraints active at a solution (indices into the rows of A, in the order they were
/// added), at most N of them.
pub type ActiveSet<const N: usize> = heapless::Vec<u16, N>;

/// The constraint rows aᵢᵀx ≤ bᵢ, i = 0..M, as the solver needs them.
pub trait Constraints<T: Real, const N: usize, const M: usize> {
    /// `out[i] = aᵢᵀx − bᵢ` for every row (positive = violated).
    fn violations(&self, x: &[T; N], out: &mut [T; M]);
    /// The inactive row with the largest violation above `tol`, and that violation. The default
    /// scans [`Self::violations`] (into `scratch`); structured rows can do it in one pass.
    fn most_violated(
        &self,
        x: &[T; N],
        active: &[bool; M],
        tol: T,
        scratch: &mut [T; M],
    ) -> Option<(usize, T)> {
        self.violations(x, scratch);
        let mut worst = None;
        let mut worst_v = tol;
        for (i, (v, a)) in scratch.iter().zip(active.iter()).enumerate() {
            if !*a && *v > worst_v {
                worst_v = *v;
                worst = Some(i);
            }
        }
        worst.map(|i| (i, worst_v))
    }
    /// aᵢᵀx for one row.
    fn row_dot(&self, i: usize, x: &[T; N]) -> T;
    /// `d[k] = −aᵢᵀ c_k` for each given column `c_k = cols[k]` (the normal in a basis).
    fn normal_in_basis(&self, i: usize, cols: &[[T; N]], d: &mut [T]);
    /// `out = −H⁻¹aᵢ`, where `inv` is the problem's [`Problem::hessian_inv`] (by columns; an
    /// implementation may use products with it that it precomputed).
    fn minus_inv_times(&self, i: usize, inv: &[[T; N]; N], out: &mut [T; N]);
    /// bᵢ (0 for `i ≥ M`).
    fn rhs(&self, i: usize) -> T;
    /// Every coefficient and right-hand side is finite.
    fn is_finite(&self) -> bool;
}

/// General dense rows: A (M×N, one row per constraint) and b.
#[derive(Debug, Clone, Copy)]
pub struct DenseRows<'a, T, const N: usize, const M: usize> {
    /// Constraint matrix A.
    pub a: &'a [[T; N]; M],
    /// Right-hand side b.
    pub b: &'a [T; M],
}

impl<T: Real, const N: usize, const M: usize> Constraints<T, N, M> for DenseRows<'_, T, N, M> {
    fn violations(&self, x: &[T; N], out: &mut [T; M]) {
        for ((o, row), bi) in out.iter_mut().zip(self.a.iter()).zip(self.b.iter()) {
            *o = dot(row, x) - *bi;
        }
    }
    fn row_dot(&self, i: usize, x: &[T; N]) -> T {
        self.a.get(i).map_or(T::ZERO, |row| dot(row, x))
    }
    fn normal_in_basis(&self, i: usize, cols: &[[T; N]], d: &mut [T]) {
        if let Some(row) = self.a.get(i) {
            for (dk, col) in d.iter_mut().zip(cols.iter()) {
                *dk = -dot(col, row);
            }
        }
    }
    fn minus_inv_times(&self, i: usize, cols: &[[T; N]; N], out: &mut [T; N]) {
        *out = [T::ZERO; N];
        if let Some(row) = self.a.get(i) {
            for (aij, col) in row.iter().zip(cols.iter()) {
                if *aij != T::ZERO {
                    for (o, c) in out.iter_mut().zip(col.iter()) {
                        *o -= *aij * *c;
                    }
                }
            }
        }
    }
    fn rhs(&self, i: usize) -> T {
        self.b.get(i).copied().unwrap_or(T::ZERO)
    }
    fn is_finite(&self) -> bool {
        all_finite(self.b) && self.a.iter().all(|r| all_finite(r))
    }
}

/// One QP instance, borrowed.
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a, T, const N: usize, C> {
    /// Hessian H (symmetric positive definite); used only for the objective of a non-optimal
    /// iterate. Must be finite, as must `inv_chol_cols` (the caller's contract; a violation
    /// surfaces as [`Status::NumericalError`], never as NaN output).
    pub hessian: &'a [[T; N]; N],
    /// J₀ = L⁻ᵀ (H = LLᵀ) by columns: `inv_chol_cols[k]` is column k of J₀, i.e. row k of L⁻¹
    /// (what [`inverse_cholesky`] returns).
    pub inv_chol_cols: &'a [[T; N]; N],
    /// Linear term f.
    pub f: &'a [T; N],
    /// The unconstrained minimiser −H⁻¹f if the caller has it cheaper than the O(N²) the solver
    /// would spend (PR-MPC: from generated maps, O(N)); `None` to let the solver compute it.
    pub unconstrained: Option<&'a [T; N]>,
    /// H⁻¹ (symmetric, by columns) if available: while few constraints are active the solver
    /// then forms a step direction as H⁻¹n − J₁d₁ (O(N·q) plus the row's sparsity) instead of
    /// J₂d₂ (O(N·(N−q))). Same finiteness contract as `hessian`.
    pub hessian_inv: Option<&'a [[T; N]; N]>,
    /// The constraint rows.
    pub rows: C,
}

impl<'a, T, const N: usize, const M: usize> Problem<'a, T, N, DenseRows<'a, T, N, M>> {
    /// min ½zᵀHz + fᵀz s.t. Az ≤ b with dense rows, the solver computing the unconstrained
    /// minimiser itself (no `unconstrained`, no `hessian_inv`).
    pub fn dense(
        hessian: &'a [[T; N]; N],
        inv_chol_cols: &'a [[T; N]; N],
        f: &'a [T; N],
        a: &'a [[T; N]; M],
        b: &'a [T; M],
    ) -> Self {
        Problem {
            hessian,
            inv_chol_cols,
            f,
            unconstrained: None,
            hessian_inv: None,
            rows: DenseRows { a, b },
        }
    }
}

/// The result of a solve.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution<T, const N: usize, const M: usize> {
    /// How the solve ended.
    pub status: Status,
    /// The iterate (the minimiser when `status` is Optimal). Always finite.
    pub x: [T; N],
    /// Lagrange multipliers λ ≥ 0 per row (zero for inactive rows): Hx + f + Aᵀλ = 0.
    pub multipliers: [T; M],
    /// Objective ½xᵀHx + fᵀx at `x`.
    pub objective: T,
    /// Iterations used (constraints added plus dropped, warm start included).
    pub iterations: usize,
    /// The active rows at `x`.
    pub active: ActiveSet<N>,
}

/// The solver's workspace: everything it needs, statically sized by N (variables) and M (rows).
#[derive(Debug, Clone)]
pub struct DualActiveSet<T, const N: usize, const M: usize> {
    /// J = J₀Q by columns: `jt[k]` is column k of J.
    jt: [[T; N]; N],
    /// R by columns: `rc[c][r]` = R(r, c), upper triangular in its first `q` columns.
    rc: [[T; N]; N],
    /// Multipliers of the active constraints, in active order.
    u: [T; N],
    /// Active row indices, in order.
    act: [usize; N],
    /// Number of active constraints.
    q: usize,
    /// Row `i` is active.
    is_active: [bool; M],
    x: [T; N],
    d: [T; N],
    z: [T; N],
    r: [T; N],
    viol: [T; M],
    /// `jt` holds a basis (false until it is first needed: it is J₀ until then).
    basis_ready: bool,
    /// The last added row whose basis update (Householder reflection and R column) is deferred
    /// until the basis is next needed, with the step direction it was added along in `pz`. A
    /// solve that ends right after an addition never pays for it.
    pending: Option<usize>,
    pz: [T; N],
}

impl<T: Real, const N: usize, const M: usize> Default for DualActiveSet<T, N, M> {
    fn default() -> Self {
        Self::new()
    }
}

/// Givens rotation (c, s) with c·a + s·b = h ≥ 0 and −s·a + c·b = 0.
///
/// nalgebra's `GivensRotation` in its place measured level in the audit's ticks and 1.5 KB more
/// flash (commit `2e2d8bd`), so the drop keeps this generic form.
#[inline]
fn givens<T: Real>(a: T, b: T) -> (T, T) {
    let h = (a * a + b * b).sqrt();
    if h == T::ZERO {
        (T::ONE, T::ZERO)
    } else {
        (a / h, b / h)
    }
}

/// Rotates the pair (x, y) ← (c x + s y, −s x + c y) elementwise.
#[inline]
fn rotate<T: Real, const N: usize>(x: &mut [T; N], y: &mut [T; N], c: T, s: T) {
    for (xi, yi) in x.iter_mut().zip(y.iter_mut()) {
        let (a, b) = (*xi, *yi);
        *xi = c * a + s * b;
        *yi = c * b - s * a;
    }
}

/// Two distinct rows of a square array, mutably (`i < j`).
#[inline]
fn two_rows<T, const N: usize>(
    m: &mut [[T; N]; N],
    i: usize,
    j: usize,
) -> Option<(&mut [T; N], &mut [T; N])> {
    if i >= j || j >= N {
        return None;
    }
    let (lo, hi) = m.split_at_mut(j);
    match (lo.get_mut(i), hi.first_mut()) {
        (Some(a), Some(b)) => Some((a, b)),
        _ => None,
    }
}

impl<T: Real, const N: usize, const M: usize> DualActiveSet<T, N, M> {
    /// A fresh workspace.
    pub const fn new() -> Self {
        DualActiveSet {
            jt: [[T::ZERO; N]; N],
            rc: [[T::ZERO; N]; N],
            u: [T::ZERO; N],
            act: [0; N],
            q: 0,
            is_active: [false; M],
            x: [T::ZERO; N],
            d: [T::ZERO; N],
            z: [T::ZERO; N],
            r: [T::ZERO; N],
            viol: [T::ZERO; M],
            basis_ready: false,
            pending: None,
            pz: [T::ZERO; N],
        }
    }

    /// Solves `p` from scratch.
    pub fn solve<C: Constraints<T, N, M>>(
        &mut self,
        p: &Problem<'_, T, N, C>,
        s: &Settings<T>,
    ) -> Solution<T, N, M> {
        self.solve_warm(p, s, &[])
    }

    /// Solves `p`, first activating the rows in `warm` (e.g. the previous tick's active set).
    /// Rows out of range, repeated, or dependent on those before them are skipped; rows whose
    /// multiplier comes out negative are dropped again, so the start is dual feasible.
    pub fn solve_warm<C: Constraints<T, N, M>>(
        &mut self,
        p: &Problem<'_, T, N, C>,
        s: &Settings<T>,
        warm: &[u16],
    ) -> Solution<T, N, M> {
        let finite = all_finite(p.f) && p.unconstrained.is_none_or(|x| all_finite(x));
        if s.validate().is_err() || !finite || !p.rows.is_finite() {
            return self.finish(p, Status::InvalidInput, 0, true);
        }
        self.reset(p);
        let mut iterations = 0usize;
        if !warm.is_empty() && warm.len() >= s.warm_start_min_rows {
            iterations = self.warm_start(p, s, warm);
        }
        let status = self.iterate(p, s, &mut iterations);
        self.finish(p, status, iterations, false)
    }

    /// No active constraint, J = J₀ (not yet copied), x ← −J₀J₀ᵀf (the unconstrained minimiser).
    fn reset<C>(&mut self, p: &Problem<'_, T, N, C>) {
        self.q = 0;
        self.is_active = [false; M];
        self.basis_ready = false;
        self.pending = None;
        if let Some(x) = p.unconstrained {
            self.x = *x;
            return;
        }
        self.x = [T::ZERO; N];
        for col in p.inv_chol_cols.iter() {
            let t = dot(col, p.f);
            for (xi, c) in self.x.iter_mut().zip(col.iter()) {
                *xi -= t * *c;
            }
        }
    }

    /// Makes `jt` and R current: copies J₀ on first use, then applies a deferred addition.
    fn ensure_basis<C: Constraints<T, N, M>>(&mut self, p: &Problem<'_, T, N, C>) {
        if !self.basis_ready {
            self.jt = *p.inv_chol_cols;
            self.basis_ready = true;
        }
        if let Some(row) = self.pending.take() {
            // The row occupies active position q − 1; its R column and the reflection of the
            // free columns q − 1 .. N are computed now, from the current basis.
            let q = self.q.saturating_sub(1);
            p.rows.normal_in_basis(row, &self.jt, &mut self.d);
            self.reflect(q);
        }
    }

    /// z ← J₂d₂ (primal direction); returns zᵀn = ‖d₂‖².
    ///
    /// The product is nalgebra's `gemv` on views of the column arrays (J₂: the columns q.. of
    /// J). It adds the columns in order, as the loop it replaced did (the results are the same to
    /// the bit), and the audit measured it cheaper on both cores: the worst cold solve 60 560 →
    /// 57 640 instructions on the M7 and 69 760 → 65 680 on the M4F, and 56 360 / 62 320 with
    /// `reflect`'s `ger` too (docs/mcu.md, "nalgebra in the firmware"). ‖d₂‖² stays a sum in index
    /// order (nalgebra's `norm_squared` adds in a different order).
    fn primal_direction(&mut self) -> T {
        let q = self.q.min(N);
        let jt = nalgebra::SMatrixView::<T, N, N>::from_slice(self.jt.as_flattened());
        let d = nalgebra::SVectorView::<T, N>::from_slice(&self.d);
        let mut z = nalgebra::SVectorViewMut::<T, N>::from_slice(&mut self.z);
        z.gemv(T::ONE, &jt.columns_range(q..), &d.rows_range(q..), T::ZERO);
        self.d.iter().skip(q).fold(T::ZERO, |acc, v| acc + *v * *v)
    }

    /// r ← R⁻¹d₁ (dual direction) by back substitution over the first q entries.
    ///
    /// Row-oriented on the arrays: nalgebra's `solve_upper_triangular_mut` (column-oriented) was
    /// measured dearer on both MCUs, the worst cold solve 56 360 → 63 240 instructions on the M7
    /// (commit `ec26c56`; docs/mcu.md, "nalgebra in the firmware").
    fn dual_direction(&mut self) {
        let q = self.q.min(N);
        for i in (0..q).rev() {
            let mut acc = self.d[i];
            for j in i + 1..q {
                acc -= self.rc[j][i] * self.r[j];
            }
            let diag = self.rc[i][i];
            self.r[i] = if diag == T::ZERO { T::ZERO } else { acc / diag };
        }
    }

    /// The basis update of an addition at active position q, with Jᵀn in `d` and the step
    /// direction J₂d₂ in `pz`: one Householder reflection P of the free columns q.. maps d₂ onto
    /// α·e₁ (J₂ ← J₂P, as a rank-one update from `pz`), and R gains the column (d₁, α).
    fn reflect(&mut self, q: usize) {
        if q >= N {
            return;
        }
        let free: T = self.d.iter().skip(q).fold(T::ZERO, |acc, v| acc + *v * *v);
        let sigma = free.sqrt();
        let dq = self.d[q];
        let alpha = if dq > T::ZERO { -sigma } else { sigma };
        let denom = sigma * (sigma + dq.abs());
        if denom > T::ZERO {
            // v = d₂ − α e₁ (v₁ = d_q − α, |v₁| ≥ σ); vᵀv = 2σ(σ + |d_q|); J₂v = z − α J_q.
            let beta = T::ONE / denom;
            let mut w = self.pz;
            for (wi, jq) in w.iter_mut().zip(self.jt[q].iter()) {
                *wi -= alpha * *jq;
            }
            // J₂ ← J₂ − β w vᵀ: nalgebra's rank-one `ger` over the columns q.. (each column gets
            // c − (β v_k) w, as the loop it replaced; measured cheaper, see `primal_direction`).
            let mut v = self.d;
            v[q] = dq - alpha;
            let v = nalgebra::SVectorView::<T, N>::from_slice(&v);
            let w = nalgebra::SVectorView::<T, N>::from_slice(&w);
            let mut jt =
                nalgebra::SMatrixViewMut::<T, N, N>::from_slice(self.jt.as_flattened_mut());
            jt.columns_range_mut(q..)
                .ger(-beta, &w, &v.rows_range(q..), T::ONE);
        }
        let col = &mut self.rc[q];
        for (i, v) in col.iter_mut().enumerate() {
            *v = if i < q {
                self.d[i]
            } else if i == q {
                alpha
            } else {
                T::ZERO
            };
        }
    }

    /// Records row `row` as active at position q with multiplier `u`, its basis update deferred
    /// (the step direction it was added along must be in `z`).
    fn activate(&mut self, row: usize, u: T) {
        let q = self.q;
        if q >= N {
            return;
        }
        self.act[q] = row;
        self.u[q] = u;
        if let Some(flag) = self.is_active.get_mut(row) {
            *flag = true;
        }
        self.pz = self.z;
        self.pending = Some(row);
        self.q = q + 1;
    }

    /// For row `row`: d₁ = J₁ᵀn (into `d`), the step direction z = J₂J₂ᵀn (into `z`), and
    /// returns (zᵀn, ‖Jᵀn‖²). Uses H⁻¹n − J₁d₁ while fewer than half the rows are active and
    /// H⁻¹ is given, J₂d₂ otherwise. The basis must be current.
    fn directions<C: Constraints<T, N, M>>(
        &mut self,
        p: &Problem<'_, T, N, C>,
        row: usize,
    ) -> (T, T) {
        let q = self.q.min(N);
        match p.hessian_inv {
            Some(w) if 2 * q < N => {
                p.rows.normal_in_basis(row, &self.jt[..q], &mut self.d[..q]);
                p.rows.minus_inv_times(row, w, &mut self.z);
                // z ← z − J₁d₁ (nalgebra's `gemv`, the columns in order as in
                // `primal_direction`).
                let jt = nalgebra::SMatrixView::<T, N, N>::from_slice(self.jt.as_flattened());
                let d = nalgebra::SVectorView::<T, N>::from_slice(&self.d);
                let mut z = nalgebra::SVectorViewMut::<T, N>::from_slice(&mut self.z);
                z.gemv(-T::ONE, &jt.columns_range(..q), &d.rows_range(..q), T::ONE);
                let znp = -p.rows.row_dot(row, &self.z);
                let d1: T = self.d.iter().take(q).fold(T::ZERO, |acc, v| acc + *v * *v);
                (znp, d1 + znp)
            }
            _ => {
                p.rows.normal_in_basis(row, &self.jt, &mut self.d);
                let znp = self.primal_direction();
                let total: T = self.d.iter().fold(T::ZERO, |acc, v| acc + *v * *v);
                (znp, total)
            }
        }
    }

    /// Drops the constraint at active position `l` and restores R to triangular form.
    fn drop_constraint(&mut self, l: usize) {
        let q = self.q.min(N);
        if l >= q || q == 0 {
            return;
        }
        if let Some(flag) = self.is_active.get_mut(self.act[l]) {
            *flag = false;
        }
        for c in l..q - 1 {
            self.rc[c] = self.rc[c + 1];
            self.act[c] = self.act[c + 1];
            self.u[c] = self.u[c + 1];
        }
        let qn = q - 1;
        self.rc[qn] = [T::ZERO; N];
        for k in l..qn {
            let (c, sn) = givens(self.rc[k][k], self.rc[k][k + 1]);
            if sn == T::ZERO {
                continue;
            }
            for col in self.rc.iter_mut().take(qn).skip(k) {
                let (a, b) = (col[k], col[k + 1]);
                col[k] = c * a + sn * b;
                col[k + 1] = c * b - sn * a;
            }
            if let Some((a, b)) = two_rows(&mut self.jt, k, k + 1) {
                rotate(a, b, c, sn);
            }
        }
        self.q = qn;
    }

    /// Activates `warm` without primal steps, then solves the equality-constrained problem on the
    /// active set and drops rows with negative multipliers until the start is dual feasible.
    /// Returns the iterations spent (one per row added or dropped).
    fn warm_start<C: Constraints<T, N, M>>(
        &mut self,
        p: &Problem<'_, T, N, C>,
        s: &Settings<T>,
        warm: &[u16],
    ) -> usize {
        let mut iters = 0;
        for &w in warm.iter().take(N) {
            let i = usize::from(w);
            if self.is_active.get(i) != Some(&false) {
                continue;
            }
            self.ensure_basis(p);
            let (znp, total) = self.directions(p, i);
            if znp > s.dependency_tol * total && self.q < N {
                self.activate(i, T::ZERO);
                iters += 1;
            }
        }
        self.ensure_basis(p);
        // At most N drops: each removes one of at most N active rows.
        for _ in 0..=N {
            self.equality_solution(p);
            let mut worst = None;
            let mut worst_u = -s.zero_tol;
            for (j, uj) in self.u.iter().enumerate().take(self.q) {
                if *uj < worst_u {
                    worst_u = *uj;
                    worst = Some(j);
                }
            }
            match worst {
                Some(j) => {
                    self.drop_constraint(j);
                    iters += 1;
                }
                None => break,
            }
        }
        for uj in self.u.iter_mut().take(self.q) {
            *uj = uj.max(T::ZERO);
        }
        iters
    }

    /// x, u for min ½xᵀHx + fᵀx s.t. the active rows hold with equality. With y = J⁻¹x:
    /// y₁ = R⁻ᵀ(−b_A), y₂ = −J₂ᵀf, u = R⁻¹(y₁ + J₁ᵀf).
    fn equality_solution<C: Constraints<T, N, M>>(&mut self, p: &Problem<'_, T, N, C>) {
        let q = self.q.min(N);
        let mut y = [T::ZERO; N];
        // Forward substitution Rᵀy₁ = −b_A.
        for (i, &row) in self.act.iter().enumerate().take(q) {
            let mut acc = -p.rows.rhs(row);
            for (j, yj) in y.iter().enumerate().take(i) {
                acc -= self.rc[i][j] * *yj;
            }
            let diag = self.rc[i][i];
            y[i] = if diag == T::ZERO { T::ZERO } else { acc / diag };
        }
        for (yk, col) in y.iter_mut().zip(self.jt.iter()).skip(q) {
            *yk = -dot(col, p.f);
        }
        self.x = [T::ZERO; N];
        for (col, yk) in self.jt.iter().zip(y.iter()) {
            for (xi, c) in self.x.iter_mut().zip(col.iter()) {
                *xi += *yk * *c;
            }
        }
        // u = R⁻¹(y₁ + J₁ᵀf), reusing d as the right-hand side and r as the result.
        for ((dk, yk), col) in self.d.iter_mut().zip(y.iter()).zip(self.jt.iter()).take(q) {
            *dk = *yk + dot(col, p.f);
        }
        self.dual_direction();
        for (uk, rk) in self.u.iter_mut().zip(self.r.iter()).take(q) {
            *uk = *rk;
        }
    }

    /// The main Goldfarb-Idnani loop.
    fn iterate<C: Constraints<T, N, M>>(
        &mut self,
        p: &Problem<'_, T, N, C>,
        s: &Settings<T>,
        iterations: &mut usize,
    ) -> Status {
        loop {
            // Step 1: the most violated inactive constraint.
            let Some((pi, mut violation)) =
                p.rows
                    .most_violated(&self.x, &self.is_active, s.primal_tol, &mut self.viol)
            else {
                return Status::Optimal;
            };
            let mut u_new = T::ZERO;
            // Step 2: partial steps (drops) until p can be added; at most N of them.
            loop {
                if *iterations >= s.max_iterations {
                    return Status::IterationLimit;
                }
                self.ensure_basis(p);
                let (znp, total) = self.directions(p, pi);
                self.dual_direction();
                // Dual step length: the first active multiplier to reach zero.
                let mut t1 = T::INFINITY;
                let mut drop_at = None;
                for j in 0..self.q.min(N) {
                    if self.r[j] > s.zero_tol {
                        let tj = self.u[j] / self.r[j];
                        if tj < t1 {
                            t1 = tj;
                            drop_at = Some(j);
                        }
                    }
                }
                let dependent = !(znp > s.dependency_tol * total) || self.q >= N;
                // Primal step length: makes row p active.
                let t2 = if dependent {
                    T::INFINITY
                } else {
                    violation / znp
                };
                if t1 == T::INFINITY && t2 == T::INFINITY {
                    return Status::Infeasible;
                }
                let t = t1.min(t2);
                if !t.is_finite() {
                    return Status::NumericalError;
                }
                if t2 != T::INFINITY {
                    let mut nx = self.x;
                    for (xi, zi) in nx.iter_mut().zip(self.z.iter()) {
                        *xi += t * *zi;
                    }
                    if !nx.iter().all(|v| v.is_finite()) {
                        return Status::NumericalError;
                    }
                    self.x = nx;
                    // Along z the violation of p falls by t·zᵀn.
                    violation -= t * znp;
                }
                for j in 0..self.q.min(N) {
                    self.u[j] -= t * self.r[j];
                }
                u_new += t;
                *iterations += 1;
                if t2 <= t1 {
                    self.activate(pi, u_new);
                    break;
                }
                match drop_at {
                    Some(l) => self.drop_constraint(l),
                    None => return Status::NumericalError,
                }
            }
        }
    }

    fn finish<C: Constraints<T, N, M>>(
        &mut self,
        p: &Problem<'_, T, N, C>,
        status: Status,
        iterations: usize,
        zero: bool,
    ) -> Solution<T, N, M> {
        if zero || !self.x.iter().all(|v| v.is_finite()) {
            self.x = [T::ZERO; N];
            self.q = 0;
        }
        let mut multipliers = [T::ZERO; M];
        let mut active = ActiveSet::new();
        let mut lambda_b = T::ZERO;
        for j in 0..self.q.min(N) {
            let i = self.act[j];
            let uj = self.u[j].max(T::ZERO);
            if let Some(m) = multipliers.get_mut(i) {
                *m = uj;
            }
            lambda_b += uj * p.rows.rhs(i);
            // Cannot fail: at most N constraints are active.
            let _ = active.push(i as u16);
        }
        let half = T::from_f64(0.5);
        let objective = if zero {
            T::ZERO
        } else if status == Status::Optimal {
            // At a KKT point Hx = −f − Aᵀλ and the active rows are tight, so
            // ½xᵀHx + fᵀx = ½(fᵀx − λᵀb).
            half * (dot(p.f, &self.x) - lambda_b)
        } else {
            let mut hx = [T::ZERO; N];
            for (h, row) in hx.iter_mut().zip(p.hessian.iter()) {
                *h = dot(row, &self.x);
            }
            half * dot(&hx, &self.x) + dot(p.f, &self.x)
        };
        let objective = if objective.is_finite() {
            objective
        } else {
            T::ZERO
        };
        Solution {
            status,
            x: self.x,
            multipliers,
            objective,
            iterations,
            active,
        }
    }
}

/// The inverse Cholesky factor of H by columns: row k of L⁻¹ (= column k of J₀ = L⁻ᵀ) for
/// H = LLᵀ, or `None` if H is not positive definite or not finite. O(N³); for run-time
/// factorisation of problems whose factor is not generated offline.
pub fn inverse_cholesky<T: Real, const N: usize>(h: &[[T; N]; N]) -> Option<[[T; N]; N]> {
    let mut l = *h;
    if !crate::num::cholesky_in_place(&mut l) {
        return None;
    }
    let mut linv = [[T::ZERO; N]; N];
    for j in 0..N {
        linv[j][j] = T::ONE / l[j][j];
        for i in j + 1..N {
            let mut acc = T::ZERO;
            for k in j..i {
                acc -= l[i][k] * linv[k][j];
            }
            linv[i][j] = acc / l[i][i];
        }
    }
    Some(linv)
}

/// The transpose of a square matrix (e.g. a row-major J₀ to its columns).
pub fn transpose<T: Copy + Default, const N: usize>(m: &[[T; N]; N]) -> [[T; N]; N] {
    let mut out = [[T::default(); N]; N];
    for (i, row) in m.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            out[j][i] = *v;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A dense problem with the solver computing everything itself.
    fn solve2(h: [[f64; 2]; 2], f: [f64; 2], a: [[f64; 2]; 3], b: [f64; 3]) -> Solution<f64, 2, 3> {
        let j0 = inverse_cholesky(&h).unwrap();
        DualActiveSet::<f64, 2, 3>::new()
            .solve(&Problem::dense(&h, &j0, &f, &a, &b), &Settings::default())
    }

    #[test]
    fn unconstrained_minimiser_when_nothing_binds() {
        // min ½‖x‖² − (1, 2)·x → x = (1, 2); constraints far away.
        let s = solve2(
            [[1.0, 0.0], [0.0, 1.0]],
            [-1.0, -2.0],
            [[1.0, 0.0], [0.0, 1.0], [-1.0, -1.0]],
            [10.0, 10.0, 10.0],
        );
        assert_eq!(s.status, Status::Optimal);
        assert!((s.x[0] - 1.0).abs() < 1e-14 && (s.x[1] - 2.0).abs() < 1e-14);
        assert!(s.active.is_empty());
        assert!((s.objective + 2.5).abs() < 1e-14);
    }

    #[test]
    fn hand_solved_projection_onto_a_halfplane() {
        // min ½‖x − (1, 1)‖² s.t. x₀ + x₁ ≤ 1 → x = (½, ½), λ = ½.
        let s = solve2(
            [[1.0, 0.0], [0.0, 1.0]],
            [-1.0, -1.0],
            [[1.0, 1.0], [-1.0, 0.0], [0.0, -1.0]],
            [1.0, 5.0, 5.0],
        );
        assert_eq!(s.status, Status::Optimal);
        assert!((s.x[0] - 0.5).abs() < 1e-14 && (s.x[1] - 0.5).abs() < 1e-14);
        assert!((s.multipliers[0] - 0.5).abs() < 1e-14);
        assert_eq!(s.active.as_slice(), &[0]);
    }

    #[test]
    fn vertex_solution_and_a_drop() {
        // min ½‖x − (2, 0)‖² s.t. x₀ ≤ 1, x₀ + x₁ ≤ 1, −x₁ ≤ 0.5: optimum (1, 0) with only x₀ ≤ 1 active
        // (λ = 1), reached possibly through the second row first (which then must be dropped).
        let s = solve2(
            [[1.0, 0.0], [0.0, 1.0]],
            [-2.0, 0.0],
            [[1.0, 1.0], [1.0, 0.0], [0.0, -1.0]],
            [1.0, 1.0, 0.5],
        );
        assert_eq!(s.status, Status::Optimal);
        assert!(
            (s.x[0] - 1.0).abs() < 1e-12 && s.x[1].abs() < 1e-12,
            "{:?}",
            s.x
        );
        // KKT: Hx + f + Aᵀλ = 0
        let g0 = s.x[0] - 2.0 + s.multipliers[0] + s.multipliers[1];
        let g1 = s.x[1] + s.multipliers[0] - s.multipliers[2];
        assert!(g0.abs() < 1e-12 && g1.abs() < 1e-12);
    }

    #[test]
    fn contradictory_bounds_are_infeasible() {
        // x₀ ≤ −1 and −x₀ ≤ −1 (x₀ ≥ 1).
        let s = solve2(
            [[2.0, 0.0], [0.0, 1.0]],
            [0.0, 0.0],
            [[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]],
            [-1.0, -1.0, 1.0],
        );
        assert_eq!(s.status, Status::Infeasible);
        assert!(s.x.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn non_finite_data_is_rejected_not_solved() {
        let s = solve2(
            [[1.0, 0.0], [0.0, 1.0]],
            [f64::NAN, 0.0],
            [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]],
            [1.0, 1.0, 1.0],
        );
        assert_eq!(s.status, Status::InvalidInput);
        assert_eq!(s.x, [0.0, 0.0]);
    }

    #[test]
    fn warm_start_from_the_optimal_set_needs_no_iterations_beyond_it() {
        let h = [[2.0, 0.5], [0.5, 1.0]];
        let f = [-4.0, -3.0];
        let a = [[1.0, 1.0], [1.0, 0.0], [0.0, 1.0]];
        let b = [1.0, 0.8, 0.9];
        let j0 = inverse_cholesky(&h).unwrap();
        let p = Problem::dense(&h, &j0, &f, &a, &b);
        let mut ws = DualActiveSet::<f64, 2, 3>::new();
        let cold = ws.solve(&p, &Settings::default());
        let always = Settings {
            warm_start_min_rows: 0,
            ..Settings::default()
        };
        let warm = ws.solve_warm(&p, &always, cold.active.as_slice());
        assert_eq!(cold.status, Status::Optimal);
        assert_eq!(warm.status, Status::Optimal);
        assert!((cold.x[0] - warm.x[0]).abs() < 1e-14 && (cold.x[1] - warm.x[1]).abs() < 1e-14);
        assert_eq!(warm.iterations, cold.active.len());
        // A wrong warm start (a row that is not active at the optimum) still ends optimal.
        let always = Settings {
            warm_start_min_rows: 0,
            ..Settings::default()
        };
        let wrong = ws.solve_warm(&p, &always, &[2, 7, 2]);
        assert_eq!(wrong.status, Status::Optimal);
        assert!((cold.x[0] - wrong.x[0]).abs() < 1e-12 && (cold.x[1] - wrong.x[1]).abs() < 1e-12);
    }

    #[test]
    fn iteration_cap_is_respected() {
        let h = [[1.0, 0.0], [0.0, 1.0]];
        let j0 = inverse_cholesky(&h).unwrap();
        let f = [-2.0, -2.0];
        let a = [[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]];
        let b = [0.3, 0.3, 0.8];
        let p = Problem::dense(&h, &j0, &f, &a, &b);
        let s = DualActiveSet::<f64, 2, 3>::new().solve(
            &p,
            &Settings {
                max_iterations: 1,
                ..Settings::default()
            },
        );
        assert_eq!(s.status, Status::IterationLimit);
        assert_eq!(s.iterations, 1);
        assert!(
            Settings::<f64> {
                max_iterations: 0,
                ..Settings::default()
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn f32_solves_a_well_conditioned_problem() {
        let h = [[1.0f32, 0.0], [0.0, 1.0]];
        let j0 = inverse_cholesky(&h).unwrap();
        let f = [-1.0f32, -1.0];
        let a = [[1.0f32, 1.0], [-1.0, 0.0], [0.0, -1.0]];
        let b = [1.0f32, 5.0, 5.0];
        let p = Problem::dense(&h, &j0, &f, &a, &b);
        let s = DualActiveSet::<f32, 2, 3>::new().solve(&p, &Settings::default());
        assert_eq!(s.status, Status::Optimal);
        assert!((s.x[0] - 0.5).abs() < 1e-6);
    }
}
