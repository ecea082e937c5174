//! Push recovery in closed loop: the firmware controller, unchanged, behind the HAL of the
//! simulated robot, with the default sensor noise and delays and a plant 3 % heavier than the
//! controller's model. "Recovered": 5 s after the push the pelvis has stayed above 80 %
//! of its start height, the COM moves slower than 5 cm/s, and only the feet touch the ground (the
//! plant has contact points on the feet only, so a fall shows as the pelvis dropping).

use firmware::controller::{Controller, Mode, Telemetry, Tuning};
use firmware::generated as g;
use firmware::stepping::StepPhase;
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::{VALVE_FULL_SCALE, ValveCommand, ValveSink};
use hal::{ErrorKind, ErrorType};
use host_sim::closed_loop::{Brain, ClosedLoop, Outcome, PushSpec};
use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::run::LOG_HZ;
use host_sim::scenario::Push;
use host_sim::sim_hal::{SimError, SimHal};

/// Plant masses relative to the controller's model (the host's default).
const PLANT_MASS_SCALE: f64 = host_sim::push::DEFAULT_PLANT_MASS_SCALE;

fn run(pushes: &[PushSpec], seconds: f64) -> (ClosedLoop, Outcome) {
    run_with(pushes, seconds, Tuning::default())
}

fn run_with(pushes: &[PushSpec], seconds: f64, tuning: Tuning) -> (ClosedLoop, Outcome) {
    let cfg = PlantConfig::checked_in().unwrap();
    run_on(&cfg, PLANT_MASS_SCALE, pushes, seconds, tuning)
}

/// A run on a given plant configuration and plant mass scale.
fn run_on(
    cfg: &PlantConfig,
    mass_scale: f64,
    pushes: &[PushSpec],
    seconds: f64,
    tuning: Tuning,
) -> (ClosedLoop, Outcome) {
    let mut cl = ClosedLoop::new(PRIMUS_URDF, cfg, tuning, mass_scale, pushes).unwrap();
    cl.run(seconds).unwrap();
    let o = cl.outcome();
    (cl, o)
}

/// Index of the first log sample in TOUCH (the run must have stepped).
fn first_touch(cl: &ClosedLoop) -> usize {
    cl.log
        .iter()
        .position(|s| s.telemetry.phase == StepPhase::Touch)
        .expect("a touchdown")
}

fn phases(cl: &ClosedLoop) -> Vec<StepPhase> {
    let mut v: Vec<StepPhase> = Vec::new();
    for s in &cl.log {
        if v.last() != Some(&s.telemetry.phase) {
            v.push(s.telemetry.phase);
        }
    }
    v
}

#[test]
fn quiet_standing_for_30_s_drifts_less_than_a_millimetre() {
    let (cl, o) = run(&[], 30.0);
    assert!(o.recovered, "{o:?}");
    // Drift: the COM's mean over the last second against its mean over the first second after
    // start-up settles (0.5-1.5 s). The ±mm sway about it is reported, not the drift.
    let mean = |a: f64, b: f64| {
        let s: Vec<_> = cl.log.iter().filter(|s| s.t >= a && s.t < b).collect();
        let n = s.len() as f64;
        [0, 1].map(|k| s.iter().map(|x| x.com[k]).sum::<f64>() / n)
    };
    let (m0, m1) = (mean(0.5, 1.5), mean(29.0, 30.0));
    let drift = ((m1[0] - m0[0]).powi(2) + (m1[1] - m0[1]).powi(2)).sqrt();
    println!(
        "30 s stand: COM drift {:.2} mm, sway (max from start) {:.2} mm",
        drift * 1e3,
        o.max_com_drift * 1e3
    );
    // The figures of docs/results/closed-loop.md: 0.6 mm of drift (asserted < 1 mm), sway ≤ 6.4 mm
    // (asserted < 8 mm).
    assert!(drift < 1e-3, "drift {drift}");
    assert!(o.max_com_drift < 8e-3, "sway {o:?}");
    assert_eq!(o.steps, 0);
    assert!(cl.log.iter().all(|s| s.telemetry.phase == StepPhase::Stand));
    // The run log has the 76 channels the README and docs/ list: 61, then one angle per joint.
    assert_eq!(cl.to_log().header.len(), 61 + hal::N_JOINTS);
    // Standing flat and upright: each sole's lowest corner is where its mean is, within 2 mm,
    // and the pelvis tilts less than 0.02 rad (the log's diagnostic columns).
    for s in cl.log.iter().filter(|s| s.t > 0.5) {
        for f in 0..2 {
            assert!((s.feet_lowest_z[f] - s.feet[f][2]).abs() < 2e-3, "{s:?}");
        }
        assert!(s.pelvis_tilt.iter().all(|a| a.abs() < 0.02), "{s:?}");
        // No internal squeeze between the feet: each carries under 30 N horizontally (3 % of
        // the weight; 11 N measured), far inside its friction cone.
        for f in &s.foot_fxy {
            assert!(f[0].hypot(f[1]) < 30.0, "{s:?}");
        }
    }
}

