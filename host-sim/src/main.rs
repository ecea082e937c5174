//! `host-sim`: the project's host tool. See `host-sim --help`.

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use hal::Side;
use host_sim::error::Error;
use host_sim::plan::PlanArgs;
use host_sim::scenario::PushPoint;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Bad input: the command line, or a file or value it names (exit status 2; a failure while
/// running is 1).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
struct Usage(String);

/// `e` as bad input (exit status 2).
fn usage(e: impl std::fmt::Display) -> anyhow::Error {
    Usage(e.to_string()).into()
}

/// A command's exit status (a run that falls is a failure, not an error), or its error.
type Status = anyhow::Result<ExitCode>;

/// [`ExitCode::SUCCESS`] if `ok`, else [`ExitCode::FAILURE`].
fn status(ok: bool) -> ExitCode {
    if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

#[derive(Parser, Debug)]
#[command(
    name = "host-sim",
    version,
    about = "Host tools for the PR-MPC push-recovery controller"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum SwingArg {
    Left,
    Right,
    Auto,
}

#[derive(Subcommand, Debug)]
enum SweepKind {
    /// The paper's Fig. 14 as success rates: its five stepping modes (the two-step ones planned one
    /// and two footsteps ahead) x eight directions (along the feet, each side, the diagonals) x
    /// push durations x an impulse grid x trials (noise seed x plant mass scale); writes the
    /// table, a CSV and the success-rate plot, beside the paper's numbers and the LIPM N-step
    /// bounds (side steps and a cross-over step).
    Fig14(Fig14Cli),
    /// The paper's Fig. 12: the step distance the planner chooses and the closed loop executes
    /// over initial forward COM velocity x constant forward force (heat maps; one step allowed).
    Fig12 {
        /// Initial velocity grid: first, last, step [m/s].
        #[arg(long, num_args = 3, value_names = ["FIRST", "LAST", "STEP"], default_values_t = [0.0, 0.8, 0.05])]
        velocities: Vec<f64>,
        /// Constant force grid: first, last, step [N].
        #[arg(long, num_args = 3, value_names = ["FIRST", "LAST", "STEP"], default_values_t = [0.0, 60.0, 10.0])]
        forces: Vec<f64>,
        /// Worker threads (default: all cores).
        #[arg(long, value_parser = at_least_one())]
        threads: Option<usize>,
        /// Output folder (fig12.md, fig12.csv, fig12.png|svg).
        #[arg(long, default_value = "out/fig12")]
        out: PathBuf,
    },
    /// The paper's Fig. 2: the LIPM's analytic no-step region in the (COM offset, COM velocity)
    /// plane with closed-loop no-step pushes (impulse x duration) on it.
    PhasePlane {
        /// Impulse grid: first, last, step [N·s].
        #[arg(long, num_args = 3, value_names = ["FIRST", "LAST", "STEP"], default_values_t = [10.0, 70.0, 5.0])]
        impulses: Vec<f64>,
        /// Push lengths [s].
        #[arg(long, num_args = 1.., default_values_t = [0.05, 0.1, 0.2], value_parser = positive)]
        durations: Vec<f64>,
        /// Worker threads (default: all cores).
        #[arg(long, value_parser = at_least_one())]
        threads: Option<usize>,
        /// Output folder (phase_plane.csv, phase_plane.png|svg).
        #[arg(long, default_value = "out/phase-plane")]
        out: PathBuf,
    },
}

/// FIRST, LAST, STEP as a grid (None if not 0 ≤ FIRST ≤ LAST with STEP > 0, all finite).
fn grid(v: &[f64], min: f64) -> Option<Vec<f64>> {
    let [first, last, step] = [*v.first()?, *v.get(1)?, *v.get(2)?];
    if !(first.is_finite() && last.is_finite() && last >= first && step > 0.0 && first >= min) {
        return None;
    }
    let n = ((last - first) / step + 1e-9).floor() as usize + 1;
    Some((0..n).map(|k| first + step * k as f64).collect())
}

/// A progress line with ETA on stderr.
fn progress_line(start: std::time::Instant) -> impl Fn(usize, usize) + Sync {
    move |done: usize, total: usize| {
        if done.is_multiple_of(10) || done == total {
            let el = start.elapsed().as_secs_f64();
            let eta = el / done as f64 * (total - done) as f64;
            eprint!("\r  {done}/{total} runs, {el:.0} s elapsed, ETA {eta:.0} s   ");
        }
    }
}

fn fig12_command(velocities: &[f64], forces: &[f64], threads: Option<usize>, out: &Path) -> Status {
    let (Some(velocities), Some(forces)) = (grid(velocities, 0.0), grid(forces, 0.0)) else {
        return Err(usage(
            "--velocities and --forces need 0 <= FIRST <= LAST and STEP > 0",
        ));
    };
    let mut spec = host_sim::fig12::Fig12Spec {
        velocities,
        forces,
        ..Default::default()
    };
    if let Some(t) = threads {
        spec.threads = t;
    }
    let n = spec.velocities.len() * spec.forces.len();
    say(&format!(
        "fig12: {n} closed-loop runs of 6 s on {} threads...",
        spec.threads
    ));
    let f = host_sim::fig12::run(&spec, &progress_line(std::time::Instant::now()));
    eprintln!();
    let md = f.markdown();
    println!("{md}");
    write_sweep(
        out,
        &[("fig12.md", md), ("fig12.csv", f.csv())],
        || host_sim::fig12::plot::write_fig12_plots(out, &f),
        "fig12.png",
    )
}

/// Writes a sweep's text files and plots into `out` and says where the plot went.
fn write_sweep(
    out: &Path,
    files: &[(&str, String)],
    plot: impl FnOnce() -> host_sim::error::Result<()>,
    png: &str,
) -> Status {
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    for (name, text) in files {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(Error::io(&path))?;
    }
    plot()?;
    say(&format!("plot: {} (and .svg)", out.join(png).display()));
    Ok(ExitCode::SUCCESS)
}

fn phase_plane_command(
    impulses: &[f64],
    durations: &[f64],
    threads: Option<usize>,
    out: &Path,
) -> Status {
    let Some(impulses) = grid(impulses, 0.0) else {
        return Err(usage("--impulses needs 0 <= FIRST <= LAST and STEP > 0"));
    };
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |n| n.get()));
    say(&format!(
        "phase plane: {} no-step runs on {threads} threads...",
        impulses.len() * durations.len()
    ));
    let pts = host_sim::fig12::phase_plane(
        &impulses,
        durations,
        threads,
        &progress_line(std::time::Instant::now()),
    );
    eprintln!();
    let (omega, r) = host_sim::fig12::no_step_region();
    let mut csv =
        String::from("impulse_ns,duration_s,com_m,com_vel_mps,capture_point_m,recovered\n");
    let (mut inside_ok, mut inside, mut outside_ok, mut outside) = (0, 0, 0, 0);
    for p in &pts {
        let xi = p.com_m + p.com_vel_mps / omega;
        csv.push_str(&format!(
            "{},{},{:.4},{:.4},{:.4},{}\n",
            p.impulse_ns, p.duration_s, p.com_m, p.com_vel_mps, xi, p.recovered
        ));
        if xi.abs() <= r {
            inside += 1;
            inside_ok += p.recovered as usize;
        } else {
            outside += 1;
            outside_ok += p.recovered as usize;
        }
    }
    say(&format!(
        "inside the LIPM no-step region (|c + ċ/ω| ≤ {r:.3} m): {inside_ok} of {inside} recovered; outside: {outside_ok} of {outside} (the hip strategy's margin)"
    ));
    write_sweep(
        out,
        &[("phase_plane.csv", csv)],
        || host_sim::fig12::plot::write_phase_plane_plots(out, &pts),
        "phase_plane.png",
    )
}

