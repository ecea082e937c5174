//! `host-sim`: the project's host tool. See `host-sim --help`. This file parses the command line
//! and dispatches; each command is a module of [`cli`].

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

mod cli;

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
        /// Physics engine under the plant: ours, or MuJoCo 3.17 (needs host-sim built with
        /// `--features mujoco` after `.ci/install-mujoco`).
        #[arg(long, value_enum, default_value_t = host_sim::engine::EngineKind::Native)]
        engine: host_sim::engine::EngineKind,
        /// Output folder.
        #[arg(long, default_value = "out/demo")]
        out: PathBuf,
    },
    /// One closed-loop push on the simulated robot with the firmware controller.
    Push(cli::push::PushCli),
    /// Processor in the loop: the same push with the firmware image on QEMU (mps2-an500, or
    /// mps2-an386), one framed request per tick over an emulated UART; runs it in process too and
    /// prints how far the two trajectories are apart. Exit 0 only if both recover alike.
    Pil(cli::pil::PilCli),
    /// A Monte Carlo push campaign: runs a TOML spec's sampled pushes and model errors (all
    /// cores) and writes runs.jsonl, runs.csv, summary.json, summary.md and plots into --out;
    /// `campaign merge DIR...` joins the folders of `--shard K/N` slices.
    Campaign(cli::campaign::CampaignCli),
    /// Searches and maps.
    Sweep {
        #[command(subcommand)]
        kind: cli::sweep::SweepKind,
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
        /// Also write the robot as an MJCF model for MuJoCo (free-floating pelvis, the URDF's
        /// joints and merged inertias, plant.toml's soles and friction) to this file.
        #[arg(long, value_name = "OUT.xml")]
        mjcf: Option<PathBuf>,
        /// Print instead every key of controller.toml and plant.toml (value, unit, range, source,
        /// firmware constant, meaning) as Markdown: docs/parameters.md.
        #[arg(long, conflicts_with_all = ["urdf", "json", "mjcf"])]
        parameters: bool,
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
    Plan(cli::plan::PlanCli),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match dispatch(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            if e.is::<cli::Usage>() {
                ExitCode::from(2)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn dispatch(command: Command) -> cli::Status {
    match command {
        Command::Demo {
            files,
            seed,
            engine,
            out,
        } => cli::push::demo(files, seed, engine, &out),
        Command::Push(p) => cli::push::run(&p),
        Command::Pil(p) => cli::pil::pil_command(&p),
        Command::Campaign(c) => cli::campaign::campaign_command(c),
        Command::Sweep { kind } => cli::sweep::sweep_command(kind),
        Command::Model {
            parameters: true, ..
        } => cli::model::parameters_command(),
        Command::Model {
            urdf, json, mjcf, ..
        } => cli::model::model_command(urdf.as_deref(), json, mjcf.as_deref()),
        Command::Run { scenario, out } => cli::model::run_command(&scenario, &out),
        Command::Plan(p) => cli::plan::run(p),
    }
}
