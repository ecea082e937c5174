//! `host-sim`: the project's host tool. See `host-sim --help`.

use clap::{Parser, Subcommand, ValueEnum};
use hal::Side;
use host_sim::plan::PlanArgs;
use std::path::PathBuf;
use std::process::ExitCode;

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
    /// Bisects the largest 0.1 s push impulse recovered without a step and with one step,
    /// forward, backward and sideways; prints the table beside the paper's and writes it.
    MaxImpulse {
        /// Bisection iterations per case (resolution 80 N·s / 2^n).
        #[arg(long, default_value_t = 7)]
        iterations: usize,
        /// Markdown file to write the table to.
        #[arg(long, default_value = "host-sim/results/max_impulse.md")]
        out: PathBuf,
    },
}

/// The push itself, shared by `push` and `pil`.
#[derive(clap::Args, Debug, Clone)]
struct PushShape {
    /// Impulse [N·s] of the push (a constant force at the pelvis over --duration).
    #[arg(long, default_value_t = 23.0, allow_negative_numbers = true)]
    impulse: f64,
    /// Direction [deg]: 0 from behind (forward), 90 toward the left, 180 backward, -90 right.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    heading: f64,
    /// Push duration [s].
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    duration: f64,
}

#[derive(clap::Args, Debug, Clone)]
struct PushCli {
    #[command(flatten)]
    push: PushShape,
    /// Seconds simulated after the push starts.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    after: f64,
    /// No-step mode: balance with the ankles only.
    #[arg(long)]
    no_step: bool,
    /// Steps allowed (default unlimited; --no-step means 0).
    #[arg(long)]
    max_steps: Option<u32>,
    /// Replan every N balance ticks during the weight shift (0 = only at the push).
    #[arg(long)]
    replan_every: Option<u32>,
    /// Plant masses relative to the controller's model.
    #[arg(long, default_value_t = 1.03, allow_negative_numbers = true)]
    plant_mass_scale: f64,
    /// Output folder (CSV, plots, animation).
    #[arg(long, default_value = "out/push")]
    out: PathBuf,
}

