//! Closed-loop pushes on the simulated robot: one push with its outputs (`host-sim push`,
//! `host-sim demo`). The sweep over many of them is `sweep fig14`.

use crate::error::Error;
use crate::harness::closed_loop::{ClosedLoop, Outcome, PushSpec, Sample};
pub use crate::harness::scenario::{Push, PushPoint};
use crate::plant::config::PlantConfig;
use crate::plant::dynamics::PRIMUS_URDF;
use crate::plant::engine::EngineKind;
use firmware::controller::Tuning;
use firmware::stepping::StepPhase;
use std::path::Path;

/// The demo's push (N·s): from behind at the pelvis over 0.1 s, beyond what the robot holds
/// standing (`sweep fig14`, no-step row), recovered with one step.
pub const DEMO_IMPULSE_NS: f64 = 52.0;

/// The longest run `push` and `pil` simulate after the push starts (s): ten minutes of
/// robot time, about a minute and a half of wall time at the native plant's ~7× real time (a
/// longer `--after` is refused rather than run for hours without a word).
pub const MAX_AFTER_S: f64 = 600.0;

/// The simulated plant's masses relative to the controller's model, unless a run says otherwise
/// (`push`, `demo`, `pil`, the closed-loop tests): 3 % heavier, a model error the controller must
/// tolerate.
pub const DEFAULT_PLANT_MASS_SCALE: f64 = 1.03;

/// One closed-loop run: the pushes, the controller and the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct PushArgs {
    /// The pushes, applied in order (one of zero impulse is not applied; the first still sets
    /// when the run ends).
    pub pushes: Vec<Push>,
    /// Simulated time after the first push starts (s).
    pub after_s: f64,
    /// The controller's settings for the run.
    pub controller: ControllerArgs,
    /// The simulated plant.
    pub plant: PlantArgs,
}

/// The controller's settings a run may change from [`Tuning::default`].
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerArgs {
    /// Steps allowed (0 = no-step mode).
    pub max_steps: u32,
    /// Footsteps the planner looks ahead (1 or 2).
    pub lookahead: u8,
    /// Swing durations the controller chooses from per step (s; 0 = unused; all 0: the configured
    /// schedule), [`Tuning::swing_candidates_s`].
    pub swing_candidates_s: [f64; firmware::controller::SWING_CANDIDATES],
    /// Replan every this many balance ticks during the weight shift (0 = only at the push).
    pub replan_every_ticks: u32,
    /// Cross-over steps considered beside side steps ([`Tuning::cross_over`]).
    pub cross_over: bool,
}

impl ControllerArgs {
    /// The firmware's tuning with these settings.
    pub fn tuning(&self) -> Tuning {
        Tuning {
            max_steps: self.max_steps,
            lookahead: self.lookahead,
            swing_candidates_s: self.swing_candidates_s.map(|v| v as f32),
            replan_every_ticks: self.replan_every_ticks,
            cross_over: self.cross_over,
            ..Tuning::default()
        }
    }
}

impl Default for ControllerArgs {
    /// [`Tuning::default`]'s, with any number of steps.
    fn default() -> Self {
        let t = Tuning::default();
        ControllerArgs {
            max_steps: u32::MAX,
            lookahead: t.lookahead,
            swing_candidates_s: [0.0; firmware::controller::SWING_CANDIDATES],
            replan_every_ticks: t.replan_every_ticks,
            cross_over: t.cross_over,
        }
    }
}

/// The simulated plant of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantArgs {
    /// Plant masses relative to the controller's model.
    pub mass_scale: f64,
    /// Sensor-noise seed (None: the one in `plant.toml`).
    pub seed: Option<u64>,
    /// Physics rate (Hz), one of [`crate::sim_hal::PHYSICS_RATES_HZ`]; the reference is
    /// [`crate::sim_hal::PHYSICS_HZ`].
    pub physics_hz: u64,
    /// The plant step's arithmetic ([`crate::plant::sim::Kernel::Reference`] unless set).
    pub kernel: crate::plant::sim::Kernel,
    /// The physics engine under the plant ([`EngineKind::Native`] unless set).
    pub engine: EngineKind,
    /// The simulated plant's description, if not the checked-in one.
    pub files: PlantFiles,
}

impl Default for PlantArgs {
    fn default() -> Self {
        PlantArgs {
            mass_scale: DEFAULT_PLANT_MASS_SCALE,
            seed: None,
            physics_hz: crate::sim_hal::PHYSICS_HZ,
            kernel: crate::plant::sim::Kernel::Reference,
            engine: EngineKind::Native,
            files: PlantFiles::default(),
        }
    }
}

