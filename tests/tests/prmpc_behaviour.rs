//! PR-MPC behaviour with physical meaning: what a plan must do for pushes of known size.

use firmware::generated as g;
use firmware::mpc::{
    AxisState, LipmState, Phase, Plan, PlanRequest, Status, StepMode, StepPlanner, StepPlanner2,
    StepRegion,
};
use hal::Side;

const HALF: f64 = 0.5 * g::STANCE_WIDTH_M;
const LEFT: [f64; 2] = [0.0, HALF];
const RIGHT: [f64; 2] = [0.0, -HALF];

fn omega() -> f64 {
    g::OMEGA_SQ.sqrt()
}

fn request(v: [f64; 2], force: [f64; 2], swing: Side, mode: StepMode) -> PlanRequest<f64> {
    let axis = |i: usize| AxisState {
        com_m: 0.0,
        com_vel_mps: v[i],
        cop_m: 0.0,
        force_n: force[i],
    };
    PlanRequest {
        state: LipmState {
            x: axis(0),
            y: axis(1),
        },
        left_foot_m: LEFT,
        right_foot_m: RIGHT,
        swing,
        step_ref_m: if swing == Side::Left { LEFT } else { RIGHT },
        mode,
        region: StepRegion::Side,
        elapsed_s: 0.0,
    }
}

fn plan(req: &PlanRequest<f64>) -> Plan<f64> {
    let p = StepPlanner::<f64>::new().plan(req).expect("valid request");
    assert_eq!(p.status, Status::Optimal);
    p
}

fn last(a: &[f64; g::N_HORIZON]) -> f64 {
    a[g::N_HORIZON - 1]
}

#[test]
fn below_the_no_step_threshold_the_cop_stays_in_the_stance_support() {
    // Analytic no-step region (LIPM, COP anywhere in the support at once): the capture point
    // ξ = c + ċ/ω must lie in the support. Pushes whose ξ lies within half of Δ are well inside
    // it even with the plan's COP-rate model; their plan must keep the COP inside the real
    // support (the hull of the two feet) and bring the COM to rest over the support centre.
    let w = omega();
    for k in 0..16 {
        let dir = k as f64 * std::f64::consts::TAU / 16.0;
        let xi = [
            0.5 * g::COP_HALF_LENGTH_M * dir.cos(),
            0.5 * (HALF + g::COP_HALF_WIDTH_M) * dir.sin(),
        ];
        let v = [xi[0] * w, xi[1] * w];
        let p = plan(&request(v, [0.0, 0.0], Side::Left, StepMode::NoStep));
        for i in 0..g::N_HORIZON {
            let (cx, cy) = (p.cop_m[0][i], p.cop_m[1][i]);
            assert!(
                cx.abs() <= 0.5 * g::FOOT_LENGTH_M + 1e-9,
                "dir {k} sample {i}: COP x {cx}"
            );
            assert!(
                cy.abs() <= HALF + 0.5 * g::FOOT_WIDTH_M + 1e-9,
                "dir {k} sample {i}: COP y {cy}"
            );
        }
        for axis in 0..2 {
            assert!(
                (p.footstep_m[axis] - LEFT[axis]).abs() < 1e-9,
                "no step: the swing foot stays where it is"
            );
        }
        for axis in 0..2 {
            assert!(
                last(&p.com_vel_mps[axis]).abs() < 0.01,
                "dir {k}: final speed {}",
                last(&p.com_vel_mps[axis])
            );
            assert!(
                last(&p.com_m[axis]).abs() < 0.005,
                "dir {k}: final COM {}",
                last(&p.com_m[axis])
            );
        }
    }
}

