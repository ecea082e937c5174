//! Monte Carlo push campaigns: every run reproducible from its index, slices that merge into the
//! single process's result to the byte, the Wilson interval against its closed form, and the
//! checked-in CI campaign against the campaign targets (≥ 95 %, Wilson lower end ≥ 92 %).

use host_sim::campaign::{self, Base, Manifest, Record, Shard, Spec};
use host_sim::error::Error;
use host_sim::push::PlantFiles;
use std::path::{Path, PathBuf};

fn spec(name: &str) -> Spec {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/campaigns")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("checked-in campaign spec");
    Spec::from_toml(&text).expect("valid spec")
}

fn manifest(spec: &Spec, shard: Shard) -> Manifest {
    Manifest {
        spec: spec.clone(),
        shard,
        spec_path: "tests/campaigns/smoke.toml".into(),
        runs_override: None,
        seed_override: None,
        files: PlantFiles::default(),
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("campaign-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).expect("output file")
}

/// Two interleaved slices, merged, give the whole campaign's records and summary byte for byte;
/// a run alone (`--only-run`) gives the same record as inside the campaign.
#[test]
fn slices_merge_into_the_single_process_result_to_the_byte() {
    let s = spec("smoke.toml");
    let base = Base::load(&PlantFiles::default()).expect("checked-in plant");
    let quiet = |_: usize, _: usize| {};
    let whole = campaign::run(&s, &base, Shard::ALL, 2, &quiet);
    assert_eq!(whole.len(), s.runs);
    let one = tmp("whole");
    campaign::write_outputs(&one, &manifest(&s, Shard::ALL), &whole).expect("outputs");
    let mut dirs = Vec::new();
    for k in 0..2 {
        let shard = Shard { index: k, count: 2 };
        let part = campaign::run(&s, &base, shard, 1, &quiet);
        assert_eq!(part.len(), shard.runs(s.runs).len());
        let d = tmp(&format!("shard{k}"));
        campaign::write_outputs(&d, &manifest(&s, shard), &part).expect("outputs");
        dirs.push(d);
    }
    // Given in the other order: the merge sorts.
    dirs.reverse();
    let (m, merged) = campaign::merge(&dirs).expect("slices of one campaign");
    let joined = tmp("merged");
    campaign::write_outputs(&joined, &m, &merged).expect("outputs");
    for name in [
        "summary.json",
        "runs.jsonl",
        "runs.csv",
        "summary.md",
        "campaign.json",
    ] {
        assert!(
            read(&one, name) == read(&joined, name),
            "{name} differs between the single process and the merged slices"
        );
    }
    // A slice missing is an error that names the first run it lacks.
    let err = campaign::merge(&dirs[..1]).expect_err("half a campaign");
    assert!(matches!(err, Error::Invalid { .. }), "{err:?}");
    assert!(
        err.to_string().contains("run 0 of 6 is in no folder"),
        "{err}"
    );
    // One run by itself (what `--only-run K` does) is the campaign's record of it.
    let (_, alone): (_, Record) = campaign::rerun(&s, &base, 3).expect("run 3 alone");
    assert_eq!(alone, whole[3]);
    // The worst runs, re-run alone (each checked against its record), with their full outputs.
    let written = campaign::write_worst(&s, &base, &whole, 2, &one).expect("worst runs");
    let want: Vec<usize> = campaign::worst(&whole, 2).iter().map(|r| r.run).collect();
    assert_eq!(written, want);
    for k in written {
        let d = one.join("worst").join(format!("run-{k}"));
        for name in ["run.csv", "run.mcap", "com_cop.png", "animation.html"] {
            assert!(d.join(name).is_file(), "{} missing", d.join(name).display());
        }
    }
    for d in dirs.iter().chain([&one, &joined]) {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// Every run's values come from the campaign seed and its index only, inside the spec's ranges,
/// and differ between runs and between seeds.
#[test]
fn sampled_values_depend_on_the_seed_and_the_index_only_and_stay_in_range() {
    let s = spec("default.toml");
    let base = Base::load(&PlantFiles::default()).expect("checked-in plant");
    let a = campaign::sample(&s, 17, &base.links);
    assert_eq!(a, campaign::sample(&s, 17, &base.links));
    assert_ne!(a, campaign::sample(&s, 18, &base.links));
    let mut other = s.clone();
    other.seed += 1;
    assert_ne!(a, campaign::sample(&other, 17, &base.links));
    let within = |v: f64, [lo, hi]: [f64; 2]| (lo..=hi).contains(&v);
    for k in 0..500 {
        let p = campaign::sample(&s, k, &base.links);
        assert!(within(p.push.impulse_ns, s.push.impulse_ns));
        assert!(within(p.push.heading_deg, s.push.heading_deg));
        assert!(within(p.push.duration_s, s.push.duration_s));
        assert!(within(p.sensor_delay_s, s.model.sensor_delay_s));
        assert!(within(p.friction, s.model.friction));
        assert!(within(
            p.balance_command_delay_s,
            s.model.balance_command_delay_s
        ));
        assert!(within(p.com_height_error_m, s.model.com_height_error_m));
        assert!(within(p.floor_step_m, s.model.floor_step_m));
        assert!(p.valve_bias.iter().all(|b| b.abs() <= s.model.valve_bias));
        assert_eq!(p.links.len(), base.links.len());
        for e in p.links.values() {
            assert!((e.mass - 1.0).abs() <= s.model.link_mass_spread + 1e-12);
            assert!(
                e.com_offset_m
                    .iter()
                    .all(|d| d.abs() <= s.model.link_com_offset_m)
            );
        }
    }
}

/// The Wilson score interval against values computed by hand from its formula, and its edges.
#[test]
fn wilson_interval_matches_its_closed_form() {
    // k = 190 of n = 200 at z = 1.96 (the 97.5 % normal quantile): p = 0.95, centre (p + z²/2n)/(1 + z²/n), half-width
    // z/(1 + z²/n)·√(p(1 − p)/n + z²/4n²).
    let (lo, hi) = campaign::wilson95(190, 200);
    assert!(
        (lo - 0.910_422).abs() < 1e-6 && (hi - 0.972_617).abs() < 1e-6,
        "{lo} {hi}"
    );
    // No successes in 10: [0, 0.2775] (the interval's tabulated value); all 10: its mirror.
    let (lo, hi) = campaign::wilson95(0, 10);
    assert!(lo == 0.0 && (hi - 0.277_533).abs() < 1e-6, "{lo} {hi}");
    let (lo, hi) = campaign::wilson95(10, 10);
    assert!(
        (lo - 0.722_467).abs() < 1e-6 && (hi - 1.0).abs() < 1e-12,
        "{lo} {hi}"
    );
}

/// A spec with an inverted, out-of-range or unknown field is refused with its name.
#[test]
fn bad_specs_are_refused_with_the_field_named() {
    let good = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/campaigns/smoke.toml"),
    )
    .expect("spec");
    for (from, to, says) in [
        (
            "friction = [0.5, 1.0]",
            "friction = [1.0, 0.5]",
            "model.friction",
        ),
        (
            "impulse_ns = [10.0, 40.0]",
            "impulse_ns = [-1.0, 40.0]",
            "push.impulse_ns",
        ),
        ("runs = 6", "runs = 0", "runs"),
        (
            "friction = [0.5, 1.0]",
            "friction = [0.5, 1.0]\nfloor_step_m = [0.0, 0.2]",
            "model.floor_step_m",
        ),
        ("seed = 1", "seed = 1\nwind = 3", "unknown field `wind`"),
    ] {
        assert!(good.contains(from), "{from}");
        let err = Spec::from_toml(&good.replace(from, to)).expect_err(to);
        // A field TOML cannot place fails to parse; a value out of range is invalid.
        match &err {
            Error::Parse { .. } => assert!(says.starts_with("unknown field"), "{to}: {err}"),
            Error::Invalid { what, .. } => assert_eq!(what, "campaign spec", "{to}"),
            other => panic!("{to}: {other:?}"),
        }
        assert!(err.to_string().contains(says), "{to}: {err}");
    }
}

/// The campaign targets on the CI campaign (`tests/campaigns/ci.toml`: the first 200 runs of
/// `default.toml`, random-direction pelvis pushes up to 70 % of the best mode's forward 50 % limit
/// under the model errors, the off-board balance commands and the sensors 0-5 ms late): at least 95
/// % recovered with the Wilson interval's lower end at 92 % or more, and no non-finite valve state,
/// out-of-range valve command, panic or error in any run. With the valve command itself 0-5 ms late
/// (`valve_delay.toml`) the rate is missed; docs/results/campaigns.md gives both.
#[test]
fn the_ci_campaign_recovers_95_percent_without_a_bad_command_or_a_panic() {
    let s = spec("ci.toml");
    assert!(s.runs >= 200, "the CI campaign has at least 200 runs");
    let base = Base::load(&PlantFiles::default()).expect("checked-in plant");
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let records = campaign::run(&s, &base, Shard::ALL, threads, &|_, _| {});
    let sum = campaign::summarise(&s, &records);
    println!(
        "CI campaign: {} of {} recovered ({:.1} %, Wilson 95 % {:.1}-{:.1} %), {} non-finite, {} out of range, {} panics, {} errors; {} non-optimal plans used, {} failed contact solves, {} failed IK solves",
        sum.recovered,
        sum.runs,
        100.0 * sum.success_rate,
        100.0 * sum.wilson95_low,
        100.0 * sum.wilson95_high,
        sum.nan_commands,
        sum.out_of_range_commands,
        sum.panics,
        sum.errors,
        sum.non_optimal_plans,
        sum.contact_failures,
        sum.ik_failures
    );
    assert_eq!(sum.runs, s.runs);
    assert!(sum.success_rate >= 0.95, "success {:.3}", sum.success_rate);
    assert!(
        sum.wilson95_low >= 0.92,
        "Wilson lower end {:.3}",
        sum.wilson95_low
    );
    assert_eq!(sum.nan_commands, 0);
    assert_eq!(sum.out_of_range_commands, 0);
    assert_eq!(sum.panics, 0);
    assert_eq!(sum.errors, 0);
    // No valve is stuck in a campaign: one isolated while the robot is up is a false alarm.
    assert_eq!(sum.valve_isolations_while_up, 0);
}

/// A torso push that unloads a standing foot and slides it (run 308 of `torso_limit_replan.toml`:
/// 20.5 N·s toward the back right, heading -131°; the floor under the left foot 1.4 cm lower once
/// it lifts): the controller must not trust that foot where it was recorded when it carries load
/// again. Before the slide was watched for, the foot came down 6.6 cm from its record, the
/// estimator anchored itself to the stale record, its COM estimate jumped 6.6 cm from the plant's
/// COM and the robot fell. Now the COM estimate stays within about the model error it starts with
/// (6.7 mm: the links' masses and COMs are off) and the push is recovered.
#[test]
fn a_standing_foot_that_slid_unloaded_is_recorded_again_before_the_estimate_uses_it() {
    let s = spec("torso_limit_replan.toml");
    let base = Base::load(&PlantFiles::default()).expect("checked-in plant");
    let (cl, record) = campaign::rerun(&s, &base, 308).expect("run 308");
    let log = cl.to_log();
    let col = |name: &str| {
        log.header
            .iter()
            .position(|h| h.split(' ').next() == Some(name))
            .unwrap_or_else(|| panic!("column {name}"))
    };
    let (cx, cy, ex, ey) = (
        col("com_x"),
        col("com_y"),
        col("com_est_x"),
        col("com_est_y"),
    );
    let (lx, ly) = (col("foot_left_x"), col("foot_left_y"));
    let first = &log.rows[0];
    let slide = log
        .rows
        .iter()
        .map(|r| (r[lx] - first[lx]).hypot(r[ly] - first[ly]))
        .fold(0.0, f64::max);
    let err = log
        .rows
        .iter()
        .map(|r| (r[cx] - r[ex]).hypot(r[cy] - r[ey]))
        .fold(0.0, f64::max);
    println!(
        "run 308: the left foot slid {:.1} mm; COM estimate within {:.1} mm of the plant's; recovered {}",
        1e3 * slide,
        1e3 * err,
        record.outcome.recovered
    );
    assert!(slide > 0.05, "the push slides the unloaded foot: {slide} m");
    assert!(err < 0.012, "COM estimate error {err} m");
    assert!(record.outcome.recovered, "{:?}", record.outcome);
}

/// A torso push of a campaign aims where the described robot has its torso's COM, not where the
/// run's sampled errors (link COM offsets, the whole-body COM height error) moved the plant's.
#[test]
fn a_torso_push_aims_at_the_described_torso_com_not_the_perturbed_one() {
    let spec = spec("torso.toml");
    let base = Base::load(&PlantFiles::default()).unwrap();
    let torso = base.model.body_of("torso").unwrap();
    let described = base.model.bodies[torso].com;
    for k in 0..3 {
        let p = campaign::sample(&spec, k, &base.links);
        assert!(
            p.com_height_error_m != 0.0,
            "the spec samples a COM height error"
        );
        let (cl, _) = campaign::setup_run(&spec, &base, &p).unwrap();
        let robot = &cl.hal.robot;
        let plant_com = robot.plant.model.bodies[torso].com;
        let push = &robot.pushes[0];
        assert_eq!(push.body, torso);
        assert_eq!(push.point, described, "run {k}");
        // The plant's torso COM moved by the run's error (centimetres), the aim did not.
        assert!(
            (plant_com - described).norm() > 1e-3,
            "run {k}: {plant_com:?}"
        );
    }
}
