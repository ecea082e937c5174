//! Real-time factor of the plant: simulated seconds per wall second, one thread, the full model
//! (21 DOF floating base, 8 foot-corner contacts, 15 hydraulic actuators) at 20 kHz, standing
//! under the joint PD of the plant-validation test.
//! `cargo bench -p host-sim --bench realtime`; `REALTIME_SECONDS=0.05 REALTIME_REPEATS=1` makes a
//! short run for an instruction count (`valgrind --tool=callgrind`), the figure to compare on a
//! noisy machine; `REALTIME_HZ=10000` steps at 10 kHz with the semi-implicit integrator
//! (`host-sim push --physics-hz`). It runs both plant kernels (`sim::Kernel`: the reference and
//! the fast one, `--fast-plant`) alternately and prints their ratio; `REALTIME_KERNEL=reference`
//! or `fast` runs one (for a count).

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
    let hz = env("REALTIME_HZ", host_sim::sim_hal::PHYSICS_HZ as f64) as u64;
    // Both kernels, alternating, so the ratio is of the same minutes of this machine.
    let kernels: &[Kernel] = match std::env::var("REALTIME_KERNEL").as_deref() {
        Ok("reference") => &[Kernel::Reference],
        Ok("fast") => &[Kernel::Fast],
        _ => &[Kernel::Reference, Kernel::Fast],
    };
    let mut best = vec![0.0f64; kernels.len()];
    for _ in 0..repeats {
        for (b, kernel) in best.iter_mut().zip(kernels) {
            let name = kernel.name();
            let mut robot = Robot::new(PRIMUS_URDF, &cfg).expect("robot");
            robot.set_integrator(Integrator::for_rate_hz(hz));
            robot.plant.kernel = *kernel;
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
            *b = b.max(sim_s / wall);
            println!(
                "{name:>9} kernel: simulated {sim_s} s at {} kHz in {wall:.3} s: real-time factor {:.1}× ({:.2} µs per physics step)",
                hz as f64 / 1000.0,
                sim_s / wall,
                wall / (sim_s / dt) * 1e6
            );
        }
    }
    for (kernel, b) in kernels.iter().zip(&best) {
        let name = kernel.name();
        println!("best real-time factor, {name} kernel: {b:.1}× (goal ≥ 20×)");
    }
    if let [r, f] = best[..] {
        println!("fast / reference: ×{:.2}", f / r);
    }
}
