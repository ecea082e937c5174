//! The campaign's summary: success with Wilson intervals by impulse, steps taken and heading
//! sector, the sensitivity table, and its Markdown.

use super::run::{Record, RunOutcome};
use super::sample::Params;
use super::spec::Spec;
use crate::harness::closed_loop::RecoveryCriterion;
use crate::harness::scenario::PushPoint;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Recovered runs in one impulse bin.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Bin {
    /// Lower edge (N·s).
    pub impulse_lo_ns: f64,
    /// Upper edge (N·s).
    pub impulse_hi_ns: f64,
    /// Runs in the bin.
    pub runs: usize,
    /// Of them recovered.
    pub recovered: usize,
}

/// Recovered runs of one class of runs (steps taken, heading sector), with the Wilson 95 %
/// interval of its rate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Group {
    /// What the runs have in common ("1 step", "forward-left", …).
    pub label: String,
    /// Runs in the class.
    pub runs: usize,
    /// Of them recovered.
    pub recovered: usize,
    /// recovered / runs (0 without runs).
    pub success_rate: f64,
    /// Wilson score interval (95 %): lower end.
    pub wilson95_low: f64,
    /// Upper end.
    pub wilson95_high: f64,
}

impl Group {
    /// The class `label` of `runs`.
    fn of(label: &str, runs: &[&Record]) -> Group {
        let n = runs.len();
        let k = runs.iter().filter(|r| r.outcome.recovered).count();
        let (lo, hi) = wilson95(k, n);
        Group {
            label: label.to_string(),
            runs: n,
            recovered: k,
            success_rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
            wilson95_low: lo,
            wilson95_high: hi,
        }
    }

    /// "k of n (r %, Wilson lo-hi %)".
    pub fn describe(&self) -> String {
        if self.runs == 0 {
            return "no runs".into();
        }
        format!(
            "{} of {} ({:.1} %, Wilson 95 % {:.1}-{:.1} %)",
            self.recovered,
            self.runs,
            100.0 * self.success_rate,
            100.0 * self.wilson95_low,
            100.0 * self.wilson95_high
        )
    }
}

/// The classes of steps taken ([`RunOutcome::steps`], touchdowns): 0, 1, 2, 3 or more.
pub const STEP_CLASSES: [&str; 4] = ["no step", "1 step", "2 steps", "3+ steps"];

/// The class of `steps` touchdowns in [`STEP_CLASSES`].
pub fn step_class(steps: u32) -> usize {
    (steps as usize).min(STEP_CLASSES.len() - 1)
}

/// The eight heading sectors, 45° wide and centred on their name's direction (the push's
/// heading: 0° from behind, pushing forward; 90° toward the left).
pub const HEADING_SECTORS: [&str; 8] = [
    "forward",
    "forward-left",
    "left",
    "back-left",
    "backward",
    "back-right",
    "right",
    "forward-right",
];

/// The sector of `heading_deg` in [`HEADING_SECTORS`] (sector k spans 45k ± 22.5°, any turn).
pub fn heading_sector(heading_deg: f64) -> usize {
    let h = (heading_deg + 22.5).rem_euclid(360.0);
    ((h / 45.0) as usize).min(HEADING_SECTORS.len() - 1)
}

/// How one sampled parameter separates failures from recoveries.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sensitivity {
    /// Parameter (a `Params` field, or `mass:LINK`).
    pub parameter: String,
    /// Mean over the runs that failed.
    pub mean_failed: f64,
    /// Mean over the runs that recovered.
    pub mean_recovered: f64,
    /// Probability that a failed run's value exceeds a recovered run's (ties count half): 0.5
    /// when the parameter does not matter, toward 1 when large values fail, toward 0 when small
    /// ones do (the Mann-Whitney statistic as a fraction).
    pub auc_failed_above: f64,
}