#[test]
fn push_the_standing_controller_recovers_starts_no_step() {
    // 35 N·s forward over 0.1 s at the pelvis: the ankle and hip strategies hold it (the no-step
    // mode recovers up to 45 N·s, `sweep fig14`), so the stepping controller must not step. (At
    // 40 N·s the trigger's capture point peaks at 0.153 m against its 0.15 m since the contact
    // solve plans with friction 0.3, 0.147 m before, and the controller steps and recovers.)
    let (cl, o) = run(&[PushSpec::forward(35.0)], 6.0);
    println!("35 N·s forward: {o:?}");
    assert!(o.recovered, "{o:?}");
    assert_eq!(o.steps, 0, "phases {:?}", phases(&cl));
    assert_eq!(o.plans, 0);
}

#[test]
fn push_beyond_the_no_step_limit_is_recovered_with_one_step() {
    // 52 N·s from behind: the no-step mode falls, one step recovers it (the paper's 1-step
    // mode, with replanning; with more steps allowed the rear foot closes up after it).
    let push = [PushSpec::forward(52.0)];
    let (_, standing) = run_with(
        &push,
        6.0,
        Tuning {
            max_steps: 0,
            ..Tuning::default()
        },
    );
    println!("52 N·s forward, no step: {standing:?}");
    assert!(!standing.recovered, "{standing:?}");
    let (cl, o) = run_with(
        &push,
        6.0,
        Tuning {
            max_steps: 1,
            ..Tuning::default()
        },
    );
    println!("52 N·s forward: {o:?}");
    assert!(o.recovered, "{o:?}");
    assert_eq!(o.steps, 1, "phases {:?}", phases(&cl));
    assert_eq!(
        phases(&cl),
        [
            StepPhase::Stand,
            StepPhase::Shift,
            StepPhase::Lift,
            StepPhase::Swing,
            StepPhase::Touch,
            StepPhase::Stand
        ]
    );
    // The step went forward: one foot ends well ahead of where it started.
    let first = cl.log.first().unwrap();
    let last = cl.log.last().unwrap();
    let moved = (0..2)
        .map(|f| last.feet[f][0] - first.feet[f][0])
        .fold(0.0, f64::max);
    assert!(moved > 0.2, "step length {moved}");
    // The log's tilt column has the sign it says: the swinging leg's reaction pitches the
    // pelvis forward (positive) during a forward step (0.07-0.1 rad measured at 60 N·s), and
    // the swing foot's lowest corner clears the floor.
    let swing = || {
        cl.log
            .iter()
            .filter(|s| s.telemetry.phase == StepPhase::Swing)
    };
    let pitch = swing().map(|s| s.pelvis_tilt[0]).fold(f64::MIN, f64::max);
    assert!(pitch > 0.02, "pelvis pitch in the swing {pitch}");
    let clear = swing()
        .map(|s| s.feet_lowest_z[0].max(s.feet_lowest_z[1]))
        .fold(f64::MIN, f64::max);
    assert!(clear > 0.05, "swing sole clearance {clear}");
    // Touchdown was declared with the foot on the ground: just after the TOUCH tick the swing
    // foot carries load and its centre is within 5 cm of the floor (it lands on its heel or toe,
    // tilted by up to ~15°; in the swing it clears 12 cm).
    let touch = first_touch(&cl);
    let s = &cl.log[touch + 2];
    let foot = (0..2)
        .max_by(|a, b| s.feet[*a][0].total_cmp(&s.feet[*b][0]))
        .unwrap();
    assert!(
        s.foot_fz[foot] > 50.0,
        "landing foot load {}",
        s.foot_fz[foot]
    );
    assert!(
        s.feet[foot][2] < 0.05,
        "landing foot height {}",
        s.feet[foot][2]
    );
}