/// Files that describe the simulated plant at run time instead of the compiled-in
/// `codegen/robot/primus.urdf` and `plant.toml`. The controller keeps its own model (generated
/// from the checked-in files by codegen): a different plant is a model error it must cope with.
/// Also the command line's `--plant FILE` / `--urdf FILE`.
#[derive(Debug, Clone, Default, PartialEq, clap::Args, serde::Serialize, serde::Deserialize)]
pub struct PlantFiles {
    /// A URDF for the simulated robot (default: the compiled-in codegen/robot/primus.urdf); the
    /// controller keeps the model codegen generated from the checked-in one.
    #[arg(long, value_name = "FILE")]
    pub urdf: Option<std::path::PathBuf>,
    /// A plant.toml for the simulated robot (default: the compiled-in codegen/robot/plant.toml):
    /// feet, contacts, hydraulics, sensors, HAL timing, pose.
    #[arg(long, value_name = "FILE")]
    pub plant: Option<std::path::PathBuf>,
}

impl PlantFiles {
    /// The plant configuration: the file's, or the checked-in one.
    pub fn config(&self) -> Result<PlantConfig, Error> {
        match &self.plant {
            Some(p) => {
                let text = std::fs::read_to_string(p).map_err(Error::io(p))?;
                PlantConfig::from_toml(&text).map_err(Error::parse(p.display().to_string()))
            }
            None => PlantConfig::checked_in(),
        }
    }

    /// The URDF text: the file's, or the checked-in one.
    pub fn urdf(&self) -> Result<String, Error> {
        match &self.urdf {
            Some(p) => std::fs::read_to_string(p).map_err(Error::io(p)),
            None => Ok(PRIMUS_URDF.to_string()),
        }
    }
}

impl Default for PushArgs {
    /// The demo's push ([`DEMO_IMPULSE_NS`] forward at the pelvis), 5 s simulated after it.
    fn default() -> Self {
        PushArgs::with_push(Push::forward(DEMO_IMPULSE_NS))
    }
}

impl PushArgs {
    /// One push, with the default controller and plant, 5 s simulated after it starts.
    pub fn with_push(push: Push) -> PushArgs {
        PushArgs {
            pushes: vec![push],
            after_s: 5.0,
            controller: ControllerArgs::default(),
            plant: PlantArgs::default(),
        }
    }

    /// The first push ([`Push::default`], of no impulse, if there is none): the one the run's
    /// length and [`describe`] refer to.
    pub fn push(&self) -> Push {
        self.pushes.first().copied().unwrap_or_default()
    }

    /// When the run ends: `after_s` after the first push starts (s).
    pub fn end_s(&self) -> f64 {
        self.push().start_s + self.after_s
    }
}

/// Usable swing-time candidates (s).
pub const SWING_CANDIDATE_RANGE_S: std::ops::RangeInclusive<f64> = 0.1..=2.0;

/// Up to [`firmware::controller::SWING_CANDIDATES`] swing times as the fixed slots of
/// [`ControllerArgs::swing_candidates_s`] (unused slots 0); an error names a time out of range or one
/// too many.
pub fn swing_candidates(
    times_s: &[f64],
) -> Result<[f64; firmware::controller::SWING_CANDIDATES], Error> {
    let mut c = [0.0; firmware::controller::SWING_CANDIDATES];
    if times_s.len() > c.len() {
        return Err(Error::invalid(
            "--swing-candidates",
            format!("at most {} times", c.len()),
        ));
    }
    for (slot, v) in c.iter_mut().zip(times_s) {
        if !SWING_CANDIDATE_RANGE_S.contains(v) {
            return Err(Error::invalid(
                format!("--swing-candidates {v}"),
                "out of range (0.1-2.0 s)",
            ));
        }
        *slot = *v;
    }
    Ok(c)
}

/// Runs one push; errors name the invalid argument.
pub fn run_push(a: &PushArgs) -> Result<(ClosedLoop, Outcome), Error> {
    let (mut cl, seconds) = setup_push(a)?;
    cl.run(seconds)?;
    let o = cl.outcome();
    Ok((cl, o))
}

