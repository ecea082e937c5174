//! Real-time factor of the closed loop on each engine, in one run: the demo push (its 6 s, the
//! plant with its sensors, the firmware's 5 kHz servo and 400 Hz balance behind the HAL), one
//! thread, no outputs, on the native engine at its 20 kHz reference and on MuJoCo at 20 and
//! 10 kHz, alternating so that every figure is of the same minutes of this noisy machine.
//! `cargo bench -p host-sim --features mujoco --bench engines` (`.ci/install-mujoco` first);
//! `ENGINES_REPEATS=1` for a short run. The goal: MuJoCo ≥ 5× real time.

use host_sim::engine::EngineKind;
use host_sim::push::{PushArgs, run_push};
use std::time::Instant;

fn main() {
    let repeats = std::env::var("ENGINES_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3usize);
    let cases = [
        (EngineKind::Native, 20_000),
        (EngineKind::Mujoco, 20_000),
        (EngineKind::Mujoco, 10_000),
    ];
    let mut best = [0.0f64; 3];
    for _ in 0..repeats {
        for ((engine, hz), b) in cases.iter().zip(best.iter_mut()) {
            let mut a = PushArgs::default();
            a.plant.engine = *engine;
            a.plant.physics_hz = *hz;
            let sim_s = a.end_s();
            let t0 = Instant::now();
            let (_, o) = run_push(&a).expect("push");
            let wall = t0.elapsed().as_secs_f64();
            *b = b.max(sim_s / wall);
            println!(
                "{:>6} engine at {:>2} kHz: demo push, {sim_s} s simulated in {wall:.3} s: real-time factor {:.1}× ({})",
                engine.name(),
                hz / 1000,
                sim_s / wall,
                if o.recovered { "recovered" } else { "fell" }
            );
        }
    }
    for ((engine, hz), b) in cases.iter().zip(&best) {
        println!(
            "best real-time factor, {} at {} kHz: {b:.1}× ({:.2} of the native engine's)",
            engine.name(),
            hz / 1000,
            b / best[0]
        );
    }
    println!("goal: MuJoCo ≥ 5× real time");
}
