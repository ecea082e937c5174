//! Fault injection in closed loop: the firmware controller behind the
//! simulated robot's HAL with one fault each, injected on the plant's side
//! (`host_sim::faults`, `ClosedLoop::link`). Every outcome asserted is measured from the run: the
//! push tests' "recovered" (pelvis above 80 % of its start height throughout, COM slower than
//! 5 cm/s over the last 0.5 s, 5 s after the push), and what the controller reports (a fault
//! found, a valve isolated). docs/results/faults.md documents each behaviour. Every test but the
//! stuck valve's also asserts that no healthy valve was taken for stuck.

use firmware::controller::Telemetry;
use firmware::stepping::StepPhase;
use hal::Side;
use host_sim::closed_loop::{ClosedLoop, OffboardLink};
use host_sim::faults::{FloorStep, FtDropout, ImuFault, StuckLoadCell, StuckValve};
use host_sim::push::{Push, PushArgs, setup_push};
use host_sim::sweep::parallel_map;

/// A forward pelvis push of `impulse_ns` over 0.1 s at 1 s, then 5 s (above ~47 N·s the
/// controller steps).
fn push(impulse_ns: f64) -> PushArgs {
    PushArgs {
        after_s: 5.0,
        ..PushArgs::with_push(Push::forward(impulse_ns))
    }
}

/// The stepping push of the fault tests: 52 N·s, which the controller answers with one step.
const STEP_PUSH_NS: f64 = 52.0;

/// The closed loop of `a`, set up and not yet run, and the seconds it runs.
fn setup(a: &PushArgs) -> (ClosedLoop, f64) {
    setup_push(a).expect("the push sets up")
}

/// Runs until the controller reports SWING (at most `limit_s`); the time it did.
fn run_until_swing(cl: &mut ClosedLoop, limit_s: f64) -> f64 {
    while cl.hal.robot.plant.time_s < limit_s {
        cl.run(1.0 / 400.0).unwrap();
        if cl
            .log
            .last()
            .is_some_and(|s| s.telemetry.phase == StepPhase::Swing)
        {
            return cl.hal.robot.plant.time_s;
        }
    }
    panic!("no swing within {limit_s} s");
}

/// Runs to `end_s` of simulated time.
fn run_to(cl: &mut ClosedLoop, end_s: f64) {
    let left = end_s - cl.hal.robot.plant.time_s;
    if left > 0.0 {
        cl.run(left).unwrap();
    }
}

/// The swinging foot (the higher one).
fn swing_side(cl: &ClosedLoop) -> Side {
    let z = cl.hal.robot.feet_lowest_z();
    if z[0] > z[1] { Side::Left } else { Side::Right }
}

/// The valve the controller isolated while the robot was up (pelvis above 80 % of its start
/// height, as "recovered" counts it), and when: on a healthy robot a false alarm of the
/// stuck-valve watch. (Once the robot is down its joints move in ways no valve commanded, and
/// the watch may isolate one; the run has fallen already.)
fn isolated_while_up(cl: &ClosedLoop) -> Option<(u16, f64)> {
    let z0 = cl.log.first().map_or(0.0, |s| s.pelvis[2]);
    cl.log
        .iter()
        .take_while(|s| s.pelvis[2] > 0.8 * z0)
        .find(|s| s.telemetry.isolated != 0)
        .map(|s| (s.telemetry.isolated, s.t))
}

/// Recovered, and no valve taken for stuck (a healthy valve isolated: a false alarm).
fn assert_recovered(what: &str, cl: &ClosedLoop) {
    let o = cl.outcome();
    assert!(o.recovered, "{what}: {o:?}");
    assert_eq!(
        cl.ctrl.stuck_valve(),
        None,
        "{what}: a healthy valve isolated"
    );
}