/// A `sweep fig14` direction by its name in `fig14::DIRECTIONS`.
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum DirectionArg {
    Forward,
    ForwardLeft,
    Left,
    BackLeft,
    Backward,
    BackRight,
    Right,
    ForwardRight,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
enum OnOff {
    Off,
    On,
}

/// The push itself, shared by `push` and `pil`.
#[derive(clap::Args, Debug, Clone)]
struct PushShape {
    /// Impulse [N·s] of the push (a constant force at the pelvis over --duration).
    #[arg(long, default_value_t = host_sim::push::DEMO_IMPULSE_NS, allow_negative_numbers = true, value_parser = at_least_zero)]
    impulse: f64,
    /// Direction [deg]: 0 from behind (forward), 90 toward the left, 180 backward, -90 right.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = finite)]
    heading: f64,
    /// Push duration [s].
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true, value_parser = positive)]
    duration: f64,
    /// Where the push lands: the pelvis origin, or the torso's COM (0.43 m higher).
    #[arg(long, value_enum, default_value_t = PushPoint::Pelvis)]
    at: PushPoint,
}

/// `sweep fig14`'s options.
#[derive(clap::Args, Debug, Clone)]
struct Fig14Cli {
    /// Impulse grid: first, last, step [N·s].
    #[arg(long, num_args = 3, value_names = ["FIRST", "LAST", "STEP"], default_values_t = [20.0, 80.0, 5.0])]
    impulses: Vec<f64>,
    /// Sensor-noise seeds of the trials.
    #[arg(long, num_args = 1.., default_values_t = [1u64, 2])]
    seeds: Vec<u64>,
    /// Plant mass scales of the trials (each seed runs each).
    #[arg(long, num_args = 1.., default_values_t = [1.00, 1.02, 1.04, 1.06], value_parser = positive)]
    mass_scales: Vec<f64>,
    /// Only these directions (default: all eight, along the feet, to each side and the
    /// diagonals).
    #[arg(long, value_enum, num_args = 1..)]
    directions: Vec<DirectionArg>,
    /// Push durations [s] (each impulse as a constant force over each of them).
    #[arg(long, num_args = 1.., default_values_t = [host_sim::fig14::PAPER_DURATION_S], value_parser = positive)]
    durations: Vec<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = at_least_one())]
    threads: Option<usize>,
    /// Swing durations [s] the controller chooses from per step (up to 4; default: the
    /// configured swing).
    #[arg(long, num_args = 1..=4)]
    swing_candidates: Vec<f64>,
    /// Physics rate [Hz] (20000: the reference; 10000 about twice as fast, see `push
    /// --compare-reference`).
    #[arg(long, default_value_t = host_sim::sim_hal::PHYSICS_HZ, value_parser = physics_rate)]
    physics_hz: u64,
    /// The plant's fast kernel (block-structured ABA, musl sincos, one-exp tanh; the same
    /// model, other rounding, ~1.2× faster) instead of the reference every documented figure was
    /// measured with.
    #[arg(long)]
    fast_plant: bool,
    /// Where the pushes land: the pelvis origin (the paper's), or the torso's COM.
    #[arg(long, value_enum, default_value_t = PushPoint::Pelvis)]
    at: PushPoint,
    /// Output folder (fig14.md, fig14.csv, fig14.png|svg).
    #[arg(long, default_value = "out/fig14")]
    out: PathBuf,
}