#[test]
fn a_backward_step_is_caught_on_both_feet_with_the_ik_anchored_at_the_estimate() {
    // 45 N·s backward, one step, the paper's 1-step mode (no replanning): the step catches the COM
    // between the feet. With the IK integrating its own floating base (`ik_anchored: false`, the
    // previous controller) the stance legs are servoed toward a pelvis the robot is not at; the
    // front foot, given half the load by the contact solve, rolls onto its edge, lifts and the
    // robot falls (`sweep fig14`: 1 step backward 35/40 N·s at 90/50 % before). One point, not a
    // rate: scanned on this plant (38-48 N·s) the free base recovered at 38, 40 and 42 and fell at
    // 44, 45, 46 and 48 N·s; anchored, every one of them stands. Since the contact solve plans with
    // friction 0.3 and the base yaw follows the gyro (the stepping work) the free base stands too
    // (45-60 N·s scanned), so its outcome is printed, not asserted.
    let push = [PushSpec::from(Push {
        impulse_ns: 45.0,
        heading_deg: 180.0,
        ..Push::default()
    })];
    let with = |ik_anchored| {
        run_with(
            &push,
            6.0,
            Tuning {
                max_steps: 1,
                replan_every_ticks: 0,
                ik_anchored,
                ..Tuning::default()
            },
        )
    };
    let (_, free) = with(false);
    println!("45 N·s backward, free IK base: {free:?}");
    let (cl, o) = with(true);
    println!("45 N·s backward, anchored IK base: {o:?}");
    assert!(o.recovered, "{o:?}");
    assert_eq!(o.steps, 1);
    // After the step both feet carry load (the front foot did not lift): 1 s after touchdown
    // each carries at least 20 % of the weight.
    let touch = first_touch(&cl);
    let later = cl.log.iter().find(|s| s.t > cl.log[touch].t + 1.0).unwrap();
    let total = later.foot_fz[0] + later.foot_fz[1];
    for f in 0..2 {
        assert!(
            later.foot_fz[f] > 0.2 * total,
            "foot {f} carries {} of {total} N",
            later.foot_fz[f]
        );
    }
}

#[test]
fn after_a_long_step_the_normal_force_floor_keeps_the_rear_foot_down() {
    // 56 N·s forward, one step, no replanning: the step lands ~0.4 m ahead and the COM is braked
    // over the front toe. Without a floor the contact solve gives the rear foot nothing and its
    // leg's servo lifts it; when the COM comes back there is less support behind it. With the
    // 30 N floor (`balance.min_normal_force_n`) the rear foot stays lower and loaded longer. One
    // point, not a rate (scanned with `push --max-steps 1 --replan off`: at 56, 58, 60 and 62 N·s
    // the rear foot rose 2.7/4.4/11.0/3.7 cm without and 0.7/1.7/5.7/2.6 cm with the floor).
    // Measured here: 1.1 against 0.7 cm, unloaded 0.14 against 0.10 s of the 0.6 s after
    // touchdown (1.6 against 0.5 cm and 0.10 against 0.05 s while the contact solve planned with
    // friction 0.6: the lower friction keeps the unfloored foot down too). Without the floor the
    // robot fell here while the standing goal stayed where the touchdown left it; since the goal
    // follows the feet as recorded (the lifted rear foot is recorded again where it comes down),
    // it recovers either way, so the outcome is printed, not asserted.
    let push = [PushSpec::forward(56.0)];
    let with = |min_normal_n| {
        let mut tuning = Tuning {
            max_steps: 1,
            replan_every_ticks: 0,
            ..Tuning::default()
        };
        tuning.contact.min_normal_n = min_normal_n;
        let (cl, o) = run_with(&push, 6.0, tuning);
        // The rear foot: the one behind 0.1 s after touchdown; its highest sole centre and the
        // time it carries < 10 N over the 0.6 s after touchdown.
        let samples = |seconds: f64| (seconds * LOG_HZ).round() as usize;
        let touch = first_touch(&cl);
        let settled = &cl.log[touch + samples(0.1)];
        let rear = usize::from(settled.feet[1][0] < settled.feet[0][0]);
        let window = &cl.log[touch..touch + samples(0.6)];
        let rise = window
            .iter()
            .map(|s| s.feet[rear][2])
            .fold(f64::MIN, f64::max);
        let unloaded = window.iter().filter(|s| s.foot_fz[rear] < 10.0).count() as f64 / LOG_HZ;
        (o, rise, unloaded)
    };
    let (free, rise_free, unloaded_free) = with(0.0);
    let (floor, rise_floor, unloaded_floor) = with(g::MIN_NORMAL_FORCE_N as f32);
    println!(
        "56 N·s, one step: rear foot up {:.1} / {:.1} cm, unloaded {unloaded_free:.2} / {unloaded_floor:.2} s (no floor / floor)",
        rise_free * 100.0,
        rise_floor * 100.0
    );
    println!("without the floor: {free:?}");
    assert!(floor.recovered, "{floor:?}");
    assert_eq!(floor.steps, 1);
    assert!(rise_floor < 0.8 * rise_free, "{rise_floor} vs {rise_free}");
    assert!(
        unloaded_floor < unloaded_free,
        "{unloaded_floor} vs {unloaded_free}"
    );
}

