//! `host-sim plan`: one PR-MPC plan and its figure.

use super::*;
use anyhow::Context;
use clap::ValueEnum;
use hal::Side;
use host_sim::error::Error;
use host_sim::plan::PlanArgs;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, ValueEnum)]
pub(crate) enum SwingArg {
    Left,
    Right,
    Auto,
}

pub(crate) fn plan_command(
    args: &PlanArgs,
    out: &std::path::Path,
    dump: Option<&std::path::Path>,
) -> Status {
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

/// `host-sim plan`'s options.
#[derive(clap::Args, Debug)]
pub(crate) struct PlanCli {
    /// Initial forward COM velocity [m/s].
    #[arg(long, default_value_t = 0.4, allow_negative_numbers = true)]
    pub(crate) vx: f64,
    /// Initial lateral COM velocity [m/s] (+ = to the left).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) vy: f64,
    /// Constant external forward force [N].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) fx: f64,
    /// Constant external lateral force [N].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) fy: f64,
    /// Initial COM x offset from the feet's midpoint [m].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) com_x: f64,
    /// Initial COM y offset from the feet's midpoint [m].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) com_y: f64,
    /// Swing foot (auto: the side the push goes to, left if none).
    #[arg(long, value_enum, default_value_t = SwingArg::Auto)]
    pub(crate) swing: SwingArg,
    /// Lateral distance between the feet [m] (default: the configured stance width).
    #[arg(long, allow_negative_numbers = true)]
    pub(crate) stance_width: Option<f64>,
    /// Time already elapsed in the step [s] (replanning mid-step).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub(crate) elapsed: f64,
    /// Plan without stepping.
    #[arg(long)]
    pub(crate) no_step: bool,
    /// Output folder for the plot.
    #[arg(long, default_value = "out/plan")]
    pub(crate) out: PathBuf,
    /// Also write the QP (H, f, A, b, meta, solution) as JSON to this file.
    #[arg(long)]
    pub(crate) dump_qp: Option<PathBuf>,
}

/// `host-sim plan`.
pub(crate) fn run(p: PlanCli) -> Status {
    let PlanCli {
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
    } = p;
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
