//! The failure classes of the stepping campaign (`tests/campaigns/stepping.toml`: pushes of 45-67.5
//! N·s from every heading over 0.05-0.3 s, under the default campaign's controller and model
//! errors), each as runs of it (campaign seed 11, the tuning seed, 600 runs) that fall with the fix
//! turned off and recover with it. The campaign itself is the rate measure
//! (docs/results/stepping.md); these are single runs near a threshold, which a later change may tip
//! either way: when one does, re-scan with `cargo run --release -p host-sim --example
//! stepping_contrasts` (it lists, per fix, the recovered stepping runs that fall with the fix off)
//! rather than loosen.

use firmware::controller::Tuning;
use host_sim::campaign::{Base, Spec, run_tweaked};
use host_sim::closed_loop::{ClosedLoop, Outcome, PushSpec};
use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::push::{DEFAULT_PLANT_MASS_SCALE, PlantFiles};

/// Run `k` of the stepping campaign at seed 11 (600 runs), its controller's tuning changed by
/// `tweak` before it starts.
fn stepping_run(k: usize, tweak: &dyn Fn(&mut Tuning)) -> (ClosedLoop, Outcome) {
    let mut spec = Spec::from_toml(include_str!("../../tests/campaigns/stepping.toml")).unwrap();
    spec.seed = 11;
    spec.runs = 600;
    let base = Base::load(&PlantFiles::default()).unwrap();
    let cl = run_tweaked(&spec, &base, k, tweak).unwrap();
    let o = cl.outcome();
    (cl, o)
}

#[test]
fn the_contact_solve_asks_a_lightly_loaded_foot_for_no_more_than_its_friction_holds() {
    // The rear foot of a long step carries 100-250 N; planned with friction 0.6 the contact
    // solve asked it for 0.6-0.75 of that horizontally, it slid 0.1-0.25 m and the closing step
    // (or the anchor switching onto it) fell. The contrast scan (`examples/stepping_contrasts`,
    // seed 11, 600 runs) lists 13 of the 210 recovered stepping runs that fall planned at 0.6;
    // runs 155, 179 and 216 are three that no other fix decides.
    for k in [155, 179, 216] {
        let (_, at06) = stepping_run(k, &|t| t.contact.friction = 0.6);
        let (_, now) = stepping_run(k, &|_| {});
        println!("run {k}: friction 0.6 {at06:?}; configured {now:?}");
        assert!(!at06.recovered, "run {k}: {at06:?}");
        assert!(now.recovered, "run {k}: {now:?}");
    }
}

#[test]
fn settling_after_a_step_the_next_step_comes_once_the_feet_cannot_hold_it_sideways() {
    // Back-left and forward-left pushes caught by a cross-over step whose lateral part the
    // two-step plan left to the next step: with the standing trigger's 9 cm lateral margin the
    // robot stood 0.5-1 s on the landed foot with the capture point 7-9 cm outside it, then
    // stepped from further out and fell. The contrast scan lists runs 106, 220, 565 and 572:
    // each falls with the standing margins while settling and recovers with the settling ones.
    for k in [106, 220, 565, 572] {
        let (_, standing) = stepping_run(k, &|t| t.settling_margin_m = t.step_margin_m);
        let (_, now) = stepping_run(k, &|_| {});
        println!("run {k}: standing margins {standing:?}; settling margins {now:?}");
        assert!(!standing.recovered, "run {k}: {standing:?}");
        assert!(now.recovered, "run {k}: {now:?}");
        assert_eq!(now.steps, 2, "run {k}");
    }
}

/// The worst distance (m) between a loaded foot's record and where the foot is, while standing
/// and up, both in the controller's frame (the frames' start offset removed).
fn worst_record_error(cl: &ClosedLoop) -> f64 {
    let z0 = cl.log[0].pelvis[2];
    let first = &cl.log[0];
    let offset = [0, 1].map(|a| first.feet[0][a] - f64::from(first.telemetry.feet[0][a]));
    let mut worst: f64 = 0.0;
    for s in cl.log.iter().take_while(|s| s.pelvis[2] > 0.8 * z0) {
        if s.telemetry.phase != firmware::stepping::StepPhase::Stand {
            continue;
        }
        for f in 0..2 {
            if s.foot_fz[f] > 200.0 {
                let e =
                    [0, 1].map(|a| s.feet[f][a] - f64::from(s.telemetry.feet[f][a]) - offset[a]);
                worst = worst.max(e[0].hypot(e[1]));
            }
        }
    }
    worst
}