#[test]
fn a_rear_foot_dragged_forward_after_a_long_step_moves_the_standing_goal_with_it() {
    // 65 N·s forward, one step with replanning, on one of `sweep fig14`'s trials (noise seed 2,
    // plant masses as the controller's model): the step lands ~0.6 m ahead, the COM is braked
    // over the front foot, and the rear leg, out of reach, drags the rear foot forward before it
    // carries load again. The standing regulator aims at the midpoint of the feet as recorded
    // now; with the goal kept from the touchdown it stood behind both feet once the rear foot had
    // moved, and the robot fell backward (in the sweep, 3 of 8 trials at 65 N·s recovered, now 8).
    let mut cfg = PlantConfig::checked_in().unwrap();
    cfg.sensors.seed = 2;
    let tuning = Tuning {
        max_steps: 1,
        ..Tuning::default()
    };
    let push = [PushSpec::forward(65.0)];
    let (cl, o) = run_on(&cfg, 1.00, &push, 6.0, tuning);
    let touch = &cl.log[first_touch(&cl)];
    let end = cl.log.last().unwrap();
    let rear = usize::from(touch.feet[1][0] < touch.feet[0][0]);
    let dragged = end.feet[rear][0] - touch.feet[rear][0];
    let mid = 0.5 * (end.feet[0][0] + end.feet[1][0]);
    println!(
        "65 N·s, one step + replanning: rear foot dragged {:.1} cm; COM ends {:.1} cm from the feet's midpoint; {o:?}",
        dragged * 100.0,
        (end.com[0] - mid) * 100.0
    );
    assert!(dragged > 0.10, "the case is not exercised: {dragged}");
    assert!(o.recovered, "{o:?}");
    assert_eq!(o.steps, 1);
    assert!((end.com[0] - mid).abs() < 0.02, "{} vs {mid}", end.com[0]);
}

#[test]
fn a_second_push_during_the_swing_is_recovered_by_replanning() {
    // A push from behind starts a step; a second one from behind while the foot is in the air
    // moves the capture point after the footstep was chosen. Replanning through the swing
    // re-targets the foot; with the footstep frozen at the trigger (the paper's execution) the
    // robot falls more often. Both get the same budget of two steps (with unlimited steps a
    // frozen footstep can be saved by a third). Over seven (first, second) pairs near the
    // threshold, not a rate: replanning recovers all 7, the frozen footstep 6 (it falls at
    // 55 + 30 N·s; before the trigger's convex hull, fix 9 of docs/results/stepping.md, it also
    // fell at 55 + 25 and 48 + 35). Outcomes near the threshold are not monotone and single
    // points flip with any change to the controller (50 + 25 was this test's point until issue
    // 38); the Fig. 14 sweep is the success-rate measure of replanning.
    let pairs = [
        (50.0, 25.0),
        (52.0, 25.0),
        (52.0, 30.0),
        (55.0, 25.0),
        (55.0, 30.0),
        (48.0, 35.0),
        (50.0, 35.0),
    ];
    let with = |(first, second): (f64, f64), replan_every_ticks| {
        let pushes = [
            PushSpec::forward(first),
            PushSpec::from(Push {
                impulse_ns: second,
                start_s: 1.25,
                ..Push::default()
            }),
        ];
        run_with(
            &pushes,
            6.0,
            Tuning {
                max_steps: 2,
                replan_every_ticks,
                ..Tuning::default()
            },
        )
    };
    let replan = Tuning::default().replan_every_ticks;
    let mut counts = (0, 0);
    let mut contrast = None;
    for pair in pairs {
        let (frozen_cl, frozen) = with(pair, 0);
        let (cl, o) = with(pair, replan);
        println!(
            "{} + {} N·s: frozen footstep recovered {}, replanning {}",
            pair.0, pair.1, frozen.recovered, o.recovered
        );
        counts.0 += usize::from(frozen.recovered);
        counts.1 += usize::from(o.recovered);
        if o.recovered && !frozen.recovered && contrast.is_none() {
            contrast = Some((frozen_cl, cl));
        }
    }
    println!(
        "recovered of {}: frozen {}, replanning {}",
        pairs.len(),
        counts.0,
        counts.1
    );
    assert!(counts.1 >= pairs.len() - 1, "{counts:?}");
    assert!(counts.0 < counts.1, "{counts:?}");
    // Where replanning recovers and the frozen footstep falls, the second push landed in the
    // swing and the replanned footstep moved during it.
    let (frozen_cl, cl) = contrast.expect("a pair where only replanning recovers");
    let swing = |c: &ClosedLoop| {
        c.log
            .iter()
            .any(|s| s.telemetry.phase == StepPhase::Swing && s.push_force[0] > 1.0)
    };
    assert!(
        swing(&cl) && swing(&frozen_cl),
        "second push not during the swing"
    );
    let steps: Vec<f32> = cl
        .log
        .iter()
        .filter(|s| s.telemetry.phase == StepPhase::Swing)
        .map(|s| s.telemetry.footstep[0])
        .collect();
    let spread = steps.iter().copied().fold(f32::MIN, f32::max)
        - steps.iter().copied().fold(f32::MAX, f32::min);
    assert!(spread > 0.03, "footstep moved {spread} m during the swing");
}