/// `summary.json`: everything is a function of the sorted records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// What "recovered" means here.
    #[serde(default)]
    pub recovery_criterion: RecoveryCriterion,
    /// Runs recorded.
    pub runs: usize,
    /// Of them recovered.
    pub recovered: usize,
    /// recovered / runs.
    pub success_rate: f64,
    /// Wilson score interval (95 %) of the success rate: lower end.
    pub wilson95_low: f64,
    /// Upper end.
    pub wilson95_high: f64,
    /// Samples with a non-finite valve opening, over every run.
    pub nan_commands: u64,
    /// Valve commands rejected as out of range, over every run.
    pub out_of_range_commands: u64,
    /// Runs that panicked.
    pub panics: usize,
    /// Runs that stopped with an error.
    pub errors: usize,
    /// Safe-mode entries over every run.
    pub safe_mode_entries: u64,
    /// Plans used although not optimal, over every run.
    pub non_optimal_plans: u64,
    /// Balance ticks whose contact QP failed, over every run.
    #[serde(default)]
    pub contact_failures: u64,
    /// Balance ticks whose IK system could not be solved, over every run.
    #[serde(default)]
    pub ik_failures: u64,
    /// Valves found stuck and isolated, over every run.
    #[serde(default)]
    pub valve_isolations: u64,
    /// Of those, the ones isolated while the robot was up.
    #[serde(default)]
    pub valve_isolations_while_up: u64,
    /// Success by steps taken ([`STEP_CLASSES`]: 0, 1, 2, 3+).
    #[serde(default)]
    pub by_steps: Vec<Group>,
    /// Success of the runs that took at least one step.
    #[serde(default)]
    pub stepped: Option<Group>,
    /// Success of the runs that took two or more steps.
    #[serde(default)]
    pub two_or_more_steps: Option<Group>,
    /// Success per heading sector ([`HEADING_SECTORS`]), every run.
    #[serde(default)]
    pub by_heading: Vec<Group>,
    /// Success per heading sector of the runs that stepped.
    #[serde(default)]
    pub stepped_by_heading: Vec<Group>,
    /// Success by impulse, ten bins over the spec's range.
    pub by_impulse: Vec<Bin>,
    /// Parameters by how well they separate failures from recoveries (|AUC − 0.5| first).
    pub sensitivity: Vec<Sensitivity>,
}

impl Summary {
    /// One sentence of the figures: runs, recovered, the rate and its interval, the bad
    /// commands, panics, errors and safe-mode entries, and the runs that stepped (one step or
    /// more, two or more) with their rates.
    pub fn headline(&self) -> String {
        format!(
            "{} runs, {} recovered: success {:.1} % (Wilson 95 % interval {:.1}-{:.1} %); \
             {} non-finite valve openings, {} out-of-range valve commands, {} panics, {} errors, \
             {} safe-mode entries; {} plans used though not optimal, {} failed contact solves, \
             {} failed IK solves, {} valves isolated ({} while the robot was up); stepped: {}; \
             two or more steps: {}",
            self.runs,
            self.recovered,
            100.0 * self.success_rate,
            100.0 * self.wilson95_low,
            100.0 * self.wilson95_high,
            self.nan_commands,
            self.out_of_range_commands,
            self.panics,
            self.errors,
            self.safe_mode_entries,
            self.non_optimal_plans,
            self.contact_failures,
            self.ik_failures,
            self.valve_isolations,
            self.valve_isolations_while_up,
            self.stepped.as_ref().map_or("—".into(), Group::describe),
            self.two_or_more_steps
                .as_ref()
                .map_or("—".into(), Group::describe),
        )
    }
}

/// The Wilson score interval of `k` successes in `n` trials at z = 1.96.
pub fn wilson95(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (n, p, z) = (n as f64, k as f64 / n as f64, 1.959_963_984_540_054);
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z / d * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((c - h).max(0.0), (c + h).min(1.0))
}