#[test]
fn the_stance_foot_s_spin_in_a_fast_swing_is_followed_by_the_gyro_yaw() {
    // In a fast swing the stance foot spins on the floor (0.2-0.3 rad). With the pelvis yaw
    // taken from the fixed foot's record (`foot_yaw_tau_s = 0`) the estimate does not turn with
    // it and every foot recorded afterwards is off by about the angle times the step. The
    // contrast scan lists runs 327 and 543 as the recovered stepping runs that fall without the
    // gyro (with 405, which the force walk decides too). In run 327 the worst loaded foot's
    // record is 4.4 cm off with the gyro's yaw against 10.5 cm without (55 cm on the plant
    // without joint end stops, before c0147ca). (Run 543's worst record, 27 cm with the gyro,
    // is another error: its rear foot, carrying 130-390 N, slides 25 cm back after the first
    // step, 1.75-2.0 s, and no kinematic record follows a loaded foot sliding; it is
    // re-recorded at the next anchor switch.)
    for k in [327, 543] {
        let (cl, now) = stepping_run(k, &|_| {});
        let (old_cl, old) = stepping_run(k, &|t| t.foot_yaw_tau_s = 0.0);
        let (e, e_old) = (worst_record_error(&cl), worst_record_error(&old_cl));
        println!(
            "run {k}: foot records off by {e:.3} m with the gyro yaw, {e_old:.3} m without; {now:?} / {old:?}"
        );
        assert!(now.recovered, "run {k}: {now:?}");
        assert!(!old.recovered, "run {k}: {old:?}");
        if k == 327 {
            assert!(e < 0.07, "run {k}: {e}");
            assert!(e_old > 2.0 * e, "run {k}: {e_old} against {e}");
        }
    }
}

#[test]
fn a_diagonal_push_a_side_step_cannot_catch_is_caught_by_the_upwind_foot_crossing_over() {
    // The contrast scan lists 24 of the 210 recovered stepping runs that fall when the planner
    // may only step to the side (`cross_over = false`); runs 24 and 74 are two that no other
    // fix decides.
    for k in [24, 74] {
        let (_, side) = stepping_run(k, &|t| t.cross_over = false);
        let (cl, now) = stepping_run(k, &|_| {});
        let crossed = cl
            .log
            .iter()
            .any(|s| s.telemetry.region != firmware::mpc::StepRegion::Side);
        println!("run {k}: side steps only {side:?}; cross-over {now:?}, crossed: {crossed}");
        assert!(!side.recovered, "run {k}: {side:?}");
        assert!(now.recovered, "run {k}: {now:?}");
        assert!(crossed, "run {k}");
    }
}

#[test]
fn the_com_estimate_stays_continuous_when_the_fixed_foot_changes() {
    // Run 86 (63 N·s backward): after the long step the rear foot, lightly loaded, slid 13 cm;
    // when it took the load and became the fixed foot the estimate jumped by its stale record's
    // error, 12 cm at each switch back and forth, and the robot swayed to the end of the run
    // (controller of this issue before the fix) or fell (the controller it started from: 17 cm).
    // The new fixed foot is recorded where the old one's kinematics put it at the switch: the
    // COM estimate stays within 2 cm of the plant's after the step (0.8 cm measured).
    let (cl, o) = stepping_run(86, &|_| {});
    assert!(o.recovered, "{o:?}");
    let first = &cl.log[0];
    let offset = [0, 1].map(|a| first.com[a] - f64::from(first.telemetry.kalman[a][0]));
    let worst = cl
        .log
        .iter()
        .filter(|s| s.t > 2.0)
        .map(|s| {
            let e = [0, 1].map(|a| s.com[a] - f64::from(s.telemetry.kalman[a][0]) - offset[a]);
            e[0].hypot(e[1])
        })
        .fold(0.0, f64::max);
    println!("run 86: COM estimate within {worst:.3} m of the plant's after 2 s");
    assert!(worst < 0.02, "{worst}");
}

