//! The simulated robot behind the HAL: a controller that sees only the HAL traits (sensor frames
//! in, valve commands out, at 400 Hz and 5 kHz) stands the robot; the HAL's contracts (stale
//! frames, out-of-range commands, the clock) hold.

use hal::clock::Clock;
use hal::sensors::{LoadFrame, LoadSource, SensorFrame, SensorSource};
use hal::valves::{VALVE_FULL_SCALE, ValveCommand, ValveSink};
use hal::{Error, ErrorKind, N_JOINTS};
use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::sim_hal::SimHal;

/// 400 Hz: PD torques from the measured joint angles (velocity by differences).
fn balance<H: SensorSource>(
    h: &mut H,
    q0: &[f64; N_JOINTS],
    prev: &mut Option<[f64; N_JOINTS]>,
    tau: &mut [f64; N_JOINTS],
) {
    let mut f = SensorFrame::default();
    if h.read(&mut f).is_err() {
        return; // keep the last torques
    }
    let q = f.joint_position_rad.map(|v| v as f64);
    let qd = prev
        .map(|p| std::array::from_fn::<f64, N_JOINTS, _>(|k| (q[k] - p[k]) * 400.0))
        .unwrap_or([0.0; N_JOINTS]);
    for k in 0..N_JOINTS {
        tau[k] = 3000.0 * (q0[k] - q[k]) - 30.0 * qd[k];
    }
    *prev = Some(q);
}

/// 5 kHz: the load loop, valve = K_u (τ/r − F_load), in valve counts.
fn servo<H: LoadSource + ValveSink>(h: &mut H, tau: &[f64; N_JOINTS], arm: &[f64; N_JOINTS]) {
    let mut l = LoadFrame::default();
    if h.read_loads(&mut l).is_err() {
        return;
    }
    let mut cmd = ValveCommand::default();
    for k in 0..N_JOINTS {
        let u = 2e-4 * (tau[k] / arm[k] - l.load_counts[k] as f64);
        cmd.valve_counts[k] = (u.clamp(-1.0, 1.0) * VALVE_FULL_SCALE as f64) as i16;
    }
    h.write(&cmd).expect("in range by construction");
}

#[test]
fn a_controller_that_sees_only_the_hal_stands_the_robot() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut sim = SimHal::new(PRIMUS_URDF, &cfg).unwrap();
    let nominal = sim.robot.nominal(&cfg);
    let q0: [f64; N_JOINTS] = std::array::from_fn(|k| nominal[sim.model_joint(k)]);
    // Moment arms at the nominal pose (the controller's actuator model, here exact).
    let arm: [f64; N_JOINTS] =
        std::array::from_fn(|k| sim.robot.params[sim.model_joint(k)].moment_arm(q0[k]));
    // Shared between the two ticks, as the torque command is on the robot.
    let tau = std::cell::Cell::new([0.0; N_JOINTS]);
    let mut prev = None;
    sim.physics_step().unwrap(); // one step, so the contacts have positions
    let com0 = sim.robot.com();
    let feet0 = sim.robot.feet();
    let (mut balance_ticks, mut servo_ticks) = (0, 0);
    sim.run(
        3.0,
        |h| {
            servo_ticks += 1;
            servo(h, &tau.get(), &arm);
        },
        |h| {
            balance_ticks += 1;
            let mut t = tau.get();
            balance(h, &q0, &mut prev, &mut t);
            tau.set(t);
        },
    )
    .unwrap();
    let com = sim.robot.com();
    println!(
        "3 s through the HAL: {balance_ticks} balance ticks, {servo_ticks} servo ticks, COM moved {:.2} mm, height {:.3} m",
        (com - com0).xy().norm() * 1e3,
        com.z
    );
    assert_eq!((balance_ticks, servo_ticks), (1200, 15000));
    // Standing: the COM stays high and over the feet (it sways ±2 cm under this plain PD, no
    // balance control yet), and the feet stay put.
    let feet = sim.robot.feet();
    assert!(com.z > 0.9, "COM height {}", com.z);
    assert!((com - com0).xy().norm() < 0.05);
    let mid = 0.5 * (feet[0] + feet[1]);
    assert!(
        (com.x - mid.x).abs() < 0.1 && (com.y - mid.y).abs() < 0.1,
        "COM over the support"
    );
    for i in 0..2 {
        assert!((feet[i] - feet0[i]).xy().norm() < 1e-3, "foot {i} slipped");
    }
    assert_eq!(sim.now().ticks, 3_000_050, "60 001 steps of 50 µs");
}

#[test]
fn stale_frames_and_out_of_range_commands_are_errors() {
    let cfg = PlantConfig::checked_in().unwrap();
    let mut sim = SimHal::new(PRIMUS_URDF, &cfg).unwrap();
    let mut f = SensorFrame::default();
    assert_eq!(
        sim.read(&mut f).unwrap_err().kind(),
        ErrorKind::Timeout,
        "nothing sampled yet"
    );
    for _ in 0..100 {
        sim.physics_step().unwrap();
    }
    assert!(sim.read(&mut f).is_ok());
    assert_eq!(
        sim.read(&mut f).unwrap_err().kind(),
        ErrorKind::Stale,
        "same frame twice"
    );
    sim.physics_step().unwrap();
    assert!(sim.read(&mut f).is_ok());
    let mut cmd = ValveCommand::default();
    cmd.valve_counts[0] = i16::MAX;
    assert_eq!(sim.write(&cmd).unwrap_err().kind(), ErrorKind::OutOfRange);
}

#[test]
fn valve_commands_take_effect_after_the_configured_delay() {
    let cfg = PlantConfig::checked_in().unwrap();
    let delay_steps = (cfg.hal.command_delay_s * 20_000.0).round() as usize;
    assert!(delay_steps >= 1);
    let mut sim = SimHal::new(PRIMUS_URDF, &cfg).unwrap();
    for _ in 0..10 {
        sim.physics_step().unwrap();
    }
    let k = 3; // l_knee in HAL order
    let j = sim.model_joint(k);
    let mut cmd = ValveCommand::default();
    cmd.valve_counts[k] = VALVE_FULL_SCALE;
    sim.write(&cmd).unwrap();
    // The spool only starts moving once the command reaches the valve.
    for s in 0..delay_steps + 2 {
        let before = sim.robot.actuators[j].spool;
        sim.physics_step().unwrap();
        let moved = sim.robot.actuators[j].spool != before;
        assert_eq!(
            moved,
            s >= delay_steps,
            "step {s} of the delay ({delay_steps} steps)"
        );
    }
}
