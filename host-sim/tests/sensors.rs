//! Sensors: bit-reproducible from the seed, noise and quantisation as configured, the delay as
//! configured, and physically right in quiet stance (F/T carry m·g, the accelerometer reads +g).

use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::robot::Robot;
use host_sim::sensors::Sensors;

const DT: f64 = 5e-5;

/// Stands the robot (joint PD through the load loop) for `secs`, sampling the sensors every step
/// and collecting (time, true joint angles in HAL order, delivered frame).
fn stand(cfg: &PlantConfig, secs: f64) -> (Vec<hal::sensors::SensorFrame>, Vec<Vec<f64>>, f64) {
    let mut robot = Robot::new(PRIMUS_URDF, cfg).unwrap();
    let mut sensors = Sensors::new(&robot, cfg.sensors, cfg.feet.ft_sensor_origin).unwrap();
    let q0 = robot.nominal(cfg);
    let n = q0.len();
    let names = robot
        .plant
        .model
        .joint_names()
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>();
    let map: Vec<usize> = hal::JOINT_NAMES
        .iter()
        .map(|h| names.iter().position(|n| n == h).unwrap())
        .collect();
    let mut valve = vec![0.0; n];
    let mut frames = Vec::new();
    let mut truth = Vec::new();
    let mut history: Vec<(f64, Vec<f64>)> = Vec::new();
    for _ in 0..(secs / DT) as usize {
        robot.pd_stand(&q0, &mut valve);
        assert!(robot.step(DT, &valve));
        sensors.sample(&robot);
        history.push((
            robot.plant.time_s,
            map.iter().map(|&j| robot.plant.state.q[j]).collect(),
        ));
        if let Some(f) = sensors.deliver(robot.plant.time_s) {
            // The truth at the frame's sample time: seq counts samples from 0.
            truth.push(history[f.seq as usize].1.clone());
            frames.push(f);
        }
    }
    (frames, truth, robot.plant.model.total_mass())
}

#[test]
fn frames_are_bit_reproducible_from_the_seed() {
    let cfg = PlantConfig::checked_in().unwrap();
    let (a, _, _) = stand(&cfg, 0.05);
    let (b, _, _) = stand(&cfg, 0.05);
    assert_eq!(a, b);
    let mut other = cfg.clone();
    other.sensors.seed += 1;
    let (c, _, _) = stand(&other, 0.05);
    assert_ne!(a, c);
}

#[test]
fn noise_quantisation_delay_and_physics_are_as_configured() {
    let cfg = PlantConfig::checked_in().unwrap();
    let p = cfg.sensors;
    let (frames, truth, mass) = stand(&cfg, 2.0);
    // Delay: the first frame arrives after delay_s, one per step from then on.
    let expected = (2.0 / DT) as usize - (p.delay_s / DT).round() as usize;
    assert!(
        (frames.len() as i64 - expected as i64).abs() <= 1,
        "{} frames, expected {expected}",
        frames.len()
    );
    // Potentiometers: multiples of the resolution; error = bias + noise ⊕ quantisation.
    let mut errs = vec![Vec::new(); hal::N_JOINTS];
    for (f, t) in frames.iter().zip(&truth) {
        for k in 0..hal::N_JOINTS {
            let m = f.joint_position_rad[k] as f64;
            let steps = m / p.pot_resolution_rad;
            assert!((steps - steps.round()).abs() < 2e-2, "not quantised: {m}");
            errs[k].push(m - t[k]);
        }
    }
    let mut sd_sum = 0.0;
    for e in &errs {
        let mean = e.iter().sum::<f64>() / e.len() as f64;
        assert!(
            mean.abs() <= p.pot_bias_rad + 1e-4,
            "bias {mean} beyond ±{}",
            p.pot_bias_rad
        );
        sd_sum += (e.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / e.len() as f64).sqrt();
    }
    let sd = sd_sum / hal::N_JOINTS as f64;
    let want = (p.pot_noise_rad.powi(2) + p.pot_resolution_rad.powi(2) / 12.0).sqrt();
    println!("potentiometer noise σ {sd:.3e} rad (configured ⊕ quantisation {want:.3e})");
    // The figure of docs/plant.md: the configured noise to 1 %.
    assert!((sd - want).abs() < 0.01 * want, "{sd} vs {want}");
    // Quiet stance: the two F/T sensors carry the weight; the accelerometer reads +g up.
    let last = frames.last().unwrap();
    let fz = last.feet[0].force_n[2] + last.feet[1].force_n[2];
    println!(
        "F/T vertical sum {fz:.1} N (m·g = {:.1} N), accel z {:.3} m/s²",
        mass * 9.80665,
        last.imu.accel_mps2[2]
    );
    assert!((fz as f64 - mass * 9.80665).abs() < 0.01 * mass * 9.80665);
    assert!(
        (last.imu.accel_mps2[2] as f64 - 9.80665).abs()
            < 3.0 * p.accel_noise_mps2 + p.accel_bias_mps2 + 0.02
    );
}