/// The closed loop of one push, not yet run, and the seconds to run it for.
pub fn setup_push(a: &PushArgs) -> Result<(ClosedLoop, f64), Error> {
    check_args(a)?;
    let cfg = a.plant.files.config()?;
    let urdf = a.plant.files.urdf()?;
    setup_push_with(a, &urdf, cfg, None)
}

/// The error of the first argument of `a` out of range.
fn check_args(a: &PushArgs) -> Result<(), Error> {
    let (c, p) = (&a.controller, &a.plant);
    for push in &a.pushes {
        for (name, v, ok) in [
            ("impulse", push.impulse_ns, push.impulse_ns >= 0.0),
            ("duration", push.duration_s, push.duration_s > 0.0),
            ("start", push.start_s, push.start_s >= 0.0),
            ("heading", push.heading_deg, true),
        ] {
            if !v.is_finite() || !ok {
                return Err(Error::invalid(format!("--{name} {v}"), "out of range"));
            }
        }
    }
    for (name, v, ok) in [
        (
            "after",
            a.after_s,
            a.after_s > 0.0 && a.after_s <= MAX_AFTER_S,
        ),
        ("plant-mass-scale", p.mass_scale, p.mass_scale > 0.0),
        (
            "lookahead",
            f64::from(c.lookahead),
            matches!(c.lookahead, 1 | 2),
        ),
        (
            "swing-candidates",
            c.swing_candidates_s.iter().fold(0.0, |m: f64, v| m.max(*v)),
            c.swing_candidates_s
                .iter()
                .all(|v| *v == 0.0 || SWING_CANDIDATE_RANGE_S.contains(v)),
        ),
    ] {
        if !v.is_finite() || !ok {
            return Err(Error::invalid(format!("--{name} {v}"), "out of range"));
        }
    }
    Ok(())
}

/// [`setup_push`] on a plant given as URDF text and configuration (`a.plant.files` only names
/// the URDF in errors): the campaigns' perturbed plants. A push at a link's COM lands where `aim`
/// puts it (the robot as described, before the sampled errors: a pusher aims at the robot, not at
/// its COM error), or where the plant's own model does (`None`).
pub fn setup_push_with(
    a: &PushArgs,
    urdf: &str,
    mut cfg: PlantConfig,
    aim: Option<&crate::plant::dynamics::Model>,
) -> Result<(ClosedLoop, f64), Error> {
    check_args(a)?;
    cfg.sensors.seed = seed_of(a, &cfg);
    let pushes: Vec<PushSpec> = a
        .pushes
        .iter()
        .filter(|p| p.impulse_ns > 0.0)
        .map(|p| {
            let spec = PushSpec::from(*p);
            match aim {
                Some(model) => spec.aimed_on(model),
                None => spec,
            }
        })
        .collect();
    let mut cl = ClosedLoop::new(
        urdf,
        &cfg,
        a.controller.tuning(),
        a.plant.mass_scale,
        &pushes,
    )
    .map_err(|e| match &a.plant.files.urdf {
        Some(p) => Error::parse(p.display().to_string())(e),
        None => e,
    })?;
    cl.hal.set_physics_hz(a.plant.physics_hz)?;
    cl.hal.robot.plant.kernel = a.plant.kernel;
    let dt = 1.0 / a.plant.physics_hz as f64;
    cl.hal.robot.plant.use_engine(a.plant.engine, &cfg, dt)?;
    Ok((cl, a.end_s()))
}

/// Writes `run.csv`, `run.mcap` ([`crate::output::mcap_log`]), `com_cop.{png,svg}`, `topdown.{png,svg}`
/// and `animation.html` into `dir`, the kinds at once on their own threads (the CSV's number
/// formatting and the plots' rasterising each take about as long).
pub fn write_outputs(cl: &ClosedLoop, dir: &Path) -> Result<(), Error> {
    write_outputs_with(cl, dir, true)
}

/// [`write_outputs`], with `run.mcap` only if `mcap` (false after [`run_push_writing`], which
/// wrote it).
pub fn write_outputs_with(cl: &ClosedLoop, dir: &Path, mcap: bool) -> Result<(), Error> {
    std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
    let log = cl.to_log();
    let write = |name: &str, text: String| {
        let path = dir.join(name);
        std::fs::write(&path, text).map_err(Error::io(&path))
    };
    std::thread::scope(|s| {
        let csv = s.spawn(|| write("run.csv", log.csv()));
        let mcap = s.spawn(|| {
            if mcap {
                let map = cl.hal.robot.hal_joint_map()?;
                crate::output::mcap_log::write(
                    &cl.log,
                    &cl.urdf,
                    &cl.hal.robot.plant.model,
                    map,
                    &dir.join("run.mcap"),
                )
            } else {
                Ok(())
            }
        });
        let animation = s.spawn(|| write("animation.html", crate::output::animation::html(&log)));
        let plots = crate::output::plot::write_run_plots(dir, &log);
        let join = |h: std::thread::ScopedJoinHandle<'_, Result<(), Error>>| {
            h.join()
                .unwrap_or_else(|_| Err(Error::Panicked("an output thread")))
        };
        join(csv).and(join(animation)).and(join(mcap)).and(plots)
    })
}