#[test]
fn a_push_beyond_the_no_step_region_cannot_be_stopped_without_a_step() {
    // ξ beyond the support: no COP inside it can stop the COM (closed form), so the no-step plan
    // must end moving, while a step plan ends at rest.
    let v = [1.02 * g::COP_HALF_LENGTH_M * omega(), 0.0];
    let standing = plan(&request(v, [0.0, 0.0], Side::Left, StepMode::NoStep));
    assert!(
        last(&standing.com_vel_mps[0]) > 0.1,
        "final speed {}",
        last(&standing.com_vel_mps[0])
    );
    let stepping = plan(&request(v, [0.0, 0.0], Side::Left, StepMode::Step));
    assert!(last(&stepping.com_vel_mps[0]).abs() < 0.01);
    assert!(
        stepping.footstep_m[0] > 0.05,
        "steps forward: {}",
        stepping.footstep_m[0]
    );
}

#[test]
fn recoverable_pushes_end_at_rest_between_the_final_feet() {
    let mut checked = 0;
    for &swing in &[Side::Left, Side::Right] {
        for &vx in &[-0.15, -0.05, 0.0, 0.05, 0.1, 0.15, 0.2] {
            for &vy in &[-0.1, 0.0, 0.1] {
                for &fx in &[-20.0, 0.0, 20.0] {
                    let p = plan(&request([vx, vy], [fx, 0.0], swing, StepMode::Step));
                    let stance = if swing == Side::Left { RIGHT } else { LEFT };
                    for axis in 0..2 {
                        let mid = 0.5 * (stance[axis] + p.footstep_m[axis]);
                        let v_end = last(&p.com_vel_mps[axis]);
                        let c_end = last(&p.com_m[axis]);
                        // With a constant force the COP rests offset by f/(mω²) from the COM,
                        // still within Δ of the goal, so the COM itself can rest at the goal.
                        assert!(
                            v_end.abs() < 0.01,
                            "v=({vx},{vy}) f={fx} {swing:?} axis {axis}: |ċ_N| = {v_end}"
                        );
                        assert!(
                            (c_end - mid).abs() < 0.01,
                            "v=({vx},{vy}) f={fx} {swing:?} axis {axis}: c_N = {c_end}, midpoint {mid}"
                        );
                        checked += 1;
                    }
                }
            }
        }
    }
    assert_eq!(checked, 2 * 7 * 3 * 3 * 2);
}

#[test]
fn step_length_grows_monotonically_with_forward_push_velocity() {
    let mut prev = f64::NEG_INFINITY;
    let mut grew = 0;
    for i in 0..=40 {
        let vx = 0.02 * i as f64;
        let p = plan(&request([vx, 0.0], [0.0, 0.0], Side::Left, StepMode::Step));
        let step = p.footstep_m[0] - RIGHT[0];
        assert!(
            step >= prev - 1e-9,
            "vx = {vx}: step {step} shorter than {prev}"
        );
        if step > prev + 1e-6 {
            grew += 1;
        }
        assert!(step <= g::MAX_STEP_LENGTH_M + 1e-9);
        prev = step;
    }
    // It grows over the recoverable range and saturates at the reach limit.
    assert!(grew >= 15, "grew on only {grew} of 40 increments");
    assert!(
        (prev - g::MAX_STEP_LENGTH_M).abs() < 1e-9,
        "largest push saturates the step: {prev}"
    );
}

