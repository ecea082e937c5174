//! Real-time factor of the closed loop: the demo push (4 s simulated: plant at 20 kHz with its
//! sensors, the firmware controller's 5 kHz servo and 400 Hz balance ticks behind the HAL), one
//! thread, without writing outputs (`host-sim push` prints its own figure with them).
//! `cargo bench -p host-sim --bench closed_loop`; `CLOSED_LOOP_AFTER=0.5 CLOSED_LOOP_REPEATS=1`
//! makes a short run for an instruction count under callgrind; `CLOSED_LOOP_HZ=10000` runs the
//! plant at 10 kHz (semi-implicit, `host-sim push --physics-hz`). Both plant kernels run
//! alternately (`--fast-plant`); `CLOSED_LOOP_KERNEL=reference` or `fast` runs one.

use host_sim::push::{PushArgs, run_push};
use host_sim::sim::Kernel;
use std::time::Instant;

fn main() {
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let mut a = PushArgs {
        after_s: env("CLOSED_LOOP_AFTER", PushArgs::default().after_s),
        ..PushArgs::default()
    };
    a.plant.physics_hz = env("CLOSED_LOOP_HZ", host_sim::sim_hal::PHYSICS_HZ as f64) as u64;
    let repeats = env("CLOSED_LOOP_REPEATS", 3.0) as usize;
    let sim_s = a.end_s();
    // Both plant kernels, alternating (the ratio is of the same minutes of this machine).
    let kernels: &[Kernel] = match std::env::var("CLOSED_LOOP_KERNEL").as_deref() {
        Ok("reference") => &[Kernel::Reference],
        Ok("fast") => &[Kernel::Fast],
        _ => &[Kernel::Reference, Kernel::Fast],
    };
    let mut best = vec![0.0f64; kernels.len()];
    for _ in 0..repeats {
        for (b, kernel) in best.iter_mut().zip(kernels) {
            let name = kernel.name();
            let t0 = Instant::now();
            let mut with_kernel = a.clone();
            with_kernel.plant.kernel = *kernel;
            let (_, o) = run_push(&with_kernel).expect("push");
            let wall = t0.elapsed().as_secs_f64();
            *b = b.max(sim_s / wall);
            println!(
                "{name:>9} kernel: demo push at {} kHz physics, {sim_s} s simulated in {wall:.3} s: real-time factor {:.1}× ({})",
                a.plant.physics_hz as f64 / 1000.0,
                sim_s / wall,
                if o.recovered { "recovered" } else { "fell" }
            );
        }
    }
    for (kernel, b) in kernels.iter().zip(&best) {
        let name = kernel.name();
        println!("best real-time factor, {name} kernel: {b:.1}× (goal ≥ 10×)");
    }
    if let [r, f] = best[..] {
        println!("fast / reference: ×{:.2}", f / r);
    }
}