#[test]
fn an_ft_dropout_through_the_touchdown_is_bridged_by_the_kinematics_and_recovers() {
    // The swing foot's F/T reads zero from mid-swing for 0.5 s, through the touchdown: the
    // controller finds the dropout, takes the foot's contact from the kinematics, lands, and
    // the sensor is trusted again once it reads.
    let (mut cl, seconds) = setup(&push(STEP_PUSH_NS));
    run_until_swing(&mut cl, 2.0);
    cl.run(0.05).unwrap();
    let side = swing_side(&cl);
    let t = cl.hal.robot.plant.time_s;
    cl.hal.faults.ft_dropout = Some(FtDropout {
        side,
        from_s: t,
        until_s: t + 0.5,
    });
    cl.run(0.1).unwrap();
    assert!(
        cl.ctrl.ft_dropped()[side.index()],
        "the dropout was not found"
    );
    run_to(&mut cl, seconds);
    assert!(!cl.ctrl.ft_dropped()[side.index()], "the sensor came back");
    let o = cl.outcome();
    assert!(o.steps >= 1, "{o:?}");
    assert_recovered("F/T dropout", &cl);
}

#[test]
fn a_touchdown_early_or_late_on_a_floor_two_cm_off_recovers() {
    // From the push on, the floor under a foot that lifts is 2 cm higher (the foot meets it
    // early) or lower (late, reaching down): the robot steps onto it and stands there.
    for h in [0.02, -0.02] {
        let a = push(STEP_PUSH_NS);
        let (mut cl, seconds) = setup(&a);
        cl.hal.faults.floor_step = Some(FloorStep {
            height_m: h,
            from_s: a.push().start_s,
        });
        cl.run(seconds).unwrap();
        let moved = cl.hal.fault_state.floor_moved;
        assert!(moved.iter().any(|m| *m), "{h}: no foot left the floor");
        // A foot over the moved floor stands on it at the end (its lowest corner within 5 mm).
        let z = cl.hal.robot.feet_lowest_z();
        for side in 0..2 {
            if moved[side] {
                assert!(
                    (z[side] - h).abs() < 0.005,
                    "{h}: foot {side} at {}",
                    z[side]
                );
            }
        }
        assert_recovered(&format!("floor {h:+} m"), &cl);
    }
}

#[test]
fn an_imu_bias_step_and_a_slow_drift_are_ridden_out() {
    // From 0.5 s: a 2° pitch step with a rate bias of 0.02 rad/s per axis, or a drift of 0.5°/s
    // in pitch and 0.2°/s in roll (2.8° and 1.1° by the end); a 40 N·s push at 1 s.
    let faults = [
        ImuFault {
            from_s: 0.5,
            rate_bias_rps: [0.02, -0.02, 0.02],
            tilt_rad: [0.0, 2f64.to_radians()],
            tilt_drift_rps: [0.0; 2],
        },
        ImuFault {
            from_s: 0.5,
            rate_bias_rps: [0.0; 3],
            tilt_rad: [0.0; 2],
            tilt_drift_rps: [0.2f64.to_radians(), 0.5f64.to_radians()],
        },
    ];
    for f in faults {
        let (mut cl, seconds) = setup(&push(40.0));
        cl.hal.faults.imu = Some(f);
        cl.run(seconds).unwrap();
        assert_recovered(&format!("{f:?}"), &cl);
    }
}

#[test]
fn a_stuck_load_cell_is_found_within_its_window_and_its_joint_position_servoed() {
    // Each joint's load cell in turn sticks at 0.5 s. The servo finds it once the count has
    // repeated for 10 ms (controller.toml, stuck_load_s) and position-servoes that joint; the robot
    // then answers the 52 N·s stepping push, or, with the torso-pitch cell stuck, a 45 N·s standing
    // push (the 52 N·s one it does not: measured, docs/results/faults.md). Finding the cell is
    // asserted for every joint. Recovering is a rate: with a knee's cell stuck the step is
    // recovered on about half of the sensor-noise seeds (l_knee: 6 of 14), and an ankle's now and
    // then, so what held on every seed measured is asserted: at least 13 of the 15 recover.
    let mut recovered = Vec::new();
    for j in 0..hal::N_JOINTS {
        let torso_pitch = hal::JOINT_NAMES[j] == "torso_pitch";
        let impulse = if torso_pitch { 45.0 } else { STEP_PUSH_NS };
        let (mut cl, seconds) = setup(&push(impulse));
        cl.hal.faults.stuck_load_cell = Some(StuckLoadCell {
            joint: j,
            from_s: 0.5,
        });
        run_to(&mut cl, 0.508);
        assert_eq!(cl.ctrl.stuck_load_cell(), None, "joint {j}: found early");
        run_to(&mut cl, 0.5125);
        assert_eq!(cl.ctrl.stuck_load_cell(), Some(j), "joint {j}: not found");
        run_to(&mut cl, seconds);
        let o = cl.outcome();
        println!("stuck load cell {}: {o:?}", hal::JOINT_NAMES[j]);
        assert_eq!(
            isolated_while_up(&cl),
            None,
            "joint {j}: a healthy valve isolated"
        );
        recovered.push(o.recovered);
    }
    let n = recovered.iter().filter(|r| **r).count();
    assert!(n >= 13, "{n} of 15 recovered");
}

