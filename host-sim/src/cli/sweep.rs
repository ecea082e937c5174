//! `host-sim sweep fig14 | fig12 | phase-plane`.

use super::*;
use clap::{Subcommand, ValueEnum};
use host_sim::error::Error;
use host_sim::scenario::PushPoint;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Subcommand, Debug)]
pub(crate) enum SweepKind {
    /// The paper's Fig. 14 as success rates: its five stepping modes (the two-step ones planned one
    /// and two footsteps ahead) x eight directions (along the feet, each side, the diagonals) x
    /// push durations x an impulse grid x trials (noise seed x plant mass scale); writes the
    /// table, a CSV and the success-rate plot, beside the paper's numbers and the LIPM N-step
    /// bounds (side steps and a cross-over step).
    Fig14(Fig14Cli),
    /// Two `sweep fig14` results side by side (e.g. `--engine native` and `--engine mujoco` on
    /// the same trials): each curve's 90 % and 50 % levels in both and the difference; writes
    /// fig14_compare.md and one plot with both (the first solid, the second dashed).
    Fig14Compare {
        /// The first sweep's output folder (its fig14.csv).
        a: PathBuf,
        /// The second sweep's output folder.
        b: PathBuf,
        /// Names of the two in the table and the plot.
        #[arg(long, num_args = 2, value_names = ["A", "B"], default_values_t = ["native".to_string(), "mujoco".to_string()])]
        labels: Vec<String>,
        /// Output folder (fig14_compare.md, fig14_compare.png|svg).
        #[arg(long, default_value = "out/fig14-compare")]
        out: PathBuf,
    },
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

/// A `sweep fig14` direction by its name in `fig14::DIRECTIONS`.
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub(crate) enum DirectionArg {
    Forward,
    ForwardLeft,
    Left,
    BackLeft,
    Backward,
    BackRight,
    Right,
    ForwardRight,
}

/// `sweep fig14`'s options.
#[derive(clap::Args, Debug, Clone)]
pub(crate) struct Fig14Cli {
    /// Impulse grid: first, last, step [N·s].
    #[arg(long, num_args = 3, value_names = ["FIRST", "LAST", "STEP"], default_values_t = [20.0, 80.0, 5.0])]
    pub(crate) impulses: Vec<f64>,
    /// Sensor-noise seeds of the trials.
    #[arg(long, num_args = 1.., default_values_t = [1u64, 2])]
    pub(crate) seeds: Vec<u64>,
    /// Plant mass scales of the trials (each seed runs each).
    #[arg(long, num_args = 1.., default_values_t = [1.00, 1.02, 1.04, 1.06], value_parser = positive)]
    pub(crate) mass_scales: Vec<f64>,
    /// Only these directions (default: all eight, along the feet, to each side and the
    /// diagonals).
    #[arg(long, value_enum, num_args = 1..)]
    pub(crate) directions: Vec<DirectionArg>,
    /// Push durations [s] (each impulse as a constant force over each of them).
    #[arg(long, num_args = 1.., default_values_t = [host_sim::fig14::PAPER_DURATION_S], value_parser = positive)]
    pub(crate) durations: Vec<f64>,
    /// Worker threads (default: all cores).
    #[arg(long, value_parser = at_least_one())]
    pub(crate) threads: Option<usize>,
    /// Swing durations [s] the controller chooses from per step (up to 4; default: the
    /// configured swing).
    #[arg(long, num_args = 1..=4)]
    pub(crate) swing_candidates: Vec<f64>,
    /// Physics rate [Hz] (20000: the reference; 10000 about twice as fast, see `push
    /// --compare-reference`).
    #[arg(long, default_value_t = host_sim::sim_hal::PHYSICS_HZ, value_parser = physics_rate)]
    pub(crate) physics_hz: u64,
    /// The plant's fast kernel (block-structured ABA, musl sincos, one-exp tanh; the same
    /// model, other rounding, ~1.2× faster) instead of the reference every documented figure was
    /// measured with.
    #[arg(long)]
    pub(crate) fast_plant: bool,
    /// Physics engine under the plant: ours, or MuJoCo 3.17 (needs host-sim built with
    /// `--features mujoco` after `.ci/install-mujoco`).
    #[arg(long, value_enum, default_value_t = host_sim::engine::EngineKind::Native)]
    pub(crate) engine: host_sim::engine::EngineKind,
    /// Where the pushes land: the pelvis origin (the paper's), or the torso's COM.
    #[arg(long, value_enum, default_value_t = PushPoint::Pelvis)]
    pub(crate) at: PushPoint,
    /// Output folder (fig14.md, fig14.csv, fig14.png|svg).
    #[arg(long, default_value = "out/fig14")]
    pub(crate) out: PathBuf,
}

pub(crate) fn fig12_command(
    velocities: &[f64],
    forces: &[f64],
    threads: Option<usize>,
    out: &Path,
) -> Status {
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
pub(crate) fn write_sweep(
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

pub(crate) fn phase_plane_command(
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
    // The LIPM capture point c + ċ/ω of a point, against the no-step region's half-width r.
    let capture_point = |p: &host_sim::fig12::PhasePoint| p.com_m + p.com_vel_mps / omega;
    let csv = host_sim::table::csv(pts.iter().map(|p| {
        vec![
            ("impulse_ns", p.impulse_ns.to_string()),
            ("duration_s", p.duration_s.to_string()),
            ("com_m", format!("{:.4}", p.com_m)),
            ("com_vel_mps", format!("{:.4}", p.com_vel_mps)),
            ("capture_point_m", format!("{:.4}", capture_point(p))),
            ("recovered", p.recovered.to_string()),
        ]
    }));
    let (mut inside_ok, mut inside, mut outside_ok, mut outside) = (0, 0, 0, 0);
    for p in &pts {
        if capture_point(p).abs() <= r {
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

pub(crate) fn sweep_command(kind: SweepKind) -> Status {
    match kind {
        SweepKind::Fig14(c) => fig14_command(c),
        SweepKind::Fig14Compare { a, b, labels, out } => {
            fig14_compare_command(&a, &b, &labels, &out)
        }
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

pub(crate) fn fig14_compare_command(a: &Path, b: &Path, labels: &[String], out: &Path) -> Status {
    use host_sim::fig14::compare::{self, Sweep};
    let read = |dir: &Path, label: &str| -> host_sim::error::Result<Sweep> {
        let path = dir.join("fig14.csv");
        let text = std::fs::read_to_string(&path).map_err(Error::io(&path))?;
        Sweep::from_csv(label, &text)
            .map_err(|e| Error::invalid(path.display().to_string(), e.to_string()))
    };
    let (sa, sb) = (read(a, &labels[0])?, read(b, &labels[1])?);
    let rows = compare::rows(&sa, &sb)?;
    let md = compare::markdown(&sa, &sb, &rows);
    println!("{md}");
    write_sweep(
        out,
        &[("fig14_compare.md", md)],
        || compare::write_plots(out, &sa, &sb, &rows),
        "fig14_compare.png",
    )
}

pub(crate) fn fig14_command(c: Fig14Cli) -> Status {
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
        engine,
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
    spec.engine = engine.check_available()?;
    spec.point = at;
    let total = spec.runs();
    say(&format!(
        "fig14: {total} closed-loop pushes of 6 s at {} kHz physics on the {} engine, {} threads...",
        physics_hz as f64 / 1000.0,
        engine.name(),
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