#[test]
fn lateral_push_to_the_swing_side_steps_out_never_across() {
    let mut prev = 0.0;
    for i in 0..=10 {
        let vy = 0.03 * i as f64;
        // Push to the left, left foot swings.
        let p = plan(&request([0.0, vy], [0.0, 0.0], Side::Left, StepMode::Step));
        let width = p.footstep_m[1] - RIGHT[1];
        assert!(
            width >= g::MIN_STEP_WIDTH_M - 1e-9,
            "vy = {vy}: cross-step, width {width}"
        );
        assert!(width >= prev - 1e-9, "vy = {vy}: width {width} < {prev}");
        prev = width;
        // Mirror: push to the right, right foot swings.
        let m = plan(&request(
            [0.0, -vy],
            [0.0, 0.0],
            Side::Right,
            StepMode::Step,
        ));
        let mirror = LEFT[1] - m.footstep_m[1];
        assert!(
            (mirror - width).abs() < 1e-6,
            "mirror symmetry: {mirror} vs {width}"
        );
    }
    assert!(
        prev > 0.5 * g::STANCE_WIDTH_M + g::MIN_STEP_WIDTH_M,
        "the largest push steps wide: {prev}"
    );
    // Whatever the push, the swing foot lands on its own side.
    let mut r = verification::rng(99);
    let mut planner = StepPlanner::<f64>::new();
    for _ in 0..500 {
        let req = verification::random_request(&mut r);
        if req.mode == StepMode::NoStep {
            continue;
        }
        let p = planner.plan(&req).unwrap();
        let (stance_y, sign) = match req.swing {
            Side::Left => (req.right_foot_m[1], 1.0),
            Side::Right => (req.left_foot_m[1], -1.0),
        };
        assert!(
            sign * (p.footstep_m[1] - stance_y) >= g::MIN_STEP_WIDTH_M - 1e-9,
            "{req:?}"
        );
    }
}

#[test]
fn after_touchdown_the_cop_may_use_the_landed_foot_and_that_recovers_larger_pushes() {
    // A forward push beyond what the paper's final region (Δ around the feet's midpoint) can
    // stop: the landed foot is what the LIPM needs. After touchdown every sample's COP lies in
    // λ·p₁ + (1 − λ)·p₂ ± Δ with the planner's stance weight λ (0 on the landed foot, rising to
    // ½), a box inside the feet's hull, and the plan brings the COM to rest.
    let vx = 0.35;
    let req = request([vx, 0.0], [0.0, 0.0], Side::Left, StepMode::Step);
    let planner = StepPlanner::<f64>::new();
    let weights = planner.stance_weights(&req);
    let p = plan(&req);
    let stance = RIGHT[0];
    let step = p.footstep_m[0];
    let mid = 0.5 * (stance + step);
    let d = g::COP_HALF_LENGTH_M;
    let mut beyond_mid = false;
    let mut final_samples = 0;
    for k in 0..g::N_HORIZON {
        if p.phases[k] != firmware::mpc::Phase::FinalDoubleSupport {
            continue;
        }
        final_samples += 1;
        let l = weights[k];
        assert!((0.0..=0.5).contains(&l), "sample {k}: λ = {l}");
        let centre = l * stance + (1.0 - l) * step;
        let cop = p.cop_m[0][k];
        assert!(
            (cop - centre).abs() <= d + 1e-9,
            "sample {k}: COP {cop} outside {centre} ± {d}"
        );
        beyond_mid |= cop > mid + d + 1e-3;
    }
    assert!(final_samples > 5);
    assert_eq!(
        weights[g::N_HORIZON - 1],
        0.5,
        "the region ends at the midpoint"
    );
    assert!(beyond_mid, "the plan needed the landed foot's support");
    assert!(
        last(&p.com_vel_mps[0]).abs() < 0.01,
        "{:?}",
        p.com_vel_mps[0]
    );
    // With the paper's region the touchdown state would diverge: its capture point lies beyond
    // the midpoint region's front edge.
    let w = omega();
    let k_td = p
        .phases
        .iter()
        .position(|ph| *ph == firmware::mpc::Phase::FinalDoubleSupport)
        .expect("a touchdown inside the horizon");
    let xi_td = p.com_m[0][k_td] + p.com_vel_mps[0][k_td] / w;
    assert!(
        xi_td > mid + d,
        "capture point at touchdown {xi_td} would be inside the midpoint region {}",
        mid + d
    );
}