/// A run with HAL joint `joint`'s spool stuck at `opening` from 0.5 s and the 30 N·s push at
/// 1 s, with the stuck-valve watch on or off.
#[derive(Debug)]
struct StuckValveRun {
    recovered: bool,
    /// The joint the controller isolated, and the time it did.
    isolated: Option<(usize, f64)>,
    /// How far the isolated joint moved from then to the end of the run (rad, the plant's).
    held_within_rad: f64,
}

fn stuck_valve_run(joint: usize, opening: f64, watch: bool) -> StuckValveRun {
    let (mut cl, seconds) = setup(&push(30.0));
    if !watch {
        cl.ctrl.valve_watch.settings.threshold = f32::INFINITY;
    }
    cl.hal.faults.stuck_valve = Some(StuckValve {
        joint,
        opening,
        from_s: 0.5,
    });
    cl.run(seconds).unwrap();
    let log = &cl.log;
    let first = log.iter().position(|s| s.telemetry.isolated != 0);
    let isolated = first.map(|k| {
        let bits = log[k].telemetry.isolated;
        assert_eq!(bits.count_ones(), 1, "one valve isolated: {bits:#b}");
        (bits.trailing_zeros() as usize, log[k].t)
    });
    let held_within_rad = first.map_or(0.0, |k| {
        let (j, q0) = (joint, log[k].joint_pos[joint]);
        log[k..]
            .iter()
            .map(|s| (s.joint_pos[j] - q0).abs())
            .fold(0.0, f64::max)
    });
    assert_eq!(
        cl.ctrl.stuck_valve(),
        isolated.map(|i| i.0),
        "the telemetry's isolation bits are the controller's"
    );
    StuckValveRun {
        recovered: cl.outcome().recovered,
        isolated,
        held_within_rad,
    }
}

#[test]
fn a_stuck_valve_is_found_isolated_and_its_joint_held_and_the_robot_recovers() {
    // Every valve in turn stuck at ±1 % and ±2 % of full opening from 0.5 s, a 30 N·s push at
    // 1 s. The controller's watch (firmware `servo::ValveWatch`) compares each valve's commanded
    // flow with its piston's travel; one that stays off by more than 0.25 of full opening for
    // 0.1 s is taken for stuck, its isolation valves closed (HAL `ValveCommand::isolate`) and its
    // joint held by the IK at its measured angle. Measured on three noise seeds
    // (docs/results/faults.md): all 180 recover; the valve is found in every case but the knees at
    // −1 % (which the balance absorbs unseen), never a wrong one; an isolated joint creeps by the
    // cross-piston leakage (plant.toml) up to 0.225 rad (a loaded knee) to the end of the run.
    let cases: Vec<(usize, f64)> = (0..hal::N_JOINTS)
        .flat_map(|j| [0.01, -0.01, 0.02, -0.02].map(|v| (j, v)))
        .collect();
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let runs = parallel_map(cases.len(), threads, &|_, _| {}, &|k| {
        let (j, v) = cases[k];
        stuck_valve_run(j, v, true)
    });
    let mut unseen = 0;
    for (&(j, v), r) in cases.iter().zip(&runs) {
        let name = hal::JOINT_NAMES[j];
        println!(
            "{name:>14} {v:+.2}: {}, isolated {:?}, held within {:.3} rad",
            if r.recovered { "recovered" } else { "fell" },
            r.isolated,
            r.held_within_rad
        );
        assert!(r.recovered, "{name} {v:+}: fell");
        match r.isolated {
            Some((k, t)) => {
                assert_eq!(k, j, "{name} {v:+}: another valve isolated");
                // Not before the fault and the watch's 0.1 s; the joint then holds.
                assert!(t >= 0.6, "{name} {v:+}: isolated at {t} s");
                assert!(r.held_within_rad < 0.25, "{name} {v:+}: {r:?}");
            }
            None => {
                // Only a valve stuck 1 % the way the balance pushes anyway goes unseen.
                assert_eq!(v, -0.01, "{name} {v:+}: not found");
                unseen += 1;
            }
        }
    }
    assert!(unseen <= 2, "{unseen} of the −1 % valves not found");
    // Without the watch the same knees stuck open fall (every seed measured).
    for j in [3, 9] {
        for v in [0.01, 0.02] {
            let r = stuck_valve_run(j, v, false);
            assert!(
                !r.recovered,
                "{} {v:+} without the watch: recovered",
                hal::JOINT_NAMES[j]
            );
            assert_eq!(r.isolated, None);
        }
    }
}