#[derive(clap::Args, Debug, Clone)]
struct PushCli {
    #[command(flatten)]
    push: PushShape,
    #[command(flatten)]
    files: host_sim::push::PlantFiles,
    /// Seconds simulated after the push starts (at most 600).
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true, value_parser = run_length)]
    after: f64,
    /// No-step mode: balance with the ankles only.
    #[arg(long)]
    no_step: bool,
    /// Steps allowed (default unlimited; --no-step means 0).
    #[arg(long)]
    max_steps: Option<u32>,
    /// Footsteps the PR-MPC plans ahead: 1 (the paper's 1-step rows) or 2 (its 2-step rows;
    /// the last step allowed is planned with 1).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    lookahead: u8,
    /// Swing durations [s] to choose from per step (up to 4): the PR-MPC is solved for each at
    /// the trigger and the step takes the cheapest optimal one (default: the configured swing).
    #[arg(long, num_args = 1..=4)]
    swing_candidates: Vec<f64>,
    /// Replanning during the step (every 8 balance ticks through the shift and the swing), or
    /// only when the step is triggered (the paper's experiments).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    replan: OnOff,
    /// Cross-over steps: the other foot crossing in front of or behind the stance foot is
    /// planned beside the side step, and the cheaper plan is taken (off: side steps only).
    #[arg(long, value_enum, default_value_t = OnOff::On)]
    cross_over: OnOff,
    /// Sensor-noise seed (default: the one in plant.toml).
    #[arg(long)]
    seed: Option<u64>,
    /// Plant masses relative to the controller's model.
    #[arg(long, default_value_t = host_sim::push::DEFAULT_PLANT_MASS_SCALE, allow_negative_numbers = true, value_parser = positive)]
    plant_mass_scale: f64,
    /// Physics rate [Hz]: 20000 is the reference; 10000 runs the same model at twice the step,
    /// about twice as fast (compare with --compare-reference). Multiples of 10 kHz that divide
    /// 1 MHz, up to 200000.
    #[arg(long, default_value_t = host_sim::sim_hal::PHYSICS_HZ, value_parser = physics_rate)]
    physics_hz: u64,
    /// The plant's fast kernel (block-structured ABA, musl sincos, one-exp tanh; the same
    /// model, other rounding, ~1.2× faster) instead of the reference every documented figure was
    /// measured with.
    #[arg(long)]
    fast_plant: bool,
    /// Also run the push at the 20 kHz reference (reference kernel), and there once more with
    /// the next sensor-noise seed, and print how far the trajectories are apart (the second
    /// difference is the closed loop's own run-to-run spread, the scale to judge the first by).
    #[arg(long)]
    compare_reference: bool,
    /// Output folder (CSV, plots, animation).
    #[arg(long, default_value = "out/push")]
    out: PathBuf,
}

/// Why a number on the command line is refused (clap prints it after the option's name).
#[derive(Debug, thiserror::Error)]
enum NumberArg {
    #[error(transparent)]
    Float(#[from] std::num::ParseFloatError),
    #[error(transparent)]
    Int(#[from] std::num::ParseIntError),
    #[error("must be finite")]
    NotFinite,
    #[error("must be at least 0")]
    Negative,
    #[error("must be positive")]
    NotPositive,
    #[error("must be at most {0} s")]
    TooLong(f64),
    #[error(transparent)]
    Rate(#[from] Error),
}

/// A count of at least 1 (threads, runs).
fn at_least_one() -> clap::builder::RangedU64ValueParser<usize> {
    clap::builder::RangedU64ValueParser::new().range(1..)
}

/// A finite number.
fn finite(s: &str) -> Result<f64, NumberArg> {
    let v: f64 = s.parse()?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(NumberArg::NotFinite)
    }
}

/// A finite number ≥ 0.
fn at_least_zero(s: &str) -> Result<f64, NumberArg> {
    let v = finite(s)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(NumberArg::Negative)
    }
}

/// A run length after the push: > 0 and at most [`host_sim::push::MAX_AFTER_S`].
fn run_length(s: &str) -> Result<f64, NumberArg> {
    let v = positive(s)?;
    if v <= host_sim::push::MAX_AFTER_S {
        Ok(v)
    } else {
        Err(NumberArg::TooLong(host_sim::push::MAX_AFTER_S))
    }
}

/// A finite number > 0.
fn positive(s: &str) -> Result<f64, NumberArg> {
    let v = finite(s)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(NumberArg::NotPositive)
    }
}

/// A `--physics-hz` value: one of the scheduler's rates.
fn physics_rate(s: &str) -> Result<u64, NumberArg> {
    Ok(host_sim::sim_hal::check_physics_hz(s.parse()?)?)
}

