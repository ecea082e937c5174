//! The failure classes of issue 38's stepping campaign (`tests/campaigns/stepping.toml`: pushes
//! of 45-67.5 N·s from every heading over 0.05-0.3 s, under the default campaign's controller and
//! model errors), each as runs of it (campaign seed 11, the tuning seed, 600 runs) that fall with
//! the fix turned off and recover with it. The campaign itself is the rate measure (README);
//! these are single runs near a threshold, which a later change may tip either way: when one
//! does, re-scan (the scans behind each choice are in its comment) rather than loosen.

use firmware::controller::{Controller, Tuning};
use host_sim::campaign::{Base, Spec, sample, setup_run};
use host_sim::closed_loop::{ClosedLoop, Outcome};
use host_sim::push::PlantFiles;

/// Run `k` of the stepping campaign at seed 11 (600 runs), its controller's tuning changed by
/// `tweak` before it starts.
fn stepping_run(k: usize, tweak: &dyn Fn(&mut Tuning)) -> (ClosedLoop, Outcome) {
    let mut spec = Spec::from_toml(include_str!("../../tests/campaigns/stepping.toml")).unwrap();
    spec.seed = 11;
    spec.runs = 600;
    let base = Base::load(&PlantFiles::default()).unwrap();
    let params = sample(&spec, k, &base.links);
    let (mut cl, seconds) = setup_run(&spec, &base, &params).unwrap();
    let mut tuning = cl.ctrl.tuning;
    tweak(&mut tuning);
    *cl.ctrl = Controller::new(tuning);
    cl.run(seconds).unwrap();
    let o = cl.outcome();
    (cl, o)
}

#[test]
fn the_contact_solve_asks_a_lightly_loaded_foot_for_no_more_than_its_friction_holds() {
    // The rear foot of a long step carries 100-250 N; planned with friction 0.6 the contact
    // solve asked it for 0.6-0.75 of that horizontally, it slid 0.1-0.25 m and the closing step
    // (or the anchor switching onto it) fell. Runs 525 (63 N·s forward-right) and 86 (63 N·s
    // backward): each falls planned at 0.6 and recovers at the configured 0.3. Scanned over 12
    // failed runs of the earlier controllers: these two are the ones friction alone decides.
    for k in [525, 86] {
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
    // stepped from further out and fell. Runs 220 (65 N·s back-left), 413 (64 N·s back-left)
    // and 106 (63 N·s back-left): each falls with the standing margins while settling and
    // recovers with the settling ones (the same scan: 88 too).
    for k in [220, 413, 106] {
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
    // In a fast swing the stance foot spins on the floor (up to 0.24 rad here). With the pelvis
    // yaw taken from the fixed foot's record (`foot_yaw_tau_s = 0`) the estimate does not turn
    // with it and every foot recorded afterwards is off by about the angle times the step: the
    // worst loaded foot's record 13.8 cm (run 88, 59 N·s forward-left) and 12.8 cm (run 323,
    // which then does not come to rest: COM 5.8 cm/s at the end) off the plant's; with the
    // gyro's yaw 5.1 and 2.2 cm. Scanned: of the campaign's recovered stepping runs, 323 is the
    // one that does not recover without the gyro.
    for (k, bound) in [(88, 0.07), (323, 0.04)] {
        let (cl, now) = stepping_run(k, &|_| {});
        let (old_cl, old) = stepping_run(k, &|t| t.foot_yaw_tau_s = 0.0);
        let (e, e_old) = (worst_record_error(&cl), worst_record_error(&old_cl));
        println!(
            "run {k}: foot records off by {e:.3} m with the gyro yaw, {e_old:.3} m without; {now:?} / {old:?}"
        );
        assert!(now.recovered, "run {k}: {now:?}");
        assert!(e < bound, "run {k}: {e}");
        assert!(e_old > 0.1, "run {k}: {e_old}");
    }
    let (_, old) = stepping_run(323, &|t| t.foot_yaw_tau_s = 0.0);
    assert!(!old.recovered, "{old:?}");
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
