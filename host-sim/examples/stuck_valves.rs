//! The stuck-valve fault over noise seeds and offsets (docs/results/faults.md): every valve in turn
//! stuck from 0.5 s, the 30 N·s forward push at 1 s, 5 s after it; with the stuck-valve watch and
//! without it. Prints a line per run and a summary per (seed, offset set, watch).
//!
//! `cargo run --release -p host-sim --example stuck_valves [-- --offsets 0.05 -0.05 --seeds default 2]`
//! (defaults: offsets ±1 %, ±2 %; the default noise seed and seeds 2 and 3; both watch settings).
//!
//! `-- --healthy`: no valve stuck; pushes of 0-70 N·s from four headings, each run's largest
//! filtered mismatch of any valve while the robot is up and whether a valve was isolated (what
//! the threshold must stay above). `--filter-s S --threshold T --hold-s H` set the watch's
//! settings in either mode (default: `controller.toml`'s).

use firmware::servo::ValveWatchSettings;
use host_sim::closed_loop::ClosedLoop;
use host_sim::faults::StuckValve;
use host_sim::push::{Push, PushArgs, setup_push};
use host_sim::sweep::parallel_map;

/// Worker threads: every core.
fn threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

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

/// The watch's settings from `--filter-s`, `--threshold` and `--hold-s` (balance ticks of
/// 2.5 ms), over the configured ones.
fn settings(args: &[String], mut s: ValveWatchSettings) -> ValveWatchSettings {
    let one = |flag: &str| {
        values(args, flag).map(|v| v[0].parse::<f32>().expect("a number after the flag"))
    };
    if let Some(f) = one("--filter-s") {
        s.filter_s = f;
    }
    if let Some(t) = one("--threshold") {
        s.threshold = t;
    }
    if let Some(h) = one("--hold-s") {
        s.ticks = (h * 400.0).round() as u16;
    }
    s
}

fn run(joint: usize, opening: f64, seed: Option<u64>, watch: bool, args: &[String]) -> Run {
    let mut a = PushArgs {
        after_s: 5.0,
        ..PushArgs::with_push(Push::forward(30.0))
    };
    a.plant.seed = seed;
    let (mut cl, seconds): (ClosedLoop, f64) = setup_push(&a).expect("the push sets up");
    cl.ctrl.valve_watch.settings = settings(args, cl.ctrl.valve_watch.settings);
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

/// No valve stuck, a push of `impulse_ns` from `heading_deg`: recovered, the largest filtered
/// mismatch of any valve while the pelvis is above 80 % of its start height (and its joint), and
/// the valve isolated, if any.
fn healthy(
    impulse_ns: f64,
    heading_deg: f64,
    args: &[String],
) -> (bool, f32, usize, Option<usize>) {
    let a = PushArgs {
        after_s: 4.0,
        ..PushArgs::with_push(Push::forward(impulse_ns).toward(heading_deg))
    };
    let (mut cl, seconds) = setup_push(&a).expect("the push sets up");
    cl.ctrl.valve_watch.settings = settings(args, cl.ctrl.valve_watch.settings);
    let (mut worst, mut at) = (0.0f32, 0);
    let mut z0 = None;
    while cl.hal.robot.plant.time_s < seconds {
        cl.run(1.0 / 400.0).expect("the run");
        let z = cl.log.last().map_or(0.0, |s| s.pelvis[2]);
        let start = *z0.get_or_insert(z);
        if z > 0.8 * start {
            for (j, m) in cl.ctrl.valve_watch.mismatch.iter().enumerate() {
                if m.abs() > worst {
                    (worst, at) = (m.abs(), j);
                }
            }
        }
    }
    (cl.outcome().recovered, worst, at, cl.ctrl.stuck_valve())
}

fn healthy_main(args: &[String]) {
    let cases: Vec<(f64, f64)> = [0.0, 30.0, 45.0, 52.0, 60.0, 70.0]
        .iter()
        .flat_map(|&i| [0.0, 90.0, 180.0, 225.0].map(|h| (i, h)))
        .collect();
    let done = parallel_map(cases.len(), threads(), &|_, _| {}, &|k| {
        let (i, h) = cases[k];
        healthy(i, h, args)
    });
    for ((i, h), (rec, worst, at, iso)) in cases.iter().zip(&done) {
        println!(
            "push {i:4.0} N·s from {h:5.0}°: {:9} largest mismatch while up {worst:.3} ({}), isolated {:?}",
            if *rec { "recovered" } else { "fell" },
            hal::JOINT_NAMES[*at],
            iso.map(|j| hal::JOINT_NAMES[j])
        );
    }
    let recovered = done.iter().filter(|d| d.0);
    let worst = recovered.clone().map(|d| d.1).fold(0.0f32, f32::max);
    let false_alarms = recovered.clone().filter(|d| d.3.is_some()).count();
    println!(
        "\n{} of {} recovered; over them the largest mismatch while up {worst:.3}, a valve isolated in {false_alarms}",
        recovered.count(),
        cases.len()
    );
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.iter().any(|a| a == "--healthy") {
        healthy_main(&args);
        return;
    }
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
    let done: Vec<Run> = parallel_map(cases.len(), threads(), &|_, _| {}, &|k| {
        let (watch, seed, j, v) = cases[k];
        run(j, v, seed, watch, &args)
    });
    let seed_name = |s: Option<u64>| s.map_or("default".to_string(), |s| s.to_string());
    for ((watch, seed, j, v), r) in cases.iter().zip(&done) {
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
                .zip(done.iter())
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