#[test]
fn sensor_frames_delayed_with_jitter_are_ridden_out() {
    // Every frame up to 3 ms later than the configured 2.5 ms, in order: some balance ticks
    // find no new frame (the controller holds its last command through them).
    let (mut cl, seconds) = setup(&push(STEP_PUSH_NS));
    cl.hal.sensors.set_jitter(0.003, 7);
    cl.run(seconds).unwrap();
    let stale = cl.log.last().map_or(0, |s| s.telemetry.bad_ticks);
    assert!(stale > 0, "the jitter left no tick without a frame");
    let o = cl.outcome();
    assert!(o.steps >= 1, "{o:?}");
    assert_recovered("jittered frames", &cl);
}

/// The longest run of consecutive log samples with the same telemetry (a balance tick that did
/// not run reports the last one again; every tick that runs changes its estimates). Compared as
/// printed, so that a NaN field (no plan yet) equals itself.
fn longest_repeat(log: &[Telemetry]) -> usize {
    let text: Vec<String> = log.iter().map(|t| format!("{t:?}")).collect();
    let (mut best, mut run) = (1, 1);
    for w in text.windows(2) {
        run = if w[0] == w[1] { run + 1 } else { 1 };
        best = best.max(run);
    }
    best
}

#[test]
fn a_balance_tick_that_misses_its_deadline_by_10_ms_is_ridden_out() {
    // The balance tick due during the push (1.05 s) or mid-swing runs 10 ms late (the four
    // ticks in between do not run); the servos keep the last feed-forward meanwhile.
    for during_swing in [false, true] {
        let (mut cl, seconds) = setup(&push(STEP_PUSH_NS));
        let at = if during_swing {
            run_until_swing(&mut cl, 2.0) + 0.05
        } else {
            1.05
        };
        cl.link = OffboardLink {
            command_delay_s: 0.0,
            stall: Some((at, 0.010)),
        };
        run_to(&mut cl, seconds);
        let tm: Vec<Telemetry> = cl.log.iter().map(|s| s.telemetry).collect();
        // The last tick before the stall, reported again for the four that did not run.
        assert_eq!(longest_repeat(&tm), 5, "swing {during_swing}");
        assert_recovered(&format!("stall, swing {during_swing}"), &cl);
    }
}

#[test]
fn balance_commands_5_ms_late_still_recover_the_stepping_push() {
    // The off-board link of the paper's robot: the 400 Hz feed-forward reaches the joint servos
    // 5 ms (two ticks) late. The run differs from the ideal link's and still recovers.
    let (mut ideal, seconds) = setup(&push(STEP_PUSH_NS));
    ideal.run(seconds).unwrap();
    let (mut late, _) = setup(&push(STEP_PUSH_NS));
    late.link.command_delay_s = 0.005;
    late.run(seconds).unwrap();
    let pelvis = |cl: &ClosedLoop| cl.log.iter().map(|s| s.pelvis).collect::<Vec<_>>();
    assert_ne!(pelvis(&ideal), pelvis(&late), "the delay changed nothing");
    let o = late.outcome();
    assert!(o.steps >= 1, "{o:?}");
    assert_recovered("balance commands 5 ms late", &late);
}