/// [`run_push`] with `dir/run.mcap` written while the closed loop runs, on a thread of its own
/// (the other core is idle then), and the sensor noise drawn ahead on another
/// ([`crate::plant::sensors::Sensors::draw_noise_ahead`]): the same run, and the same file as
/// [`write_outputs`] writes after the run; [`write_outputs_with`] with `mcap` false writes the
/// rest. The run goes in pieces of 0.25 s of whole physics steps, the same steps as one
/// [`ClosedLoop::run`].
pub fn run_push_writing(a: &PushArgs, dir: &Path) -> Result<(ClosedLoop, Outcome), Error> {
    std::fs::create_dir_all(dir).map_err(Error::io(dir))?;
    let (mut cl, seconds) = setup_push(a)?;
    // The sensor noise is drawn on the idle core too (the same draws: the same run).
    cl.hal.sensors.draw_noise_ahead();
    let map = cl.hal.robot.hal_joint_map()?;
    let mut mcap = crate::output::mcap_log::McapStream::create(
        &dir.join("run.mcap"),
        &cl.urdf,
        &cl.hal.robot.plant.model,
        map,
    )?;
    let hz = a.plant.physics_hz as f64;
    let total = (seconds * hz).round() as u64;
    let piece = (0.25 * hz) as u64;
    let (tx, rx) = std::sync::mpsc::channel::<Vec<crate::harness::closed_loop::Sample>>();
    std::thread::scope(|s| {
        let writer = s.spawn(move || -> Result<(), Error> {
            for batch in rx {
                for sample in &batch {
                    mcap.sample(sample)?;
                }
            }
            mcap.finish()
        });
        let mut run = || -> Result<(), Error> {
            let (mut done, mut sent) = (0, 0);
            while done < total {
                let n = piece.min(total - done);
                cl.run(n as f64 / hz)?;
                done += n;
                // A writer that stopped has its error to give at the join.
                let _ = tx.send(cl.log[sent..].to_vec());
                sent = cl.log.len();
            }
            Ok(())
        };
        let ran = run();
        drop(tx);
        let written = writer
            .join()
            .unwrap_or_else(|_| Err(Error::Panicked("the MCAP writer")));
        ran.and(written)
    })?;
    let o = cl.outcome();
    Ok((cl, o))
}

/// A one-line description of an outcome.
pub fn describe(a: &PushArgs, o: &Outcome) -> String {
    let p = a.push();
    format!(
        "{:.1} N·s at {:.0}°{} over {:.2} s: {} — {} step(s), {} plan(s), lowest pelvis {:.0} % of start, final COM speed {:.3} m/s, COM moved {:.3} m",
        p.impulse_ns,
        p.heading_deg,
        match p.point {
            PushPoint::Pelvis => String::new(),
            point => format!(" at the {}", point.name()),
        },
        p.duration_s,
        if o.recovered {
            "RECOVERED"
        } else {
            "FELL / NOT AT REST"
        },
        o.steps,
        o.plans,
        100.0 * o.min_pelvis_fraction,
        o.end_com_speed,
        o.com_travel
    )
}

/// The sensor-noise seed of a push: its own, else the plant configuration's.
fn seed_of(a: &PushArgs, cfg: &PlantConfig) -> u64 {
    a.plant.seed.unwrap_or(cfg.sensors.seed)
}

/// How far two closed-loop runs of the same push are apart. Both are logged at 400 Hz from the
/// same start, so their k-th samples are the same instant; differences are Euclidean norms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunDifference {
    /// Largest COM position difference (m).
    pub com_m: f64,
    /// Largest COM velocity difference (m/s).
    pub com_vel_mps: f64,
    /// Largest pelvis position difference (m).
    pub pelvis_m: f64,
    /// Largest pelvis tilt difference (pitch, roll) (rad).
    pub tilt_rad: f64,
    /// RMS difference of the two feet's normal forces over the run (N).
    pub foot_fz_rms_n: f64,
    /// Largest difference between the k-th touchdowns of the two runs (s); NaN if they took a
    /// different number of steps.
    pub touchdown_s: f64,
}