/// One RK4 step of (c, v) under (ċ, v̇) = deriv(t, c, v).
fn rk4(deriv: &dyn Fn(f64, f64, f64) -> (f64, f64), t: f64, c: f64, v: f64, dt: f64) -> (f64, f64) {
    let (k1c, k1v) = deriv(t, c, v);
    let (k2c, k2v) = deriv(t + 0.5 * dt, c + 0.5 * dt * k1c, v + 0.5 * dt * k1v);
    let (k3c, k3v) = deriv(t + 0.5 * dt, c + 0.5 * dt * k2c, v + 0.5 * dt * k2v);
    let (k4c, k4v) = deriv(t + dt, c + dt * k3c, v + dt * k3v);
    (
        c + dt / 6.0 * (k1c + 2.0 * k2c + 2.0 * k3c + k4c),
        v + dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v),
    )
}

#[test]
fn an_impulsive_force_estimate_is_planned_as_fading() {
    // The plan's model lets the external force decay with τ = FORCE_DECAY_S: the predicted COM
    // follows c̈ = ω²(c − c_p) + f₀e^{−t/τ}/m (checked by integrating the plan's own COP, piecewise
    // linear between samples, by RK4).
    const { assert!(g::FORCE_DECAY_S > 0.0) };
    let f0 = 150.0;
    let p = plan(&request([0.15, 0.0], [f0, 0.0], Side::Left, StepMode::Step));
    let w2 = g::OMEGA_SQ;
    let (mut c, mut v) = (0.0f64, 0.15f64);
    let dt = 1e-4;
    let steps = (g::TIMESTEP_S / dt).round() as usize;
    let mut cop_prev = 0.0;
    for k in 0..g::N_HORIZON {
        let cop_next = p.cop_m[0][k];
        let t0 = k as f64 * g::TIMESTEP_S;
        // (ċ, c̈) at time τ into the interval, the COP linear between the samples (RK4).
        let deriv = |tau: f64, c: f64, v: f64| {
            let cop = cop_prev + (cop_next - cop_prev) * tau / g::TIMESTEP_S;
            let f = f0 * (-(t0 + tau) / g::FORCE_DECAY_S).exp();
            (v, w2 * (c - cop) + f / g::MASS_KG)
        };
        for i in 0..steps {
            let tau = i as f64 * dt;
            (c, v) = rk4(&deriv, tau, c, v, dt);
        }
        cop_prev = cop_next;
        assert!(
            (c - p.com_m[0][k]).abs() < 1e-6 * 1f64.max(c.abs()),
            "sample {k}: integrated {c} vs planned {}",
            p.com_m[0][k]
        );
    }
    // The fading-force offset of the capture point is f/(mω²)·ωτ/(1 + ωτ): with the COP held
    // there the COM stays at rest for 2 s (RK4); 5 mm either side it runs away (e^{2ω} ≈ 600).
    let b = firmware::mpc::planner::force_offset_m(f0);
    let wt = omega() * g::FORCE_DECAY_S;
    assert!((b - f0 / (g::MASS_KG * w2) * wt / (1.0 + wt)).abs() < 1e-12);
    let hold = |cop: f64| {
        let deriv = |t: f64, c: f64, v: f64| {
            let f = f0 * (-t / g::FORCE_DECAY_S).exp();
            (v, w2 * (c - cop) + f / g::MASS_KG)
        };
        let (mut c, mut v) = (0.0f64, 0.0f64);
        for i in 0..20_000 {
            let t = i as f64 * dt;
            (c, v) = rk4(&deriv, t, c, v, dt);
        }
        (c, v)
    };
    let (c, v) = hold(b);
    assert!(
        v.abs() < 0.01 && (c - b).abs() < 0.01,
        "c {c} v {v} vs rest at {b}"
    );
    for off in [-0.005, 0.005] {
        let (c, _) = hold(b + off);
        assert!((c - b).abs() > 0.5, "COP {off:+} m off still rests: c {c}");
    }
}

