//! Running a campaign's runs (all, a shard, one), and what each run's record holds.

use super::sample::{Params, massive_links, perturbed_config, perturbed_urdf, sample};
use super::spec::Spec;
use crate::error::Error;
use crate::harness::closed_loop::{ClosedLoop, Outcome, RecoveryCriterion};
use crate::harness::push::{ControllerArgs, PlantArgs, PushArgs};
use crate::plant::config::PlantConfig;
use firmware::controller::{Controller, Telemetry, Tuning};
use serde::{Deserialize, Serialize};

/// What one run did (a measurement is `None` when the run did not finish or it is not finite).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOutcome {
    /// Stands at the end ([`RecoveryCriterion::DEFAULT`]): [`Outcome::recovered`].
    pub recovered: bool,
    /// Touchdowns.
    pub steps: u32,
    /// Largest true COM speed (m/s).
    pub max_com_speed_mps: Option<f64>,
    /// Lowest pelvis height (m).
    pub min_pelvis_height_m: Option<f64>,
    /// Largest pelvis tilt, pitch or roll (rad).
    pub max_pelvis_tilt_rad: Option<f64>,
    /// Largest horizontal travel of a loaded foot (normal force above 100 N) (m).
    pub max_foot_slip_m: Option<f64>,
    /// Times the controller entered safe mode.
    pub safe_mode_entries: u32,
    /// PR-MPC plans the controller used although the QP did not report them optimal.
    pub non_optimal_plans: u32,
    /// Balance ticks that ran control and whose contact-force QP failed (neither optimal nor at
    /// its iteration cap: `Telemetry::contact_ok` false).
    #[serde(default)]
    pub contact_failures: u32,
    /// Balance ticks that ran control and whose IK least-squares system could not be solved
    /// (`Telemetry::ik_ok` false: the IK kept its last configuration).
    #[serde(default)]
    pub ik_failures: u32,
    /// Joints whose valve the controller found stuck and isolated (`Telemetry::isolated` at the
    /// end of the run). No valve is stuck in a campaign: each is a false alarm, or the watch
    /// seeing a fallen robot's joints move in ways no valve commanded.
    #[serde(default)]
    pub valve_isolations: u32,
    /// Of those, the ones isolated while the robot was up (pelvis above 80 % of its start
    /// height, the height "recovered" asks for): false alarms that could have made it fall.
    #[serde(default)]
    pub valve_isolations_while_up: u32,
    /// Valve commands the plant rejected as out of range.
    pub out_of_range_commands: u64,
    /// Logged samples with a non-finite valve opening (the state the commands drive; the HAL's
    /// command is an integer count, so a non-finite command cannot reach the valves as such).
    pub nan_commands: u64,
    /// The run panicked (caught; the campaign goes on).
    pub panicked: bool,
    /// The run stopped with an error (the message).
    pub error: Option<String>,
}

/// One line of `runs.jsonl`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Record {
    /// Run index in the campaign.
    pub run: usize,
    /// What was sampled.
    pub params: Params,
    /// What happened.
    pub outcome: RunOutcome,
}

/// The plant every run starts from: the checked-in URDF and configuration (or `files`).
#[derive(Debug, Clone)]
pub struct Base {
    /// URDF text.
    pub urdf: String,
    /// Configuration.
    pub config: PlantConfig,
    /// Links with mass, in file order.
    pub links: Vec<String>,
    /// The robot as described (no sampled errors): where a torso push aims.
    pub model: crate::plant::dynamics::Model,
}

impl Base {
    /// From the run-time files, or the compiled-in ones.
    pub fn load(files: &crate::harness::push::PlantFiles) -> Result<Base, Error> {
        let urdf = files.urdf()?;
        let links = massive_links(&urdf)?;
        Ok(Base {
            config: files.config()?,
            model: crate::plant::dynamics::Model::from_urdf_str(&urdf)?,
            urdf,
            links,
        })
    }
}

