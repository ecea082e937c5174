//! Real-time factor of the plant: simulated seconds per wall second, one thread, the full model
//! (21 DOF floating base, 8 foot-corner contacts, 15 hydraulic actuators) at 20 kHz, standing
//! under the joint PD of the plant-validation test.
//! `cargo bench -p host-sim --bench realtime`; `REALTIME_SECONDS=0.05 REALTIME_REPEATS=1` makes a
//! short run for an instruction count (`valgrind --tool=callgrind`), the figure to compare on a
//! noisy machine; `REALTIME_HZ=10000` steps at 10 kHz with the semi-implicit integrator
//! (`host-sim push --physics-hz`); `REALTIME_FAST=1` runs the fast kernel (`sim::Kernel::Fast`:
//! the block-structured ABA) instead of the reference.

use host_sim::config::PlantConfig;
use host_sim::dynamics::PRIMUS_URDF;
use host_sim::robot::{Integrator, Robot};
use host_sim::sim::Kernel;
use std::time::Instant;

fn main() {
    let cfg = PlantConfig::checked_in().expect("config");
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let sim_s = env("REALTIME_SECONDS", 5.0);
    let repeats = env("REALTIME_REPEATS", 3.0) as usize;
    let kernel = if env("REALTIME_FAST", 0.0) != 0.0 {
        Kernel::Fast
    } else {
        Kernel::Reference
    };
    let hz = env("REALTIME_HZ", host_sim::sim_hal::PHYSICS_HZ as f64) as u64;
    let mut best: f64 = 0.0;
    for _ in 0..repeats {
        let mut robot = Robot::new(PRIMUS_URDF, &cfg).expect("robot");
        robot.set_integrator(Integrator::for_rate_hz(hz));
        robot.plant.kernel = kernel;
        let q0 = robot.nominal(&cfg);
        let n = q0.len();
        let dt = 1.0 / hz as f64;
        let mut valve = vec![0.0; n];
        let t0 = Instant::now();
        for _ in 0..(sim_s / dt) as usize {
            robot.pd_stand(&q0, &mut valve);
            assert!(robot.step(dt, &valve));
        }
        let wall = t0.elapsed().as_secs_f64();
        best = best.max(sim_s / wall);
        println!(
            "simulated {sim_s} s at {} kHz in {wall:.3} s: real-time factor {:.1}× ({:.2} µs per physics step)",
            hz as f64 / 1000.0,
            sim_s / wall,
            wall / (sim_s / dt) * 1e6
        );
    }
    println!("best real-time factor: {best:.1}× (goal ≥ 20×)");
}