/// Euclidean distance of two points.
pub(crate) fn dist<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// Times of the touchdowns (swing → touch) in a log (s).
pub fn touchdown_times(log: &[Sample]) -> Vec<f64> {
    log.windows(2)
        .filter(|w| {
            w[0].telemetry.phase == StepPhase::Swing && w[1].telemetry.phase == StepPhase::Touch
        })
        .map(|w| w[1].t)
        .collect()
}

/// [`RunDifference`] of two logs of the same push (compared over the shorter one).
pub fn run_difference(a: &[Sample], b: &[Sample]) -> RunDifference {
    let max = |f: &dyn Fn(&Sample, &Sample) -> f64| {
        a.iter().zip(b).map(|(x, y)| f(x, y)).fold(0.0, f64::max)
    };
    let n = a.len().min(b.len()).max(1) as f64;
    let fz2: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| dist(&x.foot_fz, &y.foot_fz).powi(2))
        .sum();
    let (ta, tb) = (touchdown_times(a), touchdown_times(b));
    RunDifference {
        com_m: max(&|x, y| dist(&x.com, &y.com)),
        com_vel_mps: max(&|x, y| dist(&x.com_vel, &y.com_vel)),
        pelvis_m: max(&|x, y| dist(&x.pelvis, &y.pelvis)),
        tilt_rad: max(&|x, y| dist(&x.pelvis_tilt, &y.pelvis_tilt)),
        foot_fz_rms_n: (fz2 / n).sqrt(),
        touchdown_s: if ta.len() == tb.len() {
            ta.iter()
                .zip(&tb)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max)
        } else {
            f64::NAN
        },
    }
}

/// A push at a physics rate or kernel against the same push at the reference rate
/// ([`crate::sim_hal::PHYSICS_HZ`]) and kernel ([`crate::plant::sim::Kernel::Reference`]), with the
/// closed loop's own spread for scale: the reference again with the next sensor-noise seed.
#[derive(Debug, Clone)]
pub struct ReferenceComparison {
    /// The reference run's outcome.
    pub reference: Outcome,
    /// The reference with the next seed: its outcome.
    pub next_seed: Outcome,
    /// That seed.
    pub next_seed_value: u64,
    /// The run at `a.physics_hz` and `a.kernel` against the reference.
    pub rate: RunDifference,
    /// The next-seed run against the reference.
    pub seed: RunDifference,
}

impl ReferenceComparison {
    /// (quantity, this run's difference, the next seed's) for the COM (m), the pelvis (m), its
    /// tilt (rad), the foot forces' RMS (N) and the touchdowns (s): what the tests hold the
    /// first against the second by.
    pub fn differences(&self) -> [(&'static str, f64, f64); 5] {
        let (r, s) = (&self.rate, &self.seed);
        [
            ("COM", r.com_m, s.com_m),
            ("pelvis", r.pelvis_m, s.pelvis_m),
            ("tilt", r.tilt_rad, s.tilt_rad),
            ("foot force RMS", r.foot_fz_rms_n, s.foot_fz_rms_n),
            ("touchdown", r.touchdown_s, s.touchdown_s),
        ]
    }
}

/// Runs `a` at the reference rate and kernel, and there with the next seed, and compares `run`
/// (the log of `a` at its own rate and kernel) with both.
pub fn compare_with_reference(a: &PushArgs, run: &[Sample]) -> Result<ReferenceComparison, Error> {
    let reference_args = PushArgs {
        plant: PlantArgs {
            physics_hz: crate::sim_hal::PHYSICS_HZ,
            kernel: crate::plant::sim::Kernel::Reference,
            ..a.plant.clone()
        },
        ..a.clone()
    };
    let (reference, ref_outcome) = run_push(&reference_args)?;
    let next_seed_value = seed_of(a, &a.plant.files.config()?).wrapping_add(1);
    let mut next_args = reference_args.clone();
    next_args.plant.seed = Some(next_seed_value);
    let (other, next_seed) = run_push(&next_args)?;
    Ok(ReferenceComparison {
        reference: ref_outcome,
        next_seed,
        next_seed_value,
        rate: run_difference(run, &reference.log),
        seed: run_difference(&other.log, &reference.log),
    })
}