#[test]
fn the_com_filter_s_force_estimate_does_not_join_the_sway_of_a_long_stance() {
    // At a force random walk of 1 N per tick the COM Kalman filter's external-force estimate
    // swung ±25-30 N with the COM in the 1.3-1.5 s sway of the long and wide stances steps end
    // in. The contrast scan lists 6 of the 210 recovered stepping runs that fall at 1 N per tick
    // (`kalman.q[3] = 1.0`); runs 5 and 355 are two that no other fix decides: at 1 N per tick
    // both end up but with the COM at 5.6 and 5.4 cm/s, at 0.5 N at 1.2 and 1.7 cm/s.
    for k in [5, 355] {
        let (_, old) = stepping_run(k, &|t| t.kalman.q[3] = 1.0);
        let (_, now) = stepping_run(k, &|_| {});
        println!("run {k}: 1 N per tick {old:?}; 0.5 N per tick {now:?}");
        // Not at rest, not a fall: up, with the COM still moving at the end.
        assert!(
            !old.recovered && old.min_pelvis_fraction > 0.8,
            "run {k}: {old:?}"
        );
        assert!(old.end_com_speed > 0.05, "run {k}: {old:?}");
        assert!(now.recovered, "run {k}: {now:?}");
    }
}

/// The forward 70 N·s push of `sweep fig14`'s "2 steps, 2-step plan + replanning" row on tuning
/// trial (`seed`, `mass`), the controller's tuning changed by `tweak`: the outcome, and the
/// furthest any joint went past its URDF range while the pelvis was up (rad).
fn forward_70(seed: u64, mass: f64, tweak: &dyn Fn(&mut Tuning)) -> (Outcome, f64) {
    use host_sim::dynamics::{Model, PRIMUS_URDF};
    use host_sim::push::{ControllerArgs, PushArgs};
    let mut a = PushArgs::with_push(host_sim::scenario::Push::forward(70.0));
    a.controller = ControllerArgs {
        max_steps: 2,
        lookahead: 2,
        ..ControllerArgs::default()
    };
    a.plant.seed = Some(seed);
    a.plant.mass_scale = mass;
    let (mut cl, seconds) = host_sim::push::setup_push(&a).unwrap();
    let mut tuning = cl.ctrl.tuning;
    tweak(&mut tuning);
    *cl.ctrl = firmware::controller::Controller::new(tuning);
    cl.run(seconds).unwrap();
    let model = Model::from_urdf_str(PRIMUS_URDF).unwrap();
    let z0 = cl.log[0].pelvis[2];
    let mut past: f64 = 0.0;
    for s in cl.log.iter().take_while(|s| s.pelvis[2] > 0.8 * z0) {
        for (name, q) in hal::JOINT_NAMES.iter().zip(&s.joint_pos) {
            let j = model.joint_names().iter().position(|n| n == name).unwrap();
            let (lo, hi) = model.bodies[j + 1].limits;
            past = past.max(lo - q).max(q - hi);
        }
    }
    (cl.outcome(), past)
}