#[derive(clap::Args, Debug, Clone)]
struct PilCli {
    #[command(flatten)]
    push: PushShape,
    /// Seconds simulated after the push starts.
    #[arg(long, default_value_t = 3.0, allow_negative_numbers = true)]
    after: f64,
    /// Plant masses relative to the controller's model.
    #[arg(long, default_value_t = 1.03, allow_negative_numbers = true)]
    plant_mass_scale: f64,
    /// Emulated board: m7 (mps2-an500, the reference) or m4f (mps2-an386).
    #[arg(long, value_enum, default_value_t = BoardArg::M7)]
    board: BoardArg,
    /// A prebuilt image (default: build firmware/image for the board).
    #[arg(long)]
    image: Option<PathBuf>,
    /// Before every N-th request, send a copy with a flipped bit (the MCU must reject it).
    #[arg(long, default_value_t = 0)]
    corrupt_every: u32,
    /// Before every N-th request, send a copy numbered out of order (the MCU must reject it).
    #[arg(long, default_value_t = 0)]
    reorder_every: u32,
    /// Output folder (the PIL run's CSV, plots, animation, and pil.json with the counts).
    #[arg(long, default_value = "out/pil")]
    out: PathBuf,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum BoardArg {
    M7,
    M4f,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// The main job: a ~23 N·s push from behind recovered with a step on the simulated robot;
    /// prints the outcome and writes plots, CSV and an HTML animation.
    Demo {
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
        /// Print JSON (the only format for now).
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
    match cli.command {
        Command::Demo { out } => push_command(&host_sim::push::PushArgs::default(), &out),
        Command::Push(p) => {
            let d = host_sim::push::PushArgs::default();
            let a = host_sim::push::PushArgs {
                impulse_ns: p.push.impulse,
                heading_deg: p.push.heading,
                duration_s: p.push.duration,
                after_s: p.after,
                max_steps: if p.no_step {
                    0
                } else {
                    p.max_steps.unwrap_or(d.max_steps)
                },
                replan_every_ticks: p.replan_every.unwrap_or(d.replan_every_ticks),
                plant_mass_scale: p.plant_mass_scale,
                ..d
            };
            push_command(&a, &p.out)
        }
        Command::Pil(p) => pil_command(&p),
        Command::Sweep {
            kind: SweepKind::MaxImpulse { iterations, out },
        } => sweep_command(iterations, &out),
        Command::Model { urdf, json: _ } => model_command(urdf.as_deref()),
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

fn plan_command(
    args: &PlanArgs,
    out: &std::path::Path,
    dump: Option<&std::path::Path>,
) -> ExitCode {
    let req = match args.request() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let (plan, planner) = match host_sim::plan::run(&req) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: the planner rejected the request: {e:?}");
            return ExitCode::from(2);
        }
    };
    say(&host_sim::plan::summary(&req, &plan));
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("error: cannot create {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    let stem = out.join("plan");
    match host_sim::plot::write_plan_plots(&stem, &req, &plan) {
        Ok(()) => say(&format!(
            "plot: {} (and .svg)",
            stem.with_extension("png").display()
        )),
        Err(e) => {
            eprintln!("error: plotting failed: {e}");
            return ExitCode::FAILURE;
        }
    }
    if let Some(path) = dump {
        let json = host_sim::qp_dump::to_json(&req, &plan, &planner);
        let text = serde_json::to_string_pretty(&json).unwrap_or_default();
        if let Err(e) = std::fs::write(path, text) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::FAILURE;
        }
        say(&format!("qp: {}", path.display()));
    }
    ExitCode::SUCCESS
}

/// Prints a line; a closed stdout (e.g. piped into `head`) is not an error worth a panic.
fn push_command(a: &host_sim::push::PushArgs, out: &std::path::Path) -> ExitCode {
    say(&format!(
        "simulating {:.1} s with the firmware controller behind the HAL (20 kHz physics, 5 kHz servo, 400 Hz balance)...",
        a.start_s + a.after_s
    ));
    let (cl, o) = match host_sim::push::run_push(a) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    say(&host_sim::push::describe(a, &o));
    if let Err(e) = host_sim::push::write_outputs(&cl, out) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
    say(&format!(
        "wrote {0}/run.csv, {0}/com_cop.png|svg, {0}/topdown.png|svg, {0}/animation.html",
        out.display()
    ));
    if o.recovered {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn pil_command(p: &PilCli) -> ExitCode {
    use host_sim::pil::{Board, Injection, PilOptions, percentiles};
    let a = host_sim::push::PushArgs {
        impulse_ns: p.push.impulse,
        heading_deg: p.push.heading,
        duration_s: p.push.duration,
        after_s: p.after,
        plant_mass_scale: p.plant_mass_scale,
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
    };
    say(&format!(
        "PIL: {:.1} s of simulation, in process and with the firmware on QEMU {} (one link exchange per 5 kHz and 400 Hz tick)...",
        a.start_s + a.after_s,
        o.board.qemu_machine().0
    ));
    let r = match host_sim::pil::run_pil(&a, &o) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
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
    let bal: Vec<u32> = r.counts.balance.iter().map(|b| b.0).collect();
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
    if let Err(e) = host_sim::push::write_outputs(&r.pil, &p.out) {
        eprintln!("error: {e}");
        return ExitCode::FAILURE;
    }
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
        "balance_planned": r.counts.balance.iter().map(|b| b.1).collect::<Vec<_>>(),
        "stack_high_water": r.stats.stack_high_water,
        "rejected": r.stats.rejected,
        "injected": l.injected_corrupt + l.injected_reorder,
    });
    if let Err(e) = std::fs::write(p.out.join("pil.json"), json.to_string()) {
        eprintln!("error: {}: {e}", p.out.display());
        return ExitCode::FAILURE;
    }
    say(&format!(
        "wrote {0}/run.csv, plots, animation.html and pil.json",
        p.out.display()
    ));
    let injected = l.injected_corrupt + l.injected_reorder;
    if r.host_outcome.recovered == r.pil_outcome.recovered
        && r.host_outcome.steps == r.pil_outcome.steps
        && r.stats.rejected as u64 == injected
    {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    }
}

fn sweep_command(iterations: usize, out: &std::path::Path) -> ExitCode {
    if iterations == 0 || iterations > 12 {
        eprintln!("error: --iterations {iterations} must be 1..=12");
        return ExitCode::from(2);
    }
    say(&format!(
        "bisecting 6 cases × {iterations} closed-loop runs on 2 threads..."
    ));
    let rows = host_sim::push::sweep_max_impulse(iterations);
    let md = host_sim::push::sweep_markdown(&rows);
    println!("{md}");
    if let Some(dir) = out.parent() {
        let _ = std::fs::create_dir_all(dir);
    }
    if let Err(e) = std::fs::write(out, &md) {
        eprintln!("error: {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    say(&format!("wrote {}", out.display()));
    ExitCode::SUCCESS
}

fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stdout(), "{line}");
}

fn model_command(urdf: Option<&std::path::Path>) -> ExitCode {
    let model = match urdf {
        Some(path) => host_sim::dynamics::Model::from_urdf_file(path),
        None => host_sim::dynamics::Model::from_urdf_str(host_sim::dynamics::PRIMUS_URDF),
    };
    let model = match model {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let json = host_sim::model_info::to_json(&model);
    say(&serde_json::to_string_pretty(&json).unwrap_or_default());
    ExitCode::SUCCESS
}

fn run_command(path: &std::path::Path, out: &std::path::Path) -> ExitCode {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {}: {e}", path.display());
            return ExitCode::from(2);
        }
    };
    let scenario = match host_sim::scenario::Scenario::from_toml(&text, &path.display().to_string())
    {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let cfg = match host_sim::config::PlantConfig::checked_in() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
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
    let log = match log {
        Ok(l) => l,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let wall = started.elapsed().as_secs_f64();
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("error: cannot create {}: {e}", out.display());
        return ExitCode::FAILURE;
    }
    if let Err(e) = std::fs::write(out.join("log.csv"), log.csv()) {
        eprintln!("error: cannot write the log: {e}");
        return ExitCode::FAILURE;
    }
    if let Err(e) = std::fs::write(out.join("animation.html"), host_sim::animation::html(&log)) {
        eprintln!("error: cannot write the animation: {e}");
        return ExitCode::FAILURE;
    }
    if let Err(e) = host_sim::plot::write_run_plots(out, &log) {
        eprintln!("error: plotting failed: {e}");
        return ExitCode::FAILURE;
    }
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
    ExitCode::SUCCESS
}