#[test]
fn one_step_recovers_a_forward_push_up_to_half_a_metre_per_second() {
    // With the configured timing (touchdown 0.45 s after the trigger) and reach (0.55 m) one
    // step stops the LIPM from 0.50 m/s but not from 0.55 m/s (docs/qp.md's figure); below the
    // N-step closed form with the plan's COP reach Δ, ℓ·e^{−ωT_td} + Δ, times ω.
    let at = |vx: f64| {
        let p = plan(&request([vx, 0.0], [0.0, 0.0], Side::Left, StepMode::Step));
        last(&p.com_vel_mps[0]).abs() < 0.01
    };
    assert!(at(0.50), "0.50 m/s is recoverable");
    assert!(!at(0.55), "0.55 m/s is not");
    let s = firmware::mpc::StepSchedule::CONFIGURED;
    let bound =
        (g::MAX_STEP_LENGTH_M * (-omega() * s.touchdown_s).exp() + g::COP_HALF_LENGTH_M) * omega();
    assert!(bound > 0.55, "the closed form {bound} m/s bounds the plan");
}

fn plan2(req: &PlanRequest<f64>) -> Plan<f64, { firmware::mpc::planner::N_VAR2 }> {
    let p = StepPlanner2::<f64>::new().plan(req).expect("valid request");
    assert_eq!(p.status, Status::Optimal);
    p
}

#[test]
fn two_steps_recover_forward_pushes_one_step_cannot() {
    // The two-step plan (second touchdown 0.9 s after the trigger) stops the LIPM from 0.56 m/s,
    // which one step cannot (0.55 m/s is already beyond it, see above), and not from 0.65 m/s
    // (its second footstep's swing is priced by w₄' = 3, so from 0.58 m/s the plan is still
    // drifting at 0.012 m/s at the horizon's end, from 0.65 it diverges);
    // the COM comes to rest at the midpoint of the two new footsteps. Both limits are below the
    // closed form: Koolen et al.'s N-step capture offsets with the plan's COP reach Δ, reach ℓ
    // and the same step times, d₁ = ℓe^{−ωt₁} + Δ, d₂ = (d₁ − Δ + ℓ)e^{−ω(t₂ − t₁)} + Δ, times ω.
    let rests = |vx: f64| {
        let p = plan2(&request([vx, 0.0], [0.0, 0.0], Side::Left, StepMode::Step));
        let second = p.second_footstep_m.expect("two footsteps");
        for a in 0..2 {
            let mid = 0.5 * (p.footstep_m[a] + second[a]);
            if last(&p.com_vel_mps[a]).abs() >= 0.01 || (last(&p.com_m[a]) - mid).abs() >= 0.02 {
                return false;
            }
        }
        true
    };
    let one = |vx: f64| {
        let p = plan(&request([vx, 0.0], [0.0, 0.0], Side::Left, StepMode::Step));
        last(&p.com_vel_mps[0]).abs() < 0.01
    };
    assert!(
        rests(0.30) && rests(0.56),
        "two steps stop 0.30 and 0.56 m/s"
    );
    assert!(!one(0.56), "one step does not stop 0.56 m/s");
    assert!(!rests(0.65), "two steps do not stop 0.65 m/s");
    let s = firmware::mpc::StepSchedule::CONFIGURED;
    let (t1, t2) = (s.touchdown_s, s.second_step().1);
    let (l, d, w) = (g::MAX_STEP_LENGTH_M, g::COP_HALF_LENGTH_M, omega());
    let d1 = l * (-w * t1).exp() + d;
    let d2 = (d1 - d + l) * (-w * (t2 - t1)).exp() + d;
    assert!(
        d2 * w > 0.65,
        "the closed form {} m/s bounds the plan",
        d2 * w
    );
}