#[derive(clap::Args, Debug, Clone)]
struct PilCli {
    #[command(flatten)]
    push: PushShape,
    #[command(flatten)]
    files: host_sim::push::PlantFiles,
    /// Seconds simulated after the push starts (at most 600).
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true, value_parser = run_length)]
    after: f64,
    /// Plant masses relative to the controller's model.
    #[arg(long, default_value_t = host_sim::push::DEFAULT_PLANT_MASS_SCALE, allow_negative_numbers = true, value_parser = positive)]
    plant_mass_scale: f64,
    /// Emulated board: m7 (mps2-an500, the reference) or m4f (mps2-an386).
    #[arg(long, value_enum, default_value_t = BoardArg::M7)]
    board: BoardArg,
    /// Footsteps the controller plans ahead, in process and on the MCU (2: the image is built
    /// with the `lookahead2` feature).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    lookahead: u8,
    /// A prebuilt image (default: build firmware/image for the board).
    #[arg(long)]
    image: Option<PathBuf>,
    /// Before every N-th request, send a copy with a flipped bit (the MCU must reject it).
    #[arg(long, default_value_t = 0)]
    corrupt_every: u32,
    /// Before every N-th request, send a copy numbered out of order (the MCU must reject it).
    #[arg(long, default_value_t = 0)]
    reorder_every: u32,
    /// The link's transport: semihosting block transfers over host FIFOs, or UART0 on a socket
    /// (one byte per QEMU event-loop turn, as a serial line; the same frames either way).
    #[arg(long, value_enum, default_value_t = host_sim::pil::Transport::Semihosting)]
    link: host_sim::pil::Transport,
    /// Output folder (the PIL run's CSV, plots, animation, and pil.json with the counts).
    #[arg(long, default_value = "out/pil")]
    out: PathBuf,
}

#[derive(clap::Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
struct CampaignCli {
    #[command(subcommand)]
    merge: Option<CampaignSub>,
    /// The campaign spec (TOML; tests/campaigns/ has the checked-in ones).
    #[arg(required = true)]
    spec: Option<PathBuf>,
    /// Runs (default: the spec's).
    #[arg(long, value_parser = at_least_one())]
    runs: Option<usize>,
    /// Campaign seed (default: the spec's).
    #[arg(long)]
    seed: Option<u64>,
    /// Run only the K-th of N interleaved slices (runs k with k mod N = K); `campaign merge`
    /// joins the slices' folders.
    #[arg(long, value_name = "K/N", value_parser = host_sim::campaign::Shard::parse)]
    shard: Option<host_sim::campaign::Shard>,
    /// Run only run K and write its full outputs (run.csv, plots, animation): the command the
    /// summary prints for each of the worst runs.
    #[arg(long, value_name = "K")]
    only_run: Option<usize>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = at_least_one())]
    threads: Option<usize>,
    /// The plant's fast kernel (the spec's `fast_plant = true`) (block-structured ABA, musl sincos, one-exp tanh; the same
    /// model, other rounding, ~1.2× faster) instead of the reference every documented figure was
    /// measured with.
    #[arg(long)]
    fast_plant: bool,
    /// Re-run this many of the worst runs alone and write their full outputs (run.csv,
    /// run.mcap, plots, animation) into OUT/worst/run-K/.
    #[arg(long, default_value_t = 3)]
    worst: usize,
    #[command(flatten)]
    files: host_sim::push::PlantFiles,
    /// Output folder.
    #[arg(long, default_value = "out/campaign")]
    out: PathBuf,
}