/// The sampled scalars of a run by name (the sensitivity table's rows).
pub(crate) fn scalars(p: &Params) -> Vec<(String, f64)> {
    let mut v = vec![
        ("impulse_ns".to_string(), p.push.impulse_ns),
        ("heading_deg".into(), p.push.heading_deg),
        ("duration_s".into(), p.push.duration_s),
        ("start_s".into(), p.push.start_s),
        ("plant_mass_scale".into(), p.plant_mass_scale),
        ("sensor_noise_scale".into(), p.sensor_noise_scale),
        ("sensor_delay_s".into(), p.sensor_delay_s),
        ("command_delay_s".into(), p.command_delay_s),
        ("friction".into(), p.friction),
        ("contact_stiffness_scale".into(), p.contact_stiffness_scale),
        ("balance_command_delay_s".into(), p.balance_command_delay_s),
        (
            "valve_bias_max_abs".into(),
            p.valve_bias.iter().fold(0.0, |a, b| a.max(b.abs())),
        ),
        ("com_height_error_m".into(), p.com_height_error_m),
        ("floor_step_m".into(), p.floor_step_m),
        (
            "torso_push".into(),
            f64::from(u8::from(p.push.point == PushPoint::Torso)),
        ),
    ];
    if let Some(second) = p.second_push {
        v.push(("second_push_impulse_ns".into(), second.impulse_ns));
        v.push(("second_push_heading_deg".into(), second.heading_deg));
        v.push(("second_push_start_s".into(), second.start_s));
    }
    for (name, e) in &p.links {
        v.push((format!("mass:{name}"), e.mass));
        v.push((format!("inertia:{name}"), e.inertia));
        for (a, d) in ["x", "y", "z"].iter().zip(e.com_offset_m) {
            v.push((format!("com_{a}:{name}"), d));
        }
    }
    v
}

/// The fraction of (failed, recovered) pairs where the failed value is larger, ties half.
pub(crate) fn auc(failed: &[f64], recovered: &[f64]) -> f64 {
    if failed.is_empty() || recovered.is_empty() {
        return 0.5;
    }
    let mut all: Vec<(f64, bool)> = failed
        .iter()
        .map(|v| (*v, true))
        .chain(recovered.iter().map(|v| (*v, false)))
        .collect();
    all.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Mid-ranks (1-based) over ties; the failed runs' rank sum gives the statistic.
    let mut rank_sum = 0.0;
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j + 1 < all.len() && all[j + 1].0 == all[i].0 {
            j += 1;
        }
        let mid = (i + j) as f64 / 2.0 + 1.0;
        rank_sum += mid * all[i..=j].iter().filter(|x| x.1).count() as f64;
        i = j + 1;
    }
    let (nf, nr) = (failed.len() as f64, recovered.len() as f64);
    (rank_sum - nf * (nf + 1.0) / 2.0) / (nf * nr)
}