/// The closed loop of run `p`, set up and not yet run, and the seconds to run.
pub fn setup_run(spec: &Spec, base: &Base, p: &Params) -> Result<(ClosedLoop, f64), Error> {
    let args = PushArgs {
        pushes: [Some(p.push), p.second_push]
            .into_iter()
            .flatten()
            .collect(),
        after_s: spec.after_s,
        controller: ControllerArgs {
            max_steps: spec.controller.max_steps,
            lookahead: spec.controller.lookahead,
            replan_every_ticks: spec.controller.replan_every_ticks,
            cross_over: spec.controller.cross_over,
            ..ControllerArgs::default()
        },
        plant: PlantArgs {
            mass_scale: p.plant_mass_scale,
            seed: Some(p.sensor_seed),
            kernel: crate::plant::sim::Kernel::fast_if(spec.fast_plant),
            engine: spec.engine,
            physics_hz: spec.physics_hz,
            ..PlantArgs::default()
        },
    };
    let urdf = perturbed_urdf(&base.urdf, &p.links, p.com_height_error_m)?;
    // A torso push aims at the described robot's torso COM (`base.model`): the sampled link COM
    // offsets are the plant's error, not the pusher's aim.
    let (mut cl, seconds) = crate::harness::push::setup_push_with(
        &args,
        &urdf,
        perturbed_config(&base.config, p),
        Some(&base.model),
    )?;
    cl.link.command_delay_s = p.balance_command_delay_s;
    cl.hal.faults.valve_bias = p.valve_bias;
    if p.floor_step_m != 0.0 {
        cl.hal.faults.floor_step = Some(crate::plant::faults::FloorStep {
            height_m: p.floor_step_m,
            from_s: p.push.start_s,
        });
    }
    // A second push lengthens the run by its delay (the first push's `after_s` then follows it).
    let end = p.second_push.map_or(0.0, |s| s.start_s - p.push.start_s);
    Ok((cl, seconds + end))
}

/// What the log of a finished run shows.
pub(crate) fn measure(cl: &ClosedLoop, o: &Outcome) -> RunOutcome {
    let log = &cl.log;
    let speed = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let mut slip: f64 = 0.0;
    for foot in 0..2 {
        // Horizontal travel from where a foot was when it took load, while it carries load.
        let mut anchor: Option<[f64; 2]> = None;
        for s in log {
            let loaded = s.foot_fz[foot] > 100.0;
            let at = [s.feet[foot][0], s.feet[foot][1]];
            match (loaded, anchor) {
                (true, None) => anchor = Some(at),
                (true, Some(a)) => slip = slip.max((at[0] - a[0]).hypot(at[1] - a[1])),
                (false, _) => anchor = None,
            }
        }
    }
    let safe_entries = log
        .windows(2)
        .filter(|w| !w[0].telemetry.safe && w[1].telemetry.safe)
        .count()
        + usize::from(log.first().is_some_and(|s| s.telemetry.safe));
    // Up: the pelvis above the height `Outcome::recovered` asks for.
    let up_z =
        RecoveryCriterion::DEFAULT.min_pelvis_fraction * log.first().map_or(0.0, |f| f.pelvis[2]);
    RunOutcome {
        recovered: o.recovered,
        steps: o.steps,
        max_com_speed_mps: finite(log.iter().map(|s| speed(&s.com_vel)).fold(0.0, f64::max)),
        min_pelvis_height_m: finite(
            log.iter()
                .map(|s| s.pelvis[2])
                .fold(f64::INFINITY, f64::min),
        ),
        max_pelvis_tilt_rad: finite(
            log.iter()
                .map(|s| s.pelvis_tilt[0].abs().max(s.pelvis_tilt[1].abs()))
                .fold(0.0, f64::max),
        ),
        max_foot_slip_m: finite(slip),
        safe_mode_entries: safe_entries as u32,
        non_optimal_plans: log
            .windows(2)
            .filter(|w| w[1].telemetry.plans > w[0].telemetry.plans && !w[1].telemetry.plan_optimal)
            .count() as u32,
        contact_failures: control_ticks(log).filter(|t| !t.contact_ok).count() as u32,
        ik_failures: control_ticks(log).filter(|t| !t.ik_ok).count() as u32,
        valve_isolations: log.last().map_or(0, |s| s.telemetry.isolated.count_ones()),
        valve_isolations_while_up: log
            .iter()
            .take_while(|s| s.pelvis[2] > up_z)
            .last()
            .map_or(0, |s| s.telemetry.isolated.count_ones()),
        out_of_range_commands: cl.hal.rejected_commands(),
        nan_commands: log
            .iter()
            .filter(|s| s.valve_opening.iter().any(|v| !v.is_finite()))
            .count() as u64,
        panicked: false,
        error: None,
    }
}