#[derive(Subcommand, Debug)]
enum CampaignSub {
    /// Joins the folders of a campaign's `--shard K/N` slices into the summary one process gives.
    Merge {
        /// The slices' folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Output folder.
        #[arg(long, default_value = "out/campaign")]
        out: PathBuf,
    },
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BoardArg {
    M7,
    M4f,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The main job: a 52 N·s push from behind (beyond what standing holds) recovered with a step;
    /// prints the outcome and writes plots, CSV and an HTML animation.
    Demo {
        #[command(flatten)]
        files: host_sim::push::PlantFiles,
        /// Sensor-noise seed (default: the one in plant.toml).
        #[arg(long)]
        seed: Option<u64>,
        /// Output folder.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
    },
    /// One closed-loop push on the simulated robot with the firmware controller.
    Push(PushCli),
    /// Processor in the loop: the same push with the firmware image on QEMU (mps2-an500, or
    /// mps2-an386), one framed request per tick over an emulated UART; runs it in process too and
    /// prints how far the two trajectories are apart. Exit 0 only if both recover alike.
    Pil(PilCli),
    /// A Monte Carlo push campaign: runs a TOML spec's sampled pushes and model errors (all
    /// cores) and writes runs.jsonl, runs.csv, summary.json, summary.md and plots into --out;
    /// `campaign merge DIR...` joins the folders of `--shard K/N` slices.
    Campaign(CampaignCli),
    /// Searches and maps.
    Sweep {
        #[command(subcommand)]
        kind: SweepKind,
    },
    /// Inspect the robot model: DOF names, total mass, COM, mass matrix and gravity torques at the
    /// neutral pose (all joints 0, base at the origin, upright).
    Model {
        /// URDF to load (default: the project's codegen/robot/primus.urdf).
        #[arg(long)]
        urdf: Option<PathBuf>,
        /// Print JSON (every figure, the mass matrix included) instead of the text summary.
        #[arg(long)]
        json: bool,
    },
    /// Simulate a TOML scenario on the robot (joint PD stance, pushes); writes CSV and plots.
    Run {
        /// The scenario file.
        #[arg(long)]
        scenario: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out/run")]
        out: PathBuf,
    },
    /// One PR-MPC plan from a LIPM state and push: prints the footstep, writes a Fig.-4-style plot.
    Plan {
        /// Initial forward COM velocity [m/s].
        #[arg(long, default_value_t = 0.4, allow_negative_numbers = true)]
        vx: f64,
        /// Initial lateral COM velocity [m/s] (+ = to the left).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        vy: f64,
        /// Constant external forward force [N].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        fx: f64,
        /// Constant external lateral force [N].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        fy: f64,
        /// Initial COM x offset from the feet's midpoint [m].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        com_x: f64,
        /// Initial COM y offset from the feet's midpoint [m].
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        com_y: f64,
        /// Swing foot (auto: the side the push goes to, left if none).
        #[arg(long, value_enum, default_value_t = SwingArg::Auto)]
        swing: SwingArg,
        /// Lateral distance between the feet [m] (default: the configured stance width).
        #[arg(long, allow_negative_numbers = true)]
        stance_width: Option<f64>,
        /// Time already elapsed in the step [s] (replanning mid-step).
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        elapsed: f64,
        /// Plan without stepping.
        #[arg(long)]
        no_step: bool,
        /// Output folder for the plot.
        #[arg(long, default_value = "out/plan")]
        out: PathBuf,
        /// Also write the QP (H, f, A, b, meta, solution) as JSON to this file.
        #[arg(long)]
        dump_qp: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            if e.is::<Usage>() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn dispatch(command: Command) -> Status {
    match command {
        Command::Demo { files, seed, out } => push_command(
            &host_sim::push::PushArgs {
                plant_files: files,
                seed,
                ..host_sim::push::PushArgs::default()
            },
            &out,
            false,
        ),
        Command::Push(p) => {
            let d = host_sim::push::PushArgs::default();
            let a = host_sim::push::PushArgs {
                impulse_ns: p.push.impulse,
                heading_deg: p.push.heading,
                duration_s: p.push.duration,
                point: p.push.at,
                after_s: p.after,
                max_steps: if p.no_step {
                    0
                } else {
                    p.max_steps.unwrap_or(d.max_steps)
                },
                lookahead: p.lookahead,
                swing_candidates_s: host_sim::push::swing_candidates(&p.swing_candidates)
                    .map_err(usage)?,
                replan_every_ticks: match p.replan {
                    OnOff::On => d.replan_every_ticks,
                    OnOff::Off => 0,
                },
                cross_over: p.cross_over == OnOff::On,
                plant_mass_scale: p.plant_mass_scale,
                seed: p.seed,
                physics_hz: p.physics_hz,
                kernel: host_sim::sim::Kernel::fast_if(p.fast_plant),
                plant_files: p.files.clone(),
                ..d
            };
            push_command(&a, &p.out, p.compare_reference)
        }
        Command::Pil(p) => pil_command(&p),
        Command::Campaign(c) => campaign_command(c),
        Command::Sweep { kind } => sweep_command(kind),
        Command::Model { urdf, json } => model_command(urdf.as_deref(), json),
        Command::Run { scenario, out } => run_command(&scenario, &out),
        Command::Plan {
            vx,
            vy,
            fx,
            fy,
            com_x,
            com_y,
            swing,
            stance_width,
            elapsed,
            no_step,
            out,
            dump_qp,
        } => {
            let mut args = PlanArgs {
                vel_mps: [vx, vy],
                force_n: [fx, fy],
                com_m: [com_x, com_y],
                swing: match swing {
                    SwingArg::Left => Some(Side::Left),
                    SwingArg::Right => Some(Side::Right),
                    SwingArg::Auto => None,
                },
                elapsed_s: elapsed,
                no_step,
                ..PlanArgs::default()
            };
            if let Some(w) = stance_width {
                args.stance_width_m = w;
            }
            plan_command(&args, &out, dump_qp.as_deref())
        }
    }
}

fn plan_command(args: &PlanArgs, out: &std::path::Path, dump: Option<&std::path::Path>) -> Status {
    let req = args.request().map_err(usage)?;
    let (plan, planner) = host_sim::plan::run(&req)
        .map_err(|e| usage(format!("the planner rejected the request: {e:?}")))?;
    say(&host_sim::plan::summary(&req, &plan));
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    let stem = out.join("plan");
    let regions = planner
        .cop_regions(&plan)
        .context("the planner kept no regions for its plan")?;
    host_sim::plan::plot::write_plan_plots(&stem, &req, &plan, &regions)?;
    say(&format!(
        "plot: {} (and .svg)",
        stem.with_extension("png").display()
    ));
    if let Some(path) = dump {
        let json = host_sim::qp_dump::to_json(&req, &plan, &planner);
        let text = serde_json::to_string_pretty(&json)?;
        std::fs::write(path, text).map_err(Error::io(path))?;
        say(&format!("qp: {}", path.display()));
    }
    Ok(ExitCode::SUCCESS)
}

/// Prints a line; a closed stdout (e.g. piped into `head`) is not an error worth a panic.
fn push_command(a: &host_sim::push::PushArgs, out: &std::path::Path, compare: bool) -> Status {
    say(&format!(
        "simulating {:.1} s with the firmware controller behind the HAL ({} kHz physics, {} kHz servo, {} Hz balance)...",
        a.start_s + a.after_s,
        a.physics_hz as f64 / 1000.0,
        hal::SERVO_HZ as f64 / 1000.0,
        hal::BALANCE_HZ
    ));
    let started = std::time::Instant::now();
    // run.mcap is written while the loop runs (on the idle core), the rest after it.
    let (cl, o) = host_sim::push::run_push_writing(a, out).map_err(usage)?;
    let run_s = started.elapsed().as_secs_f64();
    say(&host_sim::push::describe(a, &o));
    let swing = cl.swing_report();
    if !swing.is_empty() {
        say(
            "swing leg, peak over the swings against the hydraulics (no-load speed at full opening):",
        );
        for j in &swing {
            say(&format!(
                "  {:<14} {:5.2} rad/s of {:5.2} ({:3.0} %), valve {:3.0} % open",
                j.name,
                j.peak_speed,
                j.no_load_speed,
                100.0 * j.peak_speed / j.no_load_speed,
                100.0 * j.peak_opening
            ));
        }
    }
    host_sim::push::write_outputs_with(&cl, out, false)?;
    let total_s = started.elapsed().as_secs_f64();
    let sim_s = a.start_s + a.after_s;
    say(&format!(
        "wrote {0}/run.csv, {0}/run.mcap, {0}/com_cop.png|svg, {0}/topdown.png|svg, {0}/animation.html",
        out.display()
    ));
    say(&format!(
        "wall time: closed loop {run_s:.2} s ({:.1}× real time), outputs {:.2} s; {:.1}× real time in all",
        sim_s / run_s,
        total_s - run_s,
        sim_s / total_s
    ));
    if compare && !print_reference_comparison(a, &cl, &o)? {
        return Ok(ExitCode::FAILURE);
    }
    Ok(status(o.recovered))
}

/// `push --compare-reference`: the run against the 20 kHz reference and the reference's own
/// spread; false if the outcomes differ, an error if a run failed.
fn print_reference_comparison(
    a: &host_sim::push::PushArgs,
    cl: &host_sim::closed_loop::ClosedLoop,
    o: &host_sim::closed_loop::Outcome,
) -> anyhow::Result<bool> {
    let c = host_sim::push::compare_with_reference(a, &cl.log)?;
    let kind = |o: &host_sim::closed_loop::Outcome| {
        format!(
            "{}, {} step(s)",
            if o.recovered { "recovered" } else { "fell" },
            o.steps
        )
    };
    let ref_khz = host_sim::sim_hal::PHYSICS_HZ as f64 / 1000.0;
    say(&format!(
        "against the {ref_khz} kHz reference ({}): this run at {} kHz on the {} kernel, and for scale the reference with seed {} ({})",
        kind(&c.reference),
        a.physics_hz as f64 / 1000.0,
        a.kernel.name(),
        c.next_seed_value,
        kind(&c.next_seed)
    ));
    let (r, s) = (&c.rate, &c.seed);
    for (name, unit, x, y) in [
        ("COM position", "mm", 1e3 * r.com_m, 1e3 * s.com_m),
        (
            "COM velocity",
            "mm/s",
            1e3 * r.com_vel_mps,
            1e3 * s.com_vel_mps,
        ),
        ("pelvis position", "mm", 1e3 * r.pelvis_m, 1e3 * s.pelvis_m),
        ("pelvis tilt", "mrad", 1e3 * r.tilt_rad, 1e3 * s.tilt_rad),
        (
            "foot normal forces (RMS)",
            "N",
            r.foot_fz_rms_n,
            s.foot_fz_rms_n,
        ),
        (
            "touchdown times",
            "ms",
            1e3 * r.touchdown_s,
            1e3 * s.touchdown_s,
        ),
    ] {
        say(&format!(
            "  {name:<26} max |Δ| {x:8.2} {unit:<5} (next seed {y:8.2} {unit})"
        ));
    }
    let same = o.recovered == c.reference.recovered && o.steps == c.reference.steps;
    say(&format!(
        "  outcome: {} ({} here, {} at the reference)",
        if same { "identical" } else { "DIFFERENT" },
        kind(o),
        kind(&c.reference)
    ));
    Ok(same)
}

fn pil_command(p: &PilCli) -> Status {
    use host_sim::pil::{Board, Injection, PilOptions, percentiles};
    let a = host_sim::push::PushArgs {
        impulse_ns: p.push.impulse,
        heading_deg: p.push.heading,
        duration_s: p.push.duration,
        point: p.push.at,
        after_s: p.after,
        plant_mass_scale: p.plant_mass_scale,
        lookahead: p.lookahead,
        plant_files: p.files.clone(),
        ..host_sim::push::PushArgs::default()
    };
    let o = PilOptions {
        board: match p.board {
            BoardArg::M7 => Board::CortexM7,
            BoardArg::M4f => Board::CortexM4F,
        },
        image: p.image.clone(),
        inject: Injection {
            corrupt_every: p.corrupt_every,
            reorder_every: p.reorder_every,
        },
        transport: p.link,
    };
    say(&format!(
        "PIL: {:.1} s of simulation, in process and with the firmware on QEMU {} (one link exchange per {} kHz and {} Hz tick)...",
        a.start_s + a.after_s,
        o.board.qemu_machine().0,
        hal::SERVO_HZ as f64 / 1000.0,
        hal::BALANCE_HZ
    ));
    let r = host_sim::pil::run_pil(&a, &o).map_err(usage)?;
    say(&r.banner);
    say(&format!(
        "in process: {}",
        host_sim::push::describe(&a, &r.host_outcome)
    ));
    say(&format!(
        "on the MCU: {}",
        host_sim::push::describe(&a, &r.pil_outcome)
    ));
    let d = &r.diff;
    say(&format!(
        "trajectory difference over {} samples: COM {:.3e} m, pelvis {:.3e} m, feet {:.3e} m, estimated COM {:.3e} m; {} phase mismatches; {} ticks with telemetry not bit-identical",
        d.samples,
        d.com_m,
        d.pelvis_m,
        d.feet_m,
        d.com_estimate_m,
        d.phase_mismatches,
        r.telemetry_mismatches
    ));
    let bal: Vec<u32> = r.counts.balance.iter().map(|b| b.instructions).collect();
    let (with, without) = r.counts.balance_split();
    let (sm, _, sx) = percentiles(&r.counts.servo);
    let (bm, _, bx) = percentiles(&bal);
    let (wm, _, wx) = percentiles(&with);
    let (nm, _, nx) = percentiles(&without);
    say(&format!(
        "instructions on the MCU: servo tick median {sm} / max {sx}; balance tick median {bm} / max {bx} ({} ticks with a plan: median {wm} / max {wx}; without: median {nm} / max {nx}); stack high-water {} bytes",
        with.len(),
        r.stats.stack_high_water
    ));
    if let Some(w) = r
        .counts
        .balance
        .iter()
        .filter(|b| b.planned)
        .max_by_key(|b| b.instructions)
    {
        let parts: Vec<String> = firmware::controller::STAGES
            .iter()
            .zip(w.stages)
            .map(|(n, c)| format!("{n} {c}"))
            .collect();
        say(&format!(
            "the worst balance tick with a plan by stage: {}",
            parts.join(", ")
        ));
    }
    let l = &r.link;
    say(&format!(
        "link: {} requests, {} bytes; injected {} corrupt + {} out-of-order copies, MCU rejected {} ({} checksum + {} order NAKs), {} other NAKs, {} bad replies; wall {:.1} s ({:.2}x real time)",
        l.requests,
        l.bytes,
        l.injected_corrupt,
        l.injected_reorder,
        r.stats.rejected,
        l.nak_checksum,
        l.nak_order,
        l.nak_other,
        l.bad_replies,
        r.wall_s,
        r.sim_s / r.wall_s
    ));
    host_sim::push::write_outputs(&r.pil, &p.out)?;
    let json = serde_json::json!({
        "board": o.board.qemu_machine().0,
        "banner": r.banner,
        "sim_s": r.sim_s,
        "wall_s": r.wall_s,
        "host_recovered": r.host_outcome.recovered,
        "pil_recovered": r.pil_outcome.recovered,
        "steps": [r.host_outcome.steps, r.pil_outcome.steps],
        "diff": {"samples": d.samples, "com_m": d.com_m, "pelvis_m": d.pelvis_m, "feet_m": d.feet_m,
                 "com_estimate_m": d.com_estimate_m, "phase_mismatches": d.phase_mismatches,
                 "telemetry_mismatches": r.telemetry_mismatches},
        "servo_instructions": r.counts.servo,
        "balance_instructions": bal,
        "balance_planned": r.counts.balance.iter().map(|b| b.planned).collect::<Vec<_>>(),
        "stack_high_water": r.stats.stack_high_water,
        "rejected": r.stats.rejected,
        "injected": l.injected_corrupt + l.injected_reorder,
    });
    let path = p.out.join("pil.json");
    std::fs::write(&path, json.to_string()).map_err(Error::io(&path))?;
    say(&format!(
        "wrote {0}/run.csv, plots, animation.html and pil.json",
        p.out.display()
    ));
    let injected = l.injected_corrupt + l.injected_reorder;
    Ok(status(
        r.host_outcome.recovered == r.pil_outcome.recovered
            && r.host_outcome.steps == r.pil_outcome.steps
            && r.stats.rejected as u64 == injected,
    ))
}

fn sweep_command(kind: SweepKind) -> Status {
    match kind {
        SweepKind::Fig14(c) => fig14_command(c),
        SweepKind::Fig12 {
            velocities,
            forces,
            threads,
            out,
        } => fig12_command(&velocities, &forces, threads, &out),
        SweepKind::PhasePlane {
            impulses,
            durations,
            threads,
            out,
        } => phase_plane_command(&impulses, &durations, threads, &out),
    }
}

fn fig14_command(c: Fig14Cli) -> Status {
    let Fig14Cli {
        impulses,
        seeds,
        mass_scales,
        directions,
        durations,
        threads,
        swing_candidates,
        physics_hz,
        fast_plant,
        at,
        out,
    } = c;
    let mut spec = host_sim::fig14::Spec::full();
    spec.impulses = grid(&impulses, 0.0).ok_or_else(|| {
        usage(format!(
            "--impulses {impulses:?}: need 0 <= FIRST <= LAST and STEP > 0"
        ))
    })?;
    spec.trials = host_sim::fig14::trials(&seeds, &mass_scales);
    if !directions.is_empty() {
        spec.directions = host_sim::fig14::DIRECTIONS
            .iter()
            .copied()
            .filter(|(name, _)| {
                directions
                    .iter()
                    .any(|d| d.to_possible_value().is_some_and(|v| v.get_name() == *name))
            })
            .collect();
    }
    spec.durations = durations;
    if let Some(t) = threads {
        spec.threads = t;
    }
    spec.swing_candidates_s = host_sim::push::swing_candidates(&swing_candidates).map_err(usage)?;
    spec.physics_hz = physics_hz;
    spec.kernel = host_sim::sim::Kernel::fast_if(fast_plant);
    spec.point = at;
    let total = spec.runs();
    say(&format!(
        "fig14: {total} closed-loop pushes of 6 s at {} kHz physics on {} threads...",
        physics_hz as f64 / 1000.0,
        spec.threads
    ));
    let f = host_sim::fig14::run(&spec, &progress_line(std::time::Instant::now()));
    eprintln!();
    let md = f.markdown();
    println!("{md}");
    write_sweep(
        &out,
        &[("fig14.md", md), ("fig14.csv", f.csv())],
        || host_sim::fig14::plot::write_fig14_plots(&out, &f),
        "fig14.png",
    )
}

fn campaign_command(c: CampaignCli) -> Status {
    use host_sim::campaign::{self as camp, Manifest, Shard};
    if let Some(CampaignSub::Merge { dirs, out }) = c.merge {
        let (manifest, records) = camp::merge(&dirs)?;
        print_campaign(&out, &camp::write_outputs(&out, &manifest, &records)?);
        return Ok(ExitCode::SUCCESS);
    }
    let path = c.spec.context("campaign: a SPEC.toml is needed")?;
    let text = std::fs::read_to_string(&path).map_err(Error::io(&path))?;
    let mut spec =
        camp::Spec::from_toml(&text).map_err(Error::parse(path.display().to_string()))?;
    if let Some(n) = c.runs {
        spec.runs = n;
    }
    if let Some(s) = c.seed {
        spec.seed = s;
    }
    spec.fast_plant |= c.fast_plant;
    spec.validate()?;
    let manifest = Manifest {
        spec,
        shard: c.shard.unwrap_or(Shard::ALL),
        spec_path: path.display().to_string(),
        runs_override: c.runs,
        seed_override: c.seed,
        files: c.files.clone(),
    };
    let base = camp::Base::load(&c.files)?;
    if let Some(k) = c.only_run {
        if k >= manifest.spec.runs {
            return Err(usage(format!(
                "--only-run {k}: the campaign has {} runs",
                manifest.spec.runs
            )));
        }
        let (cl, record) = camp::rerun(&manifest.spec, &base, k)?;
        host_sim::push::write_outputs(&cl, &c.out)?;
        println!("{}", serde_json::to_string_pretty(&record)?);
        say(&format!(
            "run {k}: {}; wrote {}",
            if record.outcome.recovered {
                "RECOVERED"
            } else {
                "FELL / NOT AT REST"
            },
            c.out.display()
        ));
        return Ok(ExitCode::SUCCESS);
    }
    let threads = c
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let n = manifest.shard.runs(manifest.spec.runs).len();
    say(&format!(
        "campaign {}: {n} of {} runs (shard {}/{}) of {:.1} s on {threads} threads...",
        manifest.spec_path,
        manifest.spec.runs,
        manifest.shard.index,
        manifest.shard.count,
        manifest.spec.push.start_s[1] + manifest.spec.after_s
    ));
    let t0 = std::time::Instant::now();
    let records = camp::run(
        &manifest.spec,
        &base,
        manifest.shard,
        threads,
        &progress_line(t0),
    );
    eprintln!();
    let wall = t0.elapsed().as_secs_f64();
    print_campaign(&c.out, &camp::write_outputs(&c.out, &manifest, &records)?);
    say(&format!(
        "{n} runs in {wall:.0} s on {threads} threads: {:.1} runs per core-minute",
        n as f64 / (wall / 60.0) / threads as f64
    ));
    let worst = camp::write_worst(&manifest.spec, &base, &records, c.worst, &c.out)?;
    if !worst.is_empty() {
        say(&format!(
            "the {} worst runs ({worst:?}) re-run alone and written with run.csv, run.mcap, plots and animation into {}/worst/",
            worst.len(),
            c.out.display()
        ));
    }
    Ok(ExitCode::SUCCESS)
}

fn print_campaign(out: &Path, summary: &host_sim::campaign::Summary) {
    println!("{}", summary.headline());
    say(&format!(
        "wrote {}/{{runs.jsonl, runs.csv, summary.json, summary.md, success_vs_impulse.png, polar.png}}",
        out.display()
    ));
}

fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{line}");
}

fn model_command(urdf: Option<&std::path::Path>, json: bool) -> Status {
    use host_sim::dynamics::{Model, PRIMUS_URDF};
    let (model, notes) = match urdf {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|e| usage(Error::io(path)(e)))?;
            Model::from_urdf_str_noted(&text)
                .map_err(|e| usage(Error::parse(path.display().to_string())(e)))?
        }
        None => Model::from_urdf_str_noted(PRIMUS_URDF)?,
    };
    for n in notes {
        eprintln!("note: {n}");
    }
    if json {
        let json = host_sim::model_info::to_json(&model);
        say(&serde_json::to_string_pretty(&json)?);
    } else {
        say(host_sim::model_info::to_text(&model).trim_end());
    }
    Ok(ExitCode::SUCCESS)
}

