//! Which runs of the stepping campaign each of the stepping work's fixes decides: for every fix,
//! the runs (of those that step, at a campaign seed) that recover with the controller as configured
//! and fall, or fail to come to rest, with that fix turned off.
//! `host-sim/tests/stepping_failures.rs` takes its runs from this list; re-run it after a
//! controller change, since single runs near a threshold tip either way.
//!
//! `cargo run --release -p host-sim --example stepping_contrasts [-- --seed 11 --runs 600]
//! [--fix TEXT]` (two threads; about 3 minutes per fix at 600 runs on 2 cores; `--fix` keeps
//! the fixes whose name contains TEXT).

use firmware::controller::Tuning;
use host_sim::campaign::{Base, Spec, run_tweaked};
use host_sim::push::PlantFiles;

type Tweak = fn(&mut Tuning);

/// The fixes, by name, and how to turn each off.
const FIXES: [(&str, Tweak); 7] = [
    ("cross-over steps", |t| t.cross_over = false),
    ("contact friction 0.3 (off: 0.6)", |t| {
        t.contact.friction = 0.6
    }),
    ("settling margins (off: the standing ones)", |t| {
        t.settling_margin_m = t.step_margin_m
    }),
    ("gyro yaw (off: the fixed foot's record)", |t| {
        t.foot_yaw_tau_s = 0.0
    }),
    ("COM filter's force walk 0.5 N per tick (off: 1 N)", |t| {
        t.kalman.q[3] = 1.0
    }),
    (
        "early swing of an airborne foot (off: held to the planned lift-off)",
        |t| t.early_swing = false,
    ),
    ("hull trigger with its dwell (off: the box alone)", |t| {
        t.hull_trigger = false
    }),
];

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let value = |flag: &str, default: u64| {
        args.iter()
            .position(|a| a == flag)
            .and_then(|i| args.get(i + 1))
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let mut spec = Spec::from_toml(include_str!("../../tests/campaigns/stepping.toml"))
        .expect("the checked-in spec");
    spec.seed = value("--seed", 11);
    spec.runs = value("--runs", 600) as usize;
    let base = Base::load(&PlantFiles::default()).expect("the checked-in plant");
    let run = |k: usize, tweak: Option<Tweak>| {
        run_tweaked(&spec, &base, k, &|t| tweak.iter().for_each(|f| f(t)))
            .expect("a run")
            .outcome()
    };
    let progress = |_: usize, _: usize| {};
    // The runs that step and recover as configured.
    let now = host_sim::sweep::parallel_map(spec.runs, 2, &progress, &|k| run(k, None));
    let kept: Vec<usize> = (0..spec.runs)
        .filter(|&k| now[k].recovered && now[k].steps > 0)
        .collect();
    println!(
        "seed {}: {} of {} runs step and recover as configured",
        spec.seed,
        kept.len(),
        spec.runs
    );
    let only = args
        .iter()
        .position(|a| a == "--fix")
        .and_then(|i| args.get(i + 1));
    for (name, tweak) in FIXES
        .into_iter()
        .filter(|(n, _)| only.is_none_or(|o| n.contains(o.as_str())))
    {
        let off =
            host_sim::sweep::parallel_map(kept.len(), 2, &progress, &|i| run(kept[i], Some(tweak)));
        let decided: Vec<usize> = kept
            .iter()
            .zip(&off)
            .filter(|(_, o)| !o.recovered)
            .map(|(k, _)| *k)
            .collect();
        println!(
            "{name}: {} runs fall without it: {decided:?}",
            decided.len()
        );
    }
}