#[test]
fn two_steps_recover_a_push_one_step_does_not() {
    // Forward pushes of 68-78 N·s, the paper's step modes without replanning ("1 step", "2
    // steps" of `sweep fig14`): with one step allowed the robot falls at every one; with two,
    // the rear foot, which the long first step leaves unloaded and lifted behind, closes up (the
    // feet alternate) and the robot recovers at all but one (74 N·s; not monotone). Single
    // points flip with changes to the controller (75 N·s was this test's point until the stepping
    // work's Kalman change), so the test takes the six.
    let with = |impulse, max_steps| {
        run_with(
            &[PushSpec::forward(impulse)],
            6.0,
            Tuning {
                max_steps,
                replan_every_ticks: 0,
                ..Tuning::default()
            },
        )
    };
    let mut recovered = 0;
    let mut first = None;
    for impulse in [68.0, 70.0, 72.0, 74.0, 76.0, 78.0] {
        let (_, one) = with(impulse, 1);
        let (cl, two) = with(impulse, 2);
        println!("{impulse} N·s forward: one step {one:?}; two steps {two:?}");
        assert!(!one.recovered, "{impulse} N·s: {one:?}");
        if two.recovered {
            recovered += 1;
            assert_eq!(two.steps, 2, "{impulse} N·s");
            first.get_or_insert(cl);
        }
    }
    assert!(recovered >= 4, "two steps recovered {recovered} of 6");
    // The first impulse two steps recover, looked at closely.
    let cl = first.unwrap();
    // The foot in the air in each swing: first one foot, then the other. (A swing begins from
    // LIFT, or straight from SHIFT when the body has already lifted the foot: the early swing.)
    let airborne: Vec<usize> = cl
        .log
        .windows(2)
        .filter(|w| {
            w[0].telemetry.phase != StepPhase::Swing && w[1].telemetry.phase == StepPhase::Swing
        })
        .map(|w| {
            let i = cl.log.iter().position(|s| s.t > w[1].t + 0.15).unwrap();
            let s = &cl.log[i];
            (0..2)
                .max_by(|a, b| s.feet[*a][2].total_cmp(&s.feet[*b][2]))
                .unwrap()
        })
        .collect();
    assert_eq!(airborne.len(), 2);
    assert_ne!(airborne[0], airborne[1], "the same foot stepped twice");
    // Both feet moved forward, and where the estimator holds them is where they are: the
    // lifted rear foot was recorded again where it came down (left minus right, x and y,
    // within 4 cm of the plant's). Measured: 3.8 cm in x. The closing step's foot skids 9 cm
    // at 2-4 m/s after its first contact, and its first record is already 3.3 cm behind it: the
    // legged odometry from the other foot, not the re-recording, is what is off (at 68 N·s,
    // before the standing goal followed the feet, the same check was within 2 cm).
    let (first, last) = (cl.log.first().unwrap(), cl.log.last().unwrap());
    for f in 0..2 {
        assert!(
            last.feet[f][0] - first.feet[f][0] > 0.15,
            "foot {f} did not step: {}",
            last.feet[f][0] - first.feet[f][0]
        );
    }
    for a in 0..2 {
        let est = (last.telemetry.feet[0][a] - last.telemetry.feet[1][a]) as f64;
        let truth = last.feet[0][a] - last.feet[1][a];
        println!("feet apart, axis {a}: estimated {est:.4} m, plant {truth:.4} m");
        assert!(
            (est - truth).abs() < 0.04,
            "axis {a}: estimated {est}, plant {truth}"
        );
    }
}