/// The telemetry of the logged balance ticks that ran control: a good frame (the bad-frame count
/// did not grow) outside safe mode. A tick without control keeps the last tick's flags, so
/// counting every sample would count a failure again for each tick held after it.
pub(crate) fn control_ticks(
    log: &[crate::harness::closed_loop::Sample],
) -> impl Iterator<Item = &Telemetry> {
    log.windows(2)
        .filter(|w| w[1].telemetry.bad_ticks == w[0].telemetry.bad_ticks && !w[1].telemetry.safe)
        .map(|w| &w[1].telemetry)
}

/// `Some(x)` for a finite `x` (JSON has no NaN).
pub(crate) fn finite(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A run that did not finish: what it says instead of an outcome.
pub(crate) fn failed(panicked: bool, error: Option<String>) -> RunOutcome {
    RunOutcome {
        recovered: false,
        steps: 0,
        max_com_speed_mps: None,
        min_pelvis_height_m: None,
        max_pelvis_tilt_rad: None,
        max_foot_slip_m: None,
        safe_mode_entries: 0,
        non_optimal_plans: 0,
        contact_failures: 0,
        ik_failures: 0,
        valve_isolations: 0,
        valve_isolations_while_up: 0,
        out_of_range_commands: 0,
        nan_commands: 0,
        panicked,
        error,
    }
}

/// Run `k` run to the end with its controller's tuning changed by `tweak` before it starts
/// (what a fix decides: the same run with the fix turned off), for diagnosis; errors are
/// returned, panics are not caught.
pub fn run_tweaked(
    spec: &Spec,
    base: &Base,
    k: usize,
    tweak: &dyn Fn(&mut Tuning),
) -> Result<ClosedLoop, Error> {
    let params = sample(spec, k, &base.links);
    let (mut cl, seconds) = setup_run(spec, base, &params)?;
    let mut tuning = cl.ctrl.tuning;
    tweak(&mut tuning);
    *cl.ctrl = Controller::new(tuning);
    cl.run(seconds)?;
    Ok(cl)
}

/// Runs run `k` to the end (a panic is caught and recorded).
pub fn run_one(spec: &Spec, base: &Base, k: usize) -> Record {
    let params = sample(spec, k, &base.links);
    let go = || -> Result<RunOutcome, Error> {
        let (mut cl, seconds) = setup_run(spec, base, &params)?;
        cl.run(seconds)?;
        Ok(measure(&cl, &cl.outcome()))
    };
    let outcome = match std::panic::catch_unwind(std::panic::AssertUnwindSafe(go)) {
        Ok(Ok(o)) => o,
        Ok(Err(e)) => failed(false, Some(e.to_string())),
        Err(p) => failed(
            true,
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string())),
        ),
    };
    Record {
        run: k,
        params,
        outcome,
    }
}

/// Which runs a process takes: `index`-th of `count` interleaved slices (runs k with
/// k mod count = index).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// This slice, 0-based.
    pub index: usize,
    /// Slices in all.
    pub count: usize,
}

impl Shard {
    /// The whole campaign.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `K/N` (0 ≤ K < N).
    pub fn parse(s: &str) -> Result<Shard, Error> {
        let bad = || Error::invalid(format!("--shard {s}"), "expected K/N with 0 <= K < N");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count) = (
            k.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index >= count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// The run indices of this slice.
    pub fn runs(&self, total: usize) -> Vec<usize> {
        (self.index..total).step_by(self.count.max(1)).collect()
    }
}

/// Runs a slice of a campaign on `threads` threads; records in run order.
pub fn run(
    spec: &Spec,
    base: &Base,
    shard: Shard,
    threads: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<Record> {
    let runs = shard.runs(spec.runs);
    crate::harness::sweep::parallel_map(runs.len(), threads, progress, &|i| {
        run_one(spec, base, runs[i])
    })
}

/// The record of run `k` from its finished closed loop.
pub fn record_of(k: usize, params: Params, cl: &ClosedLoop) -> Record {
    Record {
        run: k,
        params,
        outcome: measure(cl, &cl.outcome()),
    }
}

/// Run `k` of `spec` alone, run to its end: its closed loop (for the full outputs) and record.
pub fn rerun(spec: &Spec, base: &Base, k: usize) -> Result<(ClosedLoop, Record), Error> {
    let params = sample(spec, k, &base.links);
    let (mut cl, seconds) = setup_run(spec, base, &params)?;
    cl.run(seconds)?;
    let record = record_of(k, params, &cl);
    Ok((cl, record))
}