#[test]
fn a_two_step_plan_alternates_feet_within_reach_and_keeps_every_cop_in_its_region() {
    // Forward-left pushes with the left foot swinging: p₂ lands left of the stance (right) foot
    // and p₃ (the right foot's next place) right of p₂, within the step length; every planned
    // COP lies in the region its phase allows (the planner's own regions, checked here against
    // the feet: stance foot, landed foot, the segment between the final two).
    for (vx, vy) in [(0.4, 0.0), (0.5, 0.15), (-0.3, 0.1), (0.2, 0.3)] {
        let mut planner = StepPlanner2::<f64>::new();
        let req = request([vx, vy], [0.0, 0.0], Side::Left, StepMode::Step);
        let p = planner.plan(&req).expect("valid request");
        assert_eq!(p.status, Status::Optimal, "{vx} {vy}");
        let (p2, p3) = (p.footstep_m, p.second_footstep_m.expect("two footsteps"));
        let w = p2[1] - RIGHT[1];
        assert!(
            (g::MIN_STEP_WIDTH_M - 1e-9..=g::MAX_STEP_WIDTH_M + 1e-9).contains(&w),
            "{w}"
        );
        let w2 = p2[1] - p3[1];
        assert!(
            (g::MIN_STEP_WIDTH_M - 1e-9..=g::MAX_STEP_WIDTH_M + 1e-9).contains(&w2),
            "{w2}"
        );
        assert!((p2[0] - RIGHT[0]).abs() <= g::MAX_STEP_LENGTH_M + 1e-9);
        assert!((p3[0] - p2[0]).abs() <= g::MAX_STEP_LENGTH_M + 1e-9);
        let regions = planner.cop_regions(&p).expect("a plan was made");
        let half = [g::COP_HALF_LENGTH_M, g::COP_HALF_WIDTH_M];
        let weights = planner.stance_weights(&req);
        for k in 0..g::N_HORIZON {
            for a in 0..2 {
                let (lo, hi) = regions[a][k];
                let cop = p.cop_m[a][k];
                assert!(
                    cop >= lo - 1e-9 && cop <= hi + 1e-9,
                    "k {k} axis {a}: {cop}"
                );
                let centre = match p.phases[k] {
                    Phase::DoubleSupport => 0.5 * (LEFT[a] + RIGHT[a]),
                    Phase::SingleSupport => RIGHT[a],
                    Phase::StepDoubleSupport | Phase::SecondSingleSupport => p2[a],
                    Phase::FinalDoubleSupport => weights[k] * p2[a] + (1.0 - weights[k]) * p3[a],
                };
                let span = if p.phases[k] == Phase::DoubleSupport {
                    0.5 * (LEFT[a] - RIGHT[a]).abs() + half[a]
                } else {
                    half[a]
                };
                assert!(
                    (lo - (centre - span)).abs() < 1e-9 && (hi - (centre + span)).abs() < 1e-9,
                    "k {k} axis {a} {:?}: [{lo}, {hi}] vs {centre} ± {span}",
                    p.phases[k]
                );
            }
        }
        // Every phase of the two-step schedule occurs, in order.
        let order = |ph: Phase| match ph {
            Phase::DoubleSupport => 0,
            Phase::SingleSupport => 1,
            Phase::StepDoubleSupport => 2,
            Phase::SecondSingleSupport => 3,
            Phase::FinalDoubleSupport => 4,
        };
        assert!(p.phases.windows(2).all(|w| order(w[0]) <= order(w[1])));
        for ph in [
            Phase::SingleSupport,
            Phase::SecondSingleSupport,
            Phase::FinalDoubleSupport,
        ] {
            assert!(p.phases.contains(&ph), "{ph:?} missing");
        }
    }
    // A two-step planner makes stepping plans only.
    let mut planner = StepPlanner2::<f64>::new();
    for mode in [StepMode::NoStep, StepMode::Landed] {
        let req = request([0.1, 0.0], [0.0, 0.0], Side::Left, mode);
        assert_eq!(
            planner.plan(&req),
            Err(firmware::mpc::PlanError::NothingToLookAhead)
        );
    }
}