#[test]
fn side_steps_go_out_then_close_up_and_never_cross() {
    // SIDEWAYS_NS to the robot's right, past what standing holds (60 N·s, `sweep fig14`), with
    // side steps only (no cross-over): the right (downwind) foot steps out to the right, then
    // the left foot closes up beside it, at least the minimum step width away (no cross-step).
    // The robot still falls: sideways a side step catches less than standing holds at this
    // timing (LIPM: 24 against 49 N·s, `fig14::lipm_lateral_bound_ns`), so this push is beyond
    // both; the test is about where the feet go.
    let push = [PushSpec::from(Push {
        impulse_ns: SIDEWAYS_NS,
        heading_deg: -90.0,
        ..Push::default()
    })];
    let (cl, o) = run_with(
        &push,
        6.0,
        Tuning {
            cross_over: false,
            ..Tuning::default()
        },
    );
    println!("{SIDEWAYS_NS} N·s sideways: {o:?}");
    assert!(o.steps >= 2, "{o:?}");
    // Each step's footstep (y) and the estimator's feet, read at its touchdown.
    let steps: Vec<(f32, [[f32; 2]; 2])> = cl
        .log
        .windows(2)
        .filter(|w| {
            w[0].telemetry.phase == StepPhase::Swing && w[1].telemetry.phase == StepPhase::Touch
        })
        .map(|w| (w[1].telemetry.footstep[1], w[1].telemetry.feet))
        .collect();
    let first_y = cl.log[0].feet;
    let (step1, _) = steps[0];
    let (step2, feet2) = steps[1];
    println!("footsteps y: first {step1:.3}, second {step2:.3}; feet {feet2:?}");
    // First the right foot, out to the right.
    let right_landed = cl
        .log
        .iter()
        .find(|s| s.telemetry.phase == StepPhase::Touch)
        .map(|s| s.feet[1][1] - first_y[1][1])
        .unwrap();
    assert!(
        right_landed < -0.15,
        "right foot moved {right_landed} m in y"
    );
    assert!(step1 < -0.3, "first footstep {step1}");
    // Then the left foot, beside the right one where it landed, not across it.
    let right_y = feet2[1][1];
    let min_width = firmware::generated::MIN_STEP_WIDTH_M as f32;
    assert!(
        step2 - right_y >= min_width - 1e-3,
        "second footstep {step2} against the right foot at {right_y}"
    );
}

#[test]
fn diagonal_pushes_are_caught_by_the_upwind_foot_crossing_over() {
    // 55, 60 and 65 N·s on each diagonal with the default campaign's controller (two steps, the
    // first planned two footsteps ahead, no replanning). With side steps only the downwind foot
    // steps out diagonally and, its COP on the upwind foot, the lateral part of the capture
    // point runs away from the support (a side step catches 24 N·s sideways against standing's
    // 49, LIPM). With cross-over steps the upwind foot can cross in front of the downwind one (a
    // forward diagonal) or behind it (a backward one), the COP staying on the downwind foot
    // through the swing. Measured over the 12 pushes: cross-over steps recover 12, side steps
    // only 8 (they fall at 60 and 65 N·s forward-left, 65 back-left and back-right); single
    // points flip with controller changes, so the test takes the grid.
    use firmware::mpc::StepRegion;
    let mut counts = (0, 0);
    let mut crossings = 0;
    for (heading_deg, upwind, region) in [
        (45.0f64, hal::Side::Right, StepRegion::CrossFront),
        (-45.0, hal::Side::Left, StepRegion::CrossFront),
        (135.0, hal::Side::Right, StepRegion::CrossBehind),
        (-135.0, hal::Side::Left, StepRegion::CrossBehind),
    ] {
        for impulse in [55.0, 60.0, 65.0] {
            let push = [PushSpec::from(Push {
                impulse_ns: impulse,
                heading_deg,
                ..Push::default()
            })];
            let with = |cross_over| {
                run_with(
                    &push,
                    6.0,
                    Tuning {
                        max_steps: 2,
                        lookahead: 2,
                        replan_every_ticks: 0,
                        cross_over,
                        ..Tuning::default()
                    },
                )
            };
            let (_, side) = with(false);
            let (cl, o) = with(true);
            println!(
                "{impulse} N·s at {heading_deg}°: side steps only recovered {}, cross-over {}",
                side.recovered, o.recovered
            );
            counts.0 += usize::from(side.recovered);
            counts.1 += usize::from(o.recovered);
            // Where the first swing crosses over, it is the upwind foot's, across the downwind
            // one in front for a forward diagonal and behind for a backward one, landing at
            // least the clearance less 5 cm (the swing's landing error) fore or aft of it.
            let Some(first) = cl
                .log
                .iter()
                .find(|s| s.telemetry.phase == StepPhase::Swing)
                .map(|s| (s.telemetry.swing, s.telemetry.region))
            else {
                continue;
            };
            if !first.1.crosses() {
                continue;
            }
            crossings += 1;
            assert_eq!(first, (upwind, region), "{impulse} N·s at {heading_deg}°");
            let touch = first_touch(&cl);
            let [l, r] = cl.log[touch].feet;
            let (crossed, other) = if upwind == hal::Side::Left {
                (l, r)
            } else {
                (r, l)
            };
            assert!(
                (crossed[0] - other[0]).abs() > g::CROSS_CLEARANCE_M - 0.05,
                "{impulse} N·s at {heading_deg}°: {crossed:?} against {other:?}"
            );
        }
    }
    println!(
        "of 12: side steps only {}, cross-over {} ({crossings} crossed)",
        counts.0, counts.1
    );
    assert!(counts.1 >= 11, "{counts:?}");
    assert!(counts.0 + 3 <= counts.1, "{counts:?}");
    assert!(crossings >= 6, "{crossings} crossings");
}

