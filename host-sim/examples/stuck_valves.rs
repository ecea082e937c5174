//! The stuck-valve fault over noise seeds and offsets (README, "Faults"): every valve in turn
//! stuck from 0.5 s, the 30 N·s forward push at 1 s, 5 s after it; with the stuck-valve watch and
//! without it. Prints a line per run and a summary per (seed, offset set, watch).
//!
//! `cargo run --release -p host-sim --example stuck_valves [-- --offsets 0.05 -0.05 --seeds default 2]`
//! (defaults: offsets ±1 %, ±2 %; the default noise seed and seeds 2 and 3; both watch settings).

use host_sim::closed_loop::ClosedLoop;
use host_sim::faults::StuckValve;
use host_sim::push::{PushArgs, setup_push};

/// One run's outcome.
struct Run {
    recovered: bool,
    /// Isolated joint and the time after the fault it was isolated (s).
    isolated: Option<(usize, f64)>,
    /// How far the isolated joint moved from then to the end (rad).
    held_within_rad: f64,
}

const FROM_S: f64 = 0.5;

/// (watch on, noise seed, HAL joint, opening).
type Case = (bool, Option<u64>, usize, f64);

fn run(joint: usize, opening: f64, seed: Option<u64>, watch: bool) -> Run {
    let a = PushArgs {
        impulse_ns: 30.0,
        after_s: 5.0,
        seed,
        ..PushArgs::default()
    };
    let (mut cl, seconds): (ClosedLoop, f64) = setup_push(&a).expect("the push sets up");
    if !watch {
        cl.ctrl.valve_watch.settings.threshold = f32::INFINITY;
    }
    cl.hal.faults.stuck_valve = Some(StuckValve {
        joint,
        opening,
        from_s: FROM_S,
    });
    cl.run(seconds).expect("the run");
    let log = &cl.log;
    let first = log.iter().position(|s| s.telemetry.isolated != 0);
    let isolated = first.map(|k| {
        let j = log[k].telemetry.isolated.trailing_zeros() as usize;
        (j, log[k].t - FROM_S)
    });
    let held_within_rad = first.map_or(0.0, |k| {
        let q0 = log[k].joint_pos[joint];
        log[k..]
            .iter()
            .map(|s| (s.joint_pos[joint] - q0).abs())
            .fold(0.0, f64::max)
    });
    Run {
        recovered: cl.outcome().recovered,
        isolated,
        held_within_rad,
    }
}

/// The values after `flag` up to the next flag.
fn values(args: &[String], flag: &str) -> Option<Vec<String>> {
    let k = args.iter().position(|a| a == flag)?;
    Some(
        args[k + 1..]
            .iter()
            .take_while(|a| !a.starts_with("--"))
            .cloned()
            .collect(),
    )
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let offsets: Vec<f64> = values(&args, "--offsets")
        .map_or(vec![0.01, -0.01, 0.02, -0.02], |v| {
            v.iter().map(|x| x.parse().expect("an offset")).collect()
        });
    let seeds: Vec<Option<u64>> =
        values(&args, "--seeds").map_or(vec![None, Some(2), Some(3)], |v| {
            v.iter()
                .map(|x| (x != "default").then(|| x.parse().expect("a seed")))
                .collect()
        });
    let mut cases: Vec<Case> = Vec::new();
    for watch in [true, false] {
        for &seed in &seeds {
            for j in 0..hal::N_JOINTS {
                for &v in &offsets {
                    cases.push((watch, seed, j, v));
                }
            }
        }
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&(watch, seed, j, v)) = cases.get(k) else {
                        break;
                    };
                    let r = run(j, v, seed, watch);
                    done.lock().expect("no worker panicked").push((k, r));
                }
            });
        }
    });
    let mut done = done.into_inner().expect("no worker panicked");
    done.sort_by_key(|d| d.0);
    let seed_name = |s: Option<u64>| s.map_or("default".to_string(), |s| s.to_string());
    for ((watch, seed, j, v), (_, r)) in cases.iter().zip(&done) {
        println!(
            "watch {} seed {:>7} {:>14} {v:+.2}: {:9} isolated {:?} held within {:.3} rad",
            if *watch { "on " } else { "off" },
            seed_name(*seed),
            hal::JOINT_NAMES[*j],
            if r.recovered { "recovered" } else { "fell" },
            r.isolated
                .map(|(k, t)| (hal::JOINT_NAMES[k], (t * 1000.0).round() / 1000.0)),
            r.held_within_rad
        );
    }
    println!();
    for watch in [true, false] {
        for &seed in &seeds {
            let rs: Vec<(&Case, &Run)> = cases
                .iter()
                .zip(done.iter().map(|d| &d.1))
                .filter(|(c, _)| c.0 == watch && c.1 == seed)
                .collect();
            let recovered = rs.iter().filter(|(_, r)| r.recovered).count();
            let found: Vec<f64> = rs
                .iter()
                .filter_map(|(c, r)| r.isolated.filter(|i| i.0 == c.2).map(|i| i.1))
                .collect();
            let wrong = rs
                .iter()
                .filter(|(c, r)| r.isolated.is_some_and(|i| i.0 != c.2))
                .count();
            let mut sorted = found.clone();
            sorted.sort_by(f64::total_cmp);
            let held = rs
                .iter()
                .map(|(_, r)| r.held_within_rad)
                .fold(0.0, f64::max);
            let range = match (sorted.first(), sorted.last()) {
                (Some(a), Some(b)) => format!(
                    "{a:.2}-{b:.2} s after it stuck (median {:.2})",
                    sorted[sorted.len() / 2]
                ),
                _ => "-".into(),
            };
            println!(
                "watch {}, seed {}, offsets {offsets:?}: {recovered} of {} recovered; found {} ({range}), a wrong valve {wrong}; isolated joints held within {held:.3} rad",
                if watch { "on" } else { "off" },
                seed_name(seed),
                rs.len(),
                found.len(),
            );
        }
    }
}