#[test]
fn an_airborne_rear_foot_swings_at_once_instead_of_being_pulled_back_onto_the_floor() {
    // After a long first step the COM runs on over the front foot and lifts the rear foot.
    // Held at its record until the planned lift-off, that foot was pulled back down onto a floor
    // 0.4 m behind the COM: without end stops the plant let the rear knee bend 0.7 rad backwards
    // to reach it (and these runs recovered); with them the hip (0.5 rad) and knee (0) stop, the
    // straight leg takes 1.1 kN and pushes the COM on from 0.43 to 0.64 m/s, and the robot falls
    // over the second footstep (MuJoCo, which always enforced the ranges, showed it). Tuning
    // trials (seed, mass scale) (101, 1.01) and (102, 1.04): both fall with the foot held, both
    // recover with the swing started at once, every joint within 0.03 rad of its range (the
    // stops' give under the actuators' torque).
    for (seed, mass) in [(101, 1.01), (102, 1.04)] {
        let (held, _) = forward_70(seed, mass, &|t| t.early_swing = false);
        let (now, past) = forward_70(seed, mass, &|_| {});
        println!(
            "trial ({seed}, {mass}): held {held:?}; swung at once {now:?}, joints ≤ {past:.3} rad past their ranges"
        );
        assert!(!held.recovered, "({seed}, {mass}): {held:?}");
        assert!(now.recovered, "({seed}, {mass}): {now:?}");
        assert!(past < 0.03, "({seed}, {mass}): {past}");
    }
    // The contrast scan lists runs 88 and 588 of the stepping campaign's tuning seed as the
    // recovered stepping runs that fall with the foot held; 588 is one no other fix decides.
    let (_, held) = stepping_run(588, &|t| t.early_swing = false);
    let (_, now) = stepping_run(588, &|_| {});
    println!("run 588: held {held:?}; swung at once {now:?}");
    assert!(!held.recovered, "run 588: {held:?}");
    assert!(now.recovered, "run 588: {now:?}");
}

#[test]
fn the_hull_trigger_steps_once_the_capture_point_leaves_a_diagonal_stance_s_hull() {
    // A backward push caught by a step back and out leaves a diagonal stance (run 205: the left
    // foot 0.27 m behind and 0.30 m beside the right one). The capture point then sat 4-7 cm
    // outside the convex hull of the feet's COP ranges, behind and beside the stance, for 1 s:
    // inside the per-axis box over both feet, which in this stance holds two corners no COP
    // reaches, so the box trigger waited, the robot tipped over the back-right edge and the
    // second step came at 3.2 s with the COM at 0.33 m/s, too late. Runs 205 and 235 of the
    // tuning seed fall with the box alone and recover with the hull trigger (its dwell as
    // configured).
    for k in [205, 235] {
        let (_, boxed) = stepping_run(k, &|t| t.hull_trigger = false);
        let (_, hull) = stepping_run(k, &|_| {});
        println!("run {k}: box trigger {boxed:?}; hull trigger {hull:?}");
        assert!(!boxed.recovered, "run {k}: {boxed:?}");
        assert!(hull.recovered, "run {k}: {hull:?}");
    }
}

#[test]
fn the_hull_trigger_waits_its_dwell_at_a_long_forward_step_s_touchdown() {
    // At the touchdown of a long forward first step (70 N·s: the right foot to x = 0.38 m) the
    // capture point is ahead of the rear foot and inward of the front one, outside the hull of
    // the feet's COP ranges, and both feet brake it there. A hull trigger without a dwell starts
    // the closing step at once, a tenth of a second before the box would, with a footstep 6 cm
    // shorter, and in that weight shift the feet push the COM forward (docs/results/
    // stepping.md, fix 9): forward 68-78 N·s with two steps and no replanning recovered 2 of 6
    // against 6 of 6 with the box. With the dwell (0.1 s) the box decides these.
    let cfg = PlantConfig::checked_in().unwrap();
    let recovered = |dwell: Option<u32>| {
        let impulses = [68.0, 70.0, 72.0, 74.0, 76.0, 78.0];
        impulses
            .iter()
            .filter(|&&impulse| {
                let mut t = Tuning {
                    max_steps: 2,
                    replan_every_ticks: 0,
                    ..Tuning::default()
                };
                if let Some(d) = dwell {
                    t.hull_dwell_ticks = d;
                }
                let push = [PushSpec::forward(impulse)];
                let mut cl =
                    ClosedLoop::new(PRIMUS_URDF, &cfg, t, DEFAULT_PLANT_MASS_SCALE, &push).unwrap();
                cl.run(6.0).unwrap();
                let o = cl.outcome();
                println!("{impulse} N·s, dwell {dwell:?}: {o:?}");
                o.recovered
            })
            .count()
    };
    let (at_once, dwelled) = (recovered(Some(0)), recovered(None));
    assert!(
        dwelled >= at_once + 3,
        "recovered with the dwell {dwelled} of 6, at once {at_once}"
    );
}