/// The sideways push of the lateral-step test (N·s).
const SIDEWAYS_NS: f64 = 72.0;

/// Injected sensor trouble.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    /// `read` returns a timeout error.
    Error,
    /// `read` returns the same frame again (stale).
    Stale,
    /// One joint angle is NaN.
    NonFinite,
}

/// The simulated HAL with a fault injected into the sensor frames between `from` and `to` (s).
struct Faulty<'a> {
    hal: &'a mut SimHal,
    fault: Fault,
    window: (f64, f64),
    last: SensorFrame,
}

impl ErrorType for Faulty<'_> {
    type Error = SimError;
}

impl SensorSource for Faulty<'_> {
    fn read(&mut self, frame: &mut SensorFrame) -> Result<(), SimError> {
        let t = self.hal.robot.plant.time_s;
        let active = t >= self.window.0 && t < self.window.1;
        let r = self.hal.read(frame);
        if r.is_ok() {
            self.last = *frame;
        }
        if !active {
            return r;
        }
        match self.fault {
            Fault::Error => Err(SimError(ErrorKind::Timeout)),
            Fault::Stale => {
                *frame = self.last;
                Err(SimError(ErrorKind::Stale))
            }
            Fault::NonFinite => {
                frame.joint_position_rad[3] = f32::NAN;
                r
            }
        }
    }
}

/// The in-process controller with `fault` injected into its sensor frames and every valve
/// command checked, as a [`Brain`]: the closed loop logs the plant as for any run.
struct FaultyBrain {
    ctrl: Controller<f64>,
    fault: Fault,
    window: (f64, f64),
    last: SensorFrame,
    /// Modes in the order seen.
    modes: Vec<Mode>,
    /// Every valve command written was in range, and every feed-forward command finite and in
    /// range.
    commands_ok: bool,
}

impl Brain for FaultyBrain {
    fn servo(&mut self, hal: &mut SimHal) -> Result<(), host_sim::error::Error> {
        let mut probe = Probe { hal, ok: true };
        self.ctrl.servo_tick(&mut probe);
        self.commands_ok &= probe.ok;
        Ok(())
    }

    fn balance(&mut self, hal: &mut SimHal) -> Result<Telemetry, host_sim::error::Error> {
        let mut f = Faulty {
            hal,
            fault: self.fault,
            window: self.window,
            last: self.last,
        };
        self.ctrl.balance_tick(&mut f);
        self.last = f.last;
        let m = self.ctrl.mode();
        if self.modes.last() != Some(&m) {
            self.modes.push(m);
        }
        self.commands_ok &= self
            .ctrl
            .servo
            .v_ff
            .iter()
            .all(|v| v.abs() <= VALVE_FULL_SCALE as i32);
        Ok(self.ctrl.telemetry)
    }
}

