//! The firmware's hydraulic torque loop alone (5 kHz fixed-point load feedback + 400 Hz Φ/Ψ and
//! bias integrator) driving one host-sim actuator on a blocked joint: torque-tracking speed and
//! the steady-state error with a valve bias.

use firmware::controller::Tuning;
use firmware::servo::{JointServo, TorqueLoop, moment_arm};
use firmware::wbc::model::N_JOINTS;
use hal::valves::VALVE_FULL_SCALE;
use host_sim::config::PlantConfig;
use host_sim::hydraulics::{Actuator, HydraulicParams};

const KNEE: usize = 3;

/// Runs `seconds` with the desired torque `tau(t)` and a valve bias (normalised) added after the
/// servo; returns (t, desired, actual torque) at 400 Hz.
fn run(tau: impl Fn(f64) -> f64, bias: f64, k_tau: f32, seconds: f64) -> Vec<(f64, f64, f64)> {
    let cfg = PlantConfig::checked_in().unwrap();
    let limits = firmware::generated_robot::JOINT_LIMITS_RAD[KNEE];
    let p: HydraulicParams = cfg.hydraulics.for_joint((limits[0], limits[1]));
    let mut act = Actuator::new(&p);
    let mut ts = Tuning::default().torque;
    ts.k_tau = k_tau;
    let mut tl = TorqueLoop::new(ts);
    let mut servo = JointServo::new(ts.ku_q16());
    servo.enabled = true;
    let q = 1.0f64; // blocked at the nominal knee angle
    let mut valve = 0.0f64;
    let mut out = Vec::new();
    let steps = (seconds * 20_000.0) as usize;
    for k in 0..steps {
        let t = k as f64 / 20_000.0;
        if k % 50 == 0 {
            let mut td = [0.0f32; N_JOINTS];
            td[KNEE] = tau(t) as f32;
            let mut load = [0.0f32; N_JOINTS];
            load[KNEE] = act.force_n as f32;
            let mut qa = [0.0f32; N_JOINTS];
            qa[KNEE] = q as f32;
            servo.v_ff = tl.update(&td, &qa, &[0.0; N_JOINTS], &load, 0.0025);
            out.push((t, tau(t), p.moment_arm(q) * act.force_n));
        }
        if k % 4 == 0 {
            let mut loads = [0i32; N_JOINTS];
            loads[KNEE] = act.force_n.round() as i32;
            let mut cmd = [0i16; N_JOINTS];
            servo.tick(&loads, &mut cmd);
            valve = cmd[KNEE] as f64 / VALVE_FULL_SCALE as f64 + bias;
        }
        act.step(&p, 1.0 / 20_000.0, valve, q, 0.0);
    }
    out
}

#[test]
fn controller_moment_arm_matches_the_plant_linkage() {
    let cfg = PlantConfig::checked_in().unwrap();
    for j in 0..N_JOINTS {
        let l = firmware::generated_robot::JOINT_LIMITS_RAD[j];
        let p = cfg.hydraulics.for_joint((l[0], l[1]));
        for q in [l[0] + 0.1, 0.5 * (l[0] + l[1]), l[1] - 0.1] {
            let (fw, plant) = (moment_arm(j, q as f32) as f64, p.moment_arm(q));
            assert!(
                (fw - plant).abs() < 1e-5,
                "joint {j} at {q}: {fw} vs {plant}"
            );
        }
    }
}

#[test]
fn torque_step_reaches_90_percent_in_5_ms() {
    let log = run(|t| if t >= 0.1 { 100.0 } else { 0.0 }, 0.0, 2.0, 0.6);
    let rise = log
        .iter()
        .find(|(t, _, a)| *t > 0.1 && *a >= 90.0)
        .map(|(t, _, _)| t - 0.1)
        .expect("reaches 90 %");
    let end = log.last().unwrap().2;
    println!(
        "torque step 0→100 N·m: 90 % after {:.1} ms, final {end:.2} N·m",
        rise * 1e3
    );
    // A first-order loop reaching 90 % in t90 has bandwidth ≈ 2.3/(2π t90).
    let bandwidth_hz = 2.3 / (2.0 * std::f64::consts::PI * rise);
    println!("equivalent first-order bandwidth {bandwidth_hz:.1} Hz");
    // The figures of docs/results/closed-loop.md: 90 % in 5 ms (one 0.2 ms servo tick of slack), ≈
    // 70 Hz, on target.
    assert!(rise <= 0.0052, "rise {rise}");
    assert!(
        (65.0..80.0).contains(&bandwidth_hz),
        "bandwidth {bandwidth_hz}"
    );
    assert!((end - 100.0).abs() < 0.5, "final {end}");
}

#[test]
fn the_bias_integrator_removes_the_steady_error_of_a_valve_bias() {
    // +2 % valve bias (640 counts): the local load loop alone leaves a load offset of
    // bias/K_u; the slow integrator of eq. 37 removes it.
    let err = |k_tau: f32| {
        let log = run(|_| 50.0, 0.02, k_tau, 3.0);
        let tail: Vec<_> = log.iter().filter(|(t, _, _)| *t > 2.5).collect();
        tail.iter().map(|(_, d, a)| a - d).sum::<f64>() / tail.len() as f64
    };
    let (without, with) = (err(0.0), err(2.0));
    println!(
        "steady torque error with a 2 % valve bias: {without:.2} N·m without the integrator, {with:.3} N·m with it"
    );
    // The figures of docs/results/closed-loop.md: 5.9 N·m without the integrator, 0.03 N·m with it.
    assert!(
        (5.8..6.0).contains(&without.abs()),
        "the bias shows without the integrator: {without}"
    );
    assert!(with.abs() < 0.035, "integrator leaves {with}");
}