/// The summary of a campaign's records (any order: they are sorted by run first).
pub fn summarise(spec: &Spec, records: &[Record]) -> Summary {
    let mut rs: Vec<&Record> = records.iter().collect();
    rs.sort_by_key(|r| r.run);
    let n = rs.len();
    let k = rs.iter().filter(|r| r.outcome.recovered).count();
    let (lo, hi) = wilson95(k, n);
    let [i0, i1] = spec.push.impulse_ns;
    let width = ((i1 - i0) / 10.0).max(1e-9);
    let mut by_impulse: Vec<Bin> = (0..10)
        .map(|b| Bin {
            impulse_lo_ns: i0 + width * b as f64,
            impulse_hi_ns: i0 + width * (b + 1) as f64,
            runs: 0,
            recovered: 0,
        })
        .collect();
    for r in &rs {
        let b = (((r.params.push.impulse_ns - i0) / width).floor().max(0.0) as usize).min(9);
        by_impulse[b].runs += 1;
        by_impulse[b].recovered += usize::from(r.outcome.recovered);
    }
    by_impulse.retain(|b| b.runs > 0 || i1 > i0);
    let mut columns: BTreeMap<String, (Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for r in &rs {
        for (name, v) in scalars(&r.params) {
            let c = columns.entry(name).or_default();
            if r.outcome.recovered {
                &mut c.1
            } else {
                &mut c.0
            }
            .push(v);
        }
    }
    let mean = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let mut sensitivity: Vec<Sensitivity> = columns
        .into_iter()
        .map(|(parameter, (f, r))| Sensitivity {
            mean_failed: mean(&f),
            mean_recovered: mean(&r),
            auc_failed_above: auc(&f, &r),
            parameter,
        })
        .collect();
    sensitivity.sort_by(|a, b| {
        (b.auc_failed_above - 0.5)
            .abs()
            .total_cmp(&(a.auc_failed_above - 0.5).abs())
            .then_with(|| a.parameter.cmp(&b.parameter))
    });
    let class = |label: &str, keep: &dyn Fn(&Record) -> bool| {
        let runs: Vec<&Record> = rs.iter().copied().filter(|r| keep(r)).collect();
        Group::of(label, &runs)
    };
    let steps = |r: &Record| r.outcome.steps;
    let sector = |r: &Record| heading_sector(r.params.push.heading_deg);
    // A per-run count summed over the runs.
    let total = |count: fn(&RunOutcome) -> u32| -> u64 {
        rs.iter().map(|r| u64::from(count(&r.outcome))).sum()
    };
    Summary {
        recovery_criterion: RecoveryCriterion::DEFAULT,
        runs: n,
        recovered: k,
        success_rate: if n > 0 { k as f64 / n as f64 } else { 0.0 },
        wilson95_low: lo,
        wilson95_high: hi,
        nan_commands: rs.iter().map(|r| r.outcome.nan_commands).sum(),
        out_of_range_commands: rs.iter().map(|r| r.outcome.out_of_range_commands).sum(),
        panics: rs.iter().filter(|r| r.outcome.panicked).count(),
        errors: rs.iter().filter(|r| r.outcome.error.is_some()).count(),
        safe_mode_entries: total(|o| o.safe_mode_entries),
        non_optimal_plans: total(|o| o.non_optimal_plans),
        contact_failures: total(|o| o.contact_failures),
        ik_failures: total(|o| o.ik_failures),
        valve_isolations: total(|o| o.valve_isolations),
        valve_isolations_while_up: total(|o| o.valve_isolations_while_up),
        by_steps: (0..STEP_CLASSES.len())
            .map(|c| class(STEP_CLASSES[c], &|r| step_class(steps(r)) == c))
            .collect(),
        stepped: Some(class("stepped", &|r| steps(r) >= 1)),
        two_or_more_steps: Some(class("2+ steps", &|r| steps(r) >= 2)),
        by_heading: (0..HEADING_SECTORS.len())
            .map(|h| class(HEADING_SECTORS[h], &|r| sector(r) == h))
            .collect(),
        stepped_by_heading: (0..HEADING_SECTORS.len())
            .map(|h| class(HEADING_SECTORS[h], &|r| sector(r) == h && steps(r) >= 1))
            .collect(),
        by_impulse,
        sensitivity,
    }
}

/// The success tables by steps taken and by heading sector (all runs, and the runs that
/// stepped), each rate with its Wilson 95 % interval.
pub(crate) fn group_tables(s: &Summary) -> String {
    // " total | recovered | rate | Wilson " of a class.
    let cells = |g: &Group| {
        if g.runs == 0 {
            " 0 | 0 | — | — ".to_string()
        } else {
            format!(
                " {} | {} | {:.1} % | {:.1}-{:.1} % ",
                g.runs,
                g.recovered,
                100.0 * g.success_rate,
                100.0 * g.wilson95_low,
                100.0 * g.wilson95_high
            )
        }
    };
    let mut m = String::from(
        "By steps taken (touchdowns):\n\n| runs | total | recovered | rate | Wilson 95 % |\n\
         |---|---:|---:|---:|---|\n",
    );
    for g in s
        .by_steps
        .iter()
        .chain(&s.stepped)
        .chain(&s.two_or_more_steps)
    {
        m.push_str(&format!("| {} |{}|\n", g.label, cells(g)));
    }
    m.push_str(
        "\nBy heading sector (45° each, centred on the direction the push drives the robot; \
         all runs, then the runs that stepped):\n\n| sector | total | recovered | rate | \
         Wilson 95 % | stepped | recovered | rate | Wilson 95 % |\n\
         |---|---:|---:|---:|---|---:|---:|---:|---|\n",
    );
    for (a, b) in s.by_heading.iter().zip(&s.stepped_by_heading) {
        m.push_str(&format!("| {} |{}|{}|\n", a.label, cells(a), cells(b)));
    }
    m.push('\n');
    m
}

/// `summary.md`: the figures, success by impulse, the worst runs with the command that
/// reproduces each, and the sensitivity table. `reproduce(k)` is the command line of run k.
pub fn markdown(s: &Summary, records: &[Record], reproduce: &dyn Fn(usize) -> String) -> String {
    let mut m = format!(
        "# Push campaign\n\n{}.\n\nRecovered: {}.\n\n",
        s.headline(),
        s.recovery_criterion.describe()
    );
    m.push_str(&group_tables(s));
    m.push_str("| impulse (N·s) | runs | recovered | rate |\n|---|---:|---:|---:|\n");
    for b in &s.by_impulse {
        let rate = if b.runs > 0 {
            format!("{:.0} %", 100.0 * b.recovered as f64 / b.runs as f64)
        } else {
            "—".into()
        };
        m.push_str(&format!(
            "| {:.1}-{:.1} | {} | {} | {rate} |\n",
            b.impulse_lo_ns, b.impulse_hi_ns, b.runs, b.recovered
        ));
    }
    m.push_str("\nWorst runs (failures first, lowest pelvis first):\n\n| run | impulse (N·s) | heading (°) | duration (s) | recovered | steps | lowest pelvis (m) | reproduce |\n|---:|---:|---:|---:|---|---:|---:|---|\n");
    for r in worst(records, 10) {
        let p = &r.params;
        m.push_str(&format!(
            "| {} | {:.1} | {:.0} | {:.2} | {} | {} | {} | `{}` |\n",
            r.run,
            p.push.impulse_ns,
            p.push.heading_deg,
            p.push.duration_s,
            r.outcome.recovered,
            r.outcome.steps,
            r.outcome
                .min_pelvis_height_m
                .map_or("—".into(), |z| format!("{z:.3}")),
            reproduce(r.run)
        ));
    }
    m.push_str("\nSensitivity: how well each sampled parameter separates failures from recoveries (AUC: the chance a failed run's value is above a recovered run's; 0.5 = no effect). Top 15:\n\n| parameter | mean, failed | mean, recovered | AUC |\n|---|---:|---:|---:|\n");
    for x in s.sensitivity.iter().take(15) {
        m.push_str(&format!(
            "| {} | {:.4} | {:.4} | {:.3} |\n",
            x.parameter, x.mean_failed, x.mean_recovered, x.auc_failed_above
        ));
    }
    m
}

/// The runs that fared worst: failures first (lowest pelvis first), then the recovered runs
/// with the lowest pelvis.
pub fn worst(records: &[Record], n: usize) -> Vec<&Record> {
    let mut rs: Vec<&Record> = records.iter().collect();
    let key = |r: &Record| r.outcome.min_pelvis_height_m.unwrap_or(f64::NEG_INFINITY);
    rs.sort_by(|a, b| {
        a.outcome
            .recovered
            .cmp(&b.outcome.recovered)
            .then_with(|| key(a).total_cmp(&key(b)))
            .then_with(|| a.run.cmp(&b.run))
    });
    rs.truncate(n);
    rs
}