/// Runs 4 s with `fault` between 1.0 s and `1.0 + length` s; returns whether every valve
/// command was in range, the modes seen, and the outcome measured on the plant's log (pelvis
/// height against its first sample, COM speed over the last 0.5 s), as for every closed-loop run.
fn run_fault(fault: Fault, length: f64) -> (bool, Vec<Mode>, Outcome) {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut cl =
        ClosedLoop::new(PRIMUS_URDF, &cfg, Tuning::default(), PLANT_MASS_SCALE, &[]).unwrap();
    let mut brain = FaultyBrain {
        ctrl: Controller::<f64>::new(Tuning::default()),
        fault,
        window: (1.0, 1.0 + length),
        last: SensorFrame::default(),
        modes: Vec::new(),
        commands_ok: true,
    };
    cl.run_with(&mut brain, 4.0).unwrap();
    (brain.commands_ok, brain.modes, cl.outcome())
}

/// Passes the servo's commands to the HAL and checks each one.
struct Probe<'a> {
    hal: &'a mut SimHal,
    ok: bool,
}

impl ErrorType for Probe<'_> {
    type Error = SimError;
}

impl LoadSource for Probe<'_> {
    fn read_loads(&mut self, frame: &mut LoadFrame) -> Result<(), SimError> {
        self.hal.read_loads(frame)
    }
}

impl ValveSink for Probe<'_> {
    fn write(&mut self, cmd: &ValveCommand) -> Result<(), SimError> {
        self.ok &= cmd.in_range();
        self.hal.write(cmd)
    }
}

#[test]
fn a_short_sensor_dropout_holds_the_last_command_and_keeps_balancing() {
    // 10 ms of read errors (4 ticks, below hold_ticks): no safe mode, still standing.
    let (ok, modes, o) = run_fault(Fault::Error, 0.01);
    assert!(ok, "a valve command was out of range");
    assert!(
        modes.iter().any(|m| matches!(m, Mode::Holding(_))),
        "{modes:?}"
    );
    assert!(
        !modes.iter().any(|m| matches!(m, Mode::Safe(_))),
        "{modes:?}"
    );
    assert_eq!(modes.last(), Some(&Mode::Balancing));
    assert!(o.recovered, "{o:?}");
}

#[test]
fn a_long_dropout_centres_the_valves_then_recovers() {
    // 0.3 s of errors: hold, then safe mode (valves centred: the joints are held by the oil),
    // then back to balancing after the recovery count; the robot still stands at the end.
    for fault in [Fault::Error, Fault::Stale, Fault::NonFinite] {
        let (ok, modes, o) = run_fault(fault, 0.3);
        assert!(ok, "{fault:?}: a valve command was out of range");
        assert!(
            modes.iter().any(|m| matches!(m, Mode::Safe(_))),
            "{fault:?}: {modes:?}"
        );
        assert_eq!(modes.last(), Some(&Mode::Balancing), "{fault:?}: {modes:?}");
        assert!(o.recovered, "{fault:?}: {o:?}");
    }
}

#[test]
fn the_step_takes_the_swing_time_chosen_online() {
    // Online timing with a single candidate of 0.6 s: the plan and the state machine take that
    // schedule, so the swing lasts longer than the configured 0.4 s: from the end of LIFT to
    // touchdown, which is declared on contact from 60 % of the swing on (the foot, descending
    // over the swing's second half, meets the floor ~0.1 s before the planned time; 0.50 s
    // measured) or up to 0.1 s late. Only the first swing is timed (a closing step may follow).
    // The slower step does not catch this push (6 steps and a fall, printed): the outcome is
    // not what the test is about.
    let push = [PushSpec::forward(52.0)];
    // The first swing's length (a closing step may follow it).
    let swing_time = |cl: &ClosedLoop| {
        let t: Vec<f64> = cl
            .log
            .iter()
            .skip_while(|s| s.telemetry.phase != StepPhase::Swing)
            .take_while(|s| s.telemetry.phase == StepPhase::Swing)
            .map(|s| s.t)
            .collect();
        t.last().zip(t.first()).map_or(0.0, |(b, a)| b - a)
    };
    let (configured, fast) = run(&push, 6.0);
    let mut tuning = Tuning::default();
    tuning.swing_candidates_s[0] = 0.6;
    let (chosen, o) = run_with(&push, 6.0, tuning);
    let (a, b) = (swing_time(&configured), swing_time(&chosen));
    println!("swing: configured {a:.3} s, chosen 0.6 s candidate {b:.3} s; {o:?}");
    assert!(a < 0.42 && fast.recovered, "configured swing {a}, {fast:?}");
    assert!(b > a + 0.1 && b < 0.71, "chosen swing {b}");
    assert!(o.steps >= 1, "{o:?}");
}