fn run_command(path: &std::path::Path, out: &std::path::Path) -> Status {
    let text = std::fs::read_to_string(path).map_err(|e| usage(Error::io(path)(e)))?;
    let scenario = host_sim::scenario::Scenario::from_toml(&text, &path.display().to_string())
        .map_err(usage)?;
    let cfg = host_sim::config::PlantConfig::checked_in()?;
    let bar = indicatif::ProgressBar::new((scenario.duration_s * 1000.0) as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} ms simulated ({elapsed})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let started = std::time::Instant::now();
    let log = host_sim::run::run(host_sim::dynamics::PRIMUS_URDF, &cfg, &scenario, |t| {
        bar.set_position((t * 1000.0) as u64)
    });
    bar.finish_and_clear();
    let log = log?;
    let wall = started.elapsed().as_secs_f64();
    std::fs::create_dir_all(out).map_err(Error::io(out))?;
    for (name, text) in [
        ("log.csv", log.csv()),
        ("animation.html", host_sim::animation::html(&log)),
    ] {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(Error::io(&path))?;
    }
    host_sim::plot::write_run_plots(out, &log)?;
    say(&format!(
        "simulated {:.2} s in {wall:.2} s wall ({:.1}× real time); push impulse ({:.2}, {:.2}, {:.2}) N·s",
        scenario.duration_s,
        scenario.duration_s / wall,
        log.impulse_ns[0],
        log.impulse_ns[1],
        log.impulse_ns[2]
    ));
    say(&format!(
        "wrote {}/log.csv, com_cop.png/.svg, topdown.png/.svg, animation.html",
        out.display()
    ));
    Ok(ExitCode::SUCCESS)
}
